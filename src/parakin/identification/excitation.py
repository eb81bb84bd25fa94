"""Exciting trajectories: periodic motions whose stacked base regressor is well conditioned.

Each pose coordinate follows a finite Fourier series of period T = 2 pi / w around a centre
pose c (Swevers, Ganseman, Tukel, De Schutter, Van Brussel 1997):

    g_j(t) = c_j + sum_{k=1..H} a_jk sin(k w t) + b_jk (cos(k w t) - 1)

so that g(0) = c, and g, g_dot, g_ddot are periodic (a recording may repeat it and average).
The coefficients minimize, over the N samples of one period, the smooth bound

    tr(M_n^-1) = sum_j M_jj (M^-1)_jj,   M = W^T W,   M_n = D^-1 M D^-1,  D = diag(M)^(1/2)

of the condition number of the column-equilibrated regressor W (stacked over the samples) of the
base parameters and, by default, the friction terms identify() estimates with them:
cond(M_n) <= tr(M_n) tr(M_n^-1) = r tr(M_n^-1), and tr(M_n^-1) >= r with equality only for
orthogonal columns.  Subject to, at every sample: the pose inside the description's
``[workspace]`` box, every joint-limit margin >= 0, ``|g_dot_j| <= v_max_j`` and
``|g_ddot_j| <= a_max_j`` (and, when given, the actuators' ``|q_dot_i|`` and ``|q_ddot_i|``
limits).  Solved with IPOPT on CasADi's exact gradients (the generated
CasADi regressor and joint-limit Functions), from several random starts; the best feasible
result is returned with its condition number ``cond(W_n)`` (2-norm, equilibrated columns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from parakin import budget
from parakin.analysis.trajectory import with_unit
from parakin.identification.base import BaseParameters, base_parameters
from parakin.identification.estimate import IdentificationError
from parakin.identification.friction import DEFAULT_WIDTH, TERMS
from parakin.runtime import artifacts

__all__ = ["ExcitingTrajectory", "exciting_trajectory", "fourier", "equilibrated_condition"]

SAFETY = 0.95
"""The rate and acceleration limits at the optimiser's samples, relative to the stated ones: between
samples a band-limited signal of N >= 12 samples per period of its fastest harmonic peaks at most
1 - cos(pi / 12) = 3.4% above them."""

JOINT_MARGIN = 0.02
"""Joint-limit margin kept at the samples, relative to each joint's range (the same reason)."""

MAX_SAMPLES = 2000  # samples per period the optimiser sees (each a regressor evaluation in its graph)


