"""The stiffness, frequency, moving-mass and stroke objectives of parakin.design against oracles.

Oracles that do not reuse the code under test: the NumPy elastostatics of
:meth:`Mechanism.stiffness`, ``stiffness_measures`` and ``natural_frequencies``
(``parakin.stiffness``: batched NumPy, LAPACK's eigvalsh), the NumPy inverse
kinematics, the inertial parameters; the gradients against central differences of
those NumPy oracles.
"""

from __future__ import annotations

import numpy as np
import pytest

import parakin
from parakin.design import build_problem, design_spec
from parakin.design.task import task_samples

pytest.importorskip("casadi")

POINTS = [[0.0, 0.0, 0.6], [0.03, -0.05, 0.62], [-0.04, 0.08, 0.57]]
X = ([0.4, 0.5], [0.8, 0.15])  # scaled (b, l3)


def _problem(objective: dict):
    mech = parakin.get("prs3")
    spec = design_spec({"variables": {"b": [0.15, 0.4], "l3": [0.4, 0.7]}, "fixed": {"a": 0.25},
                        "task": {"points": POINTS}, "objective": objective, "constraints": {"joint_limits": False}})
    samples = np.asarray(task_samples(mech, spec.task))
    return mech, samples, build_problem(spec, mech, samples)


def _block_oracle(mech, samples, geo, block, k=8, p=8.0):
    """(objective, smallest stiffness per sample) from the NumPy K (LAPACK eigvalsh of K^-1's block)."""
    C = np.linalg.inv(mech.stiffness(samples, geometry=geo))
    Cb = C[:, :3, :3] if block == "translational" else C[:, 3:, 3:]
    ev = np.linalg.eigvalsh(0.5 * (Cb + np.swapaxes(Cb, -1, -2)))
    c = ((ev ** k).sum(-1)) ** (1 / k)
    ref = 1e7 if block == "translational" else 1e5
    return ref * np.mean(c ** p) ** (1 / p), 1 / c


def _frequency_oracle(mech, samples, geo, k=8, p=8.0, ref=100.0):
    """From ``natural_frequencies`` (NumPy, Cholesky + eigh): K^-1 M has the eigenvalues 1/omega_j^2."""
    omega = 2 * np.pi * np.asarray(mech.natural_frequencies(samples, geometry=geo))
    c = ((omega ** (-2.0 * k)).sum(-1)) ** (1 / k)
    return (2 * np.pi * ref) ** 2 * np.mean(c ** p) ** (1 / p), omega[:, 0]


def _stroke_oracle(mech, samples, geo, t=1e4):
    q = np.asarray(mech.inverse_kinematics(samples, geometry=geo, limits=False), float)  # (n, m)

    def lse(v):
        return v.max() + np.log(np.exp(t * (v - v.max())).sum()) / t

    return lse(np.array([lse(q[:, r]) + lse(-q[:, r]) for r in range(q.shape[1])])) / 0.01, q  # / reference


def _check_gradient(prob, oracle):
    """CasADi's exact gradient against central differences of the NumPy oracle."""
    import casadi as ca

    grad = ca.Function("grad", [prob.nlp["x"]], [ca.gradient(prob.nlp["f"], prob.nlp["x"])])
    for x in X:
        h = 1e-6  # the oracles are smooth in (b, l3) on this box: truncation ~h^2, rounding ~1e-16/h
        fd = [(oracle(prob.geometry(np.add(x, e))) - oracle(prob.geometry(np.subtract(x, e)))) / (2 * h)
              for e in h * np.eye(2)]
        np.testing.assert_allclose(np.array(grad(x)).reshape(-1), fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))


@pytest.mark.parametrize("block", ["translational", "rotational"])
def test_stiffness_objective_against_the_numpy_stiffness(block):
    mech, samples, prob = _problem({"name": "stiffness", "block": block})
    key = "min_translational" if block == "translational" else "min_rotational"
    for x in X:
        geo = prob.geometry(x)
        f_np, lower = _block_oracle(mech, samples, geo, block)
        # two evaluations of the same K in double precision (SX inverse vs LAPACK): ~1e-14 apart
        assert float(prob.functions["f"](x)) == pytest.approx(f_np, rel=1e-10)
        exact = mech.stiffness_measures(samples, geometry=geo)[key]
        # the stated bound: 1/tr(C_b^8)^(1/8) <= smallest stiffness <= 3^(1/8) times it
        assert np.all(lower <= exact * (1 + 1e-12)) and np.all(exact <= 3 ** (1 / 8) * lower * (1 + 1e-12))
    _check_gradient(prob, lambda geo: _block_oracle(mech, samples, geo, block)[0])


def test_design_stiffness_matrix_is_the_numpy_one():
    """K itself, SX (parakin.design.stiffness) against Mechanism.stiffness at two geometries: 1e-10 relative."""
    import casadi as ca

    from parakin.design.stiffness import stiffness_sx
    from parakin.runtime import artifacts

    mech = parakin.get("prs3")
    g, geo = ca.SX.sym("g", 3), ca.SX.sym("geometry", 3)
    start = mech.default_geometry.as_dict()
    cons = artifacts.casadi_function(mech.key, "pose")(g=g, geometry=geo)["constrained"]
    F = ca.Function("K", [g, geo], [stiffness_sx(mech, g, geo, cons, start)])
    for values in ({"a": 0.25, "b": 0.3, "l3": 0.55}, {"a": 0.2, "b": 0.35, "l3": 0.6}):
        for pose in POINTS:
            K = np.array(F(pose, [values[k] for k in mech.parameters]))
            Kn = mech.stiffness(np.array(pose), geometry=values)
            assert np.abs(K - Kn).max() <= 1e-10 * np.abs(Kn).max()


