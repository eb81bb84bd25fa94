"""Self-checks of the Pinocchio 3-PRS inverse-dynamics oracle (tests/oracles/pinocchio_prs3.py).

Nothing here uses parakin's kinematics or dynamics: the oracle is checked
against hand statics, against the principle of virtual work and Lagrange's
equations written on the closed-form pose maps (NumPy complex step, CasADi
AD), and against its own energy (power balance), so that it can serve as the
peer-library reference for parakin's inverse dynamics (issue 13, items 4-5).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from _support import CS_STEP, complex_step  # noqa: E402
from oracles import pinocchio_prs3 as P  # noqa: E402

from parakin.errors import SingularConfigurationError, UnreachablePoseError  # noqa: E402

G0 = 9.81
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def oracle():
    return P.Prs3Pinocchio()


def workspace_samples(n, seed):
    """Random workspace motion samples (psi in [-pi, pi], theta in [0, 45 deg], z in [0.5, 0.75] m)."""
    rng = np.random.default_rng(seed)
    g = np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(0, math.pi / 4, n), rng.uniform(0.5, 0.75, n)]
    )
    return g, rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))


def rel(x, ref):
    return np.max(np.abs(np.asarray(x) - ref)) / max(np.max(np.abs(ref)), 1.0)


# --- independent closed-form helpers (NumPy, complex-safe) ------------------------------
def positions(g):
    """r, R, q, s3 as arrays from the oracle's closed form (complex-safe)."""
    r, R, q, s3 = P.closed_form(g)
    return np.array(r), np.array(R), np.array(q), np.array(s3)


def rod_angles(g):
    """Revolute angles alpha_i: s3_i = cos(alpha) e_z - sin(alpha) u_i (the oracle's rod zero).

    arctan of the ratio (complex-safe, unlike arctan2) is exact here since s3z > 0."""
    _, _, _, s3 = positions(g)
    u = np.array([[math.cos(b), math.sin(b), 0.0] for b in P.BETA])
    return np.arctan(-np.sum(s3 * u, axis=1) / s3[:, 2])


def potential(g, inertia=P.SPRINT_Z3_INERTIA, gravity=(0, 0, -G0)):
    """Potential energy -sum m gravity . c of all bodies from the closed form [J]."""
    a, b, l3 = P.GEOMETRY
    r, R, q, s3 = positions(g)
    grav = np.asarray(gravity, float)
    V = -inertia.platform_mass * grav @ (r + R @ np.array(inertia.platform_com))
    for i, beta in enumerate(P.BETA):
        Pt = np.array([b * math.cos(beta), b * math.sin(beta), q[i]])
        V = V - inertia.carriage_mass * grav @ Pt - inertia.rod_mass * grav @ (Pt + l3 * s3[i] / 2)
    return V


