"""Multi-start IPOPT on a synthesis: Latin hypercube starts, every local optimum, the best.

The problem is not convex, so one run of IPOPT finds one local optimum.  The starts are
a Latin hypercube of the variables' box (seeded: the same starts every run), each solved
independently by its own IPOPT instance (one per thread: a CasADi solver object is not
shared between threads); local optima that agree to :data:`SAME_OPTIMUM` in the scaled
variables are reported once.  IPOPT uses the exact gradient and constraint Jacobian and,
by default, a limited-memory (L-BFGS) Hessian: on a few variables it converges as fast as
the exact Hessian in iterations, and an exact Hessian of the condition number over 1000
samples costs more than the rest of an iteration (``hessian = "exact"`` in [solver]).

``jit = true`` in [solver] compiles the NLP's functions to C first (CasADi's code
generation and the C compiler of backend 'c'): about 10 s of compiling per solver (one per
thread), then every evaluation 15 times faster than CasADi's virtual machine; worth it from
a few hundred task samples on.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from parakin import progress as progress_bars
from parakin.runtime import c_build

__all__ = ["SAME_OPTIMUM", "LocalOptimum", "latin_starts", "solve_start", "solve_starts"]

SAME_OPTIMUM = 1e-4
"""Two local optima whose scaled variables differ by less than this (max norm) are one:
IPOPT's tolerance 1e-10 on the KKT conditions places an optimum far closer than that."""


@dataclass(frozen=True)
class LocalOptimum:
    """One IPOPT run from one start.

    Attributes
    ----------
    start, x : ndarray, (n_vars,)
        The start and the result, scaled variables (see :class:`parakin.design.problem.Problem`).
    objective : float
    status : str
        IPOPT's return status (``Solve_Succeeded``, ...).
    success : bool
    iterations : int
    history : ndarray, (iterations + 1,)
        The objective at every IPOPT iteration.
    lam_x : ndarray, (n_vars,)
        The bounds' multipliers (> 0: upper bound active, < 0: lower), scaled variables.
    lam_g : ndarray, (n_g,)
        The constraint rows' multipliers (same signs).
    seconds : float
        Wall time of this run.
    """

    start: np.ndarray
    x: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    history: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    seconds: float


def latin_starts(n_vars: int, starts: int, seed: int) -> np.ndarray:
    """``starts`` points of a Latin hypercube in [0, 1]^n_vars, (starts, n_vars), seeded."""
    from scipy.stats import qmc

    return qmc.LatinHypercube(d=n_vars, seed=seed).random(starts)


JIT_FLAGS = ["-O1"]
"""C flags of the compiled NLP functions: -O1 compiles the 1000-sample problem in a few
seconds and runs within 10 % of -O3 (the loops are CasADi's straight-line code)."""


_JIT_FOLDER: list[str] = []


def _jit_folder() -> str:
    """One private temporary folder per process for CasADi's JIT files, removed at exit."""
    if not _JIT_FOLDER:
        _JIT_FOLDER.append(tempfile.mkdtemp(prefix="parakin-jit-"))
        atexit.register(shutil.rmtree, _JIT_FOLDER[0], True)
    return _JIT_FOLDER[0]


def _solver(problem, options):
    import casadi as ca

    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": options.tol,
            "ipopt.max_iter": options.max_iter, "error_on_fail": False,
            "ipopt.hessian_approximation": "exact" if options.hessian == "exact" else "limited-memory"}
    if options.jit:
        # f, g, their derivatives as C (CasADi's code generation, compiled once per solver)
        # (CasADi writes its .c, .o and .so into the working folder unless given a directory: the user's
        # folder would collect jit_tmp*.c and tmp_casadi_compiler_shell*.o; a private folder instead)
        opts.update({"jit": True, "compiler": "shell",
                     "jit_options": {"compiler": c_build.find_compiler(), "flags": JIT_FLAGS, "verbose": False,
                                     "directory": _jit_folder() + os.sep},
                     # nlpsol writes its C source into the working folder whatever the directory (CasADi
                     # 3.8) and leaves it there: a name of our own, removed once compiled (below)
                     "jit_name": f"parakin_design_jit_{uuid.uuid4().hex[:12]}"})
    solver = ca.nlpsol("design", "ipopt", problem.nlp, opts)
    if options.jit:
        for leftover in Path.cwd().glob(opts["jit_name"] + "*.c"):
            leftover.unlink(missing_ok=True)
    return solver


