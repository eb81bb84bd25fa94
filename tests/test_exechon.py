"""The Exechon-type head (2-UPR + SPR, issue 14 item 3): closed-form IK against the geometry
written out here, rates and accelerations against CasADi AD of the closed-form IK and pose (no J,
no H), forward-inverse identities, constraint rows zero along feasible motion, `parakin simulate`."""

from __future__ import annotations

import numpy as np
import pytest

from parakin.analysis.verification import ad_reference, compare
from parakin.mechanism import Mechanism

A, A2, B, B2 = 0.12, 0.15, 0.30, 0.35  # the description's example geometry [m]


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _samples(n=200, seed=3):
    rng = np.random.default_rng(seed)
    G = np.stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(0.55, 0.85, n)], -1)
    return G, rng.normal(size=(n, 3)) * [0.5, 0.5, 0.1], rng.normal(size=(n, 3)) * [2, 2, 0.5]


@pytest.fixture(scope="module")
def exechon():
    return Mechanism("exechon")


def test_inverse_kinematics_is_the_stated_geometry(exechon):
    G, _, _ = _samples()
    q = exechon.inverse_kinematics(G)
    for k, (th, ph, z) in enumerate(G):
        R = _rx(th) @ _ry(ph)
        x = (z + B2 * np.sin(th)) * np.tan(ph)  # A_2 - B_2 normal to the SPR's R axis R x
        r = _rx(th) @ [x, 0, z]
        A1, A3, Ap2 = r + R @ [-A, 0, 0], r + R @ [A, 0, 0], r + R @ [0, A2, 0]
        assert abs((Ap2 - [0, B2, 0]) @ R[:, 0]) < 1e-14
        # actuators in the description's limb order: UPR 1, UPR 3, SPR 2
        expect = [np.linalg.norm(A1 - [-B, 0, 0]), np.linalg.norm(A3 - [B, 0, 0]), np.linalg.norm(Ap2 - [0, B2, 0])]
        # the same closed form in another order: a few ulps of lengths of ~0.7 m
        np.testing.assert_allclose(q[k], expect, rtol=0, atol=1e-14)
        # legs 1 and 3 lie in the plane through x normal to e = rot_x(theta) y
        e = _rx(th)[:, 1]
        assert abs(A1 @ e) < 1e-14 and abs(A3 @ e) < 1e-14


@pytest.mark.parametrize("backend", ["numpy", "c", "casadi"])
def test_motion_against_ad_of_the_closed_form(exechon, backend):
    G, Gd, Gdd = _samples()
    m = exechon.motion(G, Gd, Gdd, backend=backend)
    ref = ad_reference(G, Gd, Gdd, exechon.default_geometry, mechanism=exechon.key)
    for d in compare(m, ref):
        # machine precision (like the built-ins' 1e-16..1e-15): 1e-12 leaves room for the
        # conditioning of the 8 x 6 least-squares J^+ over the workspace
        assert d.relative < 1e-12, d


def test_forward_velocity_and_acceleration_invert_the_inverse_ones(exechon):
    G, Gd, Gdd = _samples(60)
    m = exechon.motion(G, Gd, Gdd)
    tw = exechon.forward_velocity(G, m.q_a_dot)
    np.testing.assert_allclose(tw, m.twist, rtol=0, atol=1e-12 * np.abs(m.twist).max())
    fm = exechon.forward_motion(m.q, m.q_a_dot, m.q_a_ddot, g0=[0.0, 0.0, 0.7])
    np.testing.assert_allclose(fm.g, G, rtol=0, atol=1e-11)
    np.testing.assert_allclose(fm.acceleration, m.acceleration, rtol=0, atol=1e-9 * np.abs(m.acceleration).max())


def test_constraint_rows_vanish_along_motion(exechon):
    G, Gd, Gdd = _samples(100)
    J = exechon.jacobian(G)
    m = exechon.motion(G, Gd, Gdd)
    f = 3
    assert J.shape[-2:] == (8, 6)  # 3 actuations, 2 + 2 + 1 constraint rows (overconstrained: rank 6)
    jt = np.einsum("nrk,nk->nr", J, m.twist)
    np.testing.assert_allclose(jt[:, :f], m.q_a_dot, rtol=0, atol=1e-13)
    scale = np.abs(J[:, f:]).max() * np.abs(m.twist).max()
    assert np.abs(jt[:, f:]).max() < 1e-13 * scale
    assert all(np.linalg.matrix_rank(Jk, tol=1e-9) == 6 for Jk in J)


def test_joint_limits_at_home_and_simulate(exechon, tmp_path):
    from parakin.cli import main

    assert exechon.joint_limits([0.0, 0.0, 0.7]).valid
    t = np.linspace(0, 2, 401)
    path = tmp_path / "p.csv"
    rows = [f"{tk:.17g},{0.2 * np.sin(np.pi * tk):.17g},{0.15 * np.sin(2 * np.pi * tk):.17g},{0.7 + 0.05 * np.cos(np.pi * tk):.17g}"
            for tk in t]
    path.write_text("t,theta,phi,z\n" + "\n".join(rows) + "\n")
    out = tmp_path / "o"
    assert main(["simulate", "--mechanism", "exechon", "--trajectory", str(path), "--no-plots", "--out", str(out)]) == 0
    assert (out / "trajectory.csv").exists()
