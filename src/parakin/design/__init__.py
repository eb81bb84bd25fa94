"""Dimensional synthesis: the geometry that is best for a task, by gradient-based optimization.

The generated CasADi Functions take the geometry as a run-time input, so every objective
and constraint of a synthesis has exact derivatives with respect to the description's
parameters: :func:`synthesize` builds one nonlinear program (:mod:`parakin.design.problem`)
over the task workspace's samples and solves it with IPOPT from a Latin hypercube of starts
(:mod:`parakin.design.solve`), reporting every local optimum, the best, its active
constraints and their multipliers as sensitivities (:mod:`parakin.design.report`).
The objectives are a registry (:data:`parakin.design.objectives.OBJECTIVES`); the design
file is described in :mod:`parakin.design.spec`.  ``parakin design SPEC.toml`` is the
command line.
"""

from __future__ import annotations

import time
from pathlib import Path

from parakin.design.cluster import solve_starts_on_cluster
from parakin.design.objectives import OBJECTIVES, Objective
from parakin.design.problem import Problem, build_problem
from parakin.design.report import DesignResult, evaluate, kkt_residual
from parakin.design.solve import distinct, latin_starts, solve_starts
from parakin.design.spec import DesignSpec, design_spec, read_design
from parakin.design.task import task_samples
from parakin.mechanism import get

__all__ = ["OBJECTIVES", "DesignResult", "DesignSpec", "Objective", "Problem", "build_problem", "design_spec",
           "read_design", "synthesize"]


def synthesize(spec, *, progress: bool | None = None, client=None) -> DesignResult:
    """The optimal geometry for a task: multi-start IPOPT on exact gradients.

    Parameters
    ----------
    spec : DesignSpec, mapping or path
        The synthesis (:mod:`parakin.design.spec`): a checked :class:`DesignSpec`, the
        mapping a design file holds, or a design file's path.
    progress : bool or None
        A progress bar over the starts (None: on a terminal, for runs over a second).
    client : distributed.Client, optional
        Solve the starts on this dask cluster (:mod:`parakin.design.cluster`) instead of
        on the design's threads; the results are the same.

    Returns
    -------
    DesignResult
        Every local optimum, the best, the report (``.text()``), the geometry (``.geometry``).

    Raises
    ------
    ValueError
        A bad design (one line naming what to change), or no start converged.
    """
    t0 = time.perf_counter()
    if isinstance(spec, (str, Path)):
        spec = read_design(spec)
    elif not isinstance(spec, DesignSpec):
        spec = design_spec(spec)
    mech = get(spec.mechanism)
    samples = task_samples(mech, spec.task)
    problem = build_problem(spec, mech, samples)
    starts = latin_starts(len(problem.names), spec.solver.starts, spec.solver.seed)
    if client is not None:
        runs = solve_starts_on_cluster(client, spec, starts)
    else:
        runs = solve_starts(problem, spec.solver, starts, progress)
    optima = distinct(runs)
    if not optima:
        statuses = sorted({r.status for r in runs})
        raise ValueError(f"design: no start converged (IPOPT: {', '.join(statuses)}); loosen the constraints "
                         "(reach_margin, condition_max), widen the variables' bounds or add starts")
    best = optima[0]
    names = [name for name, _, _ in spec.objectives]
    before = evaluate(problem, mech, samples, problem.scaled([mech.default_geometry.as_dict()[n]
                                                              for n in problem.names]), names)
    after = evaluate(problem, mech, samples, best.x, names)
    kkt = kkt_residual(problem, best.x, best.lam_x, best.lam_g)
    return DesignResult(mech, problem, samples, runs, optima, before, after, kkt, time.perf_counter() - t0, spec)
