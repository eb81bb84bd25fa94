"""Hardening of the compiled C paths (issue 30): a damaged cache, hostile titles in the
exported C, NaN poses at the exported limit check, absurd forward-kinematics tolerances,
and one bound evaluator shared by threads.

Each case failed on 0.3.0: the damaged library crashed the interpreter (SIGBUS) or was an
error, the exported library did not build, ``limit_check_1`` returned NaN, a tolerance of
``inf`` returned the start pose, and threads sharing a bound evaluator got wrong numbers.
Reference values come from the paper's closed-form inverse kinematics (tests/_support.py)
or from the unbound evaluator, never from the code under test.
"""

from __future__ import annotations

import copy
import ctypes
import dataclasses
import hashlib
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import threading

import numpy as np
import pytest
from _support import prs3_ik_paper

from parakin.export.c_library import export_c
from parakin.mechanism import get
from parakin.runtime import c_build

G0 = [0.3, 0.7, 0.645]
Q0 = prs3_ik_paper(np.array(G0), 0.25, 0.3125, 0.54)  # the default Sprint Z3 geometry
TOL = 1e-14  # generated C vs the closed form: a few ulps of q ~ 0.3 m
EVALUATE_C = ("from parakin import prs3; "
              f"print(repr(prs3.inverse_kinematics({G0}, backend='c').tolist()))")


def _python(code: str, env: dict, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True, text=True,
                          timeout=timeout)


# --- Critical 6: a damaged library that matches its record ------------------------
@pytest.fixture(scope="module")
def built_cache(tmp_path_factory):
    """A cache holding prs3's inverse-kinematics library, built once for the module (each
    test damages a copy)."""
    cache = tmp_path_factory.mktemp("built") / "cache"
    proc = _python(EVALUATE_C, {"PARAKIN_CACHE_DIR": str(cache)})
    assert proc.returncode == 0, proc.stderr
    return cache


def _truncate(data: bytes) -> bytes:
    return data[:4096]  # the ELF header and program headers survive, the code does not


