"""The joint-limit bit decided inside each kernel's own status call (issue 15: one C call per call).

Every evaluator that checks the limits (a method with ``limits`` in
:data:`parakin.core.evaluator_table.EVALUATORS`) runs the mechanism's
``limit_check`` kernel inside its status function (:mod:`parakin.runtime.c_status`,
:mod:`parakin.runtime.c_blocked_status`) and sets bit 64 there.  What must hold, and is
checked here against *separate* evaluations that do not go through the fused
code:

* the status bytes and the count equal those of the method's status without
  limits OR-ed with bit 64 of a separate ``limit_check`` status call over the
  whole batch, bit for bit, for the whole-batch function, the packed one
  (call slots) and the chunked one (several chunk cuts and thread counts);
* that bit 64 is where the NumPy ``limit_check`` margin is < 0 or NaN (another
  backend, so the C limit kernel itself is checked too);
* the batches hold samples beyond each single limit (the limits narrowed one at
  a time to the central part of the values the poses give), unreachable poses
  (NaN margins) and a non-finite input;
* the bound evaluator and the ordinary API at N = 1 with a pose beyond a limit
  raise the ordinary message, mask that sample, and are exact elsewhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from parakin.core import joint_limits as jl
from parakin.core.evaluator_table import EVALUATORS
from parakin.errors import JointLimitError
from parakin.mechanism import get
from parakin.runtime import c_blocked_status as _blocked_status
from parakin.runtime import c_call_slots as call_slots
from parakin.runtime import c_chunked as _chunked_c
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads
from parakin.runtime.tolerances import SCREEN as _SCREEN

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")
LIMIT = 64


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of one block or more (not MIN_CHUNK), so that moderate batches are cut several times."""
    monkeypatch.setattr(batch_threads, "MIN_CHUNK", 64)


def _checked(m):
    """The generated evaluators of the methods that check the limits."""
    sigs = ev.manifest(m.key)["signatures"]
    return sorted({e.evaluator for e in EVALUATORS.values() if e.limits and e.evaluator in sigs})


