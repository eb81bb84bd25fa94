"""What is loaded is what was verified; a broken cache gives one clear line.

Generated files are compared with MANIFEST.json and the compared bytes are
the ones run (no unchecked ``__pycache__`` or package ``__init__``); the
compiled C library is hashed against its record before it is loaded; cache
folders that are files, read-only, full, or filled by a killed build, and
compilers that lie, give one-line ``GeneratedArtifactError`` /
``CompilerUnavailableError`` messages.  The reference values come from the
paper's closed-form inverse kinematics (tests/_support.py), not from parakin.
"""

from __future__ import annotations

import errno
import hashlib
import importlib.util
import json
import os
import py_compile
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _support import prs3_ik_paper

from parakin import CompilerUnavailableError, GeneratedArtifactError, prs3
from parakin.runtime import artifacts, c_build
from parakin.runtime import cache as _cache
from parakin.runtime import evaluators as ev

ROOT = Path(__file__).resolve().parents[1]
G0 = np.array([0.3, 0.7, 0.645])
Q0 = prs3_ik_paper(G0, 0.25, 0.3125, 0.54)  # the default Sprint Z3 geometry
TOL = 1e-14  # generated code vs the closed form in double precision: a few ulps of q ~ 0.3 m
CC = c_build.find_compiler()


@pytest.fixture
def fake_generated(tmp_path, monkeypatch, fresh_cache):
    """A private copy of generated/ standing in for parakin._generated, with a cache of its own
    (its files get tampered with); returns its prs3 folder."""
    pkg = tmp_path / "fakegen"
    shutil.copytree(ROOT / "generated", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(artifacts, "_package", lambda m: f"fakegen.{m}")
    ev.clear_caches()
    yield pkg / "prs3"
    for mod in [m for m in sys.modules if m.startswith("fakegen")]:
        del sys.modules[mod]
    monkeypatch.undo()
    ev.clear_caches()


@pytest.fixture
def private_cache(fresh_cache):
    """An empty cache of the test's own (tests/conftest.py): these tests break it."""
    return fresh_cache


def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)
    return path


def _python(code: str, env: dict, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True,
                          text=True, timeout=timeout)


