"""A compressive load large enough to cancel the elastic stiffness: the total K under it is indefinite,
and stiffness() says so (LoadInstabilityWarning naming the pose and the smallest eigenvalue) or masks
it, instead of returning the number silently.  The critical load is found here by bisection on the
energy test (the smallest eigenvalue of the symmetric part of the unit-scaled K, computed here), and
the warning's eigenvalue is compared with this test's own."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from parakin.errors import LoadInstabilityWarning
from parakin.mechanism import get

PRS3 = get("prs3")
HOME = np.array([0.0, 0.0, 0.645])
L = PRS3.characteristic_length(PRS3.geometry_values("stiffness", None))  # the arc length of a rotation [m]
S = np.array([1.0, 1.0, 1.0, 1 / L, 1 / L, 1 / L])


def _smallest(K):
    """The smallest eigenvalue [N/m] of the symmetric part of S K S (dx^T K dx > 0 for all dx iff > 0)."""
    A = K * S[:, None] * S[None, :]
    return float(np.linalg.eigvalsh(0.5 * (A + A.T))[0])


def _loaded(F, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LoadInstabilityWarning)
        return PRS3.stiffness(HOME, wrench=[0, 0, -F, 0, 0, 0], backend="numpy", **kw)


@pytest.fixture(scope="module")
def critical():
    """The vertical compressive force [N] at which the home pose loses stability (to 1e-6 relative)."""
    lo, hi = 0.0, 5e6  # stable unloaded; unstable at 5 MN (checked below)
    assert _smallest(_loaded(lo)) > 0 and _smallest(_loaded(hi)) < 0
    while hi - lo > 1e-6 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _smallest(_loaded(mid)) > 0 else (lo, mid)
    return hi


def test_a_load_beyond_the_critical_one_warns_with_the_pose_and_the_eigenvalue(critical):
    F = 1.2 * critical
    with pytest.warns(LoadInstabilityWarning) as rec:
        K = PRS3.stiffness(HOME, wrench=[0, 0, -F, 0, 0, 0], backend="numpy")
    (w,) = rec
    text = str(w.message)
    assert "stiffness: sample 0 (g = (0, 0, 0.645))" in text and "not positive definite" in text
    lam = float(re.search(r"L = [\d.]+ m: (-?[\d.e+-]+) N/m", text).group(1))
    assert lam == pytest.approx(_smallest(K), rel=1e-3) and lam < 0  # printed with 4 digits
    assert np.isfinite(K).all()  # the number itself is returned (errors='raise'), and said to be unstable


def test_below_the_critical_load_there_is_no_warning_and_mask_masks_beyond_it(critical):
    with warnings.catch_warnings():
        warnings.simplefilter("error", LoadInstabilityWarning)
        K = PRS3.stiffness(HOME, wrench=[0, 0, -0.8 * critical, 0, 0, 0], backend="numpy")
    assert _smallest(K) > 0
    g = np.array([HOME, HOME])
    with pytest.warns(LoadInstabilityWarning, match="sample 1 .*masked"):
        res = PRS3.stiffness(g, wrench=[[0, 0, -0.8 * critical, 0, 0, 0], [0, 0, -1.2 * critical, 0, 0, 0]],
                             backend="numpy", errors="mask")
    assert res.valid.tolist() == [True, False]
    assert np.isnan(res.value[1]).all() and np.isfinite(res.value[0]).all()
    # the same load pulling (tension) stiffens: no loss of stability
    with warnings.catch_warnings():
        warnings.simplefilter("error", LoadInstabilityWarning)
        assert _smallest(PRS3.stiffness(HOME, wrench=[0, 0, 1.2 * critical, 0, 0, 0], backend="numpy")) > 0
