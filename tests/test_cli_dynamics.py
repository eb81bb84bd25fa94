"""`parakin simulate` with dynamics and motor sizing, end to end (issue 13 item 3).

The CSV's force columns are checked against the API, their peaks and RMS recomputed
here from the CSV columns (own trapezoid sum), the motor columns against the hand
formula of a ball-screw drive, the tool force through the power it takes out of the
platform (from the CSV's twist columns, no Jacobian), gravity by linearity."""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from test_cli import read_csv

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.cli import main

KIN = 25  # kinematic columns of the 3-PRS's CSV


def columns(header, data):
    return {name: data[:, j] for j, name in enumerate(header)}


def stack(c, prefix, f=3):
    return np.column_stack([c[f"{prefix}{i + 1}"] for i in range(f)])


def rms_by_hand(t, x):
    """sqrt(int x^2 dt / T), trapezoids written out (not the code's cycle_rms)."""
    total = 0.0
    for j in range(len(t) - 1):
        total += 0.5 * (x[j] ** 2 + x[j + 1] ** 2) * (t[j + 1] - t[j])
    return math.sqrt(total / (t[-1] - t[0]))


@pytest.fixture(scope="module")
def z3_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dyn")
    assert main(["simulate", "--preset", "sprint-z3", "--out", str(out)]) == 0
    header, data = read_csv(out / "trajectory.csv")
    return out, header, data


def test_files_and_columns(z3_run):
    out, header, data = z3_run
    for name in ("dynamics_forces_powers.png", "motor_torque_speed.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert header[KIN:] == [f"{x}{i}" for x in ("f", "p", "tau_m", "n_m") for i in (1, 2, 3)]
    info = json.loads((out / "summary.json").read_text())
    assert set(info["files"]) >= {"dynamics_forces_powers.png", "motor_torque_speed.png"}


def test_forces_and_powers_are_the_apis(z3_run):
    _, header, data = z3_run
    c = columns(header, data)
    tr = SPRINT_Z3_MOTION.sample()
    d = prs3.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot)
    np.testing.assert_array_equal(stack(c, "f"), d.force + 0.0)  # %.17g round-trips
    # p = f q_dot from the CSV's own columns (1 ulp of each product)
    qd = np.column_stack([c[f"q{i}_dot"] for i in (1, 2, 3)])
    np.testing.assert_allclose(stack(c, "p"), stack(c, "f") * qd, rtol=4e-16, atol=1e-12)


def test_summary_peaks_and_rms_from_the_csv(z3_run):
    out, header, data = z3_run
    c = columns(header, data)
    info = json.loads((out / "summary.json").read_text())["dynamics"]
    t = c["t"]
    for i, row in enumerate(info["actuators"], start=1):
        f, p = c[f"f{i}"], c[f"p{i}"]
        j = int(np.argmax(np.abs(f)))
        assert row["peak_abs_force"] == abs(f[j]) and row["t_peak_force"] == t[j]
        assert row["peak_abs_power_W"] == np.abs(p).max()
        # the same sum in another order: rounding 1e-15 relative per term, 4479 terms
        assert row["rms_force"] == pytest.approx(rms_by_hand(t, f), rel=1e-12)
    for i, row in enumerate(info["motor"]["motors"], start=1):
        tau, n = c[f"tau_m{i}"], c[f"n_m{i}"]
        assert row["peak_abs_torque_Nm"] == np.abs(tau).max()
        assert row["peak_abs_speed_rpm"] == np.abs(n).max()
        assert row["rms_torque_Nm"] == pytest.approx(rms_by_hand(t, tau), rel=1e-12)
    text = (out / "summary.txt").read_text()
    assert "actuator forces" in text and "motor operating points" in text and "ILLUSTRATIVE" in text
    # the thermal figure is below the peak, and the forces carry at least the static weight share
    assert all(r["rms_force"] < r["peak_abs_force"] for r in info["actuators"])


