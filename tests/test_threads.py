"""Large batches on threads (issue 15, item 3): results bit-identical to one thread.

What could differ, and what each test pins down:

* the kernels' values: gcc runs the last iterations of a call in a vector
  epilogue that rounds differently (libmvec's 4-wide and glibc's scalar cos),
  so the same sample can differ in its last bits at the end of a call and
  inside one (checked first: ``test_the_hazard_is_real``).  Every output of
  every evaluator of every built-in must equal, bit for bit, one plain kernel
  call over the whole batch, for 1, 2 and 3 threads and batch sizes that are
  no multiple of the chunk or block size;
* the status: the per-sample bytes and the count must be those of the
  whole-batch status function of :mod:`parakin.runtime.c_status` (the accuracy screen's
  threshold depends on the batch's largest rate, not a chunk's);
* the API: values, masks and error messages of the public methods (and
  workspace_map, forward kinematics) for threads=1 against 2 and 3, with
  unreachable, singular, non-finite and cancelling samples in the batch.

The thread pool's own contract (chunk bounds, task order, exceptions, nesting,
fork) is tested directly.
"""

from __future__ import annotations

import math
import multiprocessing
import os

import numpy as np
import pytest

from parakin.analysis.workspace import workspace_map
from parakin.core import joint_limits as jl
from parakin.mechanism import get
from parakin.runtime import c_blocked_status as _blocked_status
from parakin.runtime import c_build
from parakin.runtime import c_chunked as _chunked_c
from parakin.runtime import c_forward as forward_c
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads
from parakin.runtime.tolerances import SCREEN as _SCREEN

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of at least one block (a few thousand samples) instead of MIN_CHUNK, so that
    moderate batches are cut several times."""
    monkeypatch.setattr(batch_threads, "MIN_CHUNK", 64)
    monkeypatch.setattr(forward_c, "FORWARD_MIN_CHUNK", 64)


def _box(m):
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    return lo, hi


def _hostile_inputs(m, name, n, seed):
    """Inputs of evaluator ``name`` for n samples: mostly the workspace box with ordinary rates,
    with sparse samples (in a few places of the batch only) that are unreachable, far out, non-finite,
    with tiny rates (outputs below the accuracy screen's threshold) or huge ones."""
    rng = np.random.default_rng(seed)
    lo, hi = _box(m)
    out = {}
    for i, shape in ev.signature(name, m.key)["inputs"]:
        k = math.prod(shape)
        if i == "geometry":
            continue
        if i == "inertia":
            out[i] = m.inertial_parameters()
        elif i == "gravity":
            out[i] = np.array([0.0, 0.0, -9.81])
        elif i == "limits":
            out[i] = np.ascontiguousarray(jl.default_limits(m.spec).reshape(-1))
        elif i == "g":
            out[i] = rng.uniform(lo, hi, (n, k))
        else:
            out[i] = rng.normal(size=(n, k))
    g = out["g"]
    for at in (5, n // 3, n // 3 + 1, n - 3):  # clusters of odd samples, one near the end
        sl = slice(at, at + 3)
        g[sl] = lo - 2.0 * (hi - lo)  # out of reach (or singular) for every built-in
    g[n // 2] = np.nan
    g[n // 2 + 7, 0] = np.inf
    for key in out:
        if key in ev.SHARED:
            continue
        if key != "g":
            out[key][2 * n // 3: 2 * n // 3 + 40] *= 1e-14  # tiny outputs: the accuracy bit
            # small ones, flagged only by the threshold of the whole batch (its largest rate is below)
            out[key][n // 8: n // 8 + 40] *= 1e-6
            out[key][n - 40] *= 100.0  # a large rate near the end raises the batch's threshold (not the chunks')
    return {k: np.ascontiguousarray(v) for k, v in out.items()}


def _bits_equal(a, b):
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_the_hazard_is_real():
    """Cutting a batch naively changes last bits (so the equality tests below can fail)."""
    m = get("prs3")
    geo = m.default_geometry.as_tuple()
    n = 1037
    inputs = _hostile_inputs(m, "twist", n, 0)
    inputs["g"][:] = np.random.default_rng(1).uniform(*_box(m), (n, 3))
    whole = ev.evaluate("twist", inputs, geo, n, "c", m.key)["twist"]
    cut = np.concatenate([ev.evaluate("twist", {k: v[s:e] for k, v in inputs.items()}, geo, e - s, "c", m.key)
                          ["twist"] for s, e in ((0, 64), (64, 640), (640, n))])
    assert not _bits_equal(whole, cut)


@pytest.mark.parametrize("mech", BUILTINS)
def test_chunked_kernels_and_status_equal_one_whole_batch_call(mech, small_chunks):
    """Every evaluator: outputs bit for bit as one plain kernel call, status bytes and count as the
    whole-batch status function, for 1, 2 and 3 threads, batches of 2.4 and 3.7 blocks."""
    m = get(mech)
    geo = m.default_geometry.as_tuple()
    L = m.characteristic_length(geo)
    for name, sig in ev.manifest(m.key)["signatures"].items():
        block = _blocked_status.block_size(sig)
        for n in (int(2.4 * block) + 3, int(3.7 * block) + 1):
            inputs = _hostile_inputs(m, name, n, seed=n)
            args, _keep, ref = c_build.c_args(m.key, name, inputs, geo, n)
            status = np.empty(n, dtype=np.uint8)
            with np.errstate(all="ignore"):
                ref_bad = c_build.c_function(m.key, name).status(n, *args, 1e-4, _SCREEN, L, 1, status.ctypes.data)
            # odd samples in some blocks (the exact per-sample pass), none in others (the flat screen)
            assert 0 < ref_bad < n // 10 or "limits" in inputs
            # (the joint-limit evaluators too: their margins set bit 64 in both; a chunked screen that
            # ignored them returned status 0 beyond a limit)
            compare_status = True
            for threads in (1, 2, 3):
                out, bad, st = _chunked_c.evaluate(name, inputs, geo, n, m.key, threads, 1e-4, _SCREEN, L, True)
                if compare_status:
                    assert bad == ref_bad, (name, n, threads)
                    assert np.array_equal(st, status), (name, n, threads)
                for o in ref:
                    assert _bits_equal(out[o], ref[o]), (name, o, n, threads)
            # the plain threaded evaluate (no status wanted) too
            out = ev.evaluate(name, inputs, geo, n, "c", m.key, threads=3)
            assert all(_bits_equal(out[o], ref[o]) for o in ref), name


def test_status_with_accuracy_off_and_every_block_clean(small_chunks):
    """accuracy=False (no rate-dependent bit) and a batch without any odd sample (every block
    takes the fast screen): still the whole-batch status, i.e. all zero here."""
    m = get("prs3")
    geo = m.default_geometry.as_tuple()
    n = 50_001
    rng = np.random.default_rng(2)
    inputs = {"g": rng.uniform(*_box(m), (n, 3)), "g_dot": rng.normal(size=(n, 3)),
              "g_ddot": rng.normal(size=(n, 3))}
    args, _keep, _outs = c_build.c_args(m.key, "inverse_acceleration", inputs, geo, n)  # keep: the buffers live
    for accuracy in (0, 1):
        status = np.empty(n, dtype=np.uint8)
        ref = c_build.c_function(m.key, "inverse_acceleration").status(n, *args, 1e-4, _SCREEN, 0.25, accuracy,
                                                                   status.ctypes.data)
        _, bad, st = _chunked_c.evaluate("inverse_acceleration", inputs, geo, n, m.key, 2, 1e-4, _SCREEN, 0.25,
                                         bool(accuracy))
        assert bad == ref and np.array_equal(st, status)
    assert ref == 0


# --- the public API ---------------------------------------------------------------------
def _invalid_poses(m, rng, k):
    """k poses nearest to a singularity or out of reach (the smallest measure among random poses of a
    wide box, half of them with z = 0; the NumPy backend's diagnostics)."""
    lo, hi = _box(m)
    wide = rng.uniform(lo - 6 * (hi - lo), hi + 6 * (hi - lo), (60000, 3))
    wide[::2, 2] = 0.0  # the platform in the base plane: the Tricept's singularity
    out = ev.evaluate("forward_velocity", {"g": wide, "q_a_dot": np.ones_like(wide)}, m.default_geometry.as_tuple(),
                      len(wide), "numpy", m.key)
    with np.errstate(invalid="ignore"):
        worst = np.min([out[k][:, 0] for k in ("pivot_ratio", "min_transmission", "min_reach") if k in out], axis=0)
        worst = np.where(np.isnan(worst), -1.0, worst)
    return wide[np.argsort(worst)[:k]]  # the worst (the tests check that they are refused)


def _api_inputs(m, n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = _box(m)
    g = rng.uniform(lo, hi, (n, 3))
    g[[17, n // 2, n - 5]] = _invalid_poses(m, rng, 3)  # unreachable: in the first, a middle and the last chunk
    gd, gdd = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    gd[n // 3: n // 3 + 20] *= 1e-14
    gdd[n // 3: n // 3 + 20] *= 1e-14
    return g, gd, gdd


def _calls(m, g, gd, gdd):
    calls = {
        "inverse_kinematics": lambda **k: m.inverse_kinematics(g, **k),
        "jacobian": lambda **k: m.jacobian(g, **k),
        "inverse_velocity": lambda **k: m.inverse_velocity(g, gd, **k),
        "inverse_acceleration": lambda **k: m.inverse_acceleration(g, gd, gdd, **k),
        "conditioning": lambda **k: m.conditioning(g, **k),
        "forward_accelerator": lambda **k: m.forward_accelerator(g, gd, gdd, **k),
        "motion": lambda **k: m.motion(g, gd, gdd, **k),
    }
    if m.spec.bodies:
        calls["inverse_dynamics"] = lambda **k: m.inverse_dynamics(g, gd, gdd, **k)
    return calls


def _flat(value):
    """The arrays of a result (an array, a tuple or a named tuple of arrays)."""
    return [value] if isinstance(value, np.ndarray) else [np.asarray(v) for v in value]


@pytest.mark.parametrize("mech", BUILTINS)
def test_methods_mask_and_values_identical_for_any_threads(mech, small_chunks):
    m = get(mech)
    n = 20_011  # two to five chunks, no multiple of any block size
    g, gd, gdd = _api_inputs(m, n, 5)
    refused = 0
    for method, call in _calls(m, g, gd, gdd).items():
        ref = call(backend="c", errors="mask", threads=1)
        assert np.count_nonzero(~ref.valid) < n // 100, method
        refused += np.count_nonzero(~ref.valid)
        for threads in (2, 3):
            res = call(backend="c", errors="mask", threads=threads)
            assert np.array_equal(res.valid, ref.valid), (method, threads)
            for a, b in zip(_flat(res.value), _flat(ref.value), strict=True):
                assert _bits_equal(a, b), (method, threads)
    assert refused  # (the 3-RPS's inverse methods accept every pose; its forward ones refuse some)


@pytest.mark.parametrize("mech", BUILTINS)
def test_methods_raise_the_first_bad_sample_for_any_threads(mech, small_chunks):
    """errors='raise': the same exception type and message (the first bad sample in batch order)."""
    m = get(mech)
    n = 20_011
    g, gd, gdd = _api_inputs(m, n, 6)
    raised = 0
    for method, call in _calls(m, g, gd, gdd).items():
        try:
            value = call(backend="c", threads=1)
        except ValueError as exc:
            ref = exc
        else:  # a method that accepts every pose (the 3-RPS's inverse ones): the same values
            for threads in (2, 3):
                assert all(_bits_equal(a, b) for a, b in zip(_flat(call(backend="c", threads=threads)),
                                                             _flat(value), strict=True)), method
            continue
        raised += 1
        assert "sample" in str(ref)
        for threads in (2, 3):
            with pytest.raises(type(ref)) as got:
                call(backend="c", threads=threads)
            assert str(got.value) == str(ref), (method, threads)
    assert raised


@pytest.mark.parametrize("mech", ["prs3", "exechon"])
def test_forward_kinematics_and_motion_identical_for_any_threads(mech, small_chunks):
    m = get(mech)
    n = 3001
    rng = np.random.default_rng(7)
    g = rng.uniform(*_box(m), (n, 3))
    q = m.inverse_kinematics(g, backend="c", errors="mask").value
    q[np.isnan(q)] = 0.0
    q[[3, n - 2], 0] += 50.0  # one slider 50 m away from the others: no pose, Newton fails there
    qd, qdd = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    ref = m.forward_kinematics(q, backend="c", errors="mask", threads=1)
    motion = m.forward_motion(q, qd, qdd, backend="c", errors="mask", threads=1)
    assert not ref.valid[3] and not ref.valid[n - 2] and ref.valid.mean() > 0.9
    for threads in (2, 3):
        res = m.forward_kinematics(q, backend="c", errors="mask", threads=threads)
        assert np.array_equal(res.valid, ref.valid) and _bits_equal(res.value, ref.value)
        res = m.forward_motion(q, qd, qdd, backend="c", errors="mask", threads=threads)
        assert np.array_equal(res.valid, motion.valid)
        assert all(_bits_equal(a, b) for a, b in zip(_flat(res.value), _flat(motion.value), strict=True))
        with pytest.raises(ValueError) as one:
            m.forward_kinematics(q, backend="c", threads=1)
        with pytest.raises(ValueError) as many:
            m.forward_kinematics(q, backend="c", threads=threads)
        assert str(one.value) == str(many.value)


def test_workspace_map_identical_for_any_threads():
    m = get("tricept")
    samples = _api_inputs(m, 4321, 10)[0]  # the box, and 3 poses at a singularity or out of reach
    a = workspace_map(m, samples, chunk=1000, threads=1)
    b = workspace_map(m, samples, chunk=1000, threads=3)
    assert set(a) == set(b)
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), k
    assert (np.asarray(a["status"]) != 0).any() and (np.asarray(a["status"]) == 0).any()


def test_nan_inputs_give_the_message_of_the_full_check(small_chunks):
    """backend 'c' screens NaN/inf in the kernel's status instead of a pass in Python; the message
    and the order of the checks (first argument first) stay those of the full check (backend
    'numpy' does it before evaluating)."""
    m = get("prs3")
    n = 40_000
    g, gd, gdd = _api_inputs(m, n, 8)
    g, gd, gdd = np.abs(g) * 0 + [0.3, 0.7, 0.645], gd, gdd
    for bad in ({"g": (n - 1, 1, np.nan)}, {"g_ddot": (0, 2, np.inf)}, {"g_dot": (5, 0, -np.inf)},
                {"g": (7, 0, np.nan), "g_dot": (3, 1, np.nan)}):
        args = {"g": g.copy(), "g_dot": gd.copy(), "g_ddot": gdd.copy()}
        for key, (i, j, v) in bad.items():
            args[key][i, j] = v
        with pytest.raises(ValueError) as ref:
            m.inverse_acceleration(*args.values(), backend="numpy")
        for threads in (1, 2):
            for errors in ("raise", "mask"):
                with pytest.raises(ValueError) as got:
                    m.inverse_acceleration(*args.values(), backend="c", errors=errors, threads=threads)
                assert str(got.value) == str(ref.value)
    # a NaN input and a bad inertia (checked after the inputs): the NaN is reported, as before
    g3 = g.copy()
    g3[n - 2, 2] = np.nan
    with pytest.raises(ValueError) as ref:
        m.inverse_dynamics(g3, gd, gdd, inertia=np.ones(5), backend="numpy")
    with pytest.raises(ValueError) as got:
        m.inverse_dynamics(g3, gd, gdd, inertia=np.ones(5), backend="c", threads=2)
    assert str(got.value) == str(ref.value) and "g contains 1 NaN" in str(ref.value)
    # NaN in the first argument, a wrong shape in a later one: the NaN is reported (as before)
    g2 = g.copy()
    g2[3, 0] = np.nan
    with pytest.raises(ValueError, match="g contains 1 NaN"):
        m.inverse_acceleration(g2, gd[:, :2], gdd, backend="c")
    with pytest.raises(ValueError, match="g_dot must have shape"):
        m.inverse_acceleration(g, gd[:, :2], gdd, backend="c")


# --- the thread count --------------------------------------------------------------------
def test_threads_argument_and_environment(monkeypatch):
    m = get("prs3")
    g = [0.3, 0.7, 0.645]
    for bad in (0, -1, 1.5, "2", True):
        with pytest.raises(ValueError, match=r"inverse_kinematics: threads must be None or a positive integer"):
            m.inverse_kinematics(g, backend="c", threads=bad)
    with pytest.raises(ValueError, match="conditioning: threads must be"):
        m.conditioning(g, threads=0)
    with pytest.raises(ValueError, match="workspace_map: threads must be"):
        workspace_map("prs3", resolution=3, threads=0)
    assert batch_threads.requested(np.int64(3), "f") == 3
    monkeypatch.setenv(batch_threads.ENV, "3")
    assert batch_threads.requested(None, "f") == 3
    assert batch_threads.requested(2, "f") == 2  # the argument wins
    for bad in ("0", "two", "-4", "1.5"):
        monkeypatch.setenv(batch_threads.ENV, bad)
        with pytest.raises(ValueError, match=rf"f: PARAKIN_NUM_THREADS must be a positive integer .*{bad!r}"):
            batch_threads.requested(None, "f")
    monkeypatch.setenv(batch_threads.ENV, "")
    assert batch_threads.requested(None, "f") == batch_threads.available_cores() == len(os.sched_getaffinity(0))


def test_one_thread_takes_no_pool(monkeypatch, small_chunks):
    """threads=1 and PARAKIN_NUM_THREADS=1: everything in the calling thread (no pool task)."""
    m = get("prs3")
    n = 40_000
    g, gd, gdd = _api_inputs(m, n, 9)
    submitted = []
    real = batch_threads._executor

    def spy(workers):
        submitted.append(workers)
        return real(workers)

    monkeypatch.setattr(batch_threads, "_executor", spy)
    m.inverse_acceleration(g, gd, gdd, backend="c", errors="mask", threads=1)
    monkeypatch.setenv(batch_threads.ENV, "1")
    m.inverse_acceleration(g, gd, gdd, backend="c", errors="mask")
    m.conditioning(g, backend="c", errors="mask")
    assert submitted == []
    m.inverse_acceleration(g, gd, gdd, backend="c", errors="mask", threads=2)
    assert submitted == [1]  # one helper beside the calling thread


def test_chunk_bounds():
    for n in list(range(0, 70_000, 997)) + [10**6, 10**7 + 3]:
        for threads in (1, 2, 3, 8):
            for align in (1024, 8192):
                b = batch_threads.chunk_bounds(n, threads, align, 4096)
                assert b[0] == 0 and b[-1] == n and all(x % align == 0 for x in b[:-1])
                assert all(e - s >= min(4096, n) for s, e in zip(b[:-1], b[1:]))
                assert len(b) - 1 <= (1 if threads == 1 else 4 * threads)
    assert batch_threads.chunk_bounds(10**6, 1, 4096) == [0, 10**6]
    assert batch_threads.chunk_bounds(batch_threads.MIN_CHUNK * 2 - 1, 2, 1024) == [0, 2 * batch_threads.MIN_CHUNK - 1]
    assert len(batch_threads.chunk_bounds(10**6, 2, 4096)) > 2


def test_run_order_exceptions_and_nesting():
    results = batch_threads.run([lambda i=i: i * i for i in range(10)], 3)
    assert results == [i * i for i in range(10)]

    def fail(i):
        raise KeyError(i)

    done = []
    tasks = [lambda: done.append(0), lambda: fail(1), lambda: done.append(2), lambda: fail(3)]
    with pytest.raises(KeyError, match="1"):
        batch_threads.run(tasks, 2)
    assert sorted(done) == [0, 2]  # every task ran
    # a call from inside a pool task runs in its thread (no nested pool use, no deadlock)
    inner = batch_threads.run([lambda: batch_threads.requested(None, "f") for _ in range(4)], 2)
    assert inner == [1, 1, 1, 1]
    assert batch_threads.requested(None, "f") >= 1


def _child(conn):
    m = get("prs3")
    g = np.tile([0.3, 0.7, 0.645], (200_000, 1))
    conn.send(float(m.inverse_kinematics(g, backend="c", threads=2)[-1, 0]))


def test_pool_after_fork():
    """A forked child (multiprocessing's default on Linux) gets a new pool: no hang."""
    m = get("prs3")
    g = np.tile([0.3, 0.7, 0.645], (200_000, 1))
    expected = float(m.inverse_kinematics(g, backend="c", threads=2)[-1, 0])  # the parent's pool exists
    ctx = multiprocessing.get_context("fork")
    parent, child = ctx.Pipe()
    p = ctx.Process(target=_child, args=(child,))
    p.start()
    assert parent.poll(120), "the child hung"
    assert parent.recv() == expected
    p.join(30)
    assert p.exitcode == 0
