"""Fast by default (issue 29): the issue's table rerun, every figure beside its anchor from the same run.

* Per call at N = 1 (CPU time, wall in brackets; best of 5 loops, ``latency.per_call_us``): the
  default backend ('auto'), 'c' and 'numpy' for ``inverse_acceleration``, ``inverse_dynamics``,
  ``forward_kinematics`` and ``forward_motion``; ratio: default / 'c' (1.0: the default is the C
  figure) and each over Pinocchio's anchor (``latency.pinocchio_anchor``, when ``pin`` is installed).
* Bound single-pose calls (``Mechanism.bind``) beside the anchor.
* Small calls (item 5): the ordinary ``forward_kinematics`` and ``forward_motion`` on 'c' and
  ``inverse_acceleration`` on 'numpy' at N = 1, each with its raw kernel of the same run (ratio
  API / kernel).
* Throughput at N = 1e6 on one thread (M samples/s, CPU and wall): the default call with the
  built-in's joint limits, with ``limits=False``, and the raw kernels of the same run (the
  evaluator, ``limit_check`` and the fused programs ``<evaluator>_limited`` that the API runs with
  the limits, through :func:`parakin.runtime.evaluators.evaluate`, no validation) as the anchor:
  ratio API / kernel, for ``inverse_acceleration`` and ``inverse_dynamics``.

``python benchmarks/defaults_bench.py [--quick]`` (run by ``benchmarks/run.py``).  Prints; never asserts.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from latency import per_call_us, pinocchio_anchor

from parakin.mechanism import get
from parakin.runtime import evaluators as ev


def _pose(m):
    g = np.array([0.1, 0.05, 0.665])
    gd, gdd = np.array([0.1, -0.2, 0.05]), np.array([1.0, 0.5, -0.3])
    q = m.inverse_kinematics(g, backend="c")
    return g, gd, gdd, q, m.inverse_velocity(g, gd, backend="c"), m.inverse_acceleration(g, gd, gdd, backend="c")


def single_calls(m, anchor):
    g, gd, gdd, q, qd, qdd = _pose(m)
    calls = {
        "inverse_acceleration": lambda **k: m.inverse_acceleration(g, gd, gdd, **k),
        "inverse_dynamics": lambda **k: m.inverse_dynamics(g, gd, gdd, **k),
        "forward_kinematics": lambda **k: m.forward_kinematics(q, **k),
        "forward_motion": lambda **k: m.forward_motion(q, qd, qdd, **k),
    }
    print(f"\n## N = 1 through the API (us per call: CPU [wall]; default = backend 'auto' = "
          f"{ev.resolve_backend('auto', 'bench')!r} here)")
    print(f"{'call':22s} {'default':>17s} {'c':>17s} {'numpy':>17s} {'default/c':>10s} {'c/anchor':>9s}")
    for name, call in calls.items():
        figs = {b: per_call_us(lambda b=b: call() if b == "default" else call(backend=b), 0.1 if b == "numpy" else 0.2)
                for b in ("default", "c", "numpy")}
        cells = " ".join(f"{c:8.2f} [{w:6.2f}]" for w, c in figs.values())
        print(f"{name:22s} {cells} {figs['default'][1] / figs['c'][1]:10.2f} "
              f"{figs['c'][1] / anchor if anchor else float('nan'):9.1f}")
    print("\n## bound single-pose calls (us per call: CPU [wall]) beside the anchor")
    for name in ("inverse_acceleration", "inverse_dynamics"):
        for kw in ({}, {"limits": False}):
            b = m.bind(name, **kw)
            w, c = per_call_us(lambda b=b: b(g, gd, gdd), 0.2)
            label = name + (" limits=False" if kw else "")
            print(f"{label:36s} {c:8.2f} [{w:6.2f}]  x{c / anchor if anchor else float('nan'):.2f} anchor")


def small_calls(m):
    """Issue 29 item 5: the ordinary forward_kinematics and forward_motion on 'c' and inverse_acceleration
    on 'numpy' at N = 1, each beside its raw kernel in the same run (ratio API / kernel): the packed
    C kernel through its prebuilt ctypes argument (no Python around it), and for NumPy the generated
    functions themselves on one sample (inverse_acceleration and limit_check: NumPy scalars, as the
    API evaluated them before, and Python floats, as it does now)."""
    from parakin.runtime import c_forward

    g, gd, gdd, q, qd, qdd = _pose(m)
    geo = m.default_geometry.as_tuple()
    lim = m.default_limit_vector
    fk = c_forward._Slot(m.key, 1, m.f, len(m.coordinates), len(geo))
    fm = c_forward._MotionSlot(m.key, 1, m.f, len(m.coordinates), len(geo))
    for slot in (fk, fm):
        slot.g0[...], slot.q[...] = m.home_pose, q
        slot.set_options(geo, 1e-12, 40, lim)
    fm.qd[...], fm.qdd[...] = qd, qdd
    fm.params[...] = c_forward.screen_parameters(1e-4, m.characteristic_length(geo))
    mod = ev.numpy_module(m.key)
    rows = [{(Ellipsis, k): v for k, v in enumerate(x.tolist())} for x in (g, gd, gdd)]
    ia_f, lc_f = ev.program(mod.inverse_acceleration), ev.program(mod.limit_check)
    lim_list = lim.tolist()
    pairs = {
        "forward_kinematics 'c'": (lambda: m.forward_kinematics(q, backend="c"), lambda: fk.fn(fk.arg), "packed kernel"),
        "forward_motion 'c'": (lambda: m.forward_motion(q, qd, qdd, backend="c"), lambda: fm.fn(fm.arg), "packed kernel"),
        "inverse_acceleration 'numpy'": (lambda: m.inverse_acceleration(g, gd, gdd, backend="numpy"),
                                         lambda: (mod.inverse_acceleration(g, gd, gdd, geo), mod.limit_check(g, lim, geo)),
                                         "both programs, NumPy scalars"),
        "  (the programs in floats)": (None, lambda: (ia_f(*rows, geo), lc_f(rows[0], lim_list, geo)),
                                       "both programs, Python floats"),
    }
    print("\n## small calls at N = 1 beside their raw kernels (us per call: CPU [wall])")
    for label, (api, raw, what) in pairs.items():
        rw, rc = per_call_us(raw, 0.1)
        if api is None:
            print(f"  {label:34s} {'':17s}  {what}: {rc:8.2f} [{rw:6.2f}]")
            continue
        aw, ac = per_call_us(api, 0.1)
        print(f"  {label:34s} {ac:8.2f} [{aw:6.2f}]  {what}: {rc:8.2f} [{rw:6.2f}]  API / kernel x{ac / rc:.2f}")


def _rate(call, n, repeats):
    """(M/s CPU, M/s wall): the best of ``repeats`` calls after a warm-up."""
    call()
    best_w = best_c = float("inf")
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        call()
        best_w, best_c = min(best_w, time.perf_counter() - t), min(best_c, time.process_time() - c)
    return n / best_c / 1e6, n / best_w / 1e6


def _kernels(m, n, g, gd, gdd):
    """The raw kernels of the same run (no validation, no status): the evaluators, ``limit_check``
    and the fused programs (the evaluator's program, then the margin: derive/fused.py)."""
    geo = m.default_geometry.as_tuple()
    lim = np.ascontiguousarray(m.default_limit_vector)
    dyn = {"wrench_force": np.zeros((n, 3)), "wrench_moment": np.zeros((n, 3)), "inertia": m.inertial_parameters(),
           "gravity": np.array([0.0, 0.0, -9.81])}
    acc = {"g": g, "g_dot": gd, "g_ddot": gdd}
    runs = {"inverse_acceleration": acc, "limit_check": {"g": g, "limits": lim},
            "inverse_acceleration_limited": {**acc, "limits": lim}, "inverse_dynamics": {**acc, **dyn},
            "inverse_dynamics_limited": {**acc, **dyn, "limits": lim}}
    return {f"{name} kernel": (lambda name=name, ins=ins: ev.evaluate(name, ins, geo, n, "c", m.key))
            for name, ins in runs.items() if name in ev.manifest(m.key)["signatures"]}


def throughput(m, n, repeats):
    rng = np.random.default_rng(0)
    g = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0, 0.6, n), rng.uniform(0.55, 0.7, n)])
    gd, gdd = rng.uniform(-1, 1, (n, 3)), rng.uniform(-5, 5, (n, 3))
    api = {
        "inverse_acceleration (default)": lambda: m.inverse_acceleration(g, gd, gdd, threads=1),
        "inverse_acceleration limits=False": lambda: m.inverse_acceleration(g, gd, gdd, limits=False, threads=1),
        "inverse_dynamics (default)": lambda: m.inverse_dynamics(g, gd, gdd, threads=1),
        "inverse_dynamics limits=False": lambda: m.inverse_dynamics(g, gd, gdd, limits=False, threads=1),
    }
    print(f"\n## N = {n:.0e}, one thread: M samples/s (CPU, wall)")
    figs = {label: _rate(call, n, repeats) for label, call in {**_kernels(m, n, g, gd, gdd), **api}.items()}
    for label, (c, w) in figs.items():
        base = label.split()[0].removesuffix("_limited")
        ratio = f"x{c / figs[base + ' kernel'][0]:.2f} the {base} kernel" if label != base + " kernel" \
            and base + " kernel" in figs else ""
        print(f"  {label:36s} {c:7.2f} {w:7.2f}  {ratio}")
    for base in ("inverse_acceleration", "inverse_dynamics"):
        if f"{base}_limited kernel" not in figs:
            continue
        kernel, fused = figs[f"{base} kernel"][0], figs[f"{base}_limited kernel"][0]
        both = 1.0 / (1.0 / kernel + 1.0 / figs["limit_check kernel"][0])
        print(f"  {base}: the two separate kernels ({base}, then limit_check) allow {both:.1f} M/s, the fused "
              f"program runs {fused:.1f} (x{fused / kernel:.2f} the kernel alone); through the API limits on / off: "
              f"{figs[f'{base} (default)'][0] / figs[f'{base} limits=False'][0]:.2f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--throughput-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    m = get("prs3")
    anchor = pinocchio_anchor()
    print(f"# Fast by default (issue 29); load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; anchor: "
          + (f"Pinocchio FK + frame acceleration {anchor:.2f} us CPU" if anchor else "none (pin not installed)"))
    if not args.throughput_only:
        single_calls(m, anchor)
        small_calls(m)
    throughput(m, 10**5 if args.quick else 10**6, 3 if args.quick else 5)


if __name__ == "__main__":
    main()