def _segment_past_the_end(data: bytes) -> bytes:
    """The header is intact, but the code segment's file bytes start past the end of the file
    (page-aligned, so the loader maps it: touching it is SIGBUS)."""
    out = bytearray(data)
    (phoff,) = struct.unpack_from("<Q", out, 32)
    (phnum,) = struct.unpack_from("<H", out, 56)
    for i in range(phnum):
        at = phoff + 56 * i
        if struct.unpack_from("<II", out, at) == (1, 5):  # PT_LOAD, read + execute
            struct.pack_into("<Q", out, at + 8, (len(out) // 4096 + 2) * 4096)  # p_offset
            return bytes(out)
    raise AssertionError("no executable PT_LOAD segment")


def _not_elf(data: bytes) -> bytes:
    return b"not a shared library\n" * 200


@pytest.mark.skipif(sys.platform != "linux" or sys.byteorder != "little" or sys.maxsize < 2**32,
                    reason="the damaged files are 64-bit little-endian ELF")
@pytest.mark.parametrize("damage", [_truncate, _segment_past_the_end, _not_elf], ids=lambda f: f.__name__[1:])
def test_a_damaged_library_matching_its_record_is_rebuilt(built_cache, tmp_path, damage):
    cache = tmp_path / "cache"
    shutil.copytree(built_cache, cache)
    (lib,) = cache.glob("prs3_inverse_kinematics_*.so")
    good = lib.read_bytes()
    bad = damage(good)
    lib.write_bytes(bad)
    record_path = lib.with_suffix(".json")
    record = json.loads(record_path.read_text())
    record["library_sha256"] = hashlib.sha256(bad).hexdigest()  # the record vouches for the damage
    record_path.write_text(json.dumps(record))
    proc = _python(EVALUATE_C, {"PARAKIN_CACHE_DIR": str(cache)})
    assert proc.returncode == 0, (proc.returncode, proc.stderr)  # 0.3.0: -7 (SIGBUS), or 1 (cannot load)
    np.testing.assert_allclose(eval(proc.stdout.strip().splitlines()[-1]), Q0, rtol=0, atol=TOL)
    assert "is damaged" in proc.stderr and "rebuilding it" in proc.stderr, proc.stderr
    assert len(lib.read_bytes()) == len(good)  # rebuilt in place
    assert c_build.elf_problem(lib.read_bytes()) is None


def test_elf_problem_names_what_is_outside_the_file(built_cache):
    (lib,) = built_cache.glob("prs3_inverse_kinematics_*.so")
    good = lib.read_bytes()
    assert c_build.elf_problem(good) is None
    if not (sys.platform == "linux" and sys.byteorder == "little" and sys.maxsize > 2**32):
        return
    assert "not an ELF file" in c_build.elf_problem(b"\x7fEL")
    assert "cut off" in c_build.elf_problem(good[:40])
    assert "program header table" in c_build.elf_problem(good[:100])
    assert "section header table" in c_build.elf_problem(_truncate(good))
    assert "segment 1" in c_build.elf_problem(_segment_past_the_end(good))
    other_class = bytearray(good)
    other_class[4] = 1  # ELFCLASS32
    assert "not this host's" in c_build.elf_problem(bytes(other_class))
    many = bytearray(good)
    struct.pack_into("<H", many, 56, 0xFFFF)  # e_phnum: the table would run 3.6 MB past the end
    assert "program header table" in c_build.elf_problem(bytes(many))
    section = bytearray(good)
    (shoff,) = struct.unpack_from("<Q", section, 40)
    struct.pack_into("<Q", section, shoff + 64 * 1 + 24, len(good))  # section 1's sh_offset: the end
    struct.pack_into("<Q", section, shoff + 64 * 1 + 32, 1)  # ... and one byte long
    assert "section 1 " in c_build.elf_problem(bytes(section))


# --- Major: description text in the exported C comments ------------------------------
HOSTILE = ("a /* b */ c // d ??/ e ???/ f \x01\x01/ g ??= \u00e9 *\\\n#error evil_title\n/*"
           "?\\")  # ends in a backslash: a line continuation if it reached the line's end


def _hostile(name: str):
    m = copy.copy(get(name))
    m.spec = dataclasses.replace(m.spec, title=HOSTILE)
    return m


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None, reason="needs gcc and make")
def test_a_hostile_title_exports_a_library_that_builds_with_its_own_makefile(tmp_path):
    folder = tmp_path / "lib"
    export_c(_hostile("prs3"), folder)
    header = (folder / "parakin_prs3.h").read_text()
    assert header.count("/*") == header.count("*/")  # every comment opens and closes once
    # the Makefile's own flags: -std=c99 (trigraphs) -Wall (-Wcomment, -Wtrigraphs) -Werror
    proc = subprocess.run(["make", "-C", str(folder), "CC=gcc"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr  # 0.3.0: "/*" within comment [-Werror=comment]
    run = subprocess.run([str(folder / "example")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout
    stripped = subprocess.run(["gcc", "-std=c99", "-fpreprocessed", "-E", "-P", "-x", "c", "-"], input=header,
                              capture_output=True, text=True, check=True).stdout
    assert "evil_title" not in stripped  # the title stayed a comment


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None, reason="needs gcc and make")
def test_a_derived_description_with_a_hostile_title_exports_and_builds(tmp_path, fresh_cache):
    """End to end: the title goes through derive/ (the generated kernels' header comments)
    and export-c (the public header); the folder builds with its own Makefile."""
    from parakin.mechanism import Mechanism
    from parakin.mechanisms import load

    text = load("rps3").text
    title = 'title = "3-RPS (example geometry)"'
    assert title in text
    hostile = 'a /* b */ c ??/ d ???/ e \\u0001\\u0001/ f ??= *\\\\\\n#error evil_title\\n/*?\\\\'
    path = tmp_path / "hostile.toml"
    path.write_text(text.replace(title, f'title = "{hostile}"', 1))
    mech = Mechanism(path)
    assert mech.spec.title.startswith("a /* b */")
    folder = tmp_path / "lib"
    export_c(mech, folder)
    proc = subprocess.run(["make", "-C", str(folder), "CC=gcc"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr  # 0.3.0: "/*" within comment [-Werror=comment]
    for c_file in folder.glob("*.[ch]"):
        stripped = subprocess.run(["gcc", "-std=c99", "-fpreprocessed", "-E", "-P", "-x", "c", str(c_file)],
                                  capture_output=True, text=True, check=True).stdout
        assert "evil_title" not in stripped, c_file


@pytest.mark.parametrize("text", [HOSTILE, "???/", "x??/", "*\\", "\\", "/\\\n*", "*??/\n/", "a\r\nb"])
def test_derived_c_comments_stay_comments(text, tmp_path):
    """derive/'s c_comment (titles, limb names and paths in the generated kernels): a block
    comment of it compiles under -std=c99 -Wall -Werror, which has trigraphs, and hides it."""
    from parakin.derive.literals import c_comment

    source = "/* " + c_comment(text) + "\n * " + c_comment(text) + "\n */\nint kept;\n"
    path = tmp_path / "t.c"
    path.write_text(source)
    proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fsyntax-only", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, (source, proc.stderr)
    stripped = subprocess.run(["gcc", "-std=c99", "-E", "-P", str(path)], capture_output=True, text=True,
                              check=True).stdout
    assert stripped.split() == ["int", "kept;"], stripped


# --- Minor: absurd Newton options -------------------------------------------------------
@pytest.mark.parametrize("backend", ["numpy", "c"])
@pytest.mark.parametrize("options", [dict(tol=np.inf), dict(tol=1e300), dict(tol=True), dict(tol=1e-2),
                                     dict(tol=np.nan), dict(max_iterations=True), dict(max_iterations=2**63),
                                     dict(max_iterations=0), dict(max_iterations=10**6), dict(max_iterations=2.0)],
                         ids=repr)
def test_forward_kinematics_refuses_absurd_newton_options(backend, options):
    """0.3.0: tol = inf, 1e300 or True returned the start pose (0.7 m off) with no error;
    max_iterations = True or 2**63 ran, and its message quoted them."""
    m = get("prs3")
    q = m.inverse_kinematics(np.array(G0))
    name = next(iter(options))
    with pytest.raises(ValueError, match=rf"^forward_kinematics: {name} must be a?\s?positive") as info:
        m.forward_kinematics(q, backend=backend, **options)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match=rf"^forward_kinematics: {name} must be"):
        m.bind("forward_kinematics", backend=backend, **options)
    if name == "tol":
        with pytest.raises(ValueError, match=r"^forward_motion: tol must be positive"):
            m.forward_motion(q, np.zeros(3), np.zeros(3), backend=backend, **options)
        with pytest.raises(ValueError, match=r"^forward_motion: tol must be positive"):
            m.bind("forward_motion", backend=backend, **options)


def test_forward_kinematics_takes_numpy_scalars_and_the_largest_stated_options():
    m = get("prs3")
    q = m.inverse_kinematics(np.array(G0))
    for kw in (dict(tol=np.float64(1e-12), max_iterations=np.int64(40)), dict(tol=1e-12, max_iterations=10_000)):
        np.testing.assert_allclose(m.forward_kinematics(q, g0=[0.29, 0.69, 0.64], **kw), G0, rtol=0, atol=1e-9)
    g = m.forward_kinematics(q, tol=1e-3)  # the largest tol: the pose within a millimetre's worth
    assert np.all(np.abs(m.inverse_kinematics(g) - q) <= 1e-3)


def test_no_convergence_quotes_the_iterations_run():
    """An unreachable q (sliders 3 m apart, rods 0.54 m long) stalls: the message says how
    many iterations ran, not the 10000 asked for (0.3.0 quoted the request, and on backend
    'c' 2**63 as given)."""
    m = get("prs3")
    with pytest.raises(ValueError, match=r"no convergence at sample 0: .* after (\d+) Newton iterations") as info:
        m.forward_kinematics([0.0, 0.0, 3.0], max_iterations=10_000, limits=False, backend="numpy")  # (it counts)
    ran = int(re.search(r"after (\d+) Newton", str(info.value)).group(1))
    assert 1 <= ran < 10_000
    with pytest.raises(ValueError, match=r"after at most 10000 Newton iterations"):  # the kernel does not count
        m.forward_kinematics([0.0, 0.0, 3.0], max_iterations=10_000, limits=False, backend="c")


# --- Minor: one bound evaluator shared by threads -------------------------------------------
def _hammer(call, poses, reference, threads=4):
    """``threads`` threads call ``call`` on their own share of ``poses`` while the others do;
    returns (calls whose result differed from ``reference``, errors raised)."""
    barrier = threading.Barrier(threads)
    wrong, errors = [0] * threads, [[] for _ in range(threads)]

    def work(t):
        barrier.wait()
        for k in range(t, len(poses), threads):
            try:
                got = call(poses[k])
                # read at once (the result is the evaluator's buffer); another pose's value is off
                # by ~1e-3 (poses 0.05 apart), rounding by ~1e-16
                ok = np.allclose(got, reference[k], rtol=0, atol=1e-12)
            except RuntimeError as exc:
                errors[t].append(str(exc))
                continue
            wrong[t] += not ok

    pool = [threading.Thread(target=work, args=(t,)) for t in range(threads)]
    for th in pool:
        th.start()
    for th in pool:
        th.join()
    return sum(wrong), [e for es in errors for e in es]


@pytest.mark.parametrize("method", ["inverse_kinematics", "forward_kinematics"])
def test_one_bound_evaluator_shared_by_threads_is_refused_never_wrong(method):
    """0.3.0: 4 threads on one bound inverse kinematics got 29 wrong values in 6000 calls."""
    m = get("prs3")
    rng = np.random.default_rng(3)
    g = np.array(G0) + rng.uniform(-0.05, 0.05, (2000, 3))
    q = m.inverse_kinematics(g)
    # the unbound evaluator on the same backend (forward kinematics: Newton's own rounding)
    poses, reference = (g, m.inverse_kinematics(g, backend="c")) if method == "inverse_kinematics" else (
        q, m.forward_kinematics(q, backend="c"))
    bound = m.bind(method)
    wrong, errors = _hammer(bound, poses, reference)
    assert wrong == 0
    assert errors, "four threads shared one evaluator and none was refused"
    assert all(e == errors[0] or ("bind one per thread" in e) for e in errors)
    assert re.fullmatch(r"Bound.*prs3.* is used by two threads \(.+ and .+\): it is not thread safe; "
                        r"bind one per thread", errors[0]), errors[0]
    # one evaluator per thread: every call right, none refused
    own = threading.local()

    def per_thread(x):
        if not hasattr(own, "bound"):
            own.bound = m.bind(method)
        return own.bound(x)

    assert _hammer(per_thread, poses, reference) == (0, [])


def test_a_bound_evaluator_passes_to_another_thread_when_its_owner_ends():
    m = get("prs3")
    bound = m.bind("inverse_kinematics")
    g = np.array(G0)
    out, refused = [], []

    def call():
        try:
            out.append(bound(g).copy())
        except RuntimeError as exc:
            refused.append(str(exc))

    for _ in range(2):  # one after the other: the second thread takes it over
        th = threading.Thread(target=call)
        th.start()
        th.join()
    np.testing.assert_allclose(out, [Q0, Q0], rtol=0, atol=TOL)
    np.testing.assert_allclose(bound(g), Q0, rtol=0, atol=TOL)  # now the main thread's, which lives on
    th = threading.Thread(target=call)
    th.start()
    th.join()
    assert len(out) == 2 and len(refused) == 1 and "bind one per thread" in refused[0]


# --- Minor: the exported limit check at a non-finite pose ------------------------------------
NONFINITE_POSES = [[np.nan, 0.7, 0.645], [0.3, np.nan, 0.645], [0.3, 0.7, np.nan], [np.inf, 0.7, 0.645],
                   [0.3, -np.inf, 0.645], [0.3, 0.7, np.inf], [np.nan] * 3]


@pytest.fixture(scope="module")
def exported_prs3(tmp_path_factory):
    """The exported prs3 library built as a shared object (its own C, not parakin's cache)."""
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    folder = tmp_path_factory.mktemp("export") / "lib"
    export_c(get("prs3"), folder)
    so = folder / "libparakin_prs3.so"
    subprocess.run(["gcc", "-std=c99", "-O0", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",  # -O0: 3x faster to build
                    str(folder / "parakin_prs3.c"), "-o", str(so), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(so))
    lib.parakin_prs3_limit_check_1.restype = None
    lib.parakin_prs3_limit_check_1.argtypes = [ctypes.c_void_p] * 4
    lib.parakin_prs3_limit_check.restype = None
    lib.parakin_prs3_limit_check.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 4
    return lib, (folder / "parakin_prs3.h").read_text()


def _exported_margins(lib, g, limits, geometry):
    g, limits, geometry = (np.ascontiguousarray(x, dtype=float) for x in (g, limits, geometry))
    single, batch = np.empty(len(g)), np.empty(len(g))
    for i in range(len(g)):
        lib.parakin_prs3_limit_check_1(g[i].ctypes.data, limits.ctypes.data, geometry.ctypes.data,
                                       single[i:].ctypes.data)
    lib.parakin_prs3_limit_check(len(g), g.ctypes.data, limits.ctypes.data, geometry.ctypes.data, batch.ctypes.data)
    return single, batch


def test_exported_limit_check_is_negative_at_a_non_finite_pose(exported_prs3):
    """0.3.0: NaN, so a controller testing margin < 0 took a NaN pose as inside the limits."""
    lib, header = exported_prs3
    m = get("prs3")
    limits = np.array(list(m.limits.values()), dtype=float).reshape(-1)
    geometry = np.array(m.default_geometry.as_tuple())
    inside = [G0, [0.0, 0.0, 0.645]]  # the paper's pose and home: inside the description's limits
    assert m.joint_limits(np.array(inside), errors="mask").valid.all()
    single, batch = _exported_margins(lib, inside + NONFINITE_POSES, limits, geometry)
    np.testing.assert_array_equal(single, batch)
    assert np.all(single[:2] > 0)
    assert np.all(single[2:] < 0), single  # -inf; never NaN, never >= 0
    # a NaN limit or geometry entry: every pose counts as beyond
    for lim, geo in ((np.where(np.arange(limits.size) == 3, np.nan, limits), geometry),
                     (limits, np.where(np.arange(geometry.size) == 1, np.inf, geometry))):
        single, _ = _exported_margins(lib, inside, lim, geo)
        assert np.all(single < 0), single
    assert "-inf where an input is not finite" in header


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_the_runtime_limit_check_is_negative_at_a_non_finite_pose(backend):
    """The same kernel (and its NumPy twin) as the runtime calls it, and what the API says."""
    from parakin.runtime import evaluators as ev

    m = get("prs3")
    limits = np.array(list(m.limits.values()), dtype=float).reshape(-1)
    g = np.array([G0, *NONFINITE_POSES])
    with np.errstate(invalid="ignore"):
        margin = ev.evaluate("limit_check", {"g": g, "limits": limits}, m.default_geometry.as_tuple(), len(g),
                             backend, m.key)["min_limit_margin"][:, 0]
    assert margin[0] > 0 and np.all(margin[1:] < 0), margin
    with pytest.raises(ValueError, match="NaN or infinite"):  # the API refuses them before any kernel
        m.joint_limits(g, errors="mask", backend=backend)

