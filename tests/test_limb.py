"""Limb Jacobian, Hessian and accelerator against an independent forward kinematics.

Random serial chains of R, P and helical joints, n = 1..7, seeded.  The
oracle is a product-of-exponentials forward kinematics (tests/_support.py):
first derivatives by complex step, second derivatives by 5-point central
differences of those (error budget in _support).
"""

from __future__ import annotations

import numpy as np
import pytest
from _support import RandomChain, central5, complex_step, pose_rates, vee

from parakin import SingularConfigurationError
from parakin.screws import limb, screw

SEEDS = range(12)
NS = range(1, 8)


def chain_and_state(seed, n):
    rng = np.random.default_rng(1000 * n + seed)
    chain = RandomChain(rng, n)
    theta = rng.uniform(-np.pi, np.pi, n)
    theta_dot = rng.uniform(-1.5, 1.5, n)
    theta_ddot = rng.uniform(-2, 2, n)
    return chain, theta, theta_dot, theta_ddot


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("seed", SEEDS)
def test_jacobian_columns_are_joint_velocities(seed, n):
    chain, theta, _, _ = chain_and_state(seed, n)
    o, _ = chain.pose(theta)
    J = limb.limb_jacobian(chain.twists_at(theta, o))
    assert J.shape == (6, n)
    for j in range(n):
        e = np.eye(n)[j]
        v = complex_step(lambda th: chain.pose(th)[0], theta, e)
        Rd = complex_step(lambda th: chain.pose(th)[1], theta, e)
        w = vee(Rd @ chain.pose(theta)[1].T)
        # complex step is exact to rounding: 1e-13 on O(1) entries
        np.testing.assert_allclose(J[:, j], np.r_[v, w], atol=1e-13)
        # plain central differences, h = 1e-3: truncation ~h^4 f5/30 ~ 1e-13,
        # rounding ~eps*|pose|/h ~ 1e-12; 1e-9 leaves margin, catches O(1) errors
        fd = central5(lambda t: chain.pose(theta + t * e)[0], 1e-3)
        np.testing.assert_allclose(J[:3, j], fd, atol=1e-9)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("seed", SEEDS)
def test_accelerator_matches_forward_kinematics(seed, n):
    chain, theta, qd, qdd = chain_and_state(seed, n)

    def path(t):
        return theta + qd * t + 0.5 * qdd * t * t

    v, acc, w, w_dot = pose_rates(chain.pose, path)
    o, _ = chain.pose(theta)
    twists = chain.twists_at(theta, o)
    A = limb.limb_accelerator(twists, qd, qdd)
    expected = np.r_[acc - np.cross(w, v), w_dot]
    # second derivatives: 5-point difference (h = 3e-4) of complex-step first
    # derivatives, error <~1e-11 (budget in _support); 1e-9 absolute keeps a
    # 100x margin and is far below the O(1) effect of any formula error.
    np.testing.assert_allclose(A, expected, atol=1e-9, rtol=0)
    # and the twist itself (Eq. 3)
    np.testing.assert_allclose(limb.limb_jacobian(twists) @ qd, np.r_[v, w], atol=1e-13)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("seed", SEEDS)
def test_hessian_quadratic_form_is_derivative_of_jacobian(seed, n):
    chain, theta, qd, qdd = chain_and_state(seed, n)
    o, _ = chain.pose(theta)
    H = limb.limb_hessian(chain.twists_at(theta, o))
    assert H.shape == (6, n, n)
    # d/dt J(theta + t qd) qd with J referred to the *fixed* point o equals
    # qd^T H qd (brackets; the moving-point term w x v lives in the accelerator)
    fd = central5(lambda t: chain.twists_at(theta + t * qd, o).T @ qd, 3e-4)
    quad = np.einsum("j,Kjk,k->K", qd, H, qd)
    np.testing.assert_allclose(quad, fd, atol=1e-9)  # budget as for the accelerator
    # Eq. 13 with H equals the O(n) accelerator
    twists = chain.twists_at(theta, o)
    np.testing.assert_allclose(
        limb.limb_accelerator(twists, qd, qdd), limb.limb_jacobian(twists) @ qdd + quad, atol=1e-12
    )


def test_hessian_layout_is_pinned():
    rng = np.random.default_rng(7)
    T = rng.normal(size=(2, 4, 6))
    H = limb.limb_hessian(T)
    assert H.shape == (2, 6, 4, 4)
    for b in range(2):
        for j in range(4):
            for k in range(4):
                expected = screw.lie_bracket(T[b, j], T[b, k]) if j < k else np.zeros(6)
                np.testing.assert_allclose(H[b, :, j, k], expected, atol=1e-15)


