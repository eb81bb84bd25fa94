"""Screw algebra: identities, reference-point moves, backends, bad input."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from parakin.screws import screw

RNG = np.random.default_rng(20261214)

# Identities below are exact in real arithmetic; evaluated in double precision
# on O(1) inputs each output is a sum of a few products, so rounding leaves
# <~1e-15 per term.  1e-12 is three orders above that and twelve below any
# formula error.
EXACT = 1e-12


def rand_twists(*shape):
    return RNG.normal(size=shape + (6,))


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_revolute_prismatic_helical_definitions():
    s = unit(RNG.normal(size=3))
    p = RNG.normal(size=3)
    h = 0.03
    np.testing.assert_allclose(screw.revolute_twist(s, p), np.r_[np.cross(p, s), s], atol=EXACT)
    np.testing.assert_allclose(screw.prismatic_twist(s), np.r_[s, 0, 0, 0], atol=EXACT)
    np.testing.assert_allclose(
        screw.helical_twist(s, p, h), np.r_[np.cross(p, s) + h * s, s], atol=EXACT
    )


def test_revolute_twist_is_velocity_of_reference_point():
    # a rotation about z through (1, 0, 0) moves the origin with velocity -y
    np.testing.assert_allclose(screw.revolute_twist([0, 0, 1], [1, 0, 0]), [0, -1, 0, 0, 0, 1])


def test_bracket_antisymmetry_and_jacobi():
    a, b, c = rand_twists(50), rand_twists(50), rand_twists(50)
    br = screw.lie_bracket
    np.testing.assert_allclose(br(a, b), -br(b, a), atol=EXACT)
    np.testing.assert_allclose(br(a, a), 0, atol=EXACT)
    jac = br(a, br(b, c)) + br(b, br(c, a)) + br(c, br(a, b))
    np.testing.assert_allclose(jac, 0, atol=10 * EXACT)


def test_bracket_ordering_matches_notes():
    # [$1, $2] = (w1 x v2 - w2 x v1; w1 x w2): rotation about z through the
    # origin bracketed with a translation along x gives a translation along y.
    rot_z = screw.revolute_twist([0, 0, 1], [0, 0, 0])
    tr_x = screw.prismatic_twist([1, 0, 0])
    np.testing.assert_allclose(screw.lie_bracket(rot_z, tr_x), [0, 1, 0, 0, 0, 0])


def test_force_through_revolute_axis_is_reciprocal():
    s = unit(RNG.normal(size=(40, 3)))
    p = RNG.normal(size=(40, 3))
    twist = screw.revolute_twist(s, p)
    # a force along any direction through a point of the axis
    d = unit(RNG.normal(size=(40, 3)))
    point_on_axis = p + RNG.normal(size=(40, 1)) * s
    force = screw.line_force_wrench(d, point_on_axis)
    np.testing.assert_allclose(screw.reciprocal_product(force, twist), 0, atol=EXACT)
    # and a force parallel to the axis anywhere
    parallel = screw.line_force_wrench(s, RNG.normal(size=(40, 3)))
    np.testing.assert_allclose(screw.reciprocal_product(parallel, twist), 0, atol=EXACT)
    # a skew force is not reciprocal (guards against a test that cannot fail)
    skew_force = screw.line_force_wrench(d, p + np.cross(s, d))
    assert np.min(np.abs(screw.reciprocal_product(skew_force, twist))) > 1e-6


def test_moving_reference_point():
    a, b = rand_twists(30), rand_twists(30)
    w = rand_twists(30)
    r = RNG.normal(size=(30, 3))
    mt, mw = screw.move_twist, screw.move_wrench
    # brackets are equivariant under a change of reference point
    np.testing.assert_allclose(mt(screw.lie_bracket(a, b), r), screw.lie_bracket(mt(a, r), mt(b, r)), atol=EXACT)
    # the reciprocal product does not depend on the reference point
    np.testing.assert_allclose(
        screw.reciprocal_product(mw(w, r), mt(a, r)), screw.reciprocal_product(w, a), atol=EXACT
    )
    # moving there and back is the identity
    np.testing.assert_allclose(mt(mt(a, r), -r), a, atol=EXACT)
    # a twist moved to a point: velocity of that point is v + w x r
    np.testing.assert_allclose(mt(a, r)[:, :3], a[:, :3] + np.cross(a[:, 3:], r), atol=EXACT)


def test_batch_broadcasting_and_single():
    a = rand_twists(4, 1)
    b = rand_twists(1, 5)
    out = screw.lie_bracket(a, b)
    assert out.shape == (4, 5, 6)
    for i in range(4):
        for j in range(5):
            np.testing.assert_allclose(out[i, j], screw.lie_bracket(a[i, 0], b[0, j]), atol=EXACT)
    assert screw.reciprocal_product(a, b).shape == (4, 5)


def test_backends_give_the_same_numbers():
    # exact rationals for SymPy, so its result is exact; NumPy, CasADi DM, CasADi SX
    t1 = [sp.Rational(k, 7) - 1 for k in range(6)]
    t2 = [sp.Rational(3, k + 2) for k in range(6)]
    w = [sp.Rational(k * k, 5) for k in range(6)]
    r = [sp.Rational(1, 3), -2, sp.Rational(5, 4)]
    n1, n2, nw, nr = (np.array([float(v) for v in x]) for x in (t1, t2, w, r))
    s1, s2, sw, sr = sp.Matrix(t1), sp.Matrix(t2), sp.Matrix(w), sp.Matrix(r)
    X = ca.SX.sym("X", 6)
    cases = {
        "bracket": (
            screw.lie_bracket(n1, n2),
            screw.lie_bracket(s1, s2),
            screw.lie_bracket(ca.DM(n1), ca.DM(n2)),
            ca.Function("f", [X], [screw.lie_bracket(X, ca.DM(n2))])(n1),
        ),
        "move_twist": (
            screw.move_twist(n1, nr),
            screw.move_twist(s1, sr),
            screw.move_twist(ca.DM(n1), ca.DM(nr)),
            ca.Function("f", [X], [screw.move_twist(X, ca.DM(nr))])(n1),
        ),
        "move_wrench": (
            screw.move_wrench(nw, nr),
            screw.move_wrench(sw, sr),
            screw.move_wrench(ca.DM(nw), ca.DM(nr)),
            ca.Function("f", [X], [screw.move_wrench(X, ca.DM(nr))])(nw),
        ),
    }
    for name, (num, sym, dm, sx) in cases.items():
        exact = np.array([float(v) for v in sym], dtype=float)
        for label, val in (("numpy", num), ("casadi DM", dm), ("casadi SX", sx)):
            np.testing.assert_allclose(
                np.asarray(val, dtype=float).ravel(), exact, rtol=1e-15, atol=1e-15,
                err_msg=f"{name} {label}",
            )
    prod = screw.reciprocal_product(sw, s1)
    assert float(prod) == pytest.approx(float(screw.reciprocal_product(nw, n1)), rel=1e-15)
    assert float(screw.reciprocal_product(ca.DM(nw), ca.DM(n1))) == pytest.approx(float(prod), rel=1e-15)


def test_symbolic_revolute_twist():
    x, y = sp.symbols("x y")
    t = screw.revolute_twist(sp.Matrix([0, 0, 1]), sp.Matrix([x, y, 0]))
    assert list(t) == [y, -x, 0, 0, 0, 1]


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: screw.lie_bracket(np.zeros(5), np.zeros(6)), r"twist1 must have shape \(\.\.\., 6\)"),
        (lambda: screw.lie_bracket(np.zeros((2, 6)), np.zeros((3, 6))), "batch shapes do not broadcast"),
        (lambda: screw.reciprocal_product([np.nan, 0, 0, 0, 0, 0], np.zeros(6)), "wrench contains 1 NaN"),
        (lambda: screw.move_twist(np.zeros(6), [0, np.inf, 0]), "displacement contains 1 NaN or infinite"),
        (lambda: screw.revolute_twist([0, 0, 2], [0, 0, 0]), "axis must be a unit vector"),
        (lambda: screw.prismatic_twist(np.zeros((3, 2))), r"axis must have shape \(\.\.\., 3\)"),
        (lambda: screw.lie_bracket(np.zeros(6, dtype=complex), np.zeros(6)), "real numbers"),
        (lambda: screw.lie_bracket("abcdef", np.zeros(6)), "real numbers"),
    ],
)
def test_bad_input_raises_value_error_naming_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_integers_are_accepted():
    np.testing.assert_allclose(screw.prismatic_twist([0, 0, 1]), [0, 0, 1, 0, 0, 0])
