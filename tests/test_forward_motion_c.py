"""Forward motion in one C call (issue 15 item 2): ``Mechanism.forward_motion(backend='c')``
(``forward_motion_screened`` in ``<name>_forward.c``) and ``mech.bind('forward_motion')``.

References: the separate calls the method made before (Newton, then ``forward_velocity`` and
``forward_accelerator``, then the pose-uncertainty check; the path with the one call switched
off), and, independent of both, finite differences of the NumPy reference forward
kinematics along a smooth actuator path q(t) (twist from d r/dt and R_dot R^T, acceleration
from the second differences).
"""

from __future__ import annotations

import numpy as np
import pytest

from parakin.errors import JointLimitError
from parakin.kinematics import newton as fkm
from parakin.mechanism import get
from parakin.results import Masked
from parakin.runtime import c_forward as forward_c

NAMES = ["prs3", "rps3", "tricept", "delta", "exechon"]


def _home(m):
    home = dict(m.spec.pose.home)
    return np.array([home.get(c, 0.0) for c in m.coordinates])


def _samples(m, n, seed=0, spread=0.1):
    rng = np.random.default_rng(seed)
    g = _home(m) + rng.uniform(-spread, spread, (3 * n, len(m.coordinates)))
    q, ok = m.inverse_kinematics(g, errors="mask")
    q = np.ascontiguousarray(q[ok][:n])
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape) * 3


@pytest.fixture
def calls(monkeypatch):
    """Records whether each forward_motion took the one call's result (every status 0)."""
    taken = []
    one_call = fkm._one_call

    def spy(*args, **kwargs):
        out = one_call(*args, **kwargs)
        taken.append(out is not None and not out[1].any())
        return out

    monkeypatch.setattr(fkm, "_one_call", spy)
    return taken


def _separate(monkeypatch):
    monkeypatch.setattr(fkm, "_one_call", lambda *args, **kwargs: None)


