"""Physically consistent standard parameters: a semidefinite programme (cvxpy, optional extra).

A body's 10 parameters (m, h = m c, I_o about the body origin) are physically consistent
(a mass distribution has them: positive mass, an inertia about the centre of mass positive
definite that satisfies the triangle inequalities) exactly when its pseudo-inertia matrix

    P = [[tr(I_o)/2 1 - I_o, h], [h^T, m]]        (4 x 4)

is positive definite (Wensing, Kim, Slotine, "Linear matrix inequalities for physically
consistent inertial parameter identification", IEEE RA-L 2018): P is the second moment
``int [x; 1][x; 1]^T dm`` of the distribution.  Constraint per estimated body:
``P_b / s >= MARGIN 1`` with s the body's scale (m and m L^2).

Two stages, so that a least-squares estimate that physical parameters can have is returned
unchanged:

1. Feasibility: standard parameters with exactly the least-squares base values,
   ``K pi = pi_b``, nearest the prior (the description's values, scaled norm) under the
   constraints.  Feasible: that is the estimate (the fit is the least-squares one).
2. Otherwise: minimize the weighted residual ``|R (theta - theta_ls)|^2`` (R the triangular
   factor of the whitened base regressor and friction columns, so the objective is near 0
   whatever the data's scale) plus a pull towards the prior of weight :data:`PRIOR_WEIGHT`
   (it settles the combinations the data leave free), under the constraints.

Solved with Clarabel (an interior-point conic solver) when cvxpy has it, else SCS.  Needs
``pip install 'parakin[identify]'``.
"""

from __future__ import annotations

import numpy as np

from parakin.dynamics.inertia import PLAUSIBLE
from parakin.identification.estimate import IdentificationError

__all__ = ["pseudo_inertia", "consistent_estimate", "scales", "PRIOR_WEIGHT", "MARGIN"]

PRIOR_WEIGHT = 1e-6
"""Weight of the pull towards the prior in stage 2, relative to the whitened residual per
equation: it moves an identified combination by about 1e-6 of its standard deviation."""

MARGIN = 1e-6
"""P_b / s >= MARGIN 1: strictly inside the cone by two orders more than the solvers' feasibility
tolerance (1e-8), so that the result passes the inertia checks of :mod:`parakin.dynamics.inertia`
(at 1e-9 a solution violated a triangle inequality by 1e-9 relative); physically nothing: a 1 kg
body of a 0.25 m mechanism needs an inertia of at least 6e-8 kg m^2."""


MIN_MASS = 10 * PLAUSIBLE["mass"][0]
"""Smallest mass of an estimated body [kg]: ten times the plausible minimum of an inertia file
(1e-6 kg), so that the result loads (a body the data cannot see may otherwise go to 0)."""


