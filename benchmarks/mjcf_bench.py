"""Benchmark of the MuJoCo export and the pictures: prints, never asserts.

``python benchmarks/mjcf_bench.py [--quick]``:

* ``mjcf_model`` of each built-in (the MJCF text from the description) [ms];
* ``mujoco_state`` (qpos, qvel, qacc from parakin's kinematics) per state of the Sprint Z3
  trajectory [us], and against it, in the same run, MuJoCo's ``mj_forward`` of those states;
* ``inverse_forces`` (MuJoCo's inverse dynamics with the closure forces solved) per state
  [us] against parakin's ``inverse_dynamics`` on 'numpy' and 'c' per state (the ratio);
* MuJoCo's simulation of the 4.48 s Sprint Z3 cycle at its 0.1 ms step with parakin's
  feedforward and a PD: per step [us] and the whole cycle (wall and CPU time);
* one frame of an animation (drawing and the GIF writer's grab) [ms].

Wall and CPU time (``time.process_time``), one thread.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "PARAKIN_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _timing import median_wall_cpu  # noqa: E402 (benchmarks/, on sys.path as the script's folder)

import parakin  # noqa: E402
from parakin.analysis.trajectory import SPRINT_Z3_MOTION  # noqa: E402
from parakin.export.mjcf import SOLVER, mjcf_model  # noqa: E402
from parakin.export.mjcf_state import mujoco_state  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and a 1 s simulation")
    args = parser.parse_args()
    import mujoco

    from parakin.export.mujoco_run import inverse_forces, load, track

    print(__doc__.split("\n\n")[0] + f" (mujoco {mujoco.__version__})")
    for name in ("prs3", "rps3", "tricept", "delta", "exechon"):
        mech = parakin.get(name)
        w, c = median_wall_cpu(lambda: mjcf_model(mech), 3, warm=False)
        print(f"  mjcf_model {name:8s} {w * 1e3:7.1f} ms wall {c * 1e3:7.1f} ms CPU")
    mech = parakin.get("prs3")
    model = mjcf_model(mech, g_ref=SPRINT_Z3_MOTION.sample(t=np.array([0.0])).g[0])
    tr = SPRINT_Z3_MOTION.sample(dt=0.01 if args.quick else 1e-3)
    n = len(tr.t)
    w, c = median_wall_cpu(lambda: mujoco_state(mech, model, tr.g, tr.g_dot, tr.g_ddot), 3, warm=False)
    qpos, qvel, _ = mujoco_state(mech, model, tr.g, tr.g_dot, tr.g_ddot)
    m, d = load(model)

    def forward_all():
        for k in range(n):
            d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
            mujoco.mj_forward(m, d)

    wf, cf = median_wall_cpu(forward_all, 3, warm=False)
    print(f"  mujoco_state, {n} states: {w / n * 1e6:7.2f} us per state (CPU {c / n * 1e6:.2f}); MuJoCo's "
          f"mj_forward of them {wf / n * 1e6:.2f} us (ratio {w / wf:.2f})")
    k = min(n, 500)
    wi, ci = median_wall_cpu(lambda: inverse_forces(mech, model, tr.g[:k], tr.g_dot[:k], tr.g_ddot[:k]), 1, warm=False)
    for backend in ("numpy", "c"):
        mech.inverse_dynamics(tr.g[:k], tr.g_dot[:k], tr.g_ddot[:k], backend=backend)  # compile / load first
        wp, _ = median_wall_cpu(lambda: mech.inverse_dynamics(tr.g[:k], tr.g_dot[:k], tr.g_ddot[:k], backend=backend), 3, warm=False)
        print(f"  inverse_forces (MuJoCo, closures solved) {wi / k * 1e6:8.1f} us per state (CPU "
              f"{ci / k * 1e6:.1f}); inverse_dynamics '{backend}' {wp / k * 1e6:8.2f} us (ratio {wi / wp:.0f})")
    T = 1.0 if args.quick else SPRINT_Z3_MOTION.t3
    t = np.arange(0.0, T, SOLVER["timestep"])
    ref = SPRINT_Z3_MOTION.sample(t=t)
    ws, cs = median_wall_cpu(lambda: track(mech, model, t, ref.g, ref.g_dot, ref.g_ddot, kp=2e5, kd=2e3, every=100), 1, warm=False)
    print(f"  MuJoCo simulation of {T:.2f} s ({len(t)} steps of {SOLVER['timestep'] * 1e3:g} ms, feedforward + PD): "
          f"{ws:.2f} s wall, {cs:.2f} s CPU, {ws / len(t) * 1e6:.1f} us per step")
    from parakin.plots.animate import animate

    g = tr.g[:: max(1, n // 10)][:10]
    with tempfile.TemporaryDirectory() as tmp:
        wa, ca = median_wall_cpu(lambda: animate(mech, g, Path(tmp) / "a.gif", fps=10, show=False), 1, warm=False)
    print(f"  animation frame (80 dpi GIF): {wa / len(g) * 1e3:.0f} ms wall, {ca / len(g) * 1e3:.0f} ms CPU")


if __name__ == "__main__":
    main()
