"""The documentation site builds with warnings as errors (what `make docs` runs), and its pages
keep what the site promises: every page, the API of the new module paths, sidebars that are not
empty, code that fits the column, no internal issue numbers, the examples with their output."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from html import unescape as html_unescape
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
# the pages of the user guide and the reference (docs/*.rst, docs/*.md)
PAGES = ["index", "getting-started", "tutorial", "examples", "mechanisms", "dynamics", "identification", "retiming",
         "jerk", "control", "workspace", "stiffness", "design", "errors", "controllers", "mujoco", "show",
         "description-format", "paper-map", "conventions", "architecture", "cli",
         "performance", "changelog"]
# modules the API reference documents (the 0.4 paths), and the 0.3 aliases it must not list
API = ["parakin.mechanism", "parakin.prs3", "parakin.bound", "parakin.errors", "parakin.results",
       "parakin.progress", "parakin.analysis.trajectory", "parakin.analysis.retime", "parakin.analysis.workspace",
       "parakin.analysis.verification", "parakin.kinematics.inverse", "parakin.kinematics.forward",
       "parakin.kinematics.newton", "parakin.kinematics.conditioning", "parakin.dynamics.methods",
       "parakin.dynamics.evaluator_inputs", "parakin.dynamics.inertia", "parakin.dynamics.motor",
       "parakin.screws.screw", "parakin.screws.limb", "parakin.screws.parallel", "parakin.export.c_library",
       "parakin.cli", "parakin.core.evaluator_table", "parakin.runtime.evaluators", "parakin.mechanisms.spec",
       "parakin.mechanisms.resource_limits"]
DEPRECATED = ["parakin.trajectory", "parakin.workspace", "parakin.conditioning", "parakin.screw", "parakin.limb",
              "parakin.parallel", "parakin.retime"]
WIDTH = 90  # characters of code a page's column shows at 1280 px without clipping (measured: ~105)


def _source(page: str) -> Path:
    return next(p for p in (DOCS / f"{page}.rst", DOCS / f"{page}.md") if p.is_file())


def _code_lines(text: str):
    """(line, in a wrapping block) for every line of every code block of a page."""
    for m in re.finditer(r"^```(\{code-block\} )?\w*\n((?::\w+:[^\n]*\n)*)(.*?)^```", text, re.M | re.S):
        for line in m.group(3).splitlines():
            yield line, ":class: wrap" in m.group(2)
    for m in re.finditer(r"^\.\. code-block:: \w+\n((?:   :\w+:.*\n)*)\n((?:(?:   .*)?\n)+)", text, re.M):
        for line in m.group(2).splitlines():
            yield line[3:], ":class: wrap" in m.group(1)


@pytest.mark.parametrize("page", PAGES)
def test_code_fits_the_page(page):
    """Code blocks are not cut off on the right: lines fit the column (or the block wraps)."""
    long = [line for line, wraps in _code_lines(_source(page).read_text()) if len(line) > WIDTH and not wraps]
    assert not long, long


@pytest.mark.parametrize("path", ["README.md"] + [f"docs/{_source(p).name}" for p in PAGES])
def test_no_internal_issue_numbers(path):
    text = (ROOT / path).read_text()
    assert not re.search(r"\bissues? \d+|#\d{2,}\b", text, re.I), path


def test_every_page_is_in_the_toctree():
    index = (DOCS / "index.rst").read_text()
    for page in PAGES[1:]:
        assert re.search(rf"^   (?:.*<)?{re.escape(page)}>?$", index, re.M), page


def test_examples_page_describes_every_example_and_ships_them():
    text = (DOCS / "examples.rst").read_text()
    scripts = sorted(p.name for p in (ROOT / "examples").glob("*.py"))
    for name in scripts:
        section = re.search(rf"^[^\n]*``{re.escape(name)}``\n-+\n\n(.*?)(?=^\S[^\n]*\n-+\n|\Z)", text,
                            re.M | re.S)
        assert section, name
        body = section.group(1)
        assert len(body.split()) >= 25, name  # a description, not a file name
        assert ".. figure::" in body or ".. code-block:: text" in body or "prints" in body, name
    for figure in re.findall(r"^\.\. figure:: (\S+)", text, re.M):
        assert (DOCS / figure).is_file(), figure
    # what the page says about an installed parakin: the wheel maps parakin.examples to examples/
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert project["package-dir"]["parakin.examples"] == "examples"
    assert {"parakin.examples", "parakin.examples.data"} <= set(project["packages"])
    assert project["package-data"]["parakin.examples.data"] == ["*.csv"]
    assert "python -m parakin.examples." in text


def test_examples_page_shows_what_they_print(capsys, monkeypatch):
    """The printed output the page quotes is what the scripts print (the deterministic ones, full size)."""
    import runpy

    monkeypatch.delenv("PARAKIN_EXAMPLE_SMALL", raising=False)
    text = (DOCS / "examples.rst").read_text()
    for name in ("motor_sizing.py", "read_trajectory_mm.py"):
        section = text.split(f"``{name}``", 1)[1]
        quoted = re.search(r"\.\. code-block:: text\n\n((?:(?:   .*)?\n)+)", section).group(1)
        monkeypatch.setattr(sys, "argv", [name])  # no arguments: the script's defaults
        runpy.run_path(str(ROOT / "examples" / name), run_name="__main__")
        printed = capsys.readouterr().out
        assert [ln[3:] for ln in quoted.strip("\n").splitlines()] == printed.strip("\n").splitlines(), name


@pytest.mark.slow
def test_sphinx_site_builds_without_warnings(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("numpydoc")
    pytest.importorskip("pydata_sphinx_theme")
    pytest.importorskip("sphinxarg")
    pytest.importorskip("myst_parser")
    out = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                          str(DOCS), str(tmp_path / "html")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-4000:]
    html = tmp_path / "html"
    # the pages the site promises, with content generated at build time
    for page in PAGES + ["api/index", "api/generated/parakin.prs3", "api/generated/parakin.mechanism"]:
        assert (html / f"{page}.html").is_file(), page
    cli = (html / "cli.html").read_text()
    assert "--preset" in cli and "simulate" in cli          # the argparse reference was generated
    assert "\u2013length-unit" not in cli                   # options keep their two hyphens (no smart dashes)
    assert "<li><p>OUT/trajectory.csv: " in cli             # the help's list of output files stays a list
    api = (html / "api/generated/parakin.mechanism.html").read_text()
    assert "inverse_acceleration" in api                    # autodoc found the methods
    # the API reference lists the new module paths, not the deprecated aliases
    for module in API:
        assert (html / f"api/generated/{module}.html").is_file(), module
    for module in DEPRECATED:
        assert not (html / f"api/generated/{module}.html").exists(), module
    paper = (html / "paper-map.html").read_text()
    for eq in ["41-44", "36-40", "24-26", "10-11"]:         # the map covers the paper's equations
        assert f"<p>{eq}</p>" in paper, eq
    # no page has an empty "Section Navigation" sidebar (the controllers page had one)
    for page in html.rglob("*.html"):
        assert '<div class="bd-toc-item navbar-nav"></div>' not in page.read_text(), page.name
    # the moved README sections are rendered: their figures and tables are there
    for page, figure in [("tutorial", "fig4a_actuated_joints.png"), ("dynamics", "motor_torque_speed.png"),
                         ("workspace", "workspace_sprint_z3.png"), ("examples", "examples_workspace_map.png")]:
        assert figure in (html / f"{page}.html").read_text(), (page, figure)
    for page, tables in [("workspace", 1), ("retiming", 1), ("architecture", 2), ("conventions", 1)]:
        assert (html / f"{page}.html").read_text().count("<table") >= tables, page
    # the description-format reference is docs/description-format.md itself, rendered (myst-parser):
    # its sections and tables, no placeholder page beside it
    assert not (DOCS / "description-format.rst").exists()
    fmt = (html / "description-format.html").read_text()
    md = (DOCS / "description-format.md").read_text()
    headings = [line.lstrip("#").strip().replace("`", "") for line in md.splitlines() if line.startswith("## ")]
    text = html_unescape(re.sub(r"<[^>]+>", "", fmt))
    assert len(headings) >= 3 and all(h in text for h in headings), headings
    tables = len(re.findall(r"^\|[ :-]+\|", md, re.M))   # Markdown tables: one separator row each
    assert tables >= 3 and fmt.count("<table") == tables
