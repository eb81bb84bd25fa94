"""Jerk-limited time-optimal retiming along a path: the optimal control problem in s.

The actuator jerk along s(t) is ``q_dddot = q''' s_dot^3 + 3 q'' s_dot s_ddot + q' s_dddot``
(differentiate ``q_ddot = q' s_ddot + q'' s_dot^2`` once more in t).  Its coefficient
``q'''(s) = d/ds q''(s)`` comes exactly from CasADi's forward-mode AD of the generated
``inverse_acceleration`` Function along the path: ``q''(s) = IA(g, g', g'')``, so
``q''' = dIA/dg g' + dIA/dg_dot g'' + dIA/dg_ddot g'''`` (:func:`actuator_jerk`; the same
directional derivative along a timed motion is its actuator jerk).

The problem (a multiple-shooting transcription on the grid s_0 < ... < s_N):

* states at the grid points: ``v_i = s_dot``, ``a_i = s_ddot`` (both continuous);
* on interval k a constant path jerk ``j_k = s_dddot`` for a free duration ``h_k``, integrated
  exactly: ``s_{k+1} - s_k = v_k h + a_k h^2 / 2 + j_k h^3 / 6``,
  ``v_{k+1} = v_k + a_k h + j_k h^2 / 2``, ``a_{k+1} = a_k + j_k h``;
* the limits at every grid point: ``|q'| v <= q_dot_max`` (a bound on v), ``|q' a + q'' v^2| <=
  q_ddot_max``, ``|q''' v^3 + 3 q'' v a + q' j| <= jerk`` with the jerk arriving (j_{k-1}) and
  leaving (j_k), force and motor-torque limits in their form ``A a + B v^2 + C``;
* the ends: ``v_0``, ``v_N`` given (0: rest to rest) and ``a_0 = a_N = 0`` (the acceleration is
  continuous, and zero at rest);
* minimize ``sum h_k`` (plus SMOOTHING times the mean square path jerk: the optimum is degenerate
  where a rate limit rides, and the path jerk would chatter there);
* optionally the actuator force rate, ``A s_dddot + (A' + 2 B) s_dot s_ddot + B' s_dot^3 + C' s_dot``
  with the force's form ``A s_ddot + B s_dot^2 + C`` and its derivatives by s from AD of the generated
  ``inverse_dynamics`` (:func:`force_rate_coefficients`).

IPOPT (CasADi's ``nlpsol``, MUMPS) solves it from the TOPP-RA solution (``start='toppra'``) or a
slow feasible timing (``start='slow'``: a septic rest-to-rest law in time, slowed until every
limit holds).  Every quantity is scaled to order one (the limits as ratios, the states by
TOPP-RA's peaks), so IPOPT's tolerances are relative.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.dynamics.evaluator_inputs import shared_inputs, wrench_inputs
from parakin.runtime.artifacts import casadi_function
from parakin.runtime.memo import loaded

IPOPT_TOL = 1e-9
"""IPOPT's tolerance on the scaled problem (its optimality residual; the limits are ratios)."""
IPOPT_MAX_ITER = 3000
SLOW_MARGIN = 1.5
# IPOPT's options: quiet; a monotone barrier from mu = 1e-3 (the start is close: measured on the
# Sprint Z3 at 1000 points, 39 iterations against 48-73 with the adaptive one from its default 0.1);
# AMD ordering for MUMPS (half the time of its default on this banded problem); the mapped
# Functions expanded into one SX graph (fast evaluations, built in about 1 s once per grid size)
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": IPOPT_TOL,
                 "ipopt.max_iter": IPOPT_MAX_ITER, "ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-3,
                 "ipopt.mumps_pivot_order": 0, "expand": True}
# The objective is the duration plus SMOOTHING times the mean square of the scaled path jerk (the
# jerk over its scale, times the duration).  Without it the optimum is degenerate where a rate limit
# rides: the path jerk alternates in sign from interval to interval (measured on the Sprint Z3 at 300
# points: total variation 829 /s^3 over s in [0.05, 0.15]) at no cost in time; 1e-3 removes most of
# it (29 /s^3) for 6e-6 of the duration (3.6e-7 on the vertical move of the tests).
SMOOTHING = 1e-3
END_LEVELS = 10  # geometric splits of the first and last intervals (see graded)  # the 'slow' start is this much slower than the slowest law that meets every limit


