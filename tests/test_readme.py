"""README.md stays true: its code runs, its numbers are what the code computes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.cli.simulate import _peaks
from parakin.runtime import evaluators as ev

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_shows_the_two_commands():
    assert "make run" in README and "make test" in README


@pytest.mark.parametrize("k", range(len(re.findall(r"```python\n", README))))
def test_python_examples_run(k):
    block = re.findall(r"```python\n(.*?)```", README, re.S)[k]
    namespace = {}
    if k > 0:  # later examples continue the first one
        exec(re.findall(r"```python\n(.*?)```", README, re.S)[0], namespace)
    exec(block, namespace)


def test_peak_table_is_current():
    tr = SPRINT_Z3_MOTION.sample()
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    peaks = {p["quantity"]: p for p in _peaks(tr.t, m, 1.0, "m")}
    rows = re.findall(r"^\s+(\|\w+\|)\s+([\d.e+-]+)\s+\S+\s+([\d.]+)$", README, re.M)
    assert len(rows) == 10
    for name, value, t in rows:
        assert float(value) == pytest.approx(peaks[name]["peak"], rel=5e-6), name  # 6 printed digits
        assert float(t) == pytest.approx(peaks[name]["t"], abs=5e-5), name


def test_phase_table_is_current():
    for name in ("T", "t1", "t2", "t3"):
        value = re.search(rf"^\s+{name}\s+([\d.]+)\s+[\d.]+$", README, re.M).group(1)
        assert float(value) == pytest.approx(getattr(SPRINT_Z3_MOTION, name), abs=5e-7)


def test_op_count_quoted_in_readme_is_current():
    n = int(re.search(r"`inverse_acceleration`: (\d+) operations", README).group(1))
    assert n == ev.manifest()["op_counts"]["inverse_acceleration"]