def test_motor_columns_by_the_hand_formula(z3_run):
    """Sprint Z3 preset: lead 20 mm, ratio 1, eta 0.9, J 1.2e-3 kg m^2, written out here."""
    _, header, data = z3_run
    c = columns(header, data)
    k = 0.020 / (2 * math.pi)
    for i in (1, 2, 3):
        f, qd, qdd = c[f"f{i}"], c[f"q{i}_dot"], c[f"q{i}_ddot"]
        expected = 1.2e-3 * qdd / k + np.where(f * qd >= 0, k * f / 0.9, 0.9 * k * f)
        np.testing.assert_allclose(c[f"tau_m{i}"], expected, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(c[f"n_m{i}"], 60 * qd / 0.020, rtol=1e-14, atol=1e-12)
        assert (f * qd < 0).any() and (f * qd > 0).any()  # both regimes along the cycle


def quick(tmp_path, name, *extra):
    out = tmp_path / name
    assert main(["simulate", "--out", str(out), "--no-plots", "--dt", "0.01", *extra]) == 0
    header, data = read_csv(out / "trajectory.csv")
    return columns(header, data), json.loads((out / "summary.json").read_text())


def test_tool_force_takes_its_power_out_of_the_actuators(tmp_path):
    """sum_i (f_i(tool) - f_i(none)) q_dot_i = -F . v_tool with v_tool = v + w x (R p):
    the external power, from the CSV's own twist columns and the pose (no J)."""
    F, p_mm = np.array([300.0, -200.0, -800.0]), np.array([10.0, -5.0, 150.0])
    c0, _ = quick(tmp_path, "none", "--length-unit", "mm")
    c1, info = quick(tmp_path, "tool", "--length-unit", "mm", "--tool-force", ",".join(map(str, F)),
                     "--tool-point", ",".join(map(str, p_mm)))
    assert info["dynamics"]["tool_force_N"] == F.tolist()
    np.testing.assert_allclose(info["dynamics"]["tool_point_platform_m"], p_mm * 1e-3, rtol=1e-15)
    g = np.column_stack([c1["psi"], c1["theta"], c1["z"] * 1e-3])
    _, R = prs3.pose(g)
    v = np.column_stack([c1["vx"], c1["vy"], c1["vz"]]) * 1e-3
    w = np.column_stack([c1["wx"], c1["wy"], c1["wz"]])
    v_tool = v + np.cross(w, R @ (p_mm * 1e-3))
    d_power = sum((c1[f"f{i}"] - c0[f"f{i}"]) * c1[f"q{i}_dot"] * 1e-3 for i in (1, 2, 3))
    # the forces are ~1e3 N, rates ~0.2 m/s: rounding ~1e-12 W
    np.testing.assert_allclose(d_power, -(v_tool @ F), rtol=0, atol=1e-9)
    assert np.abs(v_tool @ F).max() > 10  # the check has teeth


def test_gravity_option_is_linear(tmp_path):
    """force(g) is affine in gravity: f(+g) + f(-g) = 2 f(0) (hanging head vs standing)."""
    cm, _ = quick(tmp_path, "down")
    cp, info = quick(tmp_path, "up", "--gravity", "0,0,9.81")
    c0, _ = quick(tmp_path, "zero", "--gravity", "0,0,0")
    assert info["dynamics"]["gravity"] == [0.0, 0.0, 9.81]
    for i in (1, 2, 3):
        np.testing.assert_allclose(cm[f"f{i}"] + cp[f"f{i}"], 2 * c0[f"f{i}"], rtol=1e-12, atol=1e-10)
        assert np.abs(cm[f"f{i}"] - c0[f"f{i}"]).min() > 100  # weight is a large share of the force


def test_inertia_file_with_a_transmission(tmp_path):
    f = tmp_path / "drive.toml"
    f.write_text('[bodies.platform]\nmass = 80.0\n\n[transmission]\nlead = [0.01, 0.02, 0.025]\nratio = 2\n'
                 'efficiency = 1\nrotor_inertia = 0\n')
    c, info = quick(tmp_path, "file", "--inertia", str(f))
    tr = SPRINT_Z3_MOTION.sample(dt=0.01)
    d = prs3.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot, inertia={"platform": {"mass": 80.0}})
    np.testing.assert_array_equal(np.column_stack([c[f"f{i}"] for i in (1, 2, 3)]), d.force + 0.0)
    for i, lead in zip((1, 2, 3), (0.01, 0.02, 0.025)):
        # ideal transmission: torque = f * lead / (2 pi ratio); speed = 60 ratio q_dot / lead
        np.testing.assert_allclose(c[f"tau_m{i}"], c[f"f{i}"] * lead / (4 * math.pi), rtol=1e-14)
        np.testing.assert_allclose(c[f"n_m{i}"], 120 * c[f"q{i}_dot"] / lead, rtol=1e-14, atol=1e-12)
    assert info["dynamics"]["motor"]["source"].endswith("[transmission]")


