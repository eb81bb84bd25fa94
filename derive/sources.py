"""The inputs of every generated file: the source modules derive runs, and their digest.

:data:`SOURCES` lists, as paths inside the installed ``parakin`` package, every module
of the folders a derivation reads (:data:`SOURCE_FOLDERS`) and the two leaves it
imports (``tests/test_derive_boundary.py`` runs a derivation in a fresh interpreter and
checks that every parakin module it imported is one of them).  A generated folder is stale when one
of them, the description or a tool version changes; the command line
(``__main__.py``) and the staleness checker (``check.py``) are not inputs.

Each file is found through :mod:`importlib.resources` from the package that
holds it, so the same code works in the repository (an editable install maps
``parakin.derive`` to ``derive/``) and in an installed wheel.
"""

from __future__ import annotations

import hashlib
from importlib import resources

__all__ = ["SOURCES", "SOURCE_FILES", "SOURCE_FOLDERS", "inputs_digest", "source_bytes", "tool_versions"]

# What a derivation reads: the leaves it imports and three whole folders.  Computed, not
# listed by hand, so that a new module in one of them is an input at once (an over-
# approximation is safe: it can only make generated/ stale, never stale-but-fresh).
# The command line (__main__.py) and the staleness checker (check.py) are not inputs.
SOURCE_FILES = ("parakin/__init__.py", "parakin/_version.py", "parakin/errors.py", "parakin/files.py")
SOURCE_FOLDERS = ("parakin/derive", "parakin/formulas", "parakin/mechanisms")
_NOT_INPUTS = ("parakin/derive/__main__.py", "parakin/derive/check.py")


def _computed_sources() -> tuple[str, ...]:
    found = list(SOURCE_FILES)
    for folder in SOURCE_FOLDERS:
        tree = resources.files(folder.replace("/", "."))
        found += [f"{folder}/{f.name}" for f in tree.iterdir() if f.name.endswith(".py")]
    return tuple(sorted(s for s in found if s not in _NOT_INPUTS))


SOURCES = _computed_sources()


def module_name(source: str) -> str:
    """``'parakin/derive/emit.py'`` -> ``'parakin.derive.emit'`` (a package's ``__init__.py``: the package)."""
    parts = source.removesuffix(".py").split("/")
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def source_bytes(source: str) -> bytes:
    """Content of one entry of :data:`SOURCES`, read from the package that holds it."""
    package, _, filename = source.rpartition("/")
    return resources.files(package.replace("/", ".")).joinpath(filename).read_bytes()


def tool_versions() -> dict[str, str]:
    """Versions of the tools whose output is checked in (SymPy's CSE and printing, CasADi's
    serialization and C code generation)."""
    import casadi
    import sympy

    return {"sympy": sympy.__version__, "casadi": casadi.__version__}


def inputs_digest(description_text: str) -> str:
    """sha256 (hex) over :data:`SOURCES`, the description text and the tool versions.

    Parameters
    ----------
    description_text : str
        The mechanism description (TOML) exactly as read.

    Returns
    -------
    digest : str
        64 hexadecimal digits; recorded in every generated file and in MANIFEST.json.

    Raises
    ------
    ImportError
        SymPy or CasADi is not installed (their versions are part of the digest).
    """
    tools = tool_versions()
    h = hashlib.sha256()
    for source in SOURCES:
        h.update(source.encode() + b"\0" + source_bytes(source) + b"\0")
    h.update(description_text.encode() + b"\0")
    h.update(f"sympy {tools['sympy']}; casadi {tools['casadi']}".encode())
    return h.hexdigest()
