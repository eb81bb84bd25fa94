"""The three backends (generated NumPy, CasADi VM, compiled C) agree (issue 11, item 3).

They evaluate the same generated programs; what may differ is libm's sin/cos
(glibc scalar, libmvec vector, NumPy's own) by an ulp or two, and the order and
fusion (FMA) of operations.  So wherever all three return a value:

* they agree on which samples are valid (unreachable, singular, overflowing);
* each output vector agrees to 1e-12 relative (2-norm per sample) where the
  pose is well conditioned (``conditioning(g) <= 100``: the ulp differences
  of O(1) intermediates are amplified by at most ~1e2 to 1e3 there; measured
  worst 1e-13), e.g. where an extreme angle happens to land on a near-singular
  pose (the Tricept at theta2 = 1e18, cond 1e3: 1.2e-12),
  and within the accuracy contract (2e-6: both within 1e-6 of the exact value)
  everywhere else.

Extreme angles: the C kernels used to compute cos(x) as sin(x + pi/2), which
for |psi| = 1e10 moved q by 8e-8 m (0.2 m at 1e18) and made theta = -1e300
reachable in C only; libm reduces any finite angle exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from parakin.mechanism import Mechanism

BACKENDS = ("numpy", "casadi", "c")
HUGE = [1e10, -1e10, 1e18, -1e18, 2.0**1000, 1e300, -1e300, 1.7976931348623157e308, 123456789.123,
        2.0**53 + 2, 1e-300, 5e-324, -0.0]


def _inputs(m: Mechanism, n: int, seed: int):
    rng = np.random.default_rng(seed)
    lo = np.array([lo for _, lo, _ in m.spec.workspace])
    hi = np.array([hi for _, _, hi in m.spec.workspace])
    g = rng.uniform(lo, hi, (n, 3))
    angles = [k for k, c in enumerate(m.spec.pose.coordinates) if c.unit == "rad"]
    # every huge value in each angle, the other coordinates from the workspace
    rows = []
    for k in angles:
        for v in HUGE:
            row = rng.uniform(lo, hi)
            row[k] = v
            rows.append(row)
    for a in HUGE:  # both angles huge at once
        row = rng.uniform(lo, hi)
        row[angles[0]], row[angles[1]] = a, -a / 3
        rows.append(row)
    g = np.vstack([g, rows])
    n = len(g)
    return g, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 5, rng.normal(size=(n, 3)) * 0.1, \
        rng.normal(size=(n, 3))


def _calls(m: Mechanism, g, gd, gdd, qd, qdd):
    return {
        "inverse_kinematics": lambda **k: m.inverse_kinematics(g, **k),
        "pose": lambda **k: m.pose(g, **k),
        "coordinate_maps": lambda **k: m.coordinate_maps(g, **k),
        "twist": lambda **k: m.twist(g, gd, **k),
        "accelerator": lambda **k: m.accelerator(g, gd, gdd, **k),
        "jacobian": lambda **k: m.jacobian(g, **k),
        "actuator_jacobian": lambda **k: m.actuator_jacobian(g, **k),
        "hessian": lambda **k: m.hessian(g, **k),
        "inverse_velocity": lambda **k: m.inverse_velocity(g, gd, **k),
        "inverse_acceleration": lambda **k: m.inverse_acceleration(g, gd, gdd, **k),
        "motion": lambda **k: m.motion(g, gd, gdd, **k),
        "forward_velocity": lambda **k: m.forward_velocity(g, qd, **k),
        "forward_accelerator": lambda **k: m.forward_accelerator(g, qd, qdd, **k),
        "forward_acceleration": lambda **k: m.forward_acceleration(g, qd, qdd, **k),
        "limb_joint_rates": lambda **k: m.limb_joint_rates(g, qd, **k),
        "limb_joint_accelerations": lambda **k: m.limb_joint_accelerations(g, qd, qdd, **k),
        "conditioning": lambda **k: m.conditioning(g, **k),
    }


def _parts(value):
    if isinstance(value, tuple):
        return [np.asarray(v) for v in value]
    return [np.asarray(value)]


@pytest.mark.parametrize("name", ["prs3", "rps3", "tricept"])
def test_backends_agree_on_random_and_extreme_inputs(name):
    m = Mechanism(name)
    g, gd, gdd, qd, qdd = _inputs(m, 400, seed=11)
    n = len(g)
    # well conditioned: cond of the unit-scaled J (the exact one, not the pivot bound) <= 100
    cond = m.conditioning(g, errors="mask").value
    well = np.nan_to_num(cond, nan=np.inf) <= 100
    assert well.sum() > 300
    worst = {}
    for fname, call in _calls(m, g, gd, gdd, qd, qdd).items():
        res = {b: call(backend=b, errors="mask") for b in BACKENDS}
        valid = res["numpy"].valid
        for b in BACKENDS[1:]:
            assert np.array_equal(res[b].valid, valid), f"{fname}: {b} and numpy disagree on validity"
        assert valid.sum() > n // 2, fname
        for b in BACKENDS[1:]:
            for x, y in zip(_parts(res[b].value), _parts(res["numpy"].value), strict=True):
                x = x[valid].reshape(int(valid.sum()), -1)
                y = y[valid].reshape(int(valid.sum()), -1)
                diff = np.linalg.norm(x - y, axis=1)
                size = np.linalg.norm(y, axis=1)
                ok = diff <= 1e-12 * size + 1e-15
                w = well[valid]
                assert ok[w].all(), (f"{fname} ({b}): well-conditioned samples differ by up to "
                                     f"{np.max(diff[w] / np.maximum(size[w], 1e-300)):.2g} relative")
                assert (diff <= 2e-6 * size + 2e-12).all(), f"{fname} ({b}): beyond the accuracy contract"
                worst[(fname, b)] = float(np.max(diff[w] / np.maximum(size[w], 1e-300), initial=0.0))
    print(name, "worst relative difference on well-conditioned samples:", f"{max(worst.values()):.2g}")


@pytest.mark.parametrize("backend", BACKENDS)
def test_extreme_angles_in_c_match_numpy(backend):
    """The issue's figures: |psi| = 1e10 and 1e18 give the same q as NumPy (to 1e-15 m),
    and theta = -1e300 is as reachable in every backend as in NumPy."""
    m = Mechanism("prs3")
    for psi in (1e10, -1e10, 1e18, 1e300):
        g = [psi, 0.3, 0.645]
        ref = m.inverse_kinematics(g, backend="numpy")
        assert np.abs(m.inverse_kinematics(g, backend=backend) - ref).max() <= 1e-15
    for theta in (-1e300, 1e300, 1e18, -1e18, 1e10):
        ref = m.inverse_kinematics([0.3, theta, 0.645], backend="numpy", errors="mask")
        got = m.inverse_kinematics([0.3, theta, 0.645], backend=backend, errors="mask")
        assert bool(got.valid) == bool(ref.valid), theta
        if ref.valid:
            assert np.abs(got.value - ref.value).max() <= 1e-15
