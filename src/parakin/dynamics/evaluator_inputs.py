"""Rigid-body inverse dynamics: what the generated evaluators need besides the motion.

The evaluators ``inverse_dynamics`` and ``dynamics_regressor`` are derived in
``derive/dynamics.py`` (body twists and accelerators from the limb joint rates
and accelerations, Eqs. 8, 13, 20; the Newton-Euler wrench of every body;
generalized forces by virtual work through J^+ and J_i^LP) and called like
every other evaluator (:data:`parakin.core.evaluator_table.EVALUATORS`,
``Mechanism.evaluate``).  This module supplies their other inputs -- the
inputs shared by the batch (inertial parameters, gravity), the external wrench
-- and :func:`wrench_at_point`; the public methods are in
:class:`parakin.dynamics.methods.DynamicsMethods`.

Conventions: SI units; wrenches ``(f [N]; m [N m])`` with the moment about
O', on base axes; gravity [m/s^2] on base axes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.dynamics.inertia import inertial_parameters, plausible
from parakin.inputs import real_array
from parakin.results import Dynamics
from parakin.runtime import evaluators as ev

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["Dynamics", "shared_inputs", "wrench_inputs", "wrench_at_point"]


def _gravity(mech, func: str, gravity: ArrayLike | None) -> np.ndarray:
    if gravity is None:
        return np.array(mech.spec.gravity, dtype=float)
    grav = real_array(gravity, "gravity", func, (3,), batched=False, hint=" [m/s^2, base axes]")
    plausible("gravity", grav, f"{func}: gravity")
    return grav


def _require_bodies(mech, func: str, evaluator: str | None = None) -> None:
    """A one-line error unless the description has bodies and its generated ``evaluator`` (default ``func``)."""
    if not mech.spec.bodies or (evaluator or func) not in ev.manifest(mech.key)["signatures"]:
        raise ValueError(f"{func}: {mech.name} declares no bodies ([platform] and [[limbs.bodies]] in its "
                         "description), so it has no dynamics")


def shared_inputs(mech: MechanismLike, func: str, inertia: Any = None, gravity: ArrayLike | None = None,
                  with_inertia: bool = True, evaluator: str | None = None) -> Callable[[dict], dict]:
    """The inputs shared by the whole batch, checked.

    Parameters
    ----------
    mech : MechanismLike
        A mechanism whose description declares bodies.
    func : str
        The public function (for messages).
    inertia : see :meth:`parakin.mechanism.Mechanism.inertial_parameters`
        Default: the description's values.
    gravity : array_like, shape (3,), optional
        [m/s^2] on base axes; default the description's.
    with_inertia : bool
        Whether the evaluator takes the inertial parameters (the regressor does not).
    evaluator : str, optional
        The generated evaluator the inputs are for (default ``func``).

    Returns
    -------
    callable
        ``geometry dict -> {"inertia": pi, "gravity": g}`` (pi depends on the geometry).

    Raises
    ------
    ValueError
        No bodies, or bad gravity (a component beyond 1e3 m/s^2, 100 g:
        :data:`parakin.dynamics.inertia.PLAUSIBLE`); :class:`parakin.dynamics.inertia.InertiaError`
        later for bad inertia.
    """
    _require_bodies(mech, func, evaluator or func)
    grav = _gravity(mech, func, gravity)
    if not with_inertia:
        return lambda geo: {"gravity": grav}
    return lambda geo: {"inertia": _cached_inertia(mech, geo, inertia), "gravity": grav}


_INERTIA_CACHE_SIZE = 64


def _cached_inertia(mech: MechanismLike, geo: dict, inertia: Any) -> np.ndarray:
    """:func:`parakin.dynamics.inertia.inertial_parameters`, remembered per mechanism for the description's
    values (per geometry) and for a given pi array (per its bytes): evaluating the description's
    expressions and checking every body (eigenvalues) costs ~1 ms, a call at one pose ~10 us.
    Dicts and files are evaluated each time (they may change).  The array is read-only."""
    if inertia is None:
        key = ("description", tuple(geo.values()))
    elif type(inertia) is np.ndarray and inertia.dtype == np.float64:
        key = ("pi", inertia.shape, inertia.tobytes())
    else:
        return inertial_parameters(mech.spec, geo, inertia)
    cache = mech.inertia_cache
    pi = cache.get(key)
    if pi is None:
        pi = inertial_parameters(mech.spec, geo, inertia)
        if pi is inertia:  # (never share the caller's array)
            pi = pi.copy()
        pi.flags.writeable = False
        if len(cache) >= _INERTIA_CACHE_SIZE:
            cache.clear()
        cache[key] = pi
    return pi


def wrench_inputs(func: str, wrench: ArrayLike | None) -> dict:
    """The external wrench as the evaluator's two batched 3-vector inputs.

    Parameters
    ----------
    func : str
        The public function (for messages).
    wrench : array_like, shape (..., 6), optional
        ``(f [N]; m [N m])`` on the platform, moment about O', base axes.

    Returns
    -------
    dict
        ``wrench_force``, ``wrench_moment`` (..., 3) each, or empty for None
        (the evaluator then gets zeros: gcc vectorizes the kernel only with the
        wrench as two 3-vector ports).

    Raises
    ------
    ValueError
        Bad shape or values; a force component beyond 1e7 N or a moment component beyond
        1e9 N m (:data:`parakin.dynamics.inertia.PLAUSIBLE`).
    """
    if wrench is None:
        return {}
    w = real_array(wrench, "wrench", func, (6,))
    plausible("force", w[..., :3], f"{func}: wrench (force part)")
    plausible("moment", w[..., 3:], f"{func}: wrench (moment part, about O')")
    return {"wrench_force": w[..., :3], "wrench_moment": w[..., 3:]}


def wrench_at_point(mech: MechanismLike, force: ArrayLike, point: ArrayLike, *, g: ArrayLike | None = None,
                    axes: str = "platform", geometry: Any = None) -> np.ndarray:
    """The wrench at O' of a force at a point (see :meth:`DynamicsMethods.wrench_at_point`).

    Parameters
    ----------
    mech : MechanismLike
        The mechanism (its pose rotates a point given on platform axes).
    force, point, g, axes, geometry
        As :meth:`parakin.dynamics.methods.DynamicsMethods.wrench_at_point`.

    Returns
    -------
    wrench : ndarray, shape (..., 6)
        ``(f; p x f)``, p the point on base axes.
    """
    func = "wrench_at_point"
    if axes not in ("platform", "base"):
        raise ValueError(f"{func}: axes must be 'platform' or 'base', got {axes!r}")
    f = real_array(force, "force", func, (3,))
    p = real_array(point, "point", func, (3,))
    plausible("force", f, f"{func}: force")
    plausible("point", p, f"{func}: point")
    if axes == "platform":
        if g is None:
            raise ValueError(f"{func}: a point on platform axes needs the pose g (or give axes='base')")
        _, R = mech.pose(g, geometry=geometry)
        p = np.einsum("...ij,...j->...i", R, p)
    f, p = np.broadcast_arrays(f, p)
    return np.concatenate([f, np.cross(p, f)], axis=-1)
