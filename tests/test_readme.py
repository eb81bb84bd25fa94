"""README.md and the documentation pages stay true: their code runs, their numbers are what the code computes.

README.md is the front page (at most 10 KB); the manual is docs/.  The code blocks of both run
here (docs/controllers.rst and docs/description-format.md have tests of their own), the tables
of `make run` they quote are what the code computes, and the figures README.md quotes from the
manual are the manual's (tests/test_dynamics.py, test_cli_dynamics.py, test_retime.py and
test_workspace.py check those against the code).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.cli.simulate import _peaks
from parakin.runtime import evaluators as ev

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = (ROOT / "README.md").read_text()
# the tutorial quotes `make run`'s summary.txt (tests/test_cli.py: it is what make run prints)
SUMMARY = (DOCS / "summary.txt").read_text()
# pages whose Python code runs here, each block after the ones before it on the page
CODE_PAGES = ["getting-started.rst", "tutorial.rst", "mechanisms.md", "dynamics.md", "retiming.md", "jerk.md",
              "control.md", "workspace.md", "stiffness.md"]


def python_blocks(text: str) -> list[str]:
    """The Python code of a page: Markdown fences and reST ``.. code-block:: python`` bodies."""
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)
    for m in re.finditer(r"^\.\. code-block:: python\n\n((?:(?:   .*)?\n)+)", text, re.M):
        blocks.append("\n".join(line[3:] for line in m.group(1).splitlines()))
    return blocks


def flat(text: str) -> str:
    return " ".join(text.split())


def test_readme_shows_the_two_commands():
    # CI runs the test command the README gives
    assert re.search(r"^    make run\b", README, re.M) and re.search(r"^    make test\b", README, re.M)


def test_readme_is_a_front_page():
    assert len(README.encode()) <= 10 * 1024
    for section in ("## Features", "## Install", "## Quick start", "## How it is built", "## Documentation",
                    "## Citing"):
        assert section in README, section
    # every page the README links to exists
    links = re.findall(r"\]\(((?:docs/)?[\w./-]+\.(?:rst|md))\)", README)
    assert len(links) >= 10
    for link in links:
        assert (ROOT / link).is_file(), link


@pytest.mark.parametrize("k", range(len(python_blocks(README))))
def test_readme_python_examples_run(k):
    blocks = python_blocks(README)
    namespace = {}
    if k > 0:  # later examples continue the first one
        exec(blocks[0], namespace)
    exec(compile(blocks[k], f"README.md, Python block {k}", "exec"), namespace)


@pytest.mark.parametrize("page", CODE_PAGES)
def test_docs_python_examples_run(page):
    blocks = python_blocks((DOCS / page).read_text())
    assert blocks, page
    namespace = {}
    for k, block in enumerate(blocks):  # a page reads top to bottom: each block continues the ones before
        exec(compile(block, f"docs/{page}, Python block {k}", "exec"), namespace)


def _peak_rows(text):
    return re.findall(r"^\s*(\|\w+\|)\s+([\d.e+-]+)\s+\S+\s+([\d.]+)$", text, re.M)


def test_peak_table_is_current():
    tr = SPRINT_Z3_MOTION.sample()
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    peaks = {p["quantity"]: p for p in _peaks(tr.t, m, 1.0, "m")}
    for text, n in ((SUMMARY, 10), (README, 3)):  # the tutorial's whole table, the README's three rows
        rows = _peak_rows(text)
        assert len(rows) == n
        for name, value, t in rows:
            assert float(value) == pytest.approx(peaks[name]["peak"], rel=5e-6), name  # 6 printed digits
            assert float(t) == pytest.approx(peaks[name]["t"], abs=5e-5), name
    assert set(_peak_rows(README)) <= set(_peak_rows(SUMMARY))


def test_phase_table_is_current():
    for text in (README, SUMMARY):
        for name in ("T", "t1", "t2", "t3"):
            value = re.search(rf"^\s+{name}\s+([\d.]+)\s+[\d.]+$", text, re.M).group(1)
            assert float(value) == pytest.approx(getattr(SPRINT_Z3_MOTION, name), abs=5e-7)


def test_op_count_quoted_in_the_docs_is_current():
    for page in ("architecture.md", "performance.rst"):
        n = int(re.search(r"``?inverse_acceleration``?: (\d+) operations", (DOCS / page).read_text()).group(1))
        assert n == ev.manifest()["op_counts"]["inverse_acceleration"], page


def test_readme_toml_is_a_limb_of_the_built_in_3rps():
    (block,) = re.findall(r"^```toml\n(.*?)^```", README, re.M | re.S)
    assert len(block.splitlines()) <= 16
    (limb,) = tomllib.loads(block)["limbs"]
    builtin = tomllib.loads((ROOT / "src/parakin/mechanisms/rps3.toml").read_text())["limbs"][0]
    for key, value in limb.items():
        assert value == builtin[key], key
    # left out: the default, the dynamics, the limits, the elastostatics
    assert set(builtin) - set(limb) <= {"reference", "bodies", "limits", "compliance"}
    assert builtin.get("reference", "A") == "A"  # the default: the last joint's point


# the make-run tables the README's quick start quotes are the dynamics page's (which
# tests/test_cli_dynamics.py checks against simulate)
QUOTED = [
    ("dynamics.md", r"f\d +[\d.]+ N +[\d.]+ +[\d.]+ N +[\d.]+ +[\d.]+"),
    ("dynamics.md", r"m\d +[\d.]+ +[\d.]+ +[\d.]+ +[\d.]+ +[\d.]+"),
]


@pytest.mark.parametrize("page, pattern", QUOTED)
def test_readme_quotes_the_manual(page, pattern):
    ours = re.findall(pattern, flat(README))
    assert ours, pattern
    manual = re.findall(pattern, flat((DOCS / page).read_text()))
    assert set(ours) <= set(manual), (page, set(ours) - set(manual))


