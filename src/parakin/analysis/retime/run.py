"""The time-optimal retiming itself: the options checked, the path's coefficients, toppra's
solution, and the motion sampled every ``dt`` from it.

Discretization (of :func:`retime`): the limits are imposed at the grid points (for the accelerations arriving at and leaving each point);
between them, where s_ddot is constant and s_dot^2 linear in s, they can be exceeded by O(1/N): by at most L ds / 2,
L the largest slope of the limited quantity along s (measured on the Sprint Z3 path at N = 1000: rates within 0.1 %,
accelerations within 5 % of their limits between grid points).  Where the path turns between two grid points (a
reversal) it is not: intervals whose mean or midpoint acceleration exceeds a limit by 1 % are split and solved
again (up to 4 N points).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin import budget
from parakin.analysis.retime import jerk as jk
from parakin.analysis.retime import jerk_run as jr
from parakin.analysis.retime.coefficients import (
    _coefficients,
    _default_force,
    force_coefficients,
    path_coefficients,
)
from parakin.analysis.retime.jerk_run import JerkRetimeResult
from parakin.analysis.retime.loads import PathWrench, path_wrench, wrench_at
from parakin.analysis.retime.options import GRID_BYTES_PER_COLUMN, _limit, _prepare
from parakin.analysis.retime.result import RetimeResult, _ratios
from parakin.analysis.retime.solver import _solve
from parakin.runtime.evaluators import DEFAULT_BACKEND


def retime(mechanism: Any, path: Any, *, q_dot_max: ArrayLike, q_ddot_max: ArrayLike, force_max: ArrayLike | None = None,
           motor_torque_max: ArrayLike | None = None, motor_speed_max: ArrayLike | None = None, gridpoints: int = 1000,
           dt: float = 1e-3, geometry: Any = None, inertia: Any = None, gravity: ArrayLike = (0, 0, -9.81),
           wrench: ArrayLike | None = None, backend: str = DEFAULT_BACKEND, force: Callable | None = None, transmission: Any = None,
           limits: Any = None, jerk: ArrayLike | None = None, jerk_start: str = "toppra", force_rate_max: ArrayLike | None = None,
           motor_torque_rate_max: ArrayLike | None = None, s_dot_ends: tuple[float, float] = (0.0, 0.0),
           wrench_point: ArrayLike | None = None, wrench_axes: str = "base") -> RetimeResult:
    """Time-optimal motion along a geometric path under actuator limits (TOPP-RA; with jerk limits IPOPT).

    Parameters
    ----------
    mechanism : Mechanism or str
        A :class:`parakin.mechanism.Mechanism` or a built-in name / description file.
    path : array_like (m, n_g), tuple (s, G) or callable
        The geometric path g(s), s in [0, 1] (see :class:`GeometricPath`: samples are interpolated by a C2
        not-a-knot cubic spline; a callable returns (g, g', g'') for an array of s, and g''' too for ``jerk``): only
        its geometry counts, not its timing.
    q_dot_max, q_ddot_max : float or array_like (f,)
        Actuator rate and acceleration limits [m/s or rad/s, per s^2]: |q_dot_i| <= q_dot_max_i, |q_ddot_i| <= q_ddot_max_i.
    force_max : float or array_like (f,), optional
        Actuator force limits |force_i| <= force_max_i [N or N m], from ``force`` or, by default,
        ``mechanism.inverse_dynamics(...).force`` with ``inertia``, ``gravity`` [m/s^2] and the wrench.
    wrench, wrench_point, wrench_axes : array_like (6,), array_like (3,), {'base', 'tool'}, optional
        The external wrench ON the platform ``(f [N]; m [N m])`` (the cutting load on the tool), by default
        constant, at O', on base axes; its force through the platform point ``wrench_point`` [m, platform axes
        from O'] (the tool tip), on the tool's axes (the platform's R: z along the spindle) with 'tool': at
        every grid point ``(R f; R m + (R p) x R f)`` (:mod:`~parakin.analysis.retime.loads`).
    motor_torque_max, motor_speed_max : float or array_like (f,), optional
        Motor limits [N m], [rpm] through ``transmission`` (required with them).  The speed limit is the rate limit
        ``q_dot_max = n_max 2 pi k / 60`` (k = lead / (2 pi ratio), :mod:`parakin.dynamics.motor`), the smaller of the
        two applies.  The motor torque ``J_rotor q_ddot / k + k F / eta`` (motoring) or ``... + eta k F``
        (generating) is limited on both branches, both linear in (s_ddot, s_dot^2): conservative.
    transmission : parakin.dynamics.motor.Transmission or sequence of f, optional
        The actuators' transmissions, for the motor limits.
    gridpoints, dt : int, float
        Number of grid points N+1 in s (uniform, >= 10; refined where it does not resolve the path); the
        sampling period of the returned trajectory [s].
    geometry, backend : see :mod:`parakin.mechanism` (default backend 'auto': 'c' where a C compiler works).
    limits : None, False, dict or array_like, optional
        The joint limits the path must respect (None: the description's; False: none), as for the Mechanism
        methods (a path beyond one raises JointLimitError naming where in s).
    force : callable ``(g, g_dot, g_ddot) -> (..., f)``, optional
        Actuator forces of a motion (quadratic in g_dot), replacing the mechanism's inverse dynamics.
    jerk, force_rate_max, motor_torque_rate_max : float or array_like (f,), optional
        Actuator jerk limits |q_dddot_i| <= jerk_i [m/s^3 or rad/s^3]: the optimal control problem of
        :mod:`parakin.analysis.retime.jerk` (IPOPT) from ``jerk_start``, 'toppra' (TOPP-RA's solution, default) or
        'slow' (a slow feasible timing, rest to rest); the result is a :class:`JerkRetimeResult`.  With ``jerk``,
        ``|d force_i / dt| <= force_rate_max_i`` [N/s or N m/s] (the mechanism's inverse dynamics, as for force_max)
        and the rate of the motor torque on both branches ``<= motor_torque_rate_max_i`` [N m/s] (with ``transmission``).
    s_dot_ends : (float, float)
        The path rate at s = 0 and 1 [1/s] (default 0: rest to rest; with ``jerk``, s_ddot = 0 there).

    Returns
    -------
    RetimeResult or JerkRetimeResult

    Raises
    ------
    ValueError
        Bad limits, shapes, grid or dt; a path of zero length or that stops (all q' = 0 at a grid point); force_max
        without dynamics; motor limits.  No feasible motion (force limits too close to the static forces); with
        ``jerk``, IPOPT's failure, naming the limit it could not meet.
    UnreachablePoseError, SingularConfigurationError, JointLimitError
        The path leaves the workspace, passes through a singularity or beyond a joint limit.

    Notes
    -----
    The limits hold at the grid points, between them to O(1/N): see the module's Discretization.
    """
    mech, gpath, lim, toppra = _prepare(mechanism, path, q_dot_max, q_ddot_max, force_max, motor_torque_max,
                                        motor_speed_max, transmission, (inertia, wrench, force), gridpoints, dt,
                                        backend, s_dot_ends, (force_rate_max, motor_torque_rate_max))
    wrench = path_wrench(wrench, wrench_point, wrench_axes)
    jopt, timings = _jerk_options(mech, gpath, jerk, jerk_start, lim, force), {}
    coefficients = lambda s: _coefficients(mech, gpath, s, lim, force, inertia, gravity, wrench, geometry, backend, limits)  # noqa: E731
    found = _solve_refined(mech, gpath, lim, toppra, int(gridpoints), timings, coefficients,
                           lambda s: path_coefficients(mech, gpath, s, geometry=geometry, backend=backend, limits=limits))
    if jopt is not None:
        return _retime_jerk(mech, gpath, lim, jopt, found, coefficients, (inertia, gravity, wrench, geometry, backend, limits), dt, timings)
    return _toppra_result(gpath, lim, found, dt, timings)


def _toppra_result(gpath, lim, found, dt, timings) -> RetimeResult:
    """The :class:`RetimeResult` of TOPP-RA's solution ``found`` (what :func:`_solve_refined` returns)."""
    coef, force_abc, torque_abc, instance, sd, K, scale = found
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
    s_t[-1], sd_t[-1] = 1.0, sd[-1]
    g, g1, g2 = gpath(s_t)
    g_dot = g1 * sd_t[:, None]
    g_ddot = g1 * u[i][:, None] + g2 * (sd_t**2)[:, None]
    return {"t": t, "g": g, "g_dot": g_dot, "g_ddot": g_ddot, "s_t": s_t, "duration": duration, "s_ddot": u,
            "t_grid": t_grid}


def _jerk_options(mech, gpath, jerk, jerk_start, lim, force) -> dict | None:
    """``{"j_max", "start"}`` (the jerk limits (f,)), or None without jerk limits; checked with the start,
    the rate limits of ``lim`` and the path's third derivative (before any work)."""
    ends, given = lim.ends, [n for n, v in (("force_rate_max", lim.f_rate), ("motor_torque_rate_max", lim.tau_rate))
                             if v is not None]
    if jerk is None:
        if given:
            raise ValueError(f"retime: {given[0]} applies with jerk limits (jerk=...)")
        return None
    j_max = _limit(jerk, "jerk", mech.f, "m/s^3 or rad/s^3")
    if given and force is not None:
        raise ValueError(f"retime: {given[0]} needs the mechanism's inverse dynamics (differentiated exactly), "
                         "not force=callable")
    if jerk_start not in ("toppra", "slow"):
        raise ValueError(f"retime: jerk_start must be 'toppra' or 'slow', got {jerk_start!r}")
    if jerk_start == "slow" and any(ends):
        raise ValueError("retime: jerk_start='slow' is a rest-to-rest timing: with s_dot_ends use 'toppra'")
    gpath.third(np.array([0.0, 1.0]))  # a callable path without g''' says so now
    return {"j_max": j_max, "start": jerk_start}


def _load_rates(mech, coef, q3, g3, force_abc, lim, dyn) -> tuple[tuple, list[str]]:
    """The rate forms of the force rate ``(A, A' + 2 B, B', C', limit)`` (see
    :func:`parakin.analysis.retime.jerk.force_rate_coefficients`) and of the motor torque rate on both
    branches (``J_rotor / k`` times the jerk's form plus the gain times the force rate's), with their names
    (``'df'``, ``'dtau'``); none without their limits.  ``dyn``: inertia, gravity, wrench, geometry,
    backend, limits."""
    if lim.f_rate is None and lim.tau_rate is None:
        return (), []
    inertia, gravity, wrench, geometry, backend, limits = dyn
    if force_abc is None:
        force_abc = force_coefficients(_default_force(mech, inertia, gravity, wrench, geometry, backend, limits),
                                       coef.g, coef.g1, coef.g2)
    dA, dB, dC = jk.force_rate_coefficients(mech, coef, g3, inertia, gravity, wrench_at(mech, wrench, coef.g, geometry),
                                            geometry)
    if isinstance(wrench, PathWrench):  # the wrench turns along s: C' adds the forces' linear part of dW/ds
        dyn_force = mech.inverse_dynamics
        zero = np.zeros_like(coef.g)
        held = dict(inertia=inertia, gravity=gravity, geometry=geometry, backend=backend)
        dC = dC + (dyn_force(coef.g, zero, zero, wrench=wrench.rate(mech, coef.g, coef.g1, geometry), **held).force
                   - dyn_force(coef.g, zero, zero, **held).force)
    force = (force_abc[0], dA + 2 * force_abc[1], dB, dC)
    forms, names = [], []
    if lim.f_rate is not None:
        forms.append((*force, lim.f_rate))
        names.append("df")
    if lim.tau_rate is not None:
        k_t = np.array([t.k for t in lim.trans])
        J_t = np.array([t.rotor_inertia for t in lim.trans])
        eta = np.array([t.efficiency for t in lim.trans])
        jerk = (coef.q1, 3 * coef.q2, q3, np.zeros_like(q3))
        for gain in (k_t / eta, eta * k_t):  # motoring, generating
            forms.append((*(J_t / k_t * x + gain * y for x, y in zip(jerk, force)), lim.tau_rate))
            names.append("dtau")
    return tuple(forms), names


def _retime_jerk(mech, gpath, lim, jopt, found, coefficients, dyn, dt, timings) -> JerkRetimeResult:
    """The jerk-limited motion from TOPP-RA's solution ``found`` (see :mod:`parakin.analysis.retime.jerk_run`)."""
    coef_t, _, _, instance, sd_t, K, scale = found
    j_max, start, geometry = jopt["j_max"], jopt["start"], dyn[3]
    with _timed(timings, "coefficients"):
        s = jk.graded(coef_t.s)
        coef, force_abc, torque_abc = coefficients(s)
        g3 = gpath.third(s)
        q3 = jk.actuator_jerk(mech, coef.g, coef.g1, coef.g2, g3, geometry)
        rates, rate_names = _load_rates(mech, coef, q3, g3, force_abc, lim, dyn)
    prob = dataclasses.replace(jr.problem(coef, q3, lim, j_max, force_abc, torque_abc), rates=rates)
    load_names = ["f"] * (lim.f_max is not None) + ["tau"] * len(torque_abc)
    option_names = {"q_dot": "q_dot_max", "q_ddot": "q_ddot_max", "q_dddot": "jerk"}
    option_names.update({f"rate{k}": "force_rate_max" if n == "df" else "motor_torque_rate_max" for k, n in enumerate(rate_names)})
    option_names.update({f"load{k}": "force_max" if n == "f" else "motor_torque_max" for k, n in enumerate(load_names)})
    starts = {"toppra": lambda: jk.start_from_toppra(s, coef_t.s, sd_t)}
    if not any(lim.ends):  # (the slow start is from rest to rest)
        starts["slow"] = lambda: jk.start_slow(prob)
    used = start
    with _timed(timings, "ipopt"):
        sol = jk.solve(prob, starts[start]())
        why = jr.failure(prob, sol, load_names, option_names)
        if why is not None and len(starts) > 1:  # IPOPT is a local method: the other start once, and say so
            used = next(k for k in starts if k != start) + f" (after the {start} start failed: {sol.stats['status']})"
            sol = jk.solve(prob, starts[used.split()[0]]())
    why = jr.failure(prob, sol, load_names, option_names)
    if why is not None:
        raise ValueError(why)
    _check_samples(sol.duration, dt, gpath.n_g)
    with _timed(timings, "sampling"):
        motion = jr.sample(gpath, s, sol, dt)
    rat = jr.ratios(prob, sol.v, sol.a, sol.j)
    loads = [rat[f"load{k}"] for k in range(len(load_names))]
    force_ratio = loads[0] if lim.f_max is not None else None
    torque = loads[1 if lim.f_max is not None else 0:]
    t_toppra = float(np.sum(2 * np.diff(coef_t.s) / (sd_t[1:] + sd_t[:-1])))  # (TOPP-RA's t_grid[-1])
    with _timed(timings, "max_velocity_curve"):
        s_dot_max = np.sqrt(np.maximum(instance.compute_feasible_sets()[:, 1], 0.0)) / scale
    return JerkRetimeResult(
        **motion, s=s, s_dot=sol.v, s_ddot=sol.a, s_dot_max=np.interp(s, coef_t.s, s_dot_max),
        s_dot_controllable=np.interp(s, coef_t.s, np.sqrt(np.maximum(K[:, 1], 0.0)) / scale),
        q_dot_ratio=rat["q_dot"], q_ddot_ratio=rat["q_ddot"], force_ratio=force_ratio,
        motor_torque_ratio=np.maximum(*torque) if torque else None, active=jr.active(rat, load_names, rate_names),
        coefficients=coef, limits={**lim.as_dict(), "jerk": j_max, "force_rate_max": lim.f_rate,
                                                   "motor_torque_rate_max": lim.tau_rate}, timings=timings, s_dddot=sol.j,
        q_dddot_ratio=rat["q_dddot"], force_rate_ratio=rat.get("rate0") if lim.f_rate is not None else None,
        motor_torque_rate_ratio=(np.maximum(rat[f"rate{len(rate_names) - 2}"], rat[f"rate{len(rate_names) - 1}"])
                                 if lim.tau_rate is not None else None), toppra_duration=t_toppra, ipopt={**sol.stats, "start": used})
