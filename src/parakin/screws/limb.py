"""Velocity and acceleration of one limb (serial chain), paper Eqs. 2-5 and 10-16.

A limb is given by the unit twists of its 1-DOF joints at the current
configuration, ``twists`` of shape ``(..., n, 6)``: one row per joint, joints
numbered from the base, each twist ``(v; w)`` referred to the current position
of the platform reference point O' on base-frame axes.

For the *generalized Jacobian* of a limb (Eq. 2) append its ``6 - n``
restriction twists after the joint twists, giving ``(..., 6, 6)``: the
functions below that invert a limb Jacobian need that square form.

Layouts (pinned by tests):

* limb Jacobian ``J[..., :, j]`` is the twist of joint j, shape ``(..., 6, n)``;
* limb Hessian ``H[..., K, j, k]`` is the K-th component of ``[$_j, $_k]`` for
  j < k and zero otherwise, shape ``(..., 6, n, n)`` (layer first, Fig. 1);
* accelerator ``A = (v_dot - w x v; w_dot)`` (Eq. 13), v_dot the ordinary
  acceleration of O'.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from parakin.errors import SingularConfigurationError
from parakin.formulas import screw_formulas as sf
from parakin.inputs import broadcast_batch, real_array

__all__ = [
    "limb_jacobian",
    "limb_hessian",
    "limb_accelerator",
    "generalized_jacobian_inverse",
    "limb_inverse_velocity",
    "limb_inverse_acceleration",
]

# Relative size |w.$| / (|w| |$|) below which a wrench counts as reciprocal
# to a twist.  Rounding in the inputs leaves ~1e-16 * cond of that, so 1e-9
# accepts bases computed in double precision for J_i with condition numbers up
# to ~1e6 and still flags a wrong basis, whose relative products are O(1).
RECIPROCITY_RTOL = 1e-9


def _twists(twists, func: str, name: str = "twists", square: bool = False) -> np.ndarray:
    if square:
        return real_array(twists, name, func, (6, 6), hint=" (a generalized limb Jacobian's 6 twists: joint twists, "
                          "then restriction twists)")
    return real_array(twists, name, func, ("n", 6), nonempty=True)


def _rates(x, n: int, func: str, name: str) -> np.ndarray:
    return real_array(x, name, func, (n,))


def _split(T: np.ndarray) -> tuple:
    return tuple(T[..., K] for K in range(6))


def limb_jacobian(twists: ArrayLike) -> np.ndarray:
    """Limb Jacobian ``J_i = [$_1, ..., $_n]`` (Eqs. 2-3).

    Parameters
    ----------
    twists : array_like, shape (..., n, 6)
        Joint unit twists, joints numbered from the base, referred to O'.

    Returns
    -------
    J : ndarray, shape (..., 6, n)
        Column j is the twist of joint j; ``$_t = J theta_dot``.
    """
    T = _twists(twists, "limb_jacobian")
    return np.ascontiguousarray(np.swapaxes(T, -1, -2))


def limb_hessian(twists: ArrayLike) -> np.ndarray:
    """Limb Hessian from Lie brackets of the joint twists (Eq. 12, Fig. 1).

    Parameters
    ----------
    twists : array_like, shape (..., n, 6)
        Joint unit twists (or the 6 generalized twists), numbered from the base.

    Returns
    -------
    H : ndarray, shape (..., 6, n, n)
        Layer first: ``H[..., K, j, k]`` = K-th component of ``[$_j, $_k]`` for
        ``j < k``, zero for ``j >= k``.  The accelerator's quadratic term is
        ``theta_dot^T H[K] theta_dot`` (Eqs. 13, 15).
    """
    T = _twists(twists, "limb_hessian")
    n = T.shape[-2]
    B = np.stack(sf.bracket(_split(T[..., :, None, :]), _split(T[..., None, :, :])), axis=-1)
    B = B * np.triu(np.ones((n, n)), 1)[..., None]
    return np.ascontiguousarray(np.moveaxis(B, -1, -3))


def limb_accelerator(twists: ArrayLike, theta_dot: ArrayLike, theta_ddot: ArrayLike) -> np.ndarray:
    """Accelerator of the distal body, ``A = J th_ddot + th_dot^T H th_dot`` (Eq. 13).

    Evaluated in O(n) as ``sum_k th_ddot_k $_k + th_dot_k [S_k, $_k]`` with
    ``S_k = sum_{j<k} th_dot_j $_j`` (bilinearity of the bracket), which is
    the same sum as Eq. 13 without forming H.

    Parameters
    ----------
    twists : array_like, shape (..., n, 6)
        Joint unit twists, numbered from the base, referred to O'.
    theta_dot : array_like, shape (..., n)
        Joint rates [rad/s or m/s].
    theta_ddot : array_like, shape (..., n)
        Joint accelerations [rad/s^2 or m/s^2].

    Returns
    -------
    A : ndarray, shape (..., 6)
        ``(v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2].
    """
    func = "limb_accelerator"
    T = _twists(twists, func)
    n = T.shape[-2]
    qd = _rates(theta_dot, n, func, "theta_dot")
    qdd = _rates(theta_ddot, n, func, "theta_ddot")
    broadcast_batch(func, twists=T.shape[:-2], theta_dot=qd.shape[:-1], theta_ddot=qdd.shape[:-1])
    weighted = T * qd[..., None]
    S = np.cumsum(weighted, axis=-2) - weighted  # exclusive prefix sums S_k
    quad = np.stack(sf.bracket(_split(S), _split(weighted)), axis=-1).sum(axis=-2)
    return np.einsum("...jK,...j->...K", T, qdd) + quad


def scale_of_products(W: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Scale for relative tolerances on reciprocal products, for every pair (j, k).

    ``|w_j| |$_k|``, the Cauchy-Schwarz bound of the reciprocal product of
    wrench w_j and twist $_k.
    """
    return np.linalg.norm(W, axis=-1)[..., :, None] * np.linalg.norm(T, axis=-1)[..., None, :]


