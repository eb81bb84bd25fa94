"""The generated files of a mechanism: where they are, their manifest, and their bytes verified.

What is loaded is what was verified.  Every generated file a backend reads is compared
with its sha256 in MANIFEST.json, and the bytes compared are the bytes used:
``numpy_<name>.py`` (and the package marker ``__init__.py``) for 'numpy', compiled here
from those bytes and never imported (so no ``__pycache__`` file and no package
``__init__`` runs); each ``casadi/<name>_<f>.casadi`` for 'casadi'; ``<name>_kernels.c``
for 'c' (:mod:`parakin.runtime.c_sources` cuts the C source from it).  The other listed
files (headers, CasADi's C, PAPER_CHECK.md) are never loaded; :func:`check_files` checks
all of them (``parakin info`` reports it).

A mechanism is a built-in name (package ``parakin._generated.<name>``) or the path of a
folder written by derive/.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import types
from pathlib import Path

from parakin import files
from parakin.errors import FileAccessError, GeneratedArtifactError
from parakin.runtime.memo import loaded

__all__ = ["MAX_GENERATED_BYTES", "MAX_MANIFEST_BYTES", "casadi_function", "casadi_map", "check_files", "manifest", "numpy_module", "root", "signature",
           "stem", "verified_bytes"]

MAX_MANIFEST_BYTES = 16 << 20
"""A MANIFEST.json read (the built-ins' are about 30 KiB): a description's folder is user data."""
MAX_GENERATED_BYTES = 256 << 20
"""A generated file read (the largest built-in one is about 1 MB)."""


def _package(mechanism: str) -> str:
    return f"parakin._generated.{mechanism}"


def _is_folder(mechanism: str) -> bool:
    return os.sep in mechanism or "/" in mechanism


def root(mechanism: str) -> Path:
    """Folder of a mechanism's generated files: a built-in name (package
    parakin._generated.<name>) or the path of a folder written by derive/.

    The built-in folder is located without importing the package, so none of
    its files runs before it is verified."""
    if _is_folder(mechanism):
        return Path(mechanism)
    parent, _, leaf = _package(mechanism).rpartition(".")
    try:
        spec = importlib.util.find_spec(parent)
    except (ImportError, ValueError):
        spec = None
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    for loc in locations:
        if (Path(loc) / leaf).is_dir():
            return Path(loc) / leaf
    raise GeneratedArtifactError(
        f"generated evaluators for {mechanism!r} are missing (no folder {leaf} in package {parent}); "
        "run `make regenerate` (or reinstall parakin)"
    )


def stem(mechanism: str) -> str:
    """The mechanism's name (file and symbol prefix)."""
    return Path(mechanism).name if _is_folder(mechanism) else mechanism


@loaded
def manifest(mechanism: str = "prs3") -> dict:
    """The MANIFEST.json written by derive/ (signatures, op counts, hashes)."""
    try:
        text = files.read_bytes(root(mechanism) / "MANIFEST.json", limit=MAX_MANIFEST_BYTES,
                                what="MANIFEST.json").decode("utf-8")
        data = json.loads(text)
        if not isinstance(data.get("signatures"), dict) or not isinstance(data.get("files"), dict):
            raise KeyError("signatures/files")
        return data
    except (OSError, ValueError, KeyError, AttributeError, RecursionError) as exc:
        # ValueError: bad JSON or UTF-8, or FileAccessError (not a regular file, too large)
        raise GeneratedArtifactError(
            f"generated evaluators for {mechanism!r} are missing or corrupt "
            f"({type(exc).__name__}: {exc}); run `make regenerate` (or reinstall parakin)"
        ) from None


@loaded
def signature(name: str, mechanism: str = "prs3") -> dict:
    sigs = manifest(mechanism)["signatures"]
    if name not in sigs:
        raise GeneratedArtifactError(f"no generated evaluator {name!r} for {mechanism!r}")
    sig = sigs[name]
    return {
        "inputs": [(n, tuple(s)) for n, s in sig["inputs"]],
        "outputs": [(n, tuple(s)) for n, s in sig["outputs"]],
    }


