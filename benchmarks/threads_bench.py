"""Throughput against threads, the API against the raw kernel, and the crossover batch size.

``python benchmarks/threads_bench.py [--quick]`` (run by ``make bench``) prints,
for ``prs3.inverse_acceleration`` on backend 'c' (the public API: validation,
status and accuracy screen included):

* samples per second at N = 1e5, 1e6 and 1e7 with threads = 1 and 2: wall
  time, CPU time of the process (all threads), and the wall-clock speed-up;
* the API against the raw kernel (one ctypes call of the generated loop on
  preallocated arrays, no checks) at N = 1e6, one thread, with the default joint
  limits and with ``limits=False``, beside the raw ``limit_check`` kernel (the
  joint-limit work the API's status does in the same call);
* the crossover: the smallest N at which two threads beat one (wall time),
  measured with the chunk minimum lowered so that any N is split.

Best of several runs (the machine is shared: the minimum is the least
disturbed figure); the load average is printed beside.  Prints, never asserts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import samples  # noqa: E402

from parakin import prs3  # noqa: E402
from parakin.runtime import c_build  # noqa: E402
from parakin.runtime import threads as batch_threads


def best(call, repeats):
    """Minimum wall and CPU (process, all threads) time of ``call`` after a warm-up [s]."""
    call()
    wall, cpu = [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        call()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="N up to 1e6, 3 repeats")
    args = parser.parse_args()
    repeats = 3 if args.quick else 7
    sizes = [10**5, 10**6] + ([] if args.quick else [10**7])
    G, GD, GDD = samples(max(sizes), seed=3)
    cores = batch_threads.available_cores()
    print(f"prs3.inverse_acceleration, backend 'c', the public API: samples per second against threads "
          f"({cores} cores available; best of {repeats}; load average {os.getloadavg()[0]:.1f} at the start)")
    print(f"  {'N':>6s} {'threads':>8s} {'wall [ms]':>10s} {'M/s wall':>9s} {'CPU [ms]':>9s} {'M/s/CPU':>8s} "
          f"{'speed-up':>9s}")
    for n in sizes:
        g, gd, gdd = G[:n], GD[:n], GDD[:n]
        ref = prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=1)
        one = None
        for threads in (1, 2):
            assert np.array_equal(prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=threads), ref)
            w, c = best(lambda threads=threads: prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=threads),
                        repeats if n <= 10**6 else max(3, repeats // 2))
            one = one or w
            print(f"  {n:6.0e} {threads:8d} {w * 1e3:10.2f} {n / w / 1e6:9.1f} {c * 1e3:9.2f} {n / c / 1e6:8.1f} "
                  f"{one / w:9.2f}")
    print(f"  (load average {os.getloadavg()[0]:.1f} at the end; bit-identical results for 1 and 2 threads)\n")

    n = 10**6
    g, gd, gdd = G[:n], GD[:n], GDD[:n]
    geo = prs3.SPRINT_Z3.as_tuple()
    inputs = {"g": g, "g_dot": gd, "g_ddot": gdd}
    cargs, _keep, _outs = c_build.c_args("prs3", "inverse_acceleration", inputs, geo, n)
    kernel = c_build.c_function("prs3", "inverse_acceleration").kernel
    wk, ck = best(lambda: kernel(n, *cargs), repeats)
    wa, ca = best(lambda: prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=1), repeats)
    wf, cf = best(lambda: prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=1, limits=False), repeats)
    # the kernel and the limit kernel as two raw calls (what the API's one status call fuses)
    lim = np.ascontiguousarray(prs3.mechanism().default_limit_vector)
    largs, _lkeep, _louts = c_build.c_args("prs3", "limit_check", {"g": g, "limits": lim}, geo, n)
    lkernel = c_build.c_function("prs3", "limit_check").kernel
    wl, cl = best(lambda: lkernel(n, *largs), repeats)
    print("API against the raw kernel at N = 1e6, one thread (kernel: one ctypes call, preallocated outputs;")
    print("  the API with the built-in's joint limits, the default, and with limits=False)")
    for label, w, c in (("raw kernel", wk, ck), ("raw limit_check kernel", wl, cl),
                        ("raw kernel + limit_check", wk + wl, ck + cl), ("API, limits=False", wf, cf),
                        ("API, default limits", wa, ca)):
        print(f"  {label:26s} wall {w * 1e3:6.2f} ms ({n / w / 1e6:5.1f} M/s), CPU {c * 1e3:6.2f} ms "
              f"({n / c / 1e6:5.1f} M/s)")
    print(f"  API / kernel throughput (CPU): {ck / ca:.2f} with the limits (API / both kernels: {(ck + cl) / ca:.2f}), "
          f"{ck / cf:.2f} with limits=False\n")

    print("crossover: smallest N where 2 threads beat 1 (wall; chunk minimum lowered to split any N)")
    saved = batch_threads.MIN_CHUNK
    batch_threads.MIN_CHUNK = 1024
    try:
        row, found = [], None
        for n in (8192, 16384, 32768, 65536, 131072):
            g, gd, gdd = G[:n], GD[:n], GDD[:n]
            w1, _ = best(lambda: prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=1), 3 * repeats)
            w2, _ = best(lambda: prs3.inverse_acceleration(g, gd, gdd, backend="c", threads=2), 3 * repeats)
            row.append(f"N={n}: {w1 / w2:.2f}x")
            if found is None and w2 < 0.9 * w1:
                found = n
        print("  speed-up of 2 threads: " + ", ".join(row))
        print(f"  first N with a gain > 10%: {found}; parakin splits from {2 * saved} samples "
              f"(batch_threads.MIN_CHUNK = {saved} per thread)")
    finally:
        batch_threads.MIN_CHUNK = saved


if __name__ == "__main__":
    main()
