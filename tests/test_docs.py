"""The documentation site builds with warnings as errors (what `make docs` runs)."""

from __future__ import annotations

import re
import subprocess
import sys
from html import unescape as html_unescape
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")
pytest.importorskip("pydata_sphinx_theme")
pytest.importorskip("sphinxarg")
pytest.importorskip("myst_parser")


def test_sphinx_site_builds_without_warnings(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                          str(ROOT / "docs"), str(tmp_path / "html")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-4000:]
    html = tmp_path / "html"
    # the pages the site promises, with content generated at build time
    for page in ["index", "getting-started", "tutorial", "paper-map", "conventions", "cli", "performance",
                 "api/index", "api/generated/parakin.prs3", "api/generated/parakin.mechanism"]:
        assert (html / f"{page}.html").is_file(), page
    cli = (html / "cli.html").read_text()
    assert "--preset" in cli and "simulate" in cli          # the argparse reference was generated
    assert "\u2013length-unit" not in cli                   # options keep their two hyphens (no smart dashes)
    assert "<li><p>OUT/trajectory.csv: " in cli             # the help's list of output files stays a list
    api = (html / "api/generated/parakin.mechanism.html").read_text()
    assert "inverse_acceleration" in api                    # autodoc found the methods
    paper = (html / "paper-map.html").read_text()
    for eq in ["41-44", "36-40", "24-26", "10-11"]:         # the map covers the paper's equations
        assert f"<p>{eq}</p>" in paper, eq
    # the description-format reference is docs/description-format.md itself, rendered (myst-parser):
    # its sections and tables, no placeholder page beside it
    assert not (ROOT / "docs" / "description-format.rst").exists()
    fmt = (html / "description-format.html").read_text()
    md = (ROOT / "docs" / "description-format.md").read_text()
    headings = [line.lstrip("#").strip().replace("`", "") for line in md.splitlines() if line.startswith("## ")]
    text = html_unescape(re.sub(r"<[^>]+>", "", fmt))
    assert len(headings) >= 3 and all(h in text for h in headings), headings
    tables = len(re.findall(r"^\|[ :-]+\|", md, re.M))   # Markdown tables: one separator row each
    assert tables >= 3 and fmt.count("<table") == tables
