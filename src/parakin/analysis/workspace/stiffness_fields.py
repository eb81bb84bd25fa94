"""The stiffness quantities of a workspace map (:data:`~parakin.analysis.workspace.fields.STIFFNESS`):
:meth:`~parakin.stiffness.methods.StiffnessMethods.stiffness_measures` at O' with the description's
compliance, and the lowest natural frequency, at the regular poses of a block."""

from __future__ import annotations

import numpy as np

from parakin.analysis.workspace.fields import STIFFNESS

_MEASURE = {"stiffness_translation": "min_translational", "stiffness_rotation": "min_rotational",
            "stiffness_tool_axial": "tool_axial", "stiffness_tool_lateral": "tool_lateral"}


def stiffness_fields(mech, g: np.ndarray, params, quantities, regular: np.ndarray) -> dict:
    """The requested stiffness quantities (n,) [N/m, N m/rad]: NaN except at ``regular`` samples
    (status reachable), where K lost rank too (a singularity the kinematic screen let through)."""
    wanted = [q for q in STIFFNESS if q in quantities]
    out = {q: np.full(len(g), np.nan) for q in wanted}
    if regular.any() and any(q in _MEASURE for q in wanted):
        res = mech.stiffness_measures(g[regular], geometry=params, errors="mask", limits=False)
        for q in wanted:
            if q in _MEASURE:
                out[q][regular] = res.value[_MEASURE[q]]
    if regular.any() and "lowest_frequency" in wanted:
        res = mech.natural_frequencies(g[regular], geometry=params, errors="mask", limits=False)
        out["lowest_frequency"][regular] = res.value[:, 0]
    return out
