"""The joint-limit check inside the evaluator's own program (issue 29, item 2): the generated
``inverse_acceleration_limited`` computes ``inverse_acceleration``'s outputs and ``limit_check``'s
margin with one CSE over both.  The oracles are the two separate generated evaluators (a
different program of the same formulas: agreement to rounding, the same sign of the margin away
from 0) and the NumPy backend's separate limit check through the API (the same masks and errors)."""

from __future__ import annotations

import numpy as np
import pytest

from parakin import JointLimitError
from parakin.core.evaluator_table import fused_evaluator
from parakin.mechanism import get
from parakin.runtime import evaluators as ev

WITH_LIMITS = ("prs3", "rps3", "tricept", "delta", "exechon")


def _batch(m, n, rng):
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    span = hi - lo
    g = rng.uniform(lo - 0.5 * span, hi + 0.5 * span, (n, len(lo)))  # inside and beyond the limits
    return g, rng.normal(size=g.shape), rng.normal(size=g.shape)


@pytest.mark.parametrize("name", WITH_LIMITS)
@pytest.mark.parametrize("backend", ["numpy", "c"])
def test_the_fused_program_is_the_evaluator_and_the_limit_check(name, backend):
    m = get(name)
    fused = fused_evaluator("inverse_acceleration", m.key)
    if not m.has_joint_limits:
        assert fused is None
        return
    assert fused == "inverse_acceleration_limited"
    geo = m.default_geometry.as_tuple()
    g, gd, gdd = _batch(m, 400, np.random.default_rng(9))
    lim = np.ascontiguousarray(m.default_limit_vector)
    one = ev.evaluate(fused, {"g": g, "g_dot": gd, "g_ddot": gdd, "limits": lim}, geo, len(g), backend, m.key)
    ia = ev.evaluate("inverse_acceleration", {"g": g, "g_dot": gd, "g_ddot": gdd}, geo, len(g), backend, m.key)
    check = ev.evaluate("limit_check", {"g": g, "limits": lim}, geo, len(g), backend, m.key)["min_limit_margin"]
    ok = np.isfinite(ia["q_a_ddot"]).all(axis=1) & (ia["min_transmission"][:, 0] > 1e-3)
    assert ok.sum() > 100
    for port in ia:  # the same formulas, another operation order: rounding of O(1) intermediates,
        # amplified by at most 1 / transmission (> 1e-3 here): 1e-12 relative
        x, y = one[port][ok], ia[port][ok]
        assert np.all(np.abs(x - y) <= 1e-12 * np.maximum(np.abs(y), 1.0)), port
    margin = one["min_limit_margin"][:, 0]
    # what the status tests: not >= 0 (limit_check is -inf where a limb is out of reach, the fused
    # margin NaN there: both fail it); a margin at rounding distance from 0 may take either sign
    clear = ~(np.abs(check[:, 0]) <= 1e-9)
    assert np.array_equal(~(margin[clear] >= 0), ~(check[clear, 0] >= 0))
    assert (check[:, 0] < 0).sum() > 10 and (check[:, 0] >= 0).sum() > 10  # both sides of the limits


def test_the_api_with_limits_on_c_is_the_separate_check_on_numpy():
    m = get("prs3")
    g, gd, gdd = _batch(m, 300, np.random.default_rng(4))
    c = m.inverse_acceleration(g, gd, gdd, backend="c", errors="mask")
    ref = m.inverse_acceleration(g, gd, gdd, backend="numpy", errors="mask")
    assert np.array_equal(c.valid, ref.valid) and 0 < c.valid.sum() < len(g)
    np.testing.assert_allclose(c.value[c.valid], ref.value[ref.valid], rtol=1e-9, atol=1e-12)
    beyond = int(np.flatnonzero(~ref.valid & np.isfinite(m.inverse_acceleration(
        g, gd, gdd, backend="numpy", errors="mask", limits=False).value).all(axis=1))[0])
    with pytest.raises(JointLimitError) as in_c:
        m.inverse_acceleration(g[beyond], gd[beyond], gdd[beyond], backend="c")
    with pytest.raises(JointLimitError) as in_numpy:
        m.inverse_acceleration(g[beyond], gd[beyond], gdd[beyond], backend="numpy")
    assert str(in_c.value) == str(in_numpy.value)
