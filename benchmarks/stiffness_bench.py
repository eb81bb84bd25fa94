"""Benchmark of the elastostatic stiffness (issue 24): prints, never asserts.

``python benchmarks/stiffness_bench.py [--quick]``:

* ``Mechanism.stiffness`` of the 3-PRS (Sprint Z3, its illustrative compliance) over N
  random poses of the workspace box (NumPy, chunked; joint limits off), poses/s by wall and
  CPU time, and one pose per call (the per-call overhead); the same with ``wrench=`` (the
  load term, :mod:`parakin.stiffness.load_term`) and its ratio to the linear K;
* in the same run, the frame finite-element model of tests/_fe_frame.py (PyNite, if
  installed): its time per pose (two solves, Richardson), and the ratio.

The issue's targets (2 M poses/s on backend 'c', a bound single call <= 5 us) need a
generated stiffness evaluator; this NumPy implementation is the reference they would be
measured against.  Median of ``repeats`` runs after a warm-up, one thread.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _timing import median_wall_cpu  # noqa: E402 (benchmarks/, on sys.path as the script's folder)

from parakin.mechanism import get  # noqa: E402


def _poses(mech, n, seed=0):
    rng = np.random.default_rng(seed)
    box = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    return lo + (hi - lo) * rng.random((n, len(lo)))


def main(argv=None) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    mech = get("prs3")
    repeats = 3 if args.quick else 5
    print("stiffness (3-PRS, Sprint Z3 illustrative compliance), NumPy, one thread")
    print(f"  {'':34s} {'poses/s (wall)':>15s} {'poses/s (CPU)':>14s} {'us/pose (CPU)':>14s}")
    for n in (1, 10**4) + (() if args.quick else (10**5,)):
        g = _poses(mech, n)
        wall, cpu = median_wall_cpu(lambda g=g: mech.stiffness(g, limits=False), repeats)
        print(f"  {f'N = {n}':34s} {n / wall:15.4g} {n / cpu:14.4g} {cpu / n * 1e6:14.3g}")
        per_pose = cpu / n
        w = [300.0, -200.0, -3000.0, 40.0, -60.0, 25.0]  # the load term under a cutting-size wrench
        wall, cpu = median_wall_cpu(lambda g=g: mech.stiffness(g, wrench=w, limits=False), repeats)
        print(f"  {f'N = {n}, wrench= (the load term)':34s} {n / wall:15.4g} {n / cpu:14.4g} "
              f"{cpu / n * 1e6:14.3g}   x{cpu / n / per_pose:.3g} the linear K's")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    try:
        from _fe_frame import fe_stiffness
    except ImportError as exc:
        print(f"  frame FE model not available ({exc}): no FE figure")
        return
    g = _poses(mech, 3, seed=1)
    ok = np.asarray(mech.inverse_kinematics(g, errors="mask").valid)
    g0 = g[ok][0]
    wall, cpu = median_wall_cpu(lambda: (10 * fe_stiffness(mech, g0, rigid=1e3) - fe_stiffness(mech, g0, rigid=1e2)) / 9, 1)
    print(f"  {'frame FE model (PyNite), per pose':34s} {1 / wall:15.4g} {1 / cpu:14.4g} {cpu * 1e6:14.3g}")
    print(f"  ratio FE / parakin (CPU per pose, N = 1e4 or more): {cpu / per_pose:.3g}")


if __name__ == "__main__":
    main()
