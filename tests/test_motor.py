"""Motor sizing model (parakin.dynamics.motor): torque and speed against hand formulas, the
power balance of the motor shaft, cycle RMS against closed forms, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parakin.dynamics.inertia import InertiaError
from parakin.dynamics.motor import (
    SPRINT_Z3_TRANSMISSION,
    Transmission,
    TransmissionError,
    cycle_rms,
    motor_load,
    transmission_file,
    transmissions,
)


def test_sprint_z3_preset_by_hand():
    """Lead 20 mm, direct drive, eta 0.9, J 1.2e-3: k = 0.02 / (2 pi) m/rad."""
    k = 0.020 / (2 * math.pi)
    # motoring (f q_dot > 0): tau = J q_ddot / k + k f / eta
    load = motor_load([500.0], [0.2], [1.5], SPRINT_Z3_TRANSMISSION)
    assert load.torque[0] == pytest.approx(1.2e-3 * 1.5 / k + k * 500.0 / 0.9, rel=1e-15)
    assert load.rpm[0] == pytest.approx(600.0, rel=1e-15)  # 0.2 m/s / 0.02 m/rev = 10 rev/s
    assert load.speed[0] == pytest.approx(0.2 / k, rel=1e-15)
    # generating (f q_dot < 0, the load back-drives the screw): tau = J q_ddot / k + eta k f
    load = motor_load([500.0], [-0.2], [1.5], SPRINT_Z3_TRANSMISSION)
    assert load.torque[0] == pytest.approx(1.2e-3 * 1.5 / k + 0.9 * k * 500.0, rel=1e-15)
    assert load.rpm[0] == pytest.approx(-600.0, rel=1e-15)
    # at rest: holding is sized like motoring
    load = motor_load([-300.0], [0.0], [0.0], SPRINT_Z3_TRANSMISSION)
    assert load.torque[0] == pytest.approx(k * -300.0 / 0.9, rel=1e-15) and load.power[0] == 0


def test_gear_ratio_and_revolute_actuator_by_hand():
    t = Transmission(lead=0.010, ratio=3.0, efficiency=0.8, rotor_inertia=2e-4)
    k = 0.010 / (2 * math.pi * 3.0)
    load = motor_load([[-200.0, 100.0]], [[-0.1, 0.05]], [[2.0, -4.0]], [t, t])
    np.testing.assert_allclose(load.torque[0], [2e-4 * 2.0 / k + k * -200.0 / 0.8,       # f qd > 0
                                                2e-4 * -4.0 / k + k * 100.0 / 0.8], rtol=1e-15)
    np.testing.assert_allclose(load.rpm[0], [-0.1 * 60 * 3 / 0.010, 0.05 * 60 * 3 / 0.010], rtol=1e-15)
    r = Transmission(lead=None, ratio=50.0, efficiency=0.7, rotor_inertia=1e-4)  # a geared revolute joint
    load = motor_load([40.0], [-0.5], [1.0], r)
    assert load.torque[0] == pytest.approx(1e-4 * 1.0 * 50 + 0.7 * 40.0 / 50, rel=1e-15)
    assert load.rpm[0] == pytest.approx(-0.5 * 50 * 60 / (2 * math.pi), rel=1e-15)


def test_power_balance_of_the_motor_shaft():
    """Along a smooth motion: motor power - d/dt (J w^2 / 2) = load power / eta (motoring) or
    eta * load power (generating); the rotor's kinetic energy differentiated by central
    differences (h = 1e-5 s: error ~ h^2 |d3E/dt3| ~ 1e-9 W here, against watts)."""
    t = np.linspace(0.0, 2.0, 2001)
    h = 1e-5

    def motion(t):
        q_dot = 0.2 * np.sin(3 * t)
        q_ddot = 0.6 * np.cos(3 * t)
        force = 300.0 + 400.0 * np.cos(2 * t + 0.3)
        return force, q_dot, q_ddot

    tr = SPRINT_Z3_TRANSMISSION
    F, qd, qdd = motion(t)
    load = motor_load(F[:, None], qd[:, None], qdd[:, None], tr)
    w_p, w_m = motion(t + h)[1] / tr.k, motion(t - h)[1] / tr.k
    dE = 0.5 * tr.rotor_inertia * (w_p**2 - w_m**2) / (2 * h)
    load_power = F * qd
    expected = np.where(load_power >= 0, load_power / tr.efficiency, tr.efficiency * load_power)
    np.testing.assert_allclose(load.power[:, 0] - dE, expected, rtol=0, atol=1e-6)
    assert (load_power < 0).any() and (load_power > 0).any()  # both regimes are exercised


def test_cycle_rms_against_closed_forms():
    t = np.linspace(0.0, 1.0, 1001)
    # a full period of a sine: RMS 1/sqrt(2); the trapezoidal rule is exact for trigonometric
    # polynomials of low degree on a full period (to rounding)
    assert cycle_rms(t, np.sin(2 * np.pi * t)) == pytest.approx(1 / math.sqrt(2), rel=1e-13)
    # x = t on a non-uniform grid: RMS 1/sqrt(3); trapezoid error of int t^2 is h^2/6 per unit
    tn = np.sort(np.r_[0.0, 1.0, np.random.default_rng(1).uniform(0, 1, 3000)])
    h = np.diff(tn).max()
    assert cycle_rms(tn, tn) == pytest.approx(1 / math.sqrt(3), abs=h**2)
    # columns independently, constant column
    two = cycle_rms(t, np.column_stack([np.full_like(t, -3.0), np.sin(2 * np.pi * t)]))
    np.testing.assert_allclose(two, [3.0, 1 / math.sqrt(2)], rtol=1e-13)


@pytest.mark.parametrize("kw, match", [
    ({"efficiency": 0.0}, r"efficiency must be in \(0, 1\]"),
    ({"efficiency": 1.2}, r"efficiency must be in \(0, 1\]"),
    ({"lead": -0.01}, r"lead must be positive"),
    ({"ratio": 0.0}, r"ratio must be positive"),
    ({"rotor_inertia": -1e-3}, r"rotor_inertia must be >= 0"),
    ({"lead": float("nan")}, r"lead must be a finite number"),
    ({"ratio": True}, r"ratio must be a finite number"),
])
def test_bad_transmission(kw, match):
    with pytest.raises(TransmissionError, match=match):
        Transmission(**kw)


@pytest.mark.parametrize("table, types, match", [
    ({"lead": 0.02, "gear": 2}, "PPP", r"unknown key\(s\) gear"),
    ({"lead": [0.02, 0.02]}, "PPP", r"lead needs 1 or 3 values"),
    ({"ratio": 2.0}, "PPP", r"actuator 1 is prismatic: give the screw lead"),
    ({"lead": 0.02}, "PPR", r"actuator 3 is revolute: a screw lead does not apply"),
    ({"lead": "0.02"}, "PPP", r"lead must be numbers"),
])
def test_bad_transmission_tables(table, types, match):
    with pytest.raises(TransmissionError, match=match):
        transmissions(table, types)


def test_bad_motor_load_input():
    with pytest.raises(ValueError, match="do not broadcast"):
        motor_load(np.ones((4, 3)), np.ones((5, 3)), np.ones((4, 3)), SPRINT_Z3_TRANSMISSION)
    with pytest.raises(ValueError, match="one Transmission or 3"):
        motor_load(np.ones(3), np.ones(3), np.ones(3), [SPRINT_Z3_TRANSMISSION] * 2)
    with pytest.raises(ValueError, match="q_dot has NaN"):
        motor_load(np.ones(3), [1.0, np.nan, 1.0], np.ones(3), SPRINT_Z3_TRANSMISSION)


def test_transmission_in_an_inertia_file(tmp_path):
    p = tmp_path / "drive.toml"
    p.write_text('[bodies.platform]\nmass = 70.0\n\n[transmission]\nlead = [0.02, 0.025, 0.02]\n'
                 'ratio = 2\nefficiency = 0.85\nrotor_inertia = 8e-4\n')
    tr = transmission_file(p, "PPP")
    assert [t.lead for t in tr] == [0.02, 0.025, 0.02]
    assert all(t.ratio == 2.0 and t.efficiency == 0.85 and t.rotor_inertia == 8e-4 for t in tr)
    only_bodies = tmp_path / "b.toml"
    only_bodies.write_text("[bodies.platform]\nmass = 70.0\n")
    assert transmission_file(only_bodies, "PPP") is None
    bad = tmp_path / "bad.toml"
    bad.write_text("[transmission]\nlead = 0.02\nefficiency = 2\n")
    with pytest.raises(TransmissionError, match=r"bad.toml: transmission: efficiency must be in"):
        transmission_file(bad, "PPP")
    other = tmp_path / "other.toml"
    other.write_text("[motors]\nlead = 0.02\n")
    with pytest.raises(InertiaError, match=r"expected only \[bodies.<name>\] tables"):
        transmission_file(other, "PPP")
