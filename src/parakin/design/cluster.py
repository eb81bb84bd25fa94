"""The starts of a synthesis on a dask cluster (``distributed``), for a user who outgrows one machine.

Each task gets the checked design (a small frozen dataclass) and its share of the starts,
builds the same problem on its worker (the mechanism, the seeded task samples, the NLP:
a fraction of a second) and solves them; only the design and the results (NumPy arrays)
cross the network, never a CasADi object.  IPOPT is deterministic, so the results are
the local run's, start for start.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from parakin.design.problem import build_problem
from parakin.design.solve import solve_starts
from parakin.design.task import task_samples
from parakin.mechanism import get

__all__ = ["solve_starts_on_cluster"]


def _chunk(spec, starts: np.ndarray) -> list:
    """On a worker: the problem of ``spec``, solved from ``starts`` (one thread)."""
    mech = get(spec.mechanism)
    problem = build_problem(spec, mech, task_samples(mech, spec.task))
    return solve_starts(problem, spec.solver, starts, progress=False)


def solve_starts_on_cluster(client, spec, starts: np.ndarray, tasks: int | None = None) -> list:
    """Every start solved on the cluster of ``client``, in the starts' order.

    Parameters
    ----------
    client : distributed.Client
        The cluster.
    spec : DesignSpec
        The design (its solver's ``threads`` is ignored: one thread per task).
    starts : ndarray, (n_starts, n_vars)
        Scaled starts (:func:`parakin.design.solve.latin_starts`).
    tasks : int, optional
        How many tasks to cut the starts into (default: one per start).

    Returns
    -------
    list of LocalOptimum
    """
    one_thread = dataclasses.replace(spec, solver=dataclasses.replace(spec.solver, threads=1))
    parts = [p for p in np.array_split(np.arange(len(starts)), tasks or len(starts)) if len(p)]
    futures = client.map(_chunk, [one_thread] * len(parts), [starts[p] for p in parts], pure=False)
    return [r for part in client.gather(futures) for r in part]
