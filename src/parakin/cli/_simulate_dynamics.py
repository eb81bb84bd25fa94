"""The dynamics section of ``parakin simulate``: actuator forces and powers along the
trajectory (rigid-body inverse dynamics) and, with a transmission, the motor operating
points; their summary tables, JSON and CSV columns."""

from __future__ import annotations

import numpy as np

from parakin.analysis.trajectory import with_unit
from parakin.cli._common import UsageError, dynamics_columns
from parakin.dynamics import motor as mt
from parakin.dynamics.inertia import InertiaError, plausible

SPRINT_Z3_TOOL_POINT = (0.0, 0.0, 0.200)  # m, platform axes: on the spindle axis, 200 mm from O' away from the base


def simulate_dynamics(mech, traj, m, geometry, args, scale):
    """Actuator forces, powers and motor operating points along the trajectory for simulate.

    Returns None when skipped, else a dict: ``lines`` (summary text), ``json``,
    ``csv`` (CSV column blocks), ``force``, ``power``, ``motor`` (MotorLoad or None),
    ``rms_torque``.  NumPy's floating-point warnings are off: a result that overflows is an
    error naming the quantity and the time (:func:`_finite_results`), never a warning and a file."""
    if not _wanted(mech, args):
        return None
    with np.errstate(all="ignore"):
        return _section(mech, traj, m, geometry, args, scale)


def _section(mech, traj, m, geometry, args, scale):
    """:func:`simulate_dynamics` once it applies."""
    gravity = _vector3(args.gravity, "--gravity", "gravity")
    tool_force = _vector3(args.tool_force, "--tool-force", "force")
    tool_point = _vector3(args.tool_point, "--tool-point")
    if tool_point is not None:
        tool_point = tool_point * scale
        _plausible("point", tool_point, "--tool-point" if scale == 1 else f"--tool-point (converted from {args.length_unit} to m)")
    elif mech.key == "prs3":
        tool_point = np.array(SPRINT_Z3_TOOL_POINT)
    else:
        tool_point = np.zeros(3)
    types = [lb.actuated_type for lb in mech.spec.limbs if lb.actuated]
    d, load, trans, trans_src = _solve(mech, traj, m, geometry, args, gravity, tool_force, tool_point, types)
    t = traj.t
    fu = ["N" if ty == "P" else "N m" for ty in types]
    grav = mech.spec.gravity if gravity is None else gravity
    src = f"{args.inertia}" if args.inertia is not None else "the description's values (illustrative for the built-ins)"
    lines = ["", f"actuator forces (rigid-body inverse dynamics; inertia: {src}; gravity "
             f"({', '.join(f'{v:g}' for v in grav)}) m/s^2 on base axes"
             + (f"; tool force ({', '.join(f'{v:g}' for v in tool_force)}) N on {_axes(args)} axes at "
                f"({', '.join(f'{v / scale:g}' for v in tool_point)}) {args.length_unit} on platform axes"
                if tool_force is not None else "; no tool force") + ")",
             "RMS over the cycle: sqrt(integral of x^2 dt / duration) (trapezoidal rule)",
             f"{'actuator':8s} {'peak |f|':>12s} {'at t [s]':>9s} {'RMS f':>12s} {'peak |p| [W]':>13s} {'at t [s]':>9s}"]
    rms_f = mt.cycle_rms(t, d.force)
    rows = []
    for i in range(mech.f):
        (fp, ft), (pp, pt) = _peak(t, d.force[:, i]), _peak(t, d.power[:, i])
        rows.append({"actuator": i + 1, "unit": fu[i], "peak_abs_force": fp, "t_peak_force": ft,
                     "rms_force": float(rms_f[i]), "peak_abs_power_W": pp, "t_peak_power": pt})
        lines.append(f"f{i + 1:<7d} {fp:10.6g} {fu[i]:>1s} {ft:9.4f} {rms_f[i]:10.6g} {fu[i]:>1s} {pp:13.6g} {pt:9.4f}")
    info = {"inertia": str(args.inertia) if args.inertia is not None else None, "gravity": list(map(float, grav)),
            "tool_force_N": None if tool_force is None else tool_force.tolist(), "tool_force_axes": _axes(args),
            "tool_point_platform_m": tool_point.tolist(), "actuators": rows, "motor": None}
    csv_blocks = [([with_unit(n, u) for n, u in zip(dynamics_columns(mech.f)[:2 * mech.f], fu + ["W"] * mech.f)],
                   np.hstack([d.force, d.power]))]
    rms_tau = None
    if load is not None:
        rms_tau, motor_lines, info["motor"], block = _motor_section(t, load, trans, trans_src, mech.f)
        lines += motor_lines
        csv_blocks.append(block)
    return {"lines": lines, "json": info, "csv": csv_blocks, "force": d.force, "power": d.power, "motor": load,
            "rms_torque": rms_tau, "force_unit": fu[0] if len(set(fu)) == 1 else "N or N m"}


def _wanted(mech, args) -> bool:
    """Whether simulate computes the dynamics; an error for dynamics options that cannot apply."""
    wanted = [o for o, v in (("--inertia", args.inertia), ("--tool-force", args.tool_force),
                             ("--tool-point", args.tool_point), ("--gravity", args.gravity)) if v is not None]
    if args.no_dynamics:
        if wanted:
            raise UsageError(f"{', '.join(wanted)} cannot be combined with --no-dynamics")
        return False
    if not mech.spec.bodies:
        if wanted:
            raise UsageError(f"{', '.join(wanted)} need the dynamics, but {mech.name} declares no bodies")
        return False
    return True


