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


def _motor_torque(force, q_dot, q_ddot, tr):
    """The motor torque of the Sprint Z3's drive written out here (not motor_load): the rotor's share
    J q_ddot / k plus the transmission's, k F / eta motoring (and at rest), eta k F generating."""
    return tr.rotor_inertia * q_ddot / tr.k + np.where(force * q_dot >= 0, tr.k * force / tr.efficiency,
                                                       tr.efficiency * tr.k * force)


def test_the_motor_torque_limit_binds_through_the_rotor_term_and_the_csv_agrees(tmp_path):
    """`parakin control --motor-torque-limit 2.3` over the first 0.1 s of the preset: without a limit the
    transmission's share k F / eta peaks at 1.95 N m but the rotor's share takes actuator 2's motor to
    2.56 N m (so 2.3 binds only through the rotor term).  With it, the CSV's motor torque is within
    2.3 N m at every tick and at it (1e-9 relative: the linear solve's round-off) exactly where the
    flag is 1; the applied forces and accelerations are the plant's: M q_ddot + h = force (1e-9)."""
    from parakin.cli.app import main
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION as TR

    free = simulate(MECH, SPRINT_Z3_MOTION, 0.1, integration_rate=2000.0)
    assert np.abs(TR.k * free.force / TR.efficiency).max() < 2.3 < np.abs(
        _motor_torque(free.force, free.q_dot, free.q_ddot, TR)).max()
    out = tmp_path / "m"
    assert main(["control", "--duration", "0.1", "--integration-rate", "2000", "--motor-torque-limit", "2.3",
                 "--no-plots", "--quiet", "--out", str(out)]) == 0
    head = (out / "control.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(out / "control.csv", delimiter=",", skiprows=1)
    col = {name: data[:, i] for i, name in enumerate(head)}
    force = np.column_stack([col[f"force{j} [N]"] for j in (1, 2, 3)])
    flag = np.column_stack([col[f"saturated{j}"] for j in (1, 2, 3)]) > 0
    assert flag[:, 1].sum() > 10 and not flag[:, 0].any()
    sim = simulate(MECH, SPRINT_Z3_MOTION, 0.1, integration_rate=2000.0, motor_limit=(TR, 2.3))
    np.testing.assert_allclose(force, sim.force, rtol=1e-12, atol=1e-9)  # the CSV is the simulation's
    tau = _motor_torque(sim.force, sim.q_dot, sim.q_ddot, TR)
    np.testing.assert_allclose(np.column_stack([col[f"motor_torque{j} [N m]"] for j in (1, 2, 3)]), tau,
                               rtol=1e-12, atol=1e-12)
    assert np.abs(tau).max() <= 2.3 * (1 + 1e-9)
    np.testing.assert_allclose(np.abs(tau[flag]), 2.3, rtol=1e-9)
    assert np.abs(tau[~flag]).max() < 2.3
    M, h = MECH.mass_matrix(sim.g), MECH.bias_force(sim.g, sim.g_dot)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", M, sim.q_ddot) + h, sim.force, rtol=0,
                               atol=1e-9 * np.abs(sim.force).max())


@pytest.mark.parametrize("bad, match", [(2.3, "motor_limit must be"), (("screw", 2.3), "one Transmission or 3"),
                                        ("transmission", "motor_limit must be")])
def test_bad_motor_limits_are_refused_in_one_line(bad, match):
    with pytest.raises(ValueError, match=match):
        simulate(MECH, SPRINT_Z3_MOTION, 0.01, integration_rate=2000.0, motor_limit=bad)


def test_a_motor_limit_that_is_not_positive_is_refused():
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION as TR

    for torque in (-1.0, float("nan"), [1.0, 2.0]):
        with pytest.raises(ValueError, match=r"motor torque limits must be positive \[N m\], one or 3"):
            simulate(MECH, SPRINT_Z3_MOTION, 0.01, integration_rate=2000.0, motor_limit=(TR, torque))


