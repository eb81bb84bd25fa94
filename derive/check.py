"""Fail when generated/ is stale: ``python -m parakin.derive.check [--generated DIR] [--jobs N]``.

Regenerates the built-in mechanisms into a temporary folder and compares the set of files
and every file's bytes with the checked-in folder (``generated`` in the current folder, the
repository root for ``make check-generated``); prints a unified diff and the fix.

* **One regeneration, in parallel.**  Each mechanism is derived in a process of its own,
  as many at once as there are CPUs (at most ``--jobs``), the longest first: the
  mechanisms are independent and each derivation is single-threaded, so two cores
  take about half the wall time.  Progress lines, one per mechanism written, go to stderr.
* **Determinism, under two hash seeds.**  ``make regenerate`` writes generated/ under
  ``PYTHONHASHSEED=0`` (:data:`REGENERATE_SEED`); here each mechanism is derived under a
  seed of its own, never 0.  So the byte comparison is itself a comparison of two hash
  seeds: output that depends on hashing (set or dict order) differs from generated/.
* **Which failure.**  A mechanism whose files differ is derived once more, under yet
  another seed: if the two fresh runs differ from each other, derive/ is not deterministic
  (the message names the files); otherwise generated/ is stale (the diff, and the fix).
  So a passing check costs one regeneration, not two.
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

REGENERATE_SEED = "0"  # the PYTHONHASHSEED of `make regenerate` (Makefile); never used here
# slowest first (CPU seconds of one regeneration on the 2-core machine: delta 37, tricept 29,
# exechon 26, rps3 14, prs3 12), so that the last one to start is a short one
ORDER = ("delta", "tricept", "exechon", "rps3", "prs3")

# one mechanism into <out>/<name>/; the first job also writes generated/'s own two files
# (README.md, __init__.py) with regenerate() itself, its per-mechanism step skipped
WORKER = r"""
import importlib, sys
from pathlib import Path
from unittest import mock
g = importlib.import_module("parakin.derive.generate")
from parakin.mechanisms import load
out, name, top = Path(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
g.generate(load(name), out, progress=lambda *a: None)
if top:
    with mock.patch.object(g, "generate", lambda *a, **k: None):
        g.regenerate(out, progress=lambda *a: None)
"""


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file() and "__pycache__" not in p.parts}


def _progress(line: str) -> None:
    print(f"check-generated: {line}", file=sys.stderr, flush=True)


def _seeds(names, offset: int) -> dict[str, str]:
    """A distinct PYTHONHASHSEED per mechanism, never :data:`REGENERATE_SEED`."""
    return {name: str(offset + k) for k, name in enumerate(names)}


def _order(names) -> list[str]:
    return sorted(names, key=lambda n: ORDER.index(n) if n in ORDER else -1)  # unknown (new): first


def regenerate(out: Path, names, seeds: dict[str, str], jobs: int, top: bool = True) -> None:
    """Derive ``names`` into ``out`` (``<out>/<name>/``), each in a process of its own under
    ``PYTHONHASHSEED=seeds[name]``, at most ``jobs`` at once; with ``top``, the first also
    writes ``out/README.md`` and ``out/__init__.py``.  A failed derivation raises
    CalledProcessError (the others are stopped)."""
    queue, running, t0, done = _order(names), {}, time.monotonic(), 0
    first = queue[0] if top and queue else None
    try:
        while queue or running:
            while queue and len(running) < jobs:
                name = queue.pop(0)
                env = dict(os.environ, PYTHONHASHSEED=seeds[name])
                running[name] = subprocess.Popen(
                    [sys.executable, "-c", WORKER, str(out), name, "1" if name == first else "0"], env=env)
            for name, proc in list(running.items()):
                if proc.poll() is None:
                    continue
                del running[name]
                if proc.returncode != 0:
                    raise subprocess.CalledProcessError(proc.returncode, f"deriving {name}")
                done += 1
                _progress(f"{name} written (PYTHONHASHSEED={seeds[name]}; {done}/{len(names)}, "
                          f"{time.monotonic() - t0:.0f} s)")
            time.sleep(0.2)
    finally:
        for proc in running.values():  # a failure or Ctrl-C: no derivation left running
            proc.kill()
            proc.wait()


def _diff(name, old: bytes, new: bytes) -> str:
    try:
        a, b = old.decode().splitlines(True), new.decode().splitlines(True)
    except UnicodeDecodeError:
        return f"binary file {name} differs\n"
    lines = list(difflib.unified_diff(a, b, f"generated/{name}", f"regenerated/{name}", n=2))
    return "".join(lines[:80]) + ("...\n" if len(lines) > 80 else "")


def differing(fresh: dict[str, bytes], current: dict[str, bytes]) -> list[str]:
    """The relative paths whose bytes differ, or that only one of the two folders has."""
    return sorted(k for k in fresh.keys() | current.keys() if fresh.get(k) != current.get(k))


def mechanisms_of(paths) -> list[str]:
    """The mechanisms (first path component) that the paths belong to, in :data:`BUILTIN` order."""
    tops = {p.split("/", 1)[0] for p in paths if "/" in p}
    return [n for n in BUILTIN if n in tops]


def report(fresh: dict[str, bytes], again: dict[str, bytes], current: dict[str, bytes]) -> tuple[int, str]:
    """The verdict: 0 and a summary line, or 1 and what is wrong.

    ``fresh``: the regeneration; ``current``: the checked-in folder; ``again``: the files of a
    second regeneration, under other hash seeds, of the mechanisms where the two differed
    (their files only; empty when nothing differed)."""
    bad = differing(fresh, current)
    if not bad:
        return 0, (f"generated/ is up to date ({len(fresh)} files; regenerated under other PYTHONHASHSEED "
                   f"values than make regenerate's {REGENERATE_SEED}, byte-identical)")
    redone = mechanisms_of(bad)
    unstable = differing({k: v for k, v in fresh.items() if k.split("/", 1)[0] in redone}, again)
    if unstable:
        return 1, ("derive/ is not deterministic: output depends on PYTHONHASHSEED (or on the run) in "
                   + ", ".join(unstable))
    problems = []
    for name in bad:
        if name not in current:
            problems.append(f"missing in generated/: {name}\n")
        elif name not in fresh:
            problems.append(f"not produced by derive/ (stale extra file): generated/{name}\n")
        else:
            problems.append(_diff(name, current[name], fresh[name]))
    return 1, ("generated/ is stale relative to derive/:\n\n" + "".join(problems)
               + "\nFix: run `make regenerate` and commit generated/.")


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m parakin.derive.check", description=__doc__.split("\n")[0])
    parser.add_argument("--generated", type=Path, default=Path("generated"),
                        help="the checked-in folder to compare with (default: ./generated)")
    parser.add_argument("--jobs", type=int, default=_cpus(),
                        help="derivations at once (default: the CPUs this process may use)")
    args = parser.parse_args(argv)
    generated, jobs = args.generated, max(1, args.jobs)
    if not generated.is_dir():
        print(f"python -m parakin.derive.check: error: {generated} is not a folder (run it from the repository root)",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fresh"
        seeds = _seeds(BUILTIN, 1)
        _progress(f"regenerating the {len(BUILTIN)} built-in mechanisms ({', '.join(BUILTIN)}), one process each, "
                  f"{min(jobs, len(BUILTIN))} at once, each under a PYTHONHASHSEED other than make regenerate's "
                  f"{REGENERATE_SEED} (SymPy: a minute or more; a line per mechanism written)")
        t0 = time.monotonic()
        regenerate(out, BUILTIN, seeds, jobs)
        fresh, current = _files(out), _files(generated)
        _progress(f"regenerated in {time.monotonic() - t0:.0f} s; comparing {len(fresh)} files with {generated}/ "
                  "byte for byte")
        again: dict[str, bytes] = {}
        redo = mechanisms_of(differing(fresh, current))
        if redo:
            _progress(f"{', '.join(redo)} differ: deriving them once more under other seeds (stale, or not "
                      "deterministic?)")
            regenerate(Path(tmp) / "again", redo, _seeds(redo, 1000), jobs, top=False)
            again = _files(Path(tmp) / "again")
        status, text = report(fresh, again, current)
    print(text)
    return status


if __name__ == "__main__":
    sys.exit(main())
