"""Benchmark of the elastostatic stiffness (issue 24): prints, never asserts.

``python benchmarks/stiffness_bench.py [--quick]``, one thread (``PARAKIN_NUM_THREADS=1``),
the 3-PRS (Sprint Z3, its illustrative compliance) at random poses of the workspace box
(joint limits on, as a user calls it):

* ``Mechanism.stiffness`` on backend 'c' (the generated kernel, derive/stiffness.py) and
  'numpy' (the generated NumPy module) at N = 1e6 (1e5 with ``--quick``), poses/s by wall and
  CPU time; the NumPy model (:mod:`parakin.stiffness.model`, ``np.linalg`` on 6x6 stacks: the
  reference, still used for the load term) at N = 1e4; one pose per call; with ``wrench=``
  (the load term, the model) and its ratio to the linear K;
* a bound single-pose call ``mech.bind('stiffness')(g)`` (the issue's target: <= 5 us) and
  'c' at N = 1e6 (target: >= 2 M poses/s on one core);
* in the same run, the frame finite-element model of tests/_fe_frame.py (PyNite, if
  installed): its time per pose (two solves, Richardson), and the ratios to 'c' and the model.

Median of ``repeats`` runs after a warm-up.  On a machine shared with other jobs the wall
times are the noisy ones: the CPU times count this process only.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ["PARAKIN_NUM_THREADS"] = "1"  # the figure is per core

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _timing import median_wall_cpu  # noqa: E402 (benchmarks/, on sys.path as the script's folder)

from parakin.mechanism import get  # noqa: E402
from parakin.stiffness import evaluate as _model  # noqa: E402


def _poses(mech, n, seed=0):
    rng = np.random.default_rng(seed)
    box = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    lo = np.array([box[c][0] for c in mech.coordinates])
    hi = np.array([box[c][1] for c in mech.coordinates])
    g = lo + (hi - lo) * rng.random((2 * n, len(lo)))
    ok = np.asarray(mech.inverse_kinematics(g, errors="mask").valid)  # inside reach and the limits
    return np.ascontiguousarray(g[ok][:n])


def _model_stiffness(mech, g):
    """K by the NumPy model alone (what ``stiffness`` was before the generated evaluator)."""
    _, _, valid, chunks = _model.elastics(mech, "stiffness", g, None, None, "numpy", "raise", None)
    return _model.stiffness_flat(mech, "stiffness", chunks, valid, mech.default_geometry.as_tuple(), "raise")


def _row(label, n, wall, cpu, extra=""):
    print(f"  {label:40s} {n / wall:15.4g} {n / cpu:14.4g} {cpu / n * 1e6:14.3g}{extra}")


def _bound(mech, g0, repeats):
    f = mech.bind("stiffness")
    calls = 20000
    for _ in range(1000):
        f(g0)
    walls, cpus = [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        for _ in range(calls):
            f(g0)
        walls.append((time.perf_counter() - t) / calls)
        cpus.append((time.process_time() - c) / calls)
    return float(np.median(walls)), float(np.median(cpus))


def main(argv=None) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    mech = get("prs3")
    repeats = 3 if args.quick else 5
    big = 10**5 if args.quick else 10**6
    print("stiffness (3-PRS, Sprint Z3 illustrative compliance), one thread, joint limits checked")
    print(f"  {'':40s} {'poses/s (wall)':>15s} {'poses/s (CPU)':>14s} {'us/pose (CPU)':>14s}")
    g = _poses(mech, big)
    per_pose = {}
    for backend, n in (("c", big), ("numpy", min(big, 10**5))):
        wall, cpu = median_wall_cpu(lambda n=n, b=backend: mech.stiffness(g[:n], backend=b), repeats)
        per_pose[backend] = cpu / n
        _row(f"{backend!r} (generated), N = {n:.0e}", n, wall, cpu,
             "   target >= 2e6 poses/s (CPU)" if backend == "c" else "")
    n = 10**4
    wall, cpu = median_wall_cpu(lambda: _model_stiffness(mech, g[:n]), repeats)
    per_pose["model"] = cpu / n
    _row(f"NumPy model (reference), N = {n:.0e}", n, wall, cpu,
         f"   x{per_pose['model'] / per_pose['c']:.3g} the 'c' time")
    w = [300.0, -200.0, -3000.0, 40.0, -60.0, 25.0]  # the load term under a cutting-size wrench
    wall, cpu = median_wall_cpu(lambda: mech.stiffness(g[:n], wrench=w), repeats)
    _row(f"wrench= (the load term, model), N = {n:.0e}", n, wall, cpu,
         f"   x{cpu / n / per_pose['model']:.3g} the model's linear K")
    wall, cpu = median_wall_cpu(lambda: mech.stiffness(g[0]), repeats)
    _row("one pose per call, 'c'", 1, wall, cpu)
    wall, cpu = _bound(mech, g[0], repeats)
    _row("bound single pose, bind('stiffness')", 1, wall, cpu, "   target <= 5 us")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    try:
        from _fe_frame import fe_stiffness
    except ImportError as exc:
        print(f"  frame FE model not available ({exc}): no FE figure")
        return
    g0 = g[0]
    wall, cpu = median_wall_cpu(lambda: (10 * fe_stiffness(mech, g0, rigid=1e3) - fe_stiffness(mech, g0, rigid=1e2)) / 9, 1)
    _row("frame FE model (PyNite), per pose", 1, wall, cpu)
    print(f"  ratio FE / 'c' (CPU per pose): {cpu / per_pose['c']:.3g}; FE / NumPy model: "
          f"{cpu / per_pose['model']:.3g}")


if __name__ == "__main__":
    main()
