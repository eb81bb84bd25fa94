"""Rotary actuators: atan2, asin, acos, hypot in descriptions and every printer, and a 3-RRS.

The 3-RRS (tests/descriptions/rrs3.toml, stated example geometry) has actuated
revolute cranks at the base; its crank angle needs atan2 and acos.  Its checks are
the built-ins': AD (CasADi) and complex-step differences of a closed-form crank
angle written here independently of the description (half-angle substitution,
not atan2/acos), constraint rows zero, forward-inverse identities, the three
backends agreeing, and acos's domain as a reach diagnostic (an unreachable pose
raises, it is not a NaN).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from _support import casadi_batch, central5, complex_step

from parakin import UnreachablePoseError
from parakin.formulas.backend import NUMPY, _CasADiBackend, _SymPyBackend
from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError, parse_description
from parakin.mechanisms.expr import ExprError, compile_expr, inverse_trig_arguments

HERE = Path(__file__).resolve().parent
RRS3 = HERE / "descriptions" / "rrs3.toml"
BETA = (11 * np.pi / 6, 7 * np.pi / 6, np.pi / 2)
GEO = (0.10, 0.20, 0.15, 0.30)  # a, b, l1, l2 as stated in the description


# --- the expression functions -------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("atan2(-1, -1)", math.atan2(-1, -1)),
    ("asin(0.3)", math.asin(0.3)),
    ("acos(-0.7)", math.acos(-0.7)),
    ("hypot(3, 4)", 5.0),
    ("atan2(x, y) + acos(x) - asin(y) + hypot(x, y)", math.atan2(0.25, -0.5) + math.acos(0.25) - math.asin(-0.5)
     + math.hypot(0.25, -0.5)),
])
def test_inverse_trig_on_every_backend(text, expected):
    e = compile_expr(text, "t")
    env = {"x": 0.25, "y": -0.5}
    # math's correctly rounded values: libm's may differ by an ulp or two
    assert abs(float(e.evaluate(env, NUMPY)) - expected) <= 4e-16 * max(1.0, abs(expected))
    sym = e.evaluate({k: sp.Rational(repr(v)) for k, v in env.items()}, _SymPyBackend())
    assert abs(float(sp.N(sym, 30)) - expected) <= 1e-15 * max(1.0, abs(expected))
    import casadi as ca

    cas = e.evaluate({k: ca.DM(v) for k, v in env.items()}, _CasADiBackend())
    assert abs(float(cas) - expected) <= 4e-16 * max(1.0, abs(expected))


def test_inverse_trig_arity_and_arguments_are_checked():
    with pytest.raises(ExprError, match=r"atan2\(\) takes \(scalar, scalar\)"):
        compile_expr("atan2(1)", "t").evaluate({}, NUMPY)
    with pytest.raises(ExprError, match=r"acos\(\) takes \(scalar\)"):
        compile_expr("acos([1, 0])", "t").evaluate({}, NUMPY)
    assert sorted(inverse_trig_arguments(compile_expr("atan2(w, u) - acos(c/2) + asin(x)", "t"))) == ["c / 2", "x"]


def test_printers_print_the_inverse_trig_functions():
    """NumPy and C text of atan2/asin/acos evaluates to the functions' values (the printed
    NumPy is run here; the C is compared with the same text C99 uses), and the CasADi
    translator builds them; before, printing raised ``TypeError: cannot print atan2``."""
    from parakin.derive.emit import CasadiTranslator
    from parakin.derive.printing import CPrinter, NumPyPrinter

    x, y = sp.symbols("x y", real=True)
    e = sp.atan2(y, x) + sp.acos(x / 2) * sp.asin(y) + sp.sqrt(x**2 + y**2)
    text = NumPyPrinter().doprint(e)
    assert "np.arctan2(y, x)" in text and "np.arccos" in text and "np.arcsin" in text
    value = eval(text, {"np": np, "x": -0.4, "y": 0.3})  # the printer's own output, trusted text
    ref = math.atan2(0.3, -0.4) + math.acos(-0.2) * math.asin(0.3) + 0.5
    assert abs(value - ref) < 1e-15
    c = CPrinter().doprint(e)
    assert "atan2(y, x)" in c and "acos(" in c and "asin(" in c and "np." not in c
    import casadi as ca

    X, Y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [X, Y], [CasadiTranslator({x: X, y: Y})(e)])
    assert abs(float(f(-0.4, 0.3)) - ref) < 1e-15


def test_acos_without_a_reach_is_refused(tmp_path):
    """acos's domain must be a reach diagnostic: a limb that calls acos without a stated
    reach is a DescriptionError naming the limb and the argument, not a NaN at run time."""
    import tomllib

    from parakin.derive.mechanism import Derivation

    data = tomllib.loads(RRS3.read_text())
    del data["limbs"][0]["reach"]
    del data["limbs"][0]["reach_doc"]
    spec = parse_description(data, "noreach.toml")
    with pytest.raises(DescriptionError, match=r"limb 1: .*acos.*'c'.*reach"):
        Derivation(spec, progress=lambda *a: None)


# --- the 3-RRS ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def rrs3():
    return Mechanism(str(RRS3))


def crank_angles(g, geo=GEO, xp=np):
    """Crank angles of the 3-RRS, independently of the description: the platform pose of
    the Sprint Z3's chart (phi = -psi, x, y from Eq. 24-26), then per limb the loop
    |A - B - l1 (cos q e + sin q z)| = l2, i.e. u cos q + w sin q = K, solved with the
    half-angle t = tan(q/2): (K + u) t^2 - 2 w t + (K - u) = 0, the knee-out root written
    as t = (K - u) / (w + sqrt(u^2 + w^2 - K^2)) (no cancellation near K + u = 0)."""
    a, b, l1, l2 = geo
    psi, theta, z = g[0], g[1], g[2]
    x = -0.5 * a * xp.sin(2 * psi) * (1 - xp.cos(theta))
    y = -0.5 * a * xp.cos(2 * psi) * (1 - xp.cos(theta))
    cp, sp_, ct, st = xp.cos(psi), xp.sin(psi), xp.cos(theta), xp.sin(theta)
    # R = Rz(psi) Rx(theta) Rz(-psi), written out
    R = [[cp * cp + sp_ * sp_ * ct, cp * sp_ * (1 - ct), sp_ * st],
         [cp * sp_ * (1 - ct), sp_ * sp_ + cp * cp * ct, -cp * st],
         [-sp_ * st, cp * st, ct]]
    out = []
    for beta in BETA:
        p = (a * math.cos(beta), a * math.sin(beta), 0.0)
        A = [v + sum(R[i][j] * p[j] for j in range(3)) for i, v in enumerate((x, y, z))]
        u = A[0] * math.cos(beta) + A[1] * math.sin(beta) - b
        w = A[2]
        K = (u * u + w * w + l1 * l1 - l2 * l2) / (2 * l1)
        t = (K - u) / (w + xp.sqrt(u * u + w * w - K * K))
        out.append(2 * xp.arctan(t) if xp is np else 2 * xp.atan(t))
    return out


def crank_casadi():
    import casadi as ca

    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("g_dot", 3), ca.SX.sym("g_ddot", 3)
    geo = ca.SX.sym("geometry", 4)
    q = ca.vertcat(*crank_angles([g[0], g[1], g[2]], [geo[k] for k in range(4)], ca))
    q_dot = ca.jtimes(q, g, gd)
    q_ddot = ca.jtimes(q_dot, g, gd) + ca.jtimes(q, g, gdd)
    return (ca.Function("q", [g, geo], [q]), ca.Function("q_dot", [g, gd, geo], [q_dot]),
            ca.Function("q_ddot", [g, gd, gdd, geo], [q_ddot]))


def samples(mech, n, seed):
    ws = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(*ws[c], 4 * n) for c in mech.coordinates])
    ok = mech.jacobian(g, errors="mask", singularity_tol=0.05).valid
    g = g[ok][:n]
    assert len(g) == n
    gd = rng.uniform(-1, 1, (n, 3)) * [1.0, 1.0, 0.3]
    gdd = rng.uniform(-1, 1, (n, 3)) * [5.0, 5.0, 1.5]
    return g, gd, gdd


def rel_err(x, ref):
    return np.max(np.abs(np.asarray(x) - ref), axis=-1) / np.max(np.abs(ref), axis=-1)


@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_rrs3_rates_match_ad_of_an_independent_crank_angle(rrs3, backend):
    g, gd, gdd = samples(rrs3, 300, 5)
    geo = np.array(GEO)
    Q, QD, QDD = crank_casadi()
    np.testing.assert_allclose(rrs3.inverse_kinematics(g, backend=backend), casadi_batch(Q, g, geo), atol=1e-14)
    # exact formulas on both sides, J well conditioned (singularity_tol 0.05): rounding only
    assert rel_err(rrs3.inverse_velocity(g, gd, backend=backend), casadi_batch(QD, g, gd, geo)).max() < 1e-10
    assert rel_err(rrs3.inverse_acceleration(g, gd, gdd, backend=backend),
                   casadi_batch(QDD, g, gd, gdd, geo)).max() < 1e-10


def test_rrs3_rates_match_complex_step(rrs3):
    g, gd, gdd = samples(rrs3, 20, 6)
    for k in range(len(g)):
        def path(t, k=k):
            return g[k] + gd[k] * t + 0.5 * gdd[k] * t * t

        def q_dot(t, path=path):
            return complex_step(lambda s: np.array(crank_angles(path(s))), np.array(t, float), 1.0)

        # complex step exact to ~1e-15; 5-point differences of it (h = 3e-4): truncation ~1e-11
        np.testing.assert_allclose(rrs3.inverse_velocity(g[k], gd[k]), q_dot(0.0), atol=1e-13)
        np.testing.assert_allclose(rrs3.inverse_acceleration(g[k], gd[k], gdd[k]), central5(q_dot, 3e-4), atol=1e-9)


def test_rrs3_constraint_rows_vanish_and_forward_inverts_inverse(rrs3):
    g, gd, gdd = samples(rrs3, 200, 7)
    J, H = rrs3.jacobian(g), rrs3.hessian(g)
    t, A = rrs3.twist(g, gd), rrs3.accelerator(g, gd, gdd)
    qd = np.einsum("nrk,nk->nr", J, t)
    np.testing.assert_allclose(qd[:, 3:], 0, atol=1e-12)  # J_c $_t = 0 (Eq. 6)
    lhs = np.einsum("nrk,nk->nr", J, A) - np.einsum("na,nrab,nb->nr", qd, H, qd)
    np.testing.assert_allclose(lhs[:, 3:], 0, atol=1e-10)  # J_c A - q_dot^T H_c q_dot = 0 (Eq. 17)
    np.testing.assert_allclose(lhs[:, :3], rrs3.inverse_acceleration(g, gd, gdd), atol=1e-10)
    assert rel_err(rrs3.forward_velocity(g, qd[:, :3]), t).max() < 1e-12
    assert rel_err(rrs3.forward_accelerator(g, qd[:, :3], lhs[:, :3]), A).max() < 1e-11
    # forward position kinematics from the crank angles, started near (not at) the pose
    for gk in g[:20]:
        sol = rrs3.forward_kinematics(rrs3.inverse_kinematics(gk), g0=gk + [0.02, -0.02, 0.005])
        np.testing.assert_allclose(np.asarray(getattr(sol, "g", sol)).reshape(3), gk, atol=1e-9)


def test_rrs3_acos_domain_is_an_unreachable_pose_not_a_nan(rrs3):
    """z = 0.5 m is beyond l1 + l2 = 0.45 m: the acos argument exceeds 1, reach < 0."""
    g = np.array([[0.0, 0.0, 0.30], [0.0, 0.0, 0.50]])
    with pytest.raises(UnreachablePoseError, match="limb"):
        rrs3.inverse_kinematics(g)
    masked = rrs3.inverse_kinematics(g, errors="mask")
    assert masked.valid.tolist() == [True, False]
    np.testing.assert_allclose(masked.value[0], crank_angles(g[0]), atol=1e-14)


# --- a transcendental constrained coordinate, bounded derivation -------------------------
def _abz_text(solution: bool = False) -> str:
    """The 3-RRS in the chart (alpha, beta, z), R = Rx(alpha) Ry(beta) Rz(gamma): the twist
    angle gamma is constrained and needs atan2 (SymPy's solve gives a branch that is
    infinite at the home pose)."""
    s = RRS3.read_text()
    s = s.replace('name = "rrs3"', 'name = "rrs3_abz"' if not solution else 'name = "rrs3_abz_given"')
    s = s.replace('  { name = "psi", unit = "rad", doc = "precession" },\n  { name = "theta", unit = "rad", doc = "nutation" },',
                  '  { name = "alpha", unit = "rad", doc = "tilt about x" },\n  { name = "tilt", unit = "rad", doc = "tilt about y" },')
    s = s.replace('constrained = ["phi", "x", "y"]', 'constrained = ["gamma", "x", "y"]')
    s = s.replace('R = "rot_z(psi) @ rot_x(theta) @ rot_z(phi)"', 'R = "rot_x(alpha) @ rot_y(tilt) @ rot_z(gamma)"')
    s = s.replace('home = { psi = 0.0, theta = 0.0, z = 0.30, phi = 0.0, x = 0.0, y = 0.0 }',
                  'home = { alpha = 0.0, tilt = 0.0, z = 0.30, gamma = 0.0, x = 0.0, y = 0.0 }')
    s = s.replace('canonical = { periodic = ["psi"], nonnegative = "theta", flip = { psi = "psi + pi", theta = "-theta" } }\n', "")
    s = s.replace('psi = [-3.14159, 3.14159]\ntheta = [0.0, 0.35]', 'alpha = [-0.3, 0.3]\ntilt = [-0.3, 0.3]')
    if solution:  # the closed forms a user would write (gamma from the limbs' plane conditions)
        G = "atan2(-sin(alpha)*sin(tilt), cos(alpha) + cos(tilt))"
        # (x, y) from the plane conditions of limbs 1 and 2, linear in them (SymPy's solve, by hand)
        X = f"-a*(3*sin({G})*cos(alpha) + sin({G})*cos(tilt) + 3*sin(alpha)*sin(tilt)*cos({G}))/2"
        Y = f"a*(-sin({G})*sin(alpha)*sin(tilt) + cos({G})*cos(alpha) - cos({G})*cos(tilt))/2"
        s = s.replace('r = "[x, y, z]"', f'''r = "[x, y, z]"
solution = {{ gamma = "{G}", x = "{X}", y = "{Y}" }}''')
    assert "rot_x(alpha)" in s and "tilt = [" in s
    return s


def pose_independent(g, geo=GEO):
    """(R, r) of the (alpha, beta, z) chart from the plane conditions A_i . s2_i = 0, written
    here: gamma from the harmonic equation the three conditions share, (x, y) by solving two
    of them (linear) with Cramer's rule."""
    a = geo[0]
    al, be, z = g
    gam = math.atan2(-math.sin(al) * math.sin(be), math.cos(al) + math.cos(be))

    def rot(axis, q):
        c, s = math.cos(q), math.sin(q)
        return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]

    R = rot("x", al) @ rot("y", be) @ rot("z", gam)
    rows, rhs = [], []
    for beta in BETA[:2]:
        s2 = np.array([math.sin(beta), -math.cos(beta), 0.0])
        rows.append(s2[:2])
        rhs.append(-s2 @ (R @ np.array([a * math.cos(beta), a * math.sin(beta), 0.0])) - s2[2] * z)
    xy = np.linalg.solve(np.array(rows), np.array(rhs))
    return R, np.array([xy[0], xy[1], z]), gam


