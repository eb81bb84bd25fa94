"""The jerk-limited retiming from TOPP-RA's solution: the problem's data on the graded grid, IPOPT's
solution (or a one-line error naming the limit it could not meet), its ratios to every limit, and
the motion sampled every ``dt`` (exactly: s(t) is a cubic on every interval)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from parakin.analysis.retime import jerk as jk
from parakin.analysis.retime.result import ACTIVE_TOL, RetimeResult

# a limit exceeded by more than this fraction at IPOPT's last point is one it could not meet
# (IPOPT's own tolerance on the scaled constraints is 1e-9: see jerk.IPOPT_TOL)
VIOLATION_TOL = 1e-6
# IPOPT's statuses that are a solution
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class JerkRetimeResult(RetimeResult):
    """A jerk-limited time-optimal motion (:func:`~parakin.analysis.retime.retime` with ``jerk=``).

    The fields of :class:`~parakin.analysis.retime.result.RetimeResult`, on the jerk problem's grid
    (TOPP-RA's with its first and last intervals split geometrically, see
    :func:`parakin.analysis.retime.jerk.graded`), and its own.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times (every ``dt`` and at ``duration``) [s].
    g, g_dot, g_ddot, g_dddot : ndarray, shape (n, n_g)
        The motion and its first three time derivatives at those times.
    s_t : ndarray, shape (n,)
        The path parameter at those times.
    duration : float
        The motion's duration [s].
    s, s_dot, s_ddot : ndarray, shape (N+1,)
        Grid, path rate [1/s] and path acceleration [1/s^2] there (continuous, linear in t on every
        interval).
    s_dddot : ndarray, shape (N,)
        Path jerk [1/s^3], constant on each interval.
    t_grid : ndarray, shape (N+1,)
        Time at the grid points [s].
    s_dot_max, s_dot_controllable : ndarray, shape (N+1,)
        TOPP-RA's maximum-velocity curve and controllable limit (without the jerk limits),
        interpolated onto this grid.
    q_dot_ratio, q_ddot_ratio, q_dddot_ratio : ndarray, shape (N+1, f)
        ``|q_dot| / q_dot_max``, ``|q_ddot| / q_ddot_max`` and ``|q_dddot| / jerk`` at the grid points
        (the jerk: the larger of those arriving and leaving).
    force_rate_ratio, motor_torque_rate_ratio : ndarray, shape (N+1, f), or None
        ``|d force / dt| / force_rate_max`` likewise, and the motor torque's rate over its limit (the larger of
        the two branches); None without those limits.
    force_ratio, motor_torque_ratio : ndarray, shape (N+1, f), or None
        As in :class:`~parakin.analysis.retime.result.RetimeResult` (None without those limits).
    active : ndarray of str, shape (N+1,)
        The limit with the largest fraction where it is within ACTIVE_TOL of 1 (``'q3_dddot'`` for
        actuator 3's jerk, ...), else ``''``.
    coefficients : PathCoefficients
        The path's coefficients on this grid.
    limits : dict
        The limits used (with ``jerk``).
    timings : dict
        Seconds spent: ``coefficients``, ``toppra``, ``ipopt``, ``sampling``, ``max_velocity_curve``.
    toppra_duration : float
        The time-optimal duration without the jerk limits [s] (TOPP-RA on its grid).
    ipopt : dict
        ``status`` (IPOPT's return status), ``success``, ``iterations``, ``primal_infeasibility``,
        ``dual_infeasibility`` (its optimality residual on the scaled problem), ``start``.
    """

    s_dddot: np.ndarray | None = None
    g_dddot: np.ndarray | None = None
    q_dddot_ratio: np.ndarray | None = None
    force_rate_ratio: np.ndarray | None = None
    motor_torque_rate_ratio: np.ndarray | None = None
    toppra_duration: float = math.nan
    ipopt: dict = field(default_factory=dict)


def problem(coef, q3, lim, j_max, force_abc, torque_abc) -> jk.JerkProblem:
    """The :class:`~parakin.analysis.retime.jerk.JerkProblem` of the path's coefficients on a grid."""
    loads = []
    if force_abc is not None and lim.f_max is not None:
        loads.append((*force_abc, lim.f_max))
    loads += [tuple(t) for t in torque_abc]
    return jk.JerkProblem(s=coef.s, q1=coef.q1, q2=coef.q2, q3=q3, v_max=lim.v_max, a_max=lim.a_max, j_max=j_max,
                          loads=tuple(loads), v_ends=lim.ends)


def ratios(prob: jk.JerkProblem, v, a, j) -> dict:
    """Every limit's ratio at the grid points, (N+1, f) each: ``q_dot``, ``q_ddot``, ``q_dddot`` (the
    larger of the jerks arriving and leaving) and one per load form (``load0``, ...)."""
    V, A = v[:, None], a[:, None]
    j_out, j_in = np.append(j, j[-1])[:, None], np.insert(j, 0, j[0])[:, None]
    out = {"q_dot": np.abs(prob.q1) * V / prob.v_max,
           "q_ddot": np.abs(prob.q1 * A + prob.q2 * V**2) / prob.a_max}
    for k, (Pj, Pva, Pv3, Pv, lim) in enumerate(jk.rate_forms(prob)):
        common = Pva * V * A + Pv3 * V**3 + Pv * V
        out["q_dddot" if k == 0 else f"rate{k - 1}"] = np.maximum(np.abs(common + Pj * j_out),
                                                                  np.abs(common + Pj * j_in)) / lim
    for k, (La, Lb, Lc, lim) in enumerate(prob.loads):
        out[f"load{k}"] = np.abs(La * A + Lb * V**2 + Lc) / lim
    return out


def _label(kind: str, j: int, load_names, rate_names) -> str:
    if kind.startswith("rate"):
        return f"{rate_names[int(kind[4:])]}{j + 1}"
    if kind.startswith("load"):
        return f"{load_names[int(kind[4:])]}{j + 1}"
    return f"q{j + 1}_{kind[2:]}"


def active(rat: dict, load_names, rate_names=()) -> np.ndarray:
    """Per grid point the limit with the largest ratio where it is within ACTIVE_TOL of 1, else ''
    (``'q2_dot'``, ``'q1_ddot'``, ``'q3_dddot'``, ``'df1'`` (a force rate), ``'dtau1'``, ``'f1'``, ``'tau2'``)."""
    names = [_label(kind, j, load_names, rate_names) for kind, r in rat.items() for j in range(r.shape[1])]
    R = np.column_stack([r[:, j] for r in rat.values() for j in range(r.shape[1])])
    best = np.argmax(R, axis=1)
    return np.where(R[np.arange(len(R)), best] >= 1 - ACTIVE_TOL, np.array(names, dtype=object)[best], "")


def failure(prob: jk.JerkProblem, sol: jk.JerkSolution, load_names, option_names) -> str | None:
    """None if IPOPT solved the problem, else the one-line reason: the limit most exceeded at its last
    point (and what to change), the equations of motion it did not meet, or that its last point is
    feasible but not optimal."""
    if sol.stats["status"] in SOLVED:
        return None
    head = (f"retime: IPOPT found no jerk-limited motion ({sol.stats['status']} after "
            f"{sol.stats['iterations']} iterations)")
    rat = ratios(prob, sol.v, sol.a, sol.j)
    worst = max(rat, key=lambda k: rat[k].max())
    r = rat[worst]
    i, j = np.unravel_index(np.argmax(r), r.shape)
    if r[i, j] > 1 + VIOLATION_TOL:
        return (f"{head}; the limit it cannot meet: {option_names[worst]} of actuator {j + 1} at s = "
                f"{prob.s[i]:.6g} ({r[i, j]:.4g} times it): raise it (or {option_names['q_dddot']})")
    residual = jk.motion_residual(prob, sol)
    if residual > VIOLATION_TOL:
        return (f"{head}; its last point meets every limit but not the motion's equations (residual "
                f"{residual:.3g}): try jerk_start='slow' or other gridpoints")
    return f"{head}; every limit holds at its last point, which is not optimal: try other gridpoints"


def sample(gpath, s, sol: jk.JerkSolution, dt: float) -> dict:
    """The motion every ``dt`` (and at the end): on interval k, ``s = s_k + v_k tau + a_k tau^2 / 2 +
    j_k tau^3 / 6``; the fields ``t, g, g_dot, g_ddot, g_dddot, s_t, duration, t_grid`` (and the
    path rates at the samples, ``s_dot_t, s_ddot_t, s_dddot_t``)."""
    t_grid = np.concatenate([[0.0], np.cumsum(sol.h)])
    duration = float(t_grid[-1])
    n = int(math.floor(duration / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if duration - t[-1] > 1e-12:
        t = np.append(t, duration)
    k = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, len(sol.h) - 1)
    tau = t - t_grid[k]
    v, a, j = sol.v[k], sol.a[k], sol.j[k]
    s_t = np.clip(s[k] + v * tau + a * tau**2 / 2 + j * tau**3 / 6, 0.0, 1.0)
    sd = np.maximum(v + a * tau + j * tau**2 / 2, 0.0)
    sdd = a + j * tau
    s_t[-1] = 1.0
    g, g1, g2 = gpath(s_t)
    g3 = gpath.third(s_t)
    return {"t": t, "g": g, "g_dot": g1 * sd[:, None], "g_ddot": g1 * sdd[:, None] + g2 * (sd**2)[:, None],
            "g_dddot": g1 * j[:, None] + 3 * g2 * (sd * sdd)[:, None] + g3 * (sd**3)[:, None],
            "s_t": s_t, "duration": duration, "t_grid": t_grid}
