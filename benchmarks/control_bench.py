"""Benchmark of the equations of motion and the closed-loop simulation (issue 25): prints, never asserts.

``python benchmarks/control_bench.py [--quick]``:

* the operation counts of the generated equations of motion against the affine-map
  assembly they replace (from MANIFEST.json);
* one bound ``forward_dynamics`` call (``mech.bind('forward_dynamics')``: warm-started
  Newton, J_q, the generated M and h, the solves, one C call through the compiled
  extension) at a Sprint Z3 state, target <= 5 us; against it in the same run the anchors
  of one bound ``inverse_dynamics`` and one bound ``inverse_acceleration`` call;
* the batched API: ``mass_matrix``, ``bias_force``, ``forward_dynamics`` at N = 1e4
  on backend 'c' (per sample);
* one RK4 step (four forward-dynamics stages) in Python; the Sprint Z3 cycle (4.48 s)
  under computed torque at 1 kHz control and 10 kHz RK4, target <= 1 s, with the loop in C
  (per step, target <= 10 us) and in Python (0.2 s of it, scaled); --quick: 0.5 s of the
  C loop, scaled; wall and CPU time;
* the control page's motor-limited run (mismatch 1.1, 2.5 N m) in the C loop against the
  Python loop (0.5 s of it, scaled).

Median of the repeats after a warm-up, one thread.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "PARAKIN_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from parakin.analysis.trajectory import SPRINT_Z3_MOTION  # noqa: E402
from parakin.control.plant import rk4_step  # noqa: E402
from parakin.control.simulation import simulate  # noqa: E402
from parakin.mechanism import get  # noqa: E402
from parakin.runtime.artifacts import manifest  # noqa: E402


def _per_call(fn, n, repeats=5, clock=time.perf_counter):
    fn()
    runs = []
    for _ in range(repeats):
        t = clock()
        for _ in range(n):
            fn()
        runs.append((clock() - t) / n)
    return statistics.median(runs)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    mech = get("prs3")
    tr = SPRINT_Z3_MOTION.sample(np.array([1.0]))
    g, gd, gdd = tr.g[0], tr.g_dot[0], tr.g_ddot[0]
    q, qd = mech.inverse_kinematics(g), mech.inverse_velocity(g, gd)
    F = mech.inverse_dynamics(g, gd, gdd).force
    print("equations of motion and closed-loop simulation (prs3, backend 'c', one thread)")
    ops = manifest(mech.key)["op_counts"]
    ng = len(mech.coordinates)
    print(f"  operations after CSE: equations_of_motion (M, h, M_g, h_g) {ops['equations_of_motion']}, "
          f"mass_matrix {ops['mass_matrix']}; the affine-map assembly they replace: (n_g + 1) x (inverse_dynamics "
          f"{ops['inverse_dynamics']} + inverse_acceleration {ops['inverse_acceleration']}) = "
          f"{(ng + 1) * (ops['inverse_dynamics'] + ops['inverse_acceleration'])}")
    fd = mech.bind("forward_dynamics", g0=g)
    idb = mech.bind("inverse_dynamics")
    iab = mech.bind("inverse_acceleration")
    n = 500 if args.quick else 3000
    for label, clock in (("wall", time.perf_counter), ("CPU", time.process_time)):
        t_fd = _per_call(lambda: fd(q, qd, F), n, clock=clock)
        t_id = _per_call(lambda: idb(g, gd, gdd), n, clock=clock)
        t_ia = _per_call(lambda: iab(g, gd, gdd), n, clock=clock)
        t_ia_cpu = t_ia  # (the CPU figure, the last of the two clocks: the simulation's anchor below)
        print(f"  bound forward_dynamics, one state: {t_fd * 1e6:8.1f} us {label} (target 5 us); bound "
              f"inverse_dynamics {t_id * 1e6:.1f} us, ratio {t_fd / t_id:.1f}; bound inverse_acceleration "
              f"{t_ia * 1e6:.1f} us, ratio {t_fd / t_ia:.1f}")
    t_rk = _per_call(lambda: rk4_step(fd, q, qd, F, 1e-4), n // 4)
    print(f"  one RK4 step in Python (4 stages): {t_rk * 1e6:8.1f} us")
    N = 10**4
    G = np.tile(g, (N, 1)) + np.random.default_rng(0).normal(size=(N, 3)) * [0.1, 0.01, 0.01]
    GD = np.tile(gd, (N, 1))
    for label, call in (("mass_matrix", lambda: mech.mass_matrix(G, backend="c")),
                        ("bias_force", lambda: mech.bias_force(G, GD, backend="c")),
                        ("forward_dynamics", lambda: mech.forward_dynamics(
                            mech.inverse_kinematics(G, backend="c"), np.tile(qd, (N, 1)), np.tile(F, (N, 1)),
                            g0=G, backend="c"))):
        t = _per_call(call, 1, 3)
        print(f"  {label:17s} N = 1e4, per sample: {t / N * 1e6:8.2f} us")
    duration = 0.5 if args.quick else SPRINT_Z3_MOTION.t3
    scale = SPRINT_Z3_MOTION.t3 / duration
    simulate(mech, SPRINT_Z3_MOTION, 0.01)  # bind, compile
    for loop in ("c", "python"):
        if loop == "python":
            duration, scale = 0.2, SPRINT_Z3_MOTION.t3 / 0.2  # (Python: a share of the cycle, scaled)
        cpu, wall = time.process_time(), time.perf_counter()
        sim = simulate(mech, SPRINT_Z3_MOTION, duration, show_progress=False, loop=loop)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        steps = (len(sim.t) - 1) * 10
        scaled = f" (scaled from {duration:g} s)" if scale != 1 else ""
        print(f"  Sprint Z3 cycle, computed torque 1 kHz, RK4 10 kHz, {loop:6s} loop: {wall * scale:6.2f} s wall, "
              f"{cpu * scale:6.2f} s CPU (target 1 s){scaled}; "
              f"per RK4 step with the controller's share {cpu / steps * 1e6:.1f} us CPU, {wall / steps * 1e6:.1f} us "
              f"wall (target 10 us; {cpu / steps / t_ia_cpu:.1f} x the bound inverse_acceleration's CPU); "
              f"peak error {np.abs(sim.q_ref - sim.q).max() * 1e6:.3g} um")
    _motor_limited(mech, args.quick)


def _motor_limited(mech, quick):
    """The control page's run (docs/control.md: --mismatch 1.1 --motor-torque-limit 2.5, the Sprint Z3's
    transmission) in the C loop (the motors' saturation in C) against the Python loop, CPU time."""
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION

    kw = dict(mismatch=1.1, motor_limit=(SPRINT_Z3_TRANSMISSION, 2.5), show_progress=False)
    for loop in ("c", "python"):
        duration = 0.5 if quick or loop == "python" else SPRINT_Z3_MOTION.t3  # (Python: a share, scaled)
        scale = SPRINT_Z3_MOTION.t3 / duration
        cpu, wall = time.process_time(), time.perf_counter()
        sim = simulate(mech, SPRINT_Z3_MOTION, duration, loop=loop, **kw)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        scaled = f" (scaled from {duration:g} s)" if scale != 1 else ""
        print(f"  the control page's run, motor torque limit 2.5 N m, {loop:6s} loop: {wall * scale:6.2f} s wall, "
              f"{cpu * scale:6.2f} s CPU (target 1 s){scaled}; saturated {sim.saturated.mean() * 100:.2f} % of the "
              "actuator-ticks")

if __name__ == "__main__":
    main()
