"""Benchmark of the time-optimal retiming (issue 16): prints, never asserts.

``python benchmarks/retime_bench.py`` (or ``figures()`` from another script):

* path coefficients q, q', q'' for 1000 grid points on backend 'c' through the
  public Mechanism API (inverse_kinematics, inverse_velocity,
  inverse_acceleration, validation included); target <= 5 ms;
* the whole ``retime`` of the Sprint Z3 path (one turn of the theta = 40 deg
  precession, the paper's actuator peaks as limits, 1000 grid points, output
  every 1 ms); target <= 50 ms; with toppra's own share (constraint set-up,
  backward controllable sets and forward pass) and the maximum-velocity curve
  (toppra's feasible sets, for the phase-plane figure).

* the jerk-limited retiming of the same path (``retime(..., jerk=J)``: TOPP-RA, the jerk coefficients by
  AD, IPOPT from TOPP-RA's solution) at J = 20 m/s^3 (active) and 1e4 m/s^3 (not active), 1000 grid
  points: the first call (IPOPT's problem built for the grid size, about 1 s) and the median of later
  ones, wall and CPU; target <= 2 s; the TOPP-RA cycle time and solve time of the same run beside it.

Median of ``repeats`` runs after a warm-up, one thread.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from parakin.analysis.retime import GeometricPath, path_coefficients, retime, sprint_z3_path  # noqa: E402
from parakin.mechanism import get  # noqa: E402

LIMITS = {"q_dot_max": 0.236594, "q_ddot_max": 1.62644}  # the paper's timing's actuator peaks


def figures(repeats: int = 30) -> dict:
    """Median timings [ms] and the Sprint Z3 cycle time [s]."""
    mech = get("prs3")
    path = GeometricPath(sprint_z3_path(), 3)
    s = np.linspace(0.0, 1.0, 1000)
    path_coefficients(mech, path, s, backend="c")  # compile / load the kernels
    coef = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        path_coefficients(mech, path, s, backend="c")
        coef.append(time.perf_counter() - t0)
    retime(mech, path, **LIMITS)
    total, parts = [], {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = retime(mech, path, **LIMITS)
        total.append(time.perf_counter() - t0)
        for k, v in r.timings.items():
            parts.setdefault(k, []).append(v)
    med = {k: statistics.median(v) * 1e3 for k, v in parts.items()}
    whole = statistics.median(total) * 1e3
    return {
        "coefficients_1000_c_ms": statistics.median(coef) * 1e3,
        "retime_sprint_z3_ms": whole,
        "toppra_ms": med["toppra"],
        "toppra_share": med["toppra"] / whole,
        "max_velocity_curve_ms": med["max_velocity_curve"],
        "sampling_ms": med["sampling"],
        "cycle_time_s": r.duration,
        "samples": len(r.t),
    }


def jerk_figures(repeats: int = 3, jerks=(20.0, 1e4)) -> list[dict]:
    """Per jerk limit: cycle times [s] (jerk-limited, TOPP-RA), the first and the median later call's
    wall and CPU time [s], IPOPT's iterations and share, TOPP-RA's own solve time [s]."""
    mech = get("prs3")
    path = GeometricPath(sprint_z3_path(order=3), 3)
    out = []
    for jerk in jerks:
        runs = []
        for _ in range(repeats + 1):
            t0, c0 = time.perf_counter(), time.process_time()
            r = retime(mech, path, **LIMITS, jerk=jerk)
            runs.append((time.perf_counter() - t0, time.process_time() - c0, r))
        later = runs[1:]
        out.append({"jerk": jerk, "cycle_time_s": r.duration, "toppra_cycle_time_s": r.toppra_duration,
                    "first_wall_s": runs[0][0], "first_cpu_s": runs[0][1],
                    "wall_s": statistics.median(x[0] for x in later), "cpu_s": statistics.median(x[1] for x in later),
                    "ipopt_s": statistics.median(x[2].timings["ipopt"] for x in later),
                    "toppra_s": statistics.median(x[2].timings["toppra"] for x in later),
                    "iterations": r.ipopt["iterations"], "status": r.ipopt["status"]})
    return out


def main():
    f = figures()
    print(__doc__.split("\n\n")[0])
    rows = [
        ("coefficients q, q', q'' at 1000 grid points, backend 'c'", f["coefficients_1000_c_ms"], "(target <= 5)"),
        ("retime of the Sprint Z3 path (1000 grid points, dt = 1 ms)", f["retime_sprint_z3_ms"], "(target <= 50)"),
        ("  toppra (constraints, controllable sets, forward pass)", f["toppra_ms"],
         f"({100 * f['toppra_share']:.0f} %)"),
        ("  maximum-velocity curve (toppra's feasible sets)", f["max_velocity_curve_ms"], ""),
        (f"  sampling {f['samples']} outputs", f["sampling_ms"], ""),
    ]
    for label, ms, note in rows:
        print(f"{label + ':':62s}{ms:8.2f} ms {note}".rstrip())
    print(f"cycle time {f['cycle_time_s']:.6f} s (the paper's timing: 4.478265 s)")
    print("\njerk-limited retiming of the Sprint Z3 path, 1000 grid points (target <= 2 s a call)")
    for j in jerk_figures():
        print(f"  jerk {j['jerk']:g} m/s^3: cycle {j['cycle_time_s']:.6f} s against TOPP-RA's "
              f"{j['toppra_cycle_time_s']:.6f} s ({100 * (j['cycle_time_s'] / j['toppra_cycle_time_s'] - 1):+.3f} %); "
              f"{j['wall_s']:.2f} s wall, {j['cpu_s']:.2f} s CPU a call (IPOPT {j['ipopt_s']:.2f} s, "
              f"{j['iterations']} iterations, {j['status']}; TOPP-RA {1e3 * j['toppra_s']:.1f} ms); first call "
              f"{j['first_wall_s']:.2f} s wall, {j['first_cpu_s']:.2f} s CPU")


if __name__ == "__main__":
    main()