def generalized_jacobian_inverse(twists: ArrayLike, wrenches: ArrayLike | None = None) -> np.ndarray:
    """Inverse of a limb's generalized Jacobian (Eq. 4).

    With a wrench basis, row j is ``w_j^T / (w_j^T $_j)``, where ``w_j`` is
    reciprocal to every twist but ``$_j`` (the paper's ``J_a,i^L`` and
    ``J_c,i^L``); without one, the inverse is computed numerically.

    Parameters
    ----------
    twists : array_like, shape (..., 6, 6)
        The n joint twists followed by the 6 - n restriction twists, referred
        to O' (the columns of ``J_i``, as rows).
    wrenches : array_like, shape (..., 6, 6), optional
        ``wrenches[..., j, :]`` reciprocal to all twists except twist j.  It
        is checked: a basis that is not reciprocal raises ``ValueError``.

    Returns
    -------
    J_inv : ndarray, shape (..., 6, 6)
        ``theta_dot = J_inv $_t``.

    Raises
    ------
    SingularConfigurationError
        If the twists are linearly dependent (``J_i`` singular).
    """
    func = "generalized_jacobian_inverse"
    T = _twists(twists, func, square=True)
    if wrenches is None:
        J = np.swapaxes(T, -1, -2)
        cond = np.linalg.cond(J)
        if np.any(~np.isfinite(cond) | (cond > 1e12)):
            raise SingularConfigurationError(
                f"{func}: the limb twists are linearly dependent (condition number "
                f"{float(np.max(cond)):.3g}); J_i is singular"
            )
        return np.linalg.inv(J)
    W = _twists(wrenches, func, name="wrenches", square=True)
    broadcast_batch(func, twists=T.shape[:-2], wrenches=W.shape[:-2])
    P = np.einsum("...jK,...kK->...jk", W, T)
    scale = scale_of_products(W, T)
    off = P * (1.0 - np.eye(6))
    if np.any(np.abs(off) > RECIPROCITY_RTOL * scale):
        j, k = np.unravel_index(np.argmax(np.abs(off) / scale, axis=None) % 36, (6, 6))
        raise ValueError(
            f"{func}: wrenches[{j}] is not reciprocal to twists[{k}] "
            f"(relative product above {RECIPROCITY_RTOL:g}); it must be reciprocal to "
            "every twist except its own"
        )
    diag = np.diagonal(P, axis1=-2, axis2=-1)
    if np.any(np.abs(diag) <= RECIPROCITY_RTOL * np.diagonal(scale, axis1=-2, axis2=-1)):
        raise SingularConfigurationError(
            f"{func}: a wrench is reciprocal to its own twist too; J_i is singular"
        )
    return W / diag[..., :, None]


def limb_inverse_velocity(twists: ArrayLike, twist: ArrayLike, wrenches: ArrayLike | None = None) -> np.ndarray:
    """Joint rates of a limb from the platform twist, ``th_dot = J_i^-1 $_t`` (Eq. 4).

    Parameters
    ----------
    twists : array_like, shape (..., 6, 6)
        Joint twists then restriction twists, referred to O'.
    twist : array_like, shape (..., 6)
        Platform twist ``(v; w)`` at O'.
    wrenches : array_like, shape (..., 6, 6), optional
        Reciprocal wrench basis (see :func:`generalized_jacobian_inverse`).

    Returns
    -------
    theta_dot : ndarray, shape (..., 6)
        Joint rates, then the intensities of the restriction twists (zero for a
        twist the limb can produce).
    """
    func = "limb_inverse_velocity"
    Jinv = generalized_jacobian_inverse(twists, wrenches)
    t = _rates(twist, 6, func, "twist")
    broadcast_batch(func, twists=Jinv.shape[:-2], twist=t.shape[:-1])
    return np.einsum("...jK,...K->...j", Jinv, t)


def limb_inverse_acceleration(twists: ArrayLike, twist: ArrayLike, accelerator: ArrayLike,
                              wrenches: ArrayLike | None = None) -> np.ndarray:
    """Joint accelerations of a limb (Eq. 16).

    ``th_ddot = J_i^-1 (A - th_dot^T H_i th_dot)`` with ``th_dot = J_i^-1 $_t``,
    which is Eq. 16's ``J_i^-1 (A - $_t^T J_i^-T H_i J_i^-1 $_t)``.

    Parameters
    ----------
    twists : array_like, shape (..., 6, 6)
        Joint twists then restriction twists, referred to O'.
    twist : array_like, shape (..., 6)
        Platform twist at O'.
    accelerator : array_like, shape (..., 6)
        Platform accelerator ``(v_dot - w x v; w_dot)`` at O'.
    wrenches : array_like, shape (..., 6, 6), optional
        Reciprocal wrench basis.

    Returns
    -------
    theta_ddot : ndarray, shape (..., 6)
    """
    func = "limb_inverse_acceleration"
    T = _twists(twists, func, square=True)
    Jinv = generalized_jacobian_inverse(T, wrenches)
    t = _rates(twist, 6, func, "twist")
    A = _rates(accelerator, 6, func, "accelerator")
    broadcast_batch(func, twists=T.shape[:-2], twist=t.shape[:-1], accelerator=A.shape[:-1])
    qd = np.einsum("...jK,...K->...j", Jinv, t)
    bias = limb_accelerator(T, qd, np.zeros_like(qd))
    return np.einsum("...jK,...K->...j", Jinv, A - bias)
