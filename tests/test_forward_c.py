"""Forward kinematics and forward motion in generated C (issue 15 item 2) against the
NumPy reference path, and the standalone C library of ``parakin export-c`` (item 5)
compiled with ``-std=c99 -Wall -Wextra -Werror`` against the Python API."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from parakin.cli import main
from parakin.export.c_library import export_c
from parakin.mechanism import get
from parakin.runtime import c_forward as forward_c
from parakin.runtime import evaluators as ev

MECHANISMS = ["prs3", "rps3", "tricept"]


def _home(m):
    home = dict(m.spec.pose.home)
    return np.array([home.get(c, 0.0) for c in m.coordinates])


def _random_q(m, n, seed=0, spread=0.15):
    rng = np.random.default_rng(seed)
    g = _home(m) + rng.uniform(-spread, spread, (2 * n, len(m.coordinates)))
    q, ok = m.inverse_kinematics(g, errors="mask")
    return np.ascontiguousarray(q[ok][:n])


def _cond(m, g):
    J = ev.evaluate("actuator_jacobian", {"g": np.ascontiguousarray(g)}, m.default_geometry.as_tuple(), len(g),
                    "numpy", m.key)["J_q"]
    return np.linalg.cond(J)


@pytest.mark.parametrize("name", MECHANISMS)
def test_c_forward_kinematics_matches_numpy_on_random_poses(name):
    m = get(name)
    q = _random_q(m, 400, seed=1)
    g_np = m.forward_kinematics(q)
    g_c = m.forward_kinematics(q, backend="c")
    # independent of both Newton loops: the pose reproduces q (NumPy inverse kinematics)
    np.testing.assert_allclose(m.inverse_kinematics(g_c), q, rtol=0, atol=1e-12)
    # both stop with max |q(g) - q| <= 1e-12, so they agree to about cond(J_q) * 1e-12 (LU / Jacobi SVD
    # here, LAPACK there: different rounding in each step): 1e-12 where J_q is well conditioned, and
    # near theta = 0 (3-PRS, 3-RPS: psi barely determined, cond up to ~1e7) within 10 cond * 1e-12
    cond = _cond(m, g_np)
    dev = np.abs(g_c - g_np).max(axis=1)
    well = cond < 1e3
    assert well.mean() > 0.5
    assert dev[well].max() <= 1e-12
    assert np.all(dev <= 10 * np.maximum(cond, 1) * 1e-12)
    # the canonical chart: theta >= 0, psi in (-pi, pi] where the description asks for it
    pose = m.spec.pose
    if pose.nonnegative is not None:
        assert np.all(g_c[:, m.coordinates.index(pose.nonnegative)] >= 0)
    for c in pose.periodic:
        a = g_c[:, m.coordinates.index(c)]
        assert np.all((a > -np.pi) & (a <= np.pi))


def test_c_keeps_an_undetermined_coordinate_like_numpy():
    """3-PRS at theta = 0: psi does not change q; the minimum-norm step leaves psi at g0's."""
    m = get("prs3")
    g = np.array([[0.3, 0.0, 0.62], [-1.2, 0.0, 0.7]])
    q = m.inverse_kinematics(g)
    g0 = np.array([[0.7, 0.05, 0.6], [0.4, 0.02, 0.66]])
    g_np = m.forward_kinematics(q, g0=g0)
    g_c = m.forward_kinematics(q, g0=g0, backend="c")
    np.testing.assert_allclose(m.inverse_kinematics(g_c), q, rtol=0, atol=1e-12)
    # cond(J_q) is infinite at theta = 0: the poses agree (same q, theta = 0, same z), psi as in NumPy
    # to the accuracy the pose has (an O(1e-6) theta left by the last step moves psi's fate)
    np.testing.assert_allclose(g_c[:, 1:], g_np[:, 1:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(g_c[:, 0], g_np[:, 0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", MECHANISMS)
def test_c_failure_cases_give_the_same_status_and_error(name):
    m = get(name)
    q = _random_q(m, 6, seed=2)
    q[1, 0] += 3.0  # unreachable: one actuator 3 m (or rad) away from the others
    q[3, 2] -= 2.0
    with pytest.raises(ValueError) as e_np:
        m.forward_kinematics(q)
    with pytest.raises(ValueError) as e_c:
        m.forward_kinematics(q, backend="c")
    assert str(e_c.value).split(": residual")[0] == str(e_np.value).split(": residual")[0]
    r_np, r_c = m.forward_kinematics(q, errors="mask"), m.forward_kinematics(q, errors="mask", backend="c")
    np.testing.assert_array_equal(r_c.valid, r_np.valid)
    assert not r_c.valid[1] and not r_c.valid[3] and r_c.valid[0]
    assert np.isnan(r_c.value[~r_c.valid]).all()
    # non-convergence within the iteration budget: the same samples stop unconverged
    q = _random_q(m, 200, seed=3)
    for it in (1, 2, 3):
        a = m.forward_kinematics(q, errors="mask", max_iterations=it)
        b = m.forward_kinematics(q, errors="mask", max_iterations=it, backend="c")
        np.testing.assert_array_equal(b.valid, a.valid)


@pytest.mark.parametrize("name", MECHANISMS)
def test_c_forward_motion_kernel_matches_the_api(name):
    m = get(name)
    q = _random_q(m, 50, seed=4)
    rng = np.random.default_rng(5)
    qd, qdd = rng.normal(size=q.shape) * 0.1, rng.normal(size=q.shape) * 0.1
    ref = m.forward_motion(q, qd, qdd)
    g0 = np.tile(_home(m), (len(q), 1))
    g, tw, ac, res, status = forward_c.forward_motion(m.key, q, qd, qdd, g0, m.default_geometry.as_tuple(),
                                                      1e-12, 40)
    assert np.all(status == 0) and np.all(res <= 1e-12)
    np.testing.assert_allclose(g, ref.g, rtol=0, atol=1e-9)
    # twist and accelerator: the forward_velocity / forward_accelerator kernels at g (a pose equal to
    # the API's to ~cond * 1e-12), and they are O(1) per unit rate
    np.testing.assert_allclose(tw, ref.twist, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ac, ref.accelerator, rtol=1e-8, atol=1e-9)
    # the API on backend 'c' (Newton in C) gives the same motion
    c = m.forward_motion(q, qd, qdd, backend="c")
    np.testing.assert_allclose(c.twist, ref.twist, rtol=1e-8, atol=1e-9)


def test_c_backend_rejects_bad_options_like_numpy():
    m = get("prs3")
    with pytest.raises(ValueError, match="backend must be one of"):
        m.forward_kinematics([0.1, 0.1, 0.1], backend="fortran")
    with pytest.raises(ValueError, match="tol must be positive"):
        m.forward_kinematics([0.1, 0.1, 0.1], backend="c", tol=-1.0)


# --- the standalone library ---------------------------------------------------------------------
def _driver(name, sigs, cases):
    """A C program (written here, from MANIFEST's signatures, independently of export_c) that
    reads the inputs of each case from stdin and writes every output of the single-sample
    function (and of the batch one, for the same samples) to stdout, as raw doubles."""
    lines = ["#include <stdio.h>", "#include <stdlib.h>", f'#include "parakin_{name}.h"',
             "static void rd(double *x, size_t k) { if (fread(x, sizeof(double), k, stdin) != k) exit(3); }",
             "static void wr(const double *x, size_t k) { fwrite(x, sizeof(double), k, stdout); }",
             "int main(void)", "{", "    long n; if (fread(&n, sizeof(long), 1, stdin) != 1) return 3;"]
    for evname in cases:
        sig = sigs[evname]
        lines.append("    {")
        for p, s in sig["inputs"] + sig["outputs"]:
            size = int(np.prod(s))
            lines.append(f"        double *{p}_ = malloc(sizeof(double) * {size} * n);")
        for p, s in sig["inputs"]:
            size = int(np.prod(s))
            shared = p in ("geometry", "inertia", "gravity")
            lines.append(f"        rd({p}_, {size} * {'1' if shared else 'n'});")
        args1 = []
        for p, s in sig["inputs"]:
            size = int(np.prod(s))
            args1.append(f"{p}_" if p in ("geometry", "inertia", "gravity") else f"{p}_ + {size} * i")
        args1 += [f"{p}_ + {int(np.prod(s))} * i" for p, s in sig["outputs"]]
        lines.append(f"        for (long i = 0; i < n; ++i) parakin_{name}_{evname}_1({', '.join(args1)});")
        for p, s in sig["outputs"]:
            lines.append(f"        wr({p}_, {int(np.prod(s))} * n);")
        argsb = ["n"] + [f"{p}_" for p, _ in sig["inputs"]] + [f"{p}_" for p, _ in sig["outputs"]]
        lines.append(f"        parakin_{name}_{evname}({', '.join(argsb)});")
        for p, s in sig["outputs"]:
            lines.append(f"        wr({p}_, {int(np.prod(s))} * n);")
        lines.append("    }")
    ng, f = len(get(name).coordinates), get(name).f
    lines += ["    {",
              f"        double *q = malloc(sizeof(double) * {f} * n), *g0 = malloc(sizeof(double) * {ng} * n);",
              f"        double *g = malloc(sizeof(double) * {ng} * n), *res = malloc(sizeof(double) * n);",
              "        int *st = malloc(sizeof(int) * n);",
              f"        double geometry[{len(get(name).parameters)}];",
              f"        rd(q, {f} * n); rd(g0, {ng} * n); rd(geometry, {len(get(name).parameters)});",
              f"        for (long i = 0; i < n; ++i) st[i] = parakin_{name}_forward_kinematics_1(q + {f} * i, "
              f"g0 + {ng} * i, geometry, 1e-12, 40, g + {ng} * i, res + i);",
              f"        wr(g, {ng} * n);",
              "        for (long i = 0; i < n; ++i) { double s = st[i]; wr(&s, 1); }",
              f"        long failed = parakin_{name}_forward_kinematics(n, q, g0, geometry, 1e-12, 40, g, res, st);",
              f"        wr(g, {ng} * n);",
              "        double d = failed; wr(&d, 1);",
              "    }", "    return 0;", "}", ""]
    return "\n".join(lines)


CASES = ["inverse_kinematics", "inverse_velocity", "inverse_acceleration", "jacobian", "hessian",
         "inverse_dynamics"]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("name", MECHANISMS)
def test_exported_library_compiles_strictly_and_matches_the_python_api(name, tmp_path):
    m = get(name)
    folder = tmp_path / "lib"
    files = export_c(m, folder)
    assert {p.name for p in files} >= {f"parakin_{name}.h", f"parakin_{name}.c", "main.c", "Makefile"}
    header = (folder / f"parakin_{name}.h").read_text()
    assert "malloc" not in (folder / f"parakin_{name}.c").read_text() + (folder / f"{name}_forward.c").read_text()
    for word in ("PARAKIN_OK", "PARAKIN_NO_CONVERGENCE", "geometry[0]", "[m]"):
        assert word in header
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]
    # the library and its example with the Makefile (strict flags), and the example runs
    proc = subprocess.run(["make", "-C", str(folder), "CC=gcc"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert subprocess.run([str(folder / "example")], capture_output=True, text=True).returncode == 0
    sigs = ev.manifest(m.key)["signatures"]
    (folder / "driver.c").write_text(_driver(name, sigs, CASES))
    proc = subprocess.run(["gcc", *flags, str(folder / "driver.c"), str(folder / f"libparakin_{name}.a"), "-lm",
                           "-o", str(folder / "driver")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr

    rng = np.random.default_rng(7)
    n = 64
    home = _home(m)
    g = home + rng.uniform(-0.1, 0.1, (n, len(home)))
    gd, gdd = rng.normal(size=g.shape), rng.normal(size=g.shape)
    geo = np.array(m.default_geometry.as_tuple())
    gravity = np.array([0.0, 0.0, -9.81])
    inertia = m.inertial_parameters()
    shared = {"geometry": geo, "inertia": inertia, "gravity": gravity}
    data = [np.array([n], dtype=np.int64).tobytes()]
    per_sample = {"g": g, "g_dot": gd, "g_ddot": gdd, "wrench_force": np.zeros((n, 3)),
                  "wrench_moment": np.zeros((n, 3))}
    for evname in CASES:
        for p, _ in sigs[evname]["inputs"]:
            data.append(np.ascontiguousarray(shared[p] if p in shared else per_sample[p], dtype=np.float64).tobytes())
    q = m.inverse_kinematics(g)
    g0 = np.tile(home, (n, 1))
    data += [q.tobytes(), g0.tobytes(), geo.tobytes()]
    out = subprocess.run([str(folder / "driver")], input=b"".join(data), capture_output=True, check=True).stdout
    flat = np.frombuffer(out, dtype=np.float64)

    # the Python API (backend 'numpy'), per evaluator's main output
    api = {
        "inverse_kinematics": m.inverse_kinematics(g),
        "inverse_velocity": m.inverse_velocity(g, gd),
        "inverse_acceleration": m.inverse_acceleration(g, gd, gdd),
        "jacobian": m.jacobian(g),
        "hessian": m.hessian(g),
        "inverse_dynamics": m.inverse_dynamics(g, gd, gdd, gravity=gravity).force,
    }
    pos = 0
    for evname in CASES:
        outs = sigs[evname]["outputs"]
        got = {}
        for rep in range(2):  # single-sample functions, then the batch function
            for p, s in outs:
                k = n * int(np.prod(s))
                got[p, rep] = flat[pos:pos + k].reshape((n,) + tuple(s))
                pos += k
        main_out = outs[0][0]
        ref = api[evname]
        # same C code as backend 'c', NumPy evaluates the same CSE'd expressions: rounding only
        # (|values| up to ~1e3 for H and forces at unit rates)
        scale = max(1.0, float(np.abs(ref).max()))
        np.testing.assert_allclose(got[main_out, 0], ref, rtol=0, atol=1e-11 * scale, err_msg=evname)
        np.testing.assert_array_equal(got[main_out, 1], got[main_out, 0])
    ng = len(home)
    g_single = flat[pos:pos + n * ng].reshape(n, ng)
    pos += n * ng
    status = flat[pos:pos + n]
    pos += n
    g_batch = flat[pos:pos + n * ng].reshape(n, ng)
    failed = flat[pos + n * ng]
    assert np.all(status == 0) and failed == 0
    np.testing.assert_array_equal(g_batch, g_single)
    g_ref = m.forward_kinematics(q)
    cond = _cond(m, g_ref)
    # as in test_c_forward_kinematics_matches_numpy_on_random_poses: 1e-12 up to cond(J_q)
    assert np.all(np.abs(g_single - g_ref).max(axis=1) <= 10 * np.maximum(cond, 1) * 1e-12)
    np.testing.assert_allclose(m.inverse_kinematics(g_single), q, rtol=0, atol=1e-12)


def test_cli_export_c(tmp_path, capsys):
    assert main(["export-c", "--mechanism", "tricept", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "parakin_tricept.h").is_file()
    assert "make -C" in capsys.readouterr().out
    (tmp_path / "file").write_text("x")
    assert main(["export-c", "--mechanism", "prs3", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err
    assert "exists and is not a folder" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("name", MECHANISMS)
def test_c_lockstep_blocks_with_mixed_samples_match_numpy(name):
    """The batch kernel iterates blocks of samples in lockstep (derive/newton_c.py, BLOCK): samples
    that converge, stall (unreachable) or run out of iterations at different steps share a block,
    and a last block is partly filled; each must take its own steps, as in the NumPy reference."""
    m = get(name)
    q = _random_q(m, 75, seed=8, spread=0.3)  # 32 + 32 + 11
    q[[3, 40, 70], 0] += 3.0  # unreachable, in three blocks
    g0 = np.tile(_home(m), (len(q), 1))
    g0[::5] += 0.05  # other starting points: other iteration counts
    for it in (2, 40):
        a = m.forward_kinematics(q, g0=g0, errors="mask", max_iterations=it)
        b = m.forward_kinematics(q, g0=g0, errors="mask", max_iterations=it, backend="c")
        np.testing.assert_array_equal(b.valid, a.valid)
        assert not b.valid[[3, 40, 70]].any()
        ok = a.valid
        cond = _cond(m, a.value[ok])
        dev = np.abs(b.value[ok] - a.value[ok]).max(axis=1)
        assert np.all(dev <= 10 * np.maximum(cond, 1) * 1e-12)  # as in the random-pose test
    assert b.valid.sum() == len(q) - 3
