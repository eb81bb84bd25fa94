"""Inverse dynamics against Lagrange's equations by CasADi AD (tests/_lagrange.py).

The oracle uses the closed-form pose maps and the bodies' frames only (no
screws, no J, no H, no Newton-Euler): agreement is independent evidence for
the body twists and accelerators (Eqs. 8, 13, 20), the Newton-Euler wrenches,
and the projection through J^+ and J_i^LP.

Tolerance 1e-9 relative to the largest force of the sample, as the brief
sets: both sides are exact formulas evaluated in double precision; they
differ by rounding, amplified by the conditioning of the solve with dq/dg
(samples are kept where every limb's transmission measure and the QR pivot
ratio exceed 0.05, so cond <~ 1e3) -- measured ~3e-15.
"""

from __future__ import annotations

import _lagrange
import numpy as np
import pytest

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.dynamics.inertia import body_parameters
from parakin.mechanism import get

NAMES = ("prs3", "rps3", "tricept", "delta", "exechon")
BACKENDS = ("numpy", "casadi", "c")
RTOL = 1e-9


def samples(name, n, seed):
    """Random workspace samples well away from singularities (and from theta = 0 for the
    3-PRS/3-RPS, where (psi, theta, z) is a singular chart and dq/dg is not invertible)."""
    mech = get(name)
    ws = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    if "theta" in ws:
        ws["theta"] = (0.05, ws["theta"][1])
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(*ws[c], 6 * n) for c in mech.coordinates])
    ok = mech.jacobian(g, errors="mask", singularity_tol=0.05).valid
    g = g[ok][:n]
    assert len(g) == n
    scale = np.array([1.0 if c.unit == "rad" else 0.3 for c in mech.spec.pose.coordinates])
    gd = rng.uniform(-1, 1, (n, 3)) * scale
    gdd = rng.uniform(-1, 1, (n, 3)) * 5 * scale
    wrench = rng.normal(size=(n, 6)) * [200, 200, 200, 20, 20, 20]
    return g, gd, gdd, wrench


def random_inertia(mech, rng):
    """Random physical inertial parameters: masses 1-50 kg, com within 0.3 m, principal
    moments satisfying the triangle inequalities, random principal axes."""
    out = []
    for _ in mech.body_names:
        m = rng.uniform(1, 50)
        c = rng.uniform(-0.3, 0.3, 3)
        a, b = rng.uniform(0.1, 1.0, 2)
        lam = np.array([a, b, rng.uniform(abs(a - b), a + b)]) * m * 0.01
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        out.append(body_parameters(m, c, Q @ np.diag(lam) @ Q.T))
    return np.concatenate(out)


def rel_err(x, ref):
    return np.max(np.abs(x - ref), axis=-1) / np.max(np.abs(ref), axis=-1)


DATA = {name: samples(name, 60, 5) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", BACKENDS)
def test_forces_match_lagrange(name, backend):
    mech = get(name)
    g, gd, gdd, W = DATA[name]
    pi = mech.inertial_parameters()
    grav = np.array(mech.spec.gravity)
    ref = _lagrange.evaluate(name, g, gd, gdd, pi, grav, W)["force"]
    d = mech.inverse_dynamics(g, gd, gdd, wrench=W, backend=backend)
    assert d.force.shape == (len(g), 3) and d.constraint.shape == (len(g), mech.N - 3)
    assert rel_err(d.force, ref).max() < RTOL


@pytest.mark.parametrize("name", NAMES)
def test_forces_match_lagrange_for_random_inertia_and_gravity(name):
    """Random inertial parameters (every term of pi exercised, off-diagonal inertia,
    com off the axes) and a tilted gravity."""
    mech = get(name)
    rng = np.random.default_rng(9)
    g, gd, gdd, W = DATA[name]
    for _ in range(3):
        pi = random_inertia(mech, rng)
        grav = rng.normal(size=3) * 5
        ref = _lagrange.evaluate(name, g, gd, gdd, pi, grav, W)["force"]
        for backend in BACKENDS:
            d = mech.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=grav, wrench=W, backend=backend)
            assert rel_err(d.force, ref).max() < RTOL, backend


