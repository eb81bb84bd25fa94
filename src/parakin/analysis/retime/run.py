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
from parakin.analysis.retime.coefficients import _coefficients
from parakin.analysis.retime.options import _prepare
from parakin.analysis.retime.result import RetimeResult, _ratios
from parakin.analysis.retime.solver import _solve


def retime(mechanism: Any, path: Any, *, q_dot_max: ArrayLike, q_ddot_max: ArrayLike, force_max: ArrayLike | None = None,
           motor_torque_max: ArrayLike | None = None, motor_speed_max: ArrayLike | None = None, gridpoints: int = 1000,
           dt: float = 1e-3, geometry: Any = None, inertia: Any = None, gravity: ArrayLike = (0, 0, -9.81),
           wrench: ArrayLike | None = None, backend: str = "c", force: Callable | None = None, transmission: Any = None,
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
        Number of grid points N+1 in s (uniform), >= 10.
    dt : float
        Sampling period of the returned trajectory [s].
    geometry, backend : see :mod:`parakin.mechanism` (default backend 'c').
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
    """
    mech, gpath, lim, toppra = _prepare(mechanism, path, q_dot_max, q_ddot_max, force_max, motor_torque_max,
                                        motor_speed_max, transmission, (inertia, wrench, force), gridpoints, dt,
                                        backend)
    timings = {}
    with _timed(timings, "coefficients"):
        s = np.linspace(0.0, 1.0, int(gridpoints))
        coef, force_abc, torque_abc = _coefficients(mech, gpath, s, lim, force, inertia, gravity, wrench, geometry,
                                                    backend, limits)
    with _timed(timings, "toppra"):
        instance, sd, K, scale = _solve(toppra, coef, gpath, len(mech.coordinates), lim, force_abc, torque_abc)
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
    """``timings[key]``: the seconds the ``with`` block took (not set if it raises)."""
    t0 = time.perf_counter()
    yield
    timings[key] = time.perf_counter() - t0


# Peak memory of the sampling per output sample and coordinate: t, s(t), s_dot(t), the grid
# index and the path's g, g', g'', g_dot, g_ddot and their temporaries; measured on the 3-PRS
# (n_g = 3) at 0.5 and 1 million samples: XXX bytes per sample, rounded up.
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
