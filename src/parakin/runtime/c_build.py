"""Compile one library of generated C kernels, keep it in the cache, load it verified.

The cache holds ``<mech>_<name>_<key>.so`` (``key``: hash of the source, compiler, CPU
and flags) and its record ``<mech>_<name>_<key>.json`` with the sha256 of the source it
was built from and of the library; a library is loaded only if it hashes to its record
and is a whole shared library (:func:`elf_problem`: a truncated file whose record was
rewritten would crash the loader), else it is rebuilt; compilation happens at the first call, never at
import (:func:`c_library`), or all at once (:func:`compile_c`, ``parakin compile``).
:func:`c_function` and :func:`c_args` take one evaluator's kernel and status functions
from its library and lay its arguments out for ctypes.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import shutil
import struct
import subprocess
import sys
import sysconfig
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np

from parakin import files
from parakin.errors import CompilerUnavailableError, GeneratedArtifactError
from parakin.progress import note
from parakin.runtime import c_status as _status
from parakin.runtime import cache as _cache
from parakin.runtime.artifacts import manifest, signature, stem
from parakin.runtime.c_sources import CONDITION, kernel_source
from parakin.runtime.cache import cache_dir
from parakin.runtime.memo import loaded

__all__ = ["ANNOUNCE", "C_FLAGS", "CKernel", "Library", "c_args", "c_function", "c_library", "compile_c",
           "compiler_works", "find_compiler", "python_extension"]

_lock = threading.Lock()
# Caps on what is read from the cache: the largest generated library is about 1 MB
# (upu3's forward kinematics), its record under 1 KB; /proc/cpuinfo is ~1.5 KB a core.
LIBRARY_LIMIT = 256 * 2**20
RECORD_LIMIT = 64 * 2**10
CPUINFO_LIMIT = 16 * 2**20


# --- C ----------------------------------------------------------------------
# -O3 -march=native: vectorize the sample loops for this CPU (the library is
# built on the machine that runs it); -fno-math-errno makes sin/sqrt pure, so
# they vectorize (with libmvec, see the kernels' prelude); 512-bit vectors
# where the CPU has them (measured 30% faster than 256-bit on AVX-512).
# Deliberately no -ffast-math: values stay IEEE and nothing process-wide changes.
def _c_flags() -> tuple[str, ...]:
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
        "Use backend='numpy' or 'casadi' instead."
    )


# a function the kernels' compiler must turn into a shared library with the kernels' flags
# (-march=native: a compiler that does not know this CPU fails here, not at the first kernel)
_PROBE = b"double parakin_probe(double x) { return x * 2.0; }\n"
_PROBE_TIMEOUT = 60.0  # s: a working cc takes about 50 ms on the 2-core test machine


def compiler_works() -> bool:
    """Whether a C compiler is found and builds a shared library with the kernels' flags (the
    probe's source on its standard input: nothing written but the compiler's own output, in a
    temporary folder removed after).  What ``backend='auto'`` asks (:func:`parakin.runtime.evaluators.auto_backend`)."""
    try:
        cc = find_compiler()
    except CompilerUnavailableError:
        return False
    with tempfile.TemporaryDirectory(prefix="parakin-probe-") as tmp:
        lib = Path(tmp) / "probe.so"
        try:
            proc = subprocess.run([cc, *C_FLAGS, "-x", "c", "-", "-o", str(lib)], input=_PROBE, capture_output=True,
                                  timeout=_PROBE_TIMEOUT)
        except (OSError, subprocess.SubprocessError):
            return False
        return proc.returncode == 0 and lib.is_file() and lib.stat().st_size > 0


def cpu_id() -> str:
    """CPU model and flags: -march=native code must not be reused on another CPU
    sharing the cache folder."""
    try:
        text = files.read_text("/proc/cpuinfo", limit=CPUINFO_LIMIT, what="CPU description")
    except ValueError:  # FileAccessError: no /proc (not Linux), or unreadable
        return platform.machine() + platform.processor()
    lines = [ln + "\n" for ln in text.splitlines() if ln.startswith(("model name", "flags", "Features", "CPU part"))]
    return "".join(sorted(set(lines)))


def compiler_id(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else cc
    except (OSError, subprocess.SubprocessError):
        return cc


class Library(NamedTuple):
    lib: ctypes.CDLL
    path: Path  # the verified file in the cache


_MEMFDS: list[int] = []  # kept open: glibc identifies a loaded library by its path name


def dlopen(data: bytes, lib_path: Path) -> ctypes.CDLL:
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


# --- the structure of a shared library ------------------------------------------
# A file whose hash matches its record may still be damaged (truncated, then its record
# rewritten): the loader maps each segment where its program header says, and touching a
# page past the end of the file is SIGBUS.  So the header and every table and segment it
# points to must lie inside the bytes before they are loaded.
_ELF_MACHINES = {"x86_64": 62, "amd64": 62, "aarch64": 183, "arm64": 183, "ppc64le": 21, "ppc64": 21,
                 "s390x": 22, "riscv64": 243, "i386": 3, "i686": 3, "x86": 3}
# (header, program header, section header) layouts by ELF class: 1 = 32-bit, 2 = 64-bit
_ELF_LAYOUT = {1: ("HHIIIIIHHHHHH", "IIIIIIII", "IIIIIIIIII"),
               2: ("HHIQQQIHHHHHH", "IIQQQQQQ", "IIQQQQIIQQ")}
_ET_DYN, _PT_LOAD, _PT_DYNAMIC, _SHT_NOBITS = 3, 1, 2, 8
_MAX_HEADERS = 4096  # program or section headers: gcc writes about 10 and 30


def elf_problem(data: bytes) -> str | None:
    """What makes ``data`` unfit to load as a shared library of this host, or None.

    Checks the ELF header (class, byte order and machine of this process), that the
    program and section header tables lie inside the file, and that every segment's
    file bytes (``p_offset + p_filesz``) and every section's do.  Not a validation of
    the code, only of what the loader maps."""
    if not sys.platform.startswith(("linux", "freebsd")):
        return None  # Mach-O, PE: the hash check alone
    if len(data) < 16 or data[:4] != b"\x7fELF":
        return "not an ELF file"
    cls, order = data[4], data[5]
    if cls != (2 if sys.maxsize > 2**32 else 1) or order != (1 if sys.byteorder == "little" else 2):
        return f"ELF class {cls}, byte order {order}: not this host's"
    end = "<" if order == 1 else ">"
    head, ph_fmt, sh_fmt = (struct.Struct(end + f) for f in _ELF_LAYOUT[cls])
    if len(data) < 16 + head.size:
        return "the ELF header is cut off"
    (e_type, machine, _, _, phoff, shoff, _, ehsize, phentsize, phnum, shentsize, shnum,
     shstrndx) = head.unpack_from(data, 16)
    host = _ELF_MACHINES.get(platform.machine().lower())
    if e_type != _ET_DYN or (host is not None and machine != host) or ehsize != 16 + head.size:
        return f"ELF type {e_type}, machine {machine}: not a shared library for this host"
    if phentsize != ph_fmt.size or not 1 <= phnum <= _MAX_HEADERS or phoff + phnum * phentsize > len(data):
        return f"program header table ({phnum} at offset {phoff}) is not inside the {len(data)}-byte file"
    if shnum and (shentsize != sh_fmt.size or shnum > _MAX_HEADERS or shoff + shnum * shentsize > len(data)
                  or shstrndx >= shnum):
        return f"section header table ({shnum} at offset {shoff}) is not inside the {len(data)}-byte file"
    return _segment_problem(data, ph_fmt, phoff, phnum, cls) or _section_problem(data, sh_fmt, shoff, shnum)


def _segment_problem(data: bytes, fmt: struct.Struct, phoff: int, phnum: int, cls: int) -> str | None:
    kinds = set()
    for i in range(phnum):
        fields = fmt.unpack_from(data, phoff + i * fmt.size)
        # ELF64: type, flags, offset, vaddr, paddr, filesz, memsz, align; ELF32: flags after memsz
        p_type, offset, filesz, memsz = (fields[0], fields[2], fields[5], fields[6]) if cls == 2 \
            else (fields[0], fields[1], fields[4], fields[5])
        kinds.add(p_type)
        if offset + filesz > len(data):
            return f"segment {i} (bytes {offset} to {offset + filesz}) ends past the end of the {len(data)}-byte file"
        if p_type == _PT_LOAD and filesz > memsz:
            return f"segment {i} holds more file bytes ({filesz}) than memory ({memsz})"
    if not {_PT_LOAD, _PT_DYNAMIC} <= kinds:
        return "no loadable segment or no dynamic section"
    return None


def _section_problem(data: bytes, fmt: struct.Struct, shoff: int, shnum: int) -> str | None:
    for i in range(shnum):
        # name, type, flags, addr, offset, size, ... in both classes
        _, sh_type, _, _, offset, size = fmt.unpack_from(data, shoff + i * fmt.size)[:6]
        if sh_type != _SHT_NOBITS and offset + size > len(data):
            return f"section {i} (bytes {offset} to {offset + size}) ends past the end of the {len(data)}-byte file"
    return None


def library_record(lib_path: Path) -> Path:
    return lib_path.with_suffix(".json")


def verified_library(lib_path: Path, origin: dict, report: bool = False) -> bytes | None:
    """The cached library's bytes if its record says they were built from
    ``origin`` (the entries of the record checked; for a kernel, the sha256 of the
    source compiled), they still hash to what was built and they are a whole shared
    library (:func:`elf_problem`); else None.  ``report``: say on stderr when
    the only fault is a damaged file (it is rebuilt next)."""
    try:
        record = json.loads(files.read_text(library_record(lib_path), limit=RECORD_LIMIT, what="library record"))
        data = files.read_bytes(lib_path, limit=LIBRARY_LIMIT, what="compiled library")
    except (OSError, ValueError):  # FileAccessError and JSON errors are ValueErrors
        return None
    if not isinstance(record, dict) or any(record.get(k) != v for k, v in origin.items()):
        return None
    if record.get("library_sha256") != hashlib.sha256(data).hexdigest():
        return None
    problem = elf_problem(data)
    if problem is not None:
        if report:
            note(f"the cached library {lib_path} matches its record but is damaged ({problem}); rebuilding it")
        return None
    return data


def compile_error(cc: str, proc: subprocess.CompletedProcess) -> CompilerUnavailableError:
    lines = [ln.strip() for ln in (proc.stderr or "").splitlines() if ln.strip()]
    errors = [ln for ln in lines if "error" in ln.lower()] or lines[-1:]
    detail = " | ".join(errors[:3])[:400] or "no message"
    return CompilerUnavailableError(
        f"compiling the generated C kernels with {cc} failed (exit status {proc.returncode}): {detail}; "
        "set CC to a working C compiler, or use backend='numpy'"
    )


def build_library(cc: str, source: bytes, origin: dict, lib_path: Path, extra_flags: tuple[str, ...] = ()) -> None:
    """Compile ``source`` into ``lib_path``; its record is written last, so a
    library without a (matching) record is never used.  ``extra_flags``: after :data:`C_FLAGS`
    (the Python headers' folder of :func:`python_extension`)."""
    folder = lib_path.parent
    _cache.remove_stale_builds(folder)
    tmp = _cache.build_folder(folder)
    try:
        try:
            library_record(lib_path).unlink(missing_ok=True)  # from here the old library is invalid
            src = tmp / "kernels.c"
            src.write_bytes(source)
        except OSError as exc:
            raise _cache.cache_error(folder, exc, "write to") from None
        tmp_lib = tmp / "kernels.so"
        try:
            proc = subprocess.run([cc, *C_FLAGS, *extra_flags, str(src), "-o", str(tmp_lib), "-lm"],
                                  capture_output=True, text=True)
        except OSError as exc:
            raise CompilerUnavailableError(f"cannot run the C compiler {cc}: {exc.strerror or exc}; "
                                           "set CC to a working C compiler, or use backend='numpy'") from None
        if proc.returncode != 0:
            raise compile_error(cc, proc)
        if not tmp_lib.is_file() or tmp_lib.stat().st_size == 0:
            raise CompilerUnavailableError(
                f"the C compiler {cc} exited 0 but wrote no library; set CC to a working C compiler, "
                "or use backend='numpy'")
        try:
            data = files.read_bytes(tmp_lib, limit=LIBRARY_LIMIT, what="compiled library")
            problem = elf_problem(data)
            if problem is not None:  # never installed: it would be rebuilt at every call
                raise CompilerUnavailableError(f"the C compiler {cc} wrote a library that cannot be loaded "
                                               f"({problem}); set CC to a working C compiler, or use backend='numpy'")
            os.replace(tmp_lib, lib_path)  # atomic: other processes see a whole file
            record = {"format": 2, **origin, "library_sha256": hashlib.sha256(data).hexdigest(),
                      "compiler": compiler_id(cc), "flags": list(C_FLAGS)}
            _cache.write_file_atomically(library_record(lib_path), (json.dumps(record, indent=1) + "\n").encode(),
                                         tmp)
        except OSError as exc:
            raise _cache.cache_error(folder, exc, "write to") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


ANNOUNCE = True  # the note on stderr before a compilation (parakin compile reports by itself)


def announce(mechanism: str, name: str, folder: Path) -> None:
    if not ANNOUNCE:
        return
    note(f"compiling C kernels for {stem(mechanism)}: {name} (once; cached in {folder})")


@loaded
def c_library(mechanism: str, name: str) -> Library:
    """The compiled kernel of evaluator ``name`` of ``mechanism``, verified and loaded.

    The cache holds ``<mech>_<name>_<key>.so`` (``key``: hash of the source,
    compiler, CPU and flags) and its record ``<mech>_<name>_<key>.json``
    with the sha256 of the source it was built from and of the library.  A
    library whose record is missing or does not match, or that is damaged
    (:func:`elf_problem`), is rebuilt once; if the
    rebuilt one does not match either, :class:`GeneratedArtifactError`."""
    source, file_sha = kernel_source(mechanism, name)
    # checked: the source compiled (which the key hashes too, and all the library depends on);
    # recorded as well: the generated file it was cut from.  Not checked: two clones or branches
    # sharing the cache (the test suite's, a user's) whose kernels files differ elsewhere share
    # the entry (one name: one key), and would each rebuild the other's at every run
    checked = {"kernel_source_sha256": hashlib.sha256(source).hexdigest()}
    origin = {"source_sha256": file_sha, **checked}
    cc = find_compiler()
    key = hashlib.sha256(
        source + "\0".join((compiler_id(cc), cpu_id()) + C_FLAGS).encode() + sys.platform.encode()
    ).hexdigest()[:20]
    folder = cache_dir()
    lib_path = folder / f"{stem(mechanism)}_{name}_{key}.so"
    with _locks[(mechanism, name)]:
        data = verified_library(lib_path, checked)  # a read-only cache with a good library is fine
        if data is None:
            _cache.ensure_folder(folder)
            with _cache.locked(folder, lib_path.name):
                # another process may have built it meanwhile
                data = verified_library(lib_path, checked, report=True)
                if data is None:
                    announce(mechanism, name, folder)
                    build_library(cc, source, origin, lib_path)
                    data = verified_library(lib_path, checked)
            if data is None:
                raise GeneratedArtifactError(
                    f"the compiled C kernels {lib_path} do not match their record {library_record(lib_path).name} "
                    "even after a rebuild (is another program writing the cache?); set PARAKIN_CACHE_DIR to a "
                    "private folder")
    try:
        return Library(dlopen(data, lib_path), lib_path)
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
        return c_library(mechanism, evaluator).path
    names = list(manifest(mechanism)["signatures"])
    if f"{stem(mechanism)}/{stem(mechanism)}_condition.c" in manifest(mechanism)["files"]:
        names.append(CONDITION)  # conditioning and workspace maps on backend 'c'
    if threads == 1:  # in this thread: a signal interrupts the one running compiler
        paths = {nm: c_library(mechanism, nm).path for nm in names}
        return paths.get("inverse_kinematics", paths[names[0]])
    with ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1) as pool:
        paths = dict(zip(names, pool.map(lambda nm: c_library(mechanism, nm).path, names), strict=True))
    return paths.get("inverse_kinematics", paths[names[0]])