@pytest.mark.parametrize("backend", BACKENDS)
def test_forces_match_lagrange_for_another_geometry(backend):
    """A 3-PRS with other link lengths: the rods' default inertia follows l3 (an expression of
    the geometry in the description), the kinematics follow a, b, l3."""
    mech = get("prs3")
    geo = prs3.Geometry(a=0.22, b=0.30, l3=0.62)
    g, gd, gdd, W = DATA["prs3"]
    g = g + [0, 0, 0.05]  # longer rods: keep the platform as high above the sliders
    pi = mech.inertial_parameters(geometry=geo)
    ref = _lagrange.evaluate("prs3", g, gd, gdd, pi, mech.spec.gravity, W, geometry=geo.as_tuple())["force"]
    d = prs3.inverse_dynamics(g, gd, gdd, wrench=W, geometry=geo, backend=backend)
    assert rel_err(d.force, ref).max() < RTOL


def _tool_path(dt=2e-3):
    traj = SPRINT_Z3_MOTION.sample(dt=dt)
    return traj.t, traj.g, traj.g_dot, traj.g_ddot


@pytest.mark.parametrize("backend", BACKENDS)
def test_sprint_z3_trajectory_matches_lagrange(backend):
    """The paper's trajectory (one turn of precession at theta = 40 deg), with a cutting
    force of (300, -200, -500) N at the tool tip, 0.2 m from O' along the platform's z."""
    t, g, gd, gdd = _tool_path()
    mech = prs3.mechanism()
    W = prs3.wrench_at_point([300.0, -200.0, -500.0], [0, 0, 0.2], g=g)
    ref = _lagrange.evaluate("prs3", g, gd, gdd, mech.inertial_parameters(), mech.spec.gravity, W)["force"]
    d = prs3.inverse_dynamics(g, gd, gdd, wrench=W, backend=backend)
    assert np.max(np.abs(d.force - ref)) < RTOL * np.max(np.abs(ref))


def test_power_balance_along_the_sprint_z3_trajectory():
    """sum_i force_i q_dot_i = dE/dt - gravity power - external power, with the kinetic and
    potential energies and the external power by AD (no Jacobian); the actuator power is
    the evaluator's own `power` output.  Tolerance: 1e-9 of the largest power term."""
    t, g, gd, gdd = _tool_path()
    mech = prs3.mechanism()
    W = prs3.wrench_at_point([300.0, -200.0, -500.0], [0, 0, 0.2], g=g)
    d = prs3.inverse_dynamics(g, gd, gdd, wrench=W)
    o = _lagrange.evaluate("prs3", g, gd, gdd, mech.inertial_parameters(), mech.spec.gravity, W)
    lhs = d.power.sum(axis=1)
    rhs = o["dT"][:, 0] + o["dV"][:, 0] - o["P_ext"][:, 0]  # gravity power = -dV/dt
    scale = max(np.abs(o["dT"]).max(), np.abs(o["dV"]).max(), np.abs(o["P_ext"]).max())
    assert scale > 10  # W: the terms are not trivially small
    assert np.max(np.abs(lhs - rhs)) < RTOL * scale
    # and power is force * q_a_dot with q_a_dot from AD of the closed-form IK
    np.testing.assert_allclose(d.power, d.force * o["q_dot"], rtol=0, atol=1e-12 * np.abs(d.power).max())


def test_wrench_at_point_has_the_power_of_the_force_at_that_point():
    """f . v_tip (v_tip by AD of r + R p) equals the wrench's power on the platform twist."""
    import casadi as ca

    from parakin.runtime import artifacts

    mech = prs3.mechanism()
    t, g, gd, _ = _tool_path(dt=0.05)
    p, f = np.array([0.01, -0.02, 0.2]), np.array([300.0, -200.0, -500.0])
    pose = artifacts.casadi_function(mech.key, "pose")
    gs, gds = ca.SX.sym("g", 3), ca.SX.sym("gd", 3)
    out = pose(g=gs, geometry=ca.DM(list(mech.default_geometry.as_tuple())))
    tip = out["r"] + ca.reshape(out["R"], 3, 3).T @ ca.DM(p)  # R is flattened row-major
    v_tip = ca.Function("v", [gs, gds], [ca.jtimes(tip, gs, gds)])
    W = prs3.wrench_at_point(f, p, g=g)
    twist = prs3.twist(g, gd)
    for k in range(len(g)):
        expected = float(f @ np.asarray(v_tip(g[k], gd[k])).ravel())
        assert abs(W[k] @ twist[k] - expected) <= 1e-12 * max(1.0, abs(expected))
    # base axes: the point is taken as given
    np.testing.assert_allclose(prs3.wrench_at_point(f, p, axes="base"), np.r_[f, np.cross(p, f)], rtol=1e-15)
