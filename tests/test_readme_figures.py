"""The documentation's operation counts are MANIFEST.json's (one source), and the AD baseline's are measured.

The counts were README.md's; they are on the Performance and Architecture pages now."""

from __future__ import annotations

import importlib.util
import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PERFORMANCE = " ".join((ROOT / "docs/performance.rst").read_text().split())
ARCHITECTURE = " ".join((ROOT / "docs/architecture.md").read_text().split())
MANIFEST = json.loads((ROOT / "generated/prs3/MANIFEST.json").read_text())


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("parakin_bench_run", ROOT / "benchmarks/run.py")
    module = importlib.util.module_from_spec(spec)
    environ = dict(os.environ)
    try:
        spec.loader.exec_module(module)  # it pins the thread counts in os.environ: restored below
    finally:
        os.environ.clear()
        os.environ.update(environ)
    return module


def test_quoted_sympy_op_counts_are_the_manifests():
    quoted = [q for text in (PERFORMANCE, ARCHITECTURE)
              for q in re.findall(r"``?(\w+)``?: (\d+) operations after CSE", text)]
    assert len(quoted) >= 2  # Performance and Architecture ("how it is built")
    for name, n in quoted:
        assert int(n) == MANIFEST["op_counts"][name], name


def test_quoted_casadi_instruction_counts_are_the_manifests_and_the_baselines(bench):
    """Ours from MANIFEST.json (written by derive); the AD baseline's recomputed here the way
    `make bench` builds it (CasADi AD of the closed-form IK, after casadi.cse)."""
    baseline = bench.baseline_functions()
    quoted = re.findall(r"``?(\w+)``?: (\d+) (?:CasADi instructions )?against (\d+)", PERFORMANCE)
    assert {name for name, _, _ in quoted} == {"inverse_acceleration", "inverse_velocity"}
    for name, ours, base in quoted:
        assert int(ours) == MANIFEST["casadi_instructions"][name], name
        assert int(ours) == bench.op_count(bench.ours_as_casadi(name)), name  # derive measures what bench does
        assert int(base) == bench.op_count(baseline[name]), name


def test_quoted_inverse_dynamics_counts_are_current(bench):
    """The Performance page's inverse-dynamics counts: all outputs and `force` alone in CasADi
    instructions (as bench counts them), against inverse_acceleration; SymPy's from MANIFEST.json."""
    m = re.search(r"(\d+) CasADi instructions for ``inverse_dynamics`` \((\d+) for ``force`` alone: ``constraint`` "
                  r"and ``power`` cost (\d+)\) against (\d+) for ``inverse_acceleration`` \(([\d.]+)x\); SymPy's "
                  r"count (\d+) against (\d+)", PERFORMANCE)
    total, force, rest, ia, ratio, sym, sym_ia = (float(x) for x in m.groups())
    assert total == bench.op_count(bench.ours_as_casadi("inverse_dynamics", ["force", "constraint", "power"]))
    assert force == bench.op_count(bench.ours_as_casadi("inverse_dynamics")) == MANIFEST["casadi_instructions"][
        "inverse_dynamics"]
    assert rest == total - force and ia == MANIFEST["casadi_instructions"]["inverse_acceleration"]
    assert ratio == pytest.approx(total / ia, abs=0.005)
    assert sym == MANIFEST["op_counts"]["inverse_dynamics"] and sym_ia == MANIFEST["op_counts"]["inverse_acceleration"]
