"""Fail when generated/ is stale: ``python -m parakin.derive.check [--generated DIR]``.

Regenerates into two temporary folders under different PYTHONHASHSEED values
(the output must not depend on hashing), compares the set of files and every
file's bytes with the checked-in folder (``generated`` in the current folder,
the repository root for ``make check-generated``), and prints a unified diff
and the fix.
"""

from __future__ import annotations

import argparse
import difflib
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def _regenerate(out: Path, seed: str) -> None:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    subprocess.run([sys.executable, "-m", "parakin.derive", "--out", str(out), "--quiet"], env=env, check=True)


def _diff(name, old: bytes, new: bytes) -> str:
    try:
        a, b = old.decode().splitlines(True), new.decode().splitlines(True)
    except UnicodeDecodeError:
        return f"binary file {name} differs\n"
    lines = list(difflib.unified_diff(a, b, f"generated/{name}", f"regenerated/{name}", n=2))
    return "".join(lines[:80]) + ("...\n" if len(lines) > 80 else "")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m parakin.derive.check", description=__doc__.split("\n")[0])
    parser.add_argument("--generated", type=Path, default=Path("generated"),
                        help="the checked-in folder to compare with (default: ./generated)")
    generated = parser.parse_args(argv).generated
    if not generated.is_dir():
        print(f"python -m parakin.derive.check: error: {generated} is not a folder (run it from the repository root)",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        runs = []
        for seed in ("0", "4242"):
            out = Path(tmp) / f"seed{seed}"
            _regenerate(out, seed)
            runs.append(_files(out))
        if runs[0] != runs[1]:
            bad = sorted(k for k in runs[0].keys() | runs[1].keys() if runs[0].get(k) != runs[1].get(k))
            print("derive/ is not deterministic: output depends on PYTHONHASHSEED in", ", ".join(bad))
            return 1
        fresh, current = runs[0], _files(generated)
        problems = []
        for name in sorted(fresh.keys() | current.keys()):
            if name not in current:
                problems.append(f"missing in generated/: {name}\n")
            elif name not in fresh:
                problems.append(f"not produced by derive/ (stale extra file): generated/{name}\n")
            elif fresh[name] != current[name]:
                problems.append(_diff(name, current[name], fresh[name]))
        if problems:
            print("generated/ is stale relative to derive/:\n")
            print("".join(problems))
            print("Fix: run `make regenerate` and commit generated/.")
            return 1
    print(f"generated/ is up to date ({len(fresh)} files; identical under two PYTHONHASHSEED values)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