def test_cli_control_says_the_preset_is_not_made_for_another_psi_theta_z_mechanism(tmp_path, capsys):
    """The 3-RPS has the coordinates psi, theta, z, so the preset is its default reference, but the Sprint Z3's
    z = 0.645 m is past its strokes: the one-line error now says so and what to give instead."""
    from parakin.cli.app import main

    assert main(["control", "--mechanism", "rps3", "--duration", "0.01", "--integration-rate", "2000",
                 "--no-plots", "--quiet", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "beyond its stroke" in err
    assert err.rstrip().endswith("the preset is the Sprint Z3's motion (z = 0.645 m), not made for rps3: give "
                                 "--trajectory FILE.csv")


@pytest.mark.parametrize("loop", ["c", "python"])
def test_motors_at_their_limits_fall_short_of_their_commands_and_the_others_keep_theirs(loop):
    """Over the first second of the preset at a 2.3 N m limit two motors saturate, at times together: at every
    tick each saturated motor is at +-2.3 N m and its force short of the command in the direction of the
    limit (sign(tau) (force - command) <= 0: a motor that could give its command with less torque is not at
    its limit), every free actuator gets its command and its motor is within the limit.  (A first version
    added motors one at a time and at t = 0.964 s put motor 2 at its limit with 380 N for a 234 N command.)"""
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION as TR

    sim = simulate(MECH, SPRINT_Z3_MOTION, 1.0, integration_rate=2000.0, motor_limit=(TR, 2.3), loop=loop)
    tau, sat = _motor_torque(sim.force, sim.q_dot, sim.q_ddot, TR), sim.saturated
    assert sat[:, 0].sum() > 100 and sat[:, 1].sum() > 100
    np.testing.assert_allclose(np.abs(tau[sat]), 2.3, rtol=1e-9)
    assert np.all(np.sign(tau[sat]) * (sim.force[sat] - sim.command[sat]) <= 1e-9 * np.abs(sim.command[sat]))
    assert np.array_equal(sim.force[~sat], sim.command[~sat]) and np.abs(tau[~sat]).max() <= 2.3


def _c_loop_spy(monkeypatch):
    """The records of every C loop run (None where it stopped and the Python loop took over)."""
    from parakin.control import c_core

    runs, run = [], c_core.run
    monkeypatch.setattr(c_core, "run", lambda *a, **k: runs.append(run(*a, **k)) or runs[-1])
    return runs


_LOOPS = {  # (duration [s], options, the motor torque limits [N m], motors 1 and 2 saturated together at some tick)
    "exact": (1.0, {}, [2.3, 2.3, 2.3], False),
    # test_control.py's case: mismatch, noise and a force limit that binds too (530 N on motors 1 and 2)
    "mismatch, noise, force limit": (0.6, dict(mismatch={"platform": 1.2, "rod 2": 0.8}, force_limit=530.0,
                                               noise=(1e-6, 1e-4), seed=3), [2.0, 2.0, 2.4], True),
}


@pytest.mark.parametrize("case", list(_LOOPS))
def test_the_c_loop_saturates_the_motors_as_the_python_loop(monkeypatch, case):
    """With a motor limit the built-in controller stays in C (the pattern search on the tick's M and h there,
    finite-difference columns of the plant's accelerations in Python): the same records to 1e-9 of each
    record's scale (about 1e-13 measured: the loops' own 3 x 3 solves and the differenced columns' round-off)
    and the same flags, with motors 1 and 2 at their limits (in the second case at some ticks together); the C loop's motor
    torques within the limits at every tick and at them where a motor (not the force limit) saturates."""
    from parakin.dynamics.motor import SPRINT_Z3_TRANSMISSION as TR

    duration, options, top, together = _LOOPS[case]
    runs = _c_loop_spy(monkeypatch)
    kw = dict(integration_rate=2000.0, motor_limit=(TR, top), **options)
    c = simulate(MECH, SPRINT_Z3_MOTION, duration, **kw)
    assert len(runs) == 1 and runs[0] is not None  # the C loop ran to the end
    py = simulate(MECH, SPRINT_Z3_MOTION, duration, loop="python", **kw)
    assert len(runs) == 1 and np.array_equal(c.saturated, py.saturated)
    by_motor = c.saturated & (np.abs(c.command) <= options.get("force_limit", np.inf))
    assert by_motor[:, 0].any() and by_motor[:, 1].sum() > 10 and (by_motor[:, 0] & by_motor[:, 1]).any() == together
    for name in ("q", "q_dot", "q_ddot", "g", "g_dot", "command", "force", "tool"):
        a, b = getattr(c, name), getattr(py, name)
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name
    tau, top = _motor_torque(c.force, c.q_dot, c.q_ddot, TR), np.broadcast_to(top, c.force.shape)
    assert (np.abs(tau) <= top * (1 + 1e-9)).all()
    np.testing.assert_allclose(np.abs(tau[by_motor]), top[by_motor], rtol=1e-9)