@loaded
def _jerk_function(key: str):
    """CasADi Function ``(g, g_dot, g_ddot, g_dddot, geometry) -> q_a_dddot``: the directional
    derivative of the generated ``inverse_acceleration`` along (g_dot, g_ddot, g_dddot)."""
    import casadi as ca

    F = casadi_function(key, "inverse_acceleration")
    n_g, n_p = F.size1_in(0), F.size1_in(3)
    g, gd, gdd, gddd = (ca.SX.sym(name, n_g) for name in ("g", "g_dot", "g_ddot", "g_dddot"))
    geo = ca.SX.sym("geometry", n_p)
    q_ddot = F(g, gd, gdd, geo)[0]
    q_dddot = ca.jtimes(q_ddot, ca.vertcat(g, gd, gdd), ca.vertcat(gd, gdd, gddd))
    return ca.Function("actuator_jerk", [g, gd, gdd, gddd, geo], [q_dddot],
                       ["g", "g_dot", "g_ddot", "g_dddot", "geometry"], ["q_a_dddot"])


def actuator_jerk(mechanism: Any, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, g_dddot: ArrayLike,
                  geometry: Any = None) -> np.ndarray:
    """Actuator jerk of a motion, d^3 q_a / dt^3, by CasADi AD of the generated inverse acceleration.

    Parameters
    ----------
    mechanism : Mechanism
    g, g_dot, g_ddot, g_dddot : ndarray, shape (n, n_g)
        The motion and its first three time derivatives [coordinate units, per s, s^2, s^3].
        With the path's derivatives by s in their place (g', g'', g'''), the result is q'''(s).
    geometry : as every method's ``geometry=``.

    Returns
    -------
    ndarray, shape (n, f)
        [m/s^3 or rad/s^3].
    """
    import casadi as ca

    geo = np.asarray(mechanism.geometry_values("retime", geometry), dtype=float)
    arrays = [np.asarray(x, dtype=float) for x in (g, g_dot, g_ddot, g_dddot)]
    n = arrays[0].shape[0]
    out = _jerk_function(mechanism.key).map(n, "serial")(*(ca.DM(x.T) for x in arrays), ca.DM(geo))
    return np.asarray(out.full()).T


@dataclass(frozen=True)
class JerkProblem:
    """The data of the problem on the grid, SI, per grid point (N+1, ...) unless said.

    ``q1, q2, q3`` (N+1, f): q', q'', q'''; ``v_bound`` (N+1,): the largest s_dot of the rate
    limits; ``v_max, a_max, j_max`` (f,): the rate, acceleration and jerk limits; ``loads``:
    ``(A, B, C, limit)`` forms (force, motor torque branches; A, B, C (N+1, f), limit (f,));
    ``v_ends``: s_dot at s = 0 and 1 [1/s]."""

    s: np.ndarray
    q1: np.ndarray
    q2: np.ndarray
    q3: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    j_max: np.ndarray
    loads: tuple
    v_ends: tuple[float, float] = (0.0, 0.0)
    rates: tuple = ()  # other limited rates (P_j, P_va, P_v3, P_v, limit): see rate_forms

    @property
    def v_bound(self) -> np.ndarray:
        """The largest s_dot the rate limits allow at the grid points (N+1,) [1/s]."""
        return 1.0 / np.max(np.abs(self.q1) / self.v_max, axis=1)


@dataclass(frozen=True)
class JerkSolution:
    """IPOPT's solution: ``v, a`` (N+1,) s_dot, s_ddot; ``h, j`` (N,) durations [s] and path
    jerks [1/s^3] of the intervals; ``stats``: ``status`` (IPOPT's return status), ``success``,
    ``iterations``, ``primal_infeasibility``, ``dual_infeasibility`` (IPOPT's last, scaled)."""

    v: np.ndarray
    a: np.ndarray
    h: np.ndarray
    j: np.ndarray
    stats: dict

    @property
    def duration(self) -> float:
        return float(self.h.sum())


