"""The equations of motion (mass_matrix, bias_force, forward_dynamics) against independent checks.

* ``M q_a_ddot + h`` against the generated ``inverse_dynamics`` at random states,
  accelerations and wrenches (1e-12 relative: both sides are the same exact formulas
  recombined; rounding amplified by cond(J_q) <~ 1e3 on the samples, measured ~1e-15).
* M against Lagrange's kinetic energy by CasADi AD (tests/_lagrange.py, no screws, no
  Newton-Euler): ``T(u + v) - T(u) - T(v) = qd(u)^T M qd(v)`` (polarization of the exact
  quadratic form), and the pose-coordinate bias against Lagrange's generalized force at
  g_ddot = 0 (1e-9 relative, the tolerance of test_dynamics_lagrange for the same reason).
* SPD at regular poses; the velocity terms are Christoffel's ``C q_dot`` of M by central
  differences, hence ``dM/dt - 2C`` is skew-symmetric along the Sprint Z3 trajectory.
* forward_dynamics inverts inverse_dynamics (round trip 1e-10).
* The generated ``mass_matrix`` and ``equations_of_motion`` (derive/motion_equations.py:
  virtual work of the bodies' momenta through J^+) against the affine maps of
  ``inverse_dynamics`` and ``inverse_acceleration`` (tests/_affine_eom.py: differences of
  n_g + 1 evaluations and a solve with J_q), 1e-12; and at theta = 0 of the 3-PRS (its
  home), where J_q is singular and that assembly fails, against inverse_dynamics and
  Lagrange's kinetic energy.
"""

from __future__ import annotations

import _affine_eom
import _lagrange
import numpy as np
import pytest
from test_dynamics_lagrange import DATA, NAMES, random_inertia

from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.mechanism import get


def rel(x, ref):
    return np.max(np.abs(x - ref)) / np.max(np.abs(ref))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_mass_matrix_and_bias_reproduce_inverse_dynamics(name, backend):
    mech = get(name)
    g, gd, gdd, W = DATA[name]
    pi = random_inertia(mech, np.random.default_rng(3))
    grav = np.array([0.3, -0.2, -9.81])
    F = mech.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=grav, wrench=W, backend=backend).force
    qdd = mech.inverse_acceleration(g, gd, gdd, backend=backend)
    M = mech.mass_matrix(g, inertia=pi, backend=backend)
    h = mech.bias_force(g, gd, inertia=pi, gravity=grav, wrench=W, backend=backend)
    assert M.shape == (len(g), 3, 3) and h.shape == (len(g), 3)
    assert rel(np.einsum("nij,nj->ni", M, qdd) + h, F) < 1e-12
    # pose coordinates: J_q^T force = M_g g_ddot + h_g (J_q from its own evaluator)
    J = mech.actuator_jacobian(g, backend=backend)
    Mg = mech.mass_matrix(g, inertia=pi, coordinates="pose", backend=backend)
    hg = mech.bias_force(g, gd, inertia=pi, gravity=grav, wrench=W, coordinates="pose", backend=backend)
    assert rel(np.einsum("nij,nj->ni", Mg, gdd) + hg, np.einsum("nji,nj->ni", J, F)) < 1e-12
    # symmetric to rounding, positive definite
    for A in (M, Mg):
        assert np.max(np.abs(A - np.swapaxes(A, 1, 2))) < 1e-13 * np.max(np.abs(A))
        assert (np.linalg.eigvalsh((A + np.swapaxes(A, 1, 2)) / 2) > 0).all()


