"""Per-call latency for controllers (issue 15): parakin's ordinary API and bound evaluators
at N = 1, 10, 100 on each backend, the first-compile time of one evaluator in a fresh
cache, and Pinocchio's per-call anchor (forward kinematics + frame acceleration of a
3-joint chain from Python, package ``pin``).  Prints; never asserts.

``python benchmarks/latency.py [--quick]`` (run by ``benchmarks/run.py``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from parakin import prs3

ANCHOR_US = 0.8  # Pinocchio, issue 15 (re-measured below when pin is installed)


def per_call_us(call, seconds=0.3):
    """Median of 5 runs of a loop of calls lasting about ``seconds``, in microseconds per call."""
    call()
    k, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < 0.05:
        call()
        k += 1
    reps = max(10, int(k * seconds / 0.05))
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            call()
        runs.append((time.perf_counter() - t0) / reps)
    return float(np.median(runs)) * 1e6


def pinocchio_anchor():
    """FK + frame classical acceleration of a 3-joint (PRS-like: prismatic, revolute, spherical... here
    3 revolute) serial chain, per call from Python; None without pin."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    model = pin.Model()
    parent = 0
    for k, joint in enumerate((pin.JointModelPZ(), pin.JointModelRY(), pin.JointModelRX())):
        parent = model.addJoint(parent, joint, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("tool", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    data = model.createData()
    q, v, a = np.array([0.1, 0.2, 0.3]), np.array([1.0, 0.5, 0.2]), np.array([0.3, 0.1, 0.2])

    def call():
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacement(model, data, frame)
        return pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)

    return per_call_us(call)


def first_compile_s():
    """Wall time of the first backend='c' inverse_acceleration call in a fresh cache (a new process)."""
    code = ("import time; t = time.perf_counter(); from parakin import prs3; "
            "prs3.inverse_acceleration([0.3, 0.7, 0.645], [1, 0, 0], [0, 0, 0], backend='c'); "
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PARAKIN_CACHE_DIR": tmp},
                              capture_output=True, text=True, check=True)
    return float(proc.stdout.split()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    anchor = pinocchio_anchor()
    ref = anchor if anchor is not None else ANCHOR_US
    print(f"## Per-call latency (one core; anchor: Pinocchio FK + frame acceleration, 3-joint chain, "
          f"{ref:.2f} us{' measured now' if anchor is not None else ' from issue 15 (pin not installed)'})")
    print(f"{'function':22s} {'backend':8s} {'N':>4s} {'API us':>9s} {'x anchor':>9s} {'bound us':>9s} "
          f"{'x anchor':>9s} {'bound M samples/s':>18s}")
    backends = ("c",) if args.quick else ("c", "numpy", "casadi")
    for fn in ("inverse_acceleration", "inverse_dynamics"):
        for backend in backends:
            for n in (1, 10, 100):
                g = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0, 0.6, n), rng.uniform(0.55, 0.7, n)])
                gd, gdd = rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))
                if n == 1:
                    g, gd, gdd = g[0], gd[0], gdd[0]
                api = per_call_us(lambda: getattr(prs3, fn)(g, gd, gdd, backend=backend))
                bound = prs3.bind(fn, () if n == 1 else (n,), backend=backend)
                b = per_call_us(lambda: bound(g, gd, gdd))
                print(f"{fn:22s} {backend:8s} {n:4d} {api:9.2f} {api / ref:9.1f} {b:9.2f} {b / ref:9.1f} "
                      f"{n / b:18.2f}")
    if not args.quick:
        t = first_compile_s()
        print(f"\nfirst backend='c' inverse_acceleration call in a fresh cache (import + compile + call): {t:.1f} s "
              f"(target 5 s: x{t / 5:.2f}; was 18-53 s for all kernels at once)")


if __name__ == "__main__":
    main()
