"""Rigid-body inverse dynamics of a mechanism: actuator forces and constraint loads.

Runs the generated evaluators ``inverse_dynamics`` and ``dynamics_regressor``
(derived in ``derive/dynamics.py``: body twists and accelerators from the limb
joint rates and accelerations, Eqs. 8, 13, 20; the Newton-Euler wrench of
every body; generalized forces by virtual work through J^+ and J_i^LP).
:class:`parakin.mechanism.Mechanism` delegates its ``inverse_dynamics``,
``dynamics_regressor`` and ``wrench_at_point`` here.

Conventions: SI units; wrenches ``(f [N]; m [N m])`` with the moment about
O', on base axes; gravity [m/s^2] on base axes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import _evaluators as ev
from ._backend import as_real_array
from .inertia import inertial_parameters

__all__ = ["Dynamics", "inverse_dynamics", "dynamics_regressor", "wrench_at_point"]

_CHECKS = ("reach", "transmission", "pivot")


class Dynamics(NamedTuple):
    """Result of :meth:`Mechanism.inverse_dynamics`."""

    force: np.ndarray  # (..., f) actuator forces on their moving links [N, or N m for revolute actuators]
    constraint: np.ndarray  # (..., N - f) intensities of the constraint wrenches J_c (see the method)
    power: np.ndarray  # (..., f) force * q_a_dot [W]


def _gravity(mech, func, gravity):
    if gravity is None:
        return np.array(mech.spec.gravity, dtype=float)
    arr = as_real_array(gravity, "gravity", func, "(3,)")
    if arr.shape != (3,):
        raise ValueError(f"{func}: gravity must have shape (3,) [m/s^2, base axes], got shape {arr.shape}")
    return arr


def _require_bodies(mech, func):
    if not mech.spec.bodies or func not in ev.manifest(mech.key)["signatures"]:
        raise ValueError(f"{func}: {mech.name} declares no bodies ([platform] and [[limbs.bodies]] in its "
                         "description), so it has no dynamics")


def _evaluate(mech, func, named, shared, geometry, backend, errors, tol):
    """Validate, evaluate ``func`` and shape its outputs like Mechanism._run (shared inputs unbatched)."""
    mech._options(func, backend, errors, tol)
    geo = mech._geometry(func, geometry)
    batch, flat = mech._prepare(func, named)
    n = math.prod(batch)
    s = shared(dict(zip(mech.parameters, geo, strict=True)))
    inputs = dict(flat, **s)
    if func == "inverse_dynamics" and "wrench_force" not in inputs:  # no external wrench
        inputs["wrench_force"] = inputs["wrench_moment"] = np.zeros((n, 3))
    out = ev.evaluate(func, inputs, geo, n, backend, mech.key)
    valid = mech._validity(func, out, flat, batch, geo, tol, _CHECKS, errors)
    shaped = {}
    for o, arr in out.items():
        if o in ("min_reach", "min_transmission", "pivot_ratio"):
            continue
        if errors == "mask" and not valid.all():
            arr = arr.copy()
            arr[~valid] = np.nan
        shaped[o] = arr.reshape(batch + arr.shape[1:])
    return shaped, valid.reshape(batch)


def inverse_dynamics(mech, g, g_dot, g_ddot, *, inertia=None, gravity=None, wrench=None, geometry=None,
                     backend="numpy", errors="raise", singularity_tol):
    func = "inverse_dynamics"
    _require_bodies(mech, func)
    grav = _gravity(mech, func, gravity)
    ng = len(mech.coordinates)
    named = {"g": (g, ng), "g_dot": (g_dot, ng), "g_ddot": (g_ddot, ng)}
    if wrench is not None:  # the generated evaluator takes force and moment apart (derive/dynamics.py)
        w = as_real_array(wrench, "wrench", func, "(..., 6)")
        if w.ndim < 1 or w.shape[-1] != 6:
            raise ValueError(f"{func}: wrench must have shape (..., 6), got shape {w.shape}")
        named["wrench_force"], named["wrench_moment"] = (w[..., :3], 3), (w[..., 3:], 3)

    def shared(geo):
        return {"inertia": inertial_parameters(mech.spec, geo, inertia), "gravity": grav}

    out, valid = _evaluate(mech, func, named, shared, geometry, backend, errors, singularity_tol)
    d = Dynamics(out["force"], out["constraint"], out["power"])
    return _masked(d, valid, errors)


def dynamics_regressor(mech, g, g_dot, g_ddot, *, gravity=None, geometry=None, backend="numpy", errors="raise",
                       singularity_tol):
    func = "dynamics_regressor"
    _require_bodies(mech, func)
    grav = _gravity(mech, func, gravity)
    ng = len(mech.coordinates)
    out, valid = _evaluate(mech, func, {"g": (g, ng), "g_dot": (g_dot, ng), "g_ddot": (g_ddot, ng)},
                           lambda geo: {"gravity": grav}, geometry, backend, errors, singularity_tol)
    return _masked(out["Y"], valid, errors)


def _masked(value, valid, errors):
    from .mechanism import Masked

    return Masked(value, valid) if errors == "mask" else value


def wrench_at_point(mech, force, point, *, g=None, axes="platform", geometry=None):
    func = "wrench_at_point"
    if axes not in ("platform", "base"):
        raise ValueError(f"{func}: axes must be 'platform' or 'base', got {axes!r}")
    f = as_real_array(force, "force", func, "(..., 3)")
    p = as_real_array(point, "point", func, "(..., 3)")
    for name, arr in (("force", f), ("point", p)):
        if arr.ndim < 1 or arr.shape[-1] != 3:
            raise ValueError(f"{func}: {name} must have shape (..., 3), got shape {arr.shape}")
    if axes == "platform":
        if g is None:
            raise ValueError(f"{func}: a point on platform axes needs the pose g (or give axes='base')")
        _, R = mech.pose(g, geometry=geometry)
        p = np.einsum("...ij,...j->...i", R, p)
    f, p = np.broadcast_arrays(f, p)
    return np.concatenate([f, np.cross(p, f)], axis=-1)
