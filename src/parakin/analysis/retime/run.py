"""The time-optimal retiming itself: the options checked, the path's coefficients, toppra's
solution, and the motion sampled every ``dt`` from it."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin import budget
from parakin.analysis.retime.coefficients import _coefficients, path_coefficients
from parakin.analysis.retime.options import GRID_BYTES_PER_COLUMN, _prepare
from parakin.analysis.retime.result import RetimeResult, _ratios
from parakin.analysis.retime.solver import _solve
from parakin.runtime.evaluators import DEFAULT_BACKEND


def retime(mechanism: Any, path: Any, *, q_dot_max: ArrayLike, q_ddot_max: ArrayLike, force_max: ArrayLike | None = None,
           motor_torque_max: ArrayLike | None = None, motor_speed_max: ArrayLike | None = None, gridpoints: int = 1000,
           dt: float = 1e-3, geometry: Any = None, inertia: Any = None, gravity: ArrayLike = (0, 0, -9.81),
           wrench: ArrayLike | None = None, backend: str = DEFAULT_BACKEND, force: Callable | None = None, transmission: Any = None,
           limits: Any = None) -> RetimeResult:
    """Time-optimal rest-to-rest motion along a geometric path under actuator limits (TOPP-RA).

    Parameters
    ----------
    mechanism : Mechanism or str
        A :class:`parakin.mechanism.Mechanism` or a built-in name / description file.
    path : array_like (m, n_g), tuple (s, G) or callable
        The geometric path g(s), s in [0, 1] (see :class:`GeometricPath`: samples are interpolated by a C2
        not-a-knot cubic spline; a callable returns (g, g', g'') for an array of s).  Its own timing, if any,
        is irrelevant: only the geometry counts.
    q_dot_max, q_ddot_max : float or array_like (f,)
        Actuator rate and acceleration limits, |q_dot_i| <= q_dot_max_i [m/s or rad/s], |q_ddot_i| <=
        q_ddot_max_i [m/s^2 or rad/s^2].
    force_max : float or array_like (f,), optional
        Actuator force limits |force_i| <= force_max_i [N or N m], from ``force`` or, by default,
        ``mechanism.inverse_dynamics(...).force`` with ``inertia``, ``gravity`` [m/s^2] and ``wrench``.
    motor_torque_max, motor_speed_max : float or array_like (f,), optional
        Motor limits [N m], [rpm] through ``transmission`` (required with them).  The speed limit is the rate
        limit ``q_dot_max = n_max 2 pi k / 60`` (k = lead / (2 pi ratio), :mod:`parakin.dynamics.motor`), the
        smaller of the two applies.  The motor torque ``J_rotor q_ddot / k + k F / eta`` (motoring) or
        ``... + eta k F`` (generating) is limited on both branches, both linear in (s_ddot, s_dot^2):
        conservative, since the actual torque is one of them (where the branch the motion takes is the smaller
        one, the optimum is slightly slower than necessary).  Forces F as for ``force_max``.
    transmission : parakin.dynamics.motor.Transmission or sequence of f, optional
        The actuators' transmissions, for the motor limits.
    gridpoints : int
        Number of grid points N+1 in s (uniform, >= 10; refined where it does not resolve the path).
    dt : float
        Sampling period of the returned trajectory [s].
    geometry, backend : see :mod:`parakin.mechanism` (default backend 'auto': 'c' where a C compiler works).
    limits : None, False, dict or array_like, optional
        The joint limits the path must respect (None: the description's; False: none), as for the Mechanism
        methods; a path beyond one raises JointLimitError naming where in s.
    force : callable ``(g, g_dot, g_ddot) -> (..., f)``, optional
        Actuator forces of a motion (quadratic in g_dot), replacing the mechanism's inverse dynamics.

    Returns
    -------
    RetimeResult

    Raises
    ------
    ValueError
        Bad limits, shapes, grid or dt; a path of zero length or that stops (all q' = 0 at a grid point);
        force_max without dynamics; motor limits.  No feasible motion (force limits too close to the static
        forces).
    UnreachablePoseError, SingularConfigurationError, JointLimitError
        The path leaves the workspace, passes through a singularity or beyond a joint limit.

    Notes
    -----
    Discretization: the limits are imposed at the grid points (for the accelerations arriving at and leaving
    each point); between them, where s_ddot is constant and s_dot^2 linear in s, they can be exceeded by
    O(1/N): by at most L ds / 2, L the largest slope of the limited quantity along s (measured on the Sprint
    Z3 path at N = 1000: rates within 0.1 %, accelerations within 5 % of their limits between grid points).
    Where the path turns between two grid points (a reversal), the excess is not O(1/N): intervals whose mean
    or midpoint acceleration exceeds a limit by 1 % are split and solved again (up to 4 N points).
    """
    mech, gpath, lim, toppra = _prepare(mechanism, path, q_dot_max, q_ddot_max, force_max, motor_torque_max,
                                        motor_speed_max, transmission, (inertia, wrench, force), gridpoints, dt,
                                        backend)
    timings = {}
    coef, force_abc, torque_abc, instance, sd, K, scale = _solve_refined(
        mech, gpath, lim, toppra, int(gridpoints), timings,
        lambda s: _coefficients(mech, gpath, s, lim, force, inertia, gravity, wrench, geometry, backend, limits),
        lambda s: path_coefficients(mech, gpath, s, geometry=geometry, backend=backend, limits=limits))
    s = coef.s  # the grid solved last (uniform, or refined)
    with _timed(timings, "sampling"):
        motion = _sample(gpath, s, sd, dt)
    with _timed(timings, "max_velocity_curve"):
        s_dot_max = np.sqrt(np.maximum(instance.compute_feasible_sets()[:, 1], 0.0)) / scale
    return RetimeResult(**motion, s=s, s_dot=sd, s_dot_max=s_dot_max,
                        s_dot_controllable=np.sqrt(np.maximum(K[:, 1], 0.0)) / scale, coefficients=coef,
                        limits=lim.as_dict(), timings=timings,
                        **_ratios(coef, sd, motion["s_ddot"], lim, force_abc, torque_abc))


@contextmanager
def _timed(timings: dict, key: str):
    """``timings[key]``: the seconds the ``with`` blocks of that key took (not set if it raises)."""
    t0 = time.perf_counter()
    yield
    timings[key] = timings.get(key, 0.0) + time.perf_counter() - t0


# Refinement of the grid where it does not resolve the path.  The limits hold at the grid points;
# between two of them s_ddot = u is constant and x = s_dot^2 linear, and q_ddot = q' u + q'' x
# averages q' u + (q'_{i+1} - q'_i) / ds x over the interval.  Where that (with x at either end),
# q_ddot at the interval's midpoint, or (where an actuator reverses) at REFINE_PROBES points in it
# exceeds an acceleration limit by REFINE_TOL, the path turns between the two points (a reversal,
# a corner: q' changes by a finite amount within ds) and the motion passes there too fast.  Such
# intervals are split in REFINE_PIECES and the problem solved again, at most REFINE_ROUNDS times
# and up to REFINE_GROWTH times the grid points asked for (retime's summary warns if the samples
# still exceed a limit).  The split points are a little off the equal division: halving would land
# exactly on the turn of a symmetric path (s = 1/2 of an out-and-back move), where every q' = 0
# and the path "stops".
REFINE_TOL = 0.01
REFINE_ROUNDS = 16
REFINE_GROWTH = 4
REFINE_PIECES = 4
REFINE_OFFSET = 2.0**-10
REFINE_PROBES = 16


def _solve_refined(mech, gpath, lim, toppra, gridpoints, timings, coefficients, at):
    """toppra's solution on the uniform grid of ``gridpoints``, refined (:func:`_refined`) where it
    does not resolve the path: ``(coef, force_abc, torque_abc, instance, s_dot, K, scale)``.
    ``coefficients(s)``: the limits' coefficients on a grid; ``at(s)``: the path's alone."""
    s, X = np.linspace(0.0, 1.0, gridpoints), None
    for _ in range(REFINE_ROUNDS + 1):
        with _timed(timings, "coefficients"):
            coef, force_abc, torque_abc = coefficients(s)
        with _timed(timings, "toppra"):
            instance, sd, K, scale, X = _solve(toppra, coef, gpath, len(mech.coordinates), lim, force_abc,
                                               torque_abc, X)
        s = _refined(coef, sd, lim, gridpoints, at)
        if s is None:
            break
    return coef, force_abc, torque_abc, instance, sd, K, scale


def _unresolved(coef, sd, a_max, at) -> np.ndarray:
    """The intervals of the grid (N,) where the acceleration exceeds a limit by REFINE_TOL: its mean,
    at the midpoint, or (where an actuator reverses: some q' changes sign) at REFINE_PROBES points
    (``at(s)``: the path's coefficients there)."""
    x = sd**2
    ds = np.diff(coef.s)
    u = (x[1:] - x[:-1]) / (2 * ds)
    q1_mid = 0.5 * (coef.q1[1:] + coef.q1[:-1])
    q2_mean = np.diff(coef.q1, axis=0) / ds[:, None]
    worst = np.maximum(np.abs(q1_mid * u[:, None] + q2_mean * x[:-1, None]),  # linear in x: an end is worst
                       np.abs(q1_mid * u[:, None] + q2_mean * x[1:, None]))
    ratio = (worst / a_max).max(axis=1)
    turns = np.flatnonzero(np.any(coef.q1[:-1] * coef.q1[1:] <= 0, axis=1))
    probes = np.concatenate([np.arange(len(ds)), np.repeat(turns, REFINE_PROBES)])
    frac = np.concatenate([np.full(len(ds), 0.5), np.tile((np.arange(REFINE_PROBES) + 0.5) / REFINE_PROBES,
                                                          len(turns))])
    c = at(coef.s[probes] + frac * ds[probes])
    acc = np.abs(c.q1 * u[probes, None] + c.q2 * (x[probes] + 2 * u[probes] * frac * ds[probes])[:, None])
    np.maximum.at(ratio, probes, (acc / a_max).max(axis=1))
    return ratio > 1 + REFINE_TOL


def _refined(coef, sd, lim, gridpoints, at):
    """The grid with the unresolved intervals split, or None (none, or the grid has grown enough)."""
    bad = _unresolved(coef, sd, lim.a_max, at)
    s = coef.s
    n = len(s) + (REFINE_PIECES - 1) * int(bad.sum())
    columns = coef.g.shape[1] + coef.q.shape[1]  # (and never past the memory budget: see options)
    if not bad.any() or n > REFINE_GROWTH * gridpoints or n * columns * GRID_BYTES_PER_COLUMN > budget.max_memory():
        return None
    cuts = (np.arange(1, REFINE_PIECES) + REFINE_OFFSET) / REFINE_PIECES
    return np.sort(np.concatenate([s, (s[:-1][bad, None] + cuts * np.diff(s)[bad, None]).ravel()]))


# Peak memory of the sampling per output sample and coordinate: t, s(t), s_dot(t), the grid
# index and the path's g, g', g'', g_dot, g_ddot and their temporaries; measured on the 3-PRS
# (n_g = 3) at 0.24 and 0.48 million samples: 193 bytes per sample, rounded up.
SAMPLE_BYTES_PER_COORDINATE = 100


def _check_samples(duration, dt, n_g) -> None:
    """Refuse (:func:`parakin.budget.check`) a motion whose samples every ``dt`` would not fit."""
    n = duration / dt + 2  # may be inf or NaN: never turned into an int before the check
    budget.check(n * n_g * SAMPLE_BYTES_PER_COORDINATE,
                 f"retime: the motion lasts {duration:.6g} s, and dt = {dt:g} s gives {n:.3g} output samples, which",
                 "raise dt (--dt) or the limits (a slow motion is long)")


def _sample(gpath, s, sd, dt) -> dict:
    """The motion every ``dt`` (and at the end) from the solution ``sd`` (s_dot) on the grid ``s``:
    the fields ``t``, ``g``, ``g_dot``, ``g_ddot``, ``s_t``, ``duration``, ``s_ddot`` (the
    piecewise-constant s_ddot that joins the grid states) and ``t_grid`` of :class:`RetimeResult`."""
    x = sd**2
    ds = np.diff(s)
    u = (x[1:] - x[:-1]) / (2 * ds)            # the piecewise-constant s_ddot that joins the grid states
    t_grid = np.concatenate([[0.0], np.cumsum(2 * ds / (sd[1:] + sd[:-1]))])
    duration = float(t_grid[-1])
    _check_samples(duration, dt, gpath.n_g)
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
    return {"t": t, "g": g, "g_dot": g_dot, "g_ddot": g_ddot, "s_t": s_t, "duration": duration, "s_ddot": u,
            "t_grid": t_grid}
