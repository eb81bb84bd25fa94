"""One table of evaluators (parakin.formulas.evaluators) read by derive/ and the runtime."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from parakin.core.evaluator_table import EVALUATORS as METHODS
from parakin.formulas.evaluators import DIAGNOSTICS, EVALUATORS, check_ports
from parakin.mechanisms import BUILTIN

ROOT = Path(__file__).resolve().parents[1]


def test_every_method_calls_an_evaluator_of_the_table_for_outputs_it_has():
    for method, entry in METHODS.items():
        spec = EVALUATORS[entry.evaluator]
        assert set(entry.outputs) <= set(spec.outputs + spec.optional), method


@pytest.mark.parametrize("name", BUILTIN)
def test_every_generated_signature_is_the_tables(name):
    """What derive/ wrote for each built-in (MANIFEST.json) has the table's ports in the table's
    order, and every evaluator of the table was generated (the built-ins all have bodies and limits)."""
    sigs = json.loads((ROOT / "generated" / name / "MANIFEST.json").read_text())["signatures"]
    for evaluator, sig in sigs.items():
        check_ports(evaluator, [i for i, _ in sig["inputs"]], [o for o, _ in sig["outputs"]])
    assert set(sigs) == set(EVALUATORS)


def test_check_ports_refuses_what_the_table_does_not_say():
    check_ports("jacobian", ["g", "geometry"], ["J", "min_transmission"])
    with pytest.raises(ValueError, match="not in parakin.formulas.evaluators"):
        check_ports("jacobean", ["g", "geometry"], ["J"])
    with pytest.raises(ValueError, match="inputs"):
        check_ports("jacobian", ["geometry", "g"], ["J"])
    with pytest.raises(ValueError, match="outputs"):
        check_ports("jacobian", ["g", "geometry"], ["min_transmission", "J"])
    with pytest.raises(ValueError, match="outputs"):  # diagnostics out of order
        check_ports("hessian", ["g", "geometry"], ["H", "pivot_ratio", "min_transmission"])
    with pytest.raises(ValueError, match="outputs"):  # an output the table does not know
        check_ports("twist", ["g", "g_dot", "geometry"], ["twist", "extra"])
    assert DIAGNOSTICS == ("min_reach", "min_transmission", "pivot_ratio")
