"""``parakin export-c``: a standalone C99 library of a mechanism (header, sources, example,
Makefile) for controllers."""

from __future__ import annotations

from parakin.cli._common import folder_option_type, mechanism, mechanism_option
from parakin.export.c_library import export_c


def add_parser(sub):
    p = sub.add_parser("export-c", help="write a standalone C99 library of a mechanism (header, sources, "
                                        "example, Makefile) for controllers")
    mechanism_option(p)
    p.add_argument("dir", type=folder_option_type, metavar="DIR", help="output folder (created if missing; each file replaced atomically, a symbolic link there is "
                                                           "refused)")


def run(args) -> int:
    """parakin export-c: the standalone C library of one mechanism."""
    files = export_c(mechanism(args), args.dir)
    print(f"wrote {len(files)} files to {args.dir}/ ({', '.join(p.name for p in files)}); "
          f"build with: make -C {args.dir}")
    return 0
