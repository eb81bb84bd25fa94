"""Workspace-map throughput: ``parakin.workspace.workspace_map`` over the Sprint Z3 box.

Prints wall and CPU time for 1e7 poses (216^3 grid cells; ``--quick``: 1e6,
100^3) on one thread with backend 'c', for three sets of quantities: the
status codes with the singularity measures, plus the capability figures,
plus the condition number (an exact 6x6 SVD per pose in NumPy).  Never
asserts (the machine is shared)."""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

from parakin import workspace as ws  # noqa: E402

SETS = {
    "status, transmission, pivot ratio": ("transmission", "pivot_ratio"),
    "  + capability (4 figures)": ("transmission", "pivot_ratio") + ws.CAPABILITY,
    "  + condition number": ws.KINEMATIC + ws.CAPABILITY,
}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="1e6 poses instead of 1e7")
    args = parser.parse_args()
    res = 100 if args.quick else 216
    n = res**3
    ws.workspace_map("prs3", resolution=4)  # compile/load the kernels outside the timings
    print(f"workspace_map over the Sprint Z3 box, {res}^3 = {n:.3g} poses, backend c, one thread")
    for label, quantities in SETS.items():
        t, c = time.perf_counter(), time.process_time()
        m = ws.workspace_map("prs3", resolution=res, quantities=quantities, progress=False)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        print(f"  {label:36s} {wall:7.1f} s wall, {cpu:7.1f} s CPU = {n / cpu / 1e6:5.2f} M poses/s per core")
        del m


if __name__ == "__main__":
    main()