# --- the generated NumPy module ---------------------------------------------------
def test_a_tampered_pyc_is_never_run(fake_generated, tmp_path):
    """An unchecked-hash .pyc beside an intact source is what `import` would run."""
    evil = tmp_path / "evil.py"
    marker = tmp_path / "pyc-ran"
    source = (fake_generated / "numpy_prs3.py").read_text()
    evil.write_text(source + f"\nopen({str(marker)!r}, 'w').close()\n")
    pyc = importlib.util.cache_from_source(str(fake_generated / "numpy_prs3.py"))
    py_compile.compile(str(evil), cfile=pyc, invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
    # (backend 'numpy': the module is imported by its first use)
    np.testing.assert_allclose(prs3.inverse_kinematics(G0, backend="numpy"), Q0, rtol=0, atol=TOL)
    assert not marker.exists()


def test_a_tampered_package_init_is_refused_and_not_run(fake_generated, tmp_path):
    marker = tmp_path / "init-ran"
    init = fake_generated / "__init__.py"
    init.write_text(init.read_text() + f"\nopen({str(marker)!r}, 'w').close()\n")
    with pytest.raises(GeneratedArtifactError, match=r"prs3/__init__.py does not match MANIFEST.json"):
        prs3.inverse_kinematics(G0, backend="numpy")
    assert not marker.exists()


def test_the_unlisted_top_package_init_is_not_run(fake_generated, tmp_path):
    marker = tmp_path / "top-init-ran"
    (fake_generated.parent / "__init__.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    np.testing.assert_allclose(prs3.inverse_kinematics(G0, backend="numpy"), Q0, rtol=0, atol=TOL)  # (imports it)
    assert not marker.exists()


def test_check_files_reports_every_listed_file(fake_generated):
    assert ev.check_files("prs3") == []
    (fake_generated / "prs3_kernels.h").write_text("/* edited */\n")  # never loaded by any backend
    (fake_generated / "PAPER_CHECK.md").unlink()
    problems = ev.check_files("prs3")
    assert len(problems) == 2
    assert "PAPER_CHECK.md is missing" in problems[0] and "prs3_kernels.h does not match" in problems[1]


def test_info_reports_files_that_do_not_match(fake_generated, capsys):
    from parakin.cli import app as cli

    assert cli.main(["info"]) == 0
    assert "all match their sha256" in capsys.readouterr().out
    (fake_generated / "prs3_kernels.h").write_text("/* edited */\n")
    assert cli.main(["info"]) == 0
    assert "1 do not: generated file prs3/prs3_kernels.h does not match MANIFEST.json" in capsys.readouterr().out


def test_casadi_loads_the_verified_bytes(fake_generated, monkeypatch):
    """The .casadi file is deserialized from the bytes that were hashed (not re-read by path)."""
    import casadi as ca

    monkeypatch.setattr(ca.Function, "load", lambda *a: pytest.fail("Function.load re-reads the file"))
    np.testing.assert_allclose(prs3.inverse_kinematics(G0, backend="casadi"), Q0, rtol=0, atol=TOL)


# --- the compiled C library -----------------------------------------------------
def _library(cache: Path) -> Path:
    libs = sorted(cache.glob("prs3_inverse_kinematics_*.so"))
    assert len(libs) == 1, libs
    return libs[0]


EVALUATE_C = ("import numpy as np; from parakin import prs3; "
              "print(repr(prs3.inverse_kinematics([0.3, 0.7, 0.645], backend='c').tolist()))")


def _check_c_run(proc):
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_allclose(eval(proc.stdout.strip().splitlines()[-1]), Q0, rtol=0, atol=TOL)


def test_a_truncated_library_is_rebuilt_not_a_sigbus(tmp_path, fresh_cache):
    env = {"PARAKIN_CACHE_DIR": str(tmp_path / "cache")}
    _check_c_run(_python(EVALUATE_C, env))
    lib = _library(tmp_path / "cache")
    size = lib.stat().st_size
    with open(lib, "r+b") as fh:
        fh.truncate(4096)
    _check_c_run(_python(EVALUATE_C, env))  # SIGBUS (returncode -7) when loaded unchecked
    assert lib.stat().st_size == size
    record = json.loads(lib.with_suffix(".json").read_text())
    assert record["library_sha256"] == hashlib.sha256(lib.read_bytes()).hexdigest()
    kernels = (ROOT / "generated/prs3/prs3_kernels.c").read_bytes()
    code = kernels[kernels.index(b"*/\n") + 3:]  # the code, without the provenance comment
    assert record["source_sha256"] == hashlib.sha256(code).hexdigest()


@pytest.mark.parametrize("mechanism", ["prs3", "delta"])
def test_compiled_sources_leave_out_the_provenance_comment(mechanism):
    """The kernels' cache key is the code alone: the provenance comment (its inputs digest changes
    with every regeneration, also when no code changes) is not compiled, so a regeneration that
    changes only comments reuses every compiled kernel."""
    from parakin.runtime import c_sources

    for name in ("inverse_kinematics", c_sources.FORWARD, c_sources.CONDITION):
        source, _ = c_sources.kernel_source(mechanism, name)
        assert b"Inputs digest" not in source and b"GENERATED FILE" not in source
        assert b"void parakin_" in source  # the code is all there
    for path in (ROOT / "generated" / mechanism).glob("*.c"):
        data = path.read_bytes()
        assert data.startswith(b"/*\n * GENERATED FILE")
        stripped = c_sources.without_provenance(data)
        assert data.endswith(stripped) and b"Inputs digest" not in stripped
        assert b"Inputs digest" in data[:len(data) - len(stripped)]
    assert c_sources.without_provenance(b"int x;\n") == b"int x;\n"


def test_a_kernel_cut_from_another_version_of_its_file_is_not_rebuilt(tmp_path, monkeypatch):
    """Two clones or branches share one cache folder (the test suite's, a user's) and their
    generated prs3_kernels.c differ elsewhere (another evaluator added): the kernel cut from
    both is the same source, so one entry (its name hashes that source) that both load as it
    is.  Checking the whole file's hash as well made each version rebuild the other's library
    at every run (the suite's session cache did so between branches)."""
    from parakin.runtime import c_sources

    lib = c_build.c_library("prs3", "inverse_kinematics").path  # the session's (warm: no compilation)
    cache = tmp_path / "cache"  # a copy of that entry, as the other version finds it
    cache.mkdir()
    for path in (lib, c_build.library_record(lib)):
        shutil.copy2(path, cache / path.name)
    record = (cache / c_build.library_record(lib).name).read_bytes()
    source, file_sha = c_sources.kernel_source("prs3", "inverse_kinematics")
    assert json.loads(record)["kernel_source_sha256"] == hashlib.sha256(source).hexdigest()
    other = hashlib.sha256(b"another version of prs3_kernels.c").hexdigest()
    monkeypatch.setenv("PARAKIN_CACHE_DIR", str(cache))
    monkeypatch.setattr(c_build, "kernel_source", lambda mechanism, name: (source, other))
    ev.clear_caches()
    try:
        assert c_build.c_library("prs3", "inverse_kinematics").path == cache / lib.name
    finally:
        monkeypatch.undo()
        ev.clear_caches()
    # loaded as it was: not rebuilt, its record not rewritten with the other version's hash
    assert (cache / c_build.library_record(lib).name).read_bytes() == record
    assert (cache / lib.name).read_bytes() == lib.read_bytes()
    assert sorted(p.name for p in cache.iterdir()) == sorted([lib.name, c_build.library_record(lib).name])


def test_a_library_built_from_other_source_is_replaced(tmp_path, fresh_cache):
    env = {"PARAKIN_CACHE_DIR": str(tmp_path / "cache")}
    _check_c_run(_python(EVALUATE_C, env))
    lib = _library(tmp_path / "cache")
    fake = tmp_path / "fake.c"  # same symbols, wrong numbers
    body = (ROOT / "generated/prs3/prs3_kernels.c").read_text().replace("sqrt(", "cbrt(")
    fake.write_text(body)
    subprocess.run([CC, "-O0", "-fPIC", "-shared", str(fake), "-o", str(lib), "-lm"], check=True)
    _check_c_run(_python(EVALUATE_C, env))


def test_a_library_that_never_matches_its_record_is_an_error(private_cache, monkeypatch):
    build = c_build.build_library

    def corrupting_build(cc, source, source_sha, lib_path):
        build(cc, source, source_sha, lib_path)
        with open(lib_path, "ab") as fh:
            fh.write(b"\0")  # something rewrites the cache after every build

    monkeypatch.setattr(c_build, "build_library", corrupting_build)
    with pytest.raises(GeneratedArtifactError, match=r"do not match their record .*even after a rebuild"):
        prs3.inverse_kinematics(G0, backend="c")


def test_a_library_without_its_record_is_rebuilt(private_cache):
    path = ev.compile_c("prs3", "inverse_kinematics")
    path.with_suffix(".json").unlink()  # e.g. killed between the rename and the record
    ev.clear_caches()
    assert ev.compile_c("prs3", "inverse_kinematics") == path and path.with_suffix(".json").exists()
    np.testing.assert_allclose(prs3.inverse_kinematics(G0, backend="c"), Q0, rtol=0, atol=TOL)


SLOW_CC = """if [ "$1" = "--version" ]; then exec {cc} --version; fi
: > {marker}
exec sleep 120
"""


def _wait_for(path: Path, proc, timeout=120):
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "the compiler never started"
        time.sleep(0.05)


def test_sigkill_during_compilation_leaves_nothing_that_breaks_later_runs(tmp_path, fresh_cache):
    cache, marker = tmp_path / "cache", tmp_path / "compiling"
    slow = _script(tmp_path / "slowcc", SLOW_CC.format(cc=CC, marker=marker))
    env = {**os.environ, "PARAKIN_CACHE_DIR": str(cache), "CC": str(slow)}
    proc = subprocess.Popen([sys.executable, "-c", "from parakin.runtime import c_build; c_build.compile_c('prs3', 'inverse_kinematics')"],
                            env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for(marker, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the interpreter and the "compiler"
        proc.communicate()
    assert [p.name for p in cache.iterdir() if p.name.startswith(_cache.BUILD_PREFIX)]  # left behind
    assert not list(cache.glob("*.so"))
    _check_c_run(_python(EVALUATE_C, {"PARAKIN_CACHE_DIR": str(cache), "CC": CC}))
    assert not [p.name for p in cache.iterdir() if p.name.startswith(_cache.BUILD_PREFIX)]  # cleaned


def test_stale_build_folders_of_live_or_foreign_processes_are_kept(tmp_path):
    """Only dead processes' folders on this host (or day-old ones) are removed; other files never."""
    host = _cache._host()
    live = tmp_path / f"{_cache.BUILD_PREFIX}{host}-{os.getpid()}-abc"
    other_host = tmp_path / f"{_cache.BUILD_PREFIX}otherhost-1-abc"
    user = tmp_path / "my-build-1-abc"
    old = tmp_path / f"{_cache.BUILD_PREFIX}otherhost-2-def"
    for p in (live, other_host, user, old):
        p.mkdir()
    os.utime(old, (time.time() - 2 * _cache.STALE_AGE_S,) * 2)
    _cache.remove_stale_builds(tmp_path)
    assert live.exists() and other_host.exists() and user.exists() and not old.exists()


# --- cache errors: one line, the path, what to do ---------------------------------
def _one_line(exc_info) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg
    return msg


def test_cache_path_is_a_file(tmp_path, monkeypatch):
    f = tmp_path / "cachefile"
    f.write_text("not a folder")
    monkeypatch.setenv("PARAKIN_CACHE_DIR", str(f))
    ev.clear_caches()
    try:
        with pytest.raises(GeneratedArtifactError) as info:
            ev.compile_c("prs3", "inverse_kinematics")
        msg = _one_line(info)
        assert str(f) in msg and "is a file" in msg and "PARAKIN_CACHE_DIR" in msg
    finally:
        monkeypatch.undo()
        ev.clear_caches()


def test_cache_on_a_read_only_file_system(private_cache, monkeypatch):
    private_cache.mkdir()
    real_mkdir = os.mkdir

    def read_only(path, *a, **k):
        if str(path).startswith(str(private_cache)):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_mkdir(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", read_only)
    with pytest.raises(GeneratedArtifactError) as info:
        ev.compile_c("prs3", "inverse_kinematics")
    msg = _one_line(info)
    assert str(private_cache) in msg and "Read-only file system" in msg and "writable folder" in msg


def test_a_read_only_cache_with_a_good_library_is_used(private_cache, monkeypatch):
    path = ev.compile_c("prs3", "inverse_kinematics")
    ev.clear_caches()
    monkeypatch.setattr(os, "mkdir", lambda *a, **k: pytest.fail("writes to a cache that needs no writing"))
    assert ev.compile_c("prs3", "inverse_kinematics") == path


def test_cache_disk_full_while_writing_the_record(private_cache, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(GeneratedArtifactError) as info:
        ev.compile_c("prs3", "inverse_kinematics")
    msg = _one_line(info)
    assert str(private_cache) in msg and "No space left on device" in msg and "free disk space" in msg
    assert not list(private_cache.glob("*.json"))  # no record: the library will be rebuilt
    assert not [p for p in private_cache.iterdir() if p.name.startswith(_cache.BUILD_PREFIX)]


def test_compiler_reports_disk_full(private_cache, tmp_path, monkeypatch):
    cc = _script(tmp_path / "fullcc", 'echo "cc1: fatal error: error writing to /tmp/ccX.s: No space left on device" >&2\n'
                                     'echo "compilation terminated." >&2\nexit 1\n')
    monkeypatch.setenv("CC", str(cc))
    with pytest.raises(CompilerUnavailableError) as info:
        ev.compile_c("prs3", "inverse_kinematics")
    msg = _one_line(info)
    assert "No space left on device" in msg and str(cc) in msg and "CC" in msg


def test_compiler_that_exits_0_without_output(private_cache, tmp_path, monkeypatch):
    cc = _script(tmp_path / "lyingcc", "exit 0\n")
    monkeypatch.setenv("CC", str(cc))
    with pytest.raises(CompilerUnavailableError) as info:
        ev.compile_c("prs3", "inverse_kinematics")
    msg = _one_line(info)
    assert "exited 0 but wrote no library" in msg and str(cc) in msg
    assert not list(private_cache.glob("*.so"))


def test_description_cache_path_is_a_file(tmp_path, monkeypatch):
    from parakin.mechanism import Mechanism

    desc = tmp_path / "my_rps.toml"
    desc.write_text((ROOT / "src/parakin/mechanisms/rps3.toml").read_text().replace('name = "rps3"', 'name = "my_rps"'))
    f = tmp_path / "cachefile"
    f.write_text("not a folder")
    monkeypatch.setenv("PARAKIN_CACHE_DIR", str(f))
    with pytest.raises(GeneratedArtifactError) as info:
        Mechanism(desc)
    msg = _one_line(info)
    assert str(f) in msg and "PARAKIN_CACHE_DIR" in msg
