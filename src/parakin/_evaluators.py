"""Loading and calling the generated evaluators (generated/ = parakin._generated).

Three backends evaluate the same generated programs:

``numpy``
    the generated NumPy module (batch first), called on chunks of the batch
    small enough to keep its temporaries in cache;
``casadi``
    the serialized CasADi Functions, evaluated by CasADi's VM through
    ``Function.map`` over the batch;
``c``
    the generated batch-loop C kernels, compiled once per machine into a cache
    folder (``$PARAKIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/parakin``, else
    ``~/.cache/parakin``) and called through ctypes directly on NumPy buffers.
    Compilation happens at the first call, never at import.

What is loaded is what was verified.  Every generated file a backend reads
is compared with its sha256 in MANIFEST.json, and the bytes compared are the
bytes used: ``numpy_<name>.py`` (and the package marker ``__init__.py``) for
'numpy', compiled here from those bytes and never imported (so no
``__pycache__`` file and no package ``__init__`` runs); each
``casadi/<name>_<f>.casadi`` for 'casadi'; ``<name>_kernels.c`` for 'c',
whose compiled library is hashed in turn (see :func:`compile_c`).  The other
listed files (headers, CasADi's C, PAPER_CHECK.md) are never loaded;
:func:`check_files` checks all of them (``parakin info`` reports it).

All backends take sample-major arrays ``(n,) + port shape`` and return the
same; :mod:`parakin.prs3` does the validation and reshaping.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import threading
import types
from functools import cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _blocked_status, _cache, _status, batch_threads
from ._cache import cache_dir
from .errors import CompilerUnavailableError, GeneratedArtifactError

__all__ = ["BACKENDS", "cache_dir", "check_files", "compile_c", "evaluate", "manifest", "signature"]

BACKENDS = ("numpy", "casadi", "c")
# inputs shared by the whole batch (as in derive/emit.py): ``geometry`` is the
# ``geometry`` argument of evaluate(), the others come unbatched in ``inputs``
SHARED = _status.SHARED  # (one definition: the status writers and the callers must agree)
NUMPY_CHUNK = 8192  # samples per NumPy chunk: 64 kB temporaries stay in L2 (measured optimum)
CASADI_CHUNK = 65536

_lock = threading.Lock()


def _package(mechanism: str) -> str:
    return f"parakin._generated.{mechanism}"


def _is_folder(mechanism: str) -> bool:
    return os.sep in mechanism or "/" in mechanism


def _root(mechanism: str) -> Path:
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


def _name(mechanism: str) -> str:
    """The mechanism's name (file and symbol prefix)."""
    return Path(mechanism).name if _is_folder(mechanism) else mechanism


@cache
def manifest(mechanism: str = "prs3") -> dict:
    """The MANIFEST.json written by derive/ (signatures, op counts, hashes)."""
    try:
        text = (_root(mechanism) / "MANIFEST.json").read_text(encoding="utf-8")
        data = json.loads(text)
        if not isinstance(data.get("signatures"), dict) or not isinstance(data.get("files"), dict):
            raise KeyError("signatures/files")
        return data
    except (OSError, ValueError, KeyError, AttributeError) as exc:  # ValueError: bad JSON or UTF-8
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
        data = (_root(mechanism) / rel).read_bytes()
    except OSError:
        raise GeneratedArtifactError(
            f"generated file {_name(mechanism)}/{rel} is missing or unreadable; run `make regenerate`"
        ) from None
    if expected is None or hashlib.sha256(data).hexdigest() != expected:
        raise GeneratedArtifactError(
            f"generated file {_name(mechanism)}/{rel} does not match MANIFEST.json (edited or "
            "corrupt); run `make regenerate`"
        )
    return data


def check_files(mechanism: str = "prs3") -> list[str]:
    """Every file MANIFEST.json lists, compared with its sha256.

    Returns
    -------
    problems : list of str
        One line per missing or differing file (empty: all match)."""
    prefix = f"{_name(mechanism)}/"
    problems = []
    for rel in sorted(manifest(mechanism)["files"]):
        if not rel.startswith(prefix) or ".." in Path(rel).parts:
            problems.append(f"{rel}: not a file of {_name(mechanism)}")
            continue
        try:
            _verified_bytes(mechanism, rel[len(prefix):])
        except GeneratedArtifactError as exc:
            problems.append(str(exc))
    return problems


