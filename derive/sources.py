"""The inputs of every generated file: the source modules derive runs, and their digest.

:data:`SOURCES` lists, as paths inside the installed ``parakin`` package, exactly
the parakin modules that are imported while a mechanism is derived and written
(``tests/test_derive_boundary.py`` runs a derivation in a fresh interpreter and
compares ``sys.modules`` with this list).  A generated folder is stale when one
of them, the description or a tool version changes; the command line
(``__main__.py``) and the staleness checker (``check.py``) are not inputs.

Each file is found through :mod:`importlib.resources` from the package that
holds it, so the same code works in the repository (an editable install maps
``parakin.derive`` to ``derive/``) and in an installed wheel.
"""

from __future__ import annotations

import hashlib
from importlib import resources

__all__ = ["SOURCES", "inputs_digest", "source_bytes", "tool_versions"]

SOURCES = (
    "parakin/__init__.py",
    "parakin/_backend.py",
    "parakin/derive/__init__.py",
    "parakin/derive/condition_c.py",
    "parakin/derive/dynamics.py",
    "parakin/derive/emit.py",
    "parakin/derive/generate.py",
    "parakin/derive/joint_limits.py",
    "parakin/derive/literals.py",
    "parakin/derive/mechanism.py",
    "parakin/derive/newton_c.py",
    "parakin/derive/paper_check.py",
    "parakin/derive/printing.py",
    "parakin/derive/program.py",
    "parakin/derive/sources.py",
    "parakin/errors.py",
    "parakin/linalg_formulas.py",
    "parakin/mechanisms/__init__.py",
    "parakin/mechanisms/bodies.py",
    "parakin/mechanisms/consistency.py",
    "parakin/mechanisms/expr.py",
    "parakin/mechanisms/joint_limits.py",
    "parakin/mechanisms/limits.py",
    "parakin/mechanisms/locate.py",
    "parakin/mechanisms/model.py",
    "parakin/mechanisms/names.py",
    "parakin/mechanisms/spec.py",
    "parakin/screw_formulas.py",
)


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
