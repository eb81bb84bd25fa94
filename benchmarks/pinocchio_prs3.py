"""Throughput of the 3-PRS inverse dynamics through Pinocchio (issue 13, item 5 baseline).

The peer-library computation that parakin's generated ``inverse_dynamics`` is
compared against: the Sprint Z3 3-PRS as a Pinocchio tree (free-flyer platform,
three prismatic-revolute limbs) with three CONTACT_3D loop closures at the
spherical joints (model in tests/oracles/pinocchio_prs3.py).  Two figures:

* ``core``: per sample, given a consistent tree state (q, v, a) prepared
  beforehand (by the end-to-end run, untimed here): ``computeJointJacobians``, the constraint frames
  (``RigidConstraintModel.calc``), ``getConstraintsJacobian``, RNEA, and the
  12 x 12 solve K^T (lambda, tau) = RNEA for the actuator forces tau and the
  constraint forces lambda.  This is "RNEA plus the solve for actuator and
  constraint forces", the part Pinocchio itself does.
* ``end_to_end``: from the platform motion (g, g_dot, g_ddot) like parakin's API:
  closed-form IK and its AD rates for all samples at once (CasADi ``map``), then
  per sample the tree configuration, J_c, the velocity and acceleration solves
  with Pinocchio's constraint drift, RNEA and the force solve (one inverse of
  K reused for the three solves); it also stores each state for the core run
  (three row copies, a few percent of its time).

Fastest honest way available from Python: model, data and buffers built once
and reused; no input validation or singularity check in the timed loop (the
workspace samples are regular, cond(K) < 1e2); single thread.  Pinocchio has
no batched Python API for these algorithms, so each sample costs a handful of
binding calls (~1 us each) plus NumPy's small-matrix overhead: the figure
measures Pinocchio as a Python user gets it, not its C++ core alone.

Run ``python benchmarks/pinocchio_prs3.py [N]`` to print the figures; this
module never asserts on timings.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import NamedTuple  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import pinocchio as pin  # noqa: E402
from oracles.pinocchio_prs3 import Prs3Pinocchio  # noqa: E402

__all__ = ["Timing", "workspace_samples", "time_inverse_dynamics"]

#: Samples per timed pass: bounds the memory of the stored states (~60 MB per 1e5)
#: while keeping the per-pass overhead negligible.
CHUNK = 100_000


class Timing(NamedTuple):
    """Throughput [samples/s] and CPU time [s] of one timed run of ``n`` samples."""

    n: int
    samples_per_s: float
    cpu_s: float
    wall_s: float
    end_to_end_samples_per_s: float
    end_to_end_cpu_s: float
    end_to_end_wall_s: float


def workspace_samples(n, seed=0):
    """Random workspace motions: psi in [-pi, pi], theta in [0, 45 deg], z in [0.5, 0.75] m;
    rates in [-1, 1], accelerations in [-5, 5] (SI)."""
    rng = np.random.default_rng(seed)
    g = np.column_stack(
        [rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, 0.7854, n), rng.uniform(0.5, 0.75, n)]
    )
    return g, rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))


def _core(o: Prs3Pinocchio, Q, V, A, out):
    model, data = o.model, o.data
    cms, cds = o.constraints, o.constraint_datas
    pairs = list(zip(cms, cds))
    K = np.vstack([np.zeros((9, model.nv)), o.S])
    solve, jacobians, constraints_jacobian, rnea = (
        np.linalg.solve,
        pin.computeJointJacobians,
        pin.getConstraintsJacobian,
        pin.rnea,
    )
    for k in range(Q.shape[0]):
        q = Q[k]
        jacobians(model, data, q)
        for cm, cd in pairs:
            cm.calc(model, data, cd)
        K[:9] = constraints_jacobian(model, data, cms, cds)
        out[k] = solve(K.T, rnea(model, data, q, V[k], A[k]))


def _end_to_end(o: Prs3Pinocchio, g, gd, gdd, out, Q, V, A):
    model, data = o.model, o.data
    cms, cds = o.constraints, o.constraint_datas
    pairs = list(zip(cms, cds))
    n, nv = g.shape[0], model.nv
    kin = o.kinematics.map(n, "serial")(g.T, gd.T, gdd.T)
    names = o.kinematics.name_out()
    cf = {name: np.asarray(val) for name, val in zip(names, kin)}
    # map stacks each sample's (3, 3) outputs side by side: (3, 3 n)
    s3 = cf["s3"].reshape(3, n, 3).transpose(1, 0, 2)
    Rs = cf["R"].reshape(3, n, 3).transpose(1, 0, 2)
    q_a, q_ad, q_add, r = cf["q_a"].T, cf["q_a_dot"].T, cf["q_a_ddot"].T, cf["r"].T
    K = np.vstack([np.zeros((9, nv)), o.S])
    rhs = np.zeros(nv)
    zero = np.zeros(nv)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    acc = pin.getFrameClassicalAcceleration
    ends = [(o.platform, o.platform_points[i], o.rods[i]) for i in range(3)]
    for k in range(n):
        q = o.configuration(r[k], Rs[k], q_a[k], s3[k])
        pin.computeJointJacobians(model, data, q)
        for cm, cd in pairs:
            cm.calc(model, data, cd)
        K[:9] = pin.getConstraintsJacobian(model, data, cms, cds)
        Kinv = np.linalg.inv(K)
        rhs[:9] = 0.0
        rhs[9:] = q_ad[k]
        v = Kinv @ rhs
        pin.forwardKinematics(model, data, q, v, zero)
        for i, (plat, point, rod) in enumerate(ends):
            rhs[3 * i : 3 * i + 3] = (
                acc(model, data, rod, o.rod_end, lwa).linear - acc(model, data, plat, point, lwa).linear
            )
        rhs[9:] = q_add[k]
        a = Kinv @ rhs
        out[k] = Kinv.T @ pin.rnea(model, data, q, v, a)
        Q[k], V[k], A[k] = q, v, a  # the core's input states


def time_inverse_dynamics(n: int, seed: int = 0) -> Timing:
    """Time Pinocchio's constrained inverse dynamics of the 3-PRS on ``n`` random workspace samples.

    Parameters
    ----------
    n : int
        Number of samples (one timed pass each for ``core`` and ``end_to_end``).
    seed : int
        Seed of the random poses and rates.

    Returns
    -------
    Timing
        ``samples_per_s``, ``cpu_s``, ``wall_s`` of the core (RNEA + constraint
        Jacobian + force solve on prepared states) and the same for the end-to-end
        computation from (g, g_dot, g_ddot).
    """
    if int(n) < 1:
        raise ValueError(f"n must be a positive number of samples, got {n!r}")
    n = int(n)
    o = Prs3Pinocchio()
    o.set_gravity((0.0, 0.0, -9.81))
    g, gd, gdd = workspace_samples(n, seed)
    m = min(n, CHUNK)
    Q, V, A = np.empty((m, o.model.nq)), np.empty((m, o.model.nv)), np.empty((m, o.model.nv))
    out_e2e, out = np.empty((m, o.model.nv)), np.empty((m, o.model.nv))
    w = min(n, 100)  # warm-up (allocations, caches)
    _end_to_end(o, g[:w], gd[:w], gdd[:w], out_e2e, Q, V, A)
    _core(o, Q[:w], V, A, out)
    wall = cpu = wall2 = cpu2 = 0.0
    for lo in range(0, n, CHUNK):
        sl = slice(lo, min(n, lo + CHUNK))
        k = sl.stop - sl.start
        c0, t0 = time.process_time(), time.perf_counter()
        _end_to_end(o, g[sl], gd[sl], gdd[sl], out_e2e, Q, V, A)
        wall2, cpu2 = wall2 + time.perf_counter() - t0, cpu2 + time.process_time() - c0
        c0, t0 = time.process_time(), time.perf_counter()
        _core(o, Q[:k], V, A, out)
        wall, cpu = wall + time.perf_counter() - t0, cpu + time.process_time() - c0
        # Both paths solve the same equations: a wrong fast path must not be timed silently.
        if not np.allclose(out[:k], out_e2e[:k], rtol=1e-9, atol=1e-6):
            raise RuntimeError("end-to-end and core Pinocchio results disagree")
        for j in range(min(k, 10)):  # ... and the fast path is the validated oracle's computation
            ref = o.inverse_dynamics(g[lo + j], gd[lo + j], gdd[lo + j])
            if not np.allclose(out_e2e[j, 9:], ref.force, rtol=1e-10, atol=1e-8):
                raise RuntimeError(f"benchmark path disagrees with the oracle at sample {lo + j}")
    return Timing(n, n / wall, cpu, wall, n / wall2, cpu2, wall2)


def main(argv=None) -> None:
    n = int((argv or sys.argv[1:] or ["100000"])[0])
    t = time_inverse_dynamics(n)
    print(f"Pinocchio {pin.__version__} 3-PRS constrained inverse dynamics, N = {t.n}, one thread")
    rows = [
        ("core (RNEA + J_c + force solve)", t.samples_per_s, t.cpu_s, t.wall_s),
        ("end to end from (g, g_dot, g_ddot)", t.end_to_end_samples_per_s, t.end_to_end_cpu_s, t.end_to_end_wall_s),
    ]
    for name, rate, cpu, wall in rows:
        print(f"  {name:36s} {rate:12,.0f} samples/s (wall)  {t.n / cpu:12,.0f} /s (cpu)  cpu {cpu:.3f} s  wall {wall:.3f} s")


if __name__ == "__main__":
    main()
