"""One rule for angles on the command line, every command: an angle is in deg unless a unit is written
(40deg, 0.7rad), a rate in deg/s (rad/s, rpm), an acceleration in deg/s^2 (rad/s2); where a bare
number meant radians before 0.4 (show's and export-mjcf's --pose, forward's --g0, the revolute
actuators' values of forward, retime, identify, control and workspace) a bare number other than 0 is
refused in one line naming the units to write.  The expected values are written here in radians
(math.radians, 2 pi / 60), not taken from the parser."""

from __future__ import annotations

import math

import numpy as np
import pytest

from parakin.cli import identify as identify_cmd
from parakin.cli import main
from parakin.cli import show as show_cmd
from parakin.cli import stiffness as stiffness_cmd
from parakin.cli import workspace as workspace_cmd
from parakin.cli._common import LengthUnit
from parakin.cli._units import angle_value, per_actuator_si
from parakin.cli.app import build_parser
from parakin.mechanism import get

PRS3, DELTA = get("prs3"), get("delta")
MM = LengthUnit("mm")


def _one_line_error(capsys, argv, words, command=None):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"parakin {command or argv[0]}: error:") and err.count("\n") == 1, err
    for w in words if isinstance(words, tuple) else (words,):
        assert w in err, err


@pytest.mark.parametrize(("text", "per", "rad"), [
    ("40", 0, math.radians(40)), ("40deg", 0, math.radians(40)), ("0.7 RAD", 0, 0.7),
    ("84", 1, math.radians(84)), ("14rpm", 1, 14 * 2 * math.pi / 60), ("1.5rad/s", 1, 1.5),
    ("90", 2, math.radians(90)), ("90deg/s^2", 2, math.radians(90)), ("2rad/s2", 2, 2.0),
    ("600", 3, math.radians(600)), ("3rad/s3", 3, 3.0),
])
def test_a_bare_angle_is_degrees_and_a_written_unit_is_read(text, per, rad):
    assert angle_value(text, per) == pytest.approx(rad, rel=1e-15)


def test_where_bare_meant_radians_a_bare_number_is_refused_and_zero_is_not():
    with pytest.raises(ValueError, match=r"^write a unit: 0\.7rad or 40\.11deg \(bare numbers were rad before 0\.4\)$"):
        angle_value("0.7", 0, legacy=True)
    with pytest.raises(ValueError, match=r"write a unit: 2rad/s, 114\.6deg/s or 19\.1rpm"):
        angle_value("2", 1, legacy=True)
    assert angle_value("0", 0, legacy=True) == 0.0  # 0 means the same in every unit
    assert angle_value("0.7rad", 0, legacy=True) == 0.7


# -- --pose: stiffness (deg, as before), show and export-mjcf (rad before: a unit is needed) --------------------
def test_stiffness_pose_angles_in_deg_with_or_without_units():
    parse = build_parser().parse_args
    want = np.array([math.radians(-30), math.radians(40), 0.645])
    for pose in ("-30,40,645", "-30deg,40deg,645", f"{math.radians(-30)!r}rad,40,645"):
        args = parse(["stiffness", f"--pose={pose}", "--length-unit", "mm"])  # (main lets "--pose -30,..." through)
        np.testing.assert_allclose(stiffness_cmd._pose(PRS3, args, MM), want, rtol=1e-15)
    args = parse(["stiffness", f"--pose={math.radians(-30)!r},{math.radians(40)!r},645", "--angle-unit", "rad",
                  "--length-unit", "mm"])
    np.testing.assert_allclose(stiffness_cmd._pose(PRS3, args, MM), want, rtol=1e-15)


def test_stiffness_pose_in_units_is_the_stiffness_at_that_pose(capsys):
    import json

    assert main(["stiffness", "--pose", "-0.5235987755982988rad,40deg,645", "--length-unit", "mm", "--json"]) == 0
    K = np.array(json.loads(capsys.readouterr().out)["K"])
    np.testing.assert_allclose(K, PRS3.stiffness([math.radians(-30), math.radians(40), 0.645]), rtol=1e-12)


def test_show_and_export_mjcf_pose_angles_need_a_unit(capsys):
    args = build_parser().parse_args(["show", "--pose", "30deg,0.7rad,645", "--length-unit", "mm"])
    np.testing.assert_allclose(show_cmd._pose(PRS3, args, MM), [math.radians(30), 0.7, 0.645], rtol=1e-15)
    args = build_parser().parse_args(["show", "--pose", "0,0,0.6"])
    np.testing.assert_array_equal(show_cmd._pose(PRS3, args, LengthUnit("m")), [0.0, 0.0, 0.6])
    _one_line_error(capsys, ["show", "--pose", "0.5,0.7,0.645", "--out", "v.png"],
                    "--pose: psi: write a unit: 0.5rad or 28.65deg (bare numbers were rad before 0.4)")
    _one_line_error(capsys, ["export-mjcf", "--pose", "0,0.7,0.645", "--out", "m.xml"],
                    "--pose: theta: write a unit: 0.7rad or 40.11deg")
    _one_line_error(capsys, ["show", "--pose", "0,0,645mm", "--out", "v.png"],
                    "--pose: z: '645mm' is not a number (a length: a bare number, in --length-unit, here m)")