def test_harmonic_equation_is_solved_with_atan2_and_infinite_branches_are_handled():
    from parakin.derive.mechanism import _harmonic_branches, _select_branch

    al, be, gm = sp.symbols("alpha tilt gamma", real=True)
    eq = sp.sin(al) * sp.sin(be) * sp.cos(gm) + sp.sin(gm) * (sp.cos(al) + sp.cos(be))
    branches = _harmonic_branches(eq, gm)
    assert branches == [sp.atan2(-sp.sin(al) * sp.sin(be), sp.cos(al) + sp.cos(be)),
                        sp.atan2(sp.sin(al) * sp.sin(be), -sp.cos(al) - sp.cos(be))]
    home = {al: 0.0, be: 0.0}
    assert _select_branch(branches, gm, 0.0, home) == branches[:1]
    # SymPy's own solutions: the first is zoo at home (1/(tan 0 tan 0)); it must be rejected,
    # not crash float(); the second is 0 there
    sympy_branches = [2 * sp.atan(1 / (sp.tan(al / 2) * sp.tan(be / 2))), -2 * sp.atan(sp.tan(al / 2) * sp.tan(be / 2))]
    assert _select_branch(sympy_branches, gm, 0.0, home) == sympy_branches[1:]
    # a branch that is 0/0 at home but continuous through the home value is kept
    assert _select_branch([sp.sin(al) / al - 1], gm, 0.0, {al: 0.0}) == [sp.sin(al) / al - 1]
    assert _harmonic_branches(sp.cos(gm) ** 2 - sp.sin(al), gm) is None  # not linear in (cos, sin)