# --- NumPy --------------------------------------------------------------------
@cache
def _numpy_module(mechanism: str):
    """The generated NumPy module, compiled from the verified source bytes.

    Never imported: an import would run the package's ``__init__.py`` and
    prefer a ``__pycache__/*.pyc`` whose content nobody checked."""
    name = _name(mechanism)
    if f"{name}/__init__.py" in manifest(mechanism)["files"]:
        _verified_bytes(mechanism, "__init__.py")  # the package marker, part of the Python code
    source = _verified_bytes(mechanism, f"numpy_{name}.py")
    path = _root(mechanism) / f"numpy_{name}.py"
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


def _call_numpy(mechanism, name, inputs, geometry, n):
    """The generated NumPy function on chunks of the batch.  It is batch first, like
    ``inputs`` (``(n, k)``), so a chunk is a slice (no copy) and its outputs go straight
    into place; the chunks bound the temporaries of the straight-line program."""
    fn = getattr(_numpy_module(mechanism), name)
    sig = signature(name, mechanism)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for start in range(0, n, NUMPY_CHUNK):
            stop = min(n, start + NUMPY_CHUNK)
            res = fn(*(geometry if i == "geometry" else inputs[i] if i in SHARED else inputs[i][start:stop]
                       for i, _ in sig["inputs"]))
            for (o, _), val in zip(sig["outputs"], res, strict=True):
                outs[o][start:stop] = val
    return outs


# --- CasADi -------------------------------------------------------------------
@cache
def _casadi_function(mechanism, name):
    import casadi as ca

    rel = f"casadi/{_name(mechanism)}_{name}.casadi"
    data = _verified_bytes(mechanism, rel)
    try:
        # the verified bytes themselves (Function.load would read the file again)
        f = ca.StringDeserializer(data.decode("ascii")).unpack()
        if not isinstance(f, ca.Function) or f.is_null():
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


class _Library(NamedTuple):
    lib: ctypes.CDLL
    path: Path  # the verified file in the cache


_MEMFDS: list[int] = []  # kept open: glibc identifies a loaded library by its path name


def _dlopen(data: bytes, lib_path: Path) -> ctypes.CDLL:
    """Load the library from the verified bytes ``data``.

    On Linux the bytes go into an anonymous in-memory file first, so what is
    mapped is exactly what was hashed: a cache file truncated or replaced
    afterwards (SIGBUS for a mapped file) cannot affect this process."""
    if hasattr(os, "memfd_create"):
        fd = -1
        try:
            fd = os.memfd_create(lib_path.name, os.MFD_CLOEXEC)
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            lib = ctypes.CDLL(f"/proc/self/fd/{fd}")
            _MEMFDS.append(fd)
            return lib
        except OSError:  # no memfd or /proc (a container), noexec memfds: load the file itself
            if fd >= 0:
                os.close(fd)
    return ctypes.CDLL(str(lib_path))


def _library_record(lib_path: Path) -> Path:
    return lib_path.with_suffix(".json")


def _verified_library(lib_path: Path, origin: dict) -> bytes | None:
    """The cached library's bytes if its record says they were built from
    ``origin`` (the sha256 of the generated kernels file and of the source cut
    from it) and still hash to what was built; else None."""
    try:
        record = json.loads(_library_record(lib_path).read_text(encoding="utf-8"))
        data = lib_path.read_bytes()
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or any(record.get(k) != v for k, v in origin.items()):
        return None
    if record.get("library_sha256") != hashlib.sha256(data).hexdigest():
        return None
    return data


