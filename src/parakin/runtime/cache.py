"""The per-user cache folder: where it is, how it is written, what its errors say.

The cache holds the compiled C kernels (``<name>_kernels_<key>.so`` with its
record ``<name>_kernels_<key>.json``) and the evaluators generated from
description files (``mechanisms/<name>-<digest>/``).  Its location is
``$PARAKIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/parakin``, else
``~/.cache/parakin``.

Everything is built in a private temporary folder whose name says which
host and process made it (``.parakin-build-<host>-<pid>-*``) and renamed
into place; such a folder left by a killed process (SIGKILL, power loss) is
removed by the next build on the same host once its process is gone, and is
never read.  Builds of one artifact are serialized across processes with an
advisory lock file (``.<artifact>.lock``, kept).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path

from parakin.errors import GeneratedArtifactError

BUILD_PREFIX = ".parakin-build-"
STALE_AGE_S = 24 * 3600  # a build folder this old is abandoned whatever host made it


def cache_dir() -> Path:
    """The cache folder (not created here)."""
    base = os.environ.get("PARAKIN_CACHE_DIR")
    if base:
        return Path(base)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "parakin"


def _host() -> str:
    # only characters that cannot split the name into fields
    return "".join(c if c.isalnum() else "_" for c in socket.gethostname())[:40] or "host"


def cache_error(path: Path, exc: OSError, doing: str) -> GeneratedArtifactError:
    """One line naming the path, the cause and what to do."""
    what = exc.strerror or str(exc)
    if exc.errno in (errno.ENOTDIR, errno.EEXIST):
        hint = f"{path} (or a parent) is a file, not a folder: remove it or set PARAKIN_CACHE_DIR to a writable folder"
    elif exc.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
        hint = "set PARAKIN_CACHE_DIR to a writable folder"
    elif exc.errno in (errno.ENOSPC, errno.EDQUOT):
        hint = "free disk space there or set PARAKIN_CACHE_DIR to a folder on another disk"
    else:
        hint = "check the folder or set PARAKIN_CACHE_DIR to another one"
    return GeneratedArtifactError(f"cannot {doing} the parakin cache folder {path}: {what}; {hint}")


def ensure_folder(path: Path) -> Path:
    """``path`` created if needed, or a :class:`GeneratedArtifactError`."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise cache_error(path, exc, "create") from None
    if not path.is_dir():
        raise cache_error(path, FileExistsError(errno.EEXIST, "is a file"), "create")
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: exists, owned by someone else
        return True
    return True


def remove_stale_builds(folder: Path) -> None:
    """Delete build folders whose process is gone (same host) or that are a day old.

    Only names starting with :data:`BUILD_PREFIX` are touched: the cache folder
    may be shared with other files (``PARAKIN_CACHE_DIR=/tmp``)."""
    host = _host()
    try:
        entries = list(folder.iterdir())
    except OSError:
        return
    now = time.time()
    for entry in entries:
        if not entry.name.startswith(BUILD_PREFIX):
            continue
        parts = entry.name[len(BUILD_PREFIX):].split("-")
        try:
            old = now - entry.lstat().st_mtime > STALE_AGE_S
            pid = int(parts[1]) if len(parts) > 2 else None
        except (OSError, ValueError):
            continue
        if old or (parts[0] == host and pid is not None and pid != os.getpid() and not _alive(pid)):
            shutil.rmtree(entry, ignore_errors=True)


def build_folder(folder: Path) -> Path:
    """A fresh private folder inside ``folder`` for one build (the caller removes it)."""
    try:
        return Path(tempfile.mkdtemp(dir=folder, prefix=f"{BUILD_PREFIX}{_host()}-{os.getpid()}-"))
    except OSError as exc:
        raise cache_error(folder, exc, "write to") from None


@contextlib.contextmanager
def locked(folder: Path, artifact: str):
    """Hold an exclusive advisory lock for ``artifact`` (best effort: a cache
    on a read-only or lock-less file system is used without one)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    try:
        fd = os.open(folder / f".{artifact}.lock", os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError:
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            pass
        yield
    finally:
        os.close(fd)  # releases the lock


def write_file_atomically(path: Path, data: bytes, tmp_folder: Path) -> None:
    """``data`` to ``tmp_folder``, flushed, then renamed to ``path``."""
    tmp = tmp_folder / (path.name + ".part")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