@pytest.mark.parametrize("given", [False, True], ids=["solved", "given-solution"])
def test_twist_angle_chart_derives_and_is_correct(tmp_path, given):
    """Before: ``TypeError: Cannot convert expression to float`` (solved) and minutes in the
    coordinate maps (given).  Now both derive within the budget, and the pose and crank angles
    agree with the independent plane conditions."""
    path = tmp_path / ("rrs3_abz_given.toml" if given else "rrs3_abz.toml")
    path.write_text(_abz_text(given))
    mech = Mechanism(str(path))
    assert mech.coordinates == ("alpha", "tilt", "z")
    rng = np.random.default_rng(8)
    g = np.column_stack([rng.uniform(-0.3, 0.3, 40), rng.uniform(-0.3, 0.3, 40), rng.uniform(0.27, 0.33, 40)])
    r, R = mech.pose(g)
    gam = mech.constrained_coordinates(g)
    for k in range(len(g)):
        Rk, rk, gk = pose_independent(g[k])
        np.testing.assert_allclose(np.asarray(gam)[k][0], gk, atol=1e-14)
        np.testing.assert_allclose(np.asarray(R)[k].reshape(3, 3), Rk, atol=1e-14)
        np.testing.assert_allclose(np.asarray(r)[k], rk, atol=1e-14)
    # constraint rows vanish along motion: J_c $_t = 0 (the chart is consistent with the limbs)
    gd = rng.uniform(-1, 1, g.shape) * [1.0, 1.0, 0.3]
    qd = np.einsum("nrk,nk->nr", mech.jacobian(g), mech.twist(g, gd))
    np.testing.assert_allclose(qd[:, 3:], 0, atol=1e-12)


