"""The one reader and the one writer: every file parakin reads or writes goes through here.

Anything read from disk is untrusted (a description is shared like a URDF), so a read

* opens without blocking and without waiting for a writer (``O_NONBLOCK``: a FIFO
  would otherwise hang the open forever),
* accepts a regular file only, after resolving links (``/dev/zero`` reports a size of 0
  and never ends; a folder, a socket or a FIFO is refused),
* reads at most ``limit`` bytes, counting what it reads rather than trusting ``st_size``
  (a file that grows while it is read is refused too).

A write

* refuses an empty path (``--out ""`` would otherwise write into the current folder),
* never writes through a symbolic link: an existing link at the target is refused, and the
  data goes to a temporary file in the target's folder that ``os.replace`` renames over the
  target, which replaces a link that appears in between rather than following it,
* is atomic: a reader sees the old file or the whole new one, never a part; a failed
  write leaves no temporary file behind.

Errors are :class:`parakin.errors.FileAccessError` (a ``ValueError``) with one line naming
the file; callers that have their own error class re-raise its message.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from parakin.errors import FileAccessError

__all__ = ["read_bytes", "read_text", "write_bytes", "write_text", "output_path", "checked_output",
           "regular_file", "file_kind"]

_CHUNK = 1 << 20


def file_kind(mode: int) -> str:
    """A file type in words, for messages ("a character device", "a FIFO", ...)."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def regular_file(path: str | os.PathLike, what: str = "file") -> Path:
    """``path`` as a Path when it names a regular file (after resolving links), else a
    one-line :class:`FileAccessError`.  Does not open the file."""
    p = Path(path)
    if str(path) == "":
        raise FileAccessError(f"the {what} path is empty")
    try:
        st = os.stat(p)
    except OSError as exc:
        raise FileAccessError(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise FileAccessError(f"{p}: the {what} must be a regular file, this is {file_kind(st.st_mode)}")
    return p


def read_bytes(path: str | os.PathLike, *, limit: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : path-like
        The file; a link is followed, and must end at a regular file.
    limit : int
        Most bytes accepted; a larger file (by its size, or by what a read returns when
        the file grows meanwhile) is refused.
    what : str
        What the file is, for the message ("inertia file", "trajectory CSV").

    Returns
    -------
    bytes

    Raises
    ------
    FileAccessError
        Missing, unreadable, not a regular file, or over ``limit``; one line."""
    p = regular_file(path, what)  # before opening: opening some devices has effects
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        raise FileAccessError(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)  # what was opened, in case the path changed since the stat above
        if not stat.S_ISREG(st.st_mode):
            raise FileAccessError(f"{p}: the {what} must be a regular file, this is {file_kind(st.st_mode)}")
        if st.st_size > limit:
            raise FileAccessError(f"{p}: the {what} is {_size(st.st_size)}, more than the {_size(limit)} accepted")
        chunks, total = [], 0
        while True:
            try:
                chunk = os.read(fd, min(_CHUNK, limit + 1 - total))
            except OSError as exc:
                raise FileAccessError(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise FileAccessError(f"{p}: the {what} is more than the {_size(limit)} accepted")
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_text(path: str | os.PathLike, *, limit: int, what: str = "file", encoding: str = "utf-8") -> str:
    """:func:`read_bytes` decoded (``encoding``, default UTF-8; a byte-order mark is kept
    unless the encoding is ``utf-8-sig``); a file that does not decode is a one-line
    :class:`FileAccessError`."""
    data = read_bytes(path, limit=limit, what=what)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise FileAccessError(f"{Path(path)}: the {what} is not {encoding} text (byte {exc.start})") from None


def output_path(path: str | os.PathLike, what: str = "output") -> Path:
    """``path`` as a Path, or a one-line :class:`FileAccessError` for an empty one (which
    would otherwise name the current folder and overwrite files there)."""
    if path is None or str(path).strip() == "":
        raise FileAccessError(f"the {what} path is empty; give a file or folder name")
    return Path(path)


def checked_output(path: str | os.PathLike, what: str = "output") -> Path:
    """``path`` when it may be written: not empty, not an existing symbolic link, not an
    existing non-regular file; else a one-line :class:`FileAccessError`."""
    p = output_path(path, what)
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return p
    except OSError as exc:
        raise FileAccessError(f"{p}: cannot write the {what} ({exc.strerror or exc})") from None
    if stat.S_ISLNK(st.st_mode):
        raise FileAccessError(f"{p} is a symbolic link; parakin never writes through a link "
                              "(remove it or choose another path)")
    if not stat.S_ISREG(st.st_mode):
        raise FileAccessError(f"{p}: cannot write the {what} there, it is {file_kind(st.st_mode)}")
    return p


def write_bytes(path: str | os.PathLike, data: bytes, *, what: str = "output", mode: int = 0o666) -> Path:
    """Write ``data`` to ``path`` atomically, never through a link.

    The data goes to a temporary file in the same folder, which ``os.replace`` then renames
    over ``path`` (a rename replaces a link instead of following it).  The new file gets
    ``mode`` less the umask, as ``open`` would give it.

    Parameters
    ----------
    path : path-like
        The target; its folder must exist.
    data : bytes
    what : str
        What the file is, for the message.
    mode : int
        Permission bits before the umask (0o666).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    FileAccessError
        An empty path, an existing link or non-regular file at ``path``, or an OS error
        (disk full, no permission), in one line; no temporary file is left."""
    p = checked_output(path, what)
    umask = os.umask(0)
    os.umask(umask)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".part")
        with os.fdopen(fd, "wb") as fh:
            view = memoryview(data)
            for start in range(0, len(view), _CHUNK):
                fh.write(view[start:start + _CHUNK])
        os.chmod(tmp, mode & ~umask)  # mkstemp creates 0600
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise FileAccessError(f"cannot write the {what} {p}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.remove(tmp)
    return p


def write_text(path: str | os.PathLike, text: str, *, what: str = "output", encoding: str = "utf-8") -> Path:
    """:func:`write_bytes` of ``text`` encoded (UTF-8, newlines as given)."""
    return write_bytes(path, text.encode(encoding), what=what)