def _compile_error(cc: str, proc: subprocess.CompletedProcess) -> CompilerUnavailableError:
    lines = [ln.strip() for ln in (proc.stderr or "").splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error" in ln.lower()] or lines[-1:]
    detail = " | ".join(errors[:3])[:400] or "no message"
    return CompilerUnavailableError(
        f"compiling the generated C kernels with {cc} failed (exit status {proc.returncode}): {detail}; "
        "set CC to a working C compiler, or use backend='numpy'"
    )


def _build_library(cc: str, source: bytes, origin: dict, lib_path: Path) -> None:
    """Compile ``source`` into ``lib_path``; its record is written last, so a
    library without a (matching) record is never used."""
    folder = lib_path.parent
    _cache.remove_stale_builds(folder)
    tmp = _cache.build_folder(folder)
    try:
        try:
            _library_record(lib_path).unlink(missing_ok=True)  # from here the old library is invalid
            src = tmp / "kernels.c"
            src.write_bytes(source)
        except OSError as exc:
            raise _cache.cache_error(folder, exc, "write to") from None
        tmp_lib = tmp / "kernels.so"
        try:
            proc = subprocess.run([cc, *C_FLAGS, str(src), "-o", str(tmp_lib), "-lm"],
                                  capture_output=True, text=True)
        except OSError as exc:
            raise CompilerUnavailableError(f"cannot run the C compiler {cc}: {exc.strerror or exc}; "
                                           "set CC to a working C compiler, or use backend='numpy'") from None
        if proc.returncode != 0:
            raise _compile_error(cc, proc)
        if not tmp_lib.is_file() or tmp_lib.stat().st_size == 0:
            raise CompilerUnavailableError(
                f"the C compiler {cc} exited 0 but wrote no library; set CC to a working C compiler, "
                "or use backend='numpy'")
        try:
            data = tmp_lib.read_bytes()
            os.replace(tmp_lib, lib_path)  # atomic: other processes see a whole file
            record = {"format": 2, **origin, "library_sha256": hashlib.sha256(data).hexdigest(),
                      "compiler": _compiler_id(cc), "flags": list(C_FLAGS)}
            _cache.write_file_atomically(_library_record(lib_path), (json.dumps(record, indent=1) + "\n").encode(),
                                         tmp)
        except OSError as exc:
            raise _cache.cache_error(folder, exc, "write to") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _kernel_source(mechanism: str, name: str) -> tuple[bytes, str]:
    """The C source of one evaluator (the kernels' prelude, its kernel and its status function)
    and the sha256 of the generated kernels file it is cut from.

    Cut from the verified ``<name>_kernels.c`` (compiling one evaluator instead of all
    of them takes seconds instead of a minute); derive/ writes each kernel as its
    comment block, ``void <prefix><name>(...)`` and a body closed by ``}`` alone on a line."""
    data = _verified_bytes(mechanism, f"{_name(mechanism)}_kernels.c")
    if name == FORWARD:  # Newton forward kinematics calls several kernels: the whole file, then it
        forward = f"{_name(mechanism)}_forward.c"
        if f"{_name(mechanism)}/{forward}" not in manifest(mechanism)["files"]:
            raise GeneratedArtifactError(f"no generated {forward} for {mechanism!r}; run `make regenerate`")
        from .forward_c import packed_source  # (imports this module)

        return (data + b"\n" + _verified_bytes(mechanism, forward)
                + packed_source(f"parakin_{_name(mechanism)}_").encode(), hashlib.sha256(data).hexdigest())
    if name == CONDITION:  # the condition-number kernel calls the jacobian kernel: that one, then it
        cond = f"{_name(mechanism)}_condition.c"
        if f"{_name(mechanism)}/{cond}" not in manifest(mechanism)["files"]:
            raise GeneratedArtifactError(f"no generated {cond} for {mechanism!r}; run `make regenerate`")
        source, file_sha = _kernel_source(mechanism, "jacobian")
        return source + b"\n" + _verified_bytes(mechanism, cond), file_sha
    text = data.decode("utf-8")
    prefix = f"parakin_{_name(mechanism)}_"
    sig = signature(name, mechanism)  # GeneratedArtifactError for an unknown evaluator
    # the joint-limit kernel whose bit 64 the status decides in the same call (parakin._status)
    limit = _status.limit_evaluator(name, manifest(mechanism)["signatures"])
    try:
        first = text.index(f"\nvoid {prefix}")
        prelude = text[:text.rindex("\n/* ", 0, first) + 1]
    except ValueError:
        raise GeneratedArtifactError(f"generated file {_name(mechanism)}_kernels.c has no kernel; "
                                     "run `make regenerate`") from None
    kernels = [_cut_kernel(mechanism, text, prefix, k) for k in ([name] + ([limit[0]] if limit else []))]
    source = (prelude + "\n".join(kernels) + "\n" + _status.status_source(prefix, name, sig, limit) + "\n"
              + _blocked_status.chunk_source(prefix, name, sig, limit))
    return source.encode("utf-8"), hashlib.sha256(data).hexdigest()


def _cut_kernel(mechanism: str, text: str, prefix: str, name: str) -> str:
    """Kernel ``name`` with its comment block, cut from the generated kernels file's ``text``."""
    try:
        start = text.index(f"\nvoid {prefix}{name}(")
        begin = text.rindex("\n/* ", 0, start) + 1
        end = text.index("\n}\n", start) + 3
    except ValueError:
        raise GeneratedArtifactError(f"generated file {_name(mechanism)}_kernels.c has no kernel {name!r}; "
                                     "run `make regenerate`") from None
    return text[begin:end]


FORWARD = "forward"  # the library of <name>_forward.c (with all kernels) in _c_library
CONDITION = "condition"  # the library of <name>_condition.c (with the jacobian kernel)
ANNOUNCE = True  # the note on stderr before a compilation (parakin compile reports by itself)


def _announce(mechanism: str, name: str, folder: Path) -> None:
    if not ANNOUNCE:
        return
    from .progress import note  # above a progress bar, if one is shown

    note(f"compiling C kernels for {_name(mechanism)}: {name} (once; cached in {folder})")


@cache
def _c_library(mechanism: str, name: str) -> _Library:
    """The compiled kernel of evaluator ``name`` of ``mechanism``, verified and loaded.

    The cache holds ``<mech>_<name>_<key>.so`` (``key``: hash of the source,
    compiler, CPU and flags) and its record ``<mech>_<name>_<key>.json``
    with the sha256 of the source it was built from and of the library.  A
    library whose record is missing or does not match is rebuilt once; if the
    rebuilt one does not match either, :class:`GeneratedArtifactError`."""
    source, file_sha = _kernel_source(mechanism, name)
    origin = {"source_sha256": file_sha, "kernel_source_sha256": hashlib.sha256(source).hexdigest()}
    cc = find_compiler()
    key = hashlib.sha256(
        source + "\0".join((_compiler_id(cc), _cpu_id()) + C_FLAGS).encode() + sys.platform.encode()
    ).hexdigest()[:20]
    folder = cache_dir()
    lib_path = folder / f"{_name(mechanism)}_{name}_{key}.so"
    with _locks[(mechanism, name)]:
        data = _verified_library(lib_path, origin)  # a read-only cache with a good library is fine
        if data is None:
            _cache.ensure_folder(folder)
            with _cache.locked(folder, lib_path.name):
                data = _verified_library(lib_path, origin)  # another process may have built it meanwhile
                if data is None:
                    _announce(mechanism, name, folder)
                    _build_library(cc, source, origin, lib_path)
                    data = _verified_library(lib_path, origin)
            if data is None:
                raise GeneratedArtifactError(
                    f"the compiled C kernels {lib_path} do not match their record {_library_record(lib_path).name} "
                    "even after a rebuild (is another program writing the cache?); set PARAKIN_CACHE_DIR to a "
                    "private folder")
    try:
        return _Library(_dlopen(data, lib_path), lib_path)
    except OSError as exc:
        raise GeneratedArtifactError(f"cannot load the compiled kernels {lib_path}: {exc}; delete it to rebuild "
                                     "it") from None


class _Locks(dict):
    """One lock per (mechanism, evaluator): different evaluators compile in parallel."""

    def __missing__(self, k):
        with _lock:
            return self.setdefault(k, threading.Lock())


_locks = _Locks()


def compile_c(mechanism: str = "prs3", evaluator: str | None = None, threads: int | None = None) -> Path:
    """Compile (or find in the cache) C kernels; returns a library path.

    Parameters
    ----------
    mechanism : str
        Built-in name or generated folder.
    evaluator : str, optional
        One evaluator (what a first call compiles, a few seconds); None: all of them and the
        condition-number kernel, ``threads`` compilers at a time (default: all cores), e.g. for
        ``parakin compile``.
    threads : int, optional
        Parallel compilers when compiling all.

    Returns
    -------
    Path
        The evaluator's library (with ``evaluator=None``: ``inverse_kinematics``'s, or the first's).

    Raises
    ------
    CompilerUnavailableError
        No C compiler, or it fails (or exits 0 without writing the library).
    GeneratedArtifactError
        The cache folder cannot be written (a file, read-only, full), or the
        library does not match its record even after a rebuild."""
    if evaluator is not None:
        return _c_library(mechanism, evaluator).path
    from concurrent.futures import ThreadPoolExecutor

    names = list(manifest(mechanism)["signatures"])
    if f"{_name(mechanism)}/{_name(mechanism)}_condition.c" in manifest(mechanism)["files"]:
        names.append(CONDITION)  # conditioning and workspace maps on backend 'c'
    if threads == 1:  # in this thread: a signal interrupts the one running compiler
        paths = {nm: _c_library(mechanism, nm).path for nm in names}
        return paths.get("inverse_kinematics", paths[names[0]])
    with ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1) as pool:
        paths = dict(zip(names, pool.map(lambda nm: _c_library(mechanism, nm).path, names), strict=True))
    return paths.get("inverse_kinematics", paths[names[0]])