def _refs(prob: JerkProblem, start: dict) -> dict:
    """Scales of the variables: what the starting timing reaches (never zero)."""
    N = len(prob.s) - 1
    T = float(start["h"].sum())
    v_ref = max(float(np.max(start["v"])), 1e-12)
    a_ref = max(float(np.max(np.abs(start["a"]))), v_ref / T)
    j_ref = float(np.min(prob.j_max / np.maximum(np.abs(prob.q1).max(axis=0), 1e-300)))
    # per interval: the start's durations (the graded ends are 2^-END_LEVELS shorter than the rest)
    h_ref = np.maximum(start["h"], 1e-6 * T / N)
    return {"v": v_ref, "a": a_ref, "h": h_ref, "j": max(j_ref, a_ref / T)}


@loaded
def _nlp(N: int, f: int, n_loads: int, n_rates: int = 0):
    """The scaled problem's IPOPT solver for N intervals, f actuators, ``n_loads`` load forms and
    ``n_rates`` rate forms besides the jerk, with everything that changes between calls as
    parameters (built once per size): one small SX Function per interval and one per grid point,
    mapped over the grid (so that building it and its derivatives costs milliseconds, not the
    seconds of one flat expression graph), expanded for IPOPT."""
    import casadi as ca

    ref = ca.SX.sym("ref", 4)  # scales of v, a, j (and the objective's, the start's duration)
    v0, a0, v1, a1, h, j, ds, hs = (ca.SX.sym(n) for n in ("v0", "a0", "v1", "a1", "h", "j", "ds", "hs"))
    V0, A0, V1, A1, H, Jk = v0 * ref[0], a0 * ref[1], v1 * ref[0], a1 * ref[1], h * hs, j * ref[3]
    interval = ca.Function("interval", [v0, a0, v1, a1, h, j, ds, hs, ref], [ca.vertcat(
        (V0 * H + A0 * H**2 / 2 + Jk * H**3 / 6) / ds - 1,
        (V0 + A0 * H + Jk * H**2 / 2 - V1) / ref[0],
        (A0 + Jk * H - A1) / ref[1])])
    v, a, j_out, j_in = (ca.SX.sym(n) for n in ("v", "a", "j_out", "j_in"))
    blocks = 2 + 4 * (1 + n_rates) + 3 * n_loads
    c = ca.SX.sym("c", blocks * f)  # per grid point: see _parameters
    V, A, Jo, Ji = v * ref[0], a * ref[1], j_out * ref[3], j_in * ref[3]
    part = [c[k * f:(k + 1) * f] for k in range(blocks)]
    rows = [part[0] * A + part[1] * V**2]
    for r in range(1 + n_rates):  # a rate form: P_j s_dddot + P_va s_dot s_ddot + P_v3 s_dot^3 + P_v s_dot
        Pj, Pva, Pv3, Pv = part[2 + 4 * r:6 + 4 * r]
        common = Pva * V * A + Pv3 * V**3 + Pv * V
        rows += [common + Pj * Jo, common + Pj * Ji]
    first = 2 + 4 * (1 + n_rates)
    rows += [part[first + 3 * k] * A + part[first + 1 + 3 * k] * V**2 + part[first + 2 + 3 * k]
             for k in range(n_loads)]
    node = ca.Function("node", [v, a, j_out, j_in, c, ref], [ca.vertcat(*rows)])

    x = ca.MX.sym("x", 4 * N + 2)
    p = ca.MX.sym("p", 4 + 2 * N + (N + 1) * c.shape[0])
    Xv, Xa, Xh, Xj = x[:N + 1].T, x[N + 1:2 * N + 2].T, x[2 * N + 2:3 * N + 2].T, x[3 * N + 2:].T
    P_ref, P_ds, P_hs = p[:4], p[4:4 + N].T, p[4 + N:4 + 2 * N].T
    P_node = ca.reshape(p[4 + 2 * N:], c.shape[0], N + 1)
    eq = interval.map(N)(Xv[:, :-1], Xa[:, :-1], Xv[:, 1:], Xa[:, 1:], Xh, Xj, P_ds, P_hs, P_ref)
    j_o = ca.horzcat(Xj, Xj[:, -1])  # (the last point has no interval leaving it, the first none arriving)
    j_i = ca.horzcat(Xj[:, 0], Xj)
    out = node.map(N + 1)(Xv, Xa, j_o, j_i, P_node, P_ref)
    # (a rate leaving the last point or arriving at the first would repeat a row: left out, since
    # IPOPT needs independent constraint gradients)
    ineq = [out[:f, :]]
    for r in range(1 + n_rates):
        ineq += [out[(1 + 2 * r) * f:(2 + 2 * r) * f, :-1], out[(2 + 2 * r) * f:(3 + 2 * r) * f, 1:]]
    ineq.append(out[(3 + 2 * n_rates) * f:, :])
    duration = ca.dot(Xh, P_hs) / P_ref[2]
    smooth = ca.dot(Xj**2, Xh * P_hs) / P_ref[2]  # the mean square path jerk (scaled): see SMOOTHING
    return ca.nlpsol("jerk_retime", "ipopt", {"x": x, "f": duration + SMOOTHING * smooth,
                                              "g": ca.vertcat(ca.vec(eq.T), *(ca.vec(r.T) for r in ineq)), "p": p},
                     dict(IPOPT_OPTIONS))


