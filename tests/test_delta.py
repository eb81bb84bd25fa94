"""The Delta (Clavel), built-in ``delta``: pure translation, constraint couples, rotary cranks.

Oracle: the standard crank-angle formula written here independently of the
description (the loop |P_i - C_i| = l with the tangent half-angle t = tan(q/2),
not atan2/acos), differentiated by CasADi AD and by complex steps.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from _support import casadi_batch, central5, complex_step

from parakin import UnreachablePoseError
from parakin.mechanism import get

BETA = (0.0, 2 * np.pi / 3, 4 * np.pi / 3)


def crank_angles(p, geo, xp=np):
    """Crank angles (rad, positive downwards from the horizontal radial direction): with
    d = P_i - B_i, u = d.e_i, w = d.z, K = (|d|^2 + L^2 - l^2)/(2L), the loop is
    u cos q - w sin q = K; with t = tan(q/2): (K + u) t^2 + 2 w t + (K - u) = 0, the
    elbow-out root written t = (K - u) / (sqrt(u^2 + w^2 - K^2) - w) (w < 0 below the base:
    no cancellation)."""
    rb, rp, L, l = geo
    out = []
    for beta in BETA:
        e = (math.cos(beta), math.sin(beta))
        dx, dy, dz = p[0] + (rp - rb) * e[0], p[1] + (rp - rb) * e[1], p[2]
        u, w = dx * e[0] + dy * e[1], dz
        K = (dx * dx + dy * dy + dz * dz + L * L - l * l) / (2 * L)
        t = (K - u) / (xp.sqrt(u * u + w * w - K * K) - w)
        out.append(2 * (xp.arctan(t) if xp is np else xp.atan(t)))
    return out


def crank_casadi(geo_n=4):
    import casadi as ca

    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("g_dot", 3), ca.SX.sym("g_ddot", 3)
    geo = ca.SX.sym("geometry", geo_n)
    q = ca.vertcat(*crank_angles([g[0], g[1], g[2]], [geo[k] for k in range(4)], ca))
    q_dot = ca.jtimes(q, g, gd)
    q_ddot = ca.jtimes(q_dot, g, gd) + ca.jtimes(q, g, gdd)
    return (ca.Function("q", [g, geo], [q]), ca.Function("q_dot", [g, gd, geo], [q_dot]),
            ca.Function("q_ddot", [g, gd, gdd, geo], [q_ddot]))


@pytest.fixture(scope="module")
def delta():
    return get("delta")


def samples(mech, n, seed):
    ws = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(*ws[c], 4 * n) for c in mech.coordinates])
    ok = mech.jacobian(g, errors="mask", singularity_tol=0.05).valid
    g = g[ok][:n]
    assert len(g) == n
    gd = rng.uniform(-1, 1, (n, 3)) * 2.0  # pick-and-place: m/s
    gdd = rng.uniform(-1, 1, (n, 3)) * 50.0  # about 5 g
    return g, gd, gdd


def rel_err(x, ref):
    return np.max(np.abs(np.asarray(x) - ref), axis=-1) / np.max(np.abs(ref), axis=-1)


def test_geometry_is_the_stated_one(delta):
    assert delta.default_geometry.as_dict() == {"rb": 0.2, "rp": 0.05, "L": 0.2, "l": 0.5}
    assert delta.coordinates == ("x", "y", "z") and delta.f == 3


@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_rates_match_ad_of_the_standard_crank_angle(delta, backend):
    g, gd, gdd = samples(delta, 300, 1)
    geo = np.array(delta.default_geometry.as_tuple())
    Q, QD, QDD = crank_casadi()
    np.testing.assert_allclose(delta.inverse_kinematics(g, backend=backend), casadi_batch(Q, g, geo), atol=1e-14)
    # exact formulas on both sides, well-conditioned poses (singularity_tol 0.05): rounding only
    assert rel_err(delta.inverse_velocity(g, gd, backend=backend), casadi_batch(QD, g, gd, geo)).max() < 1e-10
    assert rel_err(delta.inverse_acceleration(g, gd, gdd, backend=backend),
                   casadi_batch(QDD, g, gd, gdd, geo)).max() < 1e-10


def test_other_geometry_matches_ad(delta):
    """The geometry is a run-time input: a longer forearm, smaller platform."""
    g, gd, gdd = samples(delta, 200, 2)
    geometry = delta.geometry(rp=0.04, l=0.55)
    res = delta.inverse_acceleration(g, gd, gdd, geometry=geometry, errors="mask", singularity_tol=0.05)
    ok = res.valid
    assert ok.sum() >= 150
    geo = np.array(geometry.as_tuple())
    _, QD, QDD = crank_casadi()
    assert rel_err(delta.inverse_velocity(g[ok], gd[ok], geometry=geometry),
                   casadi_batch(QD, g[ok], gd[ok], geo)).max() < 1e-10
    assert rel_err(res.value[ok], casadi_batch(QDD, g[ok], gd[ok], gdd[ok], geo)).max() < 1e-10


def test_rates_match_complex_step(delta):
    g, gd, gdd = samples(delta, 15, 3)
    geo = delta.default_geometry.as_tuple()
    for k in range(len(g)):
        def path(t, k=k):
            return g[k] + gd[k] * t + 0.5 * gdd[k] * t * t

        def q_dot(t, path=path):
            return complex_step(lambda s: np.array(crank_angles(path(s), geo)), np.array(t, float), 1.0)

        # complex step exact to ~1e-15 relative; 5-point differences of it (h = 3e-4):
        # truncation h^4 q^(5) ~ 1e-14 * (|gdd| ~ 50)^2.5: a few 1e-9 rad/s^2
        np.testing.assert_allclose(delta.inverse_velocity(g[k], gd[k]), q_dot(0.0), atol=1e-12)
        np.testing.assert_allclose(delta.inverse_acceleration(g[k], gd[k], gdd[k]), central5(q_dot, 3e-4), atol=5e-8)


def test_constraint_rows_are_couples_and_vanish_along_motion(delta):
    g, gd, gdd = samples(delta, 300, 4)
    J, H = delta.jacobian(g), delta.hessian(g)
    assert J.shape == (300, 6, 6)
    # rows 3..5: the constraint wrenches (f; m) are pure couples, f = 0
    np.testing.assert_allclose(J[:, 3:, :3], 0, atol=1e-13)
    assert np.min(np.linalg.svd(J[:, 3:, 3:], compute_uv=False)[:, -1]) > 1e-2  # rank 3: rotations held
    t, A = delta.twist(g, gd), delta.accelerator(g, gd, gdd)
    np.testing.assert_allclose(t[:, 3:], 0, atol=0)  # pure translation: w = 0 exactly
    qd = np.einsum("nrk,nk->nr", J, t)
    np.testing.assert_allclose(qd[:, 3:], 0, atol=1e-12)  # J_c $_t = 0
    lhs = np.einsum("nrk,nk->nr", J, A) - np.einsum("na,nrab,nb->nr", qd, H, qd)
    # |A| ~ 50 m/s^2, |qd| ~ 10 rad/s: 1e-10 absolute is rounding
    np.testing.assert_allclose(lhs[:, 3:], 0, atol=1e-10)  # J_c A - q_dot^T H_c q_dot = 0
    np.testing.assert_allclose(lhs[:, :3], delta.inverse_acceleration(g, gd, gdd), atol=1e-9)


def test_forward_inverse_identities(delta):
    g, gd, gdd = samples(delta, 200, 5)
    qd, qdd = delta.inverse_velocity(g, gd), delta.inverse_acceleration(g, gd, gdd)
    t, A = delta.twist(g, gd), delta.accelerator(g, gd, gdd)
    assert rel_err(delta.forward_velocity(g, qd), t).max() < 1e-12
    assert rel_err(delta.forward_accelerator(g, qd, qdd), A).max() < 1e-11
    for gk in g[:25]:
        sol = delta.forward_kinematics(delta.inverse_kinematics(gk), g0=gk + [0.01, -0.01, 0.01])
        np.testing.assert_allclose(np.asarray(getattr(sol, "g", sol)).reshape(3), gk, atol=1e-10)


def test_out_of_reach_is_an_unreachable_pose(delta):
    """z = -0.75 m: |P_i - B_i| > L + l for every arm: acos's argument exceeds 1."""
    with pytest.raises(UnreachablePoseError, match="arm"):
        delta.inverse_kinematics([0.0, 0.0, -0.75])
    assert delta.inverse_kinematics([[0.0, 0.0, -0.45], [0.0, 0.0, -0.75]], errors="mask").valid.tolist() == [True, False]


def test_simulate_runs_a_pick_and_place_path(tmp_path):
    """parakin simulate --mechanism delta with a path CSV: a horizontal circle of radius
    0.1 m at z = -0.5 m, one turn in 1 s with a smooth (cycloidal) angle law."""
    path = tmp_path / "circle.csv"
    t = np.linspace(0.0, 1.0, 1001)
    s = t - np.sin(2 * np.pi * t) / (2 * np.pi)  # 0 -> 1, zero rate and acceleration at the ends
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "x", "y", "z"])
        for tk, sk in zip(t, s, strict=True):
            w.writerow([f"{tk:.6f}", 0.1 * math.cos(2 * math.pi * sk), 0.1 * math.sin(2 * math.pi * sk), -0.5])
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "parakin", "simulate", "--mechanism", "delta", "--trajectory",
                           str(path), "--out", str(out), "--no-plots"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert any(out.glob("*.csv"))
