"""3-PRS runtime against independent differentiation of the closed-form IK.

Oracles (tests/_support.py, independent of parakin): the paper's printed
closed-form inverse kinematics (Eqs. 21, 24-27) differentiated by CasADi
forward-mode AD (exact to rounding) and by complex step / central finite
differences in NumPy.
"""

from __future__ import annotations

import numpy as np
import pytest
from _support import (
    casadi_batch,
    central5,
    prs3_ik_casadi,
    prs3_ik_paper,
    prs3_pose_paper,
    workspace_samples,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from parakin import prs3

GEO = prs3.SPRINT_Z3
GEO_T = np.array(GEO.as_tuple())
G, GD, GDD = workspace_samples(1200, seed=2026)
Q_F, QD_F, QDD_F = prs3_ik_casadi()
BACKENDS = ("numpy", "casadi", "c")


def rel_err(x, ref):
    """Per-sample max error relative to the sample's largest reference entry."""
    x, ref = np.asarray(x), np.asarray(ref)
    scale = np.max(np.abs(ref), axis=-1)
    return np.max(np.abs(x - ref), axis=-1) / scale


@pytest.fixture(scope="module")
def ad_reference():
    return (casadi_batch(Q_F, G, GEO_T), casadi_batch(QD_F, G, GD, GEO_T),
            casadi_batch(QDD_F, G, GD, GDD, GEO_T))


@pytest.mark.parametrize("backend", BACKENDS)
def test_inverse_kinematics_velocity_acceleration_match_ad(backend, ad_reference):
    q_ref, qd_ref, qdd_ref = ad_reference
    q = prs3.inverse_kinematics(G, backend=backend)
    qd = prs3.inverse_velocity(G, GD, backend=backend)
    qdd = prs3.inverse_acceleration(G, GD, GDD, backend=backend)
    assert q.shape == qd.shape == qdd.shape == (len(G), 3)
    # Both sides are exact formulas in double precision; J and the AD graph
    # have condition numbers < 1e3 over this workspace, so the rounding
    # difference is < ~1e-13 relative.  1e-10 (the bound) keeps margin.
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-13)  # metres
    assert rel_err(qd, qd_ref).max() < 1e-10
    assert rel_err(qdd, qdd_ref).max() < 1e-10


def test_motion_equals_separate_evaluators(ad_reference):
    # backend 'numpy': the same generated expressions give the same bits (the C kernels are
    # compiled one by one, and gcc's vectorization and FMA contraction differ between them)
    m = prs3.motion(G, GD, GDD, backend="numpy")
    np.testing.assert_array_equal(m.q, prs3.inverse_kinematics(G, backend="numpy"))
    assert rel_err(m.q_a_ddot, ad_reference[2]).max() < 1e-10
    np.testing.assert_allclose(m.twist, prs3.twist(G, GD, backend="numpy"), rtol=1e-14, atol=1e-15)
    A = prs3.accelerator(G, GD, GDD, backend="numpy")
    w, v = m.twist[:, 3:], m.twist[:, :3]
    # acceleration = (v_dot; w_dot), accelerator = (v_dot - w x v; w_dot) (Eq. 13)
    np.testing.assert_allclose(m.acceleration[:, :3] - np.cross(w, v), A[:, :3], atol=1e-13)
    np.testing.assert_allclose(m.acceleration[:, 3:], A[:, 3:], atol=1e-14)


@pytest.mark.parametrize("k", range(0, 1200, 60))
def test_rates_match_finite_differences_of_ik(k):
    g, gd, gdd = G[k], GD[k], GDD[k]

    def path(t):
        return g + gd * t + 0.5 * gdd * t * t

    def q_of_t(t):
        return prs3_ik_paper(path(t), *GEO.as_tuple())

    def q_dot_cs(t):
        tc = np.array(t, dtype=complex) + 1e-30j
        return np.imag(q_of_t(tc)) / 1e-30

    # plain central differences, h = 1e-3: truncation h^4 q^(5)/30 ~ 1e-13
    # (q^(5) ~ 1e2 m/s^5 here), rounding ~ eps |q| / h ~ 1e-13 m/s -> 1e-9
    fd_qd = central5(q_of_t, 1e-3)
    # second derivative: 5-point difference (h = 3e-4) of complex-step rates:
    # truncation ~3e-12, rounding ~eps |q_dot| / h ~ 1e-12 m/s^2 -> 1e-9
    fd_qdd = central5(q_dot_cs, 3e-4)
    np.testing.assert_allclose(prs3.inverse_velocity(g, gd), fd_qd, atol=1e-9)
    np.testing.assert_allclose(prs3.inverse_velocity(g, gd), q_dot_cs(0.0), atol=1e-13)
    np.testing.assert_allclose(prs3.inverse_acceleration(g, gd, gdd), fd_qdd, atol=1e-9)


