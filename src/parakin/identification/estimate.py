"""Least-squares estimates of linear parameters with their standard deviations.

The stacked model ``y = W theta + e`` (samples n, actuators f, parameters p; rows sample by
sample), with noise e independent between samples, of variance sigma_i^2 on actuator i:

* ordinary least squares: ``theta = W^+ y``, one pooled variance
  ``s^2 = |r|^2 / (n f - p)``, covariance ``s^2 (W^T W)^-1``;
* weighted least squares (Gautier 1997, "Dynamic identification of robots with power model"):
  sigma_i^2 from the OLS residuals of actuator i, ``|r_i|^2 / (n - p / f)`` (the degrees of
  freedom shared out among the actuators), the rows of actuator i divided by sigma_i, then OLS
  on the weighted rows; covariance ``s_w^2 (W_w^T W_w)^-1`` with the weighted residual
  variance s_w^2 (about 1 when the weights are right: it corrects them when they are not).

Standard deviations are the square roots of the covariance's diagonal.  The solve is a QR of
the column-scaled matrix (the columns' units differ by orders of magnitude), refused when
that matrix's condition number exceeds :data:`MAX_CONDITION`: the data then do not excite
the parameters and any estimate would be noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LeastSquares", "least_squares", "MAX_CONDITION", "IdentificationError", "MissingDriveError"]

MAX_CONDITION = 1e10
"""Largest condition number of the column-scaled stacked regressor accepted: beyond it a
parameter's estimate moves by more than 1e10 times the data's relative noise (1e-6 relative
noise then gives a 1e4 relative error): not identified."""


class IdentificationError(ValueError):
    """The data cannot identify the parameters (the message says why and what to change)."""


class MissingDriveError(IdentificationError):
    """Motor torques, currents or rotor inertias without the drive data they need.

    ``what`` (e.g. "motor torques"), ``need`` (what is missing) and ``keyword`` (the argument of
    :func:`~parakin.identification.run.identify` that gives it) let an interface name its own
    option instead (the command line: ``--inertia`` with a ``[transmission]`` table,
    ``--torque-constant``)."""

    def __init__(self, what: str, need: str, keyword: str):
        self.what, self.need, self.keyword = what, need, keyword
        super().__init__(f"{what} need {need}: give {keyword}=")


@dataclass(frozen=True)
class LeastSquares:
    """A least-squares estimate.

    Attributes
    ----------
    theta, std : ndarray, shape (p,)
        The estimates and their standard deviations (the parameters' units).
    cov : ndarray, shape (p, p)
        Their covariance.
    sigma : ndarray, shape (f,)
        The noise standard deviation per actuator estimated from the (OLS) residuals.
    rms : ndarray, shape (f,)
        Residual RMS per actuator of this estimate (the force units).
    residual : ndarray, shape (n, f)
        ``y - W theta``.
    weighted : bool
        Weighted (True) or ordinary least squares.
    condition : float
        Condition number of the column-scaled (and weighted) stacked regressor.
    """

    theta: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    sigma: np.ndarray
    rms: np.ndarray
    residual: np.ndarray
    weighted: bool
    condition: float


def least_squares(W, y, *, weighted: bool = True) -> LeastSquares:
    """OLS or WLS of ``y = W theta`` (module docstring).

    Parameters
    ----------
    W : array_like, shape (n, f, p)
        The regressor per sample and actuator.
    y : array_like, shape (..., n, f)
        The measured forces (the rows' units); a leading batch of data sets (noise draws)
        is solved at once, every result then with that batch in front.
    weighted : bool
        Weighted least squares (weights from the OLS residual variance per actuator).

    Returns
    -------
    LeastSquares

    Raises
    ------
    IdentificationError
        Fewer rows than parameters, non-finite values, or a regressor the data do not excite
        (condition number over :data:`MAX_CONDITION`).
    """
    W = np.asarray(W, dtype=float)
    y = np.asarray(y, dtype=float)
    if W.ndim != 3 or y.shape[-2:] != W.shape[:2]:
        raise IdentificationError(f"least_squares: expected W (n, f, p) and y (..., n, f), got {W.shape} and {y.shape}")
    n, f, p = W.shape
    batch = y.shape[:-2]
    if n * f <= p:
        raise IdentificationError(f"{n} samples of {f} actuators give {n * f} equations for {p} parameters: "
                                  "record more samples")
    if not (np.isfinite(W).all() and np.isfinite(y).all()):
        raise IdentificationError("the regressor or the forces have NaN or infinite values")
    cond = _condition(W.reshape(-1, p))
    theta, inv_normal = _solve(W, y, np.ones(batch + (f,)))
    r = y - np.einsum("nfp,...p->...nf", W, theta)
    sigma = np.sqrt(np.sum(r**2, axis=-2) / (n - p / f))
    if not weighted:
        s2 = np.sum(r**2, axis=(-2, -1)) / (n * f - p)
        return _result(theta, s2[..., None, None] * inv_normal, sigma, r, False, cond)
    # an exact fit on an actuator would give it an infinite weight: its sigma is the largest instead
    sigma = np.where(sigma > 0, sigma, np.maximum(sigma.max(axis=-1, keepdims=True), 1e-300))
    scale = 1.0 / sigma  # (..., f)
    theta, inv_normal = _solve(W, y, scale)
    res = y - np.einsum("nfp,...p->...nf", W, theta)
    s2 = np.sum((res * scale[..., None, :]) ** 2, axis=(-2, -1)) / (n * f - p)
    return _result(theta, s2[..., None, None] * inv_normal, sigma, res, True, cond)


def _result(theta, cov, sigma, r, weighted, cond) -> LeastSquares:
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=-2, axis2=-1), 0.0))
    return LeastSquares(theta, std, cov, sigma, np.sqrt(np.mean(r**2, axis=-2)), r, weighted, cond)


def _condition(A: np.ndarray) -> float:
    """Condition number of A (rows, p) with unit-norm columns; refused over :data:`MAX_CONDITION`."""
    norms = np.linalg.norm(A, axis=0)
    if not np.all(norms > 0):
        k = int(np.flatnonzero(norms == 0)[0])
        raise IdentificationError(f"parameter {k + 1} has no effect on the data (its column is zero): the motion "
                                  "does not excite it; record an exciting trajectory")
    sv = np.linalg.svd(A / norms, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if not cond <= MAX_CONDITION:
        raise IdentificationError(f"the data do not excite the parameters (condition number {cond:.3g} of the "
                                  f"scaled regressor, more than {MAX_CONDITION:g}): record an exciting trajectory "
                                  "(parakin.identification.exciting_trajectory) or leave out terms")
    return cond


def _solve(W: np.ndarray, y: np.ndarray, scale: np.ndarray):
    """theta (..., p) minimizing the rows scaled by ``scale`` (..., f) and (A_w^T A_w)^-1 (..., p, p).

    Corrected semi-normal equations (Bjorck, *Numerical Methods for Least Squares Problems*, 1996,
    2.5.3): the normal matrix of the column-scaled rows is summed from one Gram matrix per actuator
    (a batch of data sets costs p x p per set, not a QR each), solved by Cholesky, then refined
    twice with the residual computed from W itself; that recovers the accuracy of a QR solve
    while cond^2 eps < 1 (cond <= 1e8 here, :data:`MAX_CONDITION` refuses beyond 1e10 only)."""
    norms = np.linalg.norm(W.reshape(-1, W.shape[-1]), axis=0)
    Ws = W / norms
    gram = np.einsum("nfp,nfq->fpq", Ws, Ws)  # (f, p, p)
    normal = np.einsum("...f,fpq->...pq", scale**2, gram)
    L = np.linalg.cholesky(normal)

    def apply_inverse(v):  # normal^-1 v, v (..., p)
        z = np.linalg.solve(L, v[..., None])
        return np.linalg.solve(np.swapaxes(L, -1, -2), z)[..., 0]

    w2 = scale[..., None, :] ** 2
    x = apply_inverse(np.einsum("nfp,...nf->...p", Ws, w2 * y))
    for _ in range(2):
        r = y - np.einsum("nfp,...p->...nf", Ws, x)
        x = x + apply_inverse(np.einsum("nfp,...nf->...p", Ws, w2 * r))
    eye = np.broadcast_to(np.eye(len(norms)), normal.shape)
    inv_normal = _apply_inverse_matrix(L, eye) / np.outer(norms, norms)
    return x / norms, inv_normal


def _apply_inverse_matrix(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(L L^T)^-1 B for a (batch of) Cholesky factor(s) L."""
    return np.linalg.solve(np.swapaxes(L, -1, -2), np.linalg.solve(L, B))