class CKernel(NamedTuple):
    """A loaded kernel and its status functions (ctypes, argument types set): ``status`` without,
    ``status_limits`` with the joint-limit vector (:mod:`parakin._status`)."""

    kernel: object
    status: object
    status_limits: object


@cache
def _c_function(mechanism, name):
    lib = _c_library(mechanism, name).lib
    prefix = f"parakin_{_name(mechanism)}_"
    sig = signature(name, mechanism)
    ports = len(sig["inputs"]) + len(sig["outputs"])
    fn = getattr(lib, f"{prefix}{name}")
    fn.restype = None
    fn.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * ports
    common = [ctypes.c_long] + [ctypes.c_void_p] * ports + [ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                                            ctypes.c_int]
    st = getattr(lib, _status.status_symbol(prefix, name))
    st.restype = ctypes.c_int
    st.argtypes = common + [ctypes.c_void_p]  # ..., status
    stl = getattr(lib, _status.status_limits_symbol(prefix, name))
    stl.restype = ctypes.c_int
    stl.argtypes = common + [ctypes.c_void_p, ctypes.c_void_p]  # ..., check_limits (None: no limit bit), status
    return CKernel(fn, st, stl)


def _c_args(mechanism, name, inputs, geometry, n):
    sig = signature(name, mechanism)
    args = []
    keep = []
    for i, _ in sig["inputs"]:
        arr = np.ascontiguousarray(geometry if i == "geometry" else inputs[i], dtype=np.float64)
        keep.append(arr)
        args.append(arr.ctypes.data)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    args += [outs[o].ctypes.data for o, _ in sig["outputs"]]
    return args, keep, outs


