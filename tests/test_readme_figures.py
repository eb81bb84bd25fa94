"""README's operation counts are MANIFEST.json's (one source), and the AD baseline's are measured."""

from __future__ import annotations

import importlib.util
import json
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MANIFEST = json.loads((ROOT / "generated/prs3/MANIFEST.json").read_text())


def test_quoted_sympy_op_counts_are_the_manifests():
    quoted = re.findall(r"`(\w+)`: (\d+) operations after CSE", README)
    assert len(quoted) >= 2  # Performance and How it is built
    for name, n in quoted:
        assert int(n) == MANIFEST["op_counts"][name], name


def test_quoted_casadi_instruction_counts_are_the_manifests_and_the_baselines():
    """Ours from MANIFEST.json (written by derive); the AD baseline's recomputed here the way
    `make bench` builds it (CasADi AD of the closed-form IK, after casadi.cse)."""
    spec = importlib.util.spec_from_file_location("parakin_bench_run", ROOT / "benchmarks/run.py")
    bench = importlib.util.module_from_spec(spec)
    environ = dict(os.environ)
    try:
        spec.loader.exec_module(bench)  # it pins the thread counts in os.environ: restored below
    finally:
        os.environ.clear()
        os.environ.update(environ)
    baseline = bench.baseline_functions()
    quoted = re.findall(r"`(\w+)`: (\d+) (?:CasADi instructions )?against (\d+)", README)
    assert {name for name, _, _ in quoted} == {"inverse_acceleration", "inverse_velocity"}
    for name, ours, base in quoted:
        assert int(ours) == MANIFEST["casadi_instructions"][name], name
        assert int(ours) == bench.op_count(bench.ours_as_casadi(name)), name  # derive measures what bench does
        assert int(base) == bench.op_count(baseline[name]), name
