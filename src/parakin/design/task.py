"""The task workspace as poses: a box sampled by a Latin hypercube, or the given points."""

from __future__ import annotations

import dataclasses

import numpy as np

from parakin import budget
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, read_trajectory_csv

__all__ = ["BYTES_PER_SAMPLE", "task_samples", "trajectory_samples"]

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


def trajectory_samples(mech, trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The task trajectory's ``(g, g_dot, g_ddot)``, each (n, n_g) [SI], at ``trajectory.samples`` times.

    Parameters
    ----------
    mech : Mechanism
    trajectory : parakin.design.spec.TaskTrajectory

    Returns
    -------
    (ndarray, ndarray, ndarray)
    """
    n = trajectory.samples
    budget.check(n * BYTES_PER_SAMPLE, f"design: {n} trajectory samples", "fewer trajectory samples")
    if trajectory.preset is not None:
        if mech.coordinates != ("psi", "theta", "z"):
            raise ValueError(f"design: the sprint-z3 trajectory moves (psi, theta, z), not {mech.name}'s "
                             f"({', '.join(mech.coordinates)}): give a csv")
        law = SPRINT_Z3_MOTION
        changes = {k: v for k, v in (("theta", trajectory.theta), ("z", trajectory.z)) if v is not None}
        law = dataclasses.replace(law, **changes) if changes else law
        traj = law.sample(np.linspace(0.0, law.t3, n))
        return traj.g, traj.g_dot, traj.g_ddot
    traj = read_trajectory_csv(trajectory.csv, coordinates=mech.coordinates,
                               units=tuple(c.unit for c in mech.spec.pose.coordinates))
    pick = np.unique(np.linspace(0, len(traj.t) - 1, min(n, len(traj.t))).round().astype(int))
    return traj.g[pick], traj.g_dot[pick], traj.g_ddot[pick]
