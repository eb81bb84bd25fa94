"""Beyond the 3-PRS: the 3-RPS (family 1) and the Tricept 3-UPS + UP (family 2).

Same kind of checks as for the 3-PRS: CasADi AD and finite differences of an
independent closed-form inverse kinematics (tests/_support.leg_ik_casadi),
constraint rows zero, forward-of-inverse identities, backends and the
generic engine agreeing, forward position kinematics round trips; then
descriptions given as files, and bad descriptions.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from _support import casadi_batch, central5, complex_step, leg_ik_casadi

from parakin.mechanism import Mechanism, get
from parakin.mechanisms import DescriptionError, load, parse_description
from parakin.runtime import evaluators as ev
from parakin.screws import limb

NAMES = ("rps3", "tricept")


def samples(name, n, seed):
    """Workspace poses where every limb is well away from singularities."""
    mech = get(name)
    ws = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(*ws[c], 4 * n) for c in mech.coordinates])
    ok = mech.jacobian(g, errors="mask", singularity_tol=0.05).valid
    g = g[ok][:n]
    assert len(g) == n
    scale = np.array([1.0 if c.unit == "rad" else 0.3 for c in mech.spec.pose.coordinates])
    gd = rng.uniform(-1, 1, (n, 3)) * scale
    gdd = rng.uniform(-1, 1, (n, 3)) * 5 * scale
    return g, gd, gdd


DATA = {name: samples(name, 400, 3) for name in NAMES}


def rel_err(x, ref):
    return np.max(np.abs(np.asarray(x) - ref), axis=-1) / np.max(np.abs(ref), axis=-1)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_rates_match_ad_of_the_closed_form(name, backend):
    mech = get(name)
    g, gd, gdd = DATA[name]
    geo = np.array(mech.default_geometry.as_tuple())
    Q, QD, QDD = leg_ik_casadi(name)
    np.testing.assert_allclose(mech.inverse_kinematics(g, backend=backend), casadi_batch(Q, g, geo), atol=1e-14)
    # exact formulas on both sides, cond < 1e3: rounding only; 1e-10 as for the 3-PRS
    assert rel_err(mech.inverse_velocity(g, gd, backend=backend), casadi_batch(QD, g, gd, geo)).max() < 1e-10
    assert rel_err(mech.inverse_acceleration(g, gd, gdd, backend=backend), casadi_batch(QDD, g, gd, gdd, geo)).max() < 1e-10


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_other_geometries_match_ad(name, backend):
    """The geometry is an input: scaled and distorted (a, b), checked against AD."""
    mech = get(name)
    g, gd, gdd = DATA[name]
    a0, b0 = mech.default_geometry.as_tuple()
    geometry = mech.geometry(a=0.8 * a0, b=1.15 * b0)
    res = mech.inverse_acceleration(g, gd, gdd, geometry=geometry, backend=backend, errors="mask",
                                    singularity_tol=0.05)
    ok = res.valid
    assert ok.sum() >= 300, ok.sum()
    geo = np.array(geometry.as_tuple())
    _, QD, QDD = leg_ik_casadi(name)
    # exact formulas on both sides, rounding only; 1e-10 as above
    assert rel_err(mech.inverse_velocity(g[ok], gd[ok], geometry=geometry, backend=backend),
                   casadi_batch(QD, g[ok], gd[ok], geo)).max() < 1e-10
    assert rel_err(res.value[ok], casadi_batch(QDD, g[ok], gd[ok], gdd[ok], geo)).max() < 1e-10


@pytest.mark.parametrize("name", NAMES)
def test_cli_verification_reference_is_the_independent_oracle(name):
    """parakin.analysis.verification.ad_reference (the CLI's "CAD check") equals the
    tests' own AD of the leg lengths, entry by entry (same AD, different
    graphs: rounding only, 1e-12 relative)."""
    from parakin.analysis.verification import ad_reference

    mech = get(name)
    g, gd, gdd = (x[:50] for x in DATA[name])
    geo = np.array(mech.default_geometry.as_tuple())
    ref = ad_reference(g, gd, gdd, mech.default_geometry, mechanism=mech.key)
    for key, oracle in zip(("q", "q_dot", "q_ddot"), leg_ik_casadi(name), strict=True):
        expected = casadi_batch(oracle, *{"q": (g,), "q_dot": (g, gd), "q_ddot": (g, gd, gdd)}[key], geo)
        assert ref[key].shape == expected.shape == (50, 3), key
        assert rel_err(ref[key], expected).max() < 1e-12, key


@pytest.mark.parametrize("name", NAMES)
def test_rates_match_finite_differences(name):
    mech = get(name)
    g, gd, gdd = DATA[name]
    for k in range(0, 400, 40):
        def path(t, k=k):
            return g[k] + gd[k] * t + 0.5 * gdd[k] * t * t

        def q_dot(t):
            return complex_step(lambda s: _leg_lengths(name, path(s)), np.array(t, float), 1.0)

        # complex step exact to ~1e-15; 5-point differences of it (h = 3e-4): ~1e-11
        np.testing.assert_allclose(mech.inverse_velocity(g[k], gd[k]), q_dot(0.0), atol=1e-13)
        np.testing.assert_allclose(mech.inverse_acceleration(g[k], gd[k], gdd[k]), central5(q_dot, 3e-4), atol=1e-9)


def _leg_lengths(name, g):
    """Leg lengths in NumPy (complex-safe) from the same closed forms as the CasADi oracle."""
    a, b = get(name).default_geometry.as_tuple()

    def rot(axis, q):
        c, s = np.cos(q), np.sin(q)
        o, i = 0 * q, 0 * q + 1
        return {"x": np.array([[i, o, o], [o, c, -s], [o, s, c]]),
                "y": np.array([[c, o, s], [o, i, o], [-s, o, c]]),
                "z": np.array([[c, -s, o], [s, c, o], [o, o, i]])}[axis]

    if name == "rps3":
        psi, theta, z = g
        R = rot("z", psi) @ rot("x", theta) @ rot("z", -psi)
        r = np.array([-0.5 * a * np.sin(2 * psi) * (1 - np.cos(theta)), -0.5 * a * np.cos(2 * psi) * (1 - np.cos(theta)), z])
        betas = [11 * np.pi / 6, 7 * np.pi / 6, np.pi / 2]
    else:
        R = rot("x", g[0]) @ rot("y", g[1])
        r = R @ np.array([0, 0, g[2]])
        betas = [np.pi / 2, 7 * np.pi / 6, 11 * np.pi / 6]
    out = []
    for beta in betas:
        d = r + R @ np.array([a * np.cos(beta), a * np.sin(beta), 0]) - np.array([b * np.cos(beta), b * np.sin(beta), 0])
        out.append(np.sqrt(d @ d))
    return np.array(out)


@pytest.mark.parametrize("name", NAMES)
def test_constraint_rows_vanish_and_forward_inverts_inverse(name):
    mech = get(name)
    g, gd, gdd = DATA[name]
    J, H = mech.jacobian(g), mech.hessian(g)
    assert J.shape == (400, 6, 6) and H.shape == (400, 6, 6, 6)
    t, A = mech.twist(g, gd), mech.accelerator(g, gd, gdd)
    qd = np.einsum("nrk,nk->nr", J, t)
    np.testing.assert_allclose(qd[:, 3:], 0, atol=1e-12)  # J_c $_t = 0 (Eq. 6)
    lhs = np.einsum("nrk,nk->nr", J, A) - np.einsum("na,nrab,nb->nr", qd, H, qd)
    np.testing.assert_allclose(lhs[:, 3:], 0, atol=1e-10)  # J_c A - q_dot^T H_c q_dot = 0 (Eq. 17)
    np.testing.assert_allclose(lhs[:, :3], mech.inverse_acceleration(g, gd, gdd), atol=1e-10)
    q_a_dot, q_a_ddot = qd[:, :3], lhs[:, :3]
    assert rel_err(mech.forward_velocity(g, q_a_dot), t).max() < 1e-12
    assert rel_err(mech.forward_accelerator(g, q_a_dot, q_a_ddot), A).max() < 1e-11


@pytest.mark.parametrize("name", NAMES)
def test_backends_and_generic_engine_agree(name):
    mech = get(name)
    g, gd, gdd = (x[:50] for x in DATA[name])
    for fn, args in (("jacobian", (g,)), ("hessian", (g,)), ("inverse_acceleration", (g, gd, gdd)),
                     ("forward_accelerator", (g, gd[:, :3] * 0.1, gdd * 0.1)), ("limb_joint_accelerations", (g, gd * 0.1, gdd * 0.1))):
        ref = getattr(mech, fn)(*args).reshape(50, -1)
        for be in ("casadi", "c"):
            other = getattr(mech, fn)(*args, backend=be).reshape(50, -1)
            assert np.max(np.abs(other - ref) / np.max(np.abs(ref), axis=1, keepdims=True)) <= 1e-12, (fn, be)
    pm = mech.manipulator(g)
    assert np.max(np.abs(pm.J - mech.jacobian(g))) <= 1e-12 * np.max(np.abs(pm.J))
    assert np.max(np.abs(pm.H - mech.hessian(g))) <= 1e-11 * np.max(np.abs(pm.H))


@pytest.mark.parametrize("name", NAMES)
def test_limb_chains_reproduce_the_platform_motion(name):
    mech = get(name)
    g, gd, gdd = (x[:100] for x in DATA[name])
    qd, qdd = mech.inverse_velocity(g, gd), mech.inverse_acceleration(g, gd, gdd)
    th, thdd = mech.limb_joint_rates(g, qd), mech.limb_joint_accelerations(g, qd, qdd)
    assert th.shape == (100, len(mech.limb_names), 6)
    t, A = mech.twist(g, gd), mech.accelerator(g, gd, gdd)
    for i, lb in enumerate(mech.manipulator(g).limbs):
        n = lb.n
        np.testing.assert_allclose(np.einsum("njK,nj->nK", lb.twists, th[:, i, :n]), t, atol=1e-12)
        np.testing.assert_allclose(limb.limb_accelerator(lb.twists, th[:, i, :n], thdd[:, i, :n]), A, atol=1e-10)
        np.testing.assert_allclose(th[:, i, n:], 0, atol=1e-12)  # restriction intensities
        if lb.actuated is not None:
            np.testing.assert_allclose(th[:, i, lb.actuated], qd[:, mech.limb_names.index(lb.name)], atol=1e-13)


@pytest.mark.parametrize("name", ("prs3", "rps3", "tricept"))
def test_forward_kinematics_round_trip(name):
    mech = get(name)
    g = DATA[name][0][:100] if name in DATA else np.array([[0.3, 0.7, 0.645], [-1.0, 0.4, 0.6], [2.0, 0.1, 0.55]])
    q = mech.inverse_kinematics(g)
    rng = np.random.default_rng(0)
    g0 = g + rng.uniform(-0.05, 0.05, g.shape)  # a guess in the same assembly mode
    found = mech.forward_kinematics(q, g0=g0)
    # Newton stops at a residual <= 1e-12 m; cond(dq/dg) < 1e3 here: g to ~1e-9
    np.testing.assert_allclose(found, g, atol=1e-9)
    np.testing.assert_allclose(mech.inverse_kinematics(found), q, atol=1e-12)


@pytest.mark.parametrize("name", ("prs3", "rps3", "tricept"))
def test_forward_motion_from_the_actuators_alone(name):
    """q, q_dot, q_ddot of a known motion -> pose, twist and acceleration of that motion.
    The reference twist and acceleration come from the coordinate maps
    (differentiated pose, Eqs. 36-40), not from J or H."""
    mech = get(name)
    g = DATA[name][0][:100] if name in DATA else np.array([[0.3, 0.7, 0.645], [-1.0, 0.4, 0.6], [2.0, 0.1, 0.55]])
    gd, gdd = (x[: len(g)] for x in (DATA[name][1:] if name in DATA else DATA["rps3"][1:]))
    q, qd, qdd = mech.inverse_kinematics(g), mech.inverse_velocity(g, gd), mech.inverse_acceleration(g, gd, gdd)
    g0 = g + np.random.default_rng(1).uniform(-0.05, 0.05, g.shape)
    fm = mech.forward_motion(q, qd, qdd, g0=g0)
    # Newton: g to ~1e-9 (as the round trip above); twist and acceleration are
    # smooth in g with O(1) derivatives, so they inherit ~1e-9 m/s, m/s^2
    np.testing.assert_allclose(fm.g, g, atol=1e-9)
    np.testing.assert_allclose(fm.twist, mech.twist(g, gd), atol=1e-9)
    np.testing.assert_allclose(fm.accelerator, mech.accelerator(g, gd, gdd), atol=1e-8)
    np.testing.assert_allclose(fm.acceleration, mech.motion(g, gd, gdd).acceleration, atol=1e-8)
    # one unreachable sample is masked, the others are kept
    q_bad = q.copy()
    q_bad[0] = [0.1, 0.1, 5.0] if name == "tricept" else [5.0, -5.0, 0.0]
    res = mech.forward_motion(q_bad, qd, qdd, g0=g0, errors="mask")
    assert not res.valid[0] and res.valid[1:].all()
    assert np.isnan(res.value.twist[0]).all() and np.isnan(res.value.g[0]).all()
    np.testing.assert_array_equal(res.value.accelerator[1:], fm.accelerator[1:])
    with pytest.raises(ValueError, match="forward_motion: q_a_ddot must have shape"):
        mech.forward_motion(q, qd, qdd[:, :2])


def test_cli_forward_prints_the_motion(tmp_path):
    mech = get("prs3")
    g, gd, gdd = np.array([0.3, 0.5, 0.64]), np.array([0.5, 0.2, 0.01]), np.array([2.0, 1.0, 0.1])
    q, qd, qdd = mech.inverse_kinematics(g), mech.inverse_velocity(g, gd), mech.inverse_acceleration(g, gd, gdd)
    exe = shutil.which("parakin", path=str(Path(sys.executable).parent))

    def fmt(x):
        return ",".join(repr(float(v)) for v in x * 1e3)

    assert fmt(qd).startswith("-")  # as a user types it: a list that starts with a minus sign

    proc = subprocess.run([exe, "forward", "--q", fmt(q), "--q-dot", fmt(qd), "--q-ddot", fmt(qdd), "--g0", "0.3rad,0.5rad,640",
                           "--length-unit", "mm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    vals = {ln.split(" = ")[0]: ln.split(" = ")[1] for ln in proc.stdout.splitlines()}
    assert vals["z"].endswith(" mm") and vals["v_dot"].endswith(" mm/s^2")

    def vec(text):
        return np.array(text.split(")")[0].strip("(").split(","), float)

    m = mech.motion(g, gd, gdd)
    # printed with 12 significant digits
    np.testing.assert_allclose(vec(vals["v"]), m.twist[:3] * 1e3, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(vec(vals["w_dot"]), m.acceleration[3:], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", ("prs3", "rps3", "tricept"))
def test_forward_kinematics_from_home_finds_the_pose_itself(name):
    """From the home pose (theta = 0, where the 3-PRS's psi is undetermined, so
    Newton lands on (psi, theta) or on (psi + pi, -theta) about equally often),
    the canonical chart of the description gives back the very g."""
    mech = get(name)
    ws = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    rng = np.random.default_rng(11)
    g = np.column_stack([rng.uniform(*ws[c], 600) for c in mech.coordinates])
    if name != "tricept":
        g[:, 1] = np.maximum(g[:, 1], 0.05)  # theta > 0 (theta = 0 leaves psi undetermined)
    g = g[mech.jacobian(g, errors="mask", singularity_tol=0.05).valid][:400]
    q = mech.inverse_kinematics(g)
    found = mech.forward_kinematics(q)
    np.testing.assert_allclose(mech.inverse_kinematics(found), q, atol=1e-12)
    np.testing.assert_allclose(found, g, atol=1e-9)  # as the round trip above


def test_a_wrong_canonical_flip_is_refused():
    import dataclasses

    from parakin.mechanisms.expr import compile_expr

    g = np.array([[0.3, 0.5, 0.64], [2.0, 0.4, 0.6]])
    g0 = [[0.3 - np.pi, -0.5, 0.64], [2.0 - np.pi, -0.4, 0.6]]  # Newton converges in the theta < 0 chart
    q = get("prs3").inverse_kinematics(g)
    np.testing.assert_allclose(get("prs3").forward_kinematics(q, g0=g0), g, atol=1e-9)  # flipped back
    mech = Mechanism("prs3")
    wrong = dataclasses.replace(mech.spec.pose, flip=(("theta", compile_expr("-theta")),))  # psi not moved
    mech.spec = dataclasses.replace(mech.spec, pose=wrong)
    with pytest.raises(DescriptionError, match="pose.canonical maps g = .* another pose"):
        # (NumPy: the edited spec is read at run time; the C kernel was generated from the packaged flip)
        mech.forward_kinematics(q, g0=g0, backend="numpy")


def test_forward_kinematics_reports_no_convergence():
    mech = get("tricept")
    res = mech.forward_kinematics([[0.1, 0.1, 5.0]], errors="mask")  # legs of incompatible lengths
    assert not res.valid.any() and np.isnan(res.value).all()
    with pytest.raises(ValueError, match="no convergence"):
        mech.forward_kinematics([0.1, 0.1, 5.0])


def test_family_two_structure():
    """Tricept: three actuation rows from the UPS legs, three constraint rows from the
    passive UP limb, which are reciprocal to its joint twists."""
    mech = get("tricept")
    g = DATA["tricept"][0][:20]
    pm = mech.manipulator(g)
    assert [lb.n for lb in pm.limbs] == [6, 6, 6, 3] and pm.f == 3 and pm.N == 6
    up = pm.limbs[3]
    J = mech.jacobian(g)
    np.testing.assert_allclose(np.einsum("nrK,njK->nrj", J[:, 3:], up.twists), 0, atol=1e-12)


# --- descriptions as files -----------------------------------------------------------
def _prs3_without_wrenches(tmp_path):
    data = tomllib.loads(load("prs3").text)
    text = load("prs3").text
    start = text.index("wrenches = [")
    end = text.index("]\n", start) + 2
    text = text[:start] + text[end:]
    assert "wrenches" not in tomllib.loads(text)["limbs"][0] and data["limbs"][0]["wrenches"]
    text = text.replace('name = "prs3"', 'name = "prs3_auto"', 1)
    path = tmp_path / "prs3_auto.toml"
    path.write_text(text)
    return path


def test_description_file_with_automatic_wrenches_gives_the_same_numbers(tmp_path, fresh_cache):
    """The 3-PRS re-expressed without its closed-form wrenches: derive finds them
    (adjugates), the generated evaluators agree with the built-in ones."""
    mech = Mechanism(_prs3_without_wrenches(tmp_path))
    assert mech.key.startswith(str(tmp_path / "cache"))
    builtin = get("prs3")
    from _support import workspace_samples

    g, gd, gdd = workspace_samples(200, seed=9)
    for fn, args in (("jacobian", (g,)), ("hessian", (g,)), ("inverse_acceleration", (g, gd, gdd)),
                     ("forward_accelerator", (g, gd * 0.1, gdd * 0.1))):
        a, b = getattr(mech, fn)(*args).reshape(200, -1), getattr(builtin, fn)(*args).reshape(200, -1)
        assert np.max(np.abs(a - b) / np.max(np.abs(b), axis=1, keepdims=True)) < 1e-12, fn
    again = Mechanism(_prs3_without_wrenches(tmp_path))  # cached: no second derivation
    assert again.key == mech.key
    ev.clear_caches()


@pytest.mark.parametrize("name, param", [("tricept", "a=0.11"), ("rps3", "b=0.21")])
def test_cli_takes_a_mechanism_by_name_and_a_trajectory(tmp_path, name, param):
    mech = get(name)
    g, gd, gdd = (x[:60] for x in DATA[name])
    t = np.arange(60) * 0.01
    path = tmp_path / "t.csv"
    header = "t," + ",".join(mech.coordinates) + "," + ",".join(f"{c}_dot" for c in mech.coordinates) + "," + ",".join(
        f"{c}_ddot" for c in mech.coordinates)
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) for v in (t[k], *g[k], *gd[k], *gdd[k]))
                                              for k in range(60)) + "\n")
    exe = shutil.which("parakin", path=str(Path(sys.executable).parent))
    out = tmp_path / "o"
    proc = subprocess.run([exe, "simulate", "--mechanism", name, "--trajectory", str(path), "--out", str(out),
                           "--no-plots", "--param", param], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rows = (out / "trajectory.csv").read_text().splitlines()
    names = ",".join(c.split("[")[0] for c in rows[0].split(","))  # cells name[unit]
    assert names.startswith("t," + ",".join(mech.coordinates) + ",q1,q2,q3,q1_dot")
    data = np.array([r.split(",") for r in rows[1:]], float)
    key, value = param.split("=")
    geometry = mech.geometry(**{key: float(value)})
    assert geometry != mech.default_geometry
    np.testing.assert_array_equal(data[:, 10:13], mech.inverse_acceleration(g, gd, gdd, geometry=geometry) + 0.0)
    # the summary's AD check covers every quantity, each with the right shape,
    # and agrees to rounding (exact methods on both sides; 1e-12 relative)
    info = json.loads((out / "summary.json").read_text())
    assert info["geometry_SI"][key] == float(value)
    assert [v["quantity"] for v in info["verification"]] == ["q", "q_dot", "q_ddot", "v", "w", "v_dot", "w_dot"]
    for v in info["verification"]:
        assert v["relative"] < 1e-12, v
    if name == "tricept":  # the preset law moves (psi, theta, z) only (its default path: tests/test_paths.py)
        proc = subprocess.run([exe, "simulate", "--mechanism", name, "--preset", "sprint-z3", "--out", str(out)],
                              capture_output=True, text=True)
        assert proc.returncode == 2 and "give tricept a --trajectory" in proc.stderr
    proc = subprocess.run([exe, "forward", "--mechanism", "rps3", "--q", "0.4,0.45,0.5"], capture_output=True, text=True)
    assert proc.returncode == 0 and "theta =" in proc.stdout, proc.stderr
    proc = subprocess.run([exe, "compile", "--mechanism", name], capture_output=True, text=True)
    assert proc.returncode == 0 and f"C kernels of {name} ready" in proc.stdout, proc.stderr


BAD = [
    ("unknown key", lambda d: d.update(colour="red"), "unknown key"),
    ("joint type", lambda d: d["limbs"][0]["joints"][0].update(type="X"), "joint type 'X'"),
    ("no actuator", lambda d: d["limbs"][0].pop("actuator"), "needs `actuator`"),
    ("two actuated", lambda d: d["limbs"][0]["joints"][1].update(actuated=True), "at most one joint"),
    ("bad expression", lambda d: d["limbs"][0]["let"].update(B="[b*cos(beta), b*sin(beta)"), "not a valid expression"),
    ("unknown function", lambda d: d["limbs"][0]["let"].update(B="exp(b)"), "unknown function 'exp'"),
    ("shadowing", lambda d: d["limbs"][0]["let"].update(a="1"), "would shadow"),
    ("family", lambda d: d.update(family=2), "family 2"),
    ("S axes", lambda d: d["limbs"][0]["joints"][2].update(axes=["s3"]), "needs 3 axis"),
    ("P point", lambda d: d["limbs"][0]["joints"][0].update(point="B"), "has no point"),
    ("parameter default", lambda d: d["parameters"][0].update(default=-1.0), "default must be a positive"),
    ("length", lambda d: d.update(length="zz"), "length must name a parameter"),
    ("name", lambda d: d.update(name="Bad Name"), "must be lower-case"),
    ("restriction count", lambda d: d["limbs"][0].update(restriction=["revolute(n1, P)", "prismatic(s1)"]), "restriction twists complete"),
    ("periodic length", lambda d: d["pose"]["canonical"].update(periodic=["z"]), "periodic must list angle coordinates"),
    ("flip alone", lambda d: d["pose"]["canonical"].pop("nonnegative"), "nonnegative and flip go together"),
    ("flip name", lambda d: d["pose"]["canonical"]["flip"].update(theta="-theta + a"), "may use the coordinates only, not a"),
    ("nonnegative name", lambda d: d["pose"]["canonical"].update(nonnegative="phi"), "nonnegative must name a coordinate"),
]


@pytest.mark.parametrize("edit, match", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_descriptions(edit, match):
    data = tomllib.loads(load("prs3").text)
    edit(data)
    with pytest.raises(DescriptionError, match=match):
        parse_description(data, "edited.toml")


def test_bad_description_at_evaluation_names_the_expression():
    data = tomllib.loads(load("rps3").text)
    data["limbs"][0]["let"]["u"] = "d / rhoo"
    spec = parse_description(data, "typo.toml")
    from parakin.formulas.backend import NUMPY
    from parakin.mechanisms.model import MechanismModel

    with pytest.raises(DescriptionError, match=r"limb 1: let u: 'd / rhoo': unknown name 'rhoo'"):
        MechanismModel(spec, NUMPY, dict(spec.defaults(), psi=0.1, theta=0.2, z=0.4, phi=-0.1, x=0.0, y=0.0))


def test_unknown_mechanism():
    with pytest.raises(DescriptionError, match="unknown mechanism 'hexaglide'"):  # 'delta' is a built-in now
        Mechanism("hexaglide")
