"""parakin.files, the one reader and the one writer: regular files only (after links), a byte
cap counted while reading, no wait on a FIFO; writes atomic, never through a link, never to
an empty path, with the usual permission bits and no temporary file left on failure."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from parakin import files
from parakin.errors import FileAccessError

DEV_ZERO = Path("/dev/zero")
needs_dev_zero = pytest.mark.skipif(not DEV_ZERO.exists(), reason="no /dev/zero")


def _parts(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".part")]


# --- reading ------------------------------------------------------------------------------
def test_reads_a_regular_file_up_to_its_limit(tmp_path):
    f = tmp_path / "a.txt"
    f.write_bytes(b"x" * 100)
    assert files.read_bytes(f, limit=100) == b"x" * 100
    assert files.read_text(f, limit=100) == "x" * 100
    with pytest.raises(FileAccessError, match=r"a\.txt: the thing is 100 bytes, more than the 99 bytes accepted"):
        files.read_bytes(f, limit=99, what="thing")


@needs_dev_zero
def test_a_device_is_refused_without_reading(tmp_path):
    with pytest.raises(FileAccessError, match=r"^/dev/zero: the input must be a regular file, this is a character "
                                              r"device$"):
        files.read_bytes(DEV_ZERO, limit=1 << 40, what="input")
    link = tmp_path / "zero.toml"
    link.symlink_to(DEV_ZERO)  # a link is followed, and judged by what it leads to
    with pytest.raises(FileAccessError, match=r"zero\.toml: the input must be a regular file, this is a character"):
        files.read_bytes(link, limit=1 << 40, what="input")


def test_a_fifo_is_refused_at_once(tmp_path):
    """In a child with a timeout: a reader that opened the FIFO would wait for a writer forever."""
    fifo = tmp_path / "f.toml"
    os.mkfifo(fifo)
    code = ("import sys\nfrom parakin import files\n"
            "try:\n    files.read_bytes(sys.argv[1], limit=100, what='inertia file')\n"
            "except ValueError as exc:\n    print(exc)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(fifo)], capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip() == f"{fifo}: the inertia file must be a regular file, this is a FIFO (named pipe)"


def test_a_folder_a_missing_file_and_an_empty_path_are_refused(tmp_path):
    with pytest.raises(FileAccessError, match=r"the data must be a regular file, this is a folder"):
        files.read_bytes(tmp_path, limit=10, what="data")
    with pytest.raises(FileAccessError, match=r"nope\.csv: cannot read the data \(No such file or directory\)"):
        files.read_bytes(tmp_path / "nope.csv", limit=10, what="data")
    with pytest.raises(FileAccessError, match=r"^the data path is empty$"):
        files.read_bytes("", limit=10, what="data")


def test_a_file_that_grows_while_read_is_refused(tmp_path, monkeypatch):
    """The cap counts the bytes read, not the size seen when opening: a file that says it is
    small when opened (it grows meanwhile, simulated by a stale fstat) is still refused."""
    f = tmp_path / "grows.csv"
    f.write_bytes(b"1" * 5000)
    real = os.fstat

    def stale_fstat(fd):
        st = real(fd)
        return os.stat_result((st.st_mode, st.st_ino, st.st_dev, st.st_nlink, st.st_uid, st.st_gid, 10,
                               st.st_atime, st.st_mtime, st.st_ctime))

    monkeypatch.setattr(os, "fstat", stale_fstat)
    with pytest.raises(FileAccessError, match=r"grows\.csv: the data is more than the 1000 bytes accepted"):
        files.read_bytes(f, limit=1000, what="data")


def test_text_that_does_not_decode_is_one_line(tmp_path):
    f = tmp_path / "latin1.txt"
    f.write_bytes("caf\xe9".encode("latin-1"))
    with pytest.raises(FileAccessError, match=r"latin1\.txt: the notes is not utf-8 text \(byte 3\)"):
        files.read_text(f, limit=100, what="notes")


# --- writing ------------------------------------------------------------------------------
def test_write_replaces_atomically_with_the_usual_mode(tmp_path, monkeypatch):
    target = tmp_path / "out.csv"
    target.write_bytes(b"old")
    seen = []
    real = os.replace

    def replace(src, dst):  # at the rename: the old file still whole, the new one complete aside
        if Path(dst) == target:
            seen.append((Path(dst).read_bytes(), Path(src).read_bytes(), _parts(tmp_path)))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    old_umask = os.umask(0o022)
    try:
        files.write_bytes(target, b"new data")
        files.write_text(tmp_path / "private.txt", "secret")
    finally:
        os.umask(old_umask)
    assert seen[0][:2] == (b"old", b"new data") and len(seen[0][2]) == 1
    assert target.read_bytes() == b"new data" and _parts(tmp_path) == []
    assert stat.S_IMODE(target.stat().st_mode) == 0o644  # 0o666 less the umask, as open() gives
    assert stat.S_IMODE((tmp_path / "private.txt").stat().st_mode) == 0o644
    files.write_bytes(tmp_path / "key", b"k", mode=0o600)
    assert stat.S_IMODE((tmp_path / "key").stat().st_mode) == 0o600


def test_a_link_at_the_output_is_refused_and_left_alone(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    link = tmp_path / "main.c"
    link.symlink_to(precious)
    with pytest.raises(FileAccessError, match=r"main\.c is a symbolic link; parakin never writes through a link"):
        files.write_bytes(link, b"overwritten")
    assert precious.read_text() == "keep me" and link.is_symlink() and _parts(tmp_path) == []
    dangling = tmp_path / "dangling.c"
    dangling.symlink_to(tmp_path / "elsewhere.c")  # a link to nothing yet would create its target
    with pytest.raises(FileAccessError, match="symbolic link"):
        files.write_bytes(dangling, b"x")
    assert not (tmp_path / "elsewhere.c").exists()


def test_an_empty_path_or_a_folder_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for empty in ("", "  "):
        with pytest.raises(FileAccessError, match=r"^the summary path is empty; give a file or folder name$"):
            files.write_bytes(empty, b"x", what="summary")
    with pytest.raises(FileAccessError, match=r"cannot write the summary there, it is a folder"):
        files.write_bytes(tmp_path, b"x", what="summary")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_the_old_file_and_no_part(tmp_path, monkeypatch):
    target = tmp_path / "out.csv"
    target.write_bytes(b"old")

    def full(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(FileAccessError, match=r"cannot write the output .*out\.csv: No space left on device"):
        files.write_bytes(target, b"new")
    assert target.read_bytes() == b"old" and _parts(tmp_path) == []
    with pytest.raises(FileAccessError, match="cannot write"):  # no folder to write into
        files.write_bytes(tmp_path / "missing" / "x.csv", b"new")
    assert _parts(tmp_path) == []
