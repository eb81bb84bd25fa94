"""A description that contradicts itself is refused (issue 11, item 4).

The flipped-axis variants are the built-in descriptions copied with the
actuated P axis written ``-u`` while the actuator is still the leg length:
every rate from the screws then has the wrong sign.  The check compares the
derivative of the actuator expression (finite differences of the closed
form) with the actuated joint's rate from the screws, J_a [J_v; J_w]; the
reported derivative is compared here with CasADi AD of the leg-length
inverse kinematics written independently in tests/_support.py.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from parakin.cli import app as cli
from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError, consistency, load
from parakin.runtime import evaluators as ev

NUMBER = r"(-?[0-9.]+(?:e[-+]?\d+)?)"


def _flipped(tmp_path, name):
    text = load(name).text
    assert text.count('axis = "u"') == 1  # the actuated P joint of the limb template
    path = tmp_path / f"{name}_flipped.toml"
    path.write_text(text.replace('axis = "u"', 'axis = "-u"'))
    return path


def _builtin_evaluate(name):
    spec = load(name)
    geo = tuple(spec.defaults()[p] for p in spec.parameter_names)
    return spec, lambda fn, g: ev.evaluate(fn, {"g": np.ascontiguousarray(g, dtype=float)}, geo, len(g), "numpy", name)


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_builtins_are_consistent(name):
    spec, evaluate = _builtin_evaluate(name)
    assert consistency.check(spec, evaluate) == consistency.POSES


def test_flipped_tricept_is_refused_at_derivation(tmp_path, fresh_cache):
    from _support import casadi_batch, leg_ik_casadi

    cache = tmp_path / "cache"
    ev.clear_caches()
    with pytest.raises(DescriptionError) as info:
        Mechanism(_flipped(tmp_path, "tricept"))
    msg = str(info.value)
    m = re.search(r"leg 1: actuated joint joints\[1\] \(P, axis '-u'\): dL/dtheta1 = " + NUMBER
                  + r" \(derivative of the actuator expression\) but the joint's rate from the screws, "
                  r"J_a \[J_v; J_w\], is " + NUMBER + r" at g = \(theta1 = 0, theta2 = 0, rho = 0\.6\)", msg)
    assert m, msg
    from_expression, from_screws = float(m.group(1)), float(m.group(2))
    # independent oracle: AD of |A_1 - B_1| at home along theta1
    _, q_dot, _ = leg_ik_casadi("tricept")
    ad = casadi_batch(q_dot, np.array([[0.0, 0.0, 0.6]]), np.array([[1.0, 0.0, 0.0]]), [0.1, 0.3])[0, 0]
    # the message prints 9 significant digits
    assert from_expression == pytest.approx(ad, rel=1e-8) and from_screws == pytest.approx(-ad, rel=1e-8)
    assert abs(ad) > 0.1
    # nothing left in the cache: the failed derivation is not kept
    assert not list(cache.rglob("MANIFEST.json"))
    ev.clear_caches()


@pytest.fixture(scope="module")
def flipped_rps3(tmp_path_factory):
    """A derivation of the flipped 3-RPS in a cache, made with the check switched off (as an
    older parakin would have cached it)."""
    root = tmp_path_factory.mktemp("flipped")
    mp = pytest.MonkeyPatch()
    mp.setenv("PARAKIN_CACHE_DIR", str(root / "cache"))
    path = _flipped(root, "rps3")
    with pytest.MonkeyPatch.context() as off:
        from parakin.derive.generate import generate

        from parakin.runtime import description_cache

        off.setattr(consistency, "check", lambda *a, **k: 0)
        # in this process, where the check is off (a user's derivation runs in a child process)
        off.setattr(description_cache, "derive_in_child", lambda spec, out, **k: generate(spec, out, lambda *a: None))
        ev.clear_caches()
        Mechanism(path)
    yield root, path
    ev.clear_caches()
    mp.undo()


def test_flipped_rps3_is_refused_when_loaded_from_the_cache(flipped_rps3):
    root, path = flipped_rps3
    assert list((root / "cache").rglob("MANIFEST.json"))  # cached: no new derivation
    with pytest.raises(DescriptionError, match=r"rps3_flipped\.toml: limb 1: actuated joint joints\[1\] "
                       r"\(P, axis '-u'\): drho/dtheta = -0\.0590\d+ \(derivative of the actuator expression\) but the joint's rate from the screws"):
        Mechanism(path)


def test_simulate_refuses_results_that_fail_verification(flipped_rps3, monkeypatch, capsys):
    root, path = flipped_rps3
    monkeypatch.setattr(consistency, "check", lambda *a, **k: 0)  # let the contradiction through to simulate
    out = root / "out"
    args = ["simulate", "--mechanism", str(path), "--theta", "20", "--z", "0.3", "--no-plots", "--out", str(out)]
    assert cli.main(args) == 1
    # (the first run in the fixture's fresh cache announces its C kernels, one line each: backend 'auto')
    err = "".join(ln for ln in capsys.readouterr().err.splitlines(True) if not ln.startswith("compiling C kernels"))
    assert err.count("\n") == 1, err
    m = re.match(r"parakin simulate: error: verification failed: q_dot deviates from automatic differentiation "
                 r"of the closed-form inverse kinematics by " + NUMBER + r" relative \(tolerance 1e-06\); "
                 r"nothing written", err)
    assert m, err
    assert float(m.group(1)) == pytest.approx(2.0, rel=1e-9)  # -q_dot against q_dot: |2 q_dot| / |q_dot|
    assert not out.exists()
    assert cli.main(args + ["--allow-invalid"]) == 0
    summary = (out / "summary.txt").read_text()
    assert "WARNING: verification failed (tolerance 1e-06 relative): q_dot 2" in summary
    info = json.loads((out / "summary.json").read_text())
    assert {v["quantity"] for v in info["verification"] if v["relative"] > 1e-6} >= {"q_dot", "q_ddot"}


def test_consistent_simulation_still_exits_0(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["simulate", "--mechanism", "rps3", "--theta", "20", "--z", "0.3", "--no-plots",
                     "--out", str(out)]) == 0
    assert (out / "trajectory.csv").exists()


def test_wrong_transmission_is_refused(tmp_path, fresh_cache):
    """The 3-PRS's transmission is s1.s3 = s3z, the cosine between the actuation wrench (force
    along the rod) and the slider's twist; a sign flip would call every pose singular."""
    text = load("prs3").text
    assert text.count('transmission = "s3z"') == 1
    path = tmp_path / "prs3_t.toml"
    path.write_text(text.replace('transmission = "s3z"', 'transmission = "-s3z"'))
    ev.clear_caches()
    with pytest.raises(DescriptionError) as info:
        Mechanism(path)
    m = re.search(r"limb 1: actuated joint joints\[0\] \(P, axis 's1'\): transmission '-s3z' = " + NUMBER
                  + r" but the cosine between its actuation wrench and its twist is " + NUMBER, str(info.value))
    assert m, str(info.value)
    # at home (theta = 0, z = 0.645) every rod leans by (b - a) / l3 = 0.0625 / 0.54 off the slider axis
    s3z = np.sqrt(1 - (0.0625 / 0.54) ** 2)
    assert float(m.group(1)) == pytest.approx(-s3z, rel=1e-8) and float(m.group(2)) == pytest.approx(s3z, rel=1e-8)
    ev.clear_caches()


