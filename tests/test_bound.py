"""Bound evaluators (Mechanism.bind) and the kernels' per-sample status (parakin._status).

The references are the ordinary API on backend 'numpy' (the generated NumPy
module, a separate code path from the compiled C and its status function) and
the ordinary API's own validity and accuracy decisions (parakin.validity,
parakin.accuracy) taken in NumPy on the same outputs.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from test_bad_input import G0, GD0, actuation_singular_pose, unreachable_theta

from parakin import SingularConfigurationError, UnreachablePoseError, prs3
from parakin import _evaluators as ev
from parakin.accuracy import _SCREEN, check_accuracy
from parakin.evaluator_table import resolve
from parakin.mechanism import get as get_mechanism
from parakin.validity import validity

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
    """Status 0 (the C screen) must imply that parakin.validity and parakin.accuracy accept the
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
    out, bad = ev.evaluate_status(r.entry.evaluator, flat_all, geo, n, mech.key, tol, _SCREEN, mech._length(geo),
                                  r.accuracy)
    status = np.empty(n, dtype=np.uint8)
    args, keep, outs = ev._c_args(mech.key, r.entry.evaluator, flat_all, geo, n)  # keep: the buffers stay alive
    ev._c_function(mech.key, r.entry.evaluator).status(n, *args, tol, _SCREEN, mech._length(geo), int(r.accuracy),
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
    # its evaluator, and the joint limits' margins (every evaluator that looks at the limbs checks them)
    assert f"compiling C kernels for prs3: limit_check (once; cached in {tmp_path})" in proc.stderr
    assert sorted(p.name.split("_")[1] for p in tmp_path.glob("prs3_*.so")) == ["inverse", "limit"]
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "compiling" not in proc.stderr  # cached
