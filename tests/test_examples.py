"""Every script in examples/ runs (small sizes via PARAKIN_EXAMPLE_SMALL) and says what it should."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(name, *args, cwd):
    env = dict(os.environ, PARAKIN_EXAMPLE_SMALL="1", MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_every_example_is_tested():
    tested = {"workspace_map.py", "custom_mechanism.py", "motor_sizing.py", "control_loop.py",
              "read_trajectory_mm.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_workspace_map_writes_a_figure(tmp_path):
    pytest.importorskip("matplotlib")
    out = run("workspace_map.py", tmp_path / "map.png", cwd=tmp_path)
    png = (tmp_path / "map.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000
    # the unit-scaled J of the Sprint Z3 is well conditioned near theta = 0 (condition >= 1 by definition)
    median = float(out.split("median condition number ")[1].split(",")[0])
    assert 1.0 <= median < 100.0


def test_custom_mechanism_from_a_description_file(tmp_path):
    pytest.importorskip("sympy")
    out = run("custom_mechanism.py", cwd=tmp_path)
    assert "coordinates ('psi', 'theta', 'z')" in out


def test_motor_sizing_prints_a_row_per_motor(tmp_path):
    out = run("motor_sizing.py", cwd=tmp_path)
    rows = [line.split() for line in out.splitlines() if line.startswith("q")]
    assert [r[0] for r in rows] == ["q1", "q2", "q3"]
    for r in rows:
        peak, rms, speed = float(r[1]), float(r[2]), float(r[3])
        assert 0 < rms <= peak
        # the peak slider speed along the paper's law is 0.236594 m/s (README, Fig. 4a), printed to
        # 4 decimals; the coarse 20 ms step of the small run can only miss the peak from below
        assert 0.23 < speed <= 0.23665


def test_control_loop_runs(tmp_path):
    assert "50 cycles" in run("control_loop.py", cwd=tmp_path)


def test_read_trajectory_in_mm(tmp_path):
    out = run("read_trajectory_mm.py", cwd=tmp_path)
    # the sample file's z runs 640..650 mm: read as metres
    assert "201 samples over 2.000 s; z from 0.6400 to 0.6500 m" in out