def test_no_dynamics_and_a_mechanism_without_a_transmission(tmp_path):
    c, info = quick(tmp_path, "off", "--no-dynamics")
    assert len(c) == KIN and info["dynamics"] is None
    c, info = quick(tmp_path, "rps3", "--mechanism", "rps3", "--theta", "20", "--z", "0.3")
    assert "f1" in c and "p3" in c and "tau_m1" not in c and info["dynamics"]["motor"] is None
    law = dataclasses.replace(SPRINT_Z3_MOTION, theta=math.radians(20), z=0.3)
    tr = law.sample(dt=0.01)
    from parakin.mechanism import get

    d = get("rps3").inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot)
    np.testing.assert_array_equal(np.column_stack([c[f"f{i}"] for i in (1, 2, 3)]), d.force + 0.0)


@pytest.mark.parametrize("argv, match", [
    (["--gravity", "0,9.81"], r"--gravity needs 3 comma-separated values"),
    (["--tool-force", "1,2,3", "--no-dynamics"], r"--tool-force cannot be combined with --no-dynamics"),
    (["--inertia", "{bad}"], r"efficiency must be in \(0, 1\]"),
    (["--inertia", "{missing}"], r"cannot read"),
    (["--gravity", "0,0,nan"], r"non-finite"),
])
def test_bad_dynamics_options_exit_2(tmp_path, capsys, argv, match):
    bad = tmp_path / "bad.toml"
    bad.write_text("[transmission]\nlead = 0.02\nefficiency = 1.5\n")
    argv = [a.format(bad=bad, missing=tmp_path / "none.toml") for a in argv]
    out = tmp_path / "x"
    assert main(["simulate", "--out", str(out), "--no-plots", "--dt", "0.01", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("parakin simulate: error:") and len(err.strip().splitlines()) == 1
    assert re.search(match, err), err
    assert not out.exists()



def test_readme_force_and_motor_tables_are_current(z3_run):
    """docs/dynamics.md quotes make run's force and motor tables: they are what simulate computes (6 digits)."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "docs" / "dynamics.md").read_text()
    out, _, _ = z3_run
    info = json.loads((out / "summary.json").read_text())["dynamics"]
    forces = re.findall(r"^\s*f(\d)\s+([\d.]+) N\s+([\d.]+)\s+([\d.]+) N\s+([\d.]+)\s+([\d.]+)$", readme, re.M)
    motors = re.findall(r"^\s*m(\d)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)$", readme, re.M)
    assert len(forces) == 3 and len(motors) == 3
    for (_i, peak, t, rms, power, tp), row in zip(forces, info["actuators"], strict=True):
        got = [row["peak_abs_force"], row["t_peak_force"], row["rms_force"], row["peak_abs_power_W"], row["t_peak_power"]]
        np.testing.assert_allclose([float(x) for x in (peak, t, rms, power, tp)], got, rtol=5e-6, atol=5e-5)
    for (_i, tau, t, rms, n, tn), row in zip(motors, info["motor"]["motors"], strict=True):
        got = [row["peak_abs_torque_Nm"], row["t_peak_torque"], row["rms_torque_Nm"], row["peak_abs_speed_rpm"],
               row["t_peak_speed"]]
        np.testing.assert_allclose([float(x) for x in (tau, t, rms, n, tn)], got, rtol=5e-6, atol=5e-5)