def rate_forms(prob: JerkProblem) -> list:
    """``(P_j, P_va, P_v3, P_v, limit)`` of every limited rate, ``P_j s_dddot + P_va s_dot s_ddot +
    P_v3 s_dot^3 + P_v s_dot``: the actuator jerk first (P_j, P_va, P_v3 = q', 3 q'', q3 where q3 is
    the third derivative of q by s; P_v = 0), then ``prob.rates``."""
    zero = np.zeros_like(prob.q1)
    return [(prob.q1, 3 * prob.q2, prob.q3, zero, prob.j_max), *prob.rates]


def _parameters(prob: JerkProblem, ref: dict) -> np.ndarray:
    """The parameter vector of :func:`_nlp`: the scales, the steps of s, the durations' scales, then
    per grid point the coefficients over their limits (acceleration: q', q''; every rate form of
    :func:`rate_forms`; each load's A, B, C)."""
    cols = [prob.q1 / prob.a_max, prob.q2 / prob.a_max]
    for *P, lim in rate_forms(prob):
        cols += [x / lim for x in P]
    for A, B, C, lim in prob.loads:
        cols += [A / lim, B / lim, C / lim]
    return np.concatenate([[ref["v"], ref["a"], ref["h"].sum(), ref["j"]], np.diff(prob.s), ref["h"],
                           np.hstack(cols).ravel()])


def solve(prob: JerkProblem, start: dict) -> JerkSolution:
    """IPOPT's solution of the problem from ``start`` (``v, a`` (N+1,), ``h, j`` (N,), SI)."""
    N, f = prob.q1.shape[0] - 1, prob.q1.shape[1]
    ref = _refs(prob, start)
    nlp = _nlp(N, f, len(prob.loads), len(prob.rates))
    inf = np.inf
    lbx = np.concatenate([np.zeros(N + 1), np.full(N + 1, -inf), np.full(N, 1e-9), np.full(N, -inf)])
    ubx = np.concatenate([prob.v_bound / ref["v"], np.full(N + 1, inf), np.full(N, inf), np.full(N, inf)])
    for i, end in ((0, prob.v_ends[0]), (N, prob.v_ends[1])):
        lbx[i] = ubx[i] = end / ref["v"]
        lbx[N + 1 + i] = ubx[N + 1 + i] = 0.0
    n_eq = 3 * N
    n_in = nlp.numel_out("g") - n_eq
    lbg = np.concatenate([np.zeros(n_eq), -np.ones(n_in)])
    ubg = np.concatenate([np.zeros(n_eq), np.ones(n_in)])
    x0 = np.concatenate([np.clip(start["v"], 0, prob.v_bound) / ref["v"], start["a"] / ref["a"],
                         start["h"] / ref["h"], start["j"] / ref["j"]])
    x0[0], x0[N] = lbx[0], lbx[N]
    x0[N + 1], x0[2 * N + 1] = 0.0, 0.0
    res = nlp(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=_parameters(prob, ref))
    st = nlp.stats()
    x = np.asarray(res["x"]).ravel()
    it = st.get("iterations", {})
    stats = {"status": st["return_status"], "success": bool(st["success"]), "iterations": int(st["iter_count"]),
             "primal_infeasibility": float(it["inf_pr"][-1]) if it.get("inf_pr") else float("nan"),
             "dual_infeasibility": float(it["inf_du"][-1]) if it.get("inf_du") else float("nan")}
    return JerkSolution(v=np.maximum(x[:N + 1] * ref["v"], 0.0), a=x[N + 1:2 * N + 2] * ref["a"],
                        h=x[2 * N + 2:3 * N + 2] * ref["h"], j=x[3 * N + 2:] * ref["j"], stats=stats)