def test_a_chart_the_solver_cannot_handle_names_the_coordinates_and_what_to_give(tmp_path):
    """Two constrained coordinates that appear nonlinearly (x**3 and gamma): refused at once,
    within the budget, naming both coordinates, the step and [pose.solution]; nothing written."""
    import time

    from parakin.derive.generate import generate

    text = _abz_text().replace('r = "[x, y, z]"', 'r = "[x**3, y, z]"')
    assert 'r = "[x**3, y, z]"' in text
    spec = parse_description(__import__("tomllib").loads(text), "abz.toml", text)
    t0 = time.process_time()
    with pytest.raises(DescriptionError, match=r"rrs3_abz: cannot solve for gamma, x automatically \(only one "
                                               r"unknown may appear nonlinearly\); give \[pose.solution\] closed forms"):
        generate(spec, tmp_path, progress=lambda *a: None)
    assert time.process_time() - t0 < 60  # DERIVE_BUDGET_S
    assert not (tmp_path / "rrs3_abz").exists()


def test_watchdog_stops_a_derivation_with_the_stage_named(tmp_path):
    """A budget too small for the 3-RRS: a DescriptionError naming the stage and what to give,
    nothing written (the same path stops any description at DERIVE_BUDGET_S = 60 s CPU)."""
    import tomllib

    from parakin.derive.generate import generate

    spec = parse_description(tomllib.loads(RRS3.read_text()), str(RRS3))
    with pytest.raises(DescriptionError, match=r"rrs3: derivation exceeded its budget of 0.5 s CPU time while "
                                               r"(solving|verifying|differentiating|staging|writing|building)"):
        generate(spec, tmp_path, progress=lambda *a: None, budget=0.5)
    assert not (tmp_path / "rrs3").exists()


WATCHDOG_CALL = """
import sympy as sp
from parakin.derive.mechanism import Watchdog
from parakin.mechanisms import DescriptionError
x = sp.Symbol("x")
big = sp.expand((sum(sp.sin(k * x) ** 3 for k in range(1, 9)) + 1) ** 6)
try:
    with Watchdog("t", 0.2, progress=lambda *a: None) as wd:
        wd.stage("simplifying", "")
        sp.simplify(big)  # takes far longer than 0.2 s
except DescriptionError as exc:
    print(exc)
"""


def test_watchdog_interrupts_a_long_sympy_call():
    """The timer signal stops a single long SymPy call (not only between steps).  In a process of
    its own with a timeout: in the suite's process (a worker thread of pytest-xdist, another
    timer) the signal may never come, and the test hung for 20 minutes (issue 30); a user's
    derivation is bounded by its child process's limits whatever the watchdog does
    (tests/test_derive_bounded.py)."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", WATCHDOG_CALL], capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() == "t: derivation exceeded its budget of 0.2 s CPU time while simplifying", run.stderr