def pseudo_inertia(pi) -> np.ndarray:
    """The 4 x 4 pseudo-inertia ``P`` of a body's 10 parameters (module docstring)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = np.asarray(pi, dtype=float)
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    S = np.trace(I) / 2 * np.eye(3) - I
    h = np.array([hx, hy, hz])
    return np.block([[S, h[:, None]], [h[None, :], np.array([[m]])]])


def consistent_estimate(K, R, theta_ls, prior, bodies, free, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Physically consistent standard parameters and the extra terms (module docstring).

    Parameters
    ----------
    K : ndarray, shape (r, 10 n_bodies)
        The base combination matrix.
    R : ndarray, shape (r + p_extra, r + p_extra)
        Upper-triangular factor of the whitened stacked regressor (base columns, then the extra
        friction and drive columns): the residual grows by ``|R (theta - theta_ls)|^2``.
    theta_ls : ndarray, shape (r + p_extra,)
        The least-squares estimate.
    prior : ndarray, shape (10 n_bodies,)
        Prior standard parameters (their scale and the pull).
    bodies : sequence of int
        The bodies constrained.
    free : sequence of int
        Indices of the standard parameters estimated (the rest stay at the prior: known).
    length : float
        Characteristic length [m] (the scales).

    Returns
    -------
    pi : ndarray, shape (10 n_bodies,)
    extra : ndarray, shape (p_extra,)

    Raises
    ------
    IdentificationError
        cvxpy missing, or no solver succeeds.
    """
    try:
        import cvxpy as cp
    except ImportError:
        raise IdentificationError("physically consistent estimates need cvxpy: pip install 'parakin[identify]'") from None
    r = K.shape[0]
    s = scales(prior, length)
    u = cp.Variable(len(prior))  # pi = prior + s u: every unknown of order 1
    pi = prior + cp.multiply(s, u)
    fixed = [k for k in range(len(prior)) if k not in set(free)]
    cons = [u[k] == 0 for k in fixed] + _lmis(cp, pi, prior, bodies, length)
    pull = cp.sum_squares(u)
    # stage 1: the least-squares base values themselves (scaled rows of K pi = pi_b)
    row = np.maximum(np.abs(K * s).max(axis=1), 1e-300)
    stage1 = cp.Problem(cp.Minimize(pull), cons + [((K * s) @ u) / row == (theta_ls[:r] - K @ prior) / row])
    if _solve(cp, stage1):
        return prior + s * u.value, np.asarray(theta_ls[r:], dtype=float)
    # stage 2: the best physical fit
    extra = cp.Variable(len(theta_ls) - r)
    xs = np.maximum(np.abs(theta_ls), 1e-300)
    theta = cp.hstack([K @ pi, extra]) if len(theta_ls) > r else K @ pi
    Rs = R * xs[None, :]  # theta in units of |theta_ls|
    resid = Rs @ ((theta - theta_ls) / xs)
    stage2 = cp.Problem(cp.Minimize(cp.sum_squares(resid) + PRIOR_WEIGHT * pull), cons)
    if not _solve(cp, stage2):
        raise IdentificationError(f"the semidefinite programme ended {stage2.status}: no physically consistent "
                                  "parameters fit the data (check the data's units and signs)")
    return prior + s * u.value, (np.asarray(extra.value, dtype=float) if len(theta_ls) > r else np.zeros(0))


def _lmis(cp, pi, prior, bodies, length) -> list:
    """P_b / scale >= MARGIN 1 for every body in ``bodies``."""
    out = []
    for b in bodies:
        p = pi[10 * b:10 * b + 10]
        m = max(float(prior[10 * b]), 1e-6)
        half = (p[4] + p[7] + p[9]) / 2
        P = cp.bmat([[half - p[4], -p[5], -p[6], p[1]],
                     [-p[5], half - p[7], -p[8], p[2]],
                     [-p[6], -p[8], half - p[9], p[3]],
                     [p[1], p[2], p[3], p[0]]])
        d = 1.0 / np.sqrt(m * np.array([length**2, length**2, length**2, 1.0]))
        out.append(cp.multiply(np.outer(d, d), P) >> MARGIN * np.eye(4))
        out.append(p[0] >= MIN_MASS)
    return out


def _solve(cp, problem) -> bool:
    """Clarabel, else SCS; whether one of them found an optimum."""
    for solver in [s for s in ("CLARABEL", "SCS") if s in cp.installed_solvers()] or [None]:
        try:
            problem.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if problem.status == "optimal":
            return True
        if problem.status in ("infeasible", "infeasible_inaccurate"):
            return False
    return False


def scales(prior, length: float) -> np.ndarray:
    """Per standard parameter its scale: the body's mass times 1, L, L^2 (1 g at least)."""
    out = np.empty(len(prior))
    for b in range(len(prior) // 10):
        m = max(abs(float(prior[10 * b])), 1e-3)
        out[10 * b] = m
        out[10 * b + 1:10 * b + 4] = m * length
        out[10 * b + 4:10 * b + 10] = m * length**2
    return out
