"""The generated ``stiffness`` evaluator (derive/stiffness.py) against the NumPy model and closed forms.

* The strain-coordinate forms of :mod:`parakin.formulas.stiffness` (round and oriented beams,
  bearings, the drive) against the 6x6 compliances ``T^T C_loc T`` of :mod:`parakin.stiffness.model`
  for random beams and wrenches (the oriented branch, which no built-in declares, included).
* K on backends 'c', 'numpy' and 'casadi' against the NumPy model (``np.linalg`` on the 6x6
  compliances, :mod:`parakin.stiffness.model`) per 3x3 block at random workspace poses of
  every built-in; the 3-PRS closed forms of tests/test_stiffness.py on every backend.
* The NumPy model decides what the kernel does not accept (unreachable, beyond a limit) and
  computes what the generated code has no structure for (a bearing override); ``bind``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import parakin
from parakin.errors import JointLimitError
from parakin.formulas import stiffness as st
from parakin.formulas.backend import NUMPY
from parakin.stiffness.evaluate import elastics, stiffness_flat
from parakin.stiffness.model import cantilever_compliance, wrench_transform

BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")


def _poses(mech, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    box = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    g = lo + (hi - lo) * rng.random((20 * n, len(lo)))
    ok = np.asarray(mech.inverse_kinematics(g, errors="mask").valid)
    assert ok.sum() >= n
    return g[ok][:n]


def _model(mech, g, compliance=None) -> np.ndarray:
    """K from the NumPy model (parakin.stiffness.model) alone."""
    _, _, valid, chunks = elastics(mech, "stiffness", g, None, compliance, "numpy", "raise", None)
    return stiffness_flat(mech, "stiffness", chunks, valid, mech.default_geometry.as_tuple(), "raise")


def _block_error(K, ref) -> float:
    """The largest relative error of a 3x3 block (by the block's norm) over the samples."""
    err = 0.0
    for i in (0, 3):
        for j in (0, 3):
            a, b = K[..., i:i + 3, j:j + 3], ref[..., i:i + 3, j:j + 3]
            err = max(err, float((np.linalg.norm(a - b, axis=(-2, -1)) / np.linalg.norm(b, axis=(-2, -1))).max()))
    return err


def _frame(ex, axis):
    y = axis - (axis @ ex) * ex
    y /= np.linalg.norm(y)
    return np.stack([ex, y, np.cross(ex, y)], axis=-1)


@pytest.mark.parametrize("oriented", [False, True])
def test_strain_coordinates_give_the_beams_6x6_compliance(oriented):
    """w_j^T (T^T C_loc T) w_k for random beams, wrenches at O' and sections (Iy != Iz when oriented)."""
    rng = np.random.default_rng(5 + oriented)
    for _ in range(20):
        X, Y, O = rng.normal(size=(3, 3))
        axis = rng.normal(size=3)
        W = tuple(tuple(w) for w in rng.normal(size=(3, 6)) * np.array([1e3] * 3 + [1e2] * 3))
        E, G, A, Iy, Iz, J = 2e11, 8e10, 1e-3, 2e-7, (2e-7 if not oriented else 7e-7), 3e-7
        L = np.linalg.norm(Y - X)
        R = _frame((Y - X) / L, axis if oriented else rng.normal(size=3))  # any frame for a round section
        T = wrench_transform(R, Y - O)
        C = T.T @ cantilever_compliance(L, E, G, A, Iy, Iz, J) @ T
        coords, L2 = st.beam_coordinates(NUMPY, W, tuple(X), tuple(Y), tuple(O), tuple(axis) if oriented else None, "b")
        coeffs = (1 / (E * A), 1 / (G * J)) + ((1 / (E * Iy), 1 / (E * Iz)) if oriented else (1 / (E * Iy),))
        for j in range(3):
            for k in range(3):
                ref = np.asarray(W[j]) @ C @ np.asarray(W[k])
                scale = math.sqrt((np.asarray(W[j]) @ C @ W[j]) * (np.asarray(W[k]) @ C @ W[k]))
                # 1e-13 of the forms' scale: rounding of two arrangements of the same sums (~100 terms)
                assert abs(st.beam_form(coords, L2, coeffs, j, k) - ref) <= 1e-13 * scale


def test_bearing_drive_and_ldl_give_the_projected_stiffness():
    """A bearing's and a drive's forms, then W (W^T C W)^-1 W^T by LDL^T against np.linalg.solve."""
    rng = np.random.default_rng(9)
    W = tuple(tuple(w) for w in rng.normal(size=(3, 6)))
    p, O = rng.normal(size=(2, 3))
    t = rng.normal(size=6)
    ct, cr, ca = 2e-9, 5e-8, 1e-8
    Tb = wrench_transform(np.eye(3), p - O)
    C = Tb.T @ np.diag([ct] * 3 + [cr] * 3) @ Tb + ca * np.outer(t, t)
    bc = st.bearing_coordinates(NUMPY, W, tuple(p), tuple(O), "r")
    pa = st.actuator_coordinate(NUMPY, W, tuple(t), "a")
    A = st.gram(3, [lambda j, k: st.bearing_form(bc, (ct, cr), j, k), lambda j, k: ca * pa[j] * pa[k]])
    Wm = np.array(W).T
    ref = Wm @ np.linalg.solve(Wm.T @ C @ Wm, Wm.T)
    K = st.ldl_stiffness(NUMPY, W, A, "K")
    got = np.array([[K[(min(r, c), max(r, c))] for c in range(6)] for r in range(6)])
    # 1e-12: A's condition number here is about 1e2 (random wrenches), rounding of two factorizations
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("name", BUILTINS)
def test_generated_stiffness_agrees_with_the_numpy_model(name):
    m = parakin.get(name)
    g = _poses(m, 16, seed=31)
    ref = _model(m, g)
    for backend in ("c", "numpy"):
        # 1e-12 per block: both in double precision; the model solves W^T C W (LAPACK), the kernel
        # factorizes it (LDL^T) from other sums; measured <= 3e-13 (A_i's condition numbers < 1e4)
        assert _block_error(m.stiffness(g, backend=backend), ref) <= 1e-12, backend
    assert _block_error(m.stiffness(g[:2], backend="casadi"), ref[:2]) <= 1e-12


@pytest.mark.parametrize("backend", ["c", "numpy", "casadi"])
def test_prs3_closed_forms_on_every_backend(backend):
    """tests/test_stiffness.py's closed forms at theta = 0: the vertical force shared by the rods and
    drives, the torsion held by the rods' bending."""
    m = parakin.get("prs3")
    a, b, l3, E, r, k_a, F = 0.250, 0.3125, 0.540, 210e9, 0.02, 1.0e8, -1000.0
    cos_phi = math.sqrt(1 - ((b - a) / l3) ** 2)
    dz = F / 3 * (1 / k_a + l3 / (E * math.pi * r**2 * cos_phi**2))
    dx = m.deflection([[0.4, 0.0, 0.62], [-1.0, 0.0, 0.55]], [0, 0, F, 0, 0, 0], backend=backend)
    np.testing.assert_allclose(dx[:, 2], dz, rtol=1e-9)  # rounding of K's assembly and solve (cond ~3e3)
    k_rot = 3 * a**2 * 3 * E * (math.pi * r**4 / 4) / l3**3
    dx = m.deflection([0.2, 0.0, 0.66], [0, 0, 0, 0, 0, 100.0], backend=backend)
    np.testing.assert_allclose(dx[5], 100.0 / k_rot, rtol=1e-9)


def test_the_model_decides_what_the_kernel_does_not_accept():
    m = parakin.get("prs3")
    g = np.array([[0.0, 0.0, 0.62], [0.0, 0.0, 9.0], [0.3, 0.2, 0.6]])
    r = m.stiffness(g, errors="mask")
    assert r.valid.tolist() == [True, False, True] and np.isnan(r.value[1]).all()
    # the kernel's numbers: a sample's place in the SIMD loop (vector lanes or the scalar remainder)
    # changes the rounding (measured 4e-14 on the nearly vanishing coupling block at theta = 0)
    assert _block_error(r.value[[0, 2]], m.stiffness(g[[0, 2]])) <= 1e-12
    with pytest.raises(JointLimitError, match="sample 1"):  # the batch's index, the model's words
        m.stiffness(g)


def test_structure_changing_overrides_take_the_model():
    """A bearing the description does not declare: the generated code has no slot for it."""
    m = parakin.get("prs3")
    g = _poses(m, 3, seed=4)
    over = {"bearings": {"limb 1": [{"joint": 2, "translation": 4.0e8, "rotation": 3.0e6}]}}
    K = m.stiffness(g, compliance=over)
    assert np.array_equal(K, _model(m, g, over))
    assert not np.allclose(K, m.stiffness(g), rtol=1e-6)
    with pytest.raises(ValueError, match="bind: stiffness: these compliance overrides change"):
        m.bind("stiffness", compliance=over)


def test_bound_stiffness_is_the_ordinary_one():
    m = parakin.get("prs3")
    g = _poses(m, 2, seed=8)
    f = m.bind("stiffness", compliance={"actuator": 2e8})
    for gk in g:
        assert _block_error(f(gk), m.stiffness(gk, compliance={"actuator": 2e8})) <= 1e-12  # (rounding, as above)
    with pytest.raises(JointLimitError):
        f([0.0, 0.0, 9.0])
    fm = m.bind("stiffness", errors="mask")
    assert not fm([0.0, 0.0, 9.0]).valid
    with pytest.raises(ValueError, match="bind: jacobian takes no compliance"):
        m.bind("jacobian", compliance={"actuator": 2e8})


def _prs3_oriented_with_bearings() -> str:
    """The 3-PRS with a rectangular rod section (width along s2) and the revolutes' bearings."""
    from parakin.mechanisms import load

    text = load("prs3").text
    for old, new in (('name = "prs3"', 'name = "prs3_oriented"'),
                     ('section = { circle = 0.02 }', 'section = { rectangle = [0.04, 0.015], width_along = "s2" }'),
                     ('doc = "solid steel rod, radius 0.02 m"\n', '\n[[limbs.compliance.bearings]]\njoint = 2\n'
                                                                 'translation = 4.0e8\nrotation = 3.0e6\n')):
        assert old in text
        text = text.replace(old, new, 1)
    return text


def test_oriented_sections_and_bearings_are_generated_as_the_model_says(tmp_path):
    """A description whose generated code has the oriented beam and bearing branches (no built-in has
    them), on 'c', with its own values and with overrides of the same structure."""
    path = tmp_path / "prs3_oriented.toml"
    path.write_text(_prs3_oriented_with_bearings())
    m = parakin.Mechanism(path)  # derived once into the session's cache
    g = _poses(parakin.get("prs3"), 24, seed=3)
    over = {"actuator": 3e8, "beams": {"rod 2": {"section": {"A": 1e-3, "Iy": 4e-8, "Iz": 2e-7, "J": 5e-8,
                                                             "y_along": "s2"}}},
            "bearings": {f"limb {i}": [{"joint": 2, "translation": 1e9, "rotation": 1e7}] for i in (1, 2, 3)}}
    for compliance in (None, over):
        K, ref = m.stiffness(g, backend="c", compliance=compliance), _model(m, g, compliance)
        d = [np.linalg.norm(ref[:, i:i + 3, i:i + 3], axis=(-2, -1)) for i in (0, 3)]
        for i, j in ((0, 0), (0, 3), (3, 3)):
            err = np.linalg.norm(K[:, i:i + 3, j:j + 3] - ref[:, i:i + 3, j:j + 3], axis=(-2, -1))
            # 1e-12 of sqrt(|K_ii| |K_jj|), the bound of an SPD matrix's off-diagonal block (its own norm is
            # 2 % of that here); rounding as above (measured 2.4e-13)
            assert (err / np.sqrt(d[i // 3] * d[j // 3])).max() <= 1e-12, (compliance is None, i, j)
