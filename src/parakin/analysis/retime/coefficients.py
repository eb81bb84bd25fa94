"""The path's coefficients along the grid of s: the actuator positions and their first two
derivatives by s (the rate and acceleration limits), and the second-order form of the
actuator forces and motor torques (their limits)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.analysis.retime.loads import wrench_at
from parakin.errors import JointLimitError, SingularConfigurationError, UnreachablePoseError
from parakin.runtime.evaluators import DEFAULT_BACKEND


@dataclass(frozen=True)
class PathCoefficients:
    """Actuator-space path coefficients at the grid points, each (N+1, f).

    Attributes
    ----------
    s, g, g1, g2, q1, q2 : ndarray
        The grid (N+1,), the path and its derivatives g', g'' (N+1, n_g), and
        q' = J_q g', q'' = J_q g'' + g'^T H_q g' (N+1, f).
    """

    s: np.ndarray       # (N+1,)
    g: np.ndarray       # (N+1, n_g)
    g1: np.ndarray      # g'  (N+1, n_g)
    g2: np.ndarray      # g'' (N+1, n_g)
    q: np.ndarray       # q(s)  [m or rad]
    q1: np.ndarray      # q'(s)  = J_q g'
    q2: np.ndarray      # q''(s) = J_q g'' + g'^T H_q g'


def _path_error(exc, s, what):
    """The same typed error, saying which grid point of the path is bad."""
    k = exc.samples[0] if getattr(exc, "samples", None) is not None and len(exc.samples) else None
    where = f" at s = {s[k]:.6g} (grid point {k})" if k is not None else ""
    msg = f"retime: path {what}{where}: {exc}"
    if isinstance(exc, UnreachablePoseError):
        return UnreachablePoseError(msg, samples=exc.samples, limbs=exc.limbs)
    if isinstance(exc, JointLimitError):
        return JointLimitError(msg, samples=exc.samples, limits=exc.limits)
    return SingularConfigurationError(msg, samples=exc.samples)


def path_coefficients(mechanism: Any, path: Any, s: ArrayLike, *, geometry: Any = None,
                      backend: str = DEFAULT_BACKEND, limits: Any = None) -> PathCoefficients:
    """q, q', q'' of a geometric path at the grid ``s``, through the public Mechanism API.

    Parameters
    ----------
    mechanism : Mechanism
    path : GeometricPath or callable ``s -> (g, g', g'')``
    s : ndarray, shape (N+1,)
        Grid in [0, 1].
    geometry, backend, limits : see :mod:`parakin.mechanism`.

    Returns
    -------
    PathCoefficients

    Raises
    ------
    UnreachablePoseError, SingularConfigurationError, JointLimitError
        The path passes through an unreachable or singular pose, or beyond a joint limit
        (message: where in s).
    """
    g, g1, g2 = path(s)
    try:
        q = mechanism.inverse_kinematics(g, geometry=geometry, backend=backend, limits=limits)
        q1 = mechanism.inverse_velocity(g, g1, geometry=geometry, backend=backend, limits=limits)
        q2 = mechanism.inverse_acceleration(g, g1, g2, geometry=geometry, backend=backend, limits=limits)
    except UnreachablePoseError as exc:
        raise _path_error(exc, s, "leaves the workspace") from None
    except JointLimitError as exc:
        raise _path_error(exc, s, "crosses a joint limit") from None
    except SingularConfigurationError as exc:
        raise _path_error(exc, s, "passes through a singularity") from None
    return PathCoefficients(s, g, g1, g2, q, q1, q2)


def force_coefficients(force: Callable, g: np.ndarray, g1: np.ndarray,
                       g2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Second-order form of actuator forces along a path: ``force = a u + b x + c``.

    With ``force(g, g_dot, g_ddot) = M(g) g_ddot + C(g, g_dot) + G(g)`` (C
    quadratic in g_dot), ``g_dot = g' s_dot`` and ``g_ddot = g' u + g'' x``
    give ``force = M g' u + (M g'' + C(g, g')) x + G``, hence
    ``c = force(g, 0, 0)``, ``a = force(g, 0, g') - c``, ``b = force(g, g', g'') - c``.

    Parameters
    ----------
    force : callable ``(g, g_dot, g_ddot) -> (..., f)``
        Actuator forces of a motion [N or N m].
    g, g1, g2 : ndarray, shape (N+1, n_g)
        The path and its derivatives at the grid points.

    Returns
    -------
    a, b, c : ndarray, shape (N+1, f)
    """
    zero = np.zeros_like(g)
    c = _force_array(force(g, zero, zero), g.shape[0])
    a = _force_array(force(g, zero, g1), g.shape[0]) - c
    b = _force_array(force(g, g1, g2), g.shape[0]) - c
    return a, b, c


def _force_array(value, n):
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != n:
        raise ValueError(f"retime: force(g, g_dot, g_ddot) must return shape ({n}, f) for {n} grid points, "
                         f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("retime: force(g, g_dot, g_ddot) returned NaN or infinite values")
    return arr



def _check_moving(coef: PathCoefficients, s: np.ndarray) -> None:
    """Refuse a path that does not move the actuators, or stops at a grid point (all q' = 0)."""
    moving = np.abs(coef.q1).max(axis=1)
    size = max(moving.max(), np.abs(coef.q).max(), 1e-300)  # what "zero" is relative to
    if moving.max() <= 1e-12 * size and np.ptp(coef.q, axis=0).max() <= 1e-12 * size:
        raise ValueError("retime: the path has zero length (the actuators do not move)")
    if np.any(moving <= 1e-12 * size):
        k = int(np.flatnonzero(moving <= 1e-12 * size)[0])
        raise ValueError(f"retime: the path stops at s = {s[k]:.6g} (grid point {k}: q' = 0 for every actuator); "
                         "parametrize it so that it moves at every s (e.g. by chord length)")


def _default_force(mechanism, inertia, gravity, wrench, geometry, backend, limits=None):
    dyn = getattr(mechanism, "inverse_dynamics", None)
    if dyn is None:
        raise ValueError(f"retime: force_max needs the dynamics of {mechanism.name} (Mechanism.inverse_dynamics), "
                         "which this parakin does not have; pass force=callable(g, g_dot, g_ddot) "
                         "returning (..., f) forces")

    kw = {} if limits is None else {"limits": limits}  # (a mechanism-like object may not take limits)

    def force(g, g_dot, g_ddot):  # (a wrench that turns with the platform: W(g) at every grid point)
        return dyn(g, g_dot, g_ddot, inertia=inertia, gravity=gravity, wrench=wrench_at(mechanism, wrench, g, geometry),
                   geometry=geometry, backend=backend, **kw).force

    return force


def _load_coefficients(coef: PathCoefficients, s: np.ndarray, lim, force) -> tuple:
    """``(force_abc, torque_abc)`` along the grid: the forces' ``(a, b, c)`` (None without force
    or motor torque limits) and, with motor torque limits, ``(a, b, c, limit)`` of the motoring
    and the generating branch (empty without).  ``lim``: the :class:`~.options._Limits`;
    ``force``: the forces' callable (None without those limits).  Refuses limits below the
    static forces or torques somewhere on the path."""
    f = coef.q1.shape[1]
    f_max, tau_max, trans = lim.f_max, lim.tau_max, lim.trans
    force_abc = None
    if f_max is not None or tau_max is not None:
        force_abc = force_coefficients(force, coef.g, coef.g1, coef.g2)
        if force_abc[0].shape[1] != f:
            raise ValueError(f"retime: force must return {f} actuator forces per sample, got {force_abc[0].shape[1]}")
    if f_max is not None:
        static = np.abs(force_abc[2]) / f_max
        if static.max() >= 1:
            k = int(np.argmax(static.max(axis=1)))
            raise ValueError(f"retime: force_max is below the static force at s = {s[k]:.6g} (grid point {k}): "
                             f"no motion can start or hold there")
    torque_abc = []
    if tau_max is not None:
        k_t = np.array([t.k for t in trans])
        J_t = np.array([t.rotor_inertia for t in trans])
        eta = np.array([t.efficiency for t in trans])
        a, b, c = force_abc
        for gain in (k_t / eta, eta * k_t):  # motoring, generating
            torque_abc.append((J_t / k_t * coef.q1 + gain * a, J_t / k_t * coef.q2 + gain * b, gain * c, tau_max))
        static = np.abs(torque_abc[0][2]) / tau_max
        if static.max() >= 1:
            k = int(np.argmax(static.max(axis=1)))
            raise ValueError(f"retime: motor_torque_max is below the static motor torque at s = {s[k]:.6g} "
                             f"(grid point {k}): no motion can start or hold there")
    return force_abc, torque_abc


def _coefficients(mech, gpath, s, lim, force, inertia, gravity, wrench, geometry, backend, limits) -> tuple:
    """``(coef, force_abc, torque_abc)`` of the path ``gpath`` on the grid ``s`` under the limits
    ``lim`` (see :func:`_load_coefficients`), the forces from ``force`` or else the mechanism's
    inverse dynamics with ``inertia``, ``gravity`` and ``wrench``."""
    coef = path_coefficients(mech, gpath, s, geometry=geometry, backend=backend, limits=limits)
    _check_moving(coef, s)
    fn = None
    if lim.f_max is not None or lim.tau_max is not None:
        fn = force if force is not None else _default_force(mech, inertia, gravity, wrench, geometry, backend, limits)
    return (coef, *_load_coefficients(coef, s, lim, fn))
