"""The task workspace as poses: a box sampled by a Latin hypercube, or the given points."""

from __future__ import annotations

import numpy as np

from parakin import budget

__all__ = ["BYTES_PER_SAMPLE", "task_samples"]

BYTES_PER_SAMPLE = 64 * 1024
"""What one task sample costs in the NLP: the mapped Functions' work vectors, their
forward and reverse sweeps and the constraint Jacobian rows (measured: tens of kB)."""


def task_samples(mech, task) -> np.ndarray:
    """The task poses, (n, n_g) [rad, m]: coordinates missing from the box stay at the home pose.

    Parameters
    ----------
    mech : Mechanism
        The mechanism (its coordinates and home pose).
    task : parakin.design.spec.Task
        The box and sample count (Latin hypercube, ``task.seed``), or the points.

    Returns
    -------
    ndarray, shape (n, n_g)
    """
    names = mech.coordinates
    budget.check(task.samples * BYTES_PER_SAMPLE, f"design: {task.samples} task samples",
                 "fewer task samples ([task] samples)")
    if task.points is not None:
        pts = np.array(task.points, dtype=float) if all(len(p) == len(names) for p in task.points) else None
        if pts is None:
            raise ValueError(f"design: every task point must have {len(names)} coordinates ({', '.join(names)})")
        return pts
    unknown = set(task.ranges) - set(names)
    if unknown:
        raise ValueError(f"design: task names unknown coordinate(s) {', '.join(sorted(unknown))} "
                         f"(coordinates: {', '.join(names)})")
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(names), seed=task.seed).random(task.samples)
    home = mech.home_pose
    lo = np.array([task.ranges.get(n, (home[i], home[i]))[0] for i, n in enumerate(names)])
    hi = np.array([task.ranges.get(n, (home[i], home[i]))[1] for i, n in enumerate(names)])
    return lo + (hi - lo) * u
