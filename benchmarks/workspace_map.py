"""Workspace-map throughput: ``parakin.analysis.workspace.workspace_map`` over the Sprint Z3 box.

Prints wall and CPU time for 1e7 poses (216^3 grid cells; ``--quick``: 1e6,
100^3) on one thread with backend 'c', for four sets of quantities: the
status codes with the singularity measures, plus the condition number (the
generated one-sided Jacobi kernel, ``<name>_condition.c``), plus the
capability figures; and the condition number alone, by the C kernel and by
the NumPy/LAPACK reference (an exact 6x6 SVD per pose, what backend 'c' used
before), measured in the same run on 1e6 poses, with their ratio.  The load
average is printed beside the figures (the machine may be shared).  Never
asserts."""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from parakin.analysis import workspace as ws  # noqa: E402
from parakin.kinematics import conditioning  # noqa: E402
from parakin.mechanism import get  # noqa: E402
from parakin.runtime import c_condition as conditioning_c  # noqa: E402

SETS = {
    "status, transmission, pivot ratio": ("transmission", "pivot_ratio"),
    "  + condition number (kinematic)": ws.KINEMATIC,
    "  + capability (4 figures)": ws.KINEMATIC + ws.CAPABILITY,
}


def _load() -> str:
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "load average unknown"


def _timed(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t, time.process_time() - c, out


def condition_section(n_side: int = 100) -> None:
    """The condition number alone on n_side^3 poses of the box: the C kernel against LAPACK."""
    mech = get("prs3")
    axes = ws.workspace_grid(mech, n_side)
    g = np.stack([m.ravel() for m in np.meshgrid(*axes.values(), indexing="ij")], axis=-1)
    n = len(g)
    geo = mech.default_geometry.as_tuple()
    L = mech.default_geometry.as_dict()[mech.spec.length]
    flat = {"g": g}
    print(f"condition number of the unit-scaled J alone, {n:.3g} poses of the box ({_load()})")
    wall_k, cpu_k, (cond, status) = _timed(lambda: conditioning_c.condition(mech.key, g, geo, L))
    print(f"  C kernel (J + one-sided Jacobi)      {wall_k:7.2f} s wall, {cpu_k:7.2f} s CPU = "
          f"{cpu_k / n * 1e6:6.3f} us/pose; undecided (LAPACK) {int((status == 4).sum())}")
    wall_a, cpu_a, _ = _timed(lambda: mech.conditioning(g, backend="c"))
    print(f"  Mechanism.conditioning, backend c    {wall_a:7.2f} s wall, {cpu_a:7.2f} s CPU = "
          f"{cpu_a / n * 1e6:6.3f} us/pose")
    wall_r, cpu_r, (ref, _) = _timed(lambda: conditioning._reference(mech, flat, (n,), geo, L, "c", "raise"))
    print(f"  reference: J in C + numpy SVD        {wall_r:7.2f} s wall, {cpu_r:7.2f} s CPU = "
          f"{cpu_r / n * 1e6:6.3f} us/pose")
    rel = np.abs(cond - ref) / ref
    print(f"  CPU ratio reference / C: {cpu_r / cpu_a:.1f} x (API), {cpu_r / cpu_k:.1f} x (kernel); "
          f"largest relative difference {rel.max():.2g} (cond {ref.min():.4g}..{ref.max():.4g})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="1e6 poses instead of 1e7")
    args = parser.parse_args()
    res = 100 if args.quick else 216
    n = res**3
    ws.workspace_map("prs3", resolution=4, quantities=ws.KINEMATIC + ws.CAPABILITY)  # compile/load the kernels
    print(f"workspace_map over the Sprint Z3 box, {res}^3 = {n:.3g} poses, backend c, one thread ({_load()})")
    for label, quantities in SETS.items():
        wall, cpu, m = _timed(lambda q=quantities: ws.workspace_map("prs3", resolution=res, quantities=q,
                                                                      progress=False))
        print(f"  {label:36s} {wall:7.1f} s wall, {cpu:7.1f} s CPU = {n / cpu / 1e6:5.2f} M poses/s per core")
        del m
    print(f"  (after: {_load()})")
    condition_section()


if __name__ == "__main__":
    main()
