"""Mechanism descriptions evaluated in NumPy: screws, reciprocal bases, the 3-PRS closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from _support import prs3_pose_paper, workspace_samples

from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY
from parakin.mechanisms import BUILTIN, load
from parakin.mechanisms.model import MechanismModel
from parakin.mechanisms.spec import parse_description

G, _, _ = workspace_samples(200, seed=5)


def prs3_values(g):
    r, _ = prs3_pose_paper(g, 0.25)
    return dict(a=0.25, b=0.3125, l3=0.54, psi=g[0], theta=g[1], z=g[2], phi=-g[0], x=r[0], y=r[1])


def without_wrenches(spec):
    """The same description with the closed-form wrenches removed (automatic basis)."""
    import tomllib

    data = tomllib.loads(spec.text)
    for lb in data["limbs"]:
        lb.pop("wrenches", None)
    return parse_description(data, "prs3-automatic", spec.text)


def test_closed_form_and_automatic_bases_give_the_same_inverse():
    """Rows w_j / (w_j . $_j) of the given 3-PRS basis equal those of adj(J_i) / det(J_i):
    both are J_i^-1 (Eq. 4)."""
    spec = load("prs3")
    auto = without_wrenches(spec)
    worst = 0.0
    for g in G[:60]:
        given = MechanismModel(spec, NUMPY, prs3_values(g)).limbs
        found = MechanismModel(auto, NUMPY, prs3_values(g)).limbs
        for lg, la_ in zip(given, found, strict=True):
            A = np.array(lg.adj, float) / np.array(lg.norms, float)[:, None]
            B = np.array(la_.adj, float) / float(la_.det)
            worst = max(worst, np.max(np.abs(A - B)) / np.max(np.abs(A)))
            T = np.array(lg.generalized, float)
            np.testing.assert_allclose(A @ T.T, np.eye(6), atol=1e-12)
    # two exact formulas for J_i^-1, cond(J_i) < 1e3 here: rounding only
    assert worst < 1e-12


def test_prs3_basis_matches_the_hand_derivation():
    """The automatic basis is, up to scale, the one derived by hand at A_i:
    w1 = (s3; 0), w2 = (n1; 0), w6 = (s2; 0) (NOTES.md)."""
    auto = without_wrenches(load("prs3"))
    for g in G[:30]:
        for lm in MechanismModel(auto, NUMPY, prs3_values(g)).limbs:
            W = np.array(lm.adj, float)
            s3, s2, n1 = (np.array(lm.env[k], float) for k in ("s3", "s2", "n1"))
            for row, expected in ((W[0], np.r_[s3, 0, 0, 0]), (W[1], np.r_[n1, 0, 0, 0]), (W[5], np.r_[s2, 0, 0, 0])):
                u = row / np.linalg.norm(row)
                assert min(np.linalg.norm(u - expected), np.linalg.norm(u + expected)) < 1e-12


@pytest.mark.parametrize("name", BUILTIN)
def test_adjugate_is_a_reciprocal_basis(name):
    spec = load(name)
    rng = np.random.default_rng(1)
    ws = {k: (lo, hi) for k, lo, hi in spec.workspace}
    for _ in range(20):
        g = {c: rng.uniform(*ws[c]) for c in spec.coordinate_names}
        values = dict(spec.defaults(), **g)
        if spec.pose.solution:  # given closed forms (the Exechon's x)
            values.update({k: float(e.evaluate(dict(values), NUMPY)) for k, e in spec.pose.solution})
        elif spec.pose.constrained:  # the 3-PRS and 3-RPS share Eqs. 24-26
            values.update(phi=-g["psi"], x=-0.5 * values["a"] * np.sin(2 * g["psi"]) * (1 - np.cos(g["theta"])),
                          y=-0.5 * values["a"] * np.cos(2 * g["psi"]) * (1 - np.cos(g["theta"])))
        for lm in MechanismModel(spec, NUMPY, values).limbs:
            W, T = np.array(lm.adj, float), np.array(lm.generalized, float)
            P = W @ T.T
            np.testing.assert_allclose(P / np.array(lm.norms, float)[:, None], np.eye(6), atol=1e-12)
            if spec.pose.constrained:  # the constraints hold at the solved pose
                for c in lm.constraints:
                    assert abs(float(c)) < 1e-15


def test_limb_geometry_of_the_prs3():
    for g in G[:50]:
        for lm in MechanismModel(load("prs3"), NUMPY, prs3_values(g)).limbs:
            s1, s2, s3, A, B = (np.array(lm.env[k], float) for k in ("s1", "s2", "s3", "A", "B"))
            assert abs(np.linalg.norm(s3) - 1) < 1e-15
            np.testing.assert_allclose(A, B + float(lm.actuator) * s1 + 0.54 * s3, atol=1e-15)  # Eq. 22
            assert abs(s2 @ s3) < 1e-14  # rod perpendicular to the revolute axis
            assert abs(np.linalg.norm(A - np.array([*prs3_pose_paper(g, 0.25)[0]])) - 0.25) < 1e-15
            assert lm.labels == ("P", "R", "S1", "S2", "S3", "c1")


def test_screws_are_referred_to_the_reference_point():
    """Moving the limb screws to O' gives the same twist of the platform for the same joint rates."""
    g = G[0]
    lm = MechanismModel(load("prs3"), NUMPY, prs3_values(g)).limbs[0]
    th = np.array([0.1, -0.2, 0.3, 0.05, -0.4])
    at_ref = np.array(lm.twists, float).T @ th
    back = sf.scale(-1, lm.ref_offset)
    at_O = np.array([sf.move_twist(t, back) for t in lm.twists], float).T @ th
    np.testing.assert_allclose(np.array(sf.move_twist(tuple(at_ref), back), float), at_O, atol=1e-15)
