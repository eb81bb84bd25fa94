"""The generic parallel-manipulator engine on the 3-PRS (paper Section IV).

Limbs are assembled from the 3-PRS description's screws (evaluated in NumPy); the
oracle is the paper's printed closed-form inverse kinematics (Eqs. 21, 24-27,
tests/_support.py), differentiated along a path by complex step (first
derivatives) and 5-point central differences of those (second derivatives).
"""

from __future__ import annotations

import numpy as np
import pytest
from _support import central5, pose_rates, prs3_ik_paper, prs3_pose_paper

from parakin import SingularConfigurationError
from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY
from parakin.mechanisms import load
from parakin.mechanisms.model import MechanismModel
from parakin.screws.limb import generalized_jacobian_inverse, limb_accelerator
from parakin.screws.parallel import Limb, ParallelManipulator

A, B, L3 = 0.250, 0.3125, 0.540  # Sprint Z3 [m]
SPEC = load("prs3")


def prs3_limbs(g, a=A, b=B, l3=L3):
    """Generic limbs from the 3-PRS description's screws at the paper's pose
    (Eqs. 24-26 typed in _support, independent of derive/)."""
    r, R = prs3_pose_paper(g, a)
    values = dict(a=a, b=b, l3=l3, psi=g[0], theta=g[1], z=g[2], phi=-g[0], x=r[0], y=r[1])
    limbs = []
    for lm in MechanismModel(SPEC, NUMPY, values).limbs:
        back = sf.scale(-1, lm.ref_offset)  # reference point -> O'
        twists = np.array([sf.move_twist(t, back) for t in lm.twists], dtype=float)
        wrenches = np.array([sf.move_wrench(w, back) for w in lm.adj], dtype=float)
        limbs.append(
            Limb(
                twists=twists,
                constraint_wrenches=wrenches[5:],
                restriction_twists=np.array([sf.move_twist(lm.restriction[0], back)], dtype=float),
                actuated=0,
                actuation_wrench=wrenches[0],
                wrench_basis=wrenches,
                name=lm.spec.name,
            )
        )
    return limbs


def random_states(n, seed):
    """Poses over the reachable workspace with random rates."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        g = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(0, np.radians(45)), rng.uniform(0.55, 0.70)])
        gd = rng.uniform(-1, 1, 3) * np.array([2.0, 1.0, 0.5])
        gdd = rng.uniform(-1, 1, 3) * np.array([10.0, 5.0, 2.0])
        yield g, gd, gdd


STATES = list(random_states(40, 11))


def platform_motion(g, gd, gdd):
    """Twist and accelerator at O' of the path g + gd t + gdd t^2 / 2, from the
    paper's pose formulas (independent of parakin)."""

    def path(t):
        return g + gd * t + 0.5 * gdd * t * t

    v, acc, w, w_dot = pose_rates(lambda gg: prs3_pose_paper(gg, A), path)
    return np.r_[v, w], np.r_[acc - np.cross(w, v), w_dot], path


def ik_rates(path):
    q = lambda t: prs3_ik_paper(path(t), A, B, L3)  # noqa: E731

    def qdot(t):
        tc = np.array(t, dtype=complex) + 1e-30j
        return np.imag(q(tc)) / 1e-30

    return qdot(0.0), central5(qdot, 3e-4)


@pytest.mark.parametrize("state", range(len(STATES)))
def test_inverse_velocity_and_acceleration_match_ik(state):
    g, gd, gdd = STATES[state]
    pm = ParallelManipulator(prs3_limbs(g))
    assert pm.J.shape == (6, 6) and pm.H.shape == (6, 6, 6) and pm.N == 6 and pm.f == 3
    twist, Acc, path = platform_motion(g, gd, gdd)
    q_dot, q_ddot = ik_rates(path)
    qd = pm.inverse_velocity(twist)
    qdd = pm.inverse_acceleration(twist, Acc)
    # q_dot: complex-step data, exact to ~1e-15 m/s; J is O(1)-O(10): 1e-12
    np.testing.assert_allclose(qd[:3], q_dot, atol=1e-12)
    # constraint rows (J_c $_t = 0, Eq. 6 rows 4-6) vanish to rounding
    np.testing.assert_allclose(qd[3:], 0, atol=1e-12)
    # q_ddot: 5-point differences (h = 3e-4) of complex-step rates, error
    # ~1e-11 m/s^2 on values up to ~10 m/s^2; 1e-9 absolute
    np.testing.assert_allclose(qdd[:3], q_ddot, atol=1e-9)
    np.testing.assert_allclose(qdd[3:], 0, atol=1e-9)


@pytest.mark.parametrize("state", range(0, len(STATES), 4))
def test_forward_maps_invert_inverse_maps(state):
    g, gd, gdd = STATES[state]
    pm = ParallelManipulator(prs3_limbs(g))
    twist, Acc, _ = platform_motion(g, gd, gdd)
    qd = pm.inverse_velocity(twist)[:3]
    qdd = pm.inverse_acceleration(twist, Acc)[:3]
    # exact identities up to rounding amplified by cond(J) (< 1e3 here)
    np.testing.assert_allclose(pm.forward_velocity(qd), twist, atol=1e-12)
    np.testing.assert_allclose(pm.forward_accelerator(qd, qdd), Acc, atol=1e-10)
    # Eq. 7: J^+ is a left inverse
    np.testing.assert_allclose(pm.J_pinv @ pm.J, np.eye(6), atol=1e-12)