# --- kinematics of the consistent state -------------------------------------------------
@pytest.mark.parametrize("k", range(12))
def test_state_closes_the_loops_and_moves_the_platform_as_prescribed(oracle, k):
    g, gd, gdd = (x[k] for x in workspace_samples(12, seed=3))
    st = oracle.state(g, gd, gdd)
    cf = oracle.closed_form_motion(g, gd, gdd)
    # Positions: the closed form assembles Pinocchio's tree; residual is rounding (~1e-16 m).
    assert np.max(np.abs(oracle.loop_residual(st.q))) < 1e-14
    # Pinocchio's constraint Jacobian is platform point minus rod end, base axes (this fixes
    # the meaning of lambda): compare with its frame Jacobians.
    Jc = oracle.constraint_jacobian(st.q)
    pin.computeJointJacobians(oracle.model, oracle.data, st.q)
    for i in range(3):
        J1 = pin.getFrameJacobian(oracle.model, oracle.data, oracle.platform, oracle.platform_points[i], LWA)
        J2 = pin.getFrameJacobian(oracle.model, oracle.data, oracle.rods[i], oracle.rod_end, LWA)
        np.testing.assert_allclose(Jc[3 * i : 3 * i + 3], J1[:3] - J2[:3], rtol=0, atol=1e-15)
    assert np.max(np.abs(Jc @ st.v)) < 1e-13  # solved velocity closes the loops (m/s, rounding)
    np.testing.assert_array_equal(st.v[oracle.act], st.q_a_dot)
    np.testing.assert_array_equal(st.a[oracle.act], st.q_a_ddot)
    # Platform twist and classical acceleration at O' from Pinocchio equal the pose maps
    # differentiated by CasADi AD; all values O(1-10), rounding ~1e-15.
    pin.forwardKinematics(oracle.model, oracle.data, st.q, st.v, st.a)
    vel = pin.getFrameVelocity(oracle.model, oracle.data, oracle.platform, pin.SE3.Identity(), LWA)
    acc = pin.getFrameClassicalAcceleration(oracle.model, oracle.data, oracle.platform, pin.SE3.Identity(), LWA)
    np.testing.assert_allclose(vel.linear, cf["r_dot"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(vel.angular, cf["w"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(acc.linear, cf["r_ddot"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(acc.angular, cf["w_dot"], rtol=0, atol=1e-12)
    # The rod end has the platform point's classical acceleration (second-order closure).
    for i in range(3):
        a1 = pin.getFrameClassicalAcceleration(
            oracle.model, oracle.data, oracle.platform, oracle.platform_points[i], LWA
        )
        a2 = pin.getFrameClassicalAcceleration(oracle.model, oracle.data, oracle.rods[i], oracle.rod_end, LWA)
        np.testing.assert_allclose(a1.linear, a2.linear, rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", range(6))
def test_rates_match_complex_step_of_the_closed_form(oracle, k):
    """Slider and rod rates of the state against differentiation of the closed form along
    the quadratic path g(t) = g + g_dot t + g_ddot t^2 / 2 (no CasADi, no Pinocchio).

    First derivatives by complex step (exact to rounding, h = 1e-30); second derivatives
    by 5-point central differences (h = 1e-3 s) of the complex-step first derivative:
    truncation h^4 |f^(5)| / 30 ~ 1e-12 * |f^(5)| (<~1e3 here), rounding ~eps/h ~ 1e-13,
    so 1e-9 m/s^2 (rad/s^2) is a safe bound.
    """
    g, gd, gdd = (x[k] for x in workspace_samples(6, seed=5))
    st = oracle.state(g, gd, gdd)

    def path(t):
        return g + gd * t + gdd * t**2 / 2

    def rate(f, t):
        return complex_step(lambda s: f(path(t + s[0])), [0.0], [1.0])

    def ddt(f):
        h = 1e-3
        return (-rate(f, 2 * h) + 8 * rate(f, h) - 8 * rate(f, -h) + rate(f, -2 * h)) / (12 * h)

    def q_of(x):
        return positions(x)[2]

    rods = [oracle.model.joints[j].idx_v for j in oracle.rods]
    np.testing.assert_allclose(st.q_a_dot, rate(q_of, 0.0), rtol=0, atol=1e-14)
    np.testing.assert_allclose(st.v[rods], rate(rod_angles, 0.0), rtol=0, atol=1e-13)
    np.testing.assert_allclose(st.q_a_ddot, ddt(q_of), rtol=0, atol=1e-9)
    np.testing.assert_allclose(st.a[rods], ddt(rod_angles), rtol=0, atol=1e-9)
    np.testing.assert_allclose(P.actuator_rates(g, gd, gdd)[0], q_of(g), rtol=0, atol=1e-15)
    assert CS_STEP < 1e-20  # the complex step really is free of truncation error


# --- statics ------------------------------------------------------------------------------
@pytest.mark.parametrize("z", [0.5, 0.645, 0.75])
def test_symmetric_rest_pose_hand_statics(oracle, z):
    """theta = psi = 0 at rest: three equal forces carrying all the weight, by hand.

    Vertical balance of all moving bodies: the frictionless prismatic guides react
    nothing along s1, so the actuators carry everything, including the rods' share,
    which is their full weight 3 x 5 kg (part reaches the carriage directly through
    the revolute, the rest through the platform, but all of it ends on the
    carriages): sum f = (60 + 3 x 15 + 3 x 5) kg x 9.81 = 1177.2 N, f_i = 392.4 N.

    The spherical joints carry the platform: lambda_i,z = 60 g / 3 = 196.2 N up, and
    a horizontal component along -u_i (inwards) from the rod's moment balance about
    the revolute axis s2 at P_i (rod from P_i to A_i, horizontal run h = b - a =
    0.0625 m inwards, rise v = sqrt(l3^2 - h^2); gravity m_r g at mid-rod; the
    platform presses on the rod with -lambda_i):
        h lambda_z + (h / 2) m_r g = v lambda_u   =>   lambda_u = h (lambda_z + m_r g / 2) / v.
    """
    inert = P.SPRINT_Z3_INERTIA
    res = oracle.inverse_dynamics([0.0, 0.0, z], [0.0] * 3, [0.0] * 3)
    total = (60.0 + 3 * 15.0 + 3 * 5.0) * G0
    assert total == pytest.approx(inert.total_mass() * G0, rel=1e-15)
    # Forces O(400 N) from a well-conditioned 12 x 12 solve: rounding ~1e-13 N.
    np.testing.assert_allclose(res.force, np.full(3, total / 3), rtol=1e-13)
    assert res.force.sum() == pytest.approx(1177.2, rel=1e-13)
    a, b, l3 = P.GEOMETRY
    h = b - a
    v = math.sqrt(l3**2 - h**2)
    lam_z = inert.platform_mass * G0 / 3
    lam_u = h * (lam_z + inert.rod_mass * G0 / 2) / v
    for i, beta in enumerate(P.BETA):
        u = np.array([math.cos(beta), math.sin(beta), 0.0])
        np.testing.assert_allclose(res.constraint_force[i], -lam_u * u + [0, 0, lam_z], rtol=0, atol=1e-11)


@pytest.mark.parametrize("k", range(8))
def test_rest_forces_obey_virtual_work(oracle, k):
    """At rest, any pose, with an external wrench: sum f_i dq_i = dV - delta W_ext for every
    virtual displacement dg (no Pinocchio): f = (dq/dg)^-T (dV/dg - Q_ext), with
    Q_ext,j = f_ext . dr/dg_j + m_ext . omega_j, hat(omega_j) = dR/dg_j R^T.
    Derivatives by complex step (exact to rounding); forces O(1e3 N), so rtol 1e-11
    covers the rounding of both sides through cond(dq/dg) <~ 1e2.
    """
    rng = np.random.default_rng(11 + k)
    g = workspace_samples(8, seed=7)[0][k]
    wrench = np.concatenate([rng.uniform(-300, 300, 3), rng.uniform(-50, 50, 3)])
    gravity = (0.0, 0.0, -G0) if k % 2 else tuple(rng.uniform(-10, 10, 3))
    res = oracle.inverse_dynamics(g, [0.0] * 3, [0.0] * 3, gravity=gravity, wrench=wrench)
    _, R, _, _ = positions(g)
    E = np.eye(3)
    dq = np.column_stack([complex_step(lambda x: positions(x)[2], g, E[j]) for j in range(3)])
    dV = np.array([complex_step(lambda x: potential(x, gravity=gravity), g, E[j]) for j in range(3)])
    Q_ext = np.empty(3)
    for j in range(3):
        dr = complex_step(lambda x: positions(x)[0], g, E[j])
        dR = complex_step(lambda x: positions(x)[1], g, E[j])
        Wj = dR @ R.T
        omega = np.array([Wj[2, 1], Wj[0, 2], Wj[1, 0]])
        Q_ext[j] = wrench[:3] @ dr + wrench[3:] @ omega
    expected = np.linalg.solve(dq.T, dV - Q_ext)
    np.testing.assert_allclose(res.force, expected, rtol=1e-11, atol=1e-9)


# --- dynamics -----------------------------------------------------------------------------
def lagrange_forces_function(inertia=P.SPRINT_Z3_INERTIA):
    """Actuator forces by Lagrange's equations in g, by CasADi AD of the closed-form energies.

    T = platform (com velocity, omega from R_dot R^T, inertia R I R^T) + carriages (q_dot)
    + rods (mid-point velocity; angular velocity alpha_dot s2, about a transverse axis);
    V = -sum m gravity . c.  Q = d/dt dL/dg_dot - dL/dg, f = (dq/dg)^-T (Q - Q_ext).
    """
    a, b, l3 = P.GEOMETRY
    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("gd", 3), ca.SX.sym("gdd", 3)
    grav, wr = ca.SX.sym("gravity", 3), ca.SX.sym("wrench", 6)
    r, R, q, s3 = P.closed_form([g[0], g[1], g[2]], ca)
    r, q = ca.vertcat(*r), ca.vertcat(*q)
    R = ca.vertcat(*[ca.horzcat(*row) for row in R])

    def vel(x):
        return ca.jtimes(x, g, gd)

    W = ca.reshape(vel(ca.reshape(R, 9, 1)), 3, 3) @ R.T
    w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
    c = r + R @ ca.DM(inertia.platform_com)
    I_base = R @ ca.DM(inertia.platform_inertia_matrix()) @ R.T
    T = 0.5 * inertia.platform_mass * ca.sumsqr(vel(c)) + 0.5 * w.T @ I_base @ w
    V = -inertia.platform_mass * ca.dot(grav, c)
    m, rad = inertia.rod_mass, inertia.rod_radius
    I_t = m * (3 * rad**2 + l3**2) / 12
    for i, beta in enumerate(P.BETA):
        cb, sb = math.cos(beta), math.sin(beta)
        s = ca.vertcat(*s3[i])
        Pt = ca.vertcat(b * cb, b * sb, q[i])
        mid = Pt + l3 * s / 2
        alpha = ca.atan2(-(s[0] * cb + s[1] * sb), s[2])
        T += 0.5 * inertia.carriage_mass * vel(q[i]) ** 2
        T += 0.5 * m * ca.sumsqr(vel(mid)) + 0.5 * I_t * vel(alpha) ** 2
        V -= (inertia.carriage_mass * ca.dot(grav, Pt)) + m * ca.dot(grav, mid)
    L = T - V
    dL_dgd = ca.gradient(L, gd)
    Q = ca.jtimes(dL_dgd, g, gd) + ca.jtimes(dL_dgd, gd, gdd) - ca.gradient(L, g)
    Q_ext = vel(r).T @ wr[:3] + w.T @ wr[3:]
    Q_ext = ca.gradient(Q_ext, gd)  # power is linear in g_dot: its gradient is Q_ext
    f = ca.solve(ca.jacobian(q, g).T, Q - Q_ext)
    return ca.Function("lagrange_forces", [g, gd, gdd, grav, wr], [f])


@pytest.fixture(scope="module")
def lagrange():
    return lagrange_forces_function()


@pytest.mark.parametrize("k", range(10))
def test_forces_match_lagrange_equations(oracle, lagrange, k):
    """Random workspace motions with gravity and an external wrench: Pinocchio's
    constrained RNEA equals Lagrange's equations on the closed-form energies (CasADi AD,
    exact up to rounding on both sides; forces O(1e3 N), cond <~ 1e2; measured <= 2.5e-15
    relative over 200 samples: rtol 1e-12)."""
    g, gd, gdd = (x[k] for x in workspace_samples(10, seed=13))
    rng = np.random.default_rng(k)
    wrench = np.concatenate([rng.uniform(-300, 300, 3), rng.uniform(-50, 50, 3)]) if k % 2 else np.zeros(6)
    gravity = (0.0, 0.0, -G0)
    res = oracle.inverse_dynamics(g, gd, gdd, gravity=gravity, wrench=wrench)
    expected = np.array(lagrange(g, gd, gdd, gravity, wrench)).reshape(3)
    np.testing.assert_allclose(res.force, expected, rtol=1e-12, atol=1e-9)


def random_inertia(rng):
    """Random but physical inertial parameters: a full platform tensor R diag(p) R^T with
    principal moments obeying the triangle inequality, an off-axis centre of mass."""
    p = rng.uniform(0.5, 3.0, 3)
    p[2] = rng.uniform(abs(p[0] - p[1]) + 0.1, p[0] + p[1])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return P.Prs3Inertia(
        platform_mass=rng.uniform(20, 80),
        platform_com=tuple(rng.uniform(-0.1, 0.1, 3)),
        platform_inertia=tuple(map(tuple, Q @ np.diag(p) @ Q.T)),
        carriage_mass=rng.uniform(5, 20),
        rod_mass=rng.uniform(1, 8),
        rod_radius=rng.uniform(0.01, 0.04),
    )


@pytest.mark.parametrize("k", range(4))
def test_forces_match_lagrange_equations_for_other_inertia(k):
    """The same agreement for random inertial parameters (full platform tensor, off-axis
    centre of mass) and a random gravity direction: the oracle's inertia plumbing is
    not tuned to the defaults."""
    rng = np.random.default_rng(100 + k)
    inertia = random_inertia(rng)
    oracle = P.Prs3Pinocchio(inertia=inertia)
    lagrange = lagrange_forces_function(inertia)
    g, gd, gdd = (x[k] for x in workspace_samples(4, seed=17))
    gravity = rng.uniform(-10, 10, 3)
    wrench = np.concatenate([rng.uniform(-300, 300, 3), rng.uniform(-50, 50, 3)])
    res = oracle.inverse_dynamics(g, gd, gdd, gravity=gravity, wrench=wrench)
    expected = np.array(lagrange(g, gd, gdd, gravity, wrench)).reshape(3)
    np.testing.assert_allclose(res.force, expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("k", range(8))
def test_constraint_forces_satisfy_the_platform_newton_euler_equations(oracle, k):
    """lambda_i (force of A_i on the platform, base axes) balances the platform by hand:
    m (r_ddot + w_dot x c + w x (w x c)) = sum lambda_i + f_ext + m gravity, and about
    the centre of mass p_c = r + c, c = R c0, with I = R I0 R^T:
    I w_dot + w x I w = sum (R a_i0 - c) x lambda_i + m_ext - c x f_ext.
    Motion from the closed-form pose maps (CasADi AD); loads O(1e3 N), rounding 1e-11."""
    rng = np.random.default_rng(200 + k)
    g, gd, gdd = (x[k] for x in workspace_samples(8, seed=19))
    wrench = np.concatenate([rng.uniform(-300, 300, 3), rng.uniform(-50, 50, 3)])
    gravity = np.array([0.0, 0.0, -G0])
    res = oracle.inverse_dynamics(g, gd, gdd, gravity=gravity, wrench=wrench)
    cf = oracle.closed_form_motion(g, gd, gdd)
    inert = oracle.inertia
    R, w, wd = cf["R"], cf["w"], cf["w_dot"]
    c = R @ np.array(inert.platform_com)
    I = R @ inert.platform_inertia_matrix() @ R.T
    lam = res.constraint_force
    m = inert.platform_mass
    lhs_f = m * (cf["r_ddot"] + np.cross(wd, c) + np.cross(w, np.cross(w, c)))
    np.testing.assert_allclose(lhs_f, lam.sum(axis=0) + wrench[:3] + m * gravity, rtol=0, atol=1e-11)
    moment = sum(np.cross(R @ oracle.a0[i] - c, lam[i]) for i in range(3)) + wrench[3:] - np.cross(c, wrench[:3])
    np.testing.assert_allclose(I @ wd + np.cross(w, I @ w), moment, rtol=0, atol=1e-11)


def test_power_balance_along_a_smooth_path(oracle):
    """sum f_i q_dot_i + external power = dE/dt - gravity power along a smooth path.

    E is Pinocchio's kinetic energy; the gravity power M gravity . v_com from Pinocchio's
    centre-of-mass velocity; dE/dt by 5-point central differences with h = 1e-3 s:
    truncation h^4 |E^(5)| / 30 with |E^(5)| <~ 1e4 J/s^5 here (~3e-9 W), rounding
    ~ eps |E| / h ~ 1e-11 W; the power itself is O(1e2 W), so atol 1e-7 W.
    """
    g0 = np.array([0.4, 0.35, 0.62])
    amp = np.array([1.2, 0.3, 0.08])
    om = np.array([2.0, 3.0, 5.0])
    wrench = np.array([120.0, -80.0, -200.0, 10.0, -5.0, 3.0])  # constant, base axes

    def motion(t):
        return g0 + amp * np.sin(om * t), amp * om * np.cos(om * t), -amp * om**2 * np.sin(om * t)

    oracle.set_gravity((0.0, 0.0, -G0))
    M = oracle.inertia.total_mass()

    def kinetic(t):
        st = oracle.state(*motion(t))
        return oracle.energy(st.q, st.v)[0]

    h = 1e-3
    powers = []
    for t in np.linspace(0.0, 1.0, 9):
        res = oracle.inverse_dynamics(*motion(t), gravity=(0.0, 0.0, -G0), wrench=wrench)
        st = oracle.state(*motion(t))
        cf = oracle.closed_form_motion(*motion(t))
        pin.centerOfMass(oracle.model, oracle.data, st.q, st.v)
        p_gravity = M * np.array([0.0, 0.0, -G0]) @ oracle.data.vcom[0]
        p_ext = wrench[:3] @ cf["r_dot"] + wrench[3:] @ cf["w"]
        dE = (-kinetic(t + 2 * h) + 8 * kinetic(t + h) - 8 * kinetic(t - h) + kinetic(t - 2 * h)) / (12 * h)
        p_act = res.force @ st.q_a_dot
        powers.append(abs(p_act))
        assert p_act + p_ext == pytest.approx(dE - p_gravity, abs=1e-7)
    assert max(powers) > 10.0  # the path really moves the actuators


# --- input errors -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args, kw",
    [
        (([0, 0], [0, 0, 0], [0, 0, 0]), {}),
        (([0, 0, np.nan], [0, 0, 0], [0, 0, 0]), {}),
        (([0, 0, 0.6], [0, 0, 0], ["x", 0, 0]), {}),
        (([0, 0, 0.6], [0, 0, 0], [0, 0, 0]), {"wrench": [1, 2, 3]}),
        (([0, 0, 0.6], [0, 0, 0], [0, 0, 0]), {"gravity": [0, 0, np.inf]}),
    ],
)
def test_bad_input_is_a_clear_value_error(args, kw):
    with pytest.raises(ValueError, match="must"):
        P.inverse_dynamics(*args, **kw)


def test_unreachable_pose_is_reported():
    # theta = 3 rad tips platform point A_3 more than l3 away from B_3 horizontally.
    with pytest.raises(UnreachablePoseError, match=r"limb\(s\) \[3\]"):
        P.inverse_dynamics([0.0, 3.0, 0.6], [0, 0, 0], [0, 0, 0])


def test_benchmark_fast_path_agrees_with_the_oracle():
    """benchmarks/pinocchio_prs3.py times a lean loop; it raises if that loop's forces differ
    from the oracle's validated computation, so a wrong fast path cannot be timed."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "pinocchio_prs3.py"
    spec = importlib.util.spec_from_file_location("bench_pinocchio_prs3", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    t = bench.time_inverse_dynamics(40, seed=1)
    assert t.n == 40 and t.samples_per_s > 0 and t.end_to_end_samples_per_s > 0
    with pytest.raises(ValueError, match="positive"):
        bench.time_inverse_dynamics(0)


def test_singular_constraint_matrix_is_reported(monkeypatch):
    # cond([J_c; S]) is ~10-25 in the workspace; a limit below it takes the singular branch.
    monkeypatch.setattr(P, "COND_LIMIT", 1.0)
    with pytest.raises(SingularConfigurationError, match="singular"):
        P.Prs3Pinocchio().inverse_dynamics([0.0, 0.2, 0.6], [0, 0, 0], [0, 0, 0])


@pytest.mark.parametrize(
    "kw",
    [
        {"platform_mass": 0.0},
        {"rod_mass": -1.0},
        {"platform_com": (0.0, 0.1)},
        {"platform_inertia": (1.0, 1.0, 3.0)},  # violates the triangle inequality
        {"platform_inertia": ((1.0, 0.2, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))},  # not symmetric
    ],
)
def test_unphysical_inertia_is_a_clear_value_error(kw):
    with pytest.raises(ValueError, match="platform|masses"):
        P.Prs3Inertia(**kw)
