"""Forward kinematics in C: throughput at N = 1e5 and single-pose latency (issue 15 item 2).

``figures()`` exports each mechanism's standalone library (``parakin
export-c``) into a temporary folder, compiles a timing driver against it with
the runtime's flags (-O3 -march=native) and returns what it measured: the
kernel alone, in C, on poses drawn around the home pose (actuator positions
from the inverse kinematics, Newton from the home pose, tol 1e-12), CPU time
(``clock()``, since other load shares the machine) and wall time.  Also the
same batch through Python (``parakin.runtime.c_forward``, ctypes) and the NumPy
reference for the ratio.  Never asserts (performance is read off the figures).

Run alone: ``python benchmarks/forward_c_bench.py``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "parakin_@NAME@.h"

static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }

int main(int argc, char **argv)
{
    (void)argc;
    const long n = atol(argv[1]);
    double *q = malloc(sizeof(double) * n * @F@), *g0 = malloc(sizeof(double) * n * @NG@);
    double *g = malloc(sizeof(double) * n * @NG@), *res = malloc(sizeof(double) * n);
    int *st = malloc(sizeof(int) * n);
    FILE *fh = fopen(argv[2], "rb");
    if (fread(q, sizeof(double), n * @F@, fh) != (size_t)(n * @F@)) return 2;
    if (fread(g0, sizeof(double), n * @NG@, fh) != (size_t)(n * @NG@)) return 2;
    fclose(fh);
    const double geometry[] = {@GEO@};
    double best_cpu = 1e30, best_wall = 1e30;
    long failed = 0;
    for (int rep = 0; rep < 5; ++rep) {
        clock_t c0 = clock(); double w0 = now();
        failed = parakin_@NAME@_forward_kinematics(n, q, g0, geometry, 1e-12, 40, g, res, st);
        double cpu = (double)(clock() - c0) / CLOCKS_PER_SEC, wall = now() - w0;
        if (cpu < best_cpu) best_cpu = cpu;
        if (wall < best_wall) best_wall = wall;
    }
    /* single pose: the same call with n = 1, one sample after another (cache-warm) */
    const long m = n < 20000 ? n : 20000;
    double single = 1e30;
    for (int rep = 0; rep < 5; ++rep) {
        clock_t c0 = clock();
        for (long i = 0; i < m; ++i)
            parakin_@NAME@_forward_kinematics_1(q + @F@ * i, g0 + @NG@ * i, geometry, 1e-12, 40, g + @NG@ * i, res + i);
        double cpu = (double)(clock() - c0) / CLOCKS_PER_SEC / m;
        if (cpu < single) single = cpu;
    }
    printf("%.6g %.6g %.6g %ld\n", n / best_cpu, n / best_wall, single, failed);
    return 0;
}
"""


def _poses(mech, n, seed=0):
    rng = np.random.default_rng(seed)
    home = dict(mech.spec.pose.home)
    g_home = np.array([home.get(c, 0.0) for c in mech.coordinates])
    g = g_home + rng.uniform(-0.15, 0.15, (2 * n, len(g_home)))
    q, ok = mech.inverse_kinematics(g, errors="mask")
    q = np.ascontiguousarray(q[ok][:n])
    return q, np.ascontiguousarray(np.tile(g_home, (len(q), 1)))


def figures(n: int = 100_000, mechanisms=("prs3", "rps3", "tricept", "delta", "exechon")) -> dict:
    """Forward kinematics figures per mechanism.

    Returns
    -------
    dict
        name -> {'c_poses_per_s_cpu', 'c_poses_per_s_wall', 'c_single_us' (one pose, C,
        CPU time), 'python_c_poses_per_s' (parakin.runtime.c_forward through ctypes, wall),
        'numpy_poses_per_s' (Mechanism.forward_kinematics, wall, on 2000 poses), 'n',
        'failed'}.
    """
    from parakin.export.c_library import export_c
    from parakin.mechanism import get
    from parakin.runtime import c_forward as forward_c
    from parakin.runtime.c_build import C_FLAGS, find_compiler

    cc = find_compiler()
    # the runtime's flags exactly (-std=gnu99 among them: its FMA contraction; under -std=c99 gcc
    # contracts nothing, and the kernels ran ~20% slower than the library backend 'c' loads)
    flags = [f for f in C_FLAGS if f not in ("-fPIC", "-shared")]
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in mechanisms:
            mech = get(name)
            folder = Path(tmp, name)
            export_c(mech, folder)
            geo = ", ".join(repr(float(v)) for v in mech.default_geometry.as_tuple())
            src = (DRIVER.replace("@NAME@", name).replace("@F@", str(mech.f))
                   .replace("@NG@", str(len(mech.coordinates))).replace("@GEO@", geo))
            (folder / "bench.c").write_text(src)
            exe = folder / "bench"
            subprocess.run([cc, *flags, "-D_POSIX_C_SOURCE=199309L", str(folder / "bench.c"),
                            str(folder / f"parakin_{name}.c"), "-o", str(exe), "-lm"], check=True)
            q, g0 = _poses(mech, n)
            data = folder / "in.bin"
            data.write_bytes(q.tobytes() + g0.tobytes())
            text = subprocess.run([str(exe), str(len(q)), str(data)], check=True, capture_output=True,
                                  text=True).stdout.split()
            cpu, wall, single, failed = float(text[0]), float(text[1]), float(text[2]), int(text[3])
            geo_t = mech.default_geometry.as_tuple()
            forward_c.forward_kinematics(mech.key, q[:10], g0[:10], geo_t, 1e-12, 40)
            t = time.perf_counter()
            forward_c.forward_kinematics(mech.key, q, g0, geo_t, 1e-12, 40)
            py_c = len(q) / (time.perf_counter() - t)
            k = min(2000, len(q))
            t = time.perf_counter()
            mech.forward_kinematics(q[:k], errors="mask")
            ref = k / (time.perf_counter() - t)
            out[name] = {"n": len(q), "c_poses_per_s_cpu": cpu, "c_poses_per_s_wall": wall,
                         "c_single_us": single * 1e6, "python_c_poses_per_s": py_c, "numpy_poses_per_s": ref,
                         "failed": failed}
    return out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    for name, f in figures(n).items():
        print(f"{name:8s} N = {f['n']}: C kernel {f['c_poses_per_s_cpu'] / 1e6:.2f} M poses/s (CPU time; wall "
              f"{f['c_poses_per_s_wall'] / 1e6:.2f}), one pose {f['c_single_us']:.2f} us in C; through Python "
              f"{f['python_c_poses_per_s'] / 1e6:.2f} M/s; NumPy reference {f['numpy_poses_per_s'] / 1e3:.1f} k/s "
              f"({f['c_poses_per_s_cpu'] / f['numpy_poses_per_s']:.0f}x); {f['failed']} not converged")


if __name__ == "__main__":
    main()