@pytest.mark.parametrize("name", NAMES)
def test_mass_matrix_is_the_lagrange_kinetic_energy(name):
    mech = get(name)
    g, gd, _, _ = DATA[name]
    g, gd = g[:12], gd[:12]
    pi = random_inertia(mech, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    u, v = gd, rng.uniform(-1, 1, gd.shape) * np.abs(gd).max(axis=0)
    z3, z6 = np.zeros_like(g), np.zeros(6)

    def lag(vel, gdd=z3):
        return _lagrange.evaluate(name, g, vel, gdd, pi, np.zeros(3), z6)

    T = lambda vel: lag(vel)["T"][:, 0]  # noqa: E731
    cross = T(u + v) - T(u) - T(v)  # = qd(u)^T M_a qd(v) = u^T M_g v
    qu, qv = lag(u)["q_dot"], lag(v)["q_dot"]
    M = mech.mass_matrix(g, inertia=pi)
    Mg = mech.mass_matrix(g, inertia=pi, coordinates="pose")
    scale = np.abs(T(u)) + np.abs(T(v))  # (the cancellation in `cross` is relative to these)
    assert np.max(np.abs(np.einsum("ni,nij,nj->n", qu, M, qv) - cross) / scale) < 1e-9
    assert np.max(np.abs(np.einsum("ni,nij,nj->n", u, Mg, v) - cross) / scale) < 1e-9
    # the pose-coordinate bias: Lagrange's generalized force at g_ddot = 0, J_q^T force
    grav = np.array([0.0, 0.0, -9.81])
    ref = _lagrange.evaluate(name, g, gd, z3, pi, grav, z6)["force"]
    Jq = np.stack([lag(np.broadcast_to(e, g.shape))["q_dot"] for e in np.eye(3)], axis=-1)  # AD's dq/dg
    hg = mech.bias_force(g, gd, inertia=pi, gravity=grav, coordinates="pose")
    assert rel(hg, np.einsum("nji,nj->ni", Jq, ref)) < 1e-9


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_generated_equations_of_motion_equal_the_affine_map_assembly(name, backend):
    """Both are exact formulas evaluated in different orders: the oracle takes differences of
    affine evaluations (rounding ~eps |force| / |M column|) and solves with J_q (cond <~ 1e3
    on the samples), the generated M projects through J^+; measured <= 1.3e-13 relative
    (rps3), h <= 4e-15, so 1e-12 leaves a margin of 8 and fails on any wrong term."""
    mech = get(name)
    g, gd, _, W = DATA[name]
    g, gd, W = g[:20], gd[:20], W[:20]
    pi = random_inertia(mech, np.random.default_rng(6))
    grav = np.array([0.3, -0.2, -9.81])
    M_ref, h_ref = _affine_eom.actuator_form(mech, g, gd, inertia=pi, gravity=grav, wrench=W, backend=backend)
    M, h, M_g, h_g = mech.bind("equations_of_motion", len(g), inertia=pi, gravity=grav, backend=backend)(
        g, gd, W[:, :3].copy(), W[:, 3:].copy())
    assert rel(M, M_ref) < 1e-12 and rel(h, h_ref) < 1e-12
    assert rel(mech.mass_matrix(g, inertia=pi, backend=backend), M_ref) < 1e-12
    assert rel(mech.bias_force(g, gd, inertia=pi, gravity=grav, wrench=W, backend=backend), h_ref) < 1e-12
    # the pose form: M_g = J_q^T M J_q, h_g = J_q^T (h + M b), b = J_q_dot g_dot
    J = mech.actuator_jacobian(g, backend=backend)
    b = mech.inverse_acceleration(g, gd, np.zeros_like(g), backend=backend)
    Jt = np.swapaxes(J, 1, 2)
    assert rel(M_g, Jt @ M_ref @ J) < 1e-12
    assert rel(h_g, np.einsum("nij,nj->ni", Jt, h_ref + np.einsum("nij,nj->ni", M_ref, b))) < 1e-12
    assert (M == np.swapaxes(M, 1, 2)).all() and (M_g == np.swapaxes(M_g, 1, 2)).all()  # (mirrored entries)
    Mb = mech.bind("mass_matrix", inertia=pi, backend=backend)(g[0])
    assert rel(Mb[0], M_ref[0]) < 1e-12 and rel(Mb[1], (Jt @ M_ref @ J)[0]) < 1e-12


def test_equations_of_motion_at_theta_zero_where_the_pose_coordinates_are_singular():
    """The 3-PRS at theta = 0 (its home): J_q = dq/dg is singular (psi moves nothing), J is not,
    so M and h exist.  force = M q_a_ddot + h against inverse_dynamics (1e-12, as above) and the
    polarization of Lagrange's kinetic energy (1e-9, as above) check them there."""
    mech = get("prs3")
    psi = np.linspace(-2.0, 2.5, 6)
    g = np.column_stack([psi, np.zeros(6), np.full(6, 0.645)])
    rng = np.random.default_rng(8)
    gd, gdd = rng.uniform(-1, 1, (6, 3)) * [1.0, 0.5, 0.2], rng.uniform(-5, 5, (6, 3))
    pi = random_inertia(mech, np.random.default_rng(9))
    grav = np.array([0.0, 0.0, -9.81])
    assert (np.abs(np.linalg.det(mech.actuator_jacobian(g, limits=False))) < 1e-14).all()
    M = mech.mass_matrix(g, inertia=pi, limits=False)
    h = mech.bias_force(g, gd, inertia=pi, gravity=grav, limits=False)
    F = mech.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=grav, limits=False).force
    qdd = mech.inverse_acceleration(g, gd, gdd, limits=False)
    assert rel(np.einsum("nij,nj->ni", M, qdd) + h, F) < 1e-12
    assert (np.linalg.eigvalsh(M) > 0).all()
    u, v = gd, rng.uniform(-1, 1, (6, 3))
    z6 = np.zeros(6)

    def lag(vel):
        return _lagrange.evaluate("prs3", g, vel, np.zeros_like(g), pi, np.zeros(3), z6)

    T = lambda vel: lag(vel)["T"][:, 0]  # noqa: E731
    cross = T(u + v) - T(u) - T(v)
    scale = np.abs(T(u)) + np.abs(T(v))
    assert np.max(np.abs(np.einsum("ni,nij,nj->n", lag(u)["q_dot"], M, lag(v)["q_dot"]) - cross) / scale) < 1e-9


