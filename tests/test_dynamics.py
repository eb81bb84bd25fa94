"""Inverse dynamics: statics by hand, the meaning of the constraint intensities, the
regressor, inertia defaults/overrides and input checks.

The Lagrange comparison (the main independent check) is in test_dynamics_lagrange.py.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from test_dynamics_lagrange import BACKENDS, DATA, NAMES, random_inertia

from parakin import prs3
from parakin.dynamics.inertia import InertiaError, body_inertia, body_parameters
from parakin.mechanism import get
from parakin.mechanisms import DescriptionError, parse_description
from parakin.runtime import artifacts
from parakin.runtime import evaluators as ev

G = 9.81
ZERO = np.zeros(3)


# --- statics -----------------------------------------------------------------------
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("z", [0.55, 0.645, 0.72])
def test_sprint_z3_at_rest_level_carries_the_weights_equally(backend, z):
    """theta = 0, psi = 0, at rest: by the 120-degree symmetry the three slider forces are
    equal, and since a prismatic joint transmits no force along its own axis s1 = z, the
    vertical balance of all moving bodies gives, by hand,

        3 f = g (m_platform + 3 m_rod + 3 m_carriage)
        f   = 9.81 (60 / 3 + 5 + 15) = 392.4 N

    (each slider carries its carriage, its rod and a third of the platform, whatever the
    rod's inclination and the platform's com height).  The symmetric constraint loads
    vanish: their tangential forces would turn the platform about z."""
    d = prs3.inverse_dynamics([0.0, 0.0, z], ZERO, ZERO, backend=backend)
    np.testing.assert_allclose(d.force, [392.4] * 3, rtol=1e-13)
    assert np.abs(d.constraint).max() < 1e-11  # N m: rounding of ~400 N forces times 0.3 m arms
    np.testing.assert_array_equal(d.power, 0.0)
    # a vertical cutting force of 900 N pushing the tool up into the head (on the axis):
    # each slider carries a third less; overrides change the shares as the formula says
    W = prs3.wrench_at_point([0, 0, 900.0], [0, 0, 0.25], g=[0.0, 0.0, z])
    heavy = {"platform": {"mass": 90.0}, "rod 1": {"mass": 8.0}, "rod 2": {"mass": 8.0}, "rod 3": {"mass": 8.0}}
    d = prs3.inverse_dynamics([0.0, 0.0, z], ZERO, ZERO, wrench=W, inertia=heavy, backend=backend)
    np.testing.assert_allclose(d.force, [G * (90 / 3 + 8 + 15) - 900 / 3] * 3, rtol=1e-13)


@pytest.mark.parametrize("name", NAMES)
def test_at_rest_without_gravity_the_forces_balance_the_wrench_through_J_a_P(name):
    """No motion, no gravity: only the external wrench loads the actuators,
    force = -(J_a^P)^T W_ext with J^+ = J^-1 (N = 6; least squares for the overconstrained Exechon,
    as the generated code's QR) by NumPy from the generated J."""
    mech = get(name)
    g, _, _, W = DATA[name]
    d = mech.inverse_dynamics(g, ZERO, ZERO, wrench=W, gravity=ZERO)
    J = mech.jacobian(g)
    J_pinv = np.linalg.pinv(J)  # = J^-1 for N = 6; the Exechon's J is 8 x 6
    expected = -np.einsum("nkr,nk->nr", J_pinv, W)
    both = np.concatenate([d.force, d.constraint], axis=1)
    tol = 1e-10 * np.abs(expected).max()
    if mech.N == 6:
        np.testing.assert_allclose(both, expected, rtol=1e-10, atol=tol)
    else:  # overconstrained: the forces are unique, the constraint intensities one of many that balance W
        np.testing.assert_allclose(d.force, expected[:, :mech.f], rtol=1e-10, atol=tol)
        np.testing.assert_allclose(np.einsum("nrk,nr->nk", J, both), -W, rtol=0, atol=1e-10 * np.abs(W).max())


@pytest.mark.parametrize("name", NAMES)
def test_at_rest_with_massless_limbs_the_forces_carry_the_platform_weight_through_J_a_P(name):
    """At rest with massless limb links: force = -(J_a^P)^T (W_ext + G_p), with the platform's
    gravity wrench G_p = (m g; (R c) x m g) about O' by hand from its pose."""
    mech = get(name)
    g, _, _, W = DATA[name]
    pi = _massless_limbs(mech)
    m, c, _ = body_inertia(pi[:10])
    grav = np.array([1.0, -2.0, -9.81])
    _, R = mech.pose(g)
    arm = np.einsum("nij,j->ni", R, c)
    G_p = np.concatenate([np.broadcast_to(m * grav, arm.shape), np.cross(arm, m * grav)], axis=1)
    d = mech.inverse_dynamics(g, ZERO, ZERO, inertia=pi, gravity=grav, wrench=W)
    J_pinv = np.linalg.pinv(mech.jacobian(g))  # = J^-1 for N = 6; the Exechon's J is 8 x 6
    expected = -np.einsum("nkr,nk->nr", J_pinv[:, :, :mech.f], W + G_p)
    np.testing.assert_allclose(d.force, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())


def _massless_limbs(mech):
    pi = mech.inertial_parameters()
    pi[10:] = 0.0
    return pi


def _platform_wrench_by_ad(mech, g, gd, gdd, pi, grav):
    """Newton-Euler wrench of the platform about O' from its pose by AD: the force
    m (a_c - g) and the moment d/dt(R I_c R^T w) + (R c) x m (a_c - g) about the point O'."""
    m, c, Ic = body_inertia(pi[:10])
    pose = artifacts.casadi_function(mech.key, "pose")
    gs, gds, gdds = (ca.SX.sym(n, 3) for n in ("g", "gd", "gdd"))
    out = pose(g=gs, geometry=ca.DM(list(mech.default_geometry.as_tuple())))
    r, R = out["r"], ca.reshape(out["R"], 3, 3).T

    def ddt(x):
        return ca.jtimes(x, gs, gds) + ca.jtimes(x, gds, gdds)

    com = r + R @ ca.DM(c)
    a_c = ddt(ca.jtimes(com, gs, gds))
    S = ca.jtimes(ca.reshape(R, 9, 1), gs, gds)
    S = ca.reshape(S, 3, 3) @ R.T
    w = ca.vertcat(S[2, 1], S[0, 2], S[1, 0])
    F = m * (a_c - ca.DM(grav))
    M = ddt(R @ ca.DM(Ic) @ R.T @ w) + ca.cross(R @ ca.DM(c), F)
    f = ca.Function("Wp", [gs, gds, gdds], [ca.vertcat(F, M)]).map(len(g))
    return np.asarray(f(g.T, gd.T, gdd.T).full()).T


@pytest.mark.parametrize("name", NAMES)
def test_constraint_intensities_balance_the_platform(name):
    """The documented meaning of `constraint`: with massless limb links, the limbs' wrenches
    on the platform are J_a^T force + J_c^T constraint, so with the platform's Newton-Euler
    wrench W_p (by AD of its pose, independent of J) J^T (force; constraint) = W_p - W_ext."""
    mech = get(name)
    g, gd, gdd, W = DATA[name]
    pi = _massless_limbs(mech)
    grav = np.array([0.5, -1.0, -9.81])
    d = mech.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=grav, wrench=W)
    J = mech.jacobian(g)
    lhs = np.einsum("nrk,nr->nk", J, np.concatenate([d.force, d.constraint], axis=1))
    rhs = _platform_wrench_by_ad(mech, g, gd, gdd, pi, grav) - W
    # rounding of forces ~1e3 N through J's entries (up to ~1/m): 1e-10 of the largest entry
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-10 * np.abs(rhs).max())


