"""``parakin compile``: build the C kernels of backend 'c' into the cache now (else: at first use)."""

from __future__ import annotations

import time
from pathlib import Path

from parakin.cli._common import mechanism
from parakin.mechanisms import BUILTIN
from parakin.runtime import c_build, c_call_slots
from parakin.runtime import evaluators as ev


def add_parser(sub):
    p = sub.add_parser("compile", help="build the C kernels of backend 'c' into the cache now (else: at first use)")
    p.add_argument("--mechanism", metavar="NAME|FILE",
                   help=f"built-in ({', '.join(BUILTIN)}) or a description .toml (default: every built-in)")


def run(args) -> int:
    """parakin compile: every evaluator of one mechanism (default: of every built-in)."""
    t0 = time.perf_counter()
    keys = [mechanism(args).key] if args.mechanism else list(BUILTIN)
    c_build.ANNOUNCE = False  # this command reports by itself
    # every evaluator, one at a time (in this thread, so that SIGINT/SIGTERM stop the running compiler)
    folders = sorted({str(ev.compile_c(key, threads=1).parent) for key in keys})
    c_call_slots.fastcall_module()  # the bound evaluators' compiled call (None without Python's headers)
    names = ", ".join(Path(k).name for k in keys)
    print(f"C kernels of {names} ready in {time.perf_counter() - t0:.1f} s: {', '.join(folders)}")
    return 0