def graded(s: np.ndarray, levels: int = END_LEVELS) -> np.ndarray:
    """The grid ``s`` with its first and last intervals split geometrically (at 2^-1, ..., 2^-levels of
    their width from the end): from rest the acceleration must ramp up from 0 within the first interval,
    which costs O(sqrt(ds)) of time on a uniform grid and O(sqrt(ds 2^-levels)) on this one."""
    k = 2.0 ** -np.arange(levels, 0, -1)
    return np.concatenate([[s[0]], s[0] + k * (s[1] - s[0]), s[1:-1], s[-1] - k[::-1] * (s[-1] - s[-2]),
                           [s[-1]]])


def motion_residual(prob: JerkProblem, sol: JerkSolution) -> float:
    """The largest residual of the interval equations (relative: the step of s, the largest s_dot and
    s_ddot) at ``sol``: 0 for a motion that integrates exactly."""
    v0, a0, h, j = sol.v[:-1], sol.a[:-1], sol.h, sol.j
    ds = np.diff(prob.s)
    r1 = np.abs(v0 * h + a0 * h**2 / 2 + j * h**3 / 6 - ds) / ds
    r2 = np.abs(v0 + a0 * h + j * h**2 / 2 - sol.v[1:]) / max(np.abs(sol.v).max(), 1e-300)
    r3 = np.abs(a0 + j * h - sol.a[1:]) / max(np.abs(sol.a).max(), 1e-300)
    return float(max(r1.max(), r2.max(), r3.max()))


def start_from_toppra(s: np.ndarray, s_grid: np.ndarray, s_dot: np.ndarray) -> dict:
    """The initial guess on the grid ``s`` from TOPP-RA's solution ``s_dot`` on ``s_grid`` (a subset of
    ``s``): s_dot^2 linear in s between TOPP-RA's points (its piecewise-constant s_ddot), that s_ddot
    averaged at the grid points (0 at the ends), the interval durations, and the path jerk that joins
    the accelerations."""
    sd = np.sqrt(np.maximum(np.interp(s, s_grid, s_dot**2), 0.0))
    ds = np.diff(s)
    u = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
    a = np.concatenate([[0.0], 0.5 * (u[1:] + u[:-1]), [0.0]])
    h = 2 * ds / np.maximum(sd[1:] + sd[:-1], 1e-300)
    return {"v": sd, "a": a, "h": h, "j": np.diff(a) / h}


def _septic(tau):
    """The rest-to-rest law p(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 and its first three
    derivatives (p', p'', p''' vanish at tau = 0 and 1)."""
    p = tau**4 * (35 - 84 * tau + 70 * tau**2 - 20 * tau**3)
    d1 = 140 * tau**3 * (1 - tau) ** 3
    d2 = 420 * tau**2 * (1 - tau) ** 2 * (1 - 2 * tau)
    d3 = 840 * tau * (1 - tau) * (5 * tau**2 - 5 * tau + 1)
    return p, d1, d2, d3


def start_slow(prob: JerkProblem) -> dict:
    """A slow feasible initial guess: s(t) = p(t / T) (:func:`_septic`) with T the
    :data:`SLOW_MARGIN` times the shortest duration at which this law meets every limit at the grid
    points (rest to rest only)."""
    lo, hi = np.zeros_like(prob.s), np.ones_like(prob.s)
    for _ in range(60):  # p is increasing on [0, 1]: bisection to 1e-18
        mid = 0.5 * (lo + hi)
        below = _septic(mid)[0] < prob.s
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    tau = 0.5 * (lo + hi)
    tau[0], tau[-1] = 0.0, 1.0
    _, d1, d2, d3 = (x[:, None] for x in _septic(tau))
    need = [np.max(d1[:, 0] / prob.v_bound),
            np.sqrt(np.max(np.abs(prob.q1 * d2 + prob.q2 * d1**2) / prob.a_max)),
            np.cbrt(np.max(np.abs(prob.q3 * d1**3 + 3 * prob.q2 * d1 * d2 + prob.q1 * d3) / prob.j_max))]
    for A, B, C, lim in prob.loads:  # the static part C does not slow down: the dynamic part must fit beside it
        need.append(np.sqrt(np.max(np.abs(A * d2 + B * d1**2) / (lim - np.abs(C)))))
    T = SLOW_MARGIN * max(need)
    v, a = d1[:, 0] / T, d2[:, 0] / T**2
    h = np.diff(tau) * T
    return {"v": v, "a": a, "h": h, "j": np.diff(a) / h}


