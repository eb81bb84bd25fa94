"""The load-dependent stiffness (``stiffness(g, wrench=...)``) against a nonlinear equilibrium of each limb.

The oracle (tests/_nonlinear_limb.py) solves each limb's exact finite-motion static
equilibrium (CasADi Newton) with the springs preloaded by the limb's share of the load
and differentiates the wrench over small platform displacements: no Lie brackets, no
block formula of the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from _nonlinear_limb import limb_stiffness

import parakin
from parakin.stiffness import evaluate as ev
from parakin.stiffness.load_term import loaded_limb_stiffness

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")


def _pose(mech, seed: int) -> np.ndarray:
    """One reachable pose inside the joint limits, uniform in the declared workspace box."""
    rng = np.random.default_rng(seed)
    box = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    g = lo + (hi - lo) * rng.random((50, len(lo)))
    ok = np.asarray(mech.inverse_kinematics(g, errors="mask").valid)
    return g[ok][:1]


@pytest.mark.parametrize("name", BUILTINS)
def test_load_term_matches_nonlinear_limb_equilibrium(name):
    mech = parakin.Mechanism(name)
    g = _pose(mech, 24)
    rng = np.random.default_rng(7)
    # a cutting-size load: kN forces, a few hundred N m (the load term is then 1e-5 .. 2e-2 of K)
    w = np.concatenate([rng.uniform(-3e3, 3e3, 3), rng.uniform(-300, 300, 3)])
    _, _, _, chunks = ev.elastics(mech, "stiffness", g, None, None, "numpy", "raise", None)
    K0 = sum(le.K for le in chunks[0])[0]
    dx = np.linalg.solve(K0, w)
    K_oracle = np.zeros((6, 6))
    for le in chunks[0]:
        F = le.K[0] @ dx  # the limb's share of the linear equilibrium (the code's input, as documented)
        Kn, Kn0 = limb_stiffness(le, 0, F), limb_stiffness(le, 0, np.zeros(6))
        Kc = loaded_limb_stiffness(le, F[None])[0]
        dK_num, dK_code = Kn - Kn0, Kc - le.K[0]
        # the load term itself to 1e-5 of its size (measured <= 3.4e-7: Newton's and the central
        # differences' rounding at h = 1e-6), plus 1e-10 of K for the limbs whose term is tiny
        scale = np.abs(le.K[0]).max()
        assert np.abs(dK_num - dK_code).max() <= 1e-5 * np.abs(dK_code).max() + 1e-10 * scale, le.name
        assert np.abs(dK_code).max() > 1e-7 * scale  # the term is there: the check is not vacuous
        K_oracle += Kn
    K = mech.stiffness(g, wrench=w)[0]
    assert np.abs(K - K_oracle).max() <= 1e-9 * np.abs(K).max()


def test_zero_wrench_reduces_to_the_linear_stiffness():
    mech = parakin.Mechanism("prs3")
    g = np.stack([_pose(mech, s)[0] for s in (1, 2, 3)])
    K = mech.stiffness(g)
    assert np.array_equal(mech.stiffness(g, wrench=np.zeros(6)), K)  # the documented exact reduction
    _, _, _, chunks = ev.elastics(mech, "stiffness", g, None, None, "numpy", "raise", None)
    for le in chunks[0]:  # and the block formula at F = 0 is W (W^T C W)^-1 W^T up to rounding
        K0 = loaded_limb_stiffness(le, np.zeros((3, 6)))
        assert np.abs(K0 - le.K).max() <= 1e-12 * np.abs(le.K).max()


def test_pure_force_load_term_is_symmetric_and_a_moment_breaks_it():
    mech = parakin.Mechanism("tricept")
    g = _pose(mech, 5)
    Kf = mech.stiffness(g, wrench=[500.0, -800.0, -4000.0, 0, 0, 0])[0]
    Km = mech.stiffness(g, wrench=[0, 0, 0, 200.0, -100.0, 50.0])[0]
    s = np.abs(Kf).max()
    assert np.abs(Kf - Kf.T).max() <= 1e-12 * s  # a force's work has a potential: a symmetric Hessian
    assert np.abs(Km - Km.T).max() > 1e-9 * s  # a constant moment has none (the "load term aside")


def test_wrench_broadcasts_and_masks():
    mech = parakin.Mechanism("prs3")
    home = np.asarray(mech.home_pose, float)
    K = mech.stiffness(home, wrench=[[0, 0, -3e3, 0, 0, 0], [0, 0, 0, 0, 0, 100.0]])
    assert K.shape == (2, 6, 6)
    r = mech.stiffness(np.stack([home, home + 9.0]), wrench=[0, 0, -3e3, 0, 0, 0], errors="mask")
    assert r.valid.tolist() == [True, False] and np.isnan(r.value[1]).all()
    with pytest.raises(ValueError, match="stiffness: wrench must have shape"):
        mech.stiffness(home, wrench=[0, 0, 1.0])
    with pytest.raises(ValueError, match="stiffness: wrench contains 1 NaN"):
        mech.stiffness(home, wrench=[0, 0, np.nan, 0, 0, 0])


def test_the_stiffness_page_quotes_the_load_term_the_code_computes():
    from pathlib import Path

    page = " ".join((Path(__file__).resolve().parents[1] / "docs" / "stiffness.md").read_text().split())
    mech = parakin.get("prs3")
    home = [0.0, 0.0, 0.645]
    K0 = np.diag(mech.stiffness(home))
    down, up = (np.diag(mech.stiffness(home, wrench=[0, 0, s * 5000.0, 0, 0, 0])) / K0 - 1 for s in (-1, 1))
    assert f"# the lateral stiffness at O': {down[0]:+.2e}" in page
    assert f"lowers the lateral stiffness at O' by {-100 * down[0]:.2f} % and the torsional one by " \
           f"{-100 * down[5]:.2f} %" in page
    assert np.allclose(up, -down, rtol=1e-6)  # "raises them by as much": linear in the load (measured 1.4e-7)
