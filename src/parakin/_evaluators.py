"""Loading and calling the generated evaluators (generated/ = parakin._generated).

Three backends evaluate the same generated programs:

``numpy``
    the generated NumPy module, called on chunks of the batch (component
    first, small enough to stay in cache);
``casadi``
    the serialized CasADi Functions, evaluated by CasADi's VM through
    ``Function.map`` over the batch;
``c``
    the generated batch-loop C kernels, compiled once per machine into a cache
    folder (``$PARAKIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/parakin``, else
    ``~/.cache/parakin``) and called through ctypes directly on NumPy buffers.
    Compilation happens at the first call, never at import.

All backends take sample-major arrays ``(n,) + port shape`` and return the
same; :mod:`parakin.prs3` does the validation and reshaping.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import CompilerUnavailableError, GeneratedArtifactError

BACKENDS = ("numpy", "casadi", "c")
# inputs shared by the whole batch (as in derive/emit.py): ``geometry`` is the
# ``geometry`` argument of evaluate(), the others come unbatched in ``inputs``
SHARED = ("geometry", "inertia", "gravity")
NUMPY_CHUNK = 8192  # samples per NumPy chunk: 64 kB temporaries stay in L2 (measured optimum)
CASADI_CHUNK = 65536

_lock = threading.Lock()


def _package(mechanism: str) -> str:
    return f"parakin._generated.{mechanism}"


def _root(mechanism: str):
    """Folder of a mechanism's generated files: a built-in name (package
    parakin._generated.<name>) or the path of a folder written by derive/."""
    if os.sep in mechanism or "/" in mechanism:
        return Path(mechanism)
    return resources.files(_package(mechanism))


def _name(mechanism: str) -> str:
    """The mechanism's name (file and symbol prefix)."""
    return Path(mechanism).name if (os.sep in mechanism or "/" in mechanism) else mechanism


@cache
def manifest(mechanism: str = "prs3") -> dict:
    """The MANIFEST.json written by derive/ (signatures, op counts, hashes)."""
    try:
        text = _root(mechanism).joinpath("MANIFEST.json").read_text()
        data = json.loads(text)
        data["signatures"]  # noqa: B018 - presence check
        return data
    except (ModuleNotFoundError, FileNotFoundError, json.JSONDecodeError, KeyError) as exc:
        raise GeneratedArtifactError(
            f"generated evaluators for {mechanism!r} are missing or corrupt "
            f"({type(exc).__name__}: {exc}); run `make regenerate` (or reinstall parakin)"
        ) from None


@cache
def signature(name: str, mechanism: str = "prs3") -> dict:
    sigs = manifest(mechanism)["signatures"]
    if name not in sigs:
        raise GeneratedArtifactError(f"no generated evaluator {name!r} for {mechanism!r}")
    sig = sigs[name]
    return {
        "inputs": [(n, tuple(s)) for n, s in sig["inputs"]],
        "outputs": [(n, tuple(s)) for n, s in sig["outputs"]],
    }


def _verified_bytes(mechanism: str, rel: str) -> bytes:
    """File content, checked against the manifest's sha256."""
    expected = manifest(mechanism)["files"].get(f"{_name(mechanism)}/{rel}")
    try:
        data = _root(mechanism).joinpath(rel).read_bytes()
    except (FileNotFoundError, ModuleNotFoundError):
        raise GeneratedArtifactError(
            f"generated file {_name(mechanism)}/{rel} is missing; run `make regenerate`"
        ) from None
    if expected is None or hashlib.sha256(data).hexdigest() != expected:
        raise GeneratedArtifactError(
            f"generated file {_name(mechanism)}/{rel} does not match MANIFEST.json (edited or "
            "corrupt); run `make regenerate`"
        )
    return data


