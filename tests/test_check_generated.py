"""`make check-generated` (derive/check.py) fails on a stale generated/ and on output that depends
on the hash seed, and passes on an up-to-date one: its whole flow (one process per mechanism, a
seed each, the comparison, the second derivation that tells the two failures apart) with a
stand-in derivation that writes in a few milliseconds what the real one writes in minutes.

The stand-in writes ``<name>/out.txt``: a fixed text, or (``FAKE_DERIVE=hash``) the hash of a
string, which differs between PYTHONHASHSEED values as set or dict order can in a real
derivation.  generated/ is written by the stand-in under PYTHONHASHSEED=0, as `make regenerate`
writes it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from parakin.derive import check

from parakin.mechanisms import BUILTIN

FAKE = r"""
import os, sys
from pathlib import Path
out, name, top = Path(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
(out / name).mkdir(parents=True)
mode = os.environ.get("FAKE_DERIVE", "fixed")
text = str(hash("parakin " + name)) if mode == "hash" else f"{name}: {mode}\n"
(out / name / "out.txt").write_text(text)
if top:
    (out / "README.md").write_text("generated\n")
"""


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(check, "WORKER", FAKE)


def _generated(tmp_path, mode, **env):
    """generated/ as `make regenerate` writes it: every mechanism under PYTHONHASHSEED=0."""
    folder = tmp_path / "generated"
    for k, name in enumerate(BUILTIN):
        subprocess.run([sys.executable, "-c", FAKE, str(folder), name, "1" if k == 0 else "0"], check=True,
                       env=dict(os.environ, PYTHONHASHSEED=check.REGENERATE_SEED, FAKE_DERIVE=mode, **env))
    return folder


def test_an_up_to_date_folder_passes(tmp_path, fake, monkeypatch, capsys):
    generated = _generated(tmp_path, "fixed")
    monkeypatch.setenv("FAKE_DERIVE", "fixed")
    assert check.main(["--generated", str(generated), "--jobs", "2"]) == 0
    assert f"generated/ is up to date ({len(BUILTIN) + 1} files" in capsys.readouterr().out


def test_a_stale_file_fails_with_its_diff_and_the_fix(tmp_path, fake, monkeypatch, capsys):
    generated = _generated(tmp_path, "fixed")
    (generated / "delta" / "out.txt").write_text("delta: edited by hand\n")
    (generated / "rps3" / "extra.txt").write_text("left over\n")
    (generated / "README.md").unlink()
    monkeypatch.setenv("FAKE_DERIVE", "fixed")
    assert check.main(["--generated", str(generated), "--jobs", "2"]) == 1
    out = capsys.readouterr().out
    assert "generated/ is stale" in out and "not deterministic" not in out
    assert "-delta: edited by hand" in out and "+delta: fixed" in out
    assert "stale extra file): generated/rps3/extra.txt" in out and "missing in generated/: README.md" in out
    assert "Fix: run `make regenerate`" in out


def test_output_that_depends_on_the_hash_seed_fails(tmp_path, fake, monkeypatch, capsys):
    """generated/ written under seed 0 by the same derive: only the seeds differ, and the check
    says that derive/ is not deterministic (not that generated/ is stale)."""
    generated = _generated(tmp_path, "hash")
    monkeypatch.setenv("FAKE_DERIVE", "hash")
    assert check.main(["--generated", str(generated), "--jobs", "2"]) == 1
    out = capsys.readouterr().out
    assert "derive/ is not deterministic" in out and "prs3/out.txt" in out


def test_no_mechanism_is_derived_under_make_regenerates_seed():
    for offset in (1, 1000):  # the regeneration and the second one that tells the failures apart
        seeds = list(check._seeds(BUILTIN, offset).values())
        assert check.REGENERATE_SEED not in seeds and len(set(seeds)) == len(BUILTIN)
    assert sorted(check.ORDER) == sorted(BUILTIN)  # every built-in has its place in the schedule


def test_make_regenerate_uses_the_seed_the_check_avoids():
    makefile = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    assert f"PYTHONHASHSEED={check.REGENERATE_SEED} $(PY) -m parakin.derive --out generated" in makefile


def test_a_failed_derivation_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setattr(check, "WORKER", "import sys; sys.exit(3)")
    with pytest.raises(subprocess.CalledProcessError):
        check.regenerate(tmp_path / "out", BUILTIN, check._seeds(BUILTIN, 1), 2)