@dataclass(frozen=True)
class ExcitingTrajectory:
    """An optimised periodic trajectory.

    Attributes
    ----------
    centre : ndarray, shape (n_g,)
        c [m or rad].
    a, b : ndarray, shape (n_g, H)
        Sine and cosine coefficients [m or rad].
    period : float
        T [s].
    condition : float
        Condition number of the equilibrated stacked base regressor over ``samples`` samples.
    start_condition : float
        The same for the best random start (a random trajectory of the same length, inside the limits).
    samples : int
        N.
    """

    centre: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    condition: float
    start_condition: float
    samples: int

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, g_dot, g_ddot)`` (n, n_g) at times ``t`` (n,) [s]."""
        return fourier(np.asarray(t, dtype=float), self.centre, self.a, self.b, 2 * math.pi / self.period)

    def csv_text(self, mech: Any, dt: float, periods: int = 1) -> str:
        """The trajectory as a CSV ``parakin simulate --trajectory`` reads (t, g, g_dot, g_ddot in SI;
        header cells with units), sampled every ``dt`` [s] over ``periods`` periods."""
        n = int(round(periods * self.period / dt)) + 1
        budget.check(n * 10 * len(self.centre) * 30, f"an exciting trajectory of {n} samples", "raise dt")
        t = np.arange(n) * dt
        g, gd, gdd = self.sample(t)
        units = [c.unit for c in mech.spec.pose.coordinates]
        header = ([with_unit("t", "s")] + [with_unit(c, u) for c, u in zip(mech.coordinates, units)]
                  + [with_unit(c + "_dot", u + "/s") for c, u in zip(mech.coordinates, units)]
                  + [with_unit(c + "_ddot", u + "/s^2") for c, u in zip(mech.coordinates, units)])
        data = np.column_stack([t, g, gd, gdd]) + 0.0
        row = ",".join(["%.17g"] * data.shape[1])
        return ",".join(header) + "\n" + "".join(row % tuple(r) + "\n" for r in data.tolist())


def fourier(t, centre, a, b, w, xp=np):
    """The Fourier trajectory (module docstring) and its two derivatives at ``t`` (n,): (n, n_g) each."""
    k = np.arange(1, a.shape[1] + 1)
    s, c = xp.sin(np.outer(t, k) * w), xp.cos(np.outer(t, k) * w)
    g = centre[None, :] + s @ a.T + (c - 1) @ b.T
    gd = (c * (k * w)) @ a.T - (s * (k * w)) @ b.T
    gdd = -(s * (k * w) ** 2) @ a.T - (c * (k * w) ** 2) @ b.T
    return g, gd, gdd


def equilibrated_condition(W) -> float:
    """2-norm condition number of a stacked regressor (rows, p) with unit-norm columns."""
    W = np.asarray(W, dtype=float).reshape(-1, np.shape(W)[-1])
    n = np.linalg.norm(W, axis=0)
    if not np.all(n > 0):
        return float("inf")
    s = np.linalg.svd(W / n, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def exciting_trajectory(mech: Any, *, period: float = 10.0, harmonics: int = 5, samples: int = 60,
                        centre=None, amplitude=None, v_max=None, a_max=None, base: BaseParameters | None = None,
                        starts: int = 3, seed: int = 0, margin: float = 0.05, gravity=(0.0, 0.0, -9.81),
                        geometry: Any = None, max_iterations: int = 200, friction=TERMS,
                        width: float = DEFAULT_WIDTH, q_dot_max=None, q_ddot_max=None) -> ExcitingTrajectory:
    """An exciting periodic trajectory (module docstring).

    Parameters
    ----------
    mech : Mechanism
    period : float
        T [s].
    harmonics : int
        H, Fourier terms per coordinate.
    samples : int
        N, samples of one period in the objective and the constraints (the result is checked
        on 10 N afterwards by the tests; constraints hold between samples up to the
        interpolation error of a band-limited signal).
    centre : array_like, shape (n_g,), optional
        c (default the middle of the ``[workspace]`` box).
    amplitude : array_like, shape (n_g,), optional
        Scale of the random starts per coordinate (default a quarter of the box's width).
    v_max, a_max : array_like, shape (n_g,), optional
        Limits of |g_dot|, |g_ddot| [per s, per s^2] (default: amplitude times 2 pi H / T and its square:
        the fastest harmonic at the start's amplitude).
    base : BaseParameters, optional
        Default :func:`~parakin.identification.base.base_parameters`.
    starts, seed, max_iterations : int
        Random starts (each shrunk until it is inside the limits), their seed, IPOPT's iterations per start.
    margin : float
        Fraction of the box's width kept free at either side.
    gravity, geometry
        As for the dynamics.
    friction : sequence of str
        Friction terms whose columns join the regressor (:mod:`parakin.identification.friction`;
        () for the inertial base parameters alone).
    width : float
        Width of the smooth Coulomb sign [m/s or rad/s].
    q_dot_max, q_ddot_max : float or array_like, shape (f,), optional
        Limits of the actuators' |q_dot| [m/s or rad/s] and |q_ddot| [per s^2] (a drive's speed and
        acceleration), as constraints at every sample.

    Returns
    -------
    ExcitingTrajectory

    Raises
    ------
    IdentificationError
        No start inside the limits, or IPOPT fails from every start.
    """
    import casadi as ca

    _check_options(period, harmonics, samples, starts)
    base = base if base is not None else base_parameters(mech, geometry=geometry, gravity=gravity)
    geo = mech.geometry_values("exciting_trajectory", geometry)
    lo, hi, lo_in, hi_in, c0, amp, w, vmax, amax = _limits(mech, period, harmonics, centre, amplitude, v_max, a_max,
                                                           margin)
    t = np.arange(samples) * (period / samples)
    # at the N samples the limits are tightened (SAFETY) so that they hold between them too; every
    # candidate is then checked on 10 N samples against the limits themselves
    actuator = _actuator_limits(mech, q_dot_max, q_ddot_max)
    safe = tuple(None if v is None else SAFETY * v for v in actuator)
    problem = _problem(ca, mech, base, t, c0, w, harmonics, geo, gravity, lo_in, hi_in, SAFETY * vmax, SAFETY * amax,
                       _friction_terms(friction), width, safe)
    fine = np.arange(10 * samples) * (period / (10 * samples))
    rng = np.random.default_rng(seed)
    best, best_start = None, math.inf
    for _ in range(starts):
        x0 = _feasible_start(mech, rng, t, c0, amp, w, harmonics, geo, lo_in, hi_in, SAFETY * vmax, SAFETY * amax, safe)
        x = None if x0 is None else problem["solve"](x0, max_iterations)
        best_start = best_start if x0 is None else min(best_start, problem["condition"](x0))
        if x is not None and _inside(mech, x, fine, c0, w, harmonics, geo, lo, hi, vmax, amax, actuator) and (
                best is None or problem["condition"](x) < problem["condition"](best)):
            best = x
    if best is None:
        raise IdentificationError("exciting_trajectory: no start inside the limits, or IPOPT failed from every "
                                  "start: lower the amplitude or move the centre")
    a, b = _unpack(best, len(c0), harmonics)
    return ExcitingTrajectory(c0, a, b, float(period), problem["condition"](best), best_start, int(samples))


def _actuator_limits(mech, q_dot_max, q_ddot_max) -> tuple:
    out = tuple(None if v is None else np.broadcast_to(np.asarray(v, dtype=float), (mech.f,))
                for v in (q_dot_max, q_ddot_max))
    if any(v is not None and not np.all(np.isfinite(v) & (v > 0)) for v in out):
        raise ValueError("exciting_trajectory: q_dot_max and q_ddot_max must be positive numbers")
    return out


def _friction_terms(friction) -> tuple[str, ...]:
    friction = tuple(friction)
    if any(t not in TERMS for t in friction):
        raise ValueError(f"exciting_trajectory: friction terms must be among {', '.join(TERMS)}, got {list(friction)}")
    return tuple(t for t in TERMS if t in friction)


MAX_HARMONICS = 50
"""The most Fourier terms per coordinate (the identification literature uses 3 to 10)."""


def _check_options(period, harmonics, samples, starts) -> None:
    for name, v, lo in (("harmonics", harmonics, 1), ("samples", samples, 2), ("starts", starts, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"exciting_trajectory: {name} must be an integer >= {lo}, got {v!r}")
    if samples > MAX_SAMPLES:
        raise ValueError(f"exciting_trajectory: samples must be at most {MAX_SAMPLES}, got {samples}")
    # the NLP has 2 harmonics coefficients per coordinate and its CasADi graph grows with harmonics x
    # samples: 100000 harmonics took 4.3 GB and minutes before IPOPT's first iteration (a reviewer's find)
    if harmonics > MAX_HARMONICS:
        raise ValueError(f"exciting_trajectory: harmonics must be at most {MAX_HARMONICS} (a periodic excitation "
                         f"needs a few; the problem grows with harmonics x samples), got {harmonics}")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise ValueError(f"exciting_trajectory: period must be a positive number [s], got {period!r}")


def _limits(mech, period, harmonics, centre, amplitude, v_max, a_max, margin):
    """The box (and inside its margins), the centre, the start amplitude, w and the rate limits."""
    box = {n: (lo, hi) for n, lo, hi in mech.spec.workspace}
    missing = [c for c in mech.coordinates if c not in box]
    if missing:
        raise ValueError(f"exciting_trajectory: the [workspace] box does not bound {', '.join(missing)}")
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    width = hi - lo
    c0 = (lo + hi) / 2 if centre is None else np.asarray(centre, dtype=float)
    amp = width / 4 if amplitude is None else np.asarray(amplitude, dtype=float)
    w = 2 * math.pi / period
    vmax = amp * harmonics * w if v_max is None else np.asarray(v_max, dtype=float)
    amax = amp * (harmonics * w) ** 2 if a_max is None else np.asarray(a_max, dtype=float)
    return lo, hi, lo + margin * width, hi - margin * width, c0, amp, w, vmax, amax


def _unpack(x, ng, H):
    x = np.asarray(x, dtype=float).reshape(2, ng, H)
    return x[0], x[1]


def _problem(ca, mech, base, t, c0, w, H, geo, gravity, lo, hi, vmax, amax, friction, width,
             actuator=(None, None)) -> dict:
    """The NLP: objective tr(M_n^-1), constraints per sample; callables to solve and to rate."""
    ng, n = len(c0), len(t)
    x = ca.MX.sym("x", 2 * ng * H)
    a = ca.reshape(x[:ng * H], H, ng).T  # (ng, H), row-major as _unpack
    b = ca.reshape(x[ng * H:], H, ng).T
    k = np.arange(1, H + 1)
    S, C = np.sin(np.outer(t, k) * w), np.cos(np.outer(t, k) * w)
    G = (ca.DM(np.tile(c0, (n, 1))) + ca.DM(S) @ a.T + ca.DM(C - 1) @ b.T).T  # (ng, n)
    GD = (ca.DM(C * (k * w)) @ a.T - ca.DM(S * (k * w)) @ b.T).T
    GDD = (-ca.DM(S * (k * w) ** 2) @ a.T - ca.DM(C * (k * w) ** 2) @ b.T).T
    reg = artifacts.casadi_function(mech.key, "dynamics_regressor").map(n)
    nb = 10 * len(mech.body_names)
    Y = reg(G, GD, GDD, ca.DM(list(gravity)), ca.DM(list(geo)))[0]  # (f nb, n)
    cols = list(base.independent)
    rows = [ca.reshape(Y[:, i], nb, mech.f).T[:, cols] for i in range(n)]  # (f, r) each
    if friction:  # the friction columns of parakin.identification.friction, actuator by actuator
        qd = artifacts.casadi_function(mech.key, "inverse_velocity").map(n)(G, GD, ca.DM(list(geo)))[0]  # (f, n)
        for i in range(n):
            col = {"coulomb": ca.tanh(qd[:, i] / width), "viscous": qd[:, i], "offset": ca.DM.ones(mech.f)}
            diag = [ca.diag(col[term]) for term in friction]
            rows[i] = ca.horzcat(rows[i], *[d[:, j] for j in range(mech.f) for d in diag])
    W = ca.vertcat(*rows)
    M = W.T @ W
    d = ca.diag(M)
    Minv = ca.inv(M)
    objective = ca.sum1(d * ca.diag(Minv))
    g_cons = [ca.vec(G), ca.vec(GD), ca.vec(GDD)]
    lbg = [np.tile(lo, n), np.tile(-vmax, n), np.tile(-amax, n)]
    ubg = [np.tile(hi, n), np.tile(vmax, n), np.tile(amax, n)]
    qd_max, qdd_max = actuator
    if qd_max is not None:
        QD = artifacts.casadi_function(mech.key, "inverse_velocity").map(n)(G, GD, ca.DM(list(geo)))[0]
        g_cons.append(ca.vec(QD))
        lbg.append(np.tile(-qd_max, n))
        ubg.append(np.tile(qd_max, n))
    if qdd_max is not None:
        QDD = artifacts.casadi_function(mech.key, "inverse_acceleration").map(n)(G, GD, GDD, ca.DM(list(geo)))[0]
        g_cons.append(ca.vec(QDD))
        lbg.append(np.tile(-qdd_max, n))
        ubg.append(np.tile(qdd_max, n))
    if mech.has_joint_limits:
        lim = artifacts.casadi_function(mech.key, "joint_limits").map(n)
        margin = lim(G, ca.DM(mech.default_limit_vector), ca.DM(list(geo)))[0]
        g_cons.append(ca.vec(margin))
        span = np.diff(mech.limit_table[1], axis=1).ravel()
        lbg.append(np.tile(JOINT_MARGIN * span, n))
        ubg.append(np.full(margin.numel(), np.inf))
    nlp = {"x": x, "f": ca.log(objective), "g": ca.vertcat(*g_cons)}
    cond_f = ca.Function("W", [x], [W])
    lbg, ubg = np.concatenate(lbg), np.concatenate(ubg)

    def solve(x0, iterations):
        opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": int(iterations), "ipopt.tol": 1e-6,
                "ipopt.hessian_approximation": "limited-memory", "ipopt.sb": "yes"}
        solver = ca.nlpsol("excite", "ipopt", nlp, opts)
        res = solver(x0=x0, lbg=lbg, ubg=ubg)
        xs = np.asarray(res["x"]).ravel()
        gv = np.asarray(res["g"]).ravel()
        feasible = np.all(gv >= lbg - 1e-7 * (1 + np.abs(lbg))) and np.all(gv <= ubg + 1e-7 * (1 + np.abs(ubg)))
        return xs if feasible and np.all(np.isfinite(xs)) else None

    return {"solve": solve, "condition": lambda xv: equilibrated_condition(np.asarray(cond_f(xv)))}


def _inside(mech, x, t, c0, w, H, geo, lo, hi, vmax, amax, actuator=(None, None)) -> bool:
    """Whether the trajectory of coefficients ``x`` keeps every limit at the times ``t``."""
    a, b = _unpack(x, len(c0), H)
    return _keeps_limits(mech, *fourier(t, c0, a, b, w), geo, lo, hi, vmax, amax, actuator)


def _keeps_limits(mech, g, gd, gdd, geo, lo, hi, vmax, amax, actuator) -> bool:
    """The box, the coordinate rates, the joint limits (or the reach) and the actuator limits."""
    if not (np.all((g >= lo) & (g <= hi)) and np.all(np.abs(gd) <= vmax) and np.all(np.abs(gdd) <= amax)):
        return False
    geometry = dict(zip(mech.parameters, geo))
    res = mech.joint_limits(g, geometry=geometry, errors="mask") if mech.has_joint_limits else \
        mech.inverse_kinematics(g, geometry=geometry, errors="mask")
    if not np.all(res.valid):
        return False
    qd_max, qdd_max = actuator
    if qd_max is None and qdd_max is None:
        return True
    m = mech.motion(g, gd, gdd, geometry=geometry, errors="mask", limits=False)
    if not np.all(m.valid):
        return False
    return bool((qd_max is None or np.all(np.abs(m.value.q_a_dot) <= qd_max))
                and (qdd_max is None or np.all(np.abs(m.value.q_a_ddot) <= qdd_max)))


def _feasible_start(mech, rng, t, c0, amp, w, H, geo, lo, hi, vmax, amax, actuator=(None, None)):
    """Random coefficients (1/k decay), shrunk by halves until every sample is inside the limits."""
    ng = len(c0)
    raw = rng.standard_normal((2, ng, H)) / np.arange(1, H + 1) * amp[None, :, None] / H
    for _ in range(12):
        if _keeps_limits(mech, *fourier(t, c0, raw[0], raw[1], w), geo, lo, hi, vmax, amax, actuator):
            return raw.reshape(-1)
        raw = raw / 2
    return None