@pytest.mark.parametrize("name", NAMES)
def test_one_call_equals_the_separate_calls(name, calls, monkeypatch):
    m = get(name)
    q, qd, qdd = _samples(m, 300)
    got = m.forward_motion(q, qd, qdd, backend="c")
    got1 = m.forward_motion(q[7], qd[7], qdd[7], backend="c")  # one sample (shape (n_g,), ...)
    assert calls == [True, True]
    _separate(monkeypatch)
    ref = m.forward_motion(q, qd, qdd, backend="c")
    # the same Newton kernel: the same poses, bit for bit
    np.testing.assert_array_equal(got.g, ref.g)
    # the same CSE'd expressions in another copy of the kernels (lanes of one vector loop, here
    # the batch kernel's loop and its scalar epilogue; the Delta's vector acos/atan2, <= 4 ulp):
    # rounding, amplified by J^+ (cond(J) < 1e3 near home): 1e-12 of the size
    for a, b in zip(got[1:], ref[1:], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
    for a, b in zip(got1, got, strict=True):
        np.testing.assert_array_equal(a, b[7])  # a sample's values do not depend on the others


@pytest.mark.parametrize("name", NAMES)
def test_one_call_follows_finite_differences_of_the_forward_kinematics(name):
    """Independent of the kernels: q(t) = q_c + a sin(w t + p) per actuator (exact rates and
    accelerations), the pose at t + k h by the NumPy forward kinematics (the reference Newton,
    warm started along the path), r and R from the NumPy pose map.  Central differences of order
    4: v = dr/dt, w = vee(R_dot R^T), and the ordinary acceleration (v_dot; w_dot) from the
    second difference of r and the first of w."""
    m = get(name)
    q0 = _samples(m, 1, seed=3)[0][0]
    a = np.array([0.02, -0.015, 0.01])[: m.f]
    w_t, phase = np.array([1.3, 0.7, 2.1])[: m.f], np.array([0.2, 1.1, -0.4])[: m.f]
    h = 1e-2
    ts = np.linspace(0.0, 1.0, 5)
    for t in ts:
        qs = [q0 + a * np.sin(w_t * (t + k * h) + phase) for k in range(-4, 5)]
        q = q0 + a * np.sin(w_t * t + phase)
        qd = a * w_t * np.cos(w_t * t + phase)
        qdd = -a * w_t**2 * np.sin(w_t * t + phase)
        fm = m.forward_motion(q, qd, qdd, backend="c")
        g = np.array([m.forward_kinematics(qk, g0=fm.g) for qk in qs])  # NumPy reference Newton
        r, R = m.pose(g)
        c1 = np.array([1, -8, 0, 8, -1]) / (12 * h)  # d/dt at the middle, O(h^4)
        c2 = np.array([-1, 16, -30, 16, -1]) / (12 * h * h)  # d2/dt2, O(h^4)
        ws = []
        for k in range(2, 7):  # w at t - 2h ... t + 2h
            W = np.tensordot(c1, R[k - 2:k + 3], axes=1) @ R[k].T
            ws.append([W[2, 1], W[0, 2], W[1, 0]])
        ws = np.array(ws)
        v, v_dot = c1 @ r[2:7], c2 @ r[2:7]
        w, w_dot = ws[2], c1 @ ws
        # errors: truncation ~h^4 |x^(5)| / 30 ~ 1e-10 (|a| w^5 ~ 1e-1, through dg/dq of order
        # 1-10), rounding of Newton's g (~1e-12 here) / h ~ 1e-10 for v, w and / h^2 ~ 1e-8 for
        # v_dot, w_dot (w_dot: two differences, ~1e-8 too)
        np.testing.assert_allclose(fm.twist[:3], v, rtol=0, atol=1e-8)
        np.testing.assert_allclose(fm.twist[3:], w, rtol=0, atol=1e-8)
        np.testing.assert_allclose(fm.acceleration[:3], v_dot, rtol=0, atol=1e-6)
        np.testing.assert_allclose(fm.acceleration[3:], w_dot, rtol=0, atol=1e-6)
        np.testing.assert_allclose(fm.g, g[4], rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", ["prs3", "delta"])
def test_status_zero_only_where_the_separate_calls_accept(name, monkeypatch):
    """The one call's screen is conservative: a sample with status 0 is valid for the separate
    calls (errors='mask'); every sample they refuse has a status.  Poses out to unreachable and
    singular ones, rates from 1e-6 to 1e2 (tiny outputs against the largest)."""
    m = get(name)
    rng = np.random.default_rng(11)
    n = 600
    g = _home(m) + rng.uniform(-1.0, 1.0, (n, len(m.coordinates))) * [1.5, 1.5, 0.4]
    q = m.inverse_kinematics(g, errors="mask", limits=False).value
    q = np.where(np.isnan(q), rng.uniform(-1, 1, q.shape), q)
    q[::20, 0] += 3.0  # no pose
    scale = 10.0 ** rng.uniform(-6, 2, (n, 1))  # (the screen is batch-wide: the largest rate sets it)
    qd, qdd = rng.normal(size=q.shape) * scale, rng.normal(size=q.shape) * scale
    geo = m.default_geometry.as_tuple()
    names, default = m.limit_table
    params = forward_c.screen_parameters(1e-4, m.characteristic_length(geo), qd, qdd)
    g0 = np.tile(_home(m), (n, 1))
    *_, status = forward_c.forward_motion_screened(m.key, q, qd, qdd, g0, geo, default.reshape(-1), params,
                                                   1e-12, 40)
    _separate(monkeypatch)
    ref = m.forward_motion(q, qd, qdd, backend="c", errors="mask")
    assert ref.valid[status == 0].all()  # never a false "valid"
    assert (status[~ref.valid] != 0).all()
    assert 0 < np.count_nonzero(status) < n and 0 < np.count_nonzero(~ref.valid)  # both kinds occurred


def test_one_call_keeps_the_errors_and_masks(calls, monkeypatch):
    m = get("tricept")
    q, qd, qdd = _samples(m, 6)
    ok = m.forward_motion(q, qd, qdd, backend="c", errors="mask")
    bad = q.copy()
    bad[2] = [0.1, 0.1, 5.0]  # no pose
    with pytest.raises(ValueError) as one:
        m.forward_motion(bad, qd, qdd, backend="c")
    res = m.forward_motion(bad, qd, qdd, backend="c", errors="mask")
    assert calls == [True, False, False]
    assert isinstance(res, Masked) and res.valid.tolist() == [True, True, False, True, True, True]
    assert all(np.isnan(x[2]).all() for x in res.value)
    for a, b in zip(res.value, ok.value, strict=True):
        keep = np.arange(6) != 2
        np.testing.assert_array_equal(a[keep], b[keep])  # the same evaluation, only the mask differs
    _separate(monkeypatch)
    with pytest.raises(ValueError) as sep:
        m.forward_motion(bad, qd, qdd, backend="c")
    assert str(one.value) == str(sep.value)
    np.testing.assert_array_equal(m.forward_motion(bad, qd, qdd, backend="c", errors="mask").valid, res.valid)
    # the separate calls' own refusals, before any C call
    with pytest.raises(ValueError, match="tol must be positive"):
        m.forward_motion(q, qd, qdd, backend="c", tol=-1.0)


def test_one_call_identical_for_any_threads(monkeypatch, calls):
    monkeypatch.setattr(forward_c, "FORWARD_MIN_CHUNK", 64)
    m = get("exechon")
    q, qd, qdd = _samples(m, 3001, seed=5)
    ref = m.forward_motion(q, qd, qdd, backend="c", threads=1)
    for threads in (2, 3):
        res = m.forward_motion(q, qd, qdd, backend="c", threads=threads)
        assert all(np.array_equal(a, b) for a, b in zip(res, ref, strict=True))
    assert all(calls)


@pytest.mark.parametrize("name", NAMES)
def test_bound_forward_motion_equals_the_ordinary_api(name):
    m = get(name)
    q, qd, qdd = _samples(m, 5, seed=2)
    single = m.bind("forward_motion")
    for k in range(len(q)):
        want = m.forward_motion(q[k], qd[k], qdd[k], backend="c")
        got = single(q[k], qd[k], qdd[k])
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))  # the same kernel
        warm = single(q[k], qd[k], qdd[k], want.g + 1e-4)  # a warm start: the same pose to Newton's tol
        np.testing.assert_allclose(warm.g, want.g, rtol=0, atol=1e-9)
    batch = m.bind("forward_motion", (5,))
    got, want = batch(q, qd, qdd), m.forward_motion(q, qd, qdd, backend="c")
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_bound_forward_motion_fails_and_masks_as_the_ordinary_api():
    m = get("prs3")
    q, qd, qdd = _samples(m, 4, seed=6)
    q[2, 0] += 3.0  # unreachable
    bound = m.bind("forward_motion", 4)
    with pytest.raises(ValueError) as b:
        bound(q, qd, qdd)
    with pytest.raises(ValueError) as a:
        m.forward_motion(q, qd, qdd, backend="c")
    assert str(b.value) == str(a.value)
    masked = m.bind("forward_motion", 4, errors="mask")
    got, want = masked(q, qd, qdd), m.forward_motion(q, qd, qdd, errors="mask", backend="c")
    np.testing.assert_array_equal(got.valid, [True, True, False, True])
    for x, y in zip(got.value, want.value, strict=True):
        np.testing.assert_array_equal(x, y)  # NaN in the same place
    q[2, 0] -= 3.0
    ok = masked(q, qd, qdd)
    assert ok.valid.all() and all(np.isfinite(x).all() for x in ok.value)
    # a stroke limit below the pose's slider: the ordinary method's JointLimitError
    limits = {"limb 1 stroke": (-0.25, float(q[0, 0]) - 1e-3)}
    single = m.bind("forward_motion", limits=limits)
    with pytest.raises(JointLimitError) as b:
        single(q[0], qd[0], qdd[0])
    with pytest.raises(JointLimitError) as a:
        m.forward_motion(q[0], qd[0], qdd[0], backend="c", limits=limits)
    assert str(b.value) == str(a.value)
    # rates far beyond the others' scale: the screen sends the call to the separate calls, which
    # accept it; the values are the one call's (as the API's)
    single = m.bind("forward_motion")
    got, want = single(q[0], qd[0] * 1e12, qdd[0]), m.forward_motion(q[0], qd[0] * 1e12, qdd[0], backend="c")
    assert single._status[0] != 0  # (the screen's bits)
    assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True))
    with pytest.raises(ValueError, match=r"q_a_dot must have shape \(3,\) \(the bound batch shape \(\)\)"):
        single(q[0], np.zeros((2, 3)), qdd[0])
    with pytest.raises(ValueError, match="unknown limit"):
        m.bind("forward_motion", limits={"no such limb stroke": (0, 1)})
    with pytest.raises(ValueError, match="bind: method must be one of .*forward_motion"):
        m.bind("forward_motions")


