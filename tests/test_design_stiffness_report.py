"""The design report of a stiffness (and frequency) objective states the stiffness itself, in N/m and
N m/rad (and the lowest frequency in Hz), before and after, not only the dimensionless objective: the
numbers are Mechanism.stiffness_measures / natural_frequencies at the two geometries, computed here."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("casadi")

from parakin.design import synthesize  # noqa: E402

SPEC = {"mechanism": "prs3", "variables": {"b": [0.20, 0.40], "l3": [0.45, 0.65]},
        "task": {"points": [[0.0, 0.0, 0.6], [0.03, -0.05, 0.62]]},
        "objectives": [{"name": "stiffness"}, {"name": "frequency", "weight": 0.5}],
        "constraints": {"joint_limits": False}, "solver": {"starts": 2}}


@pytest.fixture(scope="module")
def result():
    return synthesize(SPEC, progress=False)


def test_the_report_gives_the_stiffness_in_n_per_m_before_and_after(result):
    mech, samples, text = result.mechanism, result.samples, result.text()
    assert "stiffness at the task samples" in text
    for label, ev in (("before", result.before), ("after", result.after)):
        exact = mech.stiffness_measures(samples, geometry=ev.geometry)
        freq = mech.natural_frequencies(samples, geometry=ev.geometry)[:, 0]
        for key, unit, values in (("min_translational", "N/m", exact["min_translational"]),
                                  ("min_rotational", "N m/rad", exact["min_rotational"]),
                                  ("tool_lateral", "N/m", exact["tool_lateral"]),
                                  ("lowest_frequency", "Hz", freq)):
            e = ev.elastics[key]
            assert e["unit"] == unit, label
            assert e["worst"] == pytest.approx(values.min(), rel=1e-12) and e["mean"] == pytest.approx(values.mean(),
                                                                                                       rel=1e-12)
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("min_translational [N/m]"))
    printed = [float(v) for v in re.findall(r"[\d.]+(?:e[+-]\d+)?", line.split("): ")[1])]  # worst / mean -> worst / mean
    b, a = result.before.elastics["min_translational"], result.after.elastics["min_translational"]
    np.testing.assert_allclose(printed, [b["worst"], b["mean"], a["worst"], a["mean"]], rtol=5e-4)  # 4 digits
    assert a["worst"] > b["worst"]  # what the objective bought, in N/m


def test_a_design_without_a_stiffness_objective_reports_none(result):
    spec = {**SPEC, "objectives": [{"name": "condition"}], "solver": {"starts": 1}}
    other = synthesize(spec, progress=False)
    assert other.after.elastics == {} and "stiffness at the task samples" not in other.text()


def test_parakin_design_writes_the_stiffness_into_summary_json(tmp_path, capsys, result):
    import json

    from parakin.cli import main

    spec = tmp_path / "stiff.toml"
    spec.write_text('mechanism = "prs3"\n[variables]\nb = [0.20, 0.40]\nl3 = [0.45, 0.65]\n'
                    '[task]\npoints = [[0.0, 0.0, 0.6], [0.03, -0.05, 0.62]]\n'
                    '[[objectives]]\nname = "stiffness"\n[[objectives]]\nname = "frequency"\nweight = 0.5\n'
                    '[constraints]\njoint_limits = false\n[solver]\nstarts = 2\n')
    assert main(["design", str(spec), "--no-plots", "--quiet", "--out", str(tmp_path / "d")]) == 0
    info = json.loads((tmp_path / "d" / "summary.json").read_text())
    after = info["elastics"]["after"]["min_translational"]
    assert after["unit"] == "N/m" and after["worst"] == pytest.approx(result.after.elastics["min_translational"]["worst"],
                                                                      rel=1e-9)
    assert "min_translational [N/m]" in capsys.readouterr().out


def test_the_design_page_quotes_these_figures(result):
    from pathlib import Path

    page = " ".join((Path(__file__).resolve().parents[1] / "docs" / "design.md").read_text().split())
    m = re.search(r"smallest translational stiffness rises from ([\d.e+-]+) to ([\d.e+-]+) N/m and the lowest "
                  r"frequency from ([\d.]+) to ([\d.]+) Hz", page)
    quoted = [float(v) for v in m.groups()]
    e0, e1 = result.before.elastics, result.after.elastics
    np.testing.assert_allclose(quoted, [e0["min_translational"]["worst"], e1["min_translational"]["worst"],
                                        e0["lowest_frequency"]["worst"], e1["lowest_frequency"]["worst"]], rtol=5e-4)
