"""Dimensional synthesis (parakin.design): oracles that do not reuse the code under test.

* the analytic case: at theta = 0 the squared singular values of the 3-PRS's unit-scaled
  J are {3, 3/2, and twice each root of lam^2 - (9/4 + 3t/2) lam + 9/8}, t = rho^2/(1 - rho^2),
  rho = (b - a)/l3 (its Gram matrix is block circulant over the three limbs; derived in
  docs/design.md): the roots' product is fixed and their sum grows with t, so every
  condition number is least at b = a, where cond_2 = sqrt(3 / (3/4)) = 2;
* the objective and its gradient against an independent NumPy evaluation (LAPACK's SVD
  of the unit-scaled J from the 'numpy' jacobian, the Schatten sums written out) and
  central differences of it;
* a brute-force grid of the same NumPy objective brackets the optimum;
* the KKT conditions at the reported optimum with a central-difference constraint Jacobian.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import parakin
from parakin.design import build_problem, design_spec, synthesize
from parakin.design.task import task_samples

pytest.importorskip("casadi")
pytest.importorskip("scipy")

POINTS = [[0.0, 0.0, 0.6]]


def _kappa_numpy(mech, samples, geometry, k=8):
    """kappa_k from LAPACK's singular values of D_r J D_c ('numpy' J): the oracle."""
    J = np.asarray(mech.jacobian(samples, geometry=geometry), float).copy()
    L = geometry[mech.spec.length]
    J[..., 3:] /= L
    J[..., mech.f:, :] /= np.linalg.norm(J[..., mech.f:, :], axis=-1, keepdims=True)
    s2 = np.linalg.svd(J, compute_uv=False) ** 2
    return ((s2 ** k).sum(-1) * (s2 ** -k).sum(-1)) ** (1 / (2 * k))


def _objective_numpy(mech, samples, geometry, p=8.0, k=8):
    return float(np.mean(_kappa_numpy(mech, samples, geometry, k) ** p) ** (1 / p))


def test_analytic_case_b_equals_a_at_theta_zero():
    """One pose at theta = 0: the optimum is b = a (rho = 0) whatever l3, with cond_2 = 2 there."""
    spec = {"variables": {"b": [0.15, 0.40]}, "fixed": {"a": 0.25, "l3": 0.54}, "task": {"points": POINTS},
            "constraints": {"joint_limits": False}, "solver": {"starts": 3}}
    r = synthesize(spec, progress=False)
    # IPOPT's tol 1e-10 on a smooth 1-D objective with curvature O(1) per m^2 (scaled x): b to ~1e-8 m
    assert abs(r.geometry["b"] - 0.25) < 1e-7
    s2 = np.array([3.0, 1.5, 1.5, 1.5, 0.75, 0.75])  # t = 0: 3, 3/2 and the roots 3/2, 3/4 twice each
    kappa = ((s2 ** 8).sum() * (s2 ** -8.0).sum()) ** (1 / 16)
    assert r.best.objective == pytest.approx(kappa, rel=1e-12)  # one sample: the p-mean is kappa itself
    assert r.after.cond_worst == pytest.approx(2.0, rel=1e-12)  # LAPACK's cond_2 at b = a


def test_closed_form_singular_values_at_theta_zero():
    """The singular values the analytic case relies on, at rho != 0, against LAPACK."""
    mech = parakin.get("prs3")
    geo = {"a": 0.25, "b": 0.34, "l3": 0.54}
    J = np.asarray(mech.jacobian(np.array(POINTS[0]), geometry=geo), float).copy()
    J[:, 3:] /= geo["a"]
    J[3:] /= np.linalg.norm(J[3:], axis=1, keepdims=True)
    rho = (geo["b"] - geo["a"]) / geo["l3"]
    t = rho ** 2 / (1 - rho ** 2)
    half = (9 / 4 + 1.5 * t) / 2
    root = math.sqrt(half ** 2 - 9 / 8)
    expect = sorted([3.0, 1.5, half + root, half + root, half - root, half - root])
    np.testing.assert_allclose(sorted(np.linalg.svd(J, compute_uv=False) ** 2), expect, rtol=1e-13)


def _small_problem(n=12, variables=None):
    mech = parakin.get("prs3")
    spec = design_spec({"variables": variables or {"b": [0.2, 0.4], "l3": [0.45, 0.65]},
                        "task": {"theta": [0.0, 0.3], "psi": [-3.0, 3.0], "z": [0.58, 0.66], "samples": n},
                        "constraints": {"reach_margin": 0.05, "condition_max": 30.0}, "solver": {"starts": 4}})
    samples = task_samples(mech, spec.task)
    return mech, spec, samples, build_problem(spec, mech, samples)


