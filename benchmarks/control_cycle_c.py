"""One computed-torque control cycle in C, from the standalone library (``parakin export-c``).

A controller reads the actuator positions, solves the platform pose (forward
kinematics, warm-started from the previous cycle's pose), checks the joint
limits and the conditioning, and computes the actuator forces for the desired
motion (inverse dynamics).  This script exports each built-in's library into
a temporary folder, compiles a driver against it with the library's own
Makefile flags (``-std=c99 -O2``) and with the runtime's (``-std=gnu99 -O3 -march=native``),
and times each call along a smooth path around the home pose
(g = home + 0.03 sin(w_k t), w = 2, 3, 5 rad/s, 1 kHz, 10000 cycles), each function
in its own loop over the cycles: CPU time
(``clock()``), best of 5.  Never asserts (performance is read off the figures).

Run alone: ``python benchmarks/control_cycle_c.py``.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

MECHANISMS = ("prs3", "rps3", "tricept", "delta", "exechon")
CYCLES = 10000

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "parakin_@NAME@.h"

#define NG PARAKIN_@UNAME@_NG
#define F PARAKIN_@UNAME@_F

int main(int argc, char **argv)
{
    (void)argc;
    const long n = atol(argv[1]);
    double *q = malloc(sizeof(double) * n * F), *gd = malloc(sizeof(double) * n * NG);
    double *g = malloc(sizeof(double) * n * NG), *gdd = malloc(sizeof(double) * n * NG);
    FILE *fh = fopen(argv[2], "rb");
    if (fread(q, sizeof(double), n * F, fh) != (size_t)(n * F)) return 2;
    if (fread(g, sizeof(double), n * NG, fh) != (size_t)(n * NG)) return 2;
    if (fread(gd, sizeof(double), n * NG, fh) != (size_t)(n * NG)) return 2;
    if (fread(gdd, sizeof(double), n * NG, fh) != (size_t)(n * NG)) return 2;
    fclose(fh);
    const double geometry[] = {@GEO@};
    const double inertia[] = {@INERTIA@};
    const double limits[] = {@LIMITS@};
    const double gravity[3] = {0.0, 0.0, -9.81};
    const double zero[3] = {0.0, 0.0, 0.0};
    double best[4] = {1e30, 1e30, 1e30, 1e30};
    double *pose = malloc(sizeof(double) * n * NG), *margin = malloc(sizeof(double) * n);
    double *cond = malloc(sizeof(double) * n);
    unsigned char *cs = malloc(n);
    long failed = 0, beyond = 0;
    /* each function in its own loop over the cycles (one clock() pair per loop: clock() itself
       costs about as much as a call), each call with n = 1 as in a control loop */
    for (int rep = 0; rep < 5; ++rep) {
        double t[4];
        clock_t c0 = clock();
        failed = 0;
        for (long i = 0; i < n; ++i) {  /* warm start: the previous cycle's pose */
            double res;
            failed += parakin_@NAME@_forward_kinematics_1(q + F * i, i ? pose + NG * (i - 1) : g, geometry, 1e-12, 40,
                                                        pose + NG * i, &res) != 0;
        }
        clock_t c1 = clock();
        for (long i = 0; i < n; ++i) parakin_@NAME@_limit_check_1(pose + NG * i, limits, geometry, margin + i);
        clock_t c2 = clock();
        for (long i = 0; i < n; ++i) parakin_@NAME@_condition(1, pose + NG * i, geometry, geometry[@LENGTH@], cond + i, cs + i);
        clock_t c3 = clock();
        for (long i = 0; i < n; ++i) {
@ID_DECL@
            parakin_@NAME@_inverse_dynamics_1(g + NG * i, gd + NG * i, gdd + NG * i, zero, zero, inertia, gravity,
                                              geometry, @ID_OUT@);
        }
        clock_t c4 = clock();
        t[0] = c1 - c0; t[1] = c2 - c1; t[2] = c3 - c2; t[3] = c4 - c3;
        for (int k = 0; k < 4; ++k) {
            const double us = t[k] / CLOCKS_PER_SEC / n * 1e6;
            if (us < best[k]) best[k] = us;
        }
    }
    beyond = 0;
    for (long i = 0; i < n; ++i) beyond += margin[i] < 0.0;
    printf("%.4f %.4f %.4f %.4f %.4f %ld %ld\n", best[0], best[1], best[2], best[3], best[0] + best[1] + best[2] + best[3], failed, beyond);
    return 0;
}
"""