def _sprint_states(n):
    t = np.linspace(0.05, SPRINT_Z3_MOTION.t3 - 0.05, n)
    tr = SPRINT_Z3_MOTION.sample(t)
    return tr.g, tr.g_dot


def test_velocity_terms_are_christoffel_and_dM_minus_2C_is_skew():
    """C_ij = sum_k Gamma_ijk q_dot_k with Gamma from central differences of M(q) (through the
    pose chart: dM/dq = dM/dg J_q^-1); step 1e-5 gives truncation ~1e-10 and rounding
    ~eps |M| / 1e-5 ~ 1e-11 relative, so 1e-7 relative is a safe margin."""
    mech = get("prs3")
    g, gd = _sprint_states(8)
    zero = np.zeros(3)
    J = mech.actuator_jacobian(g)
    qd = np.einsum("nij,nj->ni", J, gd)
    step = 1e-5
    dM_dg = np.stack([(mech.mass_matrix(g + step * e) - mech.mass_matrix(g - step * e)) / (2 * step)
                      for e in np.eye(3)], axis=-1)  # (n, i, j, k_g)
    dM_dq = np.einsum("nijk,nkl->nijl", dM_dg, np.linalg.inv(J))
    Gamma = (dM_dq + np.swapaxes(dM_dq, 2, 3) - np.transpose(dM_dq, (0, 3, 2, 1))) / 2  # Gamma[n,i,j,k]
    C = np.einsum("nijk,nk->nij", Gamma, qd)
    h_vel = mech.bias_force(g, gd, gravity=zero)
    assert rel(np.einsum("nij,nj->ni", C, qd), h_vel) < 1e-7
    M_dot = np.einsum("nijk,nk->nij", dM_dg, gd)
    N = M_dot - 2 * C
    assert np.max(np.abs(N + np.swapaxes(N, 1, 2))) < 1e-7 * np.max(np.abs(M_dot))
    assert abs(np.einsum("ni,nij,nj->n", qd, M_dot, qd) - 2 * np.einsum("ni,ni->n", qd, h_vel)).max() < \
        1e-7 * np.abs(np.einsum("ni,ni->n", qd, h_vel)).max()


@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_forward_dynamics_round_trip(backend):
    mech = get("prs3")
    g, gd = _sprint_states(6)
    rng = np.random.default_rng(1)
    F = rng.uniform(-500, 500, (6, 3))
    W = rng.normal(size=(6, 6)) * 50
    q = mech.inverse_kinematics(g)
    qd = mech.inverse_velocity(g, gd)
    fd = mech.forward_dynamics(q, qd, F, g0=g + 1e-3, wrench=W, backend=backend)
    # Newton stops at |q(g) - q| <= 1e-12, so g is off by up to ~|J_q^-1| 1e-12 (~3e-12 measured)
    assert np.abs(fd.g - g).max() < 1e-10 and np.abs(fd.g_dot - gd).max() < 1e-10
    back = mech.inverse_dynamics(fd.g, fd.g_dot, fd.g_ddot, wrench=W, backend=backend).force
    assert rel(back, F) < 1e-10
    assert rel(mech.inverse_acceleration(fd.g, fd.g_dot, fd.g_ddot, backend=backend), fd.q_a_ddot) < 1e-10