# --- NumPy --------------------------------------------------------------------
@cache
def _numpy_module(mechanism: str):
    name = _name(mechanism)
    source = _verified_bytes(mechanism, f"numpy_{name}.py")
    try:
        if os.sep in mechanism or "/" in mechanism:  # a folder written by derive/ for a description file
            module = type(sys)(f"parakin_generated_{name}_{hashlib.sha256(source).hexdigest()[:12]}")
            exec(compile(source, str(Path(mechanism) / f"numpy_{name}.py"), "exec"), module.__dict__)
            return module
        return importlib.import_module(f"{_package(mechanism)}.numpy_{name}")
    except Exception as exc:  # a syntax error in a corrupt file, say
        raise GeneratedArtifactError(f"cannot import the generated NumPy module: {exc}") from None


def _call_numpy(mechanism, name, inputs, geometry, n):
    fn = getattr(_numpy_module(mechanism), name)
    sig = signature(name, mechanism)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for start in range(0, n, NUMPY_CHUNK):
            stop = min(n, start + NUMPY_CHUNK)
            args = [geometry if i == "geometry" else inputs[i] if i in SHARED
                    else np.ascontiguousarray(inputs[i][start:stop].T) for i, _ in sig["inputs"]]
            res = fn(*args)
            for (o, shape), val in zip(sig["outputs"], res, strict=True):
                outs[o][start:stop] = np.moveaxis(val.reshape(shape + (stop - start,)), -1, 0)
    return outs


# --- CasADi -------------------------------------------------------------------
@cache
def _casadi_function(mechanism, name):
    import casadi as ca

    rel = f"casadi/{_name(mechanism)}_{name}.casadi"
    _verified_bytes(mechanism, rel)
    try:
        with resources.as_file(_root(mechanism).joinpath(rel)) as path:
            f = ca.Function.load(str(path))
        if f.is_null():
            raise RuntimeError("empty Function")
        return f
    except Exception as exc:
        tools = manifest(mechanism)["tools"]
        raise GeneratedArtifactError(
            f"CasADi {ca.__version__} cannot read {_name(mechanism)}_{name}.casadi (written by CasADi "
            f"{tools.get('casadi')}): {' '.join(str(exc).split())} Install casadi=={tools.get('casadi')} or run "
            "`make regenerate`; the 'numpy' and 'c' backends do not need these files."
        ) from None


@cache
def _casadi_map(mechanism, name, n):
    return _casadi_function(mechanism, name).map(n, "serial")


def _call_casadi(mechanism, name, inputs, geometry, n):
    import casadi as ca

    sig = signature(name, mechanism)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    for start in range(0, n, CASADI_CHUNK):
        stop = min(n, start + CASADI_CHUNK)
        m = stop - start
        F = _casadi_map(mechanism, name, m)
        args = []
        for i, _ in sig["inputs"]:
            if i in SHARED:
                args.append(ca.DM(np.asarray(geometry if i == "geometry" else inputs[i], dtype=float)))
            else:
                args.append(ca.DM(inputs[i][start:stop].reshape(m, -1).T))
        res = F(*args)
        if not isinstance(res, (list, tuple)):
            res = [res]
        for (o, shape), val in zip(sig["outputs"], res, strict=True):
            outs[o][start:stop] = np.asarray(val.full()).T.reshape((m,) + shape)
    return outs


# --- C ----------------------------------------------------------------------
# -O3 -march=native: vectorize the sample loops for this CPU (the library is
# built on the machine that runs it); -fno-math-errno makes sin/sqrt pure, so
# they vectorize (with libmvec, see the kernels' prelude); 512-bit vectors
# where the CPU has them (measured 30% faster than 256-bit on AVX-512).
# Deliberately no -ffast-math: values stay IEEE and nothing process-wide changes.
def _c_flags() -> tuple[str, ...]:
    import platform

    arch = ("-march=native", "-mprefer-vector-width=512") if platform.machine() in ("x86_64", "AMD64") \
        else ("-mcpu=native",) if platform.machine() in ("aarch64", "arm64") else ()
    return ("-O3", *arch, "-fno-math-errno", "-fPIC", "-shared", "-std=gnu99")


C_FLAGS = _c_flags()


def cache_dir() -> Path:
    base = os.environ.get("PARAKIN_CACHE_DIR")
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "parakin"