def test_pose_matches_paper_formulas():
    r, R = prs3.pose(G)
    for k in range(0, len(G), 97):
        r_p, R_p = prs3_pose_paper(G[k], GEO.a)
        np.testing.assert_allclose(r[k], r_p, atol=1e-15)
        np.testing.assert_allclose(R[k], R_p, atol=1e-15)
    # R is a rotation
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)


def test_coordinate_maps_are_derivatives():
    """H_v, H_w match finite differences of J_v, J_w; J_v, J_w those of the pose."""
    J_v, H_v, J_w, H_w = prs3.coordinate_maps(G[:50])
    for k in range(50):
        g = G[k]
        for j in range(3):
            e = np.eye(3)[j]
            # 5-point differences of smooth trig polynomials, h = 1e-3:
            # truncation ~h^4/30 * a ~ 1e-14, rounding ~eps/h ~ 2e-13 -> 1e-10
            dJv = central5(lambda t: prs3.coordinate_maps(g + t * e)[0], 1e-3)
            dJw = central5(lambda t: prs3.coordinate_maps(g + t * e)[2], 1e-3)
            np.testing.assert_allclose(H_v[k][:, j, :], dJv, atol=1e-10)
            np.testing.assert_allclose(H_w[k][:, j, :], dJw, atol=1e-10)
            dr = central5(lambda t: prs3_pose_paper(g + t * e, GEO.a)[0], 1e-3)
            np.testing.assert_allclose(J_v[k][:, j], dr, atol=1e-10)
            dR = central5(lambda t: prs3_pose_paper(g + t * e, GEO.a)[1], 1e-3)
            W = dR @ prs3_pose_paper(g, GEO.a)[1].T
            np.testing.assert_allclose(J_w[k][:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-10)


def test_constraint_rows_vanish():
    """J_c $_t = 0 and J_c A - q_dot^T H_c q_dot = 0 along feasible motion (Eqs. 6, 17)."""
    J = prs3.jacobian(G)
    H = prs3.hessian(G)
    t = prs3.twist(G, GD)
    A = prs3.accelerator(G, GD, GDD)
    q_dot = np.einsum("nrk,nk->nr", J, t)
    # exact zeros up to rounding of O(1) products: 1e-12 absolute
    np.testing.assert_allclose(q_dot[:, 3:], 0, atol=1e-12)
    lhs = np.einsum("nrk,nk->nr", J, A) - np.einsum("na,nrab,nb->nr", q_dot, H, q_dot)
    np.testing.assert_allclose(lhs[:, 3:], 0, atol=1e-10)
    # and the actuation rows are Eq. 18 with the generated H
    np.testing.assert_allclose(lhs[:, :3], prs3.inverse_acceleration(G, GD, GDD), atol=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_forward_maps_invert_inverse_maps(backend):
    qd = prs3.inverse_velocity(G, GD, backend=backend)
    qdd = prs3.inverse_acceleration(G, GD, GDD, backend=backend)
    t = prs3.twist(G, GD, backend=backend)
    A = prs3.accelerator(G, GD, GDD, backend=backend)
    # identities up to rounding amplified by cond(J) (< 1e2 scaled, < 1e3 raw)
    assert rel_err(prs3.forward_velocity(G, qd, backend=backend), t).max() < 1e-12
    assert rel_err(prs3.forward_accelerator(G, qd, qdd, backend=backend), A).max() < 1e-11


def test_forward_velocity_at_theta_zero():
    """At theta = 0 the (psi, theta, z) coordinates are singular but J is not."""
    g = np.array([[0.7, 0.0, 0.645]])
    t = prs3.forward_velocity(g, [[0.05, -0.02, 0.01]])
    J = prs3.jacobian(g)
    np.testing.assert_allclose(J[0] @ t[0], [0.05, -0.02, 0.01, 0, 0, 0], atol=1e-15)


def test_limb_joint_rates_and_accelerations():
    qd = prs3.inverse_velocity(G[:200], GD[:200])
    qdd = prs3.inverse_acceleration(G[:200], GD[:200], GDD[:200])
    th = prs3.limb_joint_rates(G[:200], qd)
    thdd = prs3.limb_joint_accelerations(G[:200], qd, qdd)
    assert th.shape == thdd.shape == (200, 3, 6)
    np.testing.assert_allclose(th[..., 0], qd, atol=1e-13)  # the slider of limb i is q_i
    np.testing.assert_allclose(thdd[..., 0], qdd, atol=1e-11)
    np.testing.assert_allclose(th[..., 5], 0, atol=1e-12)  # restriction intensities
    np.testing.assert_allclose(thdd[..., 5], 0, atol=1e-10)
    # every limb's own chain reproduces the platform twist and accelerator (Eqs. 3, 13)
    from parakin.screws.limb import limb_accelerator

    pm = prs3.manipulator(G[:200])
    t = prs3.twist(G[:200], GD[:200])
    A = prs3.accelerator(G[:200], GD[:200], GDD[:200])
    for i, lb in enumerate(pm.limbs):
        np.testing.assert_allclose(np.einsum("njK,nj->nK", lb.twists, th[:, i, :5]), t, atol=1e-12)
        np.testing.assert_allclose(limb_accelerator(lb.twists, th[:, i, :5], thdd[:, i, :5]), A, atol=1e-10)


def test_generated_agrees_with_generic_engine():
    g = G[:100]
    pm = prs3.manipulator(g)
    J, H = prs3.jacobian(g), prs3.hessian(g)
    # same formulas on different code paths: rounding only (1e-12 relative)
    assert np.max(np.abs(J - pm.J)) <= 1e-12 * np.max(np.abs(J))
    assert np.max(np.abs(H - pm.H)) <= 1e-12 * np.max(np.abs(H))
    t, A = prs3.twist(g, GD[:100]), prs3.accelerator(g, GD[:100], GDD[:100])
    assert rel_err(pm.inverse_acceleration(t, A)[:, :3], prs3.inverse_acceleration(g, GD[:100], GDD[:100])).max() < 1e-12
    qd, qdd = prs3.inverse_velocity(g, GD[:100]), prs3.inverse_acceleration(g, GD[:100], GDD[:100])
    rates = pm.limb_joint_rates(qd)
    accs = pm.limb_joint_accelerations(qd, qdd)
    th, thdd = prs3.limb_joint_rates(g, qd), prs3.limb_joint_accelerations(g, qd, qdd)
    for i in range(3):
        np.testing.assert_allclose(th[:, i, :5], rates[i][:, :5], atol=1e-12)
        np.testing.assert_allclose(thdd[:, i, :5], accs[i][:, :5], atol=1e-10)


FUNCS = {
    "inverse_kinematics": lambda be: prs3.inverse_kinematics(G, backend=be),
    "pose": lambda be: np.concatenate([prs3.pose(G, backend=be)[0], prs3.pose(G, backend=be)[1].reshape(-1, 9)], 1),
    "coordinate_maps": lambda be: np.concatenate([x.reshape(len(G), -1) for x in prs3.coordinate_maps(G, backend=be)], 1),
    "jacobian": lambda be: prs3.jacobian(G, backend=be).reshape(len(G), -1),
    "hessian": lambda be: prs3.hessian(G, backend=be).reshape(len(G), -1),
    "twist": lambda be: prs3.twist(G, GD, backend=be),
    "accelerator": lambda be: prs3.accelerator(G, GD, GDD, backend=be),
    "inverse_velocity": lambda be: prs3.inverse_velocity(G, GD, backend=be),
    "inverse_acceleration": lambda be: prs3.inverse_acceleration(G, GD, GDD, backend=be),
    "forward_velocity": lambda be: prs3.forward_velocity(G, GD * 0.1, backend=be),
    "forward_accelerator": lambda be: prs3.forward_accelerator(G, GD * 0.1, GDD * 0.1, backend=be),
    "forward_acceleration": lambda be: prs3.forward_acceleration(G, GD * 0.1, GDD * 0.1, backend=be),
    "limb_joint_rates": lambda be: prs3.limb_joint_rates(G, GD * 0.1, backend=be).reshape(len(G), -1),
    "limb_joint_accelerations": lambda be: prs3.limb_joint_accelerations(G, GD * 0.1, GDD * 0.1, backend=be).reshape(len(G), -1),
    "motion": lambda be: np.concatenate(prs3.motion(G, GD, GDD, backend=be), 1),
}


@pytest.mark.parametrize("name", sorted(FUNCS))
def test_backends_agree(name):
    ref = FUNCS[name]("numpy")
    scale = np.max(np.abs(ref), axis=1, keepdims=True)
    for be in ("casadi", "c"):
        # same program, different arithmetic engines: C may contract a*b+c into
        # an FMA and libm differs by an ulp; 1e-12 relative to the sample's largest entry
        diff = np.max(np.abs(FUNCS[name](be) - ref) / scale)
        assert diff <= 1e-12, f"{name} {be}: {diff:.2e}"


def test_batch_shapes_broadcast():
    g = G[:12].reshape(3, 4, 3)
    qdd = prs3.inverse_acceleration(g, GD[0], GDD[:4])  # (3,4) with () and (4,)
    assert qdd.shape == (3, 4, 3)
    np.testing.assert_allclose(qdd[1, 2], prs3.inverse_acceleration(g[1, 2], GD[0], GDD[2]), atol=0)
    assert prs3.hessian(G[0]).shape == (6, 6, 6)
    assert prs3.inverse_kinematics(np.zeros((0, 3)) + [0, 0, 0.6]).shape == (0, 3)


@settings(max_examples=60, deadline=None)
@given(
    psi=st.floats(-np.pi, np.pi), theta=st.floats(0, np.radians(40)), z=st.floats(0.5, 0.75),
    rates=st.lists(st.floats(-3, 3), min_size=6, max_size=6),
)
def test_hypothesis_inverse_acceleration_matches_ad(psi, theta, z, rates):
    g = np.array([[psi, theta, z]])
    gd, gdd = np.array([rates[:3]]), np.array([rates[3:]]) * 4
    ref = casadi_batch(QDD_F, g, gd, gdd, GEO_T)
    ours = prs3.inverse_acceleration(g, gd, gdd)
    scale = max(np.max(np.abs(ref)), 1e-12)
    assert np.max(np.abs(ours - ref)) <= 1e-10 * scale + 1e-15


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("backend", BACKENDS)
def test_other_geometries_match_ad(seed, backend):
    """The geometry is an input, not baked in: random (a, b, l3), checked as above."""
    rng = np.random.default_rng(100 + seed)
    a = rng.uniform(0.1, 0.4)
    b = a * rng.uniform(0.8, 1.6)
    l3 = rng.uniform(1.5, 3.0) * max(a, b)
    geo = prs3.Geometry(a=a, b=b, l3=l3)
    n = 400
    g = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 0.6, n), l3 * rng.uniform(0.8, 1.4, n)])
    gd, gdd = GD[:n], GDD[:n]
    # keep poses with every rod at least 0.2 from the slider's normal plane (as workspace_samples);
    # limits=False: the example joint limits are the Sprint Z3's, in m, not these geometries'
    res = prs3.inverse_acceleration(g, gd, gdd, geometry=geo, backend=backend, errors="mask", singularity_tol=0.2,
                                    limits=False)
    ok = res.valid
    assert ok.sum() >= 100, ok.sum()
    geo_t = np.array(geo.as_tuple())
    assert rel_err(prs3.inverse_velocity(g[ok], gd[ok], geometry=geo, backend=backend, limits=False),
                   casadi_batch(QD_F, g[ok], gd[ok], geo_t)).max() < 1e-10
    assert rel_err(res.value[ok], casadi_batch(QDD_F, g[ok], gd[ok], gdd[ok], geo_t)).max() < 1e-10
    # and a different geometry gives different numbers (the argument is used)
    assert rel_err(prs3.inverse_acceleration(g[ok], gd[ok], gdd[ok], backend=backend, limits=False),
                   res.value[ok]).min() > 1e-3