# -- workspace: --range, --slice (deg before, units now written too), --rate-limit of revolute actuators --------
def test_workspace_range_and_slice_take_units(capsys):
    parse = build_parser().parse_args
    for theta in ("theta=0,45", "theta=0deg,45deg", f"theta=0,{math.radians(45)!r}rad"):
        args = parse(["workspace", "--range", theta, "--range", "z=600,700", "--length-unit", "mm"])
        box = workspace_cmd._box(PRS3, args, MM)
        assert box["theta"] == pytest.approx((0.0, math.radians(45)), rel=1e-15) and box["z"] == pytest.approx((0.6, 0.7))
    np.testing.assert_allclose(workspace_cmd._slice_values(get("exechon"), ["640", "0.65"], LengthUnit("m")),
                               [640.0, 0.65])  # (exechon's third coordinate is z: a length, never an angle)
    np.testing.assert_allclose(workspace_cmd._slice_values(get("tricept"), ["600"], MM), [0.6])
    _one_line_error(capsys, ["workspace", "--range", "theta=0,1rpm", "--no-plots"], "--range: theta: '1rpm' is not a number")
    _one_line_error(capsys, ["workspace", "--range", "theta=50,0.1rad", "--no-plots"], "LO <= HI")


def test_revolute_actuator_limits_need_a_unit_and_sliders_keep_the_length_unit(capsys):
    np.testing.assert_allclose(per_actuator_si(DELTA, ["90deg/s"], "--rate-limit", 1, MM), [math.pi / 2] * 3, rtol=1e-15)
    np.testing.assert_allclose(per_actuator_si(DELTA, ["1rad/s2", "2rad/s2", "60deg/s2"], "--x", 2, MM),
                               [1.0, 2.0, math.radians(60)], rtol=1e-15)
    np.testing.assert_allclose(per_actuator_si(PRS3, ["200"], "--q-dot-max", 1, MM), [0.2] * 3, rtol=1e-15)
    _one_line_error(capsys, ["workspace", "--mechanism", "delta", "--rate-limit", "2", "--no-plots"],
                    "--rate-limit: actuator 1 (revolute actuator): write a unit: 2rad/s, 114.6deg/s or 19.1rpm")
    _one_line_error(capsys, ["workspace", "--rate-limit", "0.2rad/s", "--no-plots"],
                    "--rate-limit: actuator 1 (slider): '0.2rad/s' is not a number (a length")
    _one_line_error(capsys, ["retime", "--mechanism", "delta", "--q-dot-max", "1", "--q-ddot-max", "1rad/s2",
                             "--no-plots"], "--q-dot-max: actuator 1 (revolute actuator): write a unit: 1rad/s")
    _one_line_error(capsys, ["retime", "--mechanism", "delta", "--q-dot-max", "1rad/s", "--q-ddot-max", "10",
                             "--jerk", "1", "--no-plots"], "--q-ddot-max: actuator 1 (revolute actuator): write a unit")
    _one_line_error(capsys, ["retime", "--q-dot-max", "1", "--q-ddot-max", "1,2"], "--q-ddot-max needs 1 or 3 values")


def test_identify_and_control_revolute_values_need_a_unit(capsys):
    assert identify_cmd._width("0.6deg/s", ["R"] * 3) == pytest.approx(math.radians(0.6), rel=1e-15)
    assert identify_cmd._width("0.02", ["P"] * 3) == 0.02  # m/s, as before
    assert identify_cmd._width(None, ["R"] * 3) == identify_cmd.DEFAULT_WIDTH  # not given: the library's
    _one_line_error(capsys, ["identify", "--mechanism", "delta", "--design", "--q-dot-max", "3", "--out", "x"],
                    "--q-dot-max: actuator 1 (revolute actuator): write a unit: 3rad/s")
    _one_line_error(capsys, ["identify", "d.csv", "--mechanism", "delta", "--width", "0.01", "--out", "x"],
                    "--width: write a unit: 0.01rad/s")
    np.testing.assert_allclose(per_actuator_si(DELTA, ["0.01deg"], "--noise-q", 0, MM), [math.radians(0.01)] * 3)
    _one_line_error(capsys, ["control", "--mechanism", "delta", "--noise-q", "1e-4", "--no-plots", "--out", "x"],
                    "--noise-q: actuator 1 (revolute actuator): write a unit: 0.0001rad or 0.00573deg")


def test_forward_revolute_displacements_and_the_initial_guess_need_a_unit(capsys):
    g = np.array([0.02, -0.03, -0.45])
    q = DELTA.inverse_kinematics(g)
    assert main(["forward", "--mechanism", "delta", "--q", ",".join(f"{math.degrees(v)!r}deg" for v in q)]) == 0
    printed = {ln.split(" = ")[0]: float(ln.split(" = ")[1].split()[0]) for ln in capsys.readouterr().out.splitlines()}
    np.testing.assert_allclose([printed[c] for c in DELTA.coordinates], g, atol=1e-10)  # (12 digits printed)
    _one_line_error(capsys, ["forward", "--mechanism", "delta", "--q", "0.1,0.2,0.3"],
                    "--q: actuator 1 (revolute actuator): write a unit: 0.1rad or 5.73deg")
    _one_line_error(capsys, ["forward", "--q", "0.4,0.45,0.42", "--g0", "0.3,0.5,0.64"],
                    "--g0: psi: write a unit: 0.3rad or 17.19deg")