# --- regressor ---------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", BACKENDS)
def test_regressor_reproduces_the_forces(name, backend):
    """force = Y @ pi to 1e-12 relative for random inertial parameters (Y from its own
    evaluator, the forces from inverse_dynamics: two generated programs)."""
    mech = get(name)
    g, gd, gdd, _ = DATA[name]
    rng = np.random.default_rng(21)
    grav = np.array([0.3, 0.2, -9.81])
    Y = mech.dynamics_regressor(g, gd, gdd, gravity=grav, backend=backend)
    assert Y.shape == (len(g), mech.f, 10 * len(mech.body_names))
    for pi in (mech.inertial_parameters(), random_inertia(mech, rng), random_inertia(mech, rng)):
        force = mech.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=grav, backend=backend).force
        err = np.max(np.abs(Y @ pi - force), axis=1) / np.max(np.abs(force), axis=1)
        assert err.max() < 1e-12


def test_regressor_batch_shapes_and_masking():
    g = np.array([[[0.3, 0.5, 0.645], [0.3, 2.4, 0.645]]])  # the second one unreachable
    Y = prs3.dynamics_regressor(g, ZERO, ZERO, errors="mask")
    assert Y.value.shape == (1, 2, 3, 70)
    np.testing.assert_array_equal(Y.valid, [[True, False]])
    assert np.isnan(Y.value[0, 1]).all() and np.isfinite(Y.value[0, 0]).all()
    d = prs3.inverse_dynamics(g, ZERO, ZERO, errors="mask")
    assert d.value.force.shape == (1, 2, 3) and d.value.constraint.shape == (1, 2, 3)
    np.testing.assert_array_equal(d.valid, [[True, False]])


