"""The default paths of the Delta, the Exechon-type head and the Tricept (parakin.analysis.default_paths):
exact derivatives (against central differences), inside each description's workspace box and
example joint limits, and `parakin simulate --mechanism NAME` runs them without --trajectory."""

from __future__ import annotations

import json

import numpy as np
import pytest

from parakin.analysis.default_paths import PATHS
from parakin.cli import main
from parakin.core.declared_workspace import workspace_warnings
from parakin.mechanism import get


@pytest.mark.parametrize("name", sorted(PATHS))
def test_rates_and_accelerations_are_the_derivatives(name):
    """Central differences with h = 1e-6 s: truncation h^2/6 |g'''| (<~ 1e-9 for these
    frequencies) plus rounding eps |g| / h (~1e-10); bound 1e-7 times the quantity's scale."""
    path = PATHS[name]
    t = np.linspace(0.01, path.duration - 0.01, 157)
    # the Delta turns at 0.4 s: there the jerk changes sign (each way is its own rest-to-rest law),
    # which a central difference of the rate straddling it would see as an O(h) error
    t = t[np.abs(t - 0.4) > 1e-3] if name == "delta" else t
    h = 1e-6
    g, gd, gdd = path.evaluate(t)
    gp, gdp, _ = path.evaluate(t + h)
    gm, gdm, _ = path.evaluate(t - h)
    np.testing.assert_allclose(gd, (gp - gm) / (2 * h), rtol=0, atol=1e-7 * max(1.0, np.abs(gd).max()))
    np.testing.assert_allclose(gdd, (gdp - gdm) / (2 * h), rtol=0, atol=1e-7 * max(1.0, np.abs(gdd).max()))


def test_the_delta_path_is_a_rest_to_rest_pick_and_place():
    g, gd, gdd = PATHS["delta"].evaluate(np.array([0.0, 0.4, 0.8]))
    np.testing.assert_allclose(g[[0, 2]], [[-0.10, -0.05, -0.50]] * 2, atol=1e-15)
    np.testing.assert_allclose(g[1], [0.10, 0.05, -0.50], atol=1e-15)
    np.testing.assert_allclose(gd, 0, atol=1e-14)  # at rest at both ends and at the turn
    np.testing.assert_allclose(gdd, 0, atol=1e-12)
    mid, _, _ = PATHS["delta"].evaluate(np.array([0.2]))
    assert mid[0, 2] == pytest.approx(-0.45, abs=1e-15)  # the 50 mm arch at half way


@pytest.mark.parametrize("name", sorted(PATHS))
def test_paths_stay_inside_the_workspace_box_and_the_limits(name):
    m = get(name)
    traj = PATHS[name].sample(dt=1e-3)
    assert workspace_warnings(m.spec, traj.g, "m", 1.0) == []
    res = m.joint_limits(traj.g)
    assert res.valid.all() and (res.margin > 0.05).all()  # at least 0.05 (m or rad) from every limit


def test_sample_refuses_a_bad_dt():
    with pytest.raises(ValueError, match="--dt"):
        PATHS["delta"].sample(dt=2.0)
    with pytest.raises(ValueError, match="--dt"):
        PATHS["delta"].sample(dt=0.0)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_simulate_runs_the_default_path(name, tmp_path, capsys):
    out = tmp_path / name
    assert main(["simulate", "--mechanism", name, "--dt", "0.004", "--no-plots", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "trajectory: default path" in text and "joint limits: smallest margin over the run" in text
    info = json.loads((out / "summary.json").read_text())
    assert info["samples_beyond_joint_limits"] == 0
    assert (out / "trajectory.csv").exists()
    # the motion law's options belong to --preset sprint-z3
    assert main(["simulate", "--mechanism", name, "--theta", "10", "--no-plots", "--out", str(tmp_path / "x")]) == 2
    assert "--theta apply to --preset sprint-z3 only" in capsys.readouterr().err
