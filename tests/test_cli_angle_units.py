"""simulate's motion-law angles and angular rates take an explicit unit (deg, rad; deg/s, rad/s, rpm;
deg/s2, rad/s2), a bare number keeping its documented unit (deg for angles, rad/s, rad/s^2 for rates)."""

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
    (["--psi-dot-max", "1.4660765716752369"], 7 * math.pi / 15),
    (["--psi-dot-max", "1.4660765716752369 rad/s"], 7 * math.pi / 15),
])
def test_a_rate_in_rpm_deg_or_rad_per_s(argv, expected):
    assert _law(*argv)[0] == pytest.approx(7 * math.pi / 15, rel=1e-15)
    assert _law(*argv)[0] == pytest.approx(expected, rel=1e-15)


def test_angles_and_accelerations_with_and_without_units():
    assert _law("--theta", "40")[3] == pytest.approx(math.radians(40), rel=1e-15)  # bare: deg, as before
    assert _law("--theta", "0.5rad")[3] == 0.5
    assert _law("--psi-total", "180DEG")[2] == pytest.approx(math.pi, rel=1e-15)
    assert _law("--psi-ddot-max", "11.96")[1] == 11.96  # bare: rad/s^2, as before
    assert _law("--psi-ddot-max", "90deg/s2")[1] == pytest.approx(math.pi / 2, rel=1e-15)


@pytest.mark.parametrize(("argv", "words"), [
    (["--psi-dot-max", "14rpms"], "'14rpms' is not a number (a number, optionally with one of the units deg/s, "
                                  "rad/s, rpm; none: rad/s)"),
    (["--psi-dot-max=-3rpm"], "'-3rpm' must be positive"),
    (["--theta", "40 degrees"], "is not a number"),
])
def test_a_bad_angle_is_one_usage_line(capsys, argv, words):
    assert main(["simulate", *argv, "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.startswith("parakin simulate: error:") and err.count("\n") == 1
