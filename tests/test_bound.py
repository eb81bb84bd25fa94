"""Bound evaluators (Mechanism.bind) and the kernels' per-sample status (parakin.runtime.c_status).

The references are the ordinary API on backend 'numpy' (the generated NumPy
module, a separate code path from the compiled C and its status function) and
the ordinary API's own validity and accuracy decisions (parakin.core.validity,
parakin.core.accuracy) taken in NumPy on the same outputs.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from test_bad_input import G0, GD0, actuation_singular_pose, unreachable_theta

from parakin import SingularConfigurationError, UnreachablePoseError, prs3
from parakin.core.accuracy import check_accuracy
from parakin.core.evaluator_table import resolve
from parakin.core.validity import validity
from parakin.mechanism import get as get_mechanism
from parakin.runtime import c_build
from parakin.runtime import evaluators as ev
from parakin.runtime.tolerances import SCREEN as _SCREEN

# Same formulas compiled (C, -O3, FMA contraction) and interpreted (NumPy): measured
# differences ~1e-15 relative; 1e-12 leaves room for the sqrt/sin of other libms.
RTOL = 1e-12


def _poses(rng, n):
    g = np.tile(G0, (n, 1)) + rng.uniform(-0.3, 0.3, (n, 3)) * [1.0, 1.0, 0.1]
    return g, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 5


@pytest.mark.parametrize("method", ["inverse_acceleration", "inverse_dynamics", "jacobian", "motion"])
@pytest.mark.parametrize("batch", [(), (7,), (2, 3)])
def test_bound_equals_the_ordinary_api(method, batch):
    rng = np.random.default_rng(1)
    n = int(np.prod(batch))
    g, gd, gdd = (a.reshape(batch + (3,)) for a in _poses(rng, n))
    args = {"jacobian": (g,)}.get(method, (g, gd, gdd))
    bound = prs3.bind(method, batch)
    for _ in range(2):  # the buffers are reused: the second call must not see the first's values
        got = bound(*args)
        want = getattr(prs3, method)(*args, backend="numpy")
        for x, y in zip(got if isinstance(got, tuple) else (got,), want if isinstance(want, tuple) else (want,),
                        strict=True):
            assert x.shape == y.shape
            np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * np.abs(y).max())
        args = tuple(a * 0.9 for a in args)


def test_bound_dynamics_with_inertia_gravity_and_wrench():
    rng = np.random.default_rng(2)
    g, gd, gdd = (a[0] for a in _poses(rng, 1))
    pi = prs3.inertial_parameters() * 1.3
    wf, wm = np.array([1.0, -2.0, 30.0]), np.array([0.1, 0.2, -0.3])
    bound = prs3.bind("inverse_dynamics", inertia=pi, gravity=[0.0, 0.0, -1.62])
    got = bound(g, gd, gdd, wf, wm)
    want = prs3.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=[0.0, 0.0, -1.62], wrench=np.r_[wf, wm])
    for x, y in zip(got, want, strict=True):
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * np.abs(y).max())
    got = bound(g, gd, gdd)  # the wrench left out is zero again, not the previous call's
    want = prs3.inverse_dynamics(g, gd, gdd, inertia=pi, gravity=[0.0, 0.0, -1.62])
    np.testing.assert_allclose(got.force, want.force, rtol=RTOL)


def _same_error(call_a, call_b):
    with pytest.raises(Exception) as a:
        call_a()
    with pytest.raises(Exception) as b:
        call_b()
    assert type(a.value) is type(b.value) and str(a.value) == str(b.value)
    return a.value


@pytest.mark.parametrize("backend", ["c", "numpy"])
def test_bound_raises_what_the_ordinary_api_raises(backend):
    bound = prs3.bind("inverse_acceleration", backend=backend)
    cases = [unreachable_theta(), actuation_singular_pose(), np.array([0.3, np.nan, 0.6])]
    types = [UnreachablePoseError, SingularConfigurationError, ValueError]
    for g, exc in zip(cases, types, strict=True):
        err = _same_error(lambda g=g: bound(g, GD0, GD0),
                          lambda g=g: prs3.inverse_acceleration(g, GD0, GD0, backend=backend))
        assert isinstance(err, exc)
    # rates so large that the output is below the accuracy screen's threshold: the C status
    # sends the call to the estimate (which accepts it here); the result is the ordinary one
    huge = np.array([0.0, 0.0, 1e16])
    np.testing.assert_array_equal(bound(G0, huge, GD0), prs3.inverse_acceleration(G0, huge, GD0, backend=backend))
    np.testing.assert_allclose(bound(G0, GD0, GD0), prs3.inverse_acceleration(G0, GD0, GD0), rtol=RTOL)  # recovers


def test_bound_masks_as_the_ordinary_api():
    g = np.tile(G0, (6, 1))
    g[2] = unreachable_theta()
    g[4] = actuation_singular_pose()
    bound = prs3.bind("inverse_acceleration", 6, errors="mask")
    got = bound(g, GD0 + np.zeros((6, 3)), GD0 + np.zeros((6, 3)))
    want = prs3.inverse_acceleration(g, GD0, GD0, errors="mask")
    np.testing.assert_array_equal(got.valid, want.valid)
    np.testing.assert_array_equal(got.valid, [True, True, False, True, False, True])
    np.testing.assert_allclose(got.value, want.value, rtol=RTOL)  # NaN in the same places
    ok = bound(np.tile(G0, (6, 1)), np.zeros((6, 3)), np.zeros((6, 3)))
    assert ok.valid.all() and np.isfinite(ok.value).all()


def test_bound_refuses_bad_arguments():
    bound = prs3.bind("inverse_acceleration")
    with pytest.raises(ValueError, match=r"g must have shape \(3,\) \(the bound batch shape \(\)\), got shape \(2, 3\)"):
        bound(np.zeros((2, 3)), GD0, GD0)
    with pytest.raises(ValueError, match=r"takes the inputs g, g_dot, g_ddot \(3 required\), got 2"):
        bound(G0, GD0)
    with pytest.raises(ValueError, match="must hold real numbers"):
        bound(np.array([True, False, True]), GD0, GD0)
    with pytest.raises(ValueError, match="method must be one of"):
        prs3.bind("no_such_method")
    with pytest.raises(ValueError, match="errors must be"):
        prs3.bind("jacobian", errors="ignore")
    with pytest.raises(ValueError, match="takes no inertia"):
        prs3.bind("jacobian", inertia=np.ones(10))
    # lists and integers are converted like the ordinary API does
    np.testing.assert_allclose(bound(list(G0), [1, 0, 0], [0, 0, 0]),
                               prs3.inverse_acceleration(G0, [1, 0, 0], [0, 0, 0]), rtol=RTOL)


def test_out_argument():
    bound = prs3.bind("inverse_acceleration", 4)
    rng = np.random.default_rng(3)
    g, gd, gdd = _poses(rng, 4)
    out = np.empty((4, 3))
    res = bound(g, gd, gdd, out=out)
    assert res is out
    np.testing.assert_allclose(out, prs3.inverse_acceleration(g, gd, gdd), rtol=RTOL)
    with pytest.raises(ValueError, match="out arrays must be float64 of shape"):
        bound(g, gd, gdd, out=np.empty((3, 3)))


@pytest.mark.parametrize("method", ["inverse_acceleration", "forward_accelerator", "hessian", "inverse_kinematics",
                                    "inverse_dynamics"])
def test_status_zero_only_where_validity_and_accuracy_accept(method):
    """Status 0 (the C screen) must imply that parakin.core.validity and parakin.core.accuracy accept the
    sample (they run in NumPy on the same outputs); the samples they refuse must have a status."""
    mech = get_mechanism("prs3")
    r = resolve(method, mech.key)
    rng = np.random.default_rng(4)
    n = 400
    g = G0 + rng.uniform(-1.8, 1.8, (n, 3)) * [1.0, 1.0, 0.2]  # reaches singular and unreachable poses
    flat = {"g": np.ascontiguousarray(g)}
    for k, size in r.inputs:
        if k != "g":
            scale = 10.0 ** rng.uniform(-12, 17, (n, 1))  # tiny outputs and cancelling rates too
            flat[k] = np.ascontiguousarray(rng.normal(size=(n, size)) * scale)
    geo = mech.default_geometry.as_tuple()
    shared = {}
    if method == "inverse_dynamics":
        shared = {"inertia": mech.inertial_parameters(), "gravity": np.array([0.0, 0.0, -9.81])}
    flat_all = {**flat, **shared}
    tol = 1e-4
    out, bad = ev.evaluate_status(r.entry.evaluator, flat_all, geo, n, mech.key, tol, _SCREEN, mech.characteristic_length(geo),
                                  r.accuracy)
    status = np.empty(n, dtype=np.uint8)
    args, keep, outs = c_build.c_args(mech.key, r.entry.evaluator, flat_all, geo, n)  # keep: the buffers stay alive
    c_build.c_function(mech.key, r.entry.evaluator).status(n, *args, tol, _SCREEN, mech.characteristic_length(geo), int(r.accuracy),
                                                       status.ctypes.data)
    assert bad == np.count_nonzero(status)
    with np.errstate(all="ignore"):
        valid = validity(mech, method, out, flat, (n,), geo, tol, r.guards, "mask")
        if r.accuracy:
            valid = check_accuracy(mech, method, r.entry.evaluator, out, flat, (n,), geo, "c", valid, "mask", fixed=shared)
    assert valid[status == 0].all()  # never a false "valid"
    assert 0 < np.count_nonzero(status) < n and 0 < np.count_nonzero(~valid)  # both kinds occurred


def test_first_c_call_compiles_only_its_evaluator_and_the_limits_and_says_so(tmp_path):
    code = ("from parakin import prs3; import numpy as np; "
            "print(prs3.inverse_acceleration([0.3, 0.7, 0.645], [1, 0.2, 0.05], [1, 0.2, 0.05], backend='c'))")
    env = {**os.environ, "PARAKIN_CACHE_DIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert f"compiling C kernels for prs3: inverse_acceleration (once; cached in {tmp_path})" in proc.stderr
    # its evaluator only: the joint limits' margins (every evaluator that looks at the limbs checks
    # them) are compiled into the same library, whose status decides them (parakin.runtime.c_status)
    assert proc.stderr.count("compiling C kernels") == 1, proc.stderr
    libs = list(tmp_path.glob("prs3_*.so"))
    assert [p.name.split("_")[1] for p in libs] == ["inverse"]
    assert b"parakin_prs3_limit_check" in libs[0].read_bytes()
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "compiling" not in proc.stderr  # cached


def test_bound_dynamics_zeroes_a_wrench_part_written_by_an_earlier_call():
    rng = np.random.default_rng(8)
    g, gd, gdd = (a[0] for a in _poses(rng, 1))
    bound = prs3.bind("inverse_dynamics")
    wf = np.array([5.0, -3.0, 40.0])
    got = bound(g, gd, gdd, wf).force.copy()  # wrench_moment left out
    np.testing.assert_allclose(got, prs3.inverse_dynamics(g, gd, gdd, wrench=np.r_[wf, 0, 0, 0]).force, rtol=RTOL)
    got = bound(g, gd, gdd).force  # neither: the force part of the last call must be zero again
    np.testing.assert_allclose(got, prs3.inverse_dynamics(g, gd, gdd).force, rtol=RTOL)


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_bound_forward_kinematics_equals_the_ordinary_api(name):
    m = get_mechanism(name)
    home = dict(m.spec.pose.home)
    g_home = np.array([home.get(c, 0.0) for c in m.coordinates])
    rng = np.random.default_rng(9)
    g = g_home + rng.uniform(-0.15, 0.15, (5, 3))
    q = m.inverse_kinematics(g)
    single = m.bind("forward_kinematics")
    geo = m.default_geometry.as_tuple()
    for k in range(len(q)):
        # the ordinary method on the NumPy reference path: same Newton steps, other linear algebra
        # (LAPACK): both stop at max |q(g) - q| <= 1e-12, so they agree to ~cond(J_q) 1e-12 (as in
        # tests/test_forward_c.py; cond is large where theta ~ 0 leaves psi barely determined)
        want = m.forward_kinematics(q[k])
        J_q = ev.evaluate("actuator_jacobian", {"g": want[None]}, geo, 1, "numpy", m.key)["J_q"][0]
        atol = 10 * max(np.linalg.cond(J_q), 1.0) * 1e-12
        np.testing.assert_allclose(single(q[k]), want, rtol=0, atol=atol)
        np.testing.assert_allclose(single(q[k], g[k] + 1e-3), want, rtol=0, atol=atol)  # a warm start
        # independent of both: the pose reproduces q
        np.testing.assert_allclose(m.inverse_kinematics(single(q[k])), q[k], rtol=0, atol=1e-12)
    batch = m.bind("forward_kinematics", (5,))
    np.testing.assert_allclose(batch(q), m.forward_kinematics(q, backend="c"), rtol=0, atol=0)


def test_bound_forward_kinematics_fails_and_masks_as_the_ordinary_api():
    m = get_mechanism("prs3")
    q = m.inverse_kinematics(np.tile(G0, (4, 1)))
    q[2, 0] += 3.0  # unreachable
    bound = m.bind("forward_kinematics", 4)
    _same_error(lambda: bound(q), lambda: m.forward_kinematics(q, backend="c"))
    masked = m.bind("forward_kinematics", 4, errors="mask")
    got, want = masked(q), m.forward_kinematics(q, errors="mask", backend="c")
    np.testing.assert_array_equal(got.valid, [True, True, False, True])
    np.testing.assert_array_equal(got.valid, want.valid)
    np.testing.assert_array_equal(got.value, want.value)  # NaN in the same place
    ok = masked(m.inverse_kinematics(np.tile(G0, (4, 1))))
    assert ok.valid.all() and np.isfinite(ok.value).all()
    single = m.bind("forward_kinematics")
    _same_error(lambda: single(np.array([0.3, np.nan, 0.6])), lambda: m.forward_kinematics([0.3, np.nan, 0.6]))
    with pytest.raises(ValueError, match=r"q must have shape \(3,\) \(the bound batch shape \(\)\), got shape \(2, 3\)"):
        single(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"forward_kinematics: q must have shape \(\.\.\., 3\), got shape \(2,\)"):
        single(np.zeros(2))
    with pytest.raises(ValueError, match="tol must be positive"):
        m.bind("forward_kinematics", tol=0.0)


def test_small_batches_return_fresh_arrays_and_broadcast():
    """The ordinary API's small-batch path (parakin.runtime.c_call_slots) copies its outputs out of the
    reused buffers and broadcasts like the general path."""
    rng = np.random.default_rng(10)
    g, gd, gdd = _poses(rng, 5)
    first = prs3.inverse_acceleration(g[0], gd[0], gdd[0], backend="c")
    keep = first.copy()
    second = prs3.inverse_acceleration(g[1], gd[1], gdd[1], backend="c")
    np.testing.assert_array_equal(first, keep)  # not overwritten by the second call
    assert not np.shares_memory(first, second)
    got = prs3.inverse_acceleration(g[0], gd, gdd[:1], backend="c")  # (3,), (5, 3), (1, 3)
    want = prs3.inverse_acceleration(np.tile(g[0], (5, 1)), gd, np.tile(gdd[0], (5, 1)), backend="numpy")
    assert got.shape == (5, 3)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * np.abs(want).max())


def test_small_batches_are_thread_safe():
    """Each thread has its own buffers: concurrent calls get their own results."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(11)
    g, gd, gdd = _poses(rng, 64)
    want = prs3.inverse_acceleration(g, gd, gdd, backend="numpy", limits=False)  # (random poses: past the S cones)

    def work(k):
        return [prs3.inverse_acceleration(g[k], gd[k], gdd[k], backend="c", limits=False) for _ in range(200)]

    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(work, range(64)))
    for k, res in enumerate(results):
        for r in res:
            np.testing.assert_allclose(r, want[k], rtol=RTOL, atol=RTOL * np.abs(want[k]).max())