def _path(mech, n):
    home = dict(mech.spec.pose.home)
    g0 = np.array([home.get(c, 0.0) for c in mech.coordinates])
    t = np.arange(n) * 1e-3
    w = np.array([2.0, 3.0, 5.0])[: len(g0)]
    a = 0.03
    g = g0 + a * np.sin(np.outer(t, w))
    gd = a * w * np.cos(np.outer(t, w))
    gdd = -a * w**2 * np.sin(np.outer(t, w))
    return g, gd, gdd


def figures(flags: list[str], mechanisms=MECHANISMS) -> dict:
    """Per mechanism: CPU us per call of forward kinematics (warm start), limit check, condition
    number, inverse dynamics, and the cycle; Newton failures and samples beyond a limit."""
    from parakin.export.c_library import export_c
    from parakin.mechanism import get
    from parakin.runtime import evaluators as ev
    from parakin.runtime.c_build import find_compiler

    cc = find_compiler()
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in mechanisms:
            mech = get(name)
            folder = Path(tmp, name)
            export_c(mech, folder)
            g, gd, gdd = _path(mech, CYCLES)
            q = mech.inverse_kinematics(g, limits=False)  # the "measured" actuator positions
            lim = np.array(list(mech.limits.values()), dtype=float).reshape(-1)
            geo = mech.default_geometry.as_tuple()
            outs = ev.manifest(mech.key)["signatures"]["inverse_dynamics"]["outputs"]
            decl = "\n".join(f"            double id_{p}[{int(np.prod(s))}];" for p, s in outs)
            src = (DRIVER.replace("@NAME@", name).replace("@UNAME@", name.upper())
                   .replace("@ID_DECL@", decl).replace("@ID_OUT@", ", ".join(f"id_{p}" for p, _ in outs))
                   .replace("@GEO@", ", ".join(repr(float(v)) for v in geo))
                   .replace("@INERTIA@", ", ".join(repr(float(v)) for v in mech.inertial_parameters()))
                   .replace("@LIMITS@", ", ".join(repr(float(v)) for v in lim))
                   .replace("@LENGTH@", str(list(mech.parameters).index(mech.spec.length))))
            (folder / "cycle.c").write_text(src)
            exe = folder / "cycle"
            subprocess.run([cc, *flags, "-D_POSIX_C_SOURCE=199309L", str(folder / "cycle.c"),
                            str(folder / f"parakin_{name}.c"), "-o", str(exe), "-lm"], check=True)
            data = folder / "in.bin"
            data.write_bytes(b"".join(np.ascontiguousarray(x, dtype=np.float64).tobytes() for x in (q, g, gd, gdd)))
            text = subprocess.run([str(exe), str(CYCLES), str(data)], check=True, capture_output=True,
                                  text=True).stdout.split()
            fk, lc, cn, idyn, cycle = (float(x) for x in text[:5])
            out[name] = {"forward_kinematics": fk, "limit_check": lc, "condition": cn, "inverse_dynamics": idyn,
                         "cycle": cycle, "failed": int(text[5]), "beyond": int(text[6])}
    return out


def main() -> None:
    print(f"## One control cycle in C (parakin export-c library; {CYCLES} cycles at 1 kHz along a smooth path, "
          f"best of 5, CPU us per call; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    from parakin.runtime.c_build import C_FLAGS

    # the runtime's flags keep -std=gnu99: ISO -std=c99 turns FMA contraction off (-ffp-contract=off)
    runtime = [f for f in C_FLAGS if f not in ("-fPIC", "-shared")]
    for label, flags in (("-std=c99 -O2 (the library's Makefile)", ["-std=c99", "-O2"]), (" ".join(runtime), runtime)):
        print(f"flags {label}")
        print(f"  {'mechanism':10s} {'FK (warm)':>10s} {'limits':>8s} {'cond':>8s} {'inv. dyn.':>10s} "
              f"{'cycle':>8s}  Newton failures, cycles beyond a limit")
        for name, f in figures(flags).items():
            print(f"  {name:10s} {f['forward_kinematics']:10.3f} {f['limit_check']:8.3f} {f['condition']:8.3f} "
                  f"{f['inverse_dynamics']:10.3f} {f['cycle']:8.3f}  {f['failed']}, {f['beyond']}")


if __name__ == "__main__":
    main()
