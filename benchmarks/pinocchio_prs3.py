"""Throughput of the 3-PRS inverse dynamics through Pinocchio (issue 13, item 5 baseline).

The peer-library computation that parakin's generated ``inverse_dynamics`` is
compared against: the Sprint Z3 3-PRS as a Pinocchio tree (free-flyer platform,
three prismatic-revolute limbs) with three CONTACT_3D loop closures at the
spherical joints (model in tests/oracles/pinocchio_prs3.py).  Two figures:

* ``core``: given consistent tree states (q, v, a) (prepared by the end-to-end
  run, untimed here): per sample ``computeJointJacobians``, the constraint
  frames (``RigidConstraintModel.calc``), ``getConstraintsJacobian`` and RNEA;
  then one batched NumPy solve of K^T (lambda, tau) = RNEA (12 x 12 per sample)
  for the actuator forces tau and the constraint forces lambda.  This is "RNEA
  plus the solve for actuator and constraint forces", the part Pinocchio does.
* ``end_to_end``: from the platform motion (g, g_dot, g_ddot) like parakin's
  API: closed-form IK and its AD rates for all samples at once (CasADi ``map``),
  the tree configurations, J_c and one batched inverse of K = [J_c; S] reused
  for the velocity, acceleration and force solves, Pinocchio's constraint drift
  (classical accelerations at a = 0), RNEA.

Fastest honest way available from Python: model, data and buffers built once
and reused; Pinocchio has no batched Python API for these algorithms, so each
Pinocchio step is one pass of binding calls over the samples (~1 us per call)
and every small-matrix operation is batched in NumPy over the chunk; no input
validation or singularity check in the timed code (the workspace samples are
regular, cond(K) < 1e2); single thread.  The figures measure Pinocchio as a
Python user gets it, not its C++ core alone.  Both paths are checked against
each other and against the oracle's validated per-sample computation (untimed).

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

#: Samples per timed pass: bounds the memory of the batched 12 x 12 matrices and states
#: (~0.4 GB for 1e5)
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


def _constraint_jacobians(o: Prs3Pinocchio, Q, K):
    """K[k, :9] = J_c(Q[k]) (Pinocchio), one pass over the samples."""
    model, data = o.model, o.data
    cms, cds = o.constraints, o.constraint_datas
    pairs = list(zip(cms, cds))
    jacobians, constraints_jacobian = pin.computeJointJacobians, pin.getConstraintsJacobian
    for k in range(Q.shape[0]):
        jacobians(model, data, Q[k])
        for cm, cd in pairs:
            cm.calc(model, data, cd)
        K[k, :9] = constraints_jacobian(model, data, cms, cds)


def _rnea(o: Prs3Pinocchio, Q, V, A):
    model, data, rnea = o.model, o.data, pin.rnea
    tau = np.empty((Q.shape[0], model.nv))
    for k in range(Q.shape[0]):
        tau[k] = rnea(model, data, Q[k], V[k], A[k])
    return tau


def _core(o: Prs3Pinocchio, Q, V, A):
    """(lambda, tau) (n, 12) from prepared states: Pinocchio per sample, one batched solve."""
    n, nv = Q.shape[0], o.model.nv
    K = np.empty((n, nv, nv))
    K[:, 9:] = o.S
    _constraint_jacobians(o, Q, K)
    tau = _rnea(o, Q, V, A)
    return np.linalg.solve(np.swapaxes(K, 1, 2), tau[..., None])[..., 0]


def _end_to_end(o: Prs3Pinocchio, g, gd, gdd):
    """(lambda, tau) (n, 12) and the states (Q, V, A) from the platform motion.

    Stages, each one pass over the samples (Pinocchio per sample, NumPy batched):
    closed form and AD rates (CasADi map) -> configurations -> J_c and inv(K) ->
    v -> drift (Pinocchio classical accelerations at a = 0) -> a -> RNEA -> forces.
    """
    model, data = o.model, o.data
    n, nv = g.shape[0], model.nv
    kin = o.kinematics.map(n, "serial")(g.T, gd.T, gdd.T)
    cf = {name: np.asarray(val) for name, val in zip(o.kinematics.name_out(), kin)}
    # map stacks each sample's (3, 3) outputs side by side: (3, 3 n) -> (n, 3, 3)
    s3 = cf["s3"].reshape(3, n, 3).transpose(1, 0, 2)
    Rs = cf["R"].reshape(3, n, 3).transpose(1, 0, 2)
    Q = np.empty((n, model.nq))
    Q[:, 0:3] = cf["r"].T
    quat = pin.Quaternion
    for k in range(n):
        Q[k, 3:7] = quat(Rs[k]).coeffs()
    # rod angles as in Prs3Pinocchio.configuration: s3 = cos(alpha) e_z - sin(alpha) u_i
    Q[:, o.idx_q[:, 0]] = cf["q_a"].T
    Q[:, o.idx_q[:, 1]] = np.arctan2(-np.einsum("nij,ij->ni", s3, np.array(o.u)), s3[:, :, 2])
    K = np.empty((n, nv, nv))
    K[:, 9:] = o.S
    _constraint_jacobians(o, Q, K)
    Kinv = np.linalg.inv(K)  # one inverse for the three solves (cond(K) < 1e2 here)
    rhs = np.zeros((n, nv))
    rhs[:, 9:] = cf["q_a_dot"].T
    V = np.einsum("nij,nj->ni", Kinv, rhs)
    zero = np.zeros(nv)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    acc, fk = pin.getFrameClassicalAcceleration, pin.forwardKinematics
    ends = [(3 * i, o.platform, o.platform_points[i], o.rods[i]) for i in range(3)]
    for k in range(n):
        fk(model, data, Q[k], V[k], zero)
        for j, plat, point, rod in ends:  # -drift: rod end minus platform point
            rhs[k, j : j + 3] = acc(model, data, rod, o.rod_end, lwa).linear - acc(model, data, plat, point, lwa).linear
    rhs[:, 9:] = cf["q_a_ddot"].T
    A = np.einsum("nij,nj->ni", Kinv, rhs)
    return np.einsum("nji,nj->ni", Kinv, _rnea(o, Q, V, A)), (Q, V, A)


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
    w = min(n, 100)  # warm-up (allocations, caches)
    _core(o, *_end_to_end(o, g[:w], gd[:w], gdd[:w])[1])
    wall = cpu = wall2 = cpu2 = 0.0
    for lo in range(0, n, CHUNK):
        sl = slice(lo, min(n, lo + CHUNK))
        c0, t0 = time.process_time(), time.perf_counter()
        out_e2e, states = _end_to_end(o, g[sl], gd[sl], gdd[sl])
        wall2, cpu2 = wall2 + time.perf_counter() - t0, cpu2 + time.process_time() - c0
        c0, t0 = time.process_time(), time.perf_counter()
        out = _core(o, *states)
        wall, cpu = wall + time.perf_counter() - t0, cpu + time.process_time() - c0
        # Both paths solve the same equations: a wrong fast path must not be timed silently.
        if not np.allclose(out, out_e2e, rtol=1e-9, atol=1e-6):
            raise RuntimeError("end-to-end and core Pinocchio results disagree")
        for j in range(min(out.shape[0], 10)):  # ... and they are the validated oracle's computation
            ref = o.inverse_dynamics(g[lo + j], gd[lo + j], gdd[lo + j])
            if not np.allclose(out[j, 9:], ref.force, rtol=1e-10, atol=1e-8):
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
