"""Benchmark of identification (parakin.identification): prints, never asserts.

``python benchmarks/identification_bench.py [--quick]``, per built-in mechanism:

* ``base_parameters`` (100 random samples, pivoted QR), CPU and wall time, with the count;
* ``exciting_trajectory`` (3 harmonics, 36 samples, 3 starts of at most 150 IPOPT iterations, the
  friction columns included), CPU and wall time, the
  condition number reached and that of the best random start (a random trajectory of the
  same length inside the same limits), and their ratio;
* ``least_squares`` (WLS) of 200 noise draws at once on 200 samples, against the same
  200 solved one by one with a QR each (numpy.linalg.lstsq): the baseline, in the same run;
* ``identify`` of the 3-PRS from 1000 positions-only samples (rates computed, the model fitted
  twice for the rates' error estimate), against the same samples with measured rates (one fit):
  the baseline, in the same run.

One thread (OMP/OPENBLAS/MKL_NUM_THREADS=1).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import parakin  # noqa: E402
from parakin.identification.base import base_parameters  # noqa: E402
from parakin.identification.data import Measurement, measurement_from_positions  # noqa: E402
from parakin.identification.estimate import IdentificationError, least_squares  # noqa: E402
from parakin.identification.excitation import exciting_trajectory  # noqa: E402
from parakin.identification.run import identify  # noqa: E402

NAMES = ["prs3", "rps3", "tricept", "delta", "exechon"]


def _timed(f):
    c, w = time.process_time(), time.perf_counter()
    out = f()
    return out, time.process_time() - c, time.perf_counter() - w


def main(quick: bool = False) -> None:
    print("identification: base parameters, exciting trajectories, batched least squares (1 thread)")
    names = NAMES[:2] if quick else NAMES
    print(f"  {'mechanism':10s} {'base':>5s} {'QR CPU s':>9s} {'excite CPU s':>13s} {'wall s':>7s} "
          f"{'cond':>9s} {'random':>11s} {'ratio':>7s}")
    for name in names:
        mech = parakin.get(name)
        base, cpu_b, _ = _timed(lambda: base_parameters(mech))
        try:
            ex, cpu_e, wall_e = _timed(lambda: exciting_trajectory(mech, base=base, harmonics=3, samples=36, starts=3,
                                                                   max_iterations=150))
        except IdentificationError as exc:
            print(f"  {name:10s} {base.count:5d} {cpu_b:9.2f}  exciting_trajectory failed: {exc}")
            continue
        print(f"  {name:10s} {base.count:5d} {cpu_b:9.2f} {cpu_e:13.2f} {wall_e:7.2f} {ex.condition:9.3g} "
              f"{ex.start_condition:11.3g} {ex.start_condition / ex.condition:7.1f}")
    rng = np.random.default_rng(0)
    W = rng.standard_normal((200, 3, 28))
    y = np.einsum("nfp,p->nf", W, rng.standard_normal(28)) + rng.standard_normal((200, 200, 3))
    least_squares(W, y[:2])  # warm-up
    _, cpu_batch, _ = _timed(lambda: least_squares(W, y))
    A = W.reshape(-1, 28)

    def one_by_one():
        for k in range(200):
            x = np.linalg.lstsq(A, y[k].reshape(-1), rcond=None)[0]
            s = np.sqrt(np.mean((y[k] - W @ x) ** 2, axis=0))  # per actuator: the weights
            np.linalg.lstsq((W / s[None, :, None]).reshape(-1, 28), (y[k] / s).reshape(-1), rcond=None)

    _, cpu_loop, _ = _timed(one_by_one)
    print(f"  WLS of 200 noise draws (200 samples x 3 actuators, 28 parameters): batched {cpu_batch * 1e3:.0f} ms "
          f"CPU, one QR least squares each {cpu_loop * 1e3:.0f} ms, ratio {cpu_loop / cpu_batch:.1f}")
    _rates_section()


def _rates_section() -> None:
    """identify from positions only (the rates' error estimated: two fits) against measured rates."""
    mech = parakin.get("prs3")
    base = base_parameters(mech)
    t = np.arange(1000) * 0.01
    w = 2 * np.pi / 10.0
    box = np.array([[lo, hi] for _, lo, hi in mech.spec.workspace])
    c, a = box.mean(axis=1), (box[:, 1] - box[:, 0]) / 8 * np.array([0.6, 1.0, 1.0])
    g = c + a * np.sin(np.outer(t, [1.0, 2.0, 3.0]) * w)
    gd = a * np.array([1.0, 2.0, 3.0]) * w * np.cos(np.outer(t, [1.0, 2.0, 3.0]) * w)
    gdd = -a * (np.array([1.0, 2.0, 3.0]) * w) ** 2 * np.sin(np.outer(t, [1.0, 2.0, 3.0]) * w)
    m = mech.motion(g, gd, gdd)
    force = np.asarray(mech.inverse_dynamics(g, gd, gdd, gravity=[0, 0, -9.81]).force)
    force = force + 0.1 * np.random.default_rng(1).standard_normal(force.shape)  # noise [N]
    measured = Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, force, "force")
    identify(measured, mech, base=base)  # warm-up (both paths: scipy.signal's import)
    identify(measurement_from_positions(t, m.q, force), mech, base=base)
    _, cpu_measured, _ = _timed(lambda: identify(measured, mech, base=base))
    _, cpu_positions, _ = _timed(lambda: identify(measurement_from_positions(t, m.q, force), mech, base=base))
    print(f"  identify, 1000 samples: from positions (rates computed, their error estimated) {cpu_positions:.2f} s "
          f"CPU, with measured rates {cpu_measured:.2f} s, ratio {cpu_positions / cpu_measured:.2f}")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="two mechanisms")
    main(p.parse_args().quick)