@pytest.mark.parametrize("state", range(0, len(STATES), 4))
def test_limb_joint_rates_and_accelerations(state):
    g, gd, gdd = STATES[state]
    pm = ParallelManipulator(prs3_limbs(g))
    twist, Acc, _ = platform_motion(g, gd, gdd)
    qd = pm.inverse_velocity(twist)[:3]
    qdd = pm.inverse_acceleration(twist, Acc)[:3]
    rates = pm.limb_joint_rates(qd)
    accs = pm.limb_joint_accelerations(qd, qdd)
    for i, lb in enumerate(pm.limbs):
        th, thdd = rates[i], accs[i]
        # the actuated joint's rate is q_i; the restriction intensity is zero (Eq. 8)
        assert th[0] == pytest.approx(qd[i], abs=1e-12)
        assert abs(th[5]) < 1e-12 and abs(thdd[5]) < 1e-9
        assert thdd[0] == pytest.approx(qdd[i], abs=1e-9)
        # the limb's own chain reproduces the platform motion (Eqs. 3, 13)
        np.testing.assert_allclose(lb.twists.T @ th[:5], twist, atol=1e-12)
        np.testing.assert_allclose(limb_accelerator(lb.twists, th[:5], thdd[:5]), Acc, atol=1e-9)


def test_explicit_wrench_basis_inverts_limb_jacobian():
    for g, _, _ in STATES[:10]:
        for lb in prs3_limbs(g):
            Jinv = generalized_jacobian_inverse(lb.generalized_twists, lb.wrench_basis)
            np.testing.assert_allclose(Jinv @ lb.generalized_twists.T, np.eye(6), atol=1e-12)


def test_hessian_quadratic_form_equals_limb_brackets():
    # q_dot^T H q_dot (Fig. 2, Eq. 17) equals sum_{j<k} th_j th_k w_r.[$_j, $_k]
    g, gd, gdd = STATES[3]
    pm = ParallelManipulator(prs3_limbs(g))
    twist, Acc, _ = platform_motion(g, gd, gdd)
    qd_full = pm.inverse_velocity(twist)
    quad = np.einsum("a,rab,b->r", qd_full, pm.H, qd_full)
    rates = pm.limb_joint_rates(qd_full[:3])
    for r, i in enumerate([0, 1, 2, 0, 1, 2]):
        lb = pm.limbs[i]
        S = lb.generalized_twists
        th = rates[i]
        direct = sum(
            th[j] * th[k] * sf.reciprocal(tuple(pm.J[r]), sf.bracket(tuple(S[j]), tuple(S[k])))
            for j in range(6) for k in range(j + 1, 6)
        )
        assert quad[r] == pytest.approx(direct, abs=1e-12)


def test_batched_engine_equals_single():
    gs = np.array([s[0] for s in STATES[:5]])
    limbs_b = []
    singles = [prs3_limbs(g) for g in gs]
    for i in range(3):
        limbs_b.append(
            Limb(
                twists=np.stack([s[i].twists for s in singles]),
                constraint_wrenches=np.stack([s[i].constraint_wrenches for s in singles]),
                restriction_twists=np.stack([s[i].restriction_twists for s in singles]),
                actuated=0,
                actuation_wrench=np.stack([s[i].actuation_wrench for s in singles]),
            )
        )
    pm = ParallelManipulator(limbs_b)
    assert pm.H.shape == (5, 6, 6, 6)
    for k, s in enumerate(singles):
        p1 = ParallelManipulator(s)
        np.testing.assert_allclose(pm.J[k], p1.J, atol=1e-15)
        np.testing.assert_allclose(pm.H[k], p1.H, atol=1e-12)


def test_limb_validation():
    lb = prs3_limbs(STATES[0][0])[0]
    with pytest.raises(ValueError, match="actuated must be a joint index"):
        Limb(lb.twists, lb.constraint_wrenches, lb.restriction_twists, actuated=7,
             actuation_wrench=lb.actuation_wrench)
    with pytest.raises(ValueError, match=r"constraint_wrenches must have shape \(\.\.\., 1, 6\)"):
        Limb(lb.twists, np.zeros((2, 6)), lb.restriction_twists)
    with pytest.raises(ValueError, match="actuation wrench of bad must be reciprocal"):
        ParallelManipulator([
            Limb(lb.twists, lb.constraint_wrenches, lb.restriction_twists, actuated=0,
                 actuation_wrench=np.r_[1.0, 0, 0, 0, 0, 0],
                 name="bad")
        ] + prs3_limbs(STATES[0][0])[1:])


def test_singular_jacobian_is_reported():
    lb = prs3_limbs(STATES[0][0])
    # three copies of the same limb: the wrenches span only 2 dimensions
    with pytest.raises(SingularConfigurationError):
        ParallelManipulator([lb[0], lb[0], lb[0]]).J_pinv  # noqa: B018 - the property computes
