"""Command line of derive: ``python -m parakin.derive --out DIR [--description FILE]``.

Without ``--description`` it writes the built-in mechanisms (``make regenerate``
is ``python -m parakin.derive --out generated`` in the repository); with it,
one description file into ``DIR/<name>/`` (a folder ``Mechanism`` can load).
The work is done by :mod:`parakin.derive.generate`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

PROG = "python -m parakin.derive"


def main(argv=None) -> int:
    """Run the command line; returns the exit status (2: a bad description, one line on stderr)."""
    parser = argparse.ArgumentParser(prog=PROG, description="Derive a mechanism's evaluators and write "
                                     "its generated folder (NumPy, C, CasADi, MANIFEST.json).")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (receives one <name>/ folder per mechanism)")
    parser.add_argument("--description", type=Path,
                        help="a description file (.toml) to derive instead of the built-in mechanisms")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    args = parser.parse_args(argv)
    progress = (lambda *a: None) if args.quiet else print
    try:
        from parakin.mechanisms import DescriptionError, load_description

        from .generate import generate, regenerate
    except ImportError as exc:  # SymPy (the derive extra) missing
        print(f"{PROG}: error: {exc}; pip install 'parakin[derive]'", file=sys.stderr)
        return 2
    if args.description:
        try:
            generate(load_description(args.description), args.out, progress)
        except DescriptionError as exc:
            print(f"{PROG}: error: {exc}", file=sys.stderr)
            return 2
        return 0
    regenerate(args.out, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