# --- inertia -----------------------------------------------------------------------
def test_sprint_z3_default_inertia_is_the_stated_one():
    """Platform 60 kg, com (0, 0, 0.10), diag(2.5, 2.5, 1.2) about the com; carriage 15 kg at
    P_i; rod 5 kg uniform cylinder r = 0.02 m from P_i to A_i (axes s3, s2, s3 x s2)."""
    mech = prs3.mechanism()
    assert mech.body_names == ("platform", "carriage 1", "rod 1", "carriage 2", "rod 2", "carriage 3", "rod 3")
    for l3 in (0.54, 0.6):
        pi = prs3.inertial_parameters(geometry=prs3.Geometry(l3=l3)).reshape(7, 10)
        # platform about O': I_c + m |c|^2 across (parallel axes, by hand)
        np.testing.assert_allclose(pi[0], [60, 0, 0, 6.0, 2.5 + 60 * 0.01, 0, 0, 2.5 + 60 * 0.01, 0, 1.2],
                                   rtol=1e-15)
        np.testing.assert_array_equal(pi[1], [15] + [0] * 9)
        across = 5 * (3 * 0.02**2 + l3**2) / 12 + 5 * (l3 / 2) ** 2  # about P_i: m l3^2 / 3 + m r^2 / 4
        np.testing.assert_allclose(pi[2], [5, 5 * l3 / 2, 0, 0, 5 * 0.02**2 / 2, 0, 0, across, 0, across],
                                   rtol=1e-14)
        np.testing.assert_allclose(across, 5 * l3**2 / 3 + 5 * 0.02**2 / 4, rtol=1e-14)


def test_body_parameter_round_trip():
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Ic = Q @ np.diag([0.2, 0.3, 0.4]) @ Q.T
    m, c, I2 = body_inertia(body_parameters(7.0, [0.1, -0.2, 0.3], Ic))
    assert m == 7.0
    np.testing.assert_allclose(c, [0.1, -0.2, 0.3], rtol=1e-15)
    np.testing.assert_allclose(I2, Ic, atol=1e-15)