@loaded
def _force_rate_function(key: str):
    """CasADi Function ``(g, g_dot, g_ddot, d_g, d_g_dot, d_g_ddot, <the other inputs>) -> d force``: the
    directional derivative of the generated ``inverse_dynamics`` force along (d_g, d_g_dot, d_g_ddot)."""
    import casadi as ca

    F = casadi_function(key, "inverse_dynamics")
    ins = [ca.SX.sym(F.name_in(i), F.size1_in(i)) for i in range(F.n_in())]
    if [F.name_in(i) for i in range(3)] != ["g", "g_dot", "g_ddot"] or F.name_out(0) != "force":
        raise RuntimeError(f"retime: {key}'s inverse_dynamics has not the ports (g, g_dot, g_ddot, ...) -> force")
    d = [ca.SX.sym("d_" + F.name_in(i), F.size1_in(i)) for i in range(3)]
    force = F(*ins)[0]
    rate = ca.jtimes(force, ca.vertcat(*ins[:3]), ca.vertcat(*d))
    names = [F.name_in(i) for i in range(F.n_in())]
    return ca.Function("force_rate", ins[:3] + d + ins[3:], [rate], names[:3] + ["d_" + n for n in names[:3]]
                       + names[3:], ["force_rate"])


def force_rate_coefficients(mechanism: Any, coef, g3: np.ndarray, inertia: Any = None, gravity: Any = None,
                            wrench: Any = None, geometry: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d/ds of the force coefficients ``(A, B, C)`` of :func:`~parakin.analysis.retime.force_coefficients`,
    exactly: CasADi AD of the generated inverse dynamics along the path, the ``wrench`` held (a constant (6,),
    or its value (N+1, 6) at each grid point: its own derivative along s is the caller's).

    With ``C = F(g, 0, 0)``, ``A = F(g, 0, g') - C``, ``B = F(g, g', g'') - C``:
    ``C' = dF(g, 0, 0)[g', 0, 0]``, ``A' = dF(g, 0, g')[g', 0, g''] - C'``,
    ``B' = dF(g, g', g'')[g', g'', g3] - C'`` (g3 the path's third derivative).  The force rate along
    s(t) is then ``dF/dt = A s_dddot + (A' + 2 B) s_dot s_ddot + B' s_dot^3 + C' s_dot``.

    Returns
    -------
    A', B', C' : ndarray, shape (N+1, f)
        [N or N m per unit s].
    """
    import casadi as ca

    func = "inverse_dynamics"
    geo = mechanism.geometry_values(func, geometry)
    named = {**shared_inputs(mechanism, func, inertia, gravity)(dict(zip(mechanism.parameters, geo, strict=True))),
             **wrench_inputs(func, wrench), "geometry": np.asarray(geo, dtype=float)}
    fn = _force_rate_function(mechanism.key)
    n = coef.g.shape[0]
    rest = []
    for i in range(6, fn.n_in()):
        value = np.asarray(named.get(fn.name_in(i), np.zeros(fn.size1_in(i))), dtype=float)
        per_point = value.ndim == 2 and value.shape == (n, fn.size1_in(i))  # (a wrench that turns with the platform)
        rest.append(ca.DM(value.T) if per_point else ca.DM(np.tile(value.reshape(-1, 1), (1, n))))
    mapped = fn.map(n, "serial")
    zero = np.zeros_like(coef.g)

    def rate(at, along):
        return np.asarray(mapped(*(ca.DM(x.T) for x in at + along), *rest).full()).T

    dC = rate((coef.g, zero, zero), (coef.g1, zero, zero))
    dA = rate((coef.g, zero, coef.g1), (coef.g1, zero, coef.g2)) - dC
    dB = rate((coef.g, coef.g1, coef.g2), (coef.g1, coef.g2, g3)) - dC
    return dA, dB, dC