def test_forward_dynamics_is_continuous_with_g0():
    """psi past pi: the pose stays in the chart of its start, not in (-pi, pi]."""
    mech = get("prs3")
    g = np.array([3.5, 0.6, 0.64])
    q = mech.inverse_kinematics(g)
    fd = mech.forward_dynamics(q, np.zeros(3), np.zeros(3), g0=g + 0.01)
    assert abs(fd.g[0] - 3.5) < 1e-12
    assert abs(mech.forward_kinematics(q, g0=g)[0] - (3.5 - 2 * np.pi)) < 1e-12  # (the canonical chart)


def test_bad_arguments_are_one_line_errors():
    mech = get("prs3")
    with pytest.raises(ValueError, match="coordinates must be 'actuator' or 'pose'"):
        mech.mass_matrix([0.1, 0.5, 0.6], coordinates="joint")
    with pytest.raises(ValueError, match="force must have shape"):
        mech.forward_dynamics(np.zeros(3), np.zeros(3), np.zeros(2))
    m = mech.mass_matrix(np.array([[0.1, 0.5, 0.6], [0.1, 0.5, 5.0]]), errors="mask")
    assert m.valid.tolist() == [True, False] and np.isnan(m.value[1]).all()


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_bound_forward_dynamics_is_the_method_and_continues_its_chart(backend):
    mech = get("prs3")
    g, gd = _sprint_states(5)
    F = np.random.default_rng(2).uniform(-500, 500, (5, 3))
    q, qd = mech.inverse_kinematics(g), mech.inverse_velocity(g, gd)
    ref = mech.forward_dynamics(q, qd, F, g0=g)
    fd = mech.bind("forward_dynamics", g0=g[0], backend=backend)
    assert fd.inputs == ("q", "q_a_dot", "force")
    for k in range(5):  # (the psi of the samples runs past pi: the bound pose follows it)
        out = fd(q[k], qd[k], F[k])
        # Newton from another warm start stops elsewhere within its 1e-12 residual: g differs
        # by ~1e-11, the accelerations by that times their slope in g (~3e-12 relative measured)
        for a, b in zip(out, ref, strict=True):
            assert np.abs(a - b[k]).max() <= 1e-9 * max(1.0, np.abs(b[k]).max())
    assert g[-1, 0] > np.pi and abs(fd.g[0] - g[-1, 0]) < 1e-10
    # a list is not a float64 array: the extension's call refuses it, the ctypes call takes it
    again = mech.bind("forward_dynamics", g0=g[0], backend=backend)
    for a, b in zip(again(list(q[0]), qd[0], F[0]), ref, strict=True):
        assert np.abs(a - b[0]).max() <= 1e-9 * max(1.0, np.abs(b[0]).max())
    with pytest.raises(ValueError, match="one state"):
        mech.bind("forward_dynamics", 4)
    # where the C call stops, the bound kernels raise the ordinary error (here the stroke limit)
    with pytest.raises(ValueError, match="joint limit crossed"):
        fd(np.array([5.0, 5.0, 5.0]), qd[0], F[0])


def test_warm_started_bound_forward_kinematics_keeps_the_start_chart():
    """A set point running psi 0 -> 2 pi: chart='start' follows it (no 2 pi jump), the default
    stays canonical; a start in the flipped chart (psi - pi, -theta) gets that chart back."""
    mech = get("prs3")
    psi = np.linspace(0.0, 2 * np.pi, 25)
    g = np.column_stack([psi, np.full(25, np.radians(40)), np.full(25, 0.645)])
    q = mech.inverse_kinematics(g)
    fk, canonical = mech.bind("forward_kinematics", chart="start"), mech.bind("forward_kinematics")
    last = g[0].copy()
    for k in range(25):
        last = fk(q[k], last).copy()
        assert np.abs(last - g[k]).max() < 1e-10
    assert abs(canonical(q[-1], g[-2])[0]) < 1e-10  # (2 pi reported as 0)
    flipped = np.array([g[3, 0] - np.pi, -g[3, 1], g[3, 2]])
    assert np.abs(fk(q[3], flipped + 1e-3) - flipped).max() < 1e-10
    batch = mech.bind("forward_kinematics", 25, chart="start")
    assert np.abs(batch(q, g + 1e-3) - g).max() < 1e-10
    with pytest.raises(ValueError, match="chart must be 'canonical' or 'start'"):
        mech.bind("forward_kinematics", chart="nearest")