def test_flipped_reach_is_refused():
    """reach = -(1 - s3x^2 - s3y^2), as the generated evaluators of such a description return it."""
    spec, evaluate = _builtin_evaluate("prs3")

    def flipped(fn, g):
        out = evaluate(fn, g)
        if "reach" in out:
            out["reach"] = -out["reach"]
        return out

    with pytest.raises(DescriptionError, match=r"limb 1: reach '1 - s3x\*\*2 - s3y\*\*2' = -0\.98\d+ <= 0 at the home "
                       r"pose \(psi = 0, theta = 0, z = 0\.645\), where its actuator expression is real"):
        consistency.check(spec, flipped)


def test_constrained_coordinates_that_miss_the_constraints_are_refused():
    """Generated constrained coordinates (phi, x, y) off the constraint dot(A, s2) = 0, as a stale
    [pose.solution] would give them."""
    spec, evaluate = _builtin_evaluate("rps3")

    def shifted(fn, g):
        out = evaluate(fn, g)
        if fn == "pose":
            out["constrained"] = out["constrained"] + np.array([0.0, 1e-3, 0.0])  # x off by 1 mm
        return out

    with pytest.raises(DescriptionError, match=r"limb 1: constraint 'dot\(A, s2\)' = -?0\.000\d+, not 0, at g = "
                       r"\(psi = 0, theta = 0, z = 0\.45\) with the constrained coordinates of the solved "
                       r"constraints \(phi = 0, x = 0\.001, y = 0\)"):
        consistency.check(spec, shifted)


def test_a_user_file_named_like_a_builtin_is_not_the_builtin(tmp_path, monkeypatch, fresh_cache):
    """A file ./rps3.toml whose text differs from the packaged one must not run the
    built-in evaluators (they were derived from another description)."""
    from parakin.mechanisms import load

    text = load("rps3").text.replace("default = 0.120", "default = 0.130", 1)
    assert text != load("rps3").text
    (tmp_path / "rps3.toml").write_text(text)
    monkeypatch.chdir(tmp_path)
    from parakin.runtime import evaluators as ev

    ev.clear_caches()
    try:
        m = Mechanism("rps3.toml")
        assert m.key != "rps3"  # derived into the cache from the file's own text
        assert Mechanism("rps3").key == "rps3"  # the name still means the packaged description
    finally:
        ev.clear_caches()