def _vector3(vals, opt, quantity=None):
    """An option's 3 values (None if not given), within the plausible range of ``quantity``."""
    if vals is not None and len(vals) != 3:
        raise UsageError(f"{opt} needs 3 comma-separated values, got {len(vals)}")
    if vals is None:
        return None
    vec = np.array(vals, dtype=float)
    if quantity is not None:
        _plausible(quantity, vec, opt)
    return vec


def _plausible(quantity, value, where):
    """:func:`parakin.dynamics.inertia.plausible` as a one-line usage error."""
    try:
        plausible(quantity, value, where)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _finite_results(t, m, d, force_units):
    """A usage error (nothing written) naming the first non-finite actuator force or power at a
    sample whose motion ``m`` is finite (NaN in the motion marks the samples that --allow-invalid
    masks; the dynamics are NaN there too, as they should).  The motor's are checked by
    :func:`parakin.dynamics.motor.motor_load`."""
    evaluated = np.all(np.isfinite(np.hstack([m.q_a_dot, m.q_a_ddot])), axis=1)
    for name, arr, units in (("actuator force f", d.force, force_units),
                             ("actuator power p", d.power, ["W"] * d.force.shape[1])):
        bad = ~np.isfinite(arr) & evaluated[:, None]
        if bad.any():
            j, i = (int(x[0]) for x in np.nonzero(bad))
            raise UsageError(f"{name}{i + 1} [{units[i]}] is not finite at t = {t[j]:.6g} s (sample {j}): the "
                             "inputs are too large to evaluate in double precision; check the magnitudes and units "
                             "of --inertia, --tool-force, --gravity and the trajectory (nothing written)")


def _solve(mech, traj, m, geometry, args, gravity, tool_force, tool_point, types):
    """The inverse dynamics (NaN where the kinematics are invalid) and, with a transmission,
    the motor load: (dynamics, load or None, transmissions, where they come from)."""
    try:
        wrench = None
        if tool_force is not None:
            force = tool_force_on_base_axes(mech, traj.g, tool_force, args, geometry)
            wrench = mech.wrench_at_point(force, tool_point, g=traj.g, axes="platform", geometry=geometry)
        trans = mt.transmission_file(args.inertia, types) if args.inertia is not None else None
        trans_src = f"{args.inertia} [transmission]"
        if trans is None and mech.key == "prs3":
            trans = (mt.SPRINT_Z3_TRANSMISSION,) * mech.f
            trans_src = "Sprint Z3 preset, ILLUSTRATIVE"
        res = mech.inverse_dynamics(traj.g, traj.g_dot, traj.g_ddot, inertia=args.inertia, gravity=gravity,
                                    wrench=wrench, geometry=geometry, backend=args.backend, errors="mask")
        d = res.value
        _finite_results(traj.t, m, d, ["N" if ty == "P" else "N m" for ty in types])
        load = mt.motor_load(np.nan_to_num(d.force), np.nan_to_num(m.q_a_dot), np.nan_to_num(m.q_a_ddot),
                             trans) if trans is not None else None
    except (InertiaError, mt.TransmissionError) as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if load is not None and not res.valid.all():  # NaN where the kinematics are invalid (--allow-invalid)
        load = mt.MotorLoad(*(np.where(res.valid[:, None], x, np.nan) for x in load))
    return d, load, trans, trans_src


def _axes(args) -> str:
    """``--tool-force-axes``: 'base' or 'tool' (the platform's axes R)."""
    return getattr(args, "tool_force_axes", "base")


def tool_force_on_base_axes(mech, g, force, args, geometry):
    """The tool force (3,) of ``--tool-force`` on base axes: itself, or with ``--tool-force-axes tool``
    R(g) force per sample (n, 3): a force fixed to the spindle turns with the platform."""
    if _axes(args) == "base":
        return force
    return np.einsum("nij,j->ni", np.asarray(mech.pose(g, geometry=geometry)[1]), force)


def _peak(t, x):
    """The peak of |x| and its time."""
    ax = np.abs(x)
    j = int(np.nanargmax(ax))
    return float(ax[j]), float(t[j])


def _motor_section(t, load, trans, trans_src, f):
    """The motor operating points: (RMS torques, summary lines, JSON, CSV block)."""
    rms_tau = mt.cycle_rms(t, load.torque)
    tr_text = "; ".join(sorted({(f"lead {x.lead * 1e3:g} mm, " if x.lead is not None else "")
                                + f"ratio {x.ratio:g}, efficiency {x.efficiency:g}, rotor "
                                f"{x.rotor_inertia:g} kg m^2" for x in trans}))
    lines = ["", f"motor operating points (transmission: {tr_text}; {trans_src}; torque = rotor inertia "
             "torque + k f / eta motoring, eta k f generating)",
             f"{'motor':8s} {'peak |tau| [N m]':>16s} {'at t [s]':>9s} {'RMS tau [N m]':>14s} "
             f"{'peak |n| [rpm]':>14s} {'at t [s]':>9s}"]
    mrows = []
    for i in range(f):
        (tp, tt), (npk, nt) = _peak(t, load.torque[:, i]), _peak(t, load.rpm[:, i])
        mrows.append({"motor": i + 1, "peak_abs_torque_Nm": tp, "t_peak_torque": tt,
                      "rms_torque_Nm": float(rms_tau[i]), "peak_abs_speed_rpm": npk, "t_peak_speed": nt})
        lines.append(f"m{i + 1:<7d} {tp:16.6g} {tt:9.4f} {rms_tau[i]:14.6g} {npk:14.6g} {nt:9.4f}")
    info = {"transmission": [x.__dict__ for x in trans], "source": trans_src, "motors": mrows}
    block = ([with_unit(n, u) for n, u in zip(dynamics_columns(f, motor=True)[2 * f:], ["N m"] * f + ["rpm"] * f)],
             np.hstack([load.torque, load.rpm]))
    return rms_tau, lines, info, block