def test_objective_and_gradient_against_numpy_and_central_differences():
    mech, _, samples, prob = _small_problem()
    import casadi as ca

    grad = ca.Function("grad", [prob.nlp["x"]], [ca.gradient(prob.nlp["f"], prob.nlp["x"])])
    for x in ([0.3, 0.6], [0.7, 0.2]):
        geometry = prob.geometry(x)
        f_np = _objective_numpy(mech, samples, geometry)
        # two independent evaluations in double precision: the symbolic inverse of M and the SVD
        assert float(prob.functions["f"](x)) == pytest.approx(f_np, rel=1e-11)
        # central differences of the NumPy oracle: truncation h^2 f''' ~ 1e-10, rounding eps/h ~ 1e-11
        h = 1e-5
        fd = []
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            fd.append((_objective_numpy(mech, samples, prob.geometry(np.add(x, e)))
                       - _objective_numpy(mech, samples, prob.geometry(np.subtract(x, e)))) / (2 * h))
        np.testing.assert_allclose(np.array(grad(x)).reshape(-1), fd, rtol=1e-6)


def test_grid_brackets_the_optimum_and_kkt_holds():
    """A 21 x 21 grid of the NumPy objective: none beats the optimum, the best is within a cell."""
    mech, spec, samples, prob = _small_problem()
    from parakin.design.report import kkt_residual
    from parakin.design.solve import distinct, latin_starts, solve_starts

    runs = solve_starts(prob, spec.solver, latin_starts(2, 4, 1))
    best = distinct(runs)[0]
    u = np.linspace(0, 1, 21)
    values = np.full((21, 21), np.inf)
    g_fun = prob.functions["g"]
    for i, x0 in enumerate(u):
        for j, x1 in enumerate(u):
            g = np.array(g_fun([x0, x1])).reshape(-1)
            if np.all(g >= prob.lbg - 1e-12) and np.all(g <= prob.ubg + 1e-12):  # feasible grid points only
                values[i, j] = _objective_numpy(mech, samples, prob.geometry([x0, x1]))
    i, j = np.unravel_index(np.argmin(values), values.shape)
    assert best.objective <= values.min() * (1 + 1e-9)
    assert np.max(np.abs(best.x - [u[i], u[j]])) <= u[1] + 1e-9  # within one grid cell
    stat, comp = kkt_residual(prob, best.x, best.lam_x, best.lam_g)
    assert stat < 1e-6 and comp < 1e-6
    # the same stationarity with a central-difference gradient and Jacobian (h = 1e-6: error ~1e-9)
    h, x = 1e-6, best.x
    cols_f, cols_g = [], []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        cols_f.append((float(prob.functions["f"](x + e)) - float(prob.functions["f"](x - e))) / (2 * h))
        cols_g.append((np.array(g_fun(x + e)) - np.array(g_fun(x - e))).reshape(-1) / (2 * h))
    resid = np.array(cols_f) + np.array(cols_g) @ best.lam_g + best.lam_x
    assert np.max(np.abs(resid)) < 1e-6


def test_report_and_description(tmp_path):
    spec = {"variables": {"b": [0.2, 0.4], "l3": [0.45, 0.65]}, "task": {"points": [[0.0, 0.2, 0.6], [1.0, 0.1, 0.62]]},
            "constraints": {"reach_margin": 0.05}, "solver": {"starts": 2}}
    r = synthesize(spec, progress=False)
    text = r.text()
    assert "KKT residual" in text and "local optima" in text
    out = tmp_path / "opt.toml"
    r.write_description(out)
    from parakin.mechanisms.spec import load_description

    parsed = load_description(out)
    values = {p.name: p.default for p in parsed.parameters}
    for name in ("b", "l3"):
        assert values[name] == pytest.approx(r.geometry[name], rel=1e-15)
    assert values["a"] == 0.25


@pytest.mark.parametrize("bad, message", [
    ({"variables": {}}, "names no parameter"),
    ({"variables": {"b": [0.3, 0.2]}}, "must be below"),
    ({"variables": {"x9": [0.1, 0.2]}}, "not a parameter"),
    ({"variables": {"b": [0.2, 0.3]}, "objective": {"name": "nope"}}, "unknown"),
    ({"variables": {"b": [0.2, 0.3]}, "task": {"samples": 10**9}}, "task samples"),
    ({"variables": {"b": [0.2, 0.3]}, "constraints": {"condition_k": 3}}, "power of two"),
    ({"variables": {"b": [-0.1, 0.3]}}, r"variable b's bound -0.1 is outside its range: b must be a positive"),
    ({"variables": {"b": [0.2, 0.3]}, "fixed": {"a": 0.0}}, r"fixed parameter a's value 0 is outside"),
])
def test_bad_designs_are_one_line_errors(bad, message):
    with pytest.raises(ValueError, match=message):
        synthesize(bad, progress=False)