def _call_c(mechanism, name, inputs, geometry, n):
    args, _keep, outs = _c_args(mechanism, name, inputs, geometry, n)
    _c_function(mechanism, name).kernel(n, *args)
    return outs


def _chunked(name: str, mechanism: str, n: int, threads: int) -> bool:
    """Whether a batch goes through :mod:`parakin._chunked_c` (blocks in cache, chunks on threads):
    beyond two blocks (where a second pass for the status would read the batch from memory again),
    or on more than one thread."""
    if n < batch_threads.SPLITS_FROM:  # (the control loop's case, decided at once)
        return False
    block = _blocked_status.block_size(signature(name, mechanism))
    return n >= 2 * block and (threads > 1 or _STATUS_IN_BLOCKS)


_STATUS_IN_BLOCKS = True  # False: large batches on one thread take the whole-batch status (benchmarks compare)


def evaluate_status(name: str, inputs: dict, geometry, n: int, mechanism: str, tol: float, screen: float,
                    length: float, accuracy: bool, threads: int = 1, limits: np.ndarray | None = None,
                    with_status: bool = False) -> tuple:
    """Evaluate on backend 'c' with the per-sample status of :mod:`parakin._status`.

    ``threads``: at most that many threads (:func:`parakin.batch_threads.requested`); large
    batches are evaluated by :mod:`parakin._chunked_c`, with the same outputs and status.
    ``limits``: the limit kernel's ``limits`` vector (C-contiguous float64): the status sets the
    joint-limit bit 64 in the same call (an evaluator with a pose, :func:`has_limit_bit`); None:
    no limit check.  ``with_status``: also return the status bytes.

    Returns
    -------
    outputs : dict
        As :func:`evaluate`.
    bad : int
        Samples whose status is not 0 (0: :func:`parakin.validity.validity` and
        :func:`parakin.accuracy.check_accuracy` would accept every sample, and with ``limits``
        every sample is inside the limits).
    status : ndarray of uint8, shape (n,)
        With ``with_status`` only: the bits of :data:`parakin._status.STATUS_BITS`."""
    if n == 0:
        out = evaluate(name, inputs, geometry, n, "c", mechanism), 0
        return (*out, np.zeros(0, dtype=np.uint8)) if with_status else out
    if limits is not None and not has_limit_bit(mechanism, name):
        raise ValueError(f"evaluator {name!r} of {mechanism!r} has no joint-limit bit")
    lim_ptr = None if limits is None else limits.ctypes.data
    if _chunked(name, mechanism, n, threads):
        from . import _chunked_c

        outs, bad, status = _chunked_c.evaluate(name, inputs, geometry, n, mechanism, threads, tol, screen, length,
                                                accuracy, limits)
        return (outs, bad, status) if with_status else (outs, bad)
    args, _keep, outs = _c_args(mechanism, name, inputs, geometry, n)
    status = np.empty(n, dtype=np.uint8)
    bad = _c_function(mechanism, name).status_limits(n, *args, tol, screen, length, int(accuracy), lim_ptr,
                                                     status.ctypes.data)
    return (outs, bad, status) if with_status else (outs, bad)