class CKernel(NamedTuple):
    """A loaded kernel and its status functions (ctypes, argument types set): ``status`` without,
    ``status_limits`` with the joint-limit vector (:mod:`parakin.runtime.c_status`)."""

    kernel: object
    status: object
    status_limits: object


@loaded
def c_function(mechanism, name):
    lib = c_library(mechanism, name).lib
    prefix = f"parakin_{stem(mechanism)}_"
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


def c_args(mechanism, name, inputs, geometry, n, preset=None):
    """The kernel's arguments (the inputs' and outputs' addresses), the input arrays they point
    into, and the output arrays (fresh, or ``preset``'s: output name -> a C-contiguous float64
    ``(n,) + shape`` array the caller owns, written in place)."""
    sig = signature(name, mechanism)
    args = []
    keep = []
    for i, _ in sig["inputs"]:
        arr = np.ascontiguousarray(geometry if i == "geometry" else inputs[i], dtype=np.float64)
        keep.append(arr)
        args.append(arr.ctypes.data)
    outs = {o: np.empty((n,) + shape) if preset is None or o not in preset else preset[o] for o, shape in sig["outputs"]}
    args += [outs[o].ctypes.data for o, _ in sig["outputs"]]
    return args, keep, outs


@loaded
def python_extension(name: str, source: bytes):
    """A CPython extension module compiled from ``source`` (C that defines ``PyInit_<name>``), cached
    and verified like the kernels' libraries (:func:`c_library`), loaded from the verified bytes.

    Returns
    -------
    module or None
        None where this interpreter has no headers (``Python.h``): the callers keep their ctypes path.

    Raises
    ------
    CompilerUnavailableError
        No C compiler, or it fails on the source.
    """
    include = sysconfig.get_paths().get("include")
    if not include or not (Path(include) / "Python.h").is_file():
        return None
    cc = find_compiler()
    flags = ("-I" + include,)
    key = hashlib.sha256(source + "\0".join((compiler_id(cc), cpu_id(), sys.version) + C_FLAGS + flags).encode()
                         + sys.platform.encode()).hexdigest()[:20]
    origin = {"source_sha256": hashlib.sha256(source).hexdigest(), "build_key": key}
    folder = cache_dir()
    lib_path = folder / f"{name}_{key}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"
    with _locks[("python", name)]:
        data = verified_library(lib_path, origin)
        if data is None:
            _cache.ensure_folder(folder)
            with _cache.locked(folder, lib_path.name):
                data = verified_library(lib_path, origin, report=True)
                if data is None:
                    build_library(cc, source, origin, lib_path, flags)
                    data = verified_library(lib_path, origin)
            if data is None:
                raise GeneratedArtifactError(f"the compiled extension {lib_path} does not match its record even after "
                                             "a rebuild; set PARAKIN_CACHE_DIR to a private folder")
    return _load_extension(name, data, lib_path)


def _load_extension(name: str, data: bytes, lib_path: Path):
    """Import the extension from the verified bytes (an in-memory file on Linux, as :func:`dlopen`)."""
    path = str(lib_path)
    if hasattr(os, "memfd_create"):
        try:
            fd = os.memfd_create(lib_path.name, os.MFD_CLOEXEC)
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            _MEMFDS.append(fd)
            path = f"/proc/self/fd/{fd}"
        except OSError:
            path = str(lib_path)
    loader = importlib.machinery.ExtensionFileLoader(name, path)
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module

