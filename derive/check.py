"""Fail when generated/ is stale: ``python -m parakin.derive.check [--generated DIR]``.

Regenerates into two temporary folders under different PYTHONHASHSEED values
(the output must not depend on hashing), compares the set of files and every
file's bytes with the checked-in folder (``generated`` in the current folder,
the repository root for ``make check-generated``), and prints a unified diff
and the fix.  The two regenerations run at the same time, in two processes
(they are independent and single-threaded: about half the wall time on two
cores); progress lines, one per mechanism written, go to stderr.
"""

from __future__ import annotations

import argparse
import difflib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from parakin.mechanisms import BUILTIN


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def _regenerate(out: Path, seed: str) -> subprocess.Popen:
    """Start one regeneration (wait with :func:`_wait`)."""
    env = dict(os.environ, PYTHONHASHSEED=seed)
    return subprocess.Popen([sys.executable, "-m", "parakin.derive", "--out", str(out), "--quiet"], env=env)


def _progress(line: str) -> None:
    print(f"check-generated: {line}", file=sys.stderr, flush=True)


def _wait(procs: dict[str, subprocess.Popen], outs: dict[str, Path]) -> None:
    """Wait for every regeneration, saying on stderr which mechanism each has written
    (``<out>/<name>/MANIFEST.json`` is a mechanism's last file); as ``check=True``: a failed
    one raises CalledProcessError (the caller stops the other)."""
    t0, seen = time.monotonic(), set()
    while True:
        for seed, out in outs.items():
            for name in BUILTIN:
                if (seed, name) not in seen and (out / name / "MANIFEST.json").is_file():
                    seen.add((seed, name))
                    done = sum(1 for s, _ in seen if s == seed)
                    _progress(f"PYTHONHASHSEED={seed}: {name} written ({done}/{len(BUILTIN)}, "
                              f"{time.monotonic() - t0:.0f} s)")
        failed = [(seed, p) for seed, p in procs.items() if p.poll() not in (None, 0)]
        if failed:
            raise subprocess.CalledProcessError(failed[0][1].returncode, failed[0][1].args)
        if all(p.poll() == 0 for p in procs.values()):
            return
        time.sleep(0.5)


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
        seeds = ("0", "4242")
        outs = {seed: Path(tmp) / f"seed{seed}" for seed in seeds}
        _progress(f"regenerating the {len(BUILTIN)} built-in mechanisms ({', '.join(BUILTIN)}) twice, "
                  f"under PYTHONHASHSEED={' and '.join(seeds)}, in two processes at once (SymPy: "
                  "minutes; a line per mechanism written)")
        t0 = time.monotonic()
        procs = {}
        try:
            for seed in seeds:
                procs[seed] = _regenerate(outs[seed], seed)
            _wait(procs, outs)
        finally:
            for p in procs.values():  # a failure or Ctrl-C: no regeneration left running
                if p.poll() is None:
                    p.kill()
                    p.wait()
        runs = [_files(outs[seed]) for seed in seeds]
        _progress(f"both regenerations done in {time.monotonic() - t0:.0f} s; comparing them with each "
                  f"other and with {generated}/ byte for byte")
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
