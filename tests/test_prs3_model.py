"""The 3-PRS screw model (parakin.prs3_screws) on its own."""

from __future__ import annotations

import numpy as np
from _support import prs3_pose_paper, workspace_samples

from parakin import screw_formulas as sf
from parakin._backend import NUMPY
from parakin.prs3_screws import limb_screws

G, _, _ = workspace_samples(300, seed=5)


def test_wrench_basis_is_reciprocal_with_the_stated_norms():
    """w_j . $_k = 0 for j != k and w_j . $_j = wrench_norms[j] (Eq. 4), at A_i
    and, after moving both, at O' (the product is point-independent)."""
    worst = 0.0
    for g in G:
        r, R = prs3_pose_paper(g, 0.25)
        for i in range(3):
            L = limb_screws(NUMPY, i, R, r, 0.25, 0.3125, 0.54)
            for twists, wrenches in (
                (L.twists_A + (L.restriction_twist_A,), L.wrench_basis_A),
                (L.twists + (L.restriction_twist,), L.wrench_basis),
            ):
                P = np.array([[sf.reciprocal(w, t) for t in twists] for w in wrenches], float)
                expected = np.diag(np.array(L.wrench_norms, float))
                worst = max(worst, np.max(np.abs(P - expected)))
    # products of O(1) screws: rounding ~1e-16; 1e-13 absolute
    assert worst < 1e-13


def test_geometry_of_the_limb():
    for g in G[:50]:
        r, R = prs3_pose_paper(g, 0.25)
        for i in range(3):
            L = limb_screws(NUMPY, i, R, r, 0.25, 0.3125, 0.54)
            s1, s2, s3 = (np.array(v, float) for v in (L.s1, L.s2, L.s3))
            a_i, b_i = np.array(L.a_i, float), np.array(L.b_i, float)
            assert abs(np.linalg.norm(s3) - 1) < 1e-15
            # rod closes the loop: r + a_i = b_i + q s1 + l3 s3 (Eq. 22)
            np.testing.assert_allclose(r + a_i, b_i + L.q * s1 + 0.54 * s3, atol=1e-15)
            # the rod is perpendicular to the revolute axis on the constraint manifold
            assert abs(s2 @ s3) < 1e-14
            assert abs(np.linalg.norm(a_i) - 0.25) < 1e-15
