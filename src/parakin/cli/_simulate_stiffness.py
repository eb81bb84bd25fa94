"""The tool-tip deflection section of ``parakin simulate``: under ``--tool-force`` at ``--tool-point``,
the platform point's small displacement along the trajectory (linear elastostatics,
:meth:`parakin.stiffness.methods.StiffnessMethods.deflection` with the description's compliance);
its CSV columns, summary lines and JSON."""

from __future__ import annotations

import numpy as np

from parakin.cli._common import UsageError
from parakin.cli._simulate_dynamics import SPRINT_Z3_TOOL_POINT, tool_force_on_base_axes


def simulate_deflection(mech, traj, valid: np.ndarray, geometry, args, length) -> dict | None:
    """None without ``--tool-force`` (or with ``--no-dynamics``, which refuses it) or for a mechanism
    that declares no compliance; else ``lines``, ``json`` and ``csv`` (column blocks, the length unit)."""
    if args.tool_force is None or args.no_dynamics:
        if getattr(args, "compliance", None) is not None:
            raise UsageError("--compliance applies to the tool deflection: give --tool-force (and the dynamics)")
        return None
    if not any(lb.compliance is not None for lb in mech.spec.limbs):
        return {"lines": ["", f"tool deflection: {mech.name} declares no [limbs.compliance]; not computed"],
                "json": None, "csv": ()}
    force = np.array(args.tool_force, dtype=float)  # (checked by the dynamics section: 3 plausible values)
    point = (np.array(args.tool_point, dtype=float) * length.scale if args.tool_point is not None
             else np.array(SPRINT_Z3_TOOL_POINT) if mech.key == "prs3" else np.zeros(3))
    n = len(traj.t)
    dx = np.full((n, 6), np.nan)
    axial = np.full(n, np.nan)
    try:
        if valid.any():
            g = traj.g[valid]
            f = np.broadcast_to(tool_force_on_base_axes(mech, g, force, args, geometry), (len(g), 3))
            dx[valid] = mech.deflection(g, np.c_[f, np.zeros((len(g), 3))], point=point, geometry=geometry,
                                        compliance=getattr(args, "compliance", None), limits=False)
            axial[valid] = np.einsum("ni,ni->n", np.asarray(mech.pose(g, geometry=geometry)[1])[:, :, 2],
                                     dx[valid, :3])
    except ValueError as exc:  # a compliance error, a singular pose
        raise UsageError(f"tool deflection: {' '.join(str(exc).split())}") from None
    size = np.linalg.norm(dx[:, :3], axis=1)
    lateral = np.sqrt(np.maximum(size**2 - axial**2, 0.0))
    k, lu = length.k, length.name
    rows = []
    for name, x in (("|dr|", size), ("along tool", axial), ("across tool", lateral)):
        j = int(np.nanargmax(np.abs(x)))
        rows.append({"quantity": name, "peak_abs_m": float(abs(x[j])), "t": float(traj.t[j])})
    axes = getattr(args, "tool_force_axes", "base")
    lines = ["", f"tool-point deflection on base axes under the tool force ({', '.join(f'{v:g}' for v in force)}) "
             f"N on {axes} axes, "
             f"at ({', '.join(f'{v * k:g}' for v in point)}) {lu} on platform axes (linear elastostatics, the "
             "description's compliance, illustrative for the built-ins, or --compliance)",
             f"{'deflection':12s} {'peak':>12s}  {'unit':4s} {'at t [s]':>9s}"]
    lines += [f"{r['quantity']:12s} {r['peak_abs_m'] * k:12.6g}  {lu:4s} {r['t']:9.4f}" for r in rows]
    csv = [([f"tool_dx[{lu}]", f"tool_dy[{lu}]", f"tool_dz[{lu}]", f"tool_axial[{lu}]"],
            np.column_stack([dx[:, :3] * k, axial * k]))]
    return {"lines": lines, "json": {"force_N": force.tolist(), "force_axes": axes, "point_m_platform_axes": point.tolist(),
                                     "peaks": rows}, "csv": csv}