def test_inertia_cache_follows_the_values():
    """The remembered inertial parameters (parakin.dynamics.evaluator_inputs) change with the geometry and
    with the contents of a given pi array, even when the same array is modified in place."""
    rng = np.random.default_rng(12)
    g, gd, gdd = (a[0] for a in _poses(rng, 1))
    base = prs3.inverse_dynamics(g, gd, gdd, backend="c").force
    other = get_mechanism("prs3").geometry(a=0.26)
    np.testing.assert_allclose(prs3.inverse_dynamics(g, gd, gdd, geometry=other, backend="c").force,
                               prs3.inverse_dynamics(g, gd, gdd, geometry=other, backend="numpy").force, rtol=RTOL)
    pi = prs3.inertial_parameters()
    np.testing.assert_allclose(prs3.inverse_dynamics(g, gd, gdd, inertia=pi, backend="c").force, base, rtol=RTOL)
    pi *= 2.0  # in place: the same object, other values (gravity and inertia forces double)
    np.testing.assert_allclose(prs3.inverse_dynamics(g, gd, gdd, inertia=pi, backend="c").force, 2 * base,
                               rtol=1e-12)
    assert pi.flags.writeable  # the caller's array is never frozen


def test_packed_status_function_equals_the_unpacked_one():
    """parakin.runtime.c_call_slots calls the packed form of the status function (one struct argument);
    it must give the outputs and status bytes of the plain function it wraps."""
    from parakin.runtime.c_call_slots import CallSlot

    mech = get_mechanism("prs3")
    r = resolve("inverse_acceleration", mech.key)
    rng = np.random.default_rng(13)
    n = 300
    g = G0 + rng.uniform(-1.8, 1.8, (n, 3)) * [1.0, 1.0, 0.2]  # unreachable and singular samples too
    gd, gdd = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-12, 17, (n, 1))
    gd[7, 1] = np.nan
    flat = {"g": np.ascontiguousarray(g), "g_dot": gd, "g_ddot": gdd}
    geo = mech.default_geometry.as_tuple()
    status = np.empty(n, dtype=np.uint8)
    args, keep, outs = c_build.c_args(mech.key, r.entry.evaluator, flat, geo, n)
    bad = c_build.c_function(mech.key, r.entry.evaluator).status(n, *args, 1e-4, _SCREEN, mech.characteristic_length(geo), 1,
                                                             status.ctypes.data)
    slot = CallSlot(mech.key, r.entry.evaluator, (n,))
    slot.set_geometry(geo)
    slot.set_parameters(1e-4, _SCREEN, mech.characteristic_length(geo), True)
    assert slot.run(flat, {}) == bad > 0
    np.testing.assert_array_equal(slot.status, status)
    assert slot.status[7] & 32  # the non-finite input
    for o, arr in outs.items():
        np.testing.assert_array_equal(slot.outputs[o], arr)


@pytest.mark.parametrize("n", [1, 3, 2000])
def test_backend_c_refuses_bad_values_with_the_ordinary_messages(n):
    """On backend 'c' the finiteness of small batches is screened by the kernel status and
    checked exactly only when a status is not 0: the messages (and which defect is reported
    first) are those of the checks up front, as on backend 'numpy'."""
    g = np.tile(G0, (n, 1))
    gd = np.tile(GD0, (n, 1))
    bad = gd.copy()
    bad[-1, 2] = np.inf
    for args in ((g, bad, gd), (g[0] * np.nan, gd, gd), (g[0] * np.nan, np.zeros((n, 2)), gd)):
        err = _same_error(lambda a=args: prs3.inverse_acceleration(*a, backend="c"),
                          lambda a=args: prs3.inverse_acceleration(*a, backend="numpy"))
        assert isinstance(err, ValueError)
        _same_error(lambda a=args: prs3.inverse_acceleration(*a, backend="c", errors="mask"),
                    lambda a=args: prs3.inverse_acceleration(*a, backend="numpy", errors="mask"))
