"""Elastostatic stiffness, deflection and natural frequencies against independent oracles.

* Closed forms of the 3-PRS at theta = 0, derived here: the vertical force shared by the
  three rods and drives, and the torsion about z held by the rods' bending.
* Energy: dx^T K dx / 2 against the beams' strain energies integrated along each beam
  (Gauss-Legendre, exact for the quadratic moment distributions) plus the drives'.
* A frame finite-element model of every built-in (tests/_fe_frame.py, PyNite).
* Frequencies against a general (non-symmetric) eigensolver on M^-1 K, M from the kinetic energy.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import parakin
from parakin.formulas.backend import NUMPY
from parakin.mechanisms.model import MechanismModel
from parakin.stiffness.compliance import ComplianceError, LimbValues
from parakin.stiffness.model import limb_elastics

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")


def _poses(mech, n: int, seed: int) -> np.ndarray:
    """n reachable poses inside the joint limits, uniform in the declared workspace box."""
    rng = np.random.default_rng(seed)
    box = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    g = lo + (hi - lo) * rng.random((20 * n, len(lo)))
    ok = np.asarray(mech.inverse_kinematics(g, errors="mask").valid)
    assert ok.sum() >= n
    return g[ok][:n]


def _cos_phi(a, b, l3):
    return math.sqrt(1 - ((b - a) / l3) ** 2)  # theta = 0: A_i - B_i = (a - b) e_r + h z, |A_i - B_i| = l3


def test_prs3_vertical_force_is_shared_by_the_rods_and_drives():
    """dz = F/3 (1/k_a + l3 / (E A cos^2 phi)) at theta = 0 (each limb carries F/3 vertically: the drive
    F/3 along the rail, the rod F/(3 cos phi) along itself, whose shortening shows as /cos phi in z)."""
    m = parakin.get("prs3")
    a, b, l3 = 0.250, 0.3125, 0.540
    E, r, k_a, F = 210e9, 0.02, 1.0e8, -1000.0
    dz = F / 3 * (1 / k_a + l3 / (E * math.pi * r**2 * _cos_phi(a, b, l3) ** 2))
    dx = m.deflection([[0.4, 0.0, 0.62], [-1.0, 0.0, 0.55]], [0, 0, F, 0, 0, 0])
    # 1e-9: rounding of K's assembly and solve (K's condition number about 3e3)
    np.testing.assert_allclose(dx[:, 2], dz, rtol=1e-9)
    np.testing.assert_allclose(dx[:, [0, 1, 3, 4, 5]], 0.0, atol=1e-9 * abs(dz))


def test_prs3_torsion_about_z_is_held_by_the_rods_bending():
    """K_zz(rot) = 3 a^2 * 3 E I / l3^3: a torque about z loads each rod at A_i across it, along s2_i
    (the constraint force, tangent at radius a), a cantilever from the revolute at P_i."""
    m = parakin.get("prs3")
    a, l3, E, r = 0.250, 0.540, 210e9, 0.02
    k_rot = 3 * a**2 * 3 * E * (math.pi * r**4 / 4) / l3**3
    M = 100.0
    dx = m.deflection([0.2, 0.0, 0.66], [0, 0, 0, 0, 0, M])
    np.testing.assert_allclose(dx[5], M / k_rot, rtol=1e-9)  # rounding, as above


def _beam_energy(beam, X, Y, w, O):
    """Strain energy of a beam X -> Y carrying the wrench w (f; m about O') by Gauss-Legendre quadrature
    of N^2/(2EA) + T^2/(2GJ) + |M_perp|^2/(2EI) over its length (the moment is linear in s: 3 points
    integrate its square exactly); round sections only (Iy = Iz)."""
    assert beam.Iy == beam.Iz
    L = np.linalg.norm(Y - X)
    ex = (Y - X) / L
    f, m = w[:3], w[3:]
    s, wt = np.polynomial.legendre.leggauss(3)
    e = 0.0
    for si, wi in zip(s, wt, strict=True):
        p = X + (si + 1) / 2 * L * ex
        mp = m - np.cross(p - O, f)
        T = mp @ ex
        e += wi * L / 2 * (T**2 / (2 * beam.G * beam.J) + (mp @ mp - T**2) / (2 * beam.E * beam.Iy))
    return e + (f @ ex) ** 2 * L / (2 * beam.E * beam.A)


def _drive_energy(lm, lv, w, O):
    """The drive's energy (generalized force)^2 / (2 k): the force along a slider's axis, or the moment
    about a revolute actuator's axis through its point, of the limb's wrench."""
    j = next(j for j in lm.spec.joints if j.actuated)
    axis = np.asarray(NUMPY.join(j.axes[0].evaluate(lm.env, NUMPY)), dtype=float).reshape(3)
    axis /= np.linalg.norm(axis)
    f, m = w[:3], w[3:]
    if j.type == "P":
        q = f @ axis
    else:
        p = np.asarray(NUMPY.join(j.point.evaluate(lm.env, NUMPY)), dtype=float).reshape(3)
        q = (m - np.cross(p - O, f)) @ axis
    return q**2 * lv.actuator_compliance / 2


@pytest.mark.parametrize("name", BUILTINS)
def test_elastic_energy_equals_the_beams_and_drives_strain_energy(name):
    m = parakin.get(name)
    g = _poses(m, 2, seed=24)
    geo = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    values = dict(geo, **{c: g[:, k] for k, c in enumerate(m.coordinates)})
    if m.spec.pose.constrained:
        cc = m.constrained_coordinates(g)
        values.update({c: cc[:, k] for k, c in enumerate(m.spec.pose.constrained)})
    limbs = m.compliance_values()
    elastics = limb_elastics(m.spec, values, len(g), limbs, "test")
    K = m.stiffness(g)
    rng = np.random.default_rng(1)
    for k in range(len(g)):
        one = {n: (v[k:k + 1] if isinstance(v, np.ndarray) else v) for n, v in values.items()}
        model = MechanismModel(m.spec, NUMPY, one)
        O = np.asarray(NUMPY.join(model.r), dtype=float).reshape(3)
        dx = rng.normal(size=6) * np.array([1e-5] * 3 + [1e-4] * 3)
        energy = 0.0
        for el, lm, lv in zip(elastics, model.limbs, limbs, strict=True):
            w = el.K[k] @ dx  # the wrench the limb exerts, as the model says; its parts' energies independently
            for beam in lv.beams:
                X, Y = (np.asarray(NUMPY.join(e.evaluate(lm.env, NUMPY)), dtype=float).reshape(3)
                        for e in (beam.spec.start, beam.spec.end))
                energy += _beam_energy(beam, X, Y, w, O)
            if lv.actuator_compliance:
                energy += _drive_energy(lm, lv, w, O)
        # 1e-10: rounding of the (W^T C W)^-1 solves (condition numbers below 1e5)
        np.testing.assert_allclose(dx @ K[k] @ dx / 2, energy, rtol=1e-10)


FE_POSES = {"prs3": 2, "rps3": 1, "tricept": 1, "delta": 1, "exechon": 1}


@pytest.mark.parametrize("name", BUILTINS)
def test_stiffness_agrees_with_a_frame_finite_element_model(name):
    """Per 3x3 block, 1e-5 relative to the block's norm.  The FE model's rigid parts (stubs, platform)
    have stiffness RIGID x the largest real one; K(RIGID) - K(inf) is first order in 1/RIGID, so
    Richardson's (10 K(10 r) - K(r)) / 9 at r = 100 removes it (measured: the raw FE at r = 1e3 is
    1e-6..6e-4 off, the extrapolated values agree to <= 3e-6 (Tricept at home; 2e-7 for the Sprint
    Z3); a larger r loses digits to the global matrix's stiffness contrast, 3e-5 at r = 1e4 for the
    Delta)."""
    pytest.importorskip("Pynite")
    from _fe_frame import fe_stiffness

    m = parakin.get(name)
    for g in np.vstack([[m.home_pose], _poses(m, FE_POSES[name] - 1, seed=5)]) if FE_POSES[name] > 1 else \
            _poses(m, 1, seed=7):
        K = m.stiffness(g)
        Kf = (10 * fe_stiffness(m, g, rigid=1e3) - fe_stiffness(m, g, rigid=1e2)) / 9
        for i in (0, 3):
            for j in (0, 3):
                err = np.linalg.norm(Kf[i:i + 3, j:j + 3] - K[i:i + 3, j:j + 3]) / np.linalg.norm(K[i:i + 3, j:j + 3])
                assert err < 1e-5, (name, g, i, j, err)


def _mass_matrix_from_kinetic_energy(mass, com, inertia, R):
    """M by polarization of T = m |v + w x c|^2 / 2 + w^T I w / 2 (c = R com, I = R I_c R^T)."""
    c = R @ com
    Ib = R @ inertia @ R.T

    def T(x):
        v, w = x[:3], x[3:]
        u = v + np.cross(w, c)
        return mass * u @ u / 2 + w @ Ib @ w / 2

    e = np.eye(6)
    return np.array([[T(e[i] + e[j]) - T(e[i]) - T(e[j]) for j in range(6)] for i in range(6)])


@pytest.mark.parametrize("name", BUILTINS)
def test_natural_frequencies_agree_with_a_general_eigensolver(name):
    m = parakin.get(name)
    g = _poses(m, 3, seed=11)
    f, modes = m.natural_frequencies(g, modes=True)
    K = m.stiffness(g)
    _, R = m.pose(g)
    p = m.spec.platform
    geo = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    mass = float(p.mass.evaluate(geo, NUMPY))
    com = np.array([float(c.evaluate(geo, NUMPY)) for c in p.com])
    inertia = np.array([[float(x.evaluate(geo, NUMPY)) for x in row] for row in p.inertia])
    for k in range(len(g)):
        M = _mass_matrix_from_kinetic_energy(mass, com, inertia, R[k])
        lam = np.sort(np.linalg.eigvals(np.linalg.solve(M, K[k])).real)
        # 1e-8: the eigenvalues' rounding relative to the largest (spread up to 1e4 in f^2)
        np.testing.assert_allclose((2 * np.pi * f[k]) ** 2, lam, rtol=1e-8, atol=1e-10 * lam[-1])
        X = modes[k]
        np.testing.assert_allclose(X.T @ M @ X, np.eye(6), atol=1e-9)  # mass-normalized
        np.testing.assert_allclose(K[k] @ X, M @ X * (2 * np.pi * f[k]) ** 2, atol=1e-8 * np.abs(K[k]).max())
    assert np.all(np.diff(f, axis=-1) >= 0)


@pytest.mark.parametrize("name", BUILTINS)
def test_stiffness_is_symmetric_positive_definite_and_batches(name):
    m = parakin.get(name)
    g = _poses(m, 4, seed=3)
    K = m.stiffness(g.reshape(2, 2, -1))
    assert K.shape == (2, 2, 6, 6)
    assert np.all(np.linalg.eigvalsh(K) > 0)
    # one pose alone is the same pose in the batch: to rounding (6e-15 of the largest entry measured;
    # one sample is evaluated without its batch axis, so summation orders differ), far below the
    # 1e-9 a wrong pose or limb assignment would show
    np.testing.assert_allclose(K[1, 0], m.stiffness(g[2]), rtol=0, atol=1e-13 * np.abs(K[1, 0]).max())


def test_tool_tip_deflection_does_the_work_of_the_force():
    """A force at the tool tip does work f . dr_tip = w_O' . dx_O' (the same displacement field), and
    ``axes='tool'`` is the base-axes answer on the platform's axes."""
    m = parakin.get("prs3")
    g = [0.5, 0.3, 0.6]
    tip = np.array([0.0, 0.0, 0.25])
    f = np.array([30.0, -40.0, 500.0])
    d_tip = m.deflection(g, np.r_[f, 0, 0, 0], point=tip)
    _, R = m.pose(g)
    d = R @ tip
    d_O = m.deflection(g, np.r_[f, np.cross(d, f)])
    np.testing.assert_allclose(f @ d_tip[:3], np.r_[f, np.cross(d, f)] @ d_O, rtol=1e-10)
    np.testing.assert_allclose(d_tip[:3], d_O[:3] + np.cross(d_O[3:], d), rtol=1e-10)
    d_tool = m.deflection(g, np.r_[R.T @ f, 0, 0, 0], point=tip, axes="tool")
    np.testing.assert_allclose(np.r_[R @ d_tool[:3], R @ d_tool[3:]], d_tip, rtol=1e-10, atol=1e-18)