def _page_blocks(language: str) -> list[str]:
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "design.md").read_text()
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.M | re.S)


def test_the_design_page_example_runs_and_its_file_is_the_same_design(tmp_path, capsys):
    """docs/design.md: the Python blocks run as printed (their asserts hold), and the TOML block is
    the same design as the first, run through the command line (report, description, summary written)."""
    (code, stiffness_code), (toml, objectives) = _page_blocks("python"), _page_blocks("toml")
    exec(compile(stiffness_code, "docs/design.md, the stiffness block", "exec"), {})
    import tomllib

    both = design_spec(tomllib.loads(toml + objectives))  # the second block completes the first
    assert [name for name, _, _ in both.objectives] == ["condition", "force"] and both.trajectory.samples == 100
    scope: dict = {}
    exec(compile(code, "docs/design.md", "exec"), scope)
    spec = tmp_path / "spec.toml"
    spec.write_text(toml)
    from parakin.cli import main

    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--no-plots", "--quiet"]) == 0
    import json

    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    # the same design, the same seeded starts: the same optimum to IPOPT's tolerance
    assert summary["objective"] == pytest.approx(scope["result"].best.objective, rel=1e-9)
    assert (tmp_path / "out" / "prs3_optimal.toml").is_file() and (tmp_path / "out" / "report.txt").is_file()
    assert "KKT residual" in capsys.readouterr().out


