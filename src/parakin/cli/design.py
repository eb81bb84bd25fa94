"""``parakin design SPEC.toml``: the optimal geometry for a task (gradient-based synthesis).

Writes into ``--out``: ``report.txt`` (before and after, every local optimum, the KKT
residual, the active constraints and their sensitivities), ``summary.json``, the
description with the optimal parameters (``<mechanism>_optimal.toml``) and, unless
``--no-plots``, the objective over the iterations and the condition number at the task
samples before and after; with ``--pareto N`` (a design with two objectives) the Pareto
front's N points (``pareto.csv``: both objectives and the parameters [m]) and its figure.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from parakin import design as synthesis
from parakin.cli._common import (
    UsageError,
    figures,
    folder_option_type,
    max_memory_option,
    quiet_option,
    write_results,
)
from parakin.design.pareto import pareto_front
from parakin.design.report import optimal_description
from parakin.design.spec import MAX_STARTS
from parakin.plots import design as plots


def add_parser(sub):
    p = sub.add_parser("design", help="dimensional synthesis: the optimal geometry for a task workspace",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("spec", type=Path, metavar="SPEC.toml", help="the design file (docs: Design)")
    p.add_argument("--out", type=folder_option_type, default=Path("design"), metavar="DIR",
                   help="output folder (default: design; the files renamed into place together)")
    p.add_argument("--starts", type=int, metavar="N", help="replace the design file's number of starts")
    p.add_argument("--pareto", type=int, metavar="N",
                   help="also the Pareto front of the design's two objectives, N points (pareto.csv, a figure)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    quiet_option(p)
    max_memory_option(p)


def run(args) -> int:
    """parakin design."""
    try:
        spec = synthesis.read_design(args.spec)
        if args.starts is not None:
            if not 1 <= args.starts <= MAX_STARTS:
                raise ValueError(f"--starts must be from 1 to {MAX_STARTS}, got {args.starts}")
            spec = dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, starts=args.starts))
        if args.pareto is not None and len(spec.objectives) != 2:
            raise ValueError(f"--pareto needs a design with two objectives ([[objectives]]), it has "
                             f"{len(spec.objectives)}")
        result = synthesis.synthesize(spec, progress=False if args.quiet else None)
        front = None if args.pareto is None else pareto_front(result.problem, spec, args.pareto,
                                                              False if args.quiet else None)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    text = result.text() + "\n"
    mech = result.mechanism
    files = {"report.txt": text.encode(),
             f"{mech.name}_optimal.toml": optimal_description(mech, result.geometry).encode()}
    if front is not None:
        names = list(result.problem.names)
        rows = [",".join([front.names[0], front.names[1]] + [f"{n} [m]" for n in names])]
        rows += [",".join(repr(float(v)) for v in (a, b, *(geo[n] for n in names)))
                 for a, b, geo in zip(front.f1, front.f2, front.geometries, strict=True)]
        files["pareto.csv"] = ("\n".join(rows) + "\n").encode()
    if not args.no_plots:
        files.update(figures(lambda folder: [plots.objective_history(result, folder),
                                             plots.condition_before_after(result, folder)]
                             + ([] if front is None else [plots.pareto(front, folder)])))
    info = {"mechanism": mech.name, "geometry": result.geometry, "objective": result.best.objective,
            "objective_before": result.before.objective, "local_optima": len(result.optima),
            "starts": len(result.runs), "kkt": list(result.kkt), "seconds": result.seconds,
            "sensitivities": [{"what": w, "bound": b, "per_unit": d} for w, b, d in result.sensitivities()]}
    if result.after.elastics:  # the exact stiffness [N/m, N m/rad] (and frequency [Hz]) a stiffness objective buys
        info["elastics"] = {"before": result.before.elastics, "after": result.after.elastics}
    write_results(args.out, files, info, text)
    return 0
