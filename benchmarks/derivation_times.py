"""Derivation time per mechanism: wall and CPU time of ``python -m parakin.derive --description FILE``.

Each description is derived in a fresh interpreter into a temporary folder (SymPy stages, the
NumPy, C and CasADi emission and the consistency check, as ``make regenerate`` does per
mechanism); CPU time is the child's user + system time (``resource.getrusage``).  The built-ins,
the tested 3-RRS (tests/descriptions/rrs3.toml) and the worked 3-UPU example of
docs/description-format.md.  Prints, never asserts; the load average says how shared the
machine was (wall time grows with it, CPU time much less).

    python benchmarks/derivation_times.py [--only NAME ...]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MECHANISMS = ROOT / "src" / "parakin" / "mechanisms"


def descriptions(tmp: Path) -> dict[str, Path]:
    out = {name: MECHANISMS / f"{name}.toml" for name in ("prs3", "rps3", "tricept", "delta", "exechon")}
    out["rrs3 (tests/descriptions)"] = ROOT / "tests" / "descriptions" / "rrs3.toml"
    doc = (ROOT / "docs" / "description-format.md").read_text()
    m = re.search(r"<!-- worked-example: upu3.toml -->\n```toml\n(.*?)\n```", doc, re.S)
    if m:
        path = tmp / "upu3.toml"
        path.write_text(m.group(1) + "\n")
        out["upu3 (docs worked example)"] = path
    return out


def derive(path: Path, out: Path) -> tuple[float, float]:
    """(wall, CPU) seconds of one derivation in a child interpreter."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "parakin.derive", "--description", str(path), "--out", str(out),
                    "--quiet"], check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", nargs="*", help="derive only these (names as printed, or their first word)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="parakin-derive-times-") as tmp:
        tmp = Path(tmp)
        todo = descriptions(tmp)
        if args.only:
            todo = {k: v for k, v in todo.items() if k in args.only or k.split()[0] in args.only}
        load = os.getloadavg()
        print(f"derivation time per mechanism (python -m parakin.derive --description FILE; load average "
              f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores)")
        print(f"  {'mechanism':30s} {'wall [s]':>9s} {'CPU [s]':>9s}")
        for k, (label, path) in enumerate(todo.items()):
            wall, cpu = derive(path, tmp / f"out{k}")
            print(f"  {label:30s} {wall:9.1f} {cpu:9.1f}", flush=True)
        load = os.getloadavg()
        print(f"  (load average afterwards {load[0]:.1f} {load[1]:.1f} {load[2]:.1f})")


if __name__ == "__main__":
    main()