WORKING_ROWS = 20
"""Rows per constraint family in IPOPT's working set at first: the ones of smallest slack."""
MAX_ROUNDS = 20


def _working_set(problem, g: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """``keep`` plus, per constraint family, the :data:`WORKING_ROWS` rows of smallest slack at ``g``
    and every violated row."""
    with np.errstate(invalid="ignore"):
        slack = np.minimum(g - problem.lbg, problem.ubg - g)
    keep = keep | ~(slack >= 0)  # violated (or NaN) rows
    for _, rows in problem.families:
        idx = np.arange(len(g))[rows]
        keep[idx[np.argsort(slack[rows], kind="stable")[:WORKING_ROWS]]] = True
    return keep


def solve_start(problem, options, x0, solver=None) -> LocalOptimum:
    """One local optimum from the scaled start ``x0`` (``solver``: a CasADi nlpsol to reuse).

    Constraint generation: IPOPT sees a working set of the per-sample rows (the others get
    infinite bounds, so it drops them from its linear systems); after each solve every row
    is evaluated, the violated ones and the nearest ones join, and IPOPT restarts from the
    last point, until no row is violated.  The result is a KKT point of the whole problem:
    every row holds, and the rows left out are inactive with zero multipliers.  On the
    3-PRS with 1000 samples (13 000 rows) this takes a third of the iterations and a
    quarter of the time of one solve with every row.
    """
    solver = _solver(problem, options) if solver is None else solver
    t0 = time.perf_counter()
    x = np.asarray(x0, float)
    g_all = problem.functions["g"]
    keep = _working_set(problem, np.array(g_all(x)).reshape(-1), np.zeros(len(problem.lbg), bool))
    history, iterations = [], 0
    for _ in range(MAX_ROUNDS):
        r = solver(x0=x, lbx=0.0, ubx=1.0, lbg=np.where(keep, problem.lbg, -np.inf),
                   ubg=np.where(keep, problem.ubg, np.inf))
        stats = solver.stats()
        history += list(stats.get("iterations", {}).get("obj", [float(r["f"])]))
        iterations += int(stats["iter_count"])
        x = np.array(r["x"]).reshape(-1)
        g = np.array(g_all(x)).reshape(-1)
        grown = _working_set(problem, g, keep)
        # rows outside the working set that do not hold (those inside are IPOPT's, to its tolerance)
        with np.errstate(invalid="ignore"):
            violated = ~keep & ~((g >= problem.lbg) & (g <= problem.ubg))
        if not stats["success"] or not violated.any():
            break
        keep = grown
    lam_g = np.where(keep, np.array(r["lam_g"]).reshape(-1), 0.0)
    return LocalOptimum(np.asarray(x0, float), x, float(r["f"]), str(stats["return_status"]),
                        bool(stats["success"]) and not violated.any(), iterations, np.array(history, float),
                        np.array(r["lam_x"]).reshape(-1), lam_g, time.perf_counter() - t0)


def _chunk(problem, options, starts):
    solver = _solver(problem, options)
    return [solve_start(problem, options, x0, solver) for x0 in starts]


def solve_starts(problem, options, starts: np.ndarray, progress=None) -> list:
    """Solve from every start, on ``options.threads`` threads, in the starts' order.

    Returns
    -------
    list of LocalOptimum
    """
    threads = min(options.threads, len(starts))
    bar = progress_bars.bar(len(starts), "design starts", "starts", show=progress)
    try:
        if threads <= 1:
            solver = _solver(problem, options)
            out = []
            for x0 in starts:
                out.append(solve_start(problem, options, x0, solver))
                bar.update(1)
            return out
        parts = [p for p in np.array_split(np.arange(len(starts)), threads) if len(p)]

        def run(idx):
            done = _chunk(problem, options, starts[idx])
            bar.update(len(idx))
            return done

        with ThreadPoolExecutor(threads) as pool:
            return [r for part in pool.map(run, parts) for r in part]
    finally:
        bar.close()


def distinct(optima: list) -> list:
    """The successful local optima, each once (within :data:`SAME_OPTIMUM`), best first."""
    ok = sorted((o for o in optima if o.success), key=lambda o: o.objective)
    out = []
    for o in ok:
        if all(np.max(np.abs(o.x - p.x)) >= SAME_OPTIMUM for p in out):
            out.append(o)
    return out