@cache
def has_limit_bit(mechanism: str, name: str) -> bool:
    """Whether evaluator ``name``'s C status can decide the joint-limit bit itself (it takes the
    pose and the mechanism has a limit kernel: :func:`parakin._status.limit_evaluator`)."""
    return _status.limit_evaluator(name, manifest(mechanism)["signatures"]) is not None


_CALLS = {"numpy": _call_numpy, "casadi": _call_casadi, "c": _call_c}


def clear_caches() -> None:
    """Forget loaded evaluators (after regenerating or swapping generated files)."""
    for f in (manifest, signature, _numpy_module, _casadi_function, _casadi_map, _c_library, _c_function,
              has_limit_bit):
        f.cache_clear()
    from . import _chunked_c, call_slots  # (import this module)

    _chunked_c._functions.cache_clear()
    call_slots.clear_caches()


def evaluate(name: str, inputs: dict, geometry, n: int, backend: str = "numpy",
             mechanism: str = "prs3", threads: int = 1) -> dict:
    """Evaluate generated evaluator ``name`` on ``n`` samples.

    ``inputs`` maps input names to C-contiguous float64 arrays ``(n, k)``;
    returns output name -> ``(n,) + shape`` arrays.  ``threads``: on backend 'c',
    a large batch is cut into chunks on at most that many threads (the same outputs)."""
    if backend not in _CALLS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if n == 0:
        return {o: np.empty((0,) + shape) for o, shape in signature(name, mechanism)["outputs"]}
    if backend == "c" and threads > 1 and _chunked(name, mechanism, n, threads):
        from . import _chunked_c

        return _chunked_c.evaluate(name, inputs, geometry, n, mechanism, threads)[0]
    return _CALLS[backend](mechanism, name, inputs, geometry, n)
