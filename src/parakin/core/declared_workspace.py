"""The description's declared ``[workspace]`` box: where a path leaves it, and wrong length units.

``simulate`` warns (it does not fail) when a path leaves the box: the box is the
region the description's author vouches for, not a hard limit (the joint
limits and the reach are those).  A length coordinate whose values are 100
times (or more) beyond the box in magnitude looks like millimetres read as
metres (z = 645 for 0.645 m); 100 times (or more) inside it, with the box away
from zero, like metres read as millimetres.
"""

from __future__ import annotations

import numpy as np

__all__ = ["workspace_warnings"]

UNIT_FACTOR = 100.0  # a factor of 1000 (m vs mm) is flagged with a safety margin of 10


def workspace_warnings(spec, g, length_unit: str = "m", scale: float = 1.0) -> list[str]:
    """Warnings for a path ``g`` (n, n_g) in SI units against ``spec.workspace``.

    Parameters
    ----------
    spec : MechanismSpec
        The description (its ``workspace`` box, in m and rad).
    g : ndarray, shape (n, n_g)
        The path in SI units (m, rad).
    length_unit : {'m', 'mm'}
        The unit the user's lengths were read in (for the messages).
    scale : float
        Metres per unit of the user's lengths (1e-3 for mm).

    Returns
    -------
    list of str
        One line per coordinate that leaves the box, and one per length coordinate whose
        values look like the wrong unit (empty when all is well).
    """
    g = np.asarray(g, dtype=float)
    out = []
    index = {c.name: k for k, c in enumerate(spec.pose.coordinates)}
    units = {c.name: c.unit for c in spec.pose.coordinates}
    for name, lo, hi in spec.workspace:
        col = g[:, index[name]]
        col = col[np.isfinite(col)]
        if name in spec.pose.periodic:  # an angle the description reports in (-pi, pi]: psi = 2 pi is psi = 0
            col = np.pi - np.mod(np.pi - col, 2 * np.pi)
        if col.size == 0:
            continue
        vmin, vmax = float(col.min()), float(col.max())
        is_len = units[name] == "m"
        k = 1.0 / scale if is_len else 1.0
        u = length_unit if is_len else "rad"
        bound = max(abs(lo), abs(hi))
        if is_len and bound > 0 and max(abs(vmin), abs(vmax)) > UNIT_FACTOR * bound:
            out.append(f"{name} reaches {max(abs(vmin), abs(vmax)) * k:g} {u}, over {UNIT_FACTOR:g} times the "
                       f"workspace bound {bound * k:g} {u}: lengths given in mm but read as {length_unit}? "
                       f"(use --length-unit {'mm' if length_unit == 'm' else 'm'})")
        elif is_len and lo > 0 and vmax * UNIT_FACTOR < lo:
            out.append(f"{name} stays below {vmax * k:g} {u}, under 1/{UNIT_FACTOR:g} of the workspace's "
                       f"{lo * k:g} {u}: lengths given in m but read as {length_unit}? (use --length-unit "
                       f"{'m' if length_unit == 'mm' else 'mm'})")
        elif vmin < lo or vmax > hi:
            frac = float(np.mean((col < lo) | (col > hi)))
            out.append(f"the path leaves the declared workspace: {name} in [{vmin * k:.6g}, {vmax * k:.6g}] {u}, "
                       f"the box is [{lo * k:.6g}, {hi * k:.6g}] {u} ({frac:.1%} of the samples outside)")
    return out