@pytest.mark.parametrize("name", ["prs3", "delta"])
def test_forward_kinematics_checks_the_limits_in_the_kernel(name):
    """The batch kernel checks the joint limits at the poses it finds (status 64); the API and the
    bound forward kinematics raise and mask exactly as the general check (used to: the bound call
    returned a pose beyond a limit without a word)."""
    m = get(name)
    q = _samples(m, 3, seed=4)[0]
    q = q[np.argsort(q[:, 0])[[0, 2, 1]]]  # the largest first actuator second
    assert q[1, 0] - 1e-3 > max(q[0, 0], q[2, 0])
    g = m.forward_kinematics(q, backend="c")
    names, default = m.limit_table
    # the first limit is the first actuator's range (prs3: the stroke; delta: the crank angle):
    # an upper bound just below the second sample's actuator
    assert names[0][1:] == ("stroke", "stroke"), names[0]
    lim = {" ".join(names[0][:2]): (float(default[0, 0]), float(q[1, 0]) - 1e-3)}
    with pytest.raises(JointLimitError) as api:
        m.forward_kinematics(q, backend="c", limits=lim)
    with pytest.raises(JointLimitError) as ref:
        m.forward_kinematics(q, limits=lim)  # the NumPy reference path: the general check
    assert str(api.value).split(" = ")[0] == str(ref.value).split(" = ")[0] and list(api.value.samples) == [1]
    masked = m.forward_kinematics(q, backend="c", limits=lim, errors="mask")
    assert masked.valid.tolist() == [True, False, True]
    np.testing.assert_array_equal(masked.value[[0, 2]], g[[0, 2]])
    bound = m.bind("forward_kinematics", 3, limits=lim)
    with pytest.raises(JointLimitError) as b:
        bound(q)
    assert str(b.value) == str(api.value)
    np.testing.assert_array_equal(m.bind("forward_kinematics", 3, limits=False)(q), g)
    np.testing.assert_array_equal(m.bind("forward_kinematics", 3)(q), g)  # inside the description's limits
