"""Passive joints' bearing stiffness: against the frame FE model, the nonlinear limb under load, the checks."""

from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest
from _nonlinear_limb import limb_stiffness

import parakin
from parakin.mechanisms import load
from parakin.mechanisms.spec import DescriptionError, parse_description
from parakin.stiffness import evaluate as ev
from parakin.stiffness.compliance import ComplianceError
from parakin.stiffness.load_term import loaded_limb_stiffness

# the Sprint Z3's revolute (joint 2) and spherical joint (joint 3) with bearings of the order of
# the rods' own stiffnesses (so that they change K by 5-20 %: a check that can fail)
BEARINGS = {"bearings": {"limb 1": [{"joint": 2, "translation": 4e8, "rotation": 3e6},
                                    {"joint": 3, "translation": 6e8}],
                         "limb 2": [{"joint": 3, "translation": 5e8, "rotation": 1e6}]}}
POSE = [0.7, 0.3, 0.6]


def test_bearings_agree_with_the_frame_model():
    """The FE model with each bearing as three stubs of the bearing's axial and torsional stiffness
    (tests/_fe_frame.py), Richardson-extrapolated in the rigid parts' stiffness as in
    tests/test_stiffness.py: 1e-5 per 3x3 block (measured: <= 1.9e-7)."""
    pytest.importorskip("Pynite")
    from _fe_frame import fe_stiffness

    m = parakin.get("prs3")
    K = m.stiffness(POSE, compliance=BEARINGS)
    K0 = m.stiffness(POSE)
    assert np.abs(K - K0).max() > 0.05 * np.abs(K0).max()  # the bearings matter here
    Kf = (10 * fe_stiffness(m, POSE, rigid=1e3, compliance=BEARINGS)
          - fe_stiffness(m, POSE, rigid=1e2, compliance=BEARINGS)) / 9
    for i in (0, 3):
        for j in (0, 3):
            err = np.linalg.norm(Kf[i:i + 3, j:j + 3] - K[i:i + 3, j:j + 3]) / np.linalg.norm(K[i:i + 3, j:j + 3])
            assert err < 1e-5, (i, j, err)


def test_a_bearing_along_the_joints_free_motion_is_idle():
    """A spherical joint's rotational bearing acts only in directions the joint moves in: no change."""
    m = parakin.get("prs3")
    K0 = m.stiffness(POSE)
    K = m.stiffness(POSE, compliance={"bearings": {"limb 3": [{"joint": 3, "rotation": 1e3}]}})
    assert np.abs(K - K0).max() <= 1e-12 * np.abs(K0).max()


def test_load_term_with_bearings_matches_the_nonlinear_limb():
    """The load term's chain with the bearings' virtual joints, against the nonlinear equilibrium
    (tolerance as in tests/test_stiffness_load.py)."""
    m = parakin.get("prs3")
    g = np.array([POSE])
    w = np.array([1500.0, -2500.0, -4000.0, 150.0, -200.0, 80.0])
    _, _, _, chunks = ev.elastics(m, "stiffness", g, None, BEARINGS, "numpy", "raise", None)
    K0 = sum(le.K for le in chunks[0])[0]
    dx = np.linalg.solve(K0, w)
    for le in chunks[0][:2]:  # the two limbs with bearings
        F = le.K[0] @ dx
        dK_num = limb_stiffness(le, 0, F) - limb_stiffness(le, 0, np.zeros(6))
        dK_code = loaded_limb_stiffness(le, F[None])[0] - le.K[0]
        assert np.abs(dK_num - dK_code).max() <= 1e-5 * np.abs(dK_code).max() + 1e-10 * np.abs(le.K[0]).max()


@pytest.mark.parametrize(("bearings", "words"), [
    ({"limb 9": []}, "stiffness.bearings: 'limb 9' is not a limb"),
    ({"limb 1": [{"joint": 1, "translation": 1e8}]}, "joint 1 is the actuated one"),
    ({"limb 1": [{"joint": 2}]}, "give translation [N/m] or rotation [N m/rad]"),
    ({"limb 1": [{"joint": 4, "translation": 1e8}]}, "expected a joint number in 1..3, got 4"),
    ({"limb 1": [{"joint": 2, "translation": 1e8}, {"joint": 2, "rotation": 1e6}]}, "joint 2 has two bearings"),
    ({"limb 1": [{"joint": 2, "translation": -1.0}]}, "limb 1: bearing of joint 2: translation: -1.0 is outside"),
])
def test_a_bad_bearing_is_one_compliance_error(bearings, words):
    with pytest.raises(ComplianceError, match=re.escape(words)):
        parakin.get("prs3").stiffness(POSE, compliance={"bearings": bearings})


def test_a_description_declares_bearings():
    """[[limbs.compliance.bearings]] in a description parses to the same values as the override."""
    from parakin.stiffness.compliance import compliance_values

    text = load("prs3").text
    old = 'doc = "solid steel rod, radius 0.02 m"\n'
    assert old in text
    new = old + '\n[[limbs.compliance.bearings]]\njoint = 2\ntranslation = "4.0e8"\nrotation = 3.0e6\n'
    spec = parse_description(tomllib.loads(text.replace(old, new, 1)), "my.toml", text)
    m = parakin.get("prs3")
    geo = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    declared = compliance_values(spec, geo)
    assert all(len(lv.bearings) == 1 for lv in declared)
    b = declared[0].bearings[0]
    assert (b.spec.joint, b.spec.count, b.translation, b.rotation) == (1, 2, 1 / 4e8, 1 / 3e6)
    bad = text.replace(old, old + "\n[[limbs.compliance.bearings]]\njoint = 2\nstiffness = 1e8\n", 1)
    with pytest.raises(DescriptionError, match=re.escape("unknown key(s) stiffness")):
        parse_description(tomllib.loads(bad), "my.toml", bad)