def test_measures_are_the_extremes_of_the_directional_stiffness():
    m = parakin.get("prs3")
    g = [0.2, 0.4, 0.6]
    tip = [0, 0, 0.2]
    s = m.stiffness_measures(g, point=tip)
    _, R = m.pose(g)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(4000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    # the stiffness along u: |f| / (the tip's displacement along u) under a force along u at the tip
    d = m.deflection(np.broadcast_to(g, (len(u), 3)), np.c_[u, np.zeros((len(u), 3))], point=tip)
    k = 1.0 / np.einsum("ni,ni->n", u, d[:, :3])
    assert s["min_translational"] <= k.min() * (1 + 1e-12)
    assert s["min_translational"] >= 0.9 * k.min()  # 4000 random directions come within 10 %
    a = R[:, 2]
    np.testing.assert_allclose(s["tool_axial"], 1.0 / (a @ m.deflection(g, np.r_[a, 0, 0, 0], point=tip)[:3]),
                               rtol=1e-10)


def test_mask_and_joint_limits():
    m = parakin.get("prs3")
    K = m.stiffness([[0, 0, 0.62], [0, 0, 5.0]], errors="mask")  # z = 5 m: the sliders beyond their stroke
    assert K.valid.tolist() == [True, False]
    assert np.isnan(K.value[1]).all() and np.isfinite(K.value[0]).all()
    with pytest.raises(parakin.JointLimitError, match="stroke"):
        m.stiffness([0, 0, 5.0])
    assert np.isfinite(m.stiffness([0, 0, 5.0], limits=False)).all()


@pytest.mark.parametrize(("override", "words"), [
    ({"beams": {"rod 1": {"E": -1.0}}}, "beam 'rod 1': E"),
    ({"beams": {"rod 9": {"E": 1e11}}}, "'rod 9' is not a beam"),
    ({"beams": {"rod 2": {"section": {"tube": [0.02, 0.03]}}}}, "wall"),
    ({"beams": {"rod 2": {"section": {"rectangle": [0.02, 0.01], "width_along": "s3"}}}}, "along the beam"),
    ({"actuators": {"limb 4": 1e8}}, "'limb 4' is not an actuated limb"),
    ({"actuator": 0.0}, "actuator"),
    ({"speed": 1}, "unknown key"),
])
def test_bad_compliance_is_one_clear_error(override, words):
    m = parakin.get("prs3")
    with pytest.raises(ComplianceError, match=words.replace("(", r"\(")):
        m.stiffness([0, 0.1, 0.62], compliance=override)


def test_bad_options_name_the_public_function():
    m = parakin.get("prs3")
    with pytest.raises(ValueError, match="^natural_frequencies: errors must be"):
        m.natural_frequencies([0, 0, 0.62], errors="ignore")
    with pytest.raises(ValueError, match="^deflection: axes must be 'base' or 'tool'"):
        m.deflection([0, 0, 0.62], [0, 0, 1, 0, 0, 0], axes="platform")


def test_overrides_change_what_they_name(tmp_path):
    m = parakin.get("prs3")
    g = [0, 0, 0.62]
    base = m.deflection(g, [0, 0, -900, 0, 0, 0])
    stiffer = m.deflection(g, [0, 0, -900, 0, 0, 0], compliance={"actuator": [2e8, 2e8]})  # 1e8 in series
    np.testing.assert_allclose(stiffer, base, rtol=1e-12, atol=1e-18)
    path = tmp_path / "c.toml"
    path.write_text('[beams."rod 1"]\nsection = { rectangle = [0.03, 0.02], width_along = "s2" }\n')
    other = m.stiffness(g, compliance=path)
    assert not np.allclose(other, m.stiffness(g))


def test_a_limb_with_no_compliance_along_its_wrenches_is_refused():
    m = parakin.get("prs3")
    values = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    values.update(psi=np.zeros(1), theta=np.zeros(1), z=np.full(1, 0.62), phi=np.zeros(1), x=np.zeros(1),
                  y=np.zeros(1))
    rigid = tuple(LimbValues(lb.name, 0.0, ()) for lb in m.spec.limbs)
    with pytest.raises(ComplianceError, match="limb 1: no compliance"):
        limb_elastics(m.spec, values, 1, rigid, "stiffness")


def test_workspace_map_quantities_are_the_measures_at_its_poses():
    from parakin.analysis.workspace import REACHABLE, workspace_map

    m = parakin.get("prs3")
    w = workspace_map(m, resolution=(3, 3, 2), quantities=["stiffness_translation", "stiffness_tool_lateral",
                                                           "lowest_frequency"])
    g = np.stack(np.meshgrid(*[w.axes[c] for c in m.coordinates], indexing="ij"), axis=-1)
    ok = np.asarray(w["status"]) == REACHABLE
    assert ok.sum() >= 6
    s = m.stiffness_measures(g[ok], limits=False)
    np.testing.assert_allclose(w["stiffness_translation"][ok], s["min_translational"], rtol=1e-12)
    np.testing.assert_allclose(w["stiffness_tool_lateral"][ok], s["tool_lateral"], rtol=1e-12)
    np.testing.assert_allclose(w["lowest_frequency"][ok], m.natural_frequencies(g[ok], limits=False)[:, 0], rtol=1e-12)
    assert np.isnan(np.asarray(w["stiffness_translation"])[~ok]).all()


def test_the_stiffness_page_quotes_what_the_code_computes():
    """docs/stiffness.md's Sprint Z3 home figures (4 significant digits) are the code's."""
    from pathlib import Path

    page = " ".join((Path(__file__).resolve().parents[1] / "docs" / "stiffness.md").read_text().split())
    m = parakin.get("prs3")
    home = [0.0, 0.0, 0.645]
    tip = m.stiffness_measures(home, point=[0, 0, 0.2])
    at_O = m.stiffness_measures(home)
    f = m.natural_frequencies(home)
    quoted = [(tip["tool_axial"], "along the tool axis {} N/m"), (tip["tool_lateral"], "across it {} N/m at the tool tip"),
              (at_O["tool_lateral"], "({} N/m at O')"), (tip["min_rotational"], "about the tool axis {} N m/rad")]
    for value, text in quoted:
        assert text.format(f"{value:.4g}".replace("e+0", "e")) in page, (text, value)
    assert "frequencies of the 60 kg head are " + ", ".join(f"{v:.4g}" for v in f[:5]) + f" and {f[5]:.4g} Hz" in page
    f = m.natural_frequencies(home, limbs=True)
    assert f"({', '.join(f'{v:.4g}' for v in f[:5])} and {f[5]:.4g} Hz with the limbs'" in page


def _prs3_with(old: str, new: str) -> str:
    from parakin.mechanisms import load

    text = load("prs3").text
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(("old", "new", "words"), [
    ('section = { circle = 0.02 }', 'section = { square = 0.02 }', "unknown key(s) square"),
    ('section = { circle = 0.02 }', 'section = { circle = "l3/20 + z" }', "geometry parameters only"),
    ('section = { circle = 0.02 }', 'section = { rectangle = [0.02, 0.01] }', "missing key(s) width_along"),
    ('after = 2  # the rod', 'after = 7  # the rod', "joint number 7 is not in 1..3"),
    ('actuator = 1.0e8\n', 'actuator = 1.0e8\nspring = 3\n', "unknown key(s) spring"),
    ('name = "rod {i}"\nafter = 2  # the rod', 'name = "rod"\nafter = 2  # the rod', "beam names must be unique"),
])
def test_a_bad_compliance_section_is_one_description_error(old, new, words):
    import tomllib

    from parakin.mechanisms.spec import DescriptionError, parse_description

    text = _prs3_with(old, new)
    with pytest.raises(DescriptionError, match=re.escape(words)):
        parse_description(tomllib.loads(text), "my.toml", text)


def test_a_zero_length_beam_names_its_limb_and_beam():
    import tomllib

    from parakin.mechanisms.spec import parse_description

    text = _prs3_with('to = "A"', 'to = "P"')
    spec = parse_description(tomllib.loads(text), "my.toml", text)
    m = parakin.get("prs3")
    values = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    values.update(psi=np.zeros(1), theta=np.zeros(1), z=np.full(1, 0.62), phi=np.zeros(1), x=np.zeros(1),
                  y=np.zeros(1))
    from parakin.stiffness.compliance import compliance_values

    with pytest.raises(ComplianceError, match="limb 1: beam 'rod 1': zero length"):
        limb_elastics(spec, values, 1, compliance_values(spec, dict(zip(m.parameters, m.default_geometry.as_tuple(),
                                                                        strict=True))), "stiffness")


def test_a_stiffness_that_lost_rank_raises_or_is_masked():
    """K of rank 5 (a direction with no elastic resistance, as at a constraint singularity)."""
    from parakin.errors import SingularConfigurationError
    from parakin.stiffness.evaluate import stiffness_flat
    from parakin.stiffness.model import LimbElastics

    m = parakin.get("prs3")
    K = m.stiffness([[0, 0, 0.62], [0, 0.2, 0.6]])
    u = np.linalg.eigh(K[1])[1][:, 0]
    K[1] -= np.linalg.eigh(K[1])[0][0] * np.outer(u, u)  # its softest direction made free
    chunks = [[LimbElastics("all", None, None, K, [], None)]]
    geo = m.default_geometry.as_tuple()
    with pytest.raises(SingularConfigurationError, match="sample 1: the stiffness has lost rank"):
        stiffness_flat(m, "stiffness", chunks, np.ones(2, dtype=bool), geo, "raise")
    valid = np.ones(2, dtype=bool)
    out = stiffness_flat(m, "stiffness", chunks, valid, geo, "mask")
    assert valid.tolist() == [True, False] and np.isnan(out[1]).all() and np.isfinite(out[0]).all()


@pytest.mark.parametrize("name", BUILTINS)
def test_reflected_limb_inertia_is_the_dynamics_along_the_allowed_motions(name):
    """limbs=True: for allowed motions (g_dot, g_ddot) from rest without gravity, the actuators' power
    q_a_dot . force (the generated inverse dynamics, derive/dynamics.py) equals t^T M A with M the
    platform's and the limbs' reflected inertia (from the mass-normalized modes: M = X^-T X^-1)."""
    m = parakin.get(name)
    for g in _poses(m, 2, seed=13):
        _, X = m.natural_frequencies(g, limbs=True, modes=True)
        Xi = np.linalg.inv(X)
        M = Xi.T @ Xi
        e = np.eye(len(g))
        fast = m.motion(np.tile(g, (len(g), 1)), e, np.zeros_like(e))
        slow = m.motion(np.tile(g, (len(g), 1)), np.zeros_like(e), e)
        force = m.inverse_dynamics(np.tile(g, (len(g), 1)), np.zeros_like(e), e, gravity=[0, 0, 0]).force
        power = fast.q_a_dot @ force.T  # [k, l]: rates of g_dot = e_k against the forces for g_ddot = e_l
        kinetic = fast.twist @ M @ slow.acceleration.T
        # 1e-9 of the largest entry: rounding of the inverse dynamics and of the modes' inverse
        np.testing.assert_allclose(power, kinetic, atol=1e-9 * np.abs(power).max())


def test_oriented_sections_agree_with_the_frame_model():
    """A rectangle (width along s2) and a general section (y along m, Iy != Iz) on two rods: the
    section's orientation and its Iy/Iz convention against PyNite's member axes (tolerance as above)."""
    pytest.importorskip("Pynite")
    from _fe_frame import fe_stiffness

    m = parakin.get("prs3")
    over = {"beams": {"rod 1": {"section": {"rectangle": [0.04, 0.015], "width_along": "s2"}},
                      "rod 2": {"section": {"A": 1e-3, "Iy": 4e-8, "Iz": 2e-7, "J": 5e-8, "y_along": "m"}}}}
    g = [0.7, 0.3, 0.6]
    K = m.stiffness(g, compliance=over)
    assert not np.allclose(K, m.stiffness(g), rtol=1e-3)
    Kf = (10 * fe_stiffness(m, g, rigid=1e3, compliance=over) - fe_stiffness(m, g, rigid=1e2, compliance=over)) / 9
    for i in (0, 3):
        for j in (0, 3):
            err = np.linalg.norm(Kf[i:i + 3, j:j + 3] - K[i:i + 3, j:j + 3]) / np.linalg.norm(K[i:i + 3, j:j + 3])
            assert err < 1e-5, (i, j, err)
