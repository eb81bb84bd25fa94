"""Small calls on every path (issue 29, item 5): one sample on backend 'numpy' is evaluated
without its batch axis (NumPy scalars, not one-element arrays), and the backends other than 'c'
skip the validity and accuracy passes where the C status's screen passes; forward kinematics
and forward motion at N = 1 take the slot path with the default initial guess.

The oracles: the batched evaluation (every evaluator of every built-in, to the bit: the same
IEEE operations on scalars and arrays), the C kernels' status bytes (an independent
implementation of the screen, in generated C), and the full validity and accuracy passes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parakin.core.validity import screen_accepts
from parakin.mechanism import get
from parakin.runtime import evaluators as ev
from parakin.runtime.artifacts import signature
from parakin.runtime.tolerances import SCREEN

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")


def _inputs(m, name: str, n: int, rng, widen: float = 0.0) -> dict:
    """Random inputs of evaluator ``name``: poses in the declared workspace box (``widen``: that
    much beyond it on each side, unreachable poses among them), normal rates, the shared inputs."""
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    span = hi - lo
    out = {}
    for port, shape in signature(name, m.key)["inputs"]:
        size = math.prod(shape)
        if port == "g":
            out[port] = rng.uniform(lo - widen * span, hi + widen * span, (n, size))
        elif port == "geometry":
            continue
        elif port == "limits":
            out[port] = np.ascontiguousarray(m.default_limit_vector) if m.has_joint_limits else np.zeros(size)
        elif port in ev.SHARED:
            out[port] = rng.uniform(0.5, 2.0, size)  # (inertia, gravity: any values, the same for both calls)
        else:
            out[port] = rng.normal(size=(n, size))
    return out


@pytest.mark.parametrize("name", BUILTINS)
def test_one_sample_without_its_batch_axis_gives_the_batched_bits(name):
    m = get(name)
    geo = m.default_geometry.as_tuple()
    rng = np.random.default_rng(7)
    for evaluator in ev.manifest(m.key)["signatures"]:
        inputs = _inputs(m, evaluator, 3, rng, widen=0.3)
        batched = ev.evaluate(evaluator, inputs, geo, 3, "numpy", m.key)
        for k in range(3):
            one = {p: (x if p in ev.SHARED else x[k:k + 1]) for p, x in inputs.items()}
            single = ev.evaluate(evaluator, one, geo, 1, "numpy", m.key)
            for port, value in batched.items():
                assert single[port].shape == (1,) + value.shape[1:], (evaluator, port)
                np.testing.assert_array_equal(single[port][0], value[k], err_msg=f"{name} {evaluator} {port}")


def test_the_numpy_screen_is_the_c_status():
    """Sample by sample, the screen passes exactly where the C status (bits other than the
    joint limit) is 0: regular poses, unreachable ones, near-singular ones, and rates so small
    that the outputs are below the noise threshold (the accuracy bit)."""
    m = get("prs3")
    geo = m.default_geometry.as_tuple()
    L = m.characteristic_length(geo)
    rng = np.random.default_rng(3)
    seen = {True: 0, False: 0}
    for evaluator in ("inverse_acceleration", "inverse_velocity", "forward_velocity", "jacobian", "motion",
                      "inverse_dynamics", "forward_accelerator"):
        inputs = _inputs(m, evaluator, 60, rng)
        # tilts up to 2.4 rad: regular, near the rods' singularity (transmission below the
        # screen), beyond it (a rod cannot reach; the Sprint Z3 reaches ~1.9 rad)
        inputs["g"][:, 1] = rng.uniform(0.0, 2.4, 60)
        for p in ("g_dot", "q_a_dot", "g_ddot", "q_a_ddot"):
            if p in inputs:
                inputs[p][:10] *= 1e-13  # outputs in the cancellation noise
        geo_tol, accuracy = 1e-4, evaluator not in ("jacobian",)
        for k in range(60):
            one = {p: (x if p in ev.SHARED else np.ascontiguousarray(x[k:k + 1])) for p, x in inputs.items()}
            out = ev.evaluate(evaluator, one, geo, 1, "numpy", m.key)
            _, _, status = ev.evaluate_status(evaluator, one, geo, 1, m.key, geo_tol, SCREEN, L, accuracy,
                                              with_status=True)
            expected = int(status[0]) & ~64 == 0
            assert screen_accepts(evaluator, out, one, geo_tol, L, accuracy) == expected, (evaluator, k, status)
            seen[expected] += 1
    assert seen[True] > 100 and seen[False] > 60, seen  # (both outcomes, many times)


def test_numpy_results_where_the_screen_passes_or_not_are_the_full_checks():
    """Off backend 'c' the screen only skips passes that would accept: masks and errors are those
    of the validity and accuracy passes (compared with backend 'c', which decides them the same way)."""
    m = get("prs3")
    rng = np.random.default_rng(5)
    g = np.vstack([[0.3, 0.5, 0.64], rng.uniform([-3, -1.2, 0.3], [3, 1.2, 0.9], (40, 3))])
    gd, gdd = rng.normal(size=g.shape), rng.normal(size=g.shape)
    gd[-5:] = 0.0  # q_a_ddot = J_a A only: tiny rates, outputs near the noise threshold
    for k in range(len(g)):
        ref = m.inverse_acceleration(g[k], gd[k], gdd[k], backend="c", errors="mask")
        got = m.inverse_acceleration(g[k], gd[k], gdd[k], backend="numpy", errors="mask")
        assert bool(got.valid) == bool(ref.valid), k
        if ref.valid:  # (the backends' documented agreement; these poses are in or near the box)
            np.testing.assert_allclose(got.value, ref.value, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="unreachable"):
        m.inverse_acceleration([0.3, 2.4, 0.645], gd[0], gdd[0], backend="numpy")


@pytest.mark.parametrize("name", ["prs3", "tricept"])
def test_forward_calls_at_one_pose_with_the_default_guess_are_the_batched_ones(name):
    """The default initial guess (the home pose) broadcast without a copy, and the slot's result
    returned as it is: the same poses as an explicit g0 of the home pose, in a batch or alone."""
    m = get(name)
    home = np.array(m.home_pose)
    g = home + np.array([0.1, 0.05, 0.02])
    q = m.inverse_kinematics(g, backend="c")
    qd = m.inverse_velocity(g, [0.1, -0.2, 0.05], backend="c")
    qdd = m.inverse_acceleration(g, [0.1, -0.2, 0.05], [1.0, 0.5, -0.3], backend="c")
    for backend in ("c", "numpy"):
        one = m.forward_kinematics(q, backend=backend)
        assert one.shape == (3,) and one.flags.writeable
        np.testing.assert_array_equal(one, m.forward_kinematics(q[None], g0=home, backend=backend)[0])
        np.testing.assert_allclose(one, g, atol=1e-9)  # (Newton to tol 1e-12 in q; cond(J_q) ~ 10)
        motion = m.forward_motion(q, qd, qdd, backend=backend)
        batched = m.forward_motion(np.stack([q, q]), np.stack([qd, qd]), np.stack([qdd, qdd]), g0=home, backend=backend)
        for x, y in zip(motion, batched, strict=True):
            np.testing.assert_array_equal(x, y[0])
    mask = m.forward_kinematics(q, backend="c", errors="mask")
    assert bool(mask.valid) and mask.value.shape == (3,)


# --- issue 29 item 5, part 2: Python floats at one sample on 'numpy'; forward calls in one packed call


def test_every_builtin_evaluator_has_a_float_program():
    """The generated programs use only what the float namespace provides (else one sample would
    quietly fall back to NumPy scalars, five times slower)."""
    for name in BUILTINS:
        mod = ev.numpy_module(get(name).key)
        for evaluator in ev.manifest(get(name).key)["signatures"]:
            assert ev.program(getattr(mod, evaluator)) is not None, (name, evaluator)


@pytest.mark.parametrize("name", ["prs3", "delta"])
def test_float_programs_give_the_numpy_scalar_bits_at_edges(name):
    """The oracle: the generated function itself on NumPy scalars (no batch axis), every output to
    the bit (NaN where NaN, the sign of zeros), on poses where divisions meet zeros and square roots negative
    numbers (the float program raises there and NumPy's path decides), signed zeros, non-finite
    rates, and rates of 1e300 whose products overflow to inf in both."""
    m = get(name)
    geo = m.default_geometry.as_tuple()
    mod = ev.numpy_module(m.key)
    rng = np.random.default_rng(13)
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    span = hi - lo
    rows = [np.zeros(len(lo)), -np.zeros(len(lo)), np.array(m.home_pose), lo - 5 * span, hi + 5 * span,
            *rng.uniform(lo - 0.5 * span, hi + 0.5 * span, (10, len(lo)))]  # (far out: no limb reaches)
    rates = [np.zeros(len(lo)), -np.zeros(len(lo)), np.full(len(lo), 1e300), np.array([np.nan, 1.0, 2.0][:len(lo)]),
             np.array([np.inf, -1.0, 0.5][:len(lo)]), rng.normal(size=len(lo))]
    seen = {"float": 0, "numpy": 0}
    for evaluator, sig in ev.manifest(m.key)["signatures"].items():
        fn = getattr(mod, evaluator)
        for k, g in enumerate(rows):
            x = rates[k % len(rates)]
            inputs = {}
            for port, shape in sig["inputs"]:
                size = math.prod(shape)
                if port == "geometry":
                    continue
                inputs[port] = (np.ascontiguousarray(m.default_limit_vector) if port == "limits" else
                                rng.uniform(0.5, 2.0, size) if port in ev.SHARED else
                                g[None] if port == "g" else np.resize(x, (1, size)))
            with np.errstate(all="ignore"):
                ref = fn(*(geo if p == "geometry" else inputs[p] if p in ev.SHARED else inputs[p][0]
                           for p, _ in sig["inputs"]))
            got = ev.evaluate(evaluator, inputs, geo, 1, "numpy", m.key)
            for (port, _), want in zip(sig["outputs"], ref, strict=True):
                np.testing.assert_array_equal(got[port][0], want, err_msg=f"{name} {evaluator} {port} row {k}")
                # (zeros keep their sign; a NaN's sign bit is not specified by IEEE 754 for an operation
                # like inf - inf, and no API result shows it: a non-finite output is invalid, masked by
                # a NaN of the API's own or refused)
                num = ~np.isnan(want)
                assert np.array_equal(np.signbit(got[port][0])[num], np.signbit(want)[num]), (evaluator, port, k)
            try:
                ev.program(fn)(*ev._floats(inputs, geo, ev._plan(m.key, evaluator)[2]))
                seen["float"] += 1
            except (ArithmeticError, ValueError):
                seen["numpy"] += 1
    # (both paths taken on the 3-PRS; the Delta's programs meet no 1/0 or sqrt(-x) here: a limb out
    # of reach is an arccos beyond [-1, 1], NaN on both paths)
    assert seen["float"] > 50 and (name == "delta" or seen["numpy"] > 5), seen


def test_float_minimum_and_maximum_follow_numpy():
    """NaN propagates from either side, of two equal zeros the second is returned (np.minimum's
    rule on one element), otherwise the smaller/larger."""
    values = [0.0, -0.0, 1.0, -2.5, np.inf, -np.inf, np.nan]
    for a in values:
        for b in values:
            for mine, ref in ((ev._minimum, np.minimum), (ev._maximum, np.maximum)):
                want = ref(np.array([a]), np.array([b]))[0]
                got = mine(a, b)
                assert (np.isnan(want) and np.isnan(got)) or (got == want and np.signbit(got) == np.signbit(want)), (
                    mine.__name__, a, b, got, want)


def test_remembered_sine_keeps_the_sign_of_zero():
    assert math.copysign(1.0, ev._Floats.sin(-0.0)) == -1.0 and math.copysign(1.0, ev._Floats.sin(0.0)) == 1.0
    assert math.copysign(1.0, ev._Floats.sin(-0.0)) == -1.0  # (a second call: zeros are never remembered)
    assert ev._Floats.sin(0.3) == float(np.sin(np.float64(0.3))) == ev._Floats.sin(0.3)
    assert np.isnan(ev._Floats.arccos(2.0))  # (outside its domain: NaN, under the evaluators' errstate)


@pytest.mark.parametrize("name", ["prs3", "rps3", "delta"])
def test_small_forward_calls_are_the_general_paths_values(name):
    """The small path (float64 arrays, default options) against the general path forced by an
    explicit g0 of the home pose (the same kernel on the same inputs): the same bits, for one pose,
    a batch of one and a batch of five, raised and masked, with and without the limits."""
    m = get(name)
    home = np.array(m.home_pose)
    rng = np.random.default_rng(17)
    g = home + rng.uniform(-0.05, 0.05, (5, len(home)))
    q = m.inverse_kinematics(g, backend="c")
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    for sl in (2, slice(2, 3), slice(None)):
        for kw in ({}, {"limits": False}, {"errors": "mask"}):
            a = m.forward_kinematics(q[sl], backend="c", **kw)
            b = m.forward_kinematics(q[sl], g0=np.broadcast_to(home, q[sl].shape).copy(), backend="c", **kw)
            if "errors" in kw:
                assert a.valid.all() and a.valid.shape == b.valid.shape
                a, b = a.value, b.value
            assert a.shape == b.shape and a.flags.writeable
            np.testing.assert_array_equal(a, b)
            kept = a.copy()
            m.forward_kinematics(q[sl][::-1].copy(), backend="c", **kw)  # (a fresh result: not the slot's buffer)
            np.testing.assert_array_equal(a, kept)
            fa = m.forward_motion(q[sl], qd[sl], qdd[sl], **kw)
            fb = m.forward_motion(q[sl], qd[sl], qdd[sl], g0=np.broadcast_to(home, q[sl].shape).copy(), **kw)
            if "errors" in kw:
                fa, fb = fa.value, fb.value
            for x, y in zip(fa, fb, strict=True):
                assert x.shape == y.shape
                np.testing.assert_array_equal(x, y)


def test_small_forward_calls_keep_the_general_messages():
    """Where the kernel's status is set the general path decides: a NaN is reported as the
    argument's own error (not as a non-convergence), an unreachable q as before, a mask as before."""
    m = get("prs3")
    q = m.inverse_kinematics(np.array([0.1, 0.05, 0.665]), backend="c")
    bad = q.copy()
    bad[1] = np.nan
    for call in (lambda x: m.forward_kinematics(x, backend="c"), lambda x: m.forward_motion(x, q, q, backend="c")):
        with pytest.raises(ValueError) as small:
            call(bad)
        with pytest.raises(ValueError) as general:
            call(bad.tolist())  # (a list: never the small path)
        assert str(small.value) == str(general.value) and "finite" in str(small.value)
    for far in (q + [3.0, 0.0, 0.0], q + 5.0):  # (no pose; a pose beyond the strokes)
        with pytest.raises(ValueError) as small:
            m.forward_kinematics(far, backend="c")
        with pytest.raises(ValueError) as general:
            m.forward_kinematics(far.tolist(), backend="c")
        assert type(small.value) is type(general.value) and str(small.value) == str(general.value)
        res = m.forward_motion(np.stack([q, far]), np.zeros((2, 3)), np.zeros((2, 3)), backend="c", errors="mask")
        assert res.valid.tolist() == [True, False] and np.isnan(res.value.g[1]).all()
