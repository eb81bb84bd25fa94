"""What bounds a controlled motion (issue 25's new-user review): the sampled PD's stability bound
on the bandwidth, and the motor torque limit, rotor term included, as the saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.control.computed_torque import gains, max_bandwidth
from parakin.control.simulation import simulate
from parakin.mechanism import get

MECH = get("prs3")


def _spectral_radius(bandwidth, damping, rate):
    """The error's discrete map under zero-order hold, discretized by the matrix exponential of the
    continuous double integrator (not the closed form of the code's docstring), then the PD closed."""
    T = 1.0 / rate
    aug = np.zeros((3, 3))
    aug[0, 1] = aug[1, 2] = 1.0  # x' = [[0, 1], [0, 0]] x + [0, 1] u, u held
    E = expm(aug * T)
    Ad, Bd = E[:2, :2], E[:2, 2]
    kp, kd = gains(bandwidth, damping)
    return max(abs(np.linalg.eigvals(Ad - np.outer(Bd, [kp, kd]))))


@pytest.mark.parametrize("damping", [0.2, 0.5, 1.0, 2.0])
def test_max_bandwidth_is_the_sampled_loops_stability_bound(damping):
    # 1 % either side of the bound: the spectral radius crosses 1 there (by about 2e-3 to 0.2 at 1 %)
    top = max_bandwidth(damping, 1000.0)
    assert _spectral_radius(0.99 * top, damping, 1000.0) < 1 < _spectral_radius(1.01 * top, damping, 1000.0)


def test_a_bandwidth_past_the_bound_is_refused_naming_the_bound_and_the_options():
    top = max_bandwidth(1.0, 1000.0)
    assert top == pytest.approx(1000.0 / (2 * math.pi))
    with pytest.raises(ValueError, match=r"bandwidth 400 Hz is too high for the control rate 1000 Hz.*159\.2 Hz"
                                         r".*--bandwidth.*--control-rate"):
        simulate(MECH, SPRINT_Z3_MOTION, 0.05, bandwidth=400.0, integration_rate=2000.0)
    # well below it the loop runs and tracks: at a fifth of the bound (32 Hz) tighter than the 10 Hz
    # default's 3e-6 m (docs/control.md; 2.7e-7 m measured)
    sim = simulate(MECH, SPRINT_Z3_MOTION, 0.05, bandwidth=0.2 * top, integration_rate=2000.0)
    assert np.abs(sim.q_ref - sim.q).max() < 1e-6
