"""The derive/runtime boundary: SOURCES is what derive runs, the command line is only that."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

DERIVE_ONE = r"""
import sys, tempfile
from pathlib import Path
from parakin.derive.generate import generate
from parakin.mechanisms import load
with tempfile.TemporaryDirectory() as tmp:
    generate(load("rps3"), Path(tmp), progress=lambda *a: None)
print(sorted(m for m in sys.modules if m == "parakin" or m.startswith("parakin.")))
"""


def test_sources_are_the_folders_derive_reads_and_cover_every_module_it_imports():
    """A fresh interpreter derives the 3-RPS; every parakin module it imported is in SOURCES
    (an edit to it can change generated/).  SOURCES is computed: the two leaves derive imports
    and every module of its three folders (a new module there is an input at once), and
    nothing of the runtime above them (an edit to the runtime's messages, the CLI or
    check.py does not make generated/ stale)."""
    from parakin.derive.sources import SOURCE_FILES, SOURCE_FOLDERS, SOURCES, module_name

    out = subprocess.run([sys.executable, "-c", DERIVE_ONE], capture_output=True, text=True, check=True,
                         env=dict(os.environ, PYTHONHASHSEED="0"))
    imported = set(ast.literal_eval(out.stdout.strip().splitlines()[-1]))
    assert imported <= {module_name(s) for s in SOURCES}
    assert "parakin.derive.__main__" not in imported and "parakin.derive.check" not in imported
    assert list(SOURCES) == sorted(SOURCES)
    on_disk = set(SOURCE_FILES)
    for folder in SOURCE_FOLDERS:
        base = ROOT / ("derive" if folder == "parakin/derive" else "src/" + folder)
        on_disk |= {f"{folder}/{p.name}" for p in base.glob("*.py")}
    assert set(SOURCES) == on_disk - {"parakin/derive/__main__.py", "parakin/derive/check.py"}
    assert not any(s.startswith(("parakin/runtime/", "parakin/core/", "parakin/cli/")) for s in SOURCES)


def test_sources_are_found_through_the_package_and_recorded():
    from parakin.derive.sources import SOURCES, source_bytes

    for s in SOURCES:
        assert source_bytes(s) == (ROOT / ("derive" + s[len("parakin/derive"):] if s.startswith("parakin/derive/")
                                           else "src/" + s)).read_bytes()
    for name in ("prs3", "rps3", "tricept"):
        assert json.loads((ROOT / "generated" / name / "MANIFEST.json").read_text())["sources"] == list(SOURCES)


def test_runtime_imports_the_library_module_not_the_command_line():
    for path in (ROOT / "src/parakin").rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("parakin.derive"):
                # derivation on the fly (generate), and export-c's copy of the forward kernels'
                # prototypes and status words (newton_c, derive's C writer): never __main__ or check
                assert node.module in ("parakin.derive.generate", "parakin.derive.newton_c"), (path, node.module)


def test_command_line_needs_out_and_refuses_a_bad_description_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "parakin.derive"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and "--out" in proc.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n')
    proc = subprocess.run([sys.executable, "-m", "parakin.derive", "--description", str(bad), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and proc.stderr.startswith("python -m parakin.derive: error:")
    assert not (tmp_path / "out" / "bad").exists()
