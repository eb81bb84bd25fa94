"""The joint-limit check inside the evaluator's own pass (issue 29, item 2): the generated
``inverse_acceleration_limited`` and ``inverse_dynamics_limited`` run the separate evaluator's
program unchanged and then the operations of ``limit_check``'s margin that it lacks
(derive/fused.py).  Oracles: the separate generated evaluators (their outputs must be the same
*bits*: a value must not depend on whether the limits are checked), the separate ``limit_check``
kernel (the same sign of the margin away from 0: another program of the same formulas), and the
NumPy backend's separate check through the API (the same masks and errors)."""

from __future__ import annotations

import numpy as np
import pytest

from parakin import JointLimitError
from parakin.core import joint_limits as jl
from parakin.formulas.evaluators import FUSED
from parakin.mechanism import get
from parakin.mechanisms import BUILTIN
from parakin.runtime import evaluators as ev

NAMES = tuple(sorted(BUILTIN))


def _batch(m, n, rng):
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    span = hi - lo
    g = rng.uniform(lo - 0.5 * span, hi + 0.5 * span, (n, len(lo)))  # inside and beyond the limits
    return g, rng.normal(size=g.shape), rng.normal(size=g.shape)


def _inputs(m, name, g, gd, gdd):
    """Every input of evaluator ``name`` for the batch (the inertia and gravity of the description)."""
    n, out = len(g), {}
    for port, shape in ev.signature(name, m.key)["inputs"]:
        if port in ("g", "g_dot", "g_ddot"):
            out[port] = np.ascontiguousarray({"g": g, "g_dot": gd, "g_ddot": gdd}[port])
        elif port == "limits":
            out[port] = np.ascontiguousarray(jl.default_limits(m.spec).reshape(-1))
        elif port == "inertia":
            out[port] = np.ascontiguousarray(m.inertial_parameters(), dtype=float)
        elif port == "gravity":
            out[port] = np.array([0.0, 0.0, -9.81])
        elif port != "geometry":
            out[port] = np.random.default_rng(5).normal(size=(n,) + tuple(shape))
    return out


@pytest.mark.parametrize("backend", ["numpy", "c"])
@pytest.mark.parametrize("name", NAMES)
def test_the_fused_program_is_the_evaluator_bit_for_bit_and_the_limit_check(name, backend):
    m = get(name)
    sigs = ev.manifest(m.key)["signatures"]
    assert (ev.fused_evaluator("inverse_acceleration", m.key) is not None) == m.has_joint_limits
    geo = m.default_geometry.as_tuple()
    # 3001 samples: no multiple of a vector width (the kernels' remainders), the API's blocked status
    g, gd, gdd = _batch(m, 3001, np.random.default_rng(9))
    g[-1] = [dict(m.spec.pose.home)[c] for c in m.coordinates]  # inside the limits: a valid last sample
    check = ev.evaluate("limit_check", _inputs(m, "limit_check", g, gd, gdd), geo, len(g), backend,
                        m.key)["min_limit_margin"][:, 0]
    assert (check < 0).sum() > 100 and (check >= 0).sum() > 100  # both sides of the limits
    for fused, base in FUSED.items():
        if base not in sigs:  # (inverse_dynamics: descriptions with bodies)
            continue
        assert ev.fused_evaluator(base, m.key) == fused
        one = ev.evaluate(fused, _inputs(m, fused, g, gd, gdd), geo, len(g), backend, m.key)
        sep = ev.evaluate(base, _inputs(m, base, g, gd, gdd), geo, len(g), backend, m.key)
        assert set(one) == set(sep) | {"min_limit_margin"}
        # the same operations in the same order: the same bits, in the vector loop (gcc compiles the
        # two kernels' scalar remainders differently: the runtime evaluates a batch's last samples
        # again with the evaluator's own kernel, checked through the API below)
        body = len(g) - 64 - len(g) % 64 if backend == "c" else len(g)
        for port, value in sep.items():
            assert np.array_equal(one[port][:body], value[:body], equal_nan=True), (fused, port)
        margin = one["min_limit_margin"][:, 0]
        # what the status tests is the sign (bit 64 where not >= 0); -inf where limit_check's is,
        # and a margin at rounding distance from 0 may take either sign
        clear = ~(np.abs(check) <= 1e-9)
        assert np.array_equal(margin[clear] >= 0, check[clear] >= 0), fused
        assert np.array_equal(np.isneginf(margin), np.isneginf(check)), fused
        if backend == "c":  # the API with the limits (the fused kernel) and without (the evaluator's)
            call = getattr(m, base)
            with_limits = call(g, gd, gdd, errors="mask")
            without = call(g, gd, gdd, errors="mask", limits=False)
            ok = with_limits.valid
            assert ok.sum() > 100 and ok[-1] and not ok.all()  # (the last sample: the remainder)
            for x, y in zip(_values(with_limits), _values(without), strict=True):
                np.testing.assert_array_equal(x[ok], y[ok])