def verified_bytes(mechanism: str, rel: str) -> bytes:
    """File content, checked against the manifest's sha256."""
    expected = manifest(mechanism)["files"].get(f"{stem(mechanism)}/{rel}")
    try:
        data = files.read_bytes(root(mechanism) / rel, limit=MAX_GENERATED_BYTES, what="generated file")
    except FileAccessError as exc:
        raise GeneratedArtifactError(
            f"generated file {stem(mechanism)}/{rel} is missing or unreadable ({exc}); run `make regenerate`"
        ) from None
    if expected is None or hashlib.sha256(data).hexdigest() != expected:
        raise GeneratedArtifactError(
            f"generated file {stem(mechanism)}/{rel} does not match MANIFEST.json (edited or "
            "corrupt); run `make regenerate`"
        )
    return data


def check_files(mechanism: str = "prs3") -> list[str]:
    """Every file MANIFEST.json lists, compared with its sha256.

    Returns
    -------
    problems : list of str
        One line per missing or differing file (empty: all match)."""
    prefix = f"{stem(mechanism)}/"
    problems = []
    for rel in sorted(manifest(mechanism)["files"]):
        if not rel.startswith(prefix) or ".." in Path(rel).parts:
            problems.append(f"{rel}: not a file of {stem(mechanism)}")
            continue
        try:
            verified_bytes(mechanism, rel[len(prefix):])
        except GeneratedArtifactError as exc:
            problems.append(str(exc))
    return problems


# --- NumPy --------------------------------------------------------------------
# --- NumPy --------------------------------------------------------------------
@loaded
def numpy_module(mechanism: str):
    """The generated NumPy module, compiled from the verified source bytes.

    Never imported: an import would run the package's ``__init__.py`` and
    prefer a ``__pycache__/*.pyc`` whose content nobody checked."""
    name = stem(mechanism)
    if f"{name}/__init__.py" in manifest(mechanism)["files"]:
        verified_bytes(mechanism, "__init__.py")  # the package marker, part of the Python code
    source = verified_bytes(mechanism, f"numpy_{name}.py")
    path = root(mechanism) / f"numpy_{name}.py"
    qualname = (f"parakin_generated_{name}_{hashlib.sha256(source).hexdigest()[:12]}" if _is_folder(mechanism)
                else f"{_package(mechanism)}.numpy_{name}")
    try:
        code = compile(source, str(path), "exec", dont_inherit=True)
        module = types.ModuleType(qualname)
        module.__file__ = str(path)
        exec(code, module.__dict__)
        return module
    except Exception as exc:  # a syntax error in a corrupt file, say
        raise GeneratedArtifactError(f"cannot load the generated NumPy module {path}: {exc}") from None


# --- CasADi -------------------------------------------------------------------
# --- CasADi -------------------------------------------------------------------
@loaded
def casadi_function(mechanism, name):
    import casadi as ca

    rel = f"casadi/{stem(mechanism)}_{name}.casadi"
    data = verified_bytes(mechanism, rel)
    try:
        # the verified bytes themselves (Function.load would read the file again)
        f = ca.StringDeserializer(data.decode("ascii")).unpack()
        if not isinstance(f, ca.Function) or f.is_null():
            raise RuntimeError("empty Function")
        return f
    except Exception as exc:
        tools = manifest(mechanism)["tools"]
        raise GeneratedArtifactError(
            f"CasADi {ca.__version__} cannot read {stem(mechanism)}_{name}.casadi (written by CasADi "
            f"{tools.get('casadi')}): {' '.join(str(exc).split())} Install casadi=={tools.get('casadi')} or run "
            "`make regenerate`; the 'numpy' and 'c' backends do not need these files."
        ) from None


@loaded
def casadi_map(mechanism, name, n):
    return casadi_function(mechanism, name).map(n, "serial")