def test_frequency_objective_against_natural_frequencies():
    mech, samples, prob = _problem({"name": "frequency"})
    for x in X:
        geo = prob.geometry(x)
        f_np, omega_min = _frequency_oracle(mech, samples, geo)
        assert float(prob.functions["f"](x)) == pytest.approx(f_np, rel=1e-10)
        # the bound: 100 Hz / sqrt(value at one sample) <= lowest frequency, within 6^(1/16)
        one = _frequency_oracle(mech, samples[:1], geo)[0]
        f_low = 100.0 / np.sqrt(one)
        assert f_low <= omega_min[0] / (2 * np.pi) * (1 + 1e-12) <= 6 ** (1 / 16) * f_low * (1 + 1e-12)
    _check_gradient(prob, lambda geo: _frequency_oracle(mech, samples, geo)[0])


def test_stroke_objective_against_the_inverse_kinematics():
    mech, samples, prob = _problem({"name": "stroke"})
    for x in X:
        geo = prob.geometry(x)
        f_np, q = _stroke_oracle(mech, samples, geo)
        assert float(prob.functions["f"](x)) == pytest.approx(f_np, rel=1e-10)
        stroke = (q.max(0) - q.min(0)).max()
        # the stated bound, n = 3 samples, m = 3 actuators, t = 1e4 / m
        assert stroke <= 0.01 * f_np <= stroke + (2 * np.log(3) + np.log(3)) / 1e4
    _check_gradient(prob, lambda geo: _stroke_oracle(mech, samples, geo)[0])


def test_mass_objective_is_the_sum_of_the_bodies_masses():
    """The prs3's masses are constants of its description: 60 + 3 x (15 + 5) kg, gradient zero."""
    import casadi as ca

    mech, _, prob = _problem({"name": "mass"})
    pi = mech.inertial_parameters(geometry=prob.geometry(X[0]))
    assert float(prob.functions["f"](X[0])) == pytest.approx(float(np.sum(pi[0::10])), rel=1e-15)
    assert float(np.sum(pi[0::10])) == 120.0
    grad = ca.Function("grad", [prob.nlp["x"]], [ca.gradient(prob.nlp["f"], prob.nlp["x"])])
    assert np.all(np.array(grad(X[0])) == 0.0)


def test_stiffness_objective_refuses_a_variable_in_the_compliance(monkeypatch):
    """The prs3's compliance values are constants; one that used a decision variable is refused by name."""
    from parakin.design import stiffness as ds

    assert ds.compliance_parameters(parakin.get("prs3").spec) == set()
    monkeypatch.setattr(ds, "compliance_parameters", lambda spec: {"l3"})
    monkeypatch.setattr("parakin.design.problem.compliance_parameters", lambda spec: {"l3"})
    with pytest.raises(ValueError, match=r"design: the stiffness objectives .* l3 appears in \[limbs.compliance\]"):
        _problem({"name": "stiffness"})


@pytest.mark.parametrize(("objective", "match"), [
    ({"name": "stiffness", "block": "axial"}, "block must be 'translational' or 'rotational'"),
    ({"name": "stiffness", "k": 3}, "k must be a power of two"),
    ({"name": "frequency", "reference": -1.0}, "reference must be a frequency"),
    ({"name": "stroke", "t": 0.0}, "t must be a sharpness"),
])
def test_bad_objective_options_are_one_line_errors(objective, match):
    with pytest.raises(ValueError, match=match):
        _problem(objective)


def test_pareto_front_of_stiffness_against_condition_number():
    """Condition number against the stiffness objective: f1 rises and f2 falls along the front, no feasible
    point of an 11 x 11 grid beats a front point in both (beyond 1e-9 relative, IPOPT's tolerance), and
    each point's f2 is the NumPy stiffness oracle's value there (1e-10)."""
    import casadi as ca

    from parakin.design.pareto import pareto_front

    mech = parakin.get("prs3")
    spec = design_spec({"variables": {"b": [0.2, 0.4], "l3": [0.45, 0.65]},
                        "task": {"theta": [0.0, 0.3], "psi": [-3.0, 3.0], "z": [0.58, 0.66], "samples": 8},
                        "objectives": [{"name": "condition"}, {"name": "stiffness"}],
                        "constraints": {"reach_margin": 0.05}, "solver": {"starts": 2}})
    samples = np.asarray(task_samples(mech, spec.task))
    prob = build_problem(spec, mech, samples)
    front = pareto_front(prob, spec, 4)
    assert np.all(np.diff(front.f1) >= -1e-9 * front.f1[:-1]) and np.all(np.diff(front.f2) <= 1e-9 * front.f2[:-1])
    assert front.f2[-1] < 0.5 * front.f2[0]  # a real trade-off: the stiff end is twice as stiff (a bound of it)
    for f2, geo in zip(front.f2, front.geometries, strict=True):
        assert f2 == pytest.approx(_block_oracle(mech, samples, geo, "translational")[0], rel=1e-10)
    terms = ca.Function("t", [prob.nlp["x"]], prob.terms)
    u = np.linspace(0, 1, 11)
    for x0 in u:
        for x1 in u:
            g = np.array(prob.functions["g"]([x0, x1])).reshape(-1)
            if not (np.all(g >= prob.lbg) and np.all(g <= prob.ubg)):
                continue
            a, b = (float(v) for v in terms([x0, x1]))
            dominated = (front.f1 > a * (1 + 1e-9)) & (front.f2 > b * (1 + 1e-9))
            assert not dominated.any(), (x0, x1, a, b)