def test_the_fused_programs_add_fewer_operations_than_a_second_limit_kernel():
    """What sharing the limbs' inverse kinematics saves, from each MANIFEST.json: the fused program's
    operations beyond its evaluator's are fewer than the separate ``limit_check``'s (strictly: the
    check's strokes are the evaluators' own joint displacements)."""
    for name in NAMES:
        ops = ev.manifest(get(name).key)["op_counts"]
        for fused, base in FUSED.items():
            if fused in ops:
                assert ops[fused] - ops[base] < ops["limit_check"], (name, fused)


@pytest.mark.parametrize("method", ["inverse_acceleration", "inverse_dynamics"])
def test_the_api_with_limits_on_c_is_the_separate_check_on_numpy(method):
    m = get("prs3")
    # 5001 samples: the blocked status of large batches (parakin.runtime.c_chunked), an odd remainder
    g, gd, gdd = _batch(m, 5001, np.random.default_rng(4))
    call = getattr(m, method)
    c = call(g, gd, gdd, backend="c", errors="mask")
    ref = call(g, gd, gdd, backend="numpy", errors="mask")
    free = call(g, gd, gdd, backend="c", errors="mask", limits=False)
    assert np.array_equal(c.valid, ref.valid) and 0 < c.valid.sum() < len(g)
    for x, y, z in zip(_values(c), _values(ref), _values(free), strict=True):
        # the backends' documented agreement; limits=False: the same bits where both are valid
        np.testing.assert_allclose(x[c.valid], y[c.valid], rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(x[c.valid], z[c.valid])
    beyond = int(np.flatnonzero(~ref.valid & free.valid)[0])
    with pytest.raises(JointLimitError) as in_c:
        call(g[beyond], gd[beyond], gdd[beyond], backend="c")
    with pytest.raises(JointLimitError) as in_numpy:
        call(g[beyond], gd[beyond], gdd[beyond], backend="numpy")
    assert str(in_c.value) == str(in_numpy.value)


def _values(res):
    value = res.value
    return [np.asarray(v) for v in value] if isinstance(value, tuple) else [np.asarray(value)]


def test_bit_64_at_rounding_distance_of_a_limit_is_the_separate_limit_checks():
    """A stroke limit set at a sample's own actuator displacement: the margins of the fused program
    and of ``limit_check`` are then 0 or a rounding error of either sign, and may disagree; the
    status marks the fused margins near 0 and decides their bit 64 with ``limit_check`` itself, so
    the status is that of the evaluator without limits OR-ed with the separate check's bit 64."""
    from parakin.runtime.tolerances import SCREEN

    m = get("prs3")
    geo, n = m.default_geometry.as_tuple(), 3001
    g, gd, gdd = _batch(m, n, np.random.default_rng(12))
    q = ev.evaluate("inverse_kinematics", {"g": g}, geo, n, "c", m.key)["q"]
    lim = jl.default_limits(m.spec).copy()
    names = [f"{lb.name} stroke" for lb in m.spec.limbs if lb.actuated]
    rows = [k for k, (limb, joint, _) in enumerate(jl.limit_names(m.spec)) if f"{limb} {joint}" in names]
    for at in (17, 1500, n - 1):  # in the vector loop, and the batch's last sample (its remainder)
        ok = np.flatnonzero(np.isfinite(q[:, 0]))
        lim[rows[0], 0] = q[at, 0] if np.isfinite(q[at, 0]) else q[ok[0], 0]
        flat = np.ascontiguousarray(lim.reshape(-1))
        ins = _inputs(m, "inverse_acceleration", g, gd, gdd)
        length = m.characteristic_length(geo)
        with np.errstate(all="ignore"):
            _, bad, st = ev.evaluate_status("inverse_acceleration", ins, geo, n, m.key, 0.0, SCREEN, length, True,
                                            limits=flat, with_status=True)
            _, _, plain = ev.evaluate_status("inverse_acceleration", ins, geo, n, m.key, 0.0, SCREEN, length, True,
                                             with_status=True)
            _, _, sep = ev.evaluate_status("limit_check", {"g": g, "limits": flat}, geo, n, m.key, 0.0, 0.0, 1.0,
                                           False, with_status=True)
        ref = plain | (sep & 64)
        np.testing.assert_array_equal(st, ref)
        assert bad == np.count_nonzero(ref)