def test_batched_equals_single():
    rng = np.random.default_rng(3)
    T = rng.normal(size=(3, 2, 5, 6))
    qd, qdd = rng.normal(size=(3, 2, 5)), rng.normal(size=(3, 2, 5))
    A = limb.limb_accelerator(T, qd, qdd)
    H = limb.limb_hessian(T)
    for idx in np.ndindex(3, 2):
        np.testing.assert_allclose(A[idx], limb.limb_accelerator(T[idx], qd[idx], qdd[idx]), atol=1e-14)
        np.testing.assert_allclose(H[idx], limb.limb_hessian(T[idx]), atol=0)


def _generalized_chain(seed):
    """A 6-joint chain whose twists form a well-conditioned (cond < 1e3) square
    generalized Jacobian; random chains with several P joints are skipped."""
    for attempt in range(100):
        chain, theta, qd, qdd = chain_and_state(100 * seed + attempt, 6)
        o, _ = chain.pose(theta)
        T = chain.twists_at(theta, o)
        if np.linalg.cond(T) < 1e3:
            return chain, theta, qd, qdd, o, T
    raise AssertionError("no well-conditioned chain found")


@pytest.mark.parametrize("seed", range(8))
def test_inverse_from_reciprocal_wrenches(seed):
    *_, T = _generalized_chain(seed)
    J = T.T
    # a reciprocal basis built independently: rows of the numerical inverse,
    # rescaled by arbitrary factors (only the lines matter, Eq. 4 normalizes)
    W = np.linalg.inv(J) * np.random.default_rng(seed).uniform(0.5, 2.0, (6, 1))
    Jinv = limb.generalized_jacobian_inverse(T, W)
    # cond(J) < 1e3: the inverse is good to ~cond * eps ~ 1e-13
    np.testing.assert_allclose(Jinv @ J, np.eye(6), atol=1e-10)
    np.testing.assert_allclose(limb.generalized_jacobian_inverse(T), Jinv, atol=1e-10 * np.abs(Jinv).max())


def test_wrong_wrench_basis_is_refused():
    *_, T = _generalized_chain(0)
    W = np.linalg.inv(T.T)
    W[2] += 0.1 * W[3]
    with pytest.raises(ValueError, match=r"wrenches\[2\] is not reciprocal"):
        limb.generalized_jacobian_inverse(T, W)


def test_singular_generalized_jacobian_is_refused():
    *_, T = _generalized_chain(1)
    T = T.copy()
    T[5] = T[4]
    with pytest.raises(SingularConfigurationError):
        limb.generalized_jacobian_inverse(T)


@pytest.mark.parametrize("seed", range(8))
def test_limb_inverse_velocity_and_acceleration(seed):
    chain, theta, qd, qdd, o, T = _generalized_chain(seed)

    def path(t):
        return theta + qd * t + 0.5 * qdd * t * t

    v, acc, w, w_dot = pose_rates(chain.pose, path)
    twist = np.r_[v, w]
    A = np.r_[acc - np.cross(w, v), w_dot]
    # Eq. 4 and Eq. 16 recover the joint rates and accelerations that produced
    # the motion; J_i is O(1)-conditioned, so the 1e-9 FD budget carries over
    np.testing.assert_allclose(limb.limb_inverse_velocity(T, twist), qd, atol=1e-11)
    np.testing.assert_allclose(limb.limb_inverse_acceleration(T, twist, A), qdd, atol=1e-8)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: limb.limb_jacobian(np.zeros((3, 5))), r"twists must have shape \(\.\.\., n, 6\)"),
        (lambda: limb.limb_hessian(np.zeros(6)), r"twists must have shape \(\.\.\., n, 6\)"),
        (lambda: limb.limb_accelerator(np.zeros((3, 6)), np.zeros(2), np.zeros(3)), r"theta_dot must have shape \(\.\.\., 3\)"),
        (lambda: limb.limb_accelerator(np.zeros((3, 6)), np.zeros(3), np.zeros(4)), r"theta_ddot must have shape \(\.\.\., 3\)"),
        (lambda: limb.limb_accelerator(np.zeros((2, 3, 6)), np.zeros((4, 3)), np.zeros(3)), "batch shapes do not broadcast"),
        (lambda: limb.limb_accelerator(np.zeros((3, 6)), [0, np.nan, 0], np.zeros(3)), "theta_dot contains 1 NaN"),
        (lambda: limb.generalized_jacobian_inverse(np.eye(6)[:5]), r"shape \(\.\.\., 6, 6\)"),
        (lambda: limb.limb_inverse_velocity(np.eye(6), np.zeros(5)), r"twist must have shape \(\.\.\., 6\)"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