def find_compiler() -> str:
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    raise CompilerUnavailableError(
        "backend='c' needs a C compiler (set CC, or install gcc/clang); none was found. "
        "Use backend='numpy' (the default) or 'casadi' instead."
    )


def _cpu_id() -> str:
    """CPU model and flags: -march=native code must not be reused on another CPU
    sharing the cache folder."""
    try:
        with open("/proc/cpuinfo") as fh:
            lines = [ln for ln in fh if ln.startswith(("model name", "flags", "Features", "CPU part"))]
        return "".join(sorted(set(lines)))
    except OSError:
        import platform

        return platform.machine() + platform.processor()


def _compiler_id(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else cc
    except (OSError, subprocess.SubprocessError):
        return cc


@cache
def _c_library(mechanism: str):
    source = _verified_bytes(mechanism, f"{_name(mechanism)}_kernels.c")
    cc = find_compiler()
    key = hashlib.sha256(
        source + "\0".join((_compiler_id(cc), _cpu_id()) + C_FLAGS).encode() + sys.platform.encode()
    ).hexdigest()[:20]
    lib_path = cache_dir() / f"{_name(mechanism)}_kernels_{key}.so"
    with _lock:
        if not lib_path.exists():
            lib_path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=lib_path.parent) as tmp:
                src = Path(tmp) / "kernels.c"
                src.write_bytes(source)
                tmp_lib = Path(tmp) / "kernels.so"
                proc = subprocess.run([cc, *C_FLAGS, str(src), "-o", str(tmp_lib), "-lm"],
                                      capture_output=True, text=True)
                if proc.returncode != 0:
                    raise CompilerUnavailableError(
                        f"compiling the generated C kernels with {cc} failed:\n{proc.stderr[-2000:]}"
                    )
                os.replace(tmp_lib, lib_path)  # atomic: concurrent processes see a whole file
    try:
        return ctypes.CDLL(str(lib_path))
    except OSError as exc:
        raise GeneratedArtifactError(f"cannot load the compiled kernels {lib_path}: {exc}") from None


def compile_c(mechanism: str = "prs3") -> Path:
    """Compile (or find in the cache) the C kernels; returns the library path."""
    return Path(_c_library(mechanism)._name)


@cache
def _c_function(mechanism, name):
    lib = _c_library(mechanism)
    fn = getattr(lib, f"parakin_{_name(mechanism)}_{name}")
    sig = signature(name, mechanism)
    fn.restype = None
    fn.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * (len(sig["inputs"]) + len(sig["outputs"]))
    return fn


def _call_c(mechanism, name, inputs, geometry, n):
    fn = _c_function(mechanism, name)
    sig = signature(name, mechanism)
    args = []
    keep = []
    for i, _ in sig["inputs"]:
        arr = np.ascontiguousarray(geometry if i == "geometry" else inputs[i], dtype=np.float64)
        keep.append(arr)
        args.append(arr.ctypes.data)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    args += [outs[o].ctypes.data for o, _ in sig["outputs"]]
    fn(n, *args)
    return outs


_CALLS = {"numpy": _call_numpy, "casadi": _call_casadi, "c": _call_c}


def clear_caches() -> None:
    """Forget loaded evaluators (after regenerating or swapping generated files)."""
    for f in (manifest, signature, _numpy_module, _casadi_function, _casadi_map, _c_library, _c_function):
        f.cache_clear()


def evaluate(name: str, inputs: dict, geometry, n: int, backend: str = "numpy",
             mechanism: str = "prs3") -> dict:
    """Evaluate generated evaluator ``name`` on ``n`` samples.

    ``inputs`` maps input names to C-contiguous float64 arrays ``(n, k)``;
    returns output name -> ``(n,) + shape`` arrays."""
    if backend not in _CALLS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if n == 0:
        return {o: np.empty((0,) + shape) for o, shape in signature(name, mechanism)["outputs"]}
    return _CALLS[backend](mechanism, name, inputs, geometry, n)