def test_overrides_by_dict_file_and_array_agree(tmp_path):
    mech = prs3.mechanism()
    over = {"platform": {"mass": 72.0, "com": [0.0, 0.01, 0.12], "inertia": {"diag": [2.7, 2.6, 1.3]}},
            "rod 2": {"inertia": [[0.002, 0, 0], [0, 0.13, 0.0005], [0, 0.0005, 0.13]]}}
    f = tmp_path / "inertia.toml"
    f.write_text('[bodies.platform]\nmass = 72.0\ncom = [0.0, 0.01, 0.12]\ninertia = { diag = [2.7, 2.6, 1.3] }\n'
                 '[bodies."rod 2"]\ninertia = [[0.002, 0, 0], [0, 0.13, 0.0005], [0, 0.0005, 0.13]]\n')
    a, b = mech.inertial_parameters(over), mech.inertial_parameters(f)
    np.testing.assert_array_equal(a, b)
    assert a[0] == 72.0 and a[20] == 5.0  # rod 2 keeps its mass
    np.testing.assert_array_equal(mech.inertial_parameters(a), a)
    # values may be expressions of the geometry parameters (evaluated with the geometry)
    f.write_text('[bodies."rod 1"]\nmass = 6\ninertia = { diag = ["6*0.02**2/2", "6*l3**2/12", "6*l3**2/12"] }\n')
    pi = mech.inertial_parameters(f, geometry={"l3": 0.6})
    assert pi[10 * 2 + 7] == pytest.approx(6 * 0.36 / 12 + 6 * 0.09, rel=1e-14)
    g, gd, gdd, _ = DATA["prs3"]
    np.testing.assert_array_equal(prs3.inverse_dynamics(g, gd, gdd, inertia=over).force,
                                  prs3.inverse_dynamics(g, gd, gdd, inertia=a).force)


