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
])
def test_bad_input_is_one_line_exit_2(capsys, argv, match):
    assert main(["stiffness", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("parakin stiffness: error: ") and match in err
