"""``parakin info``: a mechanism's evaluators, their op counts and backends."""

from __future__ import annotations

from parakin._version import __version__
from parakin.cli._common import mechanism, mechanism_option
from parakin.core.parameters import format_parameter
from parakin.runtime import evaluators as ev


def add_parser(sub):
    p = sub.add_parser("info", help="list a mechanism's evaluators, their op counts and backends")
    mechanism_option(p)


def run(args) -> int:
    """parakin info: what was generated for the mechanism, and whether the files still match."""
    mech = mechanism(args)
    man = ev.manifest(mech.key)
    print(f"parakin {__version__}: {mech.spec.title}; generated with "
          f"{', '.join(f'{k} {v}' for k, v in man['tools'].items())}")
    print(f"coordinates: {', '.join(mech.coordinates)}; limbs: {', '.join(mech.limb_names)}; "
          f"f = {mech.f}, N = {mech.N}")
    print("parameters (defaults): " + ", ".join(
        format_parameter(p, p.default) + ("" if p.sign == "positive" else f" [{p.sign}]") for p in mech.spec.parameters))
    print(f"inputs digest sha256:{man['inputs_digest'][:16]}...; C cache: {ev.cache_dir()}")
    problems = ev.check_files(mech.key)
    print(f"generated files: {len(man['files'])} listed in MANIFEST.json, "
          + ("all match their sha256" if not problems else f"{len(problems)} do not: " + "; ".join(problems)))
    print(f"{'evaluator':28s} {'ops':>6s}  inputs -> outputs")
    for name, sig in man["signatures"].items():
        ins = ", ".join(n for n, _ in sig["inputs"])
        outs = ", ".join(n for n, _ in sig["outputs"])
        print(f"{name:28s} {sig['op_count']:6d}  ({ins}) -> ({outs})")
    return 0
