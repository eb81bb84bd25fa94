"""Benchmark of the dimensional synthesis (issue 27): prints, never asserts.

``python benchmarks/design_bench.py [--quick]``: the 3-PRS with a, b and l3 free, the smooth
worst condition number (power mean p = 8 of kappa_8) over 1000 Latin hypercube samples of the
task box, reach, stroke, joint-limit and condition constraints; IPOPT from Latin hypercube
starts, its NLP compiled to C (``jit``; target: at most 30 s on one core, compiling included), then SciPy's ``differential_evolution`` on the
same objective and constraints (the same CasADi Functions, so only the search differs; no
gradient polish), its objective, evaluations and time, and the ratios; then the same design for
the stiffness objective on 200 samples.  CPU and wall time.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from parakin.design import synthesize  # noqa: E402

SPEC = {"mechanism": "prs3", "variables": {"a": [0.20, 0.30], "b": [0.20, 0.40], "l3": [0.45, 0.65]},
        "task": {"psi": [-3.14159, 3.14159], "theta": [0.0, 0.3], "z": [0.55, 0.70], "samples": 1000},
        "constraints": {"reach_margin": 0.05, "condition_max": 30.0}, "solver": {"starts": 4, "jit": True}}


def differential_evolution(problem, seed=0, maxiter=200):
    """SciPy's derivative-free search on the problem's own f and g (scaled variables), compiled to C
    like IPOPT's (so that only the search differs)."""
    import casadi as ca
    from scipy.optimize import NonlinearConstraint
    from scipy.optimize import differential_evolution as de

    from parakin.design.solve import JIT_FLAGS
    from parakin.runtime import c_build

    x = problem.nlp["x"]
    jit = {"jit": True, "compiler": "shell",
           "jit_options": {"compiler": c_build.find_compiler(), "flags": JIT_FLAGS, "verbose": False}}
    f = ca.Function("f", [x], [problem.nlp["f"]], jit)
    g = ca.Function("g", [x], [problem.nlp["g"]], jit)
    count = [0]

    def fun(x):
        count[0] += 1
        return float(f(x))

    cons = NonlinearConstraint(lambda x: np.array(g(x)).reshape(-1), problem.lbg, problem.ubg)
    t0, c0 = time.perf_counter(), time.process_time()
    r = de(fun, [(0.0, 1.0)] * len(problem.names), constraints=cons, seed=seed, tol=1e-8, atol=0,
           maxiter=maxiter, polish=False)
    return r, count[0], time.perf_counter() - t0, time.process_time() - c0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="200 samples instead of 1000")
    args = parser.parse_args()
    spec = dict(SPEC, task=dict(SPEC["task"], samples=200 if args.quick else 1000))
    n = spec["task"]["samples"]
    t0, c0 = time.perf_counter(), time.process_time()
    res = synthesize(spec, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    evals = sum(r.iterations + 1 for r in res.runs)
    print(f"design prs3, 3 parameters (a, b, l3), {n} task samples, {len(res.runs)} IPOPT starts (target <= 30 s):")
    print(f"  IPOPT  objective {res.best.objective:.10g}  {wall:7.2f} s wall, {cpu:7.2f} s CPU, "
          f"{evals} iterations in all; KKT {res.kkt[0]:.1e}/{res.kkt[1]:.1e}")
    per_start = [r.seconds for r in res.runs]
    print(f"         IPOPT per start {np.mean(per_start):.2f} s wall (min {min(per_start):.2f}); the rest is "
          f"building and compiling the NLP to C ({wall - sum(per_start):.1f} s wall; gcc's CPU is not in the CPU column)")
    print("         geometry [mm]: " + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in res.geometry.items()))
    r, count, dwall, dcpu = differential_evolution(res.problem)
    rel = abs(r.fun - res.best.objective) / res.best.objective
    print(f"  DE     objective {r.fun:.10g}  {dwall:7.2f} s wall, {dcpu:7.2f} s CPU, {count} objective "
          f"evaluations (+ as many of the constraints), relative difference {rel:.1e}")
    print(f"  ratio DE / IPOPT: {dwall / wall:.1f} x wall, {dcpu / cpu:.1f} x CPU, {count / evals:.1f} x evaluations")
    stiffness_synthesis(100 if args.quick else 200)


def stiffness_synthesis(n: int) -> None:
    """The same three-parameter design with the stiffness objective (the smallest translational
    stiffness's smooth bound, K in CasADi SX over every sample at every iteration), compiled to C."""
    spec = dict(SPEC, task=dict(SPEC["task"], samples=n), objective={"name": "stiffness"})
    t0, c0 = time.perf_counter(), time.process_time()
    res = synthesize(spec, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    bound = 1e7 / res.best.objective
    print(f"design prs3 for stiffness, {n} task samples, {len(res.runs)} IPOPT starts: {wall:7.2f} s wall, "
          f"{cpu:7.2f} s CPU (gcc's not counted); smallest translational stiffness >= {bound:.4g} N/m "
          f"(smooth bound); KKT {res.kkt[0]:.1e}/{res.kkt[1]:.1e}")
    print("         geometry [mm]: " + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in res.geometry.items()))


if __name__ == "__main__":
    main()
