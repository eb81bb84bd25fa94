"""Time-optimal retiming of a geometric path under actuator limits (TOPP-RA, issue 16).

Given a path g(s), s in [0, 1], in a mechanism's generalized coordinates,
:func:`retime` finds the fastest motion s(t) along it, from rest to rest,
such that every actuator respects its rate, acceleration and (optionally)
force limits.  parakin evaluates, batched on one backend, the path
coefficients in actuator space on a grid of s (chain rule, paper Eqs. 6, 18):

* ``q(s)   = q(g(s))``                                 (inverse kinematics)
* ``q'(s)  = J_q g'``                                  (``inverse_velocity(g, g')``)
* ``q''(s) = J_q g'' + g'^T H_q g'``                   (``inverse_acceleration(g, g', g'')``)

so that along s(t), with ``x = s_dot^2`` and ``u = s_ddot``,
``q_dot = q' s_dot`` and ``q_ddot = q' u + q'' x``.  The limits become the
canonical linear constraints of TOPP-RA (Pham & Pham, "A new approach to
time-optimal path parameterization based on reachability analysis", IEEE
T-RO 2018) -- ``x <= min_i (q_dot_max_i / |q'_i|)^2`` and
``|q' u + q'' x| <= q_ddot_max`` -- handed to the package ``toppra`` as
constraint objects that return the precomputed arrays; toppra's reachability
analysis (backward controllable sets, greedy forward pass) does the rest.

Actuator forces, ``force(g, g_dot, g_ddot) = M(g) g_ddot + C(g, g_dot) + G(g)``
with C quadratic in g_dot, are second-order along the path:
``force = a(s) u + b(s) x + c(s)`` with ``c = force(g, 0, 0)``,
``a = force(g, 0, g') - c`` and ``b = force(g, g', g'') - c``.

Needs the ``retime`` extra (``pip install 'parakin[retime]'``: toppra, SciPy).
Units: SI (m or rad for q, s); s is dimensionless.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.dynamics.motor import Transmission
from parakin.errors import JointLimitError, SingularConfigurationError, UnreachablePoseError
from parakin.mechanism import Mechanism, get

__all__ = [
    "RetimeResult",
    "PathCoefficients",
    "GeometricPath",
    "retime",
    "path_coefficients",
    "force_coefficients",
    "sprint_z3_path",
    "chord_parameter",
    "path_from_samples",
]

ACTIVE_TOL = 1e-6
"""A limit is *active* at a grid point when its value is within this fraction of it."""

# toppra's stage-wise solver bounds x = s_dot^2 and u = s_ddot by 1e4
# (toppra.constants.MAXX, MAXU); a solution reaching a good fraction of that is
# clipped by the solver, not by the limits.
_TOPPRA_MAX = 1e4


def _toppra():
    try:
        import toppra
        import toppra.algorithm
        import toppra.constraint
    except ImportError:
        raise ImportError("retime needs toppra: pip install 'parakin[retime]'") from None
    return toppra


# --- the geometric path --------------------------------------------------------------
class GeometricPath:
    """A path g(s), s in [0, 1], with its first two derivatives.

    Parameters
    ----------
    path : array_like (m, n_g), tuple (s, G) or callable
        Samples of g at uniformly spaced s in [0, 1] (m >= 4), or samples
        ``G`` (m, n_g) at strictly increasing ``s`` (m,) from 0 to 1; both are
        interpolated by a C2 cubic spline with not-a-knot end conditions
        (``scipy.interpolate.CubicSpline``: error O(h^4) in g, O(h^3) in g',
        O(h^2) in g'' for smooth data, h the sample spacing).  Or a callable
        ``path(s) -> (g, g', g'')`` taking an array s (k,) and returning three
        arrays (k, n_g) (units of g per unit s and per unit s^2).
    n_g : int
        Number of generalized coordinates.
    """

    def __init__(self, path: Any, n_g: int) -> None:
        self.n_g = n_g
        if callable(path):
            self._func = path
            self.kind = "callable"
            return
        if isinstance(path, tuple) and len(path) == 2:
            s = _real(path[0], "path s", 1)
            G = _real(path[1], "path samples", 2)
        else:
            G = _real(path, "path", 2)
            s = np.linspace(0.0, 1.0, G.shape[0]) if G.ndim == 2 else None
        if G.shape[1] != n_g:
            raise ValueError(f"retime: path samples must have shape (m, {n_g}) (one column per coordinate), "
                             f"got {G.shape}")
        if G.shape[0] < 4:
            raise ValueError(f"retime: path needs at least 4 samples for its cubic spline, got {G.shape[0]}")
        if s.shape != (G.shape[0],):
            raise ValueError(f"retime: path s must have shape ({G.shape[0]},) like its samples, got {s.shape}")
        if s[0] != 0.0 or s[-1] != 1.0 or not np.all(np.diff(s) > 0):
            raise ValueError("retime: path s must increase strictly from 0 to 1")
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(s, G, axis=0, bc_type="not-a-knot")
        d1, d2 = spline.derivative(1), spline.derivative(2)
        self._func = lambda ss: (spline(ss), d1(ss), d2(ss))
        self.kind = "spline"

    def __call__(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g, g', g'') at the path parameters ``s`` (k,), each (k, n_g)."""
        s = np.asarray(s, dtype=float)
        out = self._func(s)
        if not (isinstance(out, (tuple, list)) and len(out) == 3):
            raise ValueError("retime: a callable path must return (g, g', g'')")
        res = []
        for name, arr in zip(("g", "g'", "g''"), out):
            try:
                arr = np.asarray(arr, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"retime: path {name} is not a real array") from None
            if arr.shape != s.shape + (self.n_g,):
                raise ValueError(f"retime: path {name} must have shape {s.shape + (self.n_g,)} for s of shape "
                                 f"{s.shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"retime: path {name} has NaN or infinite values")
            res.append(arr)
        return tuple(res)


def _real(value, name, ndim):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"retime: {name} must be a real array") from None
    if arr.ndim != ndim:
        raise ValueError(f"retime: {name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"retime: {name} has NaN or infinite values")
    return arr


def sprint_z3_path(psi_total: float = 2 * math.pi, theta: float = math.radians(40),
                   z: float = 0.645) -> Callable[[ArrayLike], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The paper's precession as a geometric path: ``g(s) = (psi_total s, theta, z)``.

    Parameters
    ----------
    psi_total : float
        Precession over the path [rad] (default one turn).
    theta : float
        Nutation [rad] (default 40 deg).
    z : float
        Height of O' [m].

    Returns
    -------
    callable
        ``s -> (g, g', g'')`` for s of any shape (...), each (..., 3); exact:
        g' = (psi_total, 0, 0), g'' = 0.
    """
    def path(s):
        s = np.asarray(s, dtype=float)
        g = np.stack([psi_total * s, np.full_like(s, theta), np.full_like(s, z)], axis=-1)
        d1 = np.zeros_like(g)
        d1[..., 0] = psi_total
        return g, d1, np.zeros_like(g)

    return path


def chord_parameter(q: ArrayLike) -> np.ndarray:
    """Cumulative chord length of actuator-space samples, normalized to [0, 1].

    Parameters
    ----------
    q : ndarray, shape (m, f)
        Actuator positions along a path [m or rad].

    Returns
    -------
    s : ndarray, shape (m,)
        Non-decreasing, s[0] = 0, s[-1] = 1.

    Raises
    ------
    ValueError
        If the path does not move the actuators (zero length).
    """
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    total = steps.sum()
    if not total > 0:
        raise ValueError("retime: the path has zero length (the actuators do not move)")
    return np.concatenate([[0.0], np.cumsum(steps) / total])


def path_from_samples(mechanism: Any, G: ArrayLike, *, geometry: Any = None,
                      backend: str = "c", limits: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """A geometric path ``(s, G)`` from pose samples, parametrized by actuator chord length.

    The samples of a timed trajectory (e.g. a CSV file) rest at its ends and
    may dwell: uniform s would make g'(s) vanish there.  Here s is the
    cumulative chord length of q(G) (:func:`chord_parameter`); samples less
    than 1e-9 of the length after the previous kept one are dropped (a rest),
    the last sample is kept.

    Parameters
    ----------
    mechanism : Mechanism
    G : array_like, shape (m, n_g)
        Pose samples in order along the path.
    geometry, backend, limits : see :mod:`parakin.mechanism`.

    Returns
    -------
    s : ndarray, shape (k,), strictly increasing from 0 to 1
    G : ndarray, shape (k, n_g), the kept samples

    Raises
    ------
    ValueError
        Zero length, bad shape; UnreachablePoseError / SingularConfigurationError
        for a sample outside the workspace.
    """
    G = _real(G, "path samples", 2)
    q = mechanism.inverse_kinematics(G, geometry=geometry, backend=backend, limits=limits)
    s = chord_parameter(q)
    keep = [0]
    for j in range(1, len(s)):
        if s[j] - s[keep[-1]] > 1e-9:
            keep.append(j)
    keep[-1] = len(s) - 1
    s_keep = s[keep]
    s_keep[-1] = 1.0
    return s_keep, G[keep]


# --- coefficients along the grid -------------------------------------------------------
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
                      backend: str = "c", limits: Any = None) -> PathCoefficients:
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


# --- toppra glue ---------------------------------------------------------------------------
def _constraints(coef: PathCoefficients, scale, v_max, a_max, force_abc, f_max, torque_abc=()):
    """toppra constraint objects returning the precomputed arrays at the grid points.

    toppra works on sigma = scale * s (see :func:`retime`): derivatives by sigma
    are those by s divided by scale (first order) and scale^2 (second order)."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    grid = coef.s * scale

    class Precomputed(LinearConstraint):
        """``a u + b x + c`` in ``{v : F v <= h}`` and ``xbound`` at the grid points, precomputed.

        Interpolation discretization (toppra's default for its joint
        accelerations): the limits hold at s_i with (x_i, u_i) and at s_{i+1}
        with (x_i + 2 ds u_i, u_i), i.e. for the acceleration arriving at and
        leaving every grid point."""

        def __init__(self, dof, a=None, b=None, c=None, F=None, h=None, xbound=None):
            super().__init__()
            self.dof = dof
            self._params = (a, b, c, F, h, xbound)
            if a is not None:
                self.identical = True
                self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            a, b, c, F, h, xbound = self._params
            if len(gridpoints) != len(grid) or not np.array_equal(gridpoints, grid):
                raise ValueError("retime: toppra asked for another grid than the precomputed one")
            if a is None:
                return None, None, None, None, None, None, xbound
            return canlinear_colloc_to_interpolate(a, b, c, F, h, xbound, None, gridpoints, identical=True)

    f = coef.q1.shape[1]
    eye = np.vstack([np.eye(f), -np.eye(f)])
    n = len(coef.s)
    xbound = np.column_stack([np.zeros(n), _velocity_bound(coef.q1, v_max) * scale**2])
    out = [Precomputed(f, xbound=xbound),
           Precomputed(f, coef.q1 / scale, coef.q2 / scale**2, np.zeros_like(coef.q1), eye,
                       np.concatenate([a_max, a_max]))]
    if force_abc is not None and f_max is not None:
        a, b, c = force_abc
        out.append(Precomputed(f, a / scale, b / scale**2, c, eye, np.concatenate([f_max, f_max])))
    for a, b, c, lim in torque_abc:  # motor torques, one linear form per efficiency branch
        out.append(Precomputed(f, a / scale, b / scale**2, c, eye, np.concatenate([lim, lim])))
    return out, grid


def _velocity_bound(q1, v_max):
    """Largest x = s_dot^2 with |q'_i| s_dot <= v_i for every actuator, (N+1,)."""
    return 1.0 / (np.abs(q1) / v_max).max(axis=1) ** 2


class _ToppraPath:
    """The geometric path seen by toppra (only its interval and dof are used:
    the constraints are precomputed)."""

    def __init__(self, path, n_g, scale):
        self._path, self._n_g, self._scale = path, n_g, scale

    def __call__(self, sigma, order=0):
        return self._path(np.atleast_1d(sigma) / self._scale)[order] / self._scale**order

    @property
    def dof(self):
        return self._n_g

    @property
    def path_interval(self):
        return np.array([0.0, self._scale])

    @property
    def waypoints(self):
        return None


# --- the result ------------------------------------------------------------------------------
@dataclass(frozen=True)
class RetimeResult:
    """A time-optimal motion along a path (see :func:`retime`).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (every ``dt`` and at ``duration``) [s].
    g, g_dot, g_ddot : ndarray, shape (n, n_g)
        The motion at those times [coordinate units, per s, per s^2].
    s_t : ndarray, shape (n,)
        The path parameter at those times.
    duration : float
        The motion's duration [s].
    s, s_dot : ndarray, shape (N+1,)
        Grid and the solution's path rate there [1/s].
    s_ddot : ndarray, shape (N,)
        Path acceleration [1/s^2], constant on each interval [s_i, s_{i+1}].
    t_grid : ndarray, shape (N+1,)
        Time at the grid points [s].
    s_dot_max : ndarray, shape (N+1,)
        The maximum-velocity curve: largest s_dot at which some s_ddot satisfies every limit.
    s_dot_controllable : ndarray, shape (N+1,)
        Upper end of TOPP-RA's controllable sets: largest s_dot from which the path can still end at rest.
    q_dot_ratio, q_ddot_ratio : ndarray, shape (N+1, f)
        ``|q_dot| / q_dot_max`` and ``|q_ddot| / q_ddot_max`` (the larger of the accelerations arriving
        at and leaving the point).
    force_ratio : ndarray, shape (N+1, f), or None
        Likewise for the forces (None without force limits).
    motor_torque_ratio : ndarray, shape (N+1, f), or None
        The larger of the two efficiency branches' motor torques (see :func:`retime`) over the limit
        (None without motor torque limits).
    active : ndarray of str, shape (N+1,)
        The limit with the largest fraction where it is within :data:`ACTIVE_TOL` of 1
        (``'q2_dot'``, ``'q1_ddot'``, ``'f3'``, ``'tau1'`` for motor 1's torque), else ``''``.
    coefficients : PathCoefficients
        The path's actuator-space coefficients on the grid.
    limits : dict
        The limits used.
    timings : dict
        Seconds spent: ``coefficients``, ``toppra``, ``sampling``, ``max_velocity_curve``.
    """

    t: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    g_ddot: np.ndarray
    s_t: np.ndarray
    duration: float
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    t_grid: np.ndarray
    s_dot_max: np.ndarray
    s_dot_controllable: np.ndarray
    q_dot_ratio: np.ndarray
    q_ddot_ratio: np.ndarray
    force_ratio: np.ndarray | None
    active: np.ndarray
    coefficients: PathCoefficients
    limits: dict
    timings: dict = field(default_factory=dict)
    motor_torque_ratio: np.ndarray | None = None


def _limit(value, name, f, unit, allow_none=False):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or isinstance(value, str):
        raise ValueError(f"retime: {name} must be positive numbers [{unit}] (a scalar or one per actuator), "
                         f"got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"retime: {name} must be positive numbers [{unit}], got {value!r}") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != f):
        raise ValueError(f"retime: {name} must be a scalar or have shape ({f},) (one per actuator), "
                         f"got shape {arr.shape}")
    arr = np.broadcast_to(arr, (f,)).copy()
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"retime: {name} must be positive and finite [{unit}], got {value!r}")
    return arr


def _default_force(mechanism, inertia, gravity, wrench, geometry, backend, limits=None):
    dyn = getattr(mechanism, "inverse_dynamics", None)
    if dyn is None:
        raise ValueError(f"retime: force_max needs the dynamics of {mechanism.name} (Mechanism.inverse_dynamics, "
                         "issue 13), which this parakin does not have; pass force=callable(g, g_dot, g_ddot) "
                         "returning (..., f) forces")

    kw = {} if limits is None else {"limits": limits}  # (a mechanism-like object may not take limits)

    def force(g, g_dot, g_ddot):
        return dyn(g, g_dot, g_ddot, inertia=inertia, gravity=gravity, wrench=wrench, geometry=geometry,
                   backend=backend, **kw).force

    return force


def retime(mechanism: Any, path: Any, *, q_dot_max: ArrayLike, q_ddot_max: ArrayLike,
           force_max: ArrayLike | None = None, motor_torque_max: ArrayLike | None = None,
           motor_speed_max: ArrayLike | None = None, gridpoints: int = 1000, dt: float = 1e-3,
           geometry: Any = None, inertia: Any = None, gravity: ArrayLike = (0, 0, -9.81),
           wrench: ArrayLike | None = None, backend: str = "c", force: Callable | None = None,
           transmission: Any = None, limits: Any = None) -> RetimeResult:
    """Time-optimal rest-to-rest motion along a geometric path under actuator limits (TOPP-RA).

    Parameters
    ----------
    mechanism : Mechanism or str
        A :class:`parakin.mechanism.Mechanism` or a built-in name / description file.
    path : array_like (m, n_g), tuple (s, G) or callable
        The geometric path g(s), s in [0, 1] (see :class:`GeometricPath`:
        samples are interpolated by a C2 not-a-knot cubic spline; a callable
        returns (g, g', g'') for an array of s).  Its own timing, if any, is
        irrelevant: only the geometry counts.
    q_dot_max, q_ddot_max : float or array_like (f,)
        Actuator rate and acceleration limits, |q_dot_i| <= q_dot_max_i
        [m/s or rad/s], |q_ddot_i| <= q_ddot_max_i [m/s^2 or rad/s^2].
    force_max : float or array_like (f,), optional
        Actuator force limits |force_i| <= force_max_i [N or N m], from
        ``force`` or, by default, ``mechanism.inverse_dynamics(...).force``
        with ``inertia``, ``gravity`` [m/s^2] and ``wrench`` (issue 13).
    motor_torque_max, motor_speed_max : float or array_like (f,), optional
        Motor limits [N m], [rpm] through ``transmission`` (required with
        them).  The speed limit is the rate limit ``q_dot_max = n_max 2 pi k /
        60`` (k = lead / (2 pi ratio), :mod:`parakin.dynamics.motor`), the smaller of the
        two applies.  The motor torque ``J_rotor q_ddot / k + k F / eta``
        (motoring) or ``... + eta k F`` (generating) is limited on both
        branches, both linear in (s_ddot, s_dot^2): conservative, since the
        actual torque is one of them (where the branch the motion takes is the
        smaller one, the optimum is slightly slower than necessary).  Forces F
        as for ``force_max``.
    transmission : parakin.dynamics.motor.Transmission or sequence of f, optional
        The actuators' transmissions, for the motor limits.
    gridpoints : int
        Number of grid points N+1 in s (uniform), >= 10.
    dt : float
        Sampling period of the returned trajectory [s].
    geometry, backend : see :mod:`parakin.mechanism` (default backend 'c').
    limits : None, False, dict or array_like, optional
        The joint limits the path must respect (None: the description's; False: none), as for
        the Mechanism methods; a path beyond one raises JointLimitError naming where in s.
    force : callable ``(g, g_dot, g_ddot) -> (..., f)``, optional
        Actuator forces of a motion (quadratic in g_dot), replacing the
        mechanism's inverse dynamics.

    Returns
    -------
    RetimeResult

    Raises
    ------
    ValueError
        Bad limits, shapes, grid or dt; a path of zero length or that stops
        (all q' = 0 at a grid point); force_max without dynamics; motor limits.
        No feasible motion (force limits too close to the static forces).
    UnreachablePoseError, SingularConfigurationError, JointLimitError
        The path leaves the workspace, passes through a singularity or beyond a joint limit.

    Notes
    -----
    Discretization: the limits are imposed at the grid points (for the
    accelerations arriving at and leaving each point); between them, where
    s_ddot is constant and s_dot^2 linear in s, they can be exceeded by
    O(1/N): by at most L ds / 2, L the largest slope of the limited quantity
    along s (measured on the Sprint Z3 path at N = 1000: rates within 0.1 %,
    accelerations within 5 % of their limits between grid points).
    """
    mech = mechanism if isinstance(mechanism, Mechanism) else get(mechanism)
    f, n_g = mech.f, len(mech.coordinates)
    trans = None
    if motor_torque_max is not None or motor_speed_max is not None:
        which = "motor_torque_max" if motor_torque_max is not None else "motor_speed_max"
        if transmission is None:
            raise ValueError(f"retime: {which} needs a transmission (transmission=parakin.dynamics.motor.Transmission(lead, "
                             "ratio, efficiency, rotor_inertia), one or one per actuator)")
        trans = (transmission,) * f if isinstance(transmission, Transmission) else tuple(transmission)
        if len(trans) != f or not all(isinstance(t, Transmission) for t in trans):
            raise ValueError(f"retime: transmission must be one parakin.dynamics.motor.Transmission or {f} of them")
    elif transmission is not None:
        raise ValueError("retime: transmission applies only with motor_torque_max or motor_speed_max")
    v_max = _limit(q_dot_max, "q_dot_max", f, "m/s or rad/s")
    a_max = _limit(q_ddot_max, "q_ddot_max", f, "m/s^2 or rad/s^2")
    f_max = _limit(force_max, "force_max", f, "N or N m", allow_none=True)
    tau_max = _limit(motor_torque_max, "motor_torque_max", f, "N m", allow_none=True)
    n_max = _limit(motor_speed_max, "motor_speed_max", f, "rpm", allow_none=True)
    if n_max is not None:  # the motor speed limit as a rate limit of the actuator
        v_max = np.minimum(v_max, n_max * 2 * math.pi / 60 * np.array([t.k for t in trans]))
    if f_max is None and tau_max is None and (inertia is not None or wrench is not None or force is not None):
        raise ValueError("retime: inertia, wrench and force apply only with force_max or motor_torque_max")
    if isinstance(gridpoints, bool) or not isinstance(gridpoints, (int, np.integer)) or gridpoints < 10:
        raise ValueError(f"retime: gridpoints must be an integer >= 10, got {gridpoints!r}")
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"retime: dt must be a positive number of seconds, got {dt!r}")
    if backend not in ("numpy", "casadi", "c"):
        raise ValueError(f"retime: backend must be 'numpy', 'casadi' or 'c', got {backend!r}")
    toppra = _toppra()
    gpath = path if isinstance(path, GeometricPath) else GeometricPath(path, n_g)

    timings = {}
    t0 = time.perf_counter()
    s = np.linspace(0.0, 1.0, int(gridpoints))
    coef = path_coefficients(mech, gpath, s, geometry=geometry, backend=backend, limits=limits)
    moving = np.abs(coef.q1).max(axis=1)
    size = max(moving.max(), np.abs(coef.q).max(), 1e-300)  # what "zero" is relative to
    if moving.max() <= 1e-12 * size and np.ptp(coef.q, axis=0).max() <= 1e-12 * size:
        raise ValueError("retime: the path has zero length (the actuators do not move)")
    if np.any(moving <= 1e-12 * size):
        k = int(np.flatnonzero(moving <= 1e-12 * size)[0])
        raise ValueError(f"retime: the path stops at s = {s[k]:.6g} (grid point {k}: q' = 0 for every actuator); "
                         "parametrize it so that it moves at every s (e.g. by chord length)")
    force_abc = None
    if f_max is not None or tau_max is not None:
        fn = force if force is not None else _default_force(mech, inertia, gravity, wrench, geometry, backend,
                                                            limits)
        force_abc = force_coefficients(fn, coef.g, coef.g1, coef.g2)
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
    timings["coefficients"] = time.perf_counter() - t0

    # toppra works on sigma = scale * s.  Its solver bounds x and u by 1e4 (MAXX, MAXU),
    # and its forward pass lowers every x by 1e-8 (TINY) as a margin against round-off,
    # which is 1e-8 relative only when x is not small.  With X the largest x the rate
    # limits allow (an upper bound of the solution), x_sigma <= scale^2 X: the first
    # scale keeps x_sigma <= 100.  If u_sigma comes near its bound (acceleration limits
    # that do not bind within a grid step), the second is safe a priori:
    # |u_sigma| <= x_sigma_max / (2 dsigma) = scale X (N - 1) / 2 <= 2500.
    t0 = time.perf_counter()
    X = _velocity_bound(coef.q1, v_max).max()
    first = 10.0 / math.sqrt(X)
    safe = min(first, 0.25 * _TOPPRA_MAX / (X * (len(s) - 1) / 2))
    for scale in dict.fromkeys((first, safe)):
        constraints, grid = _constraints(coef, scale, v_max, a_max, force_abc, f_max, torque_abc)
        instance = toppra.algorithm.TOPPRA(constraints, _ToppraPath(gpath, n_g, scale), gridpoints=grid,
                                           solver_wrapper="seidel")
        sdd, sd, _, K = instance.compute_parameterization(0.0, 0.0, return_data=True)
        if sd is None or np.any(~np.isfinite(sd)):
            # from rest to rest with rate and acceleration limits this cannot happen; force
            # limits close to the static forces can leave no way to brake in time
            raise ValueError(f"retime: no motion along this path satisfies the limits (toppra: "
                             f"{instance.problem_data.return_code}); raise force_max")
        if np.abs(sdd).max() <= 0.5 * _TOPPRA_MAX:
            break
    else:  # pragma: no cover - excluded by the safe scale
        raise RuntimeError("retime: toppra's solution reaches its internal bound on s_ddot")
    timings["toppra"] = time.perf_counter() - t0
    sd = sd / scale
    x = sd**2
    s_dot_controllable = np.sqrt(np.maximum(K[:, 1], 0.0)) / scale

    t0 = time.perf_counter()
    ds = np.diff(s)
    u = (x[1:] - x[:-1]) / (2 * ds)            # the piecewise-constant s_ddot that joins the grid states
    t_grid = np.concatenate([[0.0], np.cumsum(2 * ds / (sd[1:] + sd[:-1]))])
    duration = float(t_grid[-1])
    n = int(math.floor(duration / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if duration - t[-1] > 1e-12:
        t = np.append(t, duration)
    i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(u) - 1)
    tau = t - t_grid[i]
    s_t = np.clip(s[i] + sd[i] * tau + 0.5 * u[i] * tau**2, 0.0, 1.0)
    sd_t = np.maximum(sd[i] + u[i] * tau, 0.0)
    s_t[-1], sd_t[-1] = 1.0, 0.0
    g, g1, g2 = gpath(s_t)
    g_dot = g1 * sd_t[:, None]
    g_ddot = g1 * u[i][:, None] + g2 * (sd_t**2)[:, None]
    timings["sampling"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    feasible = instance.compute_feasible_sets()
    s_dot_max = np.sqrt(np.maximum(feasible[:, 1], 0.0)) / scale
    timings["max_velocity_curve"] = time.perf_counter() - t0

    q_dot_ratio = np.abs(coef.q1) * sd[:, None] / v_max
    q_ddot_ratio = _accel_ratio(coef.q1, coef.q2, np.zeros_like(coef.q1), u, x, a_max)
    force_ratio = None if f_max is None else _accel_ratio(*force_abc, u, x, f_max)
    torque_ratio = None
    if torque_abc:
        torque_ratio = np.maximum(*(_accel_ratio(a, b, c, u, x, lim) for a, b, c, lim in torque_abc))
    active = _active(q_dot_ratio, q_ddot_ratio, force_ratio, torque_ratio)
    limits = {"q_dot_max": v_max, "q_ddot_max": a_max, "force_max": f_max, "motor_torque_max": tau_max,
              "motor_speed_max": n_max}
    return RetimeResult(t, g, g_dot, g_ddot, s_t, duration, s, sd, u, t_grid, s_dot_max, s_dot_controllable,
                        q_dot_ratio,
                        q_ddot_ratio, force_ratio, active, coef, limits, timings, torque_ratio)


def _accel_ratio(a, b, c, u, x, lim):
    """|a u + b x + c| / lim at the grid points, the larger with the arriving (u_{i-1})
    and the leaving (u_i) path acceleration."""
    u_out = np.append(u, u[-1])
    u_in = np.insert(u, 0, u[0])
    r_out = np.abs(a * u_out[:, None] + b * x[:, None] + c)
    r_in = np.abs(a * u_in[:, None] + b * x[:, None] + c)
    return np.maximum(r_out, r_in) / lim


def _active(*ratios_named):
    names, cols = [], []
    for kind, r in zip(("dot", "ddot", "force", "torque"), ratios_named, strict=False):
        if r is None:
            continue
        for j in range(r.shape[1]):
            names.append(f"f{j + 1}" if kind == "force" else f"tau{j + 1}" if kind == "torque" else f"q{j + 1}_{kind}")
            cols.append(r[:, j])
    R = np.column_stack(cols)
    best = np.argmax(R, axis=1)
    top = R[np.arange(len(R)), best]
    return np.where(top >= 1 - ACTIVE_TOL, np.array(names, dtype=object)[best], "")
