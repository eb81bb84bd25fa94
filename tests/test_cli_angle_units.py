"""simulate's motion-law angles and angular rates take an explicit unit (deg, rad; deg/s, rad/s, rpm;
deg/s2, rad/s2); a bare angle is in deg, and a bare rate or acceleration, which was rad/s (rad/s^2)
before 0.4, is refused naming the units to write (tests/test_cli_units.py: every other command)."""

from __future__ import annotations

import math

import pytest

from parakin.cli import main
from parakin.cli.app import build_parser


def _law(*argv):
    a = build_parser().parse_args(["simulate", *argv])
    return a.psi_dot_max, a.psi_ddot_max, a.psi_total, a.theta


@pytest.mark.parametrize(("argv", "expected"), [
    # the paper's 14 rpm = 7 pi / 15 rad/s (Eq. 41's cruise rate), three ways
    (["--psi-dot-max", "14rpm"], 14 * 2 * math.pi / 60),
    (["--psi-dot-max", "84deg/s"], 84 * math.pi / 180),
    (["--psi-dot-max", "1.4660765716752369rad/s"], 7 * math.pi / 15),
    (["--psi-dot-max", "1.4660765716752369 rad/s"], 7 * math.pi / 15),
])
def test_a_rate_in_rpm_deg_or_rad_per_s(argv, expected):
    assert _law(*argv)[0] == pytest.approx(7 * math.pi / 15, rel=1e-15)
    assert _law(*argv)[0] == pytest.approx(expected, rel=1e-15)


def test_angles_and_accelerations_with_and_without_units():
    assert _law("--theta", "40")[3] == pytest.approx(math.radians(40), rel=1e-15)  # bare: deg, as before
    assert _law("--theta", "0.5rad")[3] == 0.5
    assert _law("--psi-total", "180DEG")[2] == pytest.approx(math.pi, rel=1e-15)
    assert _law("--psi-ddot-max", "11.96rad/s2")[1] == 11.96
    assert _law("--psi-ddot-max", "90deg/s2")[1] == pytest.approx(math.pi / 2, rel=1e-15)


@pytest.mark.parametrize(("argv", "words"), [
    (["--psi-dot-max", "14rpms"], "'14rpms' is not a number (a number, optionally with one of the units deg/s, "
                                  "rad/s, rpm; none: write one, bare numbers were rad/s before 0.4)"),
    # a bare rate meant rad/s before 0.4: refused, never read as deg/s (the value in the units to write)
    (["--psi-dot-max", "1"], "argument --psi-dot-max: write a unit: 1rad/s, 57.3deg/s or 9.549rpm (bare numbers "
                             "were rad/s before 0.4)"),
    (["--psi-ddot-max", "11.96"], "argument --psi-ddot-max: write a unit: 11.96rad/s2 or 685.3deg/s2 (bare "
                                  "numbers were rad/s2 before 0.4)"),
    (["--psi-dot-max=-3rpm"], "'-3rpm' must be positive"),
    (["--theta", "40 degrees"], "is not a number"),
])
def test_a_bad_angle_is_one_usage_line(capsys, argv, words):
    assert main(["simulate", *argv, "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.startswith("parakin simulate: error:") and err.count("\n") == 1
