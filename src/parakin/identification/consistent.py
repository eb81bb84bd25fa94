"""Physically consistent standard parameters: a semidefinite programme (cvxpy, optional extra).

A body's 10 parameters (m, h = m c, I_o about the body origin) are physically consistent
(a mass distribution has them: positive mass, an inertia about the centre of mass positive
definite that satisfies the triangle inequalities) exactly when its pseudo-inertia matrix

    P = [[tr(I_o)/2 1 - I_o, h], [h^T, m]]        (4 x 4)

is positive definite (Wensing, Kim, Slotine, "Linear matrix inequalities for physically
consistent inertial parameter identification", IEEE RA-L 2018): P is the second moment
``int [x; 1][x; 1]^T dm`` of the distribution.  The estimate minimizes the weighted residual
of the least-squares fit over the standard parameters (and the friction terms) subject to
``P_b >= eps_b 1`` for every body whose parameters are estimated, plus a small pull towards
the prior values (the description's) that only decides the combinations the data do not
determine.  Solved with Clarabel (an interior-point conic solver, accurate to about 1e-8)
when cvxpy has it, else cvxpy's default.  Needs ``pip install 'parakin[identify]'``.
"""

from __future__ import annotations

import numpy as np

from parakin.identification.estimate import IdentificationError

__all__ = ["pseudo_inertia", "consistent_estimate", "is_consistent", "PRIOR_WEIGHT", "MARGIN"]

PRIOR_WEIGHT = 1e-6
"""Weight of the pull towards the prior, relative to the whitened data term per equation: small
enough to move an identified combination by about 1e-6 of its standard deviation, large enough
for the solver to settle the combinations the data leave free."""

MARGIN = 1e-9
"""P_b >= MARGIN m_b L^2 1 (L the characteristic length): strictly inside the cone, so that the
result passes the inertia checks of :mod:`parakin.dynamics.inertia` after rounding."""


def pseudo_inertia(pi) -> np.ndarray:
    """The 4 x 4 pseudo-inertia ``P`` of a body's 10 parameters (module docstring)."""
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = np.asarray(pi, dtype=float)
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    S = np.trace(I) / 2 * np.eye(3) - I
    h = np.array([hx, hy, hz])
    return np.block([[S, h[:, None]], [h[None, :], np.array([[m]])]])


def is_consistent(pi, bodies) -> bool:
    """Whether every body in ``bodies`` (indices) has a positive definite pseudo-inertia."""
    pi = np.asarray(pi, dtype=float)
    return all(np.linalg.eigvalsh(pseudo_inertia(pi[10 * b:10 * b + 10]))[0] > 0 for b in bodies)


def consistent_estimate(A, y, prior, bodies, free, length: float) -> np.ndarray:
    """The physically consistent parameters minimizing ``|A x - y|^2`` (rows already weighted).

    Parameters
    ----------
    A : ndarray, shape (rows, 10 n_bodies + p_extra)
        The whitened stacked regressor on the standard parameters, then the friction terms.
    y : ndarray, shape (rows,)
        The whitened measured forces.
    prior : ndarray, shape (10 n_bodies,)
        Prior standard parameters (their scale and the pull).
    bodies : sequence of int
        The bodies constrained (the others' parameters stay at the prior: known).
    free : sequence of int
        Indices of the standard parameters estimated (the rest are fixed at the prior).
    length : float
        Characteristic length [m] (scales of the prior pull and the margin).

    Returns
    -------
    x : ndarray, shape (10 n_bodies + p_extra,)

    Raises
    ------
    IdentificationError
        cvxpy missing, or the solver fails.
    """
    try:
        import cvxpy as cp
    except ImportError:
        raise IdentificationError("physically consistent estimates need cvxpy: pip install 'parakin[identify]'") from None
    nstd = len(prior)
    x = cp.Variable(A.shape[1])
    Q, R = np.linalg.qr(A)  # |A x - y|^2 = |R x - Q^T y|^2 + const: a small problem
    c = Q.T @ y
    rows = A.shape[0]
    scale = np.concatenate([_scales(prior, length), np.ones(A.shape[1] - nstd)])
    fixed = [k for k in range(nstd) if k not in set(free)]
    cons = [x[k] == prior[k] for k in fixed]
    for b in bodies:
        p = x[10 * b:10 * b + 10]
        m = max(float(prior[10 * b]), 1e-6)
        S = cp.bmat([[(p[4] + p[7] + p[9]) / 2 - p[4], -p[5], -p[6], p[1]],
                     [-p[5], (p[4] + p[7] + p[9]) / 2 - p[7], -p[8], p[2]],
                     [-p[6], -p[8], (p[4] + p[7] + p[9]) / 2 - p[9], p[3]],
                     [p[1], p[2], p[3], p[0]]])
        cons.append(S >> MARGIN * m * length**2 * np.eye(4))
    pull = cp.sum_squares(cp.multiply(1.0 / scale[:nstd], x[:nstd] - prior))
    problem = cp.Problem(cp.Minimize(cp.sum_squares(R @ x - c) / rows + PRIOR_WEIGHT * pull), cons)
    solver = "CLARABEL" if "CLARABEL" in cp.installed_solvers() else None
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise IdentificationError(f"the semidefinite programme failed: {exc}") from None
    if problem.status not in ("optimal", "optimal_inaccurate") or x.value is None:
        raise IdentificationError(f"the semidefinite programme ended {problem.status}: no physically consistent "
                                  "parameters fit the data (check the data's units and signs)")
    return np.asarray(x.value, dtype=float)


def _scales(prior, length: float) -> np.ndarray:
    """Per standard parameter the scale of its pull: the body's mass times 1, L, L^2."""
    out = np.empty(len(prior))
    for b in range(len(prior) // 10):
        m = max(abs(float(prior[10 * b])), 1e-3)
        out[10 * b] = m
        out[10 * b + 1:10 * b + 4] = m * length
        out[10 * b + 4:10 * b + 10] = m * length**2
    return out