def _poses(m, n, seed):
    """Poses in the description's workspace box, a few unreachable ones (NaN margins) and one NaN."""
    rng = np.random.default_rng(seed)
    lo = np.array([a for _, a, _ in m.spec.workspace])
    hi = np.array([b for _, _, b in m.spec.workspace])
    g = rng.uniform(lo, hi, (n, len(lo)))
    g[7:10] = lo - 2.0 * (hi - lo)  # out of reach for every built-in
    g[n - 2] = hi + 3.0 * (hi - lo)
    g[n // 2, 0] = np.nan
    return g


def _inputs(m, name, g, seed):
    rng = np.random.default_rng(seed)
    out = {}
    for p, shape in ev.signature(name, m.key)["inputs"]:
        if p == "geometry":
            continue
        if p == "inertia":
            out[p] = m.inertial_parameters()
        elif p == "gravity":
            out[p] = np.array([0.0, 0.0, -9.81])
        elif p == "compliance":  # (shared by the batch, like the inertia: the description's values)
            from parakin.stiffness.generated import compliance_vector

            out[p] = compliance_vector(m.spec, m.compliance_values())
        elif p == "g":
            out[p] = g
        else:
            out[p] = rng.normal(size=(len(g), math.prod(shape)))
    return {k: np.ascontiguousarray(v, dtype=float) for k, v in out.items()}


def _narrowed(m, g):
    """Limit vectors, one per declared limit, each with that limit narrowed to the central 80 % of
    the values the reachable poses give (so ~20 % of them cross it), the others as declared."""
    default = jl.default_limits(m.spec)
    with np.errstate(invalid="ignore"):
        values = jl.margins(m, "test", g, (len(g),), m.default_geometry.as_tuple(), None, "numpy", "mask").value
    out = []
    for k, (_, _, kind) in enumerate(jl.limit_names(m.spec)):
        lo, hi = np.nanquantile(values[:, k], [0.1, 0.9])
        lim = default.copy()
        lim[k] = (default[k, 0], hi) if kind == "cone" else (lo, hi)
        assert lim[k, 0] < lim[k, 1]
        out.append(np.ascontiguousarray(lim.reshape(-1)))
    return out


def _reference(m, name, inputs, geo, n, lim, tol, length):
    """The status without limits | bit 64 of a separate limit_check status over the whole batch."""
    with np.errstate(all="ignore"):
        _, _, plain = ev.evaluate_status(name, inputs, geo, n, m.key, tol, _SCREEN, length, True, with_status=True)
        _, _, sep = ev.evaluate_status("limit_check", {"g": inputs["g"], "limits": lim}, geo, n, m.key, 0.0, 0.0,
                                       1.0, False, with_status=True)
        margin = ev.evaluate("limit_check", {"g": inputs["g"], "limits": lim}, geo, n, "numpy", m.key)
    mm = margin["min_limit_margin"][:, 0]
    beyond = ~(mm >= 0)  # < 0 or NaN, by NumPy
    # libm and NumPy round the margins differently (they agree to ~4e-16 here): a sign may differ
    # only within 1e-12 of the limit; the C status calls must agree to the bit (below)
    clear = ~(np.abs(mm) < 1e-12)
    np.testing.assert_array_equal(((sep & LIMIT) != 0)[clear], beyond[clear])
    assert np.count_nonzero(~clear) < n // 100
    return plain | (sep & LIMIT)


@pytest.mark.parametrize("mech", BUILTINS)
def test_fused_status_equals_the_separate_limit_check_whole_and_packed(mech):
    m = get(mech)
    geo = m.default_geometry.as_tuple()
    L, tol, n = m.characteristic_length(geo), 1e-4, 1503
    g = _poses(m, n, seed=1)
    for lim in _narrowed(m, g):
        for name in _checked(m):
            assert ev.has_limit_bit(m.key, name), name
            inputs = _inputs(m, name, g, seed=2)
            ref = _reference(m, name, inputs, geo, n, lim, tol, L)
            assert 0 < np.count_nonzero(ref & LIMIT) < n  # samples beyond this limit, and inside it
            with np.errstate(all="ignore"):
                _, bad, st = ev.evaluate_status(name, inputs, geo, n, m.key, tol, _SCREEN, L, True, limits=lim,
                                                with_status=True)
            assert bad == np.count_nonzero(ref), name
            np.testing.assert_array_equal(st, ref, err_msg=name)
            # the packed function of the call slots (the bound evaluators, the API's small batches)
            slot = call_slots.CallSlot(m.key, name, (n,))
            slot.set_geometry(geo)
            slot.set_parameters(tol, _SCREEN, L, True)
            slot.set_limits(lim)
            with np.errstate(all="ignore"):
                bad = slot.run({k: v for k, v in inputs.items() if k in slot.inputs},
                               {k: v for k, v in inputs.items() if k in slot.shared})
            assert bad == np.count_nonzero(ref), name
            np.testing.assert_array_equal(slot.status, ref, err_msg=name)
            slot.set_limits(None)  # no limits: the plain status again
            with np.errstate(all="ignore"):
                bad = slot.run({k: v for k, v in inputs.items() if k in slot.inputs}, {})
            _, plain_bad, plain = ev.evaluate_status(name, inputs, geo, n, m.key, tol, _SCREEN, L, True,
                                                     with_status=True)
            assert bad == plain_bad and np.array_equal(slot.status, plain)


@pytest.mark.parametrize("mech", BUILTINS)
def test_fused_status_in_chunks_and_threads_equals_the_separate_limit_check(mech, small_chunks):
    m = get(mech)
    geo = m.default_geometry.as_tuple()
    L, tol = m.characteristic_length(geo), 1e-4
    names = _checked(m)
    g0 = _poses(m, 40_000, seed=3)
    lims = _narrowed(m, g0)
    all_narrowed = np.ascontiguousarray(np.array([v.reshape(-1, 2)[k] for k, v in enumerate(lims)]).reshape(-1))
    for name in names:
        block = _blocked_status.block_size(ev.signature(name, m.key))
        for n, lim in ((int(2.4 * block) + 3, all_narrowed), (int(3.7 * block) + 1, lims[len(lims) // 2])):
            g = np.ascontiguousarray(g0[:n])
            g[n - 2] = g0[-2]  # an unreachable one near the end (the last block's epilogue)
            g[n // 3] = np.nan
            inputs = _inputs(m, name, g, seed=n)
            ref = _reference(m, name, inputs, geo, n, lim, tol, L)
            assert np.count_nonzero(ref & LIMIT) > 0
            for threads in (1, 2, 3):
                with np.errstate(all="ignore"):
                    _, bad, st = _chunked_c.evaluate(name, inputs, geo, n, m.key, threads, tol, _SCREEN, L, True,
                                                     lim)
                assert bad == np.count_nonzero(ref), (name, n, threads)
                np.testing.assert_array_equal(st, ref, err_msg=f"{name} n={n} threads={threads}")


def _beyond(m, method):
    """A pose inside every limit and one beyond the first limit, found from the description's own
    limit kernel on NumPy (not the C status under test), with rates for ``method``."""
    rng = np.random.default_rng(5)
    lo = np.array([a for _, a, _ in m.spec.workspace])
    hi = np.array([b for _, _, b in m.spec.workspace])
    g = rng.uniform(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), (20000, len(lo)))  # the box and around it
    geo = m.default_geometry.as_tuple()
    lim = np.ascontiguousarray(jl.default_limits(m.spec).reshape(-1))
    with np.errstate(invalid="ignore"):
        marg = ev.evaluate("limit_check", {"g": g, "limits": lim}, geo, len(g), "numpy", m.key)["min_limit_margin"][:, 0]
        ok = m.inverse_kinematics(g, limits=False, errors="mask").valid
    inside = g[ok & (marg > 1e-3)][0]
    outside = g[ok & (marg < -1e-3)][0]
    k = len(m.coordinates)
    rates = [rng.normal(size=k) * 0.1 for _ in range(2)]
    return inside, outside, rates


@pytest.mark.parametrize("mech", BUILTINS)
@pytest.mark.parametrize("method", ["inverse_acceleration", "jacobian"])
def test_bound_and_api_at_one_pose_beyond_a_limit_raise_and_mask_as_the_general_check(mech, method):
    """The message and the mask come from the exact check (joint_limits.enforce), as on NumPy."""
    m = get(mech)
    inside, outside, rates = _beyond(m, method)
    nargs = 3 if method == "inverse_acceleration" else 1
    args_in = [inside, *rates][:nargs]
    args_out = [outside, *rates][:nargs]
    f = getattr(m, method)
    with pytest.raises(JointLimitError) as ref:
        f(*args_out, backend="numpy")
    for call in (lambda *a: f(*a, backend="c"), m.bind(method)):
        with pytest.raises(JointLimitError) as got:
            call(*args_out)
        assert str(got.value) == str(ref.value)
        np.testing.assert_allclose(call(*args_in), f(*args_in, backend="numpy"), rtol=1e-12, atol=1e-12)
    # masks: a batch of both poses on the API, the bound evaluator at each pose
    both = [np.stack([a, b]) for a, b in zip(args_in, args_out, strict=True)]
    ref = f(*both, backend="numpy", errors="mask")
    got = f(*both, backend="c", errors="mask")
    np.testing.assert_array_equal(got.valid, [True, False])
    np.testing.assert_array_equal(got.valid, ref.valid)
    assert np.isnan(got.value[1]).all() and np.isfinite(got.value[0]).all()
    bound = m.bind(method, errors="mask")
    assert not bound(*args_out).valid and bool(bound(*args_in).valid)
    # limits=False: the same pose evaluates (no bit 64 in the status)
    assert np.isfinite(m.bind(method, limits=False)(*args_out)).all()
    assert np.isfinite(f(*args_out, backend="c", limits=False)).all()


def test_a_nan_input_keeps_its_message_when_the_limits_are_checked_in_the_status():
    """Bit 32 (and the NaN margin's bit 64): the general path words the input error as before,
    the same message as on NumPy (which checks the inputs before any evaluation)."""
    m = get("prs3")
    for n in (1, 70_000):  # the small-batch path and the chunked one
        g = np.tile([0.0, 0.0, 0.6], (n, 1))
        g[n // 2, 0] = np.nan
        gd = np.zeros((n, 3))
        with pytest.raises(ValueError) as ref:
            m.inverse_acceleration(g, gd, gd, backend="numpy")
        with pytest.raises(ValueError) as got:
            m.inverse_acceleration(g, gd, gd, backend="c")
        assert str(got.value) == str(ref.value)
        with pytest.raises(ValueError) as got:
            m.bind("inverse_acceleration", n)(g, gd, gd)
        assert str(got.value) == str(ref.value)


@pytest.mark.parametrize("mech", BUILTINS)
def test_limit_check_has_the_sign_of_the_smallest_joint_limits_margin(mech):
    """limit_check's cheap sign form (angles: A|A| - cos h |cos h| r^2, no root or division) is < 0
    exactly where one of joint_limits' margins (the normalized cos(phi - m) - cos h, tested against
    the joints' angles in tests/test_joint_limits.py) is, on every backend; poses in and around the
    workspace box, with the declared and with narrowed limits.  Samples within 1e-9 of a limit are
    left out (the two forms round differently there) and counted."""
    m = get(mech)
    geo = m.default_geometry.as_tuple()
    rng = np.random.default_rng(11)
    lo = np.array([a for _, a, _ in m.spec.workspace])
    hi = np.array([b for _, _, b in m.spec.workspace])
    g = np.ascontiguousarray(rng.uniform(lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo), (20000, len(lo))))
    n = len(g)
    for lim in [np.ascontiguousarray(jl.default_limits(m.spec).reshape(-1))] + _narrowed(m, g[:2000])[::3]:
        inputs = {"g": g, "limits": lim}
        with np.errstate(all="ignore"):
            margin = ev.evaluate("joint_limits", inputs, geo, n, "numpy", m.key)["margin"]
        ok = np.isfinite(margin).all(axis=1) & ~(np.abs(margin) < 1e-9).any(axis=1)
        assert ok.sum() > 0.5 * n
        beyond = (margin < 0).any(axis=1)
        assert 0 < beyond[ok].sum() < ok.sum()
        for backend in ("numpy", "casadi", "c"):
            with np.errstate(all="ignore"):
                sign = ev.evaluate("limit_check", inputs, geo, n, backend, m.key)["min_limit_margin"][:, 0]
            np.testing.assert_array_equal(sign[ok] < 0, beyond[ok], err_msg=backend)