def test_cli_refuses_a_bad_design_in_one_line(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[variables]\nb = [0.3, 0.2]\n')
    from parakin.cli import main

    assert main(["design", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("parakin design: error: design: variable b") and not (tmp_path / "out").exists()


def test_differential_evolution_reaches_the_same_objective():
    """SciPy's derivative-free search (no gradient polish) on the same f and g: within 1e-3 relative."""
    from scipy.optimize import NonlinearConstraint, differential_evolution

    mech, spec, samples, prob = _small_problem()
    from parakin.design.solve import distinct, latin_starts, solve_starts

    best = distinct(solve_starts(prob, spec.solver, latin_starts(2, 4, 1)))[0]
    g = prob.functions["g"]
    r = differential_evolution(lambda x: float(prob.functions["f"](x)), [(0.0, 1.0)] * 2, seed=0, tol=1e-10,
                               maxiter=300, polish=False,
                               constraints=NonlinearConstraint(lambda x: np.array(g(x)).reshape(-1), prob.lbg, prob.ubg))
    assert r.fun == pytest.approx(best.objective, rel=1e-3)
    assert best.objective <= r.fun * (1 + 1e-9)  # the gradient-based optimum is not worse


def _force_problem():
    mech = parakin.get("prs3")
    spec = design_spec({"variables": {"b": [0.2, 0.4], "l3": [0.45, 0.65]}, "task": {"points": POINTS},
                        "trajectory": {"samples": 30}, "objective": {"name": "force", "p": 2.0},
                        "constraints": {"reach_margin": 0.05}, "solver": {"starts": 2}})
    return mech, spec, build_problem(spec, mech, task_samples(mech, spec.task))


def test_force_objective_is_the_rms_of_the_inverse_dynamics_and_its_gradient_is_exact():
    """The RMS force against Mechanism.inverse_dynamics ('numpy' backend, the inertia evaluated by
    parakin.dynamics.inertia, not by the design's CasADi inertia), and its gradient against
    central differences of that oracle."""
    import casadi as ca

    from parakin.design.task import trajectory_samples

    mech, spec, prob = _force_problem()
    g, gd, gdd = trajectory_samples(mech, spec.trajectory)

    def oracle(x):
        force = mech.inverse_dynamics(g, gd, gdd, geometry=prob.geometry(x)).force
        return float(np.sqrt(np.mean(force ** 2)))

    grad = ca.Function("grad", [prob.nlp["x"]], [ca.gradient(prob.nlp["f"], prob.nlp["x"])])
    for x in ([0.3, 0.6], [0.8, 0.1]):
        # the same Newton-Euler program on two inertia paths: agreement to rounding
        assert float(prob.functions["f"](x)) == pytest.approx(oracle(x), rel=1e-12)
        h = 1e-5  # central differences: h^2 f''' / 6 ~ 1e-9 relative, rounding 1e-16 / h ~ 1e-11
        fd = [(oracle(np.add(x, e)) - oracle(np.subtract(x, e))) / (2 * h) for e in np.eye(2) * h]
        np.testing.assert_allclose(np.array(grad(x)).reshape(-1), fd, rtol=1e-6)


def test_trajectory_objective_needs_a_trajectory():
    with pytest.raises(ValueError, match="needs a \\[trajectory\\]"):
        design_spec({"variables": {"b": [0.2, 0.4]}, "objective": {"name": "force"}})


def test_pareto_front_is_monotone_and_no_grid_point_dominates_it():
    """Condition number against RMS force: f1 rises and f2 falls along the front, and no feasible point
    of a 15 x 15 grid of the variables beats a front point in both objectives (beyond 1e-9 relative,
    IPOPT's tolerance on a converged point)."""
    import casadi as ca

    from parakin.design.pareto import pareto_front

    mech = parakin.get("prs3")
    spec = design_spec({"variables": {"b": [0.2, 0.4], "l3": [0.45, 0.65]},
                        "task": {"theta": [0.0, 0.3], "psi": [-3.0, 3.0], "z": [0.58, 0.66], "samples": 8},
                        "trajectory": {"samples": 20}, "objectives": [{"name": "condition"}, {"name": "force"}],
                        "constraints": {"reach_margin": 0.05}, "solver": {"starts": 2}})
    prob = build_problem(spec, mech, task_samples(mech, spec.task))
    front = pareto_front(prob, spec, 4)
    assert np.all(np.diff(front.f1) >= -1e-9 * front.f1[:-1]) and np.all(np.diff(front.f2) <= 1e-9 * front.f2[:-1])
    terms = ca.Function("t", [prob.nlp["x"]], prob.terms)
    u = np.linspace(0, 1, 15)
    for x0 in u:
        for x1 in u:
            g = np.array(prob.functions["g"]([x0, x1])).reshape(-1)
            if not (np.all(g >= prob.lbg) and np.all(g <= prob.ubg)):
                continue
            a, b = (float(v) for v in terms([x0, x1]))
            dominated = (front.f1 > a * (1 + 1e-9)) & (front.f2 > b * (1 + 1e-9))
            assert not dominated.any(), (x0, x1, a, b)


def test_jit_compiled_problem_gives_the_same_optimum(tmp_path, monkeypatch):
    """[solver] jit = true: CasADi's C of the same functions: the same optimum to IPOPT's tolerance;
    and nothing of the compilation is left in the user's working folder (CasADi's jit_tmp*.c and
    tmp_casadi_compiler_shell*.o were, before)."""
    from parakin.design import solve as design_solve
    from parakin.runtime import c_build

    monkeypatch.chdir(tmp_path)
    seen = []  # the working folder while each compiled solver is alive (a run stopped then leaves it so)
    real_solver = design_solve._solver

    def solver_and_folder(problem, options):
        solver = real_solver(problem, options)
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        return solver

    monkeypatch.setattr(design_solve, "_solver", solver_and_folder)

    try:
        c_build.find_compiler()
    except Exception:
        pytest.skip("no C compiler")
    spec = {"variables": {"b": [0.15, 0.40]}, "task": {"points": POINTS}, "constraints": {"joint_limits": False},
            "solver": {"starts": 1}}
    plain = synthesize(spec, progress=False)
    compiled = synthesize(dict(spec, solver={"starts": 1, "jit": True}), progress=False)
    # the same arithmetic in C and in CasADi's virtual machine, up to the compiler's reassociation
    assert compiled.best.objective == pytest.approx(plain.best.objective, rel=1e-12)
    assert compiled.geometry["b"] == pytest.approx(plain.geometry["b"], abs=1e-8)
    assert seen and all(names == [] for names in seen), seen
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_starts_on_a_dask_local_cluster_are_the_local_run():
    distributed = pytest.importorskip("distributed")
    spec = {"variables": {"b": [0.2, 0.4], "l3": [0.45, 0.65]}, "task": {"points": [[0.0, 0.2, 0.6], [1.0, 0.1, 0.62]]},
            "constraints": {"reach_margin": 0.05}, "solver": {"starts": 3}}
    local = synthesize(spec, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = synthesize(spec, progress=False, client=client)
    assert len(remote.runs) == len(local.runs)
    for a, b in zip(local.runs, remote.runs, strict=True):  # start for start, the same doubles
        np.testing.assert_array_equal(a.start, b.start)
        np.testing.assert_array_equal(a.x, b.x)
        assert a.objective == b.objective and a.iterations == b.iterations
