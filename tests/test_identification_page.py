"""docs/identification.md: its Python blocks run as printed (in order, in one namespace) and
print what the page says; the counts in its table are the base_parameters counts."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "identification.md"


def test_the_page_s_python_runs_and_prints_what_it_says(tmp_path, monkeypatch):
    pytest.importorskip("cvxpy")
    blocks = re.findall(r"^```python\n(.*?)^```", PAGE.read_text(), re.M | re.S)
    assert len(blocks) == 3
    monkeypatch.chdir(tmp_path)  # the page writes excite.csv and identified.toml
    out = io.StringIO()
    scope: dict = {}
    with contextlib.redirect_stdout(out):
        for code in blocks:
            exec(compile(code, str(PAGE), "exec"), scope)  # the page's own text, in this repository
    printed = out.getvalue().splitlines()
    assert printed[:2] == ["19", "True"]
    total = eval(printed[2])  # the list of base parameters starting with a mass: the total mass
    assert len(total) == 1 and total[0].count("m_") == 7 and "+" in total[0]
    assert printed[3:] == ["True", "True"]
    assert (tmp_path / "excite.csv").is_file() and (tmp_path / "identified.toml").is_file()


def test_the_table_s_counts_are_the_computed_ones():
    import parakin
    from parakin.identification.base import base_parameters

    rows = re.findall(r"^\| (\w+)[^|]*\| (\d+) \| (\d+) \| (\d+) \|$", PAGE.read_text(), re.M)
    assert len(rows) == 5
    gaps = {}
    for name, bodies, standard, count in rows:
        mech = parakin.get(name)
        assert (len(mech.body_names), 10 * len(mech.body_names)) == (int(bodies), int(standard))
        base = base_parameters(mech, samples=60)
        assert base.count == int(count)
        gaps[name] = base.gap
    # the stated range of the rank gap: its ends are these samples' smallest and largest within a
    # factor of 2 (the gap moves by 1.5x between sample sets, measured), on the mechanisms named
    lo, lo_name, hi, hi_name = re.search(r"measured from (\S+)\s+\((\w+)\) to (\S+) \((\w+)\)", PAGE.read_text()).groups()
    assert min(gaps, key=gaps.get) == lo_name and max(gaps, key=gaps.get) == hi_name
    assert float(lo) / 2 <= gaps[lo_name] <= 2 * float(lo) and float(hi) / 2 <= gaps[hi_name] <= 2 * float(hi), gaps
