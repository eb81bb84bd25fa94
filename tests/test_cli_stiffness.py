"""``parakin stiffness``: its numbers are the API's, in the units the options say; errors are one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import parakin
from parakin.cli import main


def _json(capsys, argv):
    assert main(["stiffness", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_is_the_api_in_si_units(capsys):
    out = _json(capsys, ["--preset", "sprint-z3", "--pose", "-30,40,645", "--length-unit", "mm",
                         "--tool-force", "300,0,-500"])
    m = parakin.get("prs3")
    g = np.array([math.radians(-30), math.radians(40), 0.645])
    np.testing.assert_allclose(out["pose"], g, rtol=1e-15)
    np.testing.assert_allclose(out["K"], m.stiffness(g), rtol=1e-12)
    tip = [0, 0, 0.2]  # the Sprint Z3's tool tip, the default --tool-point
    d = m.deflection(g, [300, 0, -500, 0, 0, 0], point=tip, axes="tool")
    np.testing.assert_allclose(out["deflection"]["dr_m"] + out["deflection"]["dphi_rad"], d, rtol=1e-12)
    np.testing.assert_allclose(out["frequencies_Hz"], m.natural_frequencies(g), rtol=1e-12)
    with_limbs = _json(capsys, ["--pose", "-30,40,645", "--length-unit", "mm", "--limbs"])["frequencies_Hz"]
    np.testing.assert_allclose(with_limbs, m.natural_frequencies(g, limbs=True), rtol=1e-12)
    # the principal translational stiffnesses are the extremes of the directional ones at the tip
    s = m.stiffness_measures(g, point=tip)
    assert out["principal_translational"]["stiffness"][0] == pytest.approx(s["min_translational"], rel=1e-12)


def test_text_output_names_units(capsys):
    assert main(["stiffness", "--pose", "0,0,0.645", "--tool-force", "0,0,-500", "--modes"]) == 0
    text = capsys.readouterr().out
    for words in ("(dr [m]; dphi [rad]) -> (f [N]; m [N m])", "principal translational stiffnesses [N/m]",
                  "natural frequencies", "mode 6", "deflection under the tool force"):
        assert words in text


@pytest.mark.parametrize(("argv", "match"), [
    (["--pose", "0,0"], "--pose needs 3 values"),
    (["--pose", "0,0,0.645", "--tool-force", "1,2"], "--tool-force needs 3 values"),
    (["--pose", "0,0,0.645", "--compliance", "/nonexistent/c.toml"], "compliance file"),
    (["--pose", "0,0,5"], "joint limit"),
    (["--mechanism", "delta", "--preset", "sprint-z3", "--pose", "0,0,0.6"], "leave out --mechanism"),
    # beyond a 1000 t press the linear deflection overflowed to NaN, written into --json (a reviewer's find)
    (["--pose", "0,0,0.645", "--tool-force", "1e308,1e308,-1e308"], "--tool-force: wrench force"),
    (["--pose", "0,0,0.645", "--tool-point", "1e300,0,0"], "--tool-point: point"),
])
def test_bad_input_is_one_line_exit_2(capsys, argv, match):
    assert main(["stiffness", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("parakin stiffness: error: ") and match in err


def _path_file(tmp_path):
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION

    tr = SPRINT_Z3_MOTION.sample(dt=0.05)
    path = tmp_path / "path.csv"
    rows = ["t,psi,theta,z,psi_dot,theta_dot,z_dot,psi_ddot,theta_ddot,z_ddot"]
    mm = np.array([1, 1, 1e3])  # the file in --length-unit mm
    rows += [",".join(repr(float(v)) for v in (t, *g * mm, *gd * mm, *gdd * mm))
             for t, g, gd, gdd in zip(tr.t, tr.g, tr.g_dot, tr.g_ddot, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return tr, path


def _simulate(tmp_path, *options):
    tr, path = _path_file(tmp_path)
    out = tmp_path / "o"
    assert main(["simulate", "--trajectory", str(path), "--out", str(out), "--no-plots", "--quiet",
                 "--length-unit", "mm", *options]) == 0
    lines = (out / "trajectory.csv").read_text().splitlines()
    header = lines[0].split(",")
    return tr, out, header, np.array([[float(v) for v in row.split(",")] for row in lines[1:]])


def test_simulate_adds_the_tool_deflection_along_the_path(tmp_path):
    tr, out, header, data = _simulate(tmp_path, "--tool-force", "300,-200,-500")
    cols = [header.index(f"tool_d{c}[mm]") for c in "xyz"]
    d = parakin.get("prs3").deflection(tr.g, [300, -200, -500, 0, 0, 0], point=[0, 0, 0.2])
    np.testing.assert_allclose(data[:, cols], d[:, :3] * 1e3, rtol=1e-12, atol=1e-15)  # written with 17 digits
    summary = json.loads((out / "summary.json").read_text())
    peak = summary["tool_deflection"]["peaks"][0]
    assert peak["quantity"] == "|dr|" and peak["peak_abs_m"] == pytest.approx(np.linalg.norm(d[:, :3], axis=1).max())
    assert "tool-point deflection" in (out / "summary.txt").read_text()


def test_simulate_tool_deflection_takes_compliance_overrides(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("actuator = 5.0e7\n")
    tr, _, header, data = _simulate(tmp_path, "--tool-force", "0,0,-500", "--compliance", str(path))
    d = parakin.get("prs3").deflection(tr.g, [0, 0, -500, 0, 0, 0], point=[0, 0, 0.2], compliance={"actuator": 5e7})
    np.testing.assert_allclose(data[:, header.index("tool_dz[mm]")], d[:, 2] * 1e3, rtol=1e-12)
    assert main(["simulate", "--compliance", str(path), "--out", str(tmp_path / "x"), "--no-plots"]) == 2


def test_simulate_takes_the_tool_force_on_tool_axes(tmp_path):
    """--tool-force-axes tool: the force turns with the spindle, R(g) f on base axes, in the dynamics
    and the deflection alike."""
    tr, out, header, data = _simulate(tmp_path, "--tool-force", "0,0,-500", "--tool-force-axes", "tool")
    m = parakin.get("prs3")
    _, R = m.pose(tr.g)
    f = np.einsum("nij,j->ni", R, [0.0, 0.0, -500.0])
    d = m.deflection(tr.g, np.c_[f, np.zeros((len(f), 3))], point=[0, 0, 0.2])
    cols = [header.index(f"tool_d{c}[mm]") for c in "xyz"]
    np.testing.assert_allclose(data[:, cols], d[:, :3] * 1e3, rtol=1e-12, atol=1e-15)
    w = m.wrench_at_point(f, [0, 0, 0.2], g=tr.g)
    force = m.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot, wrench=w).force
    np.testing.assert_allclose(data[:, [header.index(f"f{i}[N]") for i in (1, 2, 3)]], force, rtol=1e-12)
    assert json.loads((out / "summary.json").read_text())["dynamics"]["tool_force_axes"] == "tool"


def test_the_api_refuses_a_load_beyond_the_plausible_ranges():
    m = parakin.get("prs3")
    with pytest.raises(ValueError, match="deflection: wrench force"):
        m.deflection([0.0, 0.0, 0.645], [1e308, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="deflection: point"):
        m.deflection([0.0, 0.0, 0.645], [0, 0, -500.0, 0, 0, 0], point=[100.0, 0, 0])
    with pytest.raises(ValueError, match="stiffness: wrench moment"):
        m.stiffness([0.0, 0.0, 0.645], wrench=[0, 0, 0, 0, 0, 1e12])
