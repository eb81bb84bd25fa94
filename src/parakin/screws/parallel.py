"""Velocity and acceleration of a parallel manipulator (paper Eqs. 6-9, 17-20, Fig. 2).

Generic over the number of limbs and their connectivity: each limb is given by
its screws at the current configuration (a :class:`Limb`), and
:class:`ParallelManipulator` assembles

* ``J = [J_a; J_c]``, shape ``(..., N, 6)`` with ``N = f + sum(6 - n_i)``:
  row k of ``J_a`` is the actuation wrench of the k-th actuated limb divided by
  its product with the actuated joint's twist; the rows of ``J_c`` are the
  constraint wrenches of every limb, each divided by its product with the
  matching restriction twist (Eq. 6);
* ``J^+ = (J^T J)^-1 J^T`` (Eq. 7), ``J_i^LP = J_i^-1 J^+`` (Eq. 8);
* the Hessian ``H = [H_a; H_c]``, shape ``(..., N, N, N)``, layer first:
  ``H[r] = (J_i^LP)^T (w_r . H_i) J_i^LP`` where ``w_r`` is row r of J, i the
  limb it belongs to and ``H_i`` the Hessian of that limb's generalized
  twists (Fig. 2);

and solves the inverse and forward velocity (Eqs. 6-7) and acceleration
(Eqs. 18-19) problems and the limb joint rates and accelerations (Eqs. 8, 20).

All screws are referred to the platform reference point O' on base axes;
twists ``(v; w)``, wrenches ``(f; m)``, accelerators ``(v_dot - w x v; w_dot)``.
Every array may carry leading batch axes ``...``, broadcast across limbs.

Why this exists next to the generated evaluators: J, J^+ and H here are
computed numerically, from the screws alone (NumPy's SVD pseudo-inverse and
the Lie-bracket limb Hessians of :mod:`parakin.screws.limb`), with none of the
symbolic reductions ``derive/`` makes (closed-form wrench bases, the QR
factorization of J, CSE).  They are the independent cross-check of the
symbolic J and H (:meth:`parakin.mechanism.Mechanism.manipulator` builds one
from a description; the tests compare them), and the engine for a mechanism
given only by its screws.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from parakin.errors import SingularConfigurationError
from parakin.inputs import broadcast_batch, real_array
from parakin.results import ordinary_acceleration
from parakin.screws.limb import (
    RECIPROCITY_RTOL,
    generalized_jacobian_inverse,
    limb_hessian,
    scale_of_products,
)

__all__ = ["Limb", "ParallelManipulator"]


def _screws(x, name: str, rows: int | None, func: str = "Limb") -> np.ndarray:
    return real_array(x, name, func, (rows if rows is not None else "n", 6))


def _product_check(W, T, what: str, expect_zero: bool) -> np.ndarray:
    """Reciprocal products W_j . T_k, checked to vanish (or not) relative to term size."""
    P = np.einsum("...jK,...kK->...jk", W, T)
    scale = scale_of_products(W, T)
    small = np.abs(P) <= RECIPROCITY_RTOL * scale
    if expect_zero and not np.all(small):
        raise ValueError(f"Limb: {what} must be reciprocal to the joint twists; it is not")
    if not expect_zero and np.any(small):
        raise SingularConfigurationError(f"Limb: {what} has zero product with its twist")
    return P


@dataclass(frozen=True, eq=False)
class Limb:
    """Screws of one limb at the current configuration, referred to O'.

    Parameters
    ----------
    twists : array_like, shape (..., n, 6)
        Unit twists of the limb's n 1-DOF joints, numbered from the base.
    constraint_wrenches : array_like, shape (..., 6 - n, 6)
        Basis of the limb's wrenches of constraints (reciprocal to every joint
        twist).  Empty, shape ``(..., 0, 6)``, for an unconstrained limb.
    restriction_twists : array_like, shape (..., 6 - n, 6)
        Basis of the twists of restriction, completing the joint twists to the
        6x6 generalized Jacobian ``J_i`` (Eq. 2).  Row k normalizes constraint
        wrench k (``J_c`` rows are ``w_c / (w_c . $_tc)``).
    actuated : int or None
        Index (0-based, from the base) of the actuated joint; ``None`` for a
        passive limb.
    actuation_wrench : array_like, shape (..., 6), optional
        Wrench of actuation: reciprocal to every joint twist but the actuated
        one (and to the restriction twists).  Required when ``actuated`` is set.
    wrench_basis : array_like, shape (..., 6, 6), optional
        Reciprocal wrenches giving ``J_i^-1`` explicitly (Eq. 4); without it
        ``J_i^-1`` is computed numerically.
    name : str
        For messages.
    """

    twists: np.ndarray
    constraint_wrenches: np.ndarray
    restriction_twists: np.ndarray
    actuated: int | None = None
    actuation_wrench: np.ndarray | None = None
    wrench_basis: np.ndarray | None = None
    name: str = "limb"

    def __post_init__(self):
        T = _screws(self.twists, "twists", None)
        n = T.shape[-2]
        if not 1 <= n <= 6:
            raise ValueError(f"Limb {self.name}: a limb has 1 to 6 joints, got {n}")
        Wc = _screws(self.constraint_wrenches, "constraint_wrenches", 6 - n)
        Tc = _screws(self.restriction_twists, "restriction_twists", 6 - n)
        set_ = object.__setattr__
        set_(self, "twists", T)
        set_(self, "constraint_wrenches", Wc)
        set_(self, "restriction_twists", Tc)
        if self.actuated is not None:
            if not isinstance(self.actuated, (int, np.integer)) or not 0 <= self.actuated < n:
                raise ValueError(
                    f"Limb {self.name}: actuated must be a joint index in 0..{n - 1}, "
                    f"got {self.actuated!r}"
                )
            if self.actuation_wrench is None:
                raise ValueError(f"Limb {self.name}: an actuated limb needs actuation_wrench")
            wa = real_array(self.actuation_wrench, "actuation_wrench", "Limb", (6,))
            set_(self, "actuation_wrench", wa)
        elif self.actuation_wrench is not None:
            raise ValueError(f"Limb {self.name}: a passive limb has no actuation_wrench")
        if self.wrench_basis is not None:
            set_(self, "wrench_basis", _screws(self.wrench_basis, "wrench_basis", 6))
        shapes = {"twists": T.shape[:-2], "constraint_wrenches": Wc.shape[:-2],
                  "restriction_twists": Tc.shape[:-2]}
        broadcast_batch(f"Limb {self.name}", **shapes)

    @property
    def n(self) -> int:
        """Number of joints (connectivity)."""
        return self.twists.shape[-2]

    @property
    def generalized_twists(self) -> np.ndarray:
        """Joint twists then restriction twists, shape (..., 6, 6) (columns of J_i)."""
        T, Tc = _broadcast_pair(self.twists, self.restriction_twists)
        return np.concatenate([T, Tc], axis=-2)


def _broadcast_pair(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    return (np.broadcast_to(A, batch + A.shape[-2:]), np.broadcast_to(B, batch + B.shape[-2:]))


def _normalized_wrench_rows(limbs: tuple[Limb, ...], actuated: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """The rows of J (Eq. 6) and the limb each row belongs to.

    Actuation wrenches (checked reciprocal to the limb's other joint twists)
    divided by their product with the actuated joint's twist, then every
    limb's constraint wrenches (checked reciprocal to all its joint twists)
    divided by their product with the matching restriction twist."""
    rows, owner = [], []
    for i in actuated:
        lb = limbs[i]
        others = np.delete(lb.twists, lb.actuated, axis=-2)
        wa = lb.actuation_wrench[..., None, :]
        _product_check(wa, others, f"actuation wrench of {lb.name}", True)
        norm = _product_check(wa, lb.twists[..., [lb.actuated], :], "actuation wrench", False)
        rows.append(lb.actuation_wrench / norm[..., 0, :])
        owner.append(i)
    for i, lb in enumerate(limbs):
        if lb.n == 6:
            continue
        _product_check(lb.constraint_wrenches, lb.twists, f"constraint wrenches of {lb.name}", True)
        P = np.einsum("...jK,...jK->...j", lb.constraint_wrenches, lb.restriction_twists)
        if np.any(P == 0):
            raise SingularConfigurationError(
                f"{lb.name}: a constraint wrench has zero product with its restriction twist"
            )
        for k in range(6 - lb.n):
            rows.append(lb.constraint_wrenches[..., k, :] / P[..., k, None])
            owner.append(i)
    return np.stack(np.broadcast_arrays(*rows), axis=-2), tuple(owner)


class ParallelManipulator:
    """Jacobian, Hessian and velocity/acceleration maps of a parallel manipulator
    at one configuration (batched).

    Parameters
    ----------
    limbs : sequence of Limb
        All limbs; the actuated ones give the rows of ``J_a`` in the order they
        appear, every limb's constraint wrenches give the rows of ``J_c``.

    Notes
    -----
    Row order of J (and layer order of H): ``J_a`` rows of the actuated limbs,
    then ``J_c`` rows limb by limb.  ``q_dot = (q_a_dot; 0)``.
    """

    def __init__(self, limbs: Sequence[Limb]):
        limbs = tuple(limbs)
        if not limbs or not all(isinstance(lb, Limb) for lb in limbs):
            raise ValueError("ParallelManipulator: limbs must be a non-empty sequence of Limb")
        self.limbs = limbs
        self.actuated_limbs = tuple(i for i, lb in enumerate(limbs) if lb.actuated is not None)
        self.f = len(self.actuated_limbs)
        self.N = self.f + sum(6 - lb.n for lb in limbs)
        if self.N < 6:
            raise ValueError(
                f"ParallelManipulator: N = f + sum(6 - n_i) = {self.N} < 6; the wrenches "
                "cannot determine the platform twist"
            )
        self.batch_shape = broadcast_batch(
            "ParallelManipulator", **{f"limb {i}": lb.twists.shape[:-2] for i, lb in enumerate(limbs)}
        )
        self.J, self._owner = _normalized_wrench_rows(limbs, self.actuated_limbs)

    # -- Jacobians ---------------------------------------------------------
    @property
    def J_a(self) -> np.ndarray:
        """Actuation rows of J, shape (..., f, 6)."""
        return self.J[..., : self.f, :]

    @property
    def J_c(self) -> np.ndarray:
        """Constraint rows of J, shape (..., N - f, 6)."""
        return self.J[..., self.f :, :]

    @cached_property
    def J_pinv(self) -> np.ndarray:
        """Left pseudo-inverse ``J^+ = (J^T J)^-1 J^T = [J_a^P  J_c^P]`` (Eq. 7), (..., 6, N).

        Numeric (SVD, NumPy's ``pinv``) from the screws: the independent cross-check
        of the generated evaluators' J^+, which come from a symbolic QR of the
        unit-scaled J.

        Raises
        ------
        SingularConfigurationError
            J has rank < 6 (smallest singular value below 1e-12 of the largest)."""
        s = np.linalg.svd(self.J, compute_uv=False)
        if np.any(s[..., -1] <= 1e-12 * s[..., 0]):
            raise SingularConfigurationError(
                "ParallelManipulator: J has rank < 6 (singular configuration)"
            )
        return np.linalg.pinv(self.J)

    @cached_property
    def limb_jacobians(self) -> tuple[np.ndarray, ...]:
        """Generalized Jacobian ``J_i`` of each limb, (..., 6, 6): columns are the
        joint twists then the restriction twists."""
        return tuple(np.swapaxes(lb.generalized_twists, -1, -2) for lb in self.limbs)

    @cached_property
    def limb_jacobian_inverses(self) -> tuple[np.ndarray, ...]:
        """``J_i^-1``, (..., 6, 6), from the limb's wrench basis when given (Eq. 4)."""
        return tuple(
            generalized_jacobian_inverse(lb.generalized_twists, lb.wrench_basis) for lb in self.limbs
        )

    @cached_property
    def limb_J_LP(self) -> tuple[np.ndarray, ...]:
        """``J_i^LP = J_i^-1 J^+`` (Eq. 8), (..., 6, N): ``theta_dot_i = J_i^LP q_dot``."""
        return tuple(Ji @ self.J_pinv for Ji in self.limb_jacobian_inverses)

    # -- Hessian -----------------------------------------------------------
    @cached_property
    def H(self) -> np.ndarray:
        """Manipulator Hessian ``[H_a; H_c]``, (..., N, N, N), layer first (Fig. 2).

        ``q_dot^T H[r] q_dot`` is the quadratic term of row r in
        ``J A = q_ddot + q_dot^T H q_dot`` (Eq. 17).  Numeric, from the limb
        Hessians of Lie brackets (:func:`parakin.screws.limb.limb_hessian`) and the
        numeric J_i^LP: the independent cross-check of the generated H."""
        layers = []
        limb_H = {}
        for r, i in enumerate(self._owner):
            if i not in limb_H:
                limb_H[i] = limb_hessian(self.limbs[i].generalized_twists)
            M = np.einsum("...K,...Kjk->...jk", self.J[..., r, :], limb_H[i])
            LP = self.limb_J_LP[i]
            layers.append(np.einsum("...ja,...jk,...kb->...ab", LP, M, LP))
        return np.stack(np.broadcast_arrays(*layers), axis=-3)

    @property
    def H_a(self) -> np.ndarray:
        """Actuation layers of H, (..., f, N, N) (Eq. 32 for the 3-PRS)."""
        return self.H[..., : self.f, :, :]

    @property
    def H_c(self) -> np.ndarray:
        """Constraint layers of H, (..., N - f, N, N) (Eq. 33 for the 3-PRS)."""
        return self.H[..., self.f :, :, :]

    # -- velocity ----------------------------------------------------------
    def _vec(self, x, n: int, name: str, func: str) -> np.ndarray:
        arr = real_array(x, name, func, (n,))
        broadcast_batch(func, manipulator=self.batch_shape, **{name: arr.shape[:-1]})
        return arr

    def _q_full(self, q_a) -> np.ndarray:
        z = np.zeros(q_a.shape[:-1] + (self.N - self.f,))
        return np.concatenate([q_a, z], axis=-1)

    def inverse_velocity(self, twist: ArrayLike) -> np.ndarray:
        """``q_dot = J $_t`` (Eq. 6).

        Parameters
        ----------
        twist : array_like, shape (..., 6)
            Platform twist ``(v; w)`` at O' [m/s; rad/s].

        Returns
        -------
        q_dot : ndarray, shape (..., N)
            Actuated joint rates, then the constraint rows ``J_c $_t`` (zero for a
            twist the manipulator can perform).
        """
        t = self._vec(twist, 6, "twist", "inverse_velocity")
        return np.einsum("...rK,...K->...r", self.J, t)

    def forward_velocity(self, q_a_dot: ArrayLike) -> np.ndarray:
        """``$_t = J^+ q_dot = J_a^P q_a_dot`` (Eq. 7).

        Parameters
        ----------
        q_a_dot : array_like, shape (..., f)
            Actuated joint rates.

        Returns
        -------
        twist : ndarray, shape (..., 6)
        """
        qa = self._vec(q_a_dot, self.f, "q_a_dot", "forward_velocity")
        return np.einsum("...Kr,...r->...K", self.J_pinv[..., :, : self.f], qa)

    def _quadratic(self, q_dot) -> np.ndarray:
        return np.einsum("...a,...rab,...b->...r", q_dot, self.H, q_dot)

    # -- acceleration ------------------------------------------------------
    def inverse_acceleration(self, twist: ArrayLike, accelerator: ArrayLike) -> np.ndarray:
        """``q_ddot = J A - $_t^T J^T H J $_t`` (Eq. 18).

        Parameters
        ----------
        twist : array_like, shape (..., 6)
            Platform twist at O'.
        accelerator : array_like, shape (..., 6)
            ``A = (v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2].

        Returns
        -------
        q_ddot : ndarray, shape (..., N)
            Actuated joint accelerations, then the constraint rows (zero along a
            feasible motion).
        """
        t = self._vec(twist, 6, "twist", "inverse_acceleration")
        A = self._vec(accelerator, 6, "accelerator", "inverse_acceleration")
        q_dot = np.einsum("...rK,...K->...r", self.J, t)
        return np.einsum("...rK,...K->...r", self.J, A) - self._quadratic(q_dot)

    def forward_accelerator(self, q_a_dot: ArrayLike, q_a_ddot: ArrayLike) -> np.ndarray:
        """Platform accelerator ``A = J^+ (q_ddot + q_dot^T H q_dot)`` (Eq. 19), with ``q = (q_a; 0)``.

        Parameters
        ----------
        q_a_dot, q_a_ddot : array_like, shape (..., f)
            Actuator rates and accelerations [m/s and m/s^2, or rad/s and rad/s^2].

        Returns
        -------
        accelerator : ndarray, shape (..., 6)
            ``(v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2].
        """
        qd = self._q_full(self._vec(q_a_dot, self.f, "q_a_dot", "forward_accelerator"))
        qdd = self._q_full(self._vec(q_a_ddot, self.f, "q_a_ddot", "forward_accelerator"))
        return np.einsum("...Kr,...r->...K", self.J_pinv, qdd + self._quadratic(qd))

    def forward_acceleration(self, q_a_dot: ArrayLike, q_a_ddot: ArrayLike) -> np.ndarray:
        """Ordinary platform acceleration: :meth:`forward_accelerator` plus ``(w x v; 0)`` (Eq. 13).

        (``forward_acceleration`` used to return the accelerator, now :meth:`forward_accelerator`.)

        Parameters
        ----------
        q_a_dot, q_a_ddot : array_like, shape (..., f)
            Actuator rates and accelerations [m/s and m/s^2, or rad/s and rad/s^2].

        Returns
        -------
        acceleration : ndarray, shape (..., 6)
            ``(v_dot; w_dot)`` of O' [m/s^2; rad/s^2].
        """
        return ordinary_acceleration(self.forward_velocity(q_a_dot), self.forward_accelerator(q_a_dot, q_a_ddot))

    # -- limbs -------------------------------------------------------------
    def limb_joint_rates(self, q_a_dot: ArrayLike) -> tuple[np.ndarray, ...]:
        """``theta_dot_i = J_i^LP q_dot`` (Eq. 8) for every limb.

        Parameters
        ----------
        q_a_dot : array_like, shape (..., f)
            Actuator rates [m/s or rad/s].

        Returns
        -------
        tuple of ndarray, each (..., 6)
            Joint rates of limb i (joints from the base), then its restriction
            intensities (zero).
        """
        qd = self._q_full(self._vec(q_a_dot, self.f, "q_a_dot", "limb_joint_rates"))
        return tuple(np.einsum("...jr,...r->...j", LP, qd) for LP in self.limb_J_LP)

    def limb_joint_accelerations(self, q_a_dot: ArrayLike, q_a_ddot: ArrayLike) -> tuple[np.ndarray, ...]:
        """Joint accelerations of every limb (Eq. 20).

        ``theta_ddot_i = J_i^LP (q_ddot + q_dot^T H q_dot)
        - J_i^-1 q_dot^T (J_i^LP)^T H_i J_i^LP q_dot``.

        Parameters
        ----------
        q_a_dot : array_like, shape (..., f)
            Actuator rates [m/s or rad/s].
        q_a_ddot : array_like, shape (..., f)
            Actuator accelerations [m/s^2 or rad/s^2].

        Returns
        -------
        tuple of ndarray, each (..., 6)
            Joint accelerations of limb i (joints from the base), then its
            restriction intensities' rates (zero) [m/s^2 or rad/s^2].
        """
        func = "limb_joint_accelerations"
        qd = self._q_full(self._vec(q_a_dot, self.f, "q_a_dot", func))
        qdd = self._q_full(self._vec(q_a_ddot, self.f, "q_a_ddot", func))
        rhs = qdd + self._quadratic(qd)
        out = []
        for i, lb in enumerate(self.limbs):
            LP, Jinv = self.limb_J_LP[i], self.limb_jacobian_inverses[i]
            th = np.einsum("...jr,...r->...j", LP, qd)
            Hi = limb_hessian(lb.generalized_twists)
            bias = np.einsum("...j,...Kjk,...k->...K", th, Hi, th)
            out.append(
                np.einsum("...jr,...r->...j", LP, rhs) - np.einsum("...jK,...K->...j", Jinv, bias)
            )
        return tuple(out)