# --- bad input ---------------------------------------------------------------------
BAD_INERTIA = [
    ({"platform": {"mass": -1.0}}, r"body 'platform': mass must be a finite number >= 0"),
    ({"rod 1": {"mass": float("nan")}}, r"body 'rod 1': values must be finite"),
    ({"rod 1": {"inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}}, r"body 'rod 1': the inertia tensor is not symmetric"),
    ({"rod 1": {"inertia": {"diag": [0.1, 0.1, 0.3]}}}, r"body 'rod 1': .*violate the triangle inequality"),
    ({"rod 1": {"inertia": {"diag": [-0.1, 0.1, 0.1]}}}, r"body 'rod 1': .*not positive semi-definite"),
    ({"carriage 1": {"mass": 0.0, "inertia": {"diag": [1, 1, 1]}}}, r"mass 0 must have zero inertia"),
    ({"rod 9": {"mass": 1.0}}, r"unknown body name\(s\) 'rod 9'"),
    ({"rod 1": {"density": 1.0}}, r"expected a table with keys mass, com, inertia"),
    ({"rod 1": {"com": [0, 0]}}, r"com.*3 expressions"),
    ({"rod 1": {"mass": "s3x"}}, r"geometry parameters only"),
    ({"rod 1": {"mass": "__import__('os')"}}, r"unknown function"),
    ({"rod 1": {"mass": True}}, r"body 'rod 1': expected a number"),
    (np.zeros(69), r"shape \(70,\)"),
    (np.r_[np.ones(10) * [1, 0, 0, 0, 1, 0, 0, 1, 0, 3], np.zeros(60)], r"body 'platform': .*triangle"),
]


@pytest.mark.parametrize("inertia,match", BAD_INERTIA)
def test_bad_inertia_is_refused_naming_the_body(inertia, match):
    with pytest.raises(InertiaError, match=match):
        prs3.inverse_dynamics([0.3, 0.5, 0.645], ZERO, ZERO, inertia=inertia)


@pytest.mark.parametrize("text,match", [
    ("[bodies.platform\nmass = 1", "not valid TOML"),
    ("mass = 3\n", r"expected only \[bodies.<name>\] tables"),
    # a non-finite constant is refused by the expression language's bound on constants (issue 11)
    ('[bodies.platform]\nmass = "1e999999"\n', r"body 'platform'.mass: constant inf in '1e999999' exceeds the limit"),
    ('[bodies.platform]\nmass = "r"\n', "geometry parameters only"),
])
def test_bad_inertia_files(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InertiaError, match=match):
        prs3.inertial_parameters(f)


def test_huge_or_missing_inertia_file(tmp_path):
    f = tmp_path / "huge.toml"
    f.write_text("# " + "x" * 1_100_000)
    with pytest.raises(InertiaError, match=r"huge\.toml: the inertia file is .*, more than the 977 KiB accepted"):
        prs3.inertial_parameters(f)
    with pytest.raises(InertiaError, match="cannot read"):
        prs3.inertial_parameters(tmp_path / "missing.toml")


@pytest.mark.parametrize("kw,match", [
    ({"gravity": [0, -9.81]}, r"gravity must have shape \(3,\)"),
    ({"gravity": [0, 0, np.nan]}, r"gravity contains 1 NaN"),
    ({"gravity": "down"}, r"gravity must hold real numbers"),
    ({"wrench": np.zeros(5)}, r"wrench must have shape \(\.\.\., 6\)"),
    ({"wrench": np.zeros((4, 6))}, r"batch shapes do not broadcast"),
    ({"backend": "fortran"}, "backend must be one of"),
])
def test_bad_gravity_wrench_and_options(kw, match):
    g = np.array([[0.3, 0.5, 0.645]] * 3)
    with pytest.raises(ValueError, match=match):
        prs3.inverse_dynamics(g, ZERO, ZERO, **kw)


def test_bad_wrench_at_point():
    with pytest.raises(ValueError, match="needs the pose g"):
        prs3.wrench_at_point([1, 0, 0], [0, 0, 0.2])
    with pytest.raises(ValueError, match="axes must be 'platform' or 'base'"):
        prs3.wrench_at_point([1, 0, 0], [0, 0, 0.2], axes="tool")
    with pytest.raises(ValueError, match=r"point must have shape \(\.\.\., 3\)"):
        prs3.wrench_at_point([1, 0, 0], [0, 0.2], axes="base")


def test_singular_and_unreachable_poses_raise_as_elsewhere():
    from parakin import UnreachablePoseError

    with pytest.raises(UnreachablePoseError):
        prs3.inverse_dynamics([0.3, 2.4, 0.645], ZERO, ZERO)


# --- descriptions ------------------------------------------------------------------
def _prs3_data():
    import tomllib

    from parakin.mechanisms import load

    return tomllib.loads(load("prs3").text)


@pytest.mark.parametrize("edit,match", [
    (lambda d: d["limbs"][0]["bodies"][1].update(after=4), r"joint number 4 is not in 1..3"),
    (lambda d: d["limbs"][0]["bodies"][1].update(after="S9"), r"'S9' is not exactly one of the limb's joint"),
    (lambda d: d["limbs"][0]["bodies"][1].pop("axes"), r"rotates with R: give its axes"),
    (lambda d: d["limbs"][0]["bodies"][1].update(name="carriage {i}"), r"body names must be unique"),
    (lambda d: d.pop("platform"), r"limb bodies are declared but not the \[platform\] body"),
    (lambda d: d["platform"].update(mass="z"), r"geometry parameters only"),
    (lambda d: d["platform"].update(inertia={"diag": [1, 2]}), r"inertia: expected \{ diag"),
    (lambda d: d.update(gravity=[0, 0]), r"gravity must be a list of 3 numbers"),
    (lambda d: d["limbs"][0]["bodies"][1].update(colour="red"), r"unknown key\(s\) colour"),
])
def test_bad_bodies_in_descriptions(edit, match):
    data = _prs3_data()
    edit(data)
    with pytest.raises(DescriptionError, match=match):
        parse_description(data, "edited.toml")


def test_body_axes_that_are_not_a_rotation_are_refused_by_derive():
    pytest.importorskip("sympy")
    import sympy as sp
    from parakin.derive.dynamics import check_body_frames
    from parakin.derive.mechanism import solve_constraints

    data = _prs3_data()
    data["limbs"][0]["bodies"][1]["axes"] = ["s3", "s2", "cross(s2, s3)"]  # left-handed
    spec = parse_description(data, "edited.toml")
    symbols = {n: sp.Symbol(n, real=True) for n in spec.coordinate_names}
    symbols.update({p: sp.Symbol(p, positive=True) for p in spec.parameter_names})
    with pytest.raises(DescriptionError, match="rod 1: the axes are not orthonormal and right-handed"):
        check_body_frames(spec, solve_constraints(spec, symbols))


def test_a_mechanism_without_bodies_has_no_dynamics(tmp_path):
    import tomllib

    from parakin.mechanisms import load

    data = tomllib.loads(load("prs3").text)
    spec_text = load("prs3").text
    # strip the dynamics tables: parse must still work, and the API must say why it cannot
    data.pop("platform")
    for lb in data["limbs"]:
        lb.pop("bodies")
    spec = parse_description(data, "nobodies.toml", spec_text)
    assert spec.bodies == ()
    from parakin.dynamics.evaluator_inputs import _require_bodies

    class Fake:
        name, key = "nobodies", "prs3"

    Fake.spec = spec
    with pytest.raises(ValueError, match="declares no bodies"):
        _require_bodies(Fake, "inverse_dynamics")


def test_readme_dynamics_figures_are_current():
    """The Sprint Z3 force figures and op counts quoted in docs/dynamics.md are what the code computes
    (RMS: time average of f^2 over the cycle [0, t3], trapezoidal, on the 1 ms grid)."""
    import re
    from pathlib import Path

    from parakin.analysis.trajectory import SPRINT_Z3_MOTION

    readme = " ".join((Path(__file__).resolve().parents[1] / "docs" / "dynamics.md").read_text().split())
    m = re.search(r"slider forces peak at ([\d.]+) N \(RMS over the cycle ([\d.]+), ([\d.]+), ([\d.]+) N; peak "
                  r"power ([\d.]+) W\); the inertial part alone peaks at ([\d.]+) N", readme)
    tr = SPRINT_Z3_MOTION.sample()
    d = prs3.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot)
    rms = np.sqrt(np.trapezoid(d.force**2, tr.t, axis=0) / tr.t[-1])
    inertial = prs3.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot, gravity=ZERO).force
    quoted = [float(x) for x in m.groups()]
    computed = [np.abs(d.force).max(), *rms, np.abs(d.power).max(), np.abs(inertial).max()]
    np.testing.assert_allclose(quoted, computed, atol=0.05)  # printed to 0.1
    ops = {n: get(n).key for n in NAMES}
    counts = re.search(r"Operations after CSE: (\d+) for the 3-PRS \(([\d.]+)x `inverse_acceleration`, which needs no "
                       r"QR of J\), (\d+) for the 3-RPS, (\d+) for the Tricept, (\d+) for the Delta and (\d+) for the "
                       r"Exechon-type head", readme)
    oc = {n: ev.manifest(k)["op_counts"] for n, k in ops.items()}
    assert [int(counts.group(k)) for k in (1, 3, 4, 5, 6)] == [oc[n]["inverse_dynamics"] for n in
                                                               ("prs3", "rps3", "tricept", "delta", "exechon")]
    assert float(counts.group(2)) == pytest.approx(oc["prs3"]["inverse_dynamics"] / oc["prs3"]["inverse_acceleration"],
                                                   abs=0.05)


@pytest.mark.parametrize("name", NAMES)
def test_generated_dynamics_signatures(name):
    """The ports README.md documents, in order, with the sizes of the description."""
    mech = get(name)
    nb, f, N = len(mech.body_names), mech.f, mech.N
    sig = ev.manifest(mech.key)["signatures"]
    assert [(n, tuple(s)) for n, s in sig["inverse_dynamics"]["inputs"]] == [
        ("g", (3,)), ("g_dot", (3,)), ("g_ddot", (3,)), ("wrench_force", (3,)), ("wrench_moment", (3,)),
        ("inertia", (10 * nb,)), ("gravity", (3,)), ("geometry", (len(mech.parameters),))]
    assert [(n, tuple(s)) for n, s in sig["inverse_dynamics"]["outputs"]][:3] == [
        ("force", (f,)), ("constraint", (N - f,)), ("power", (f,))]
    assert [n for n, _ in sig["dynamics_regressor"]["inputs"]] == ["g", "g_dot", "g_ddot", "gravity", "geometry"]
    assert tuple(sig["dynamics_regressor"]["outputs"][0][1]) == (f, 10 * nb)
    F = artifacts.casadi_function(mech.key, "inverse_dynamics")
    assert F.name_in() == [n for n, _ in sig["inverse_dynamics"]["inputs"]]
