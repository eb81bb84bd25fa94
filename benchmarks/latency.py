"""Per-call latency for controllers (issue 15): parakin's ordinary API and bound evaluators
at N = 1, 10, 100 on each backend, forward kinematics and forward motion of the five
built-ins (bound single pose, the ordinary API at N = 1, and the C kernel's throughput at
N = 1e5 from benchmarks/forward_c_bench.py),
the first-compile time of one evaluator in a fresh cache, and Pinocchio's per-call anchor
(forward kinematics + frame acceleration of a 3-joint chain from Python, package ``pin``),
every per-call figure with its ratio to the anchor.  CPU time (``time.process_time``) beside
wall time, and the load average, since other work shares the machine.  Prints; never asserts.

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
    """Best of 5 runs of a loop of calls lasting about ``seconds`` each, in microseconds per call:
    (wall, CPU); the best, not the median, since other load only ever adds time."""
    call()
    k, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < 0.05:
        call()
        k += 1
    reps = max(10, int(k * seconds / 0.05))
    wall, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(reps):
            call()
        wall.append((time.perf_counter() - t0) / reps)
        cpu.append((time.process_time() - c0) / reps)
    return min(wall) * 1e6, min(cpu) * 1e6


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

    return per_call_us(call)[1]  # CPU time


def first_compile_s():
    """Wall time of the first backend='c' inverse_acceleration call in a fresh cache (a new process)."""
    code = ("import time; t = time.perf_counter(); from parakin import prs3; "
            "prs3.inverse_acceleration([0.3, 0.7, 0.645], [1, 0, 0], [0, 0, 0], backend='c'); "
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PARAKIN_CACHE_DIR": tmp},
                              capture_output=True, text=True, check=True)
    return float(proc.stdout.split()[-1])


def forward_section(ref, quick):
    """Forward kinematics and forward motion: the bound single-pose calls and the ordinary API at
    N = 1 (a pose near the home pose, Newton from the home pose or warm started), and the C
    kernel's throughput."""
    import forward_c_bench

    from parakin.mechanism import get

    print("\n## Forward kinematics and forward motion (Newton in C; a pose near home, solved from the home pose)")
    print(f"{'mechanism':10s} {'call':40s} {'wall us':>9s} {'CPU us':>9s} {'x anchor':>9s}")
    names = ("prs3",) if quick else ("prs3", "rps3", "tricept", "delta", "exechon")
    for name in names:
        m = get(name)
        home = dict(m.spec.pose.home)
        g_home = np.array([home.get(c, 0.0) for c in m.coordinates])
        g = g_home + np.array([0.1, 0.05, 0.02]) * (0.5 if name == "delta" else 1.0)  # (the Delta's box is small)
        q = m.inverse_kinematics(g)
        qd, qdd = m.inverse_velocity(g, [0.1, -0.2, 0.05]), m.inverse_acceleration(g, [0.1, -0.2, 0.05], [1.0, 0.5, -0.3])
        bound = m.bind("forward_kinematics")
        motion = m.bind("forward_motion")
        rows = [("FK bound, from home", lambda: bound(q)),
                ("FK bound, warm start (last pose + 1e-4)", lambda: bound(q, g + 1e-4)),
                ("FK API backend='c', N = 1", lambda: m.forward_kinematics(q, backend="c")),
                ("FK API backend='numpy', N = 1", lambda: m.forward_kinematics(q)),
                ("motion bound, from home", lambda: motion(q, qd, qdd)),
                ("motion bound, warm start", lambda: motion(q, qd, qdd, g + 1e-4)),
                ("motion API backend='c', N = 1", lambda: m.forward_motion(q, qd, qdd, backend="c")),
                ("motion API backend='numpy', N = 1", lambda: m.forward_motion(q, qd, qdd))]
        for label, call in rows:
            wall, cpu = per_call_us(call, 0.1 if "numpy" in label else 0.3)
            print(f"{name:10s} {label:40s} {wall:9.2f} {cpu:9.2f} {cpu / ref:9.1f}")
    n = 20_000 if quick else 100_000
    print(f"\nC kernel throughput at N = {n} (benchmarks/forward_c_bench.py; poses within 0.15 of home, Newton "
          "from home, tol 1e-12):")
    for name, f in forward_c_bench.figures(n, names).items():
        print(f"  {name:8s} {f['c_poses_per_s_cpu'] / 1e6:.2f} M poses/s per core (CPU time; wall "
              f"{f['c_poses_per_s_wall'] / 1e6:.2f}; target 2), one pose {f['c_single_us']:.2f} us in C "
              f"(x{f['c_single_us'] / ref:.1f} anchor); through Python {f['python_c_poses_per_s'] / 1e6:.2f} M/s; "
              f"NumPy reference {f['numpy_poses_per_s'] / 1e3:.1f} k/s ({f['c_poses_per_s_cpu'] / f['numpy_poses_per_s']:.0f}x); "
              f"{f['failed']} not converged")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    anchor = pinocchio_anchor()
    ref = anchor if anchor is not None else ANCHOR_US
    print(f"## Per-call latency (one core; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"anchor: Pinocchio FK + frame acceleration, 3-joint chain, {ref:.2f} us CPU"
          f"{' measured now' if anchor is not None else ' from issue 15 (pin not installed)'})")
    print("(CPU time per call; wall time in brackets; ratios: CPU time / anchor; 'no lim': limits=False,")
    print(" backend 'c' only; the others: the built-in's example joint limits, the default)")
    print(f"{'function':22s} {'backend':8s} {'N':>4s} {'API us':>17s} {'x anchor':>9s} {'no lim':>7s} "
          f"{'bound us':>17s} {'x anchor':>9s} {'no lim':>7s} {'API M/s':>8s} {'bound M/s':>9s}")
    backends = ("c",) if args.quick else ("c", "numpy", "casadi")
    for fn in ("inverse_acceleration", "inverse_dynamics"):
        for backend in backends:
            for n in (1, 10, 100):
                g = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0, 0.6, n), rng.uniform(0.55, 0.7, n)])
                gd, gdd = rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))
                if n == 1:
                    g, gd, gdd = g[0], gd[0], gdd[0]
                secs = 0.3 if backend == "c" else 0.1
                api_w, api = per_call_us(lambda: getattr(prs3, fn)(g, gd, gdd, backend=backend), secs)
                bound = prs3.bind(fn, () if n == 1 else (n,), backend=backend)
                b_w, b = per_call_us(lambda: bound(g, gd, gdd), secs)
                nolim = bnolim = ""
                if backend == "c":
                    nolim = f"{per_call_us(lambda: getattr(prs3, fn)(g, gd, gdd, backend=backend, limits=False), secs)[1]:7.2f}"
                    free = prs3.bind(fn, () if n == 1 else (n,), backend=backend, limits=False)
                    bnolim = f"{per_call_us(lambda: free(g, gd, gdd), secs)[1]:7.2f}"
                print(f"{fn:22s} {backend:8s} {n:4d} {api:8.2f} [{api_w:6.2f}] {api / ref:9.1f} {nolim:>7s} "
                      f"{b:8.2f} [{b_w:6.2f}] {b / ref:9.1f} {bnolim:>7s} {n / api:8.2f} {n / b:9.2f}")
    forward_section(ref, args.quick)
    if not args.quick:
        t = first_compile_s()
        print(f"\nfirst backend='c' inverse_acceleration call in a fresh cache (import + compile + call): {t:.1f} s "
              f"wall (target 5 s: x{t / 5:.2f}; was 18-53 s for all kernels at once)")


if __name__ == "__main__":
    main()
