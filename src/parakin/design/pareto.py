"""The Pareto front of two objectives, by the epsilon-constraint method.

The two ends are the two single-objective optima (objective 1 alone, then objective 2
alone); between them, ``min f1 subject to f2 <= eps`` for ``points - 2`` values of eps
evenly between f2's values at the ends, each a multi-start IPOPT run of the same problem
with one more row.  Unlike a weighted sum this also finds the points of a front that is
not convex.  The points are independent once the ends are known: they run one after
the other here, each on the design's ``threads``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from parakin.design.problem import Problem
from parakin.design.solve import distinct, latin_starts, solve_starts

__all__ = ["ParetoFront", "pareto_front"]


@dataclass(frozen=True)
class ParetoFront:
    """Points of the front, from objective 1's optimum to objective 2's.

    Attributes
    ----------
    names : (str, str)
        The two objectives.
    f1, f2 : ndarray, (points,)
        Their values (unweighted) at each point.
    geometries : list of dict
        The parameter values [m or rad] of each point.
    """

    names: tuple
    f1: np.ndarray
    f2: np.ndarray
    geometries: list


def _with(problem: Problem, f, extra=None, bound=math.inf) -> Problem:
    import casadi as ca

    x = problem.nlp["x"]
    g, lbg, ubg = problem.nlp["g"], problem.lbg, problem.ubg
    families = list(problem.families)
    if extra is not None:
        g = ca.vertcat(g, extra)
        lbg, ubg = np.append(lbg, -math.inf), np.append(ubg, bound)
        families.append(("objective 2 bound (epsilon)", slice(len(problem.lbg), len(problem.lbg) + 1)))
    return dataclasses.replace(problem, nlp={"x": x, "f": f, "g": g}, lbg=lbg, ubg=ubg, families=families,
                               functions={"f": ca.Function("f", [x], [f]), "g": ca.Function("g", [x], [g])})


def pareto_front(problem: Problem, spec, points: int = 5, progress=None) -> ParetoFront:
    """The front of the design's two objectives (its weights are ignored: each term is divided by its own).

    Parameters
    ----------
    problem : Problem
        :func:`parakin.design.problem.build_problem` of a design with two objectives.
    spec : DesignSpec
        The design (its solver settings and objectives).
    points : int
        Points of the front, the two ends included (>= 2).

    Returns
    -------
    ParetoFront
    """
    import casadi as ca

    if len(problem.terms) != 2:
        raise ValueError(f"design: a Pareto front needs exactly two objectives, the design has {len(problem.terms)}")
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 100:
        raise ValueError(f"design: a Pareto front needs 2 to 100 points, got {points!r}")
    weights = [w if w > 0 else 1.0 for _, w, _ in spec.objectives]
    t1, t2 = (problem.terms[i] / weights[i] for i in range(2))
    value = ca.Function("terms", [problem.nlp["x"]], [t1, t2])
    starts = latin_starts(len(problem.names), spec.solver.starts, spec.solver.seed)

    def solve(p: Problem):
        found = distinct(solve_starts(p, spec.solver, starts, progress))
        if not found:
            raise ValueError("design: no start converged at a point of the Pareto front; add starts or widen bounds")
        return found[0].x

    ends = [solve(_with(problem, t1)), solve(_with(problem, t2))]
    f2_lo, f2_hi = float(value(ends[1])[1]), float(value(ends[0])[1])
    xs = [ends[0]]
    for eps in np.linspace(f2_hi, f2_lo, points)[1:-1]:
        xs.append(solve(_with(problem, t1, t2, float(eps))))
    xs.append(ends[1])
    vals = np.array([[float(v) for v in value(x)] for x in xs])
    names = tuple(name for name, _, _ in spec.objectives)
    return ParetoFront(names, vals[:, 0], vals[:, 1], [problem.geometry(x) for x in xs])
