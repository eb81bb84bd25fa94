"""The motion law of Eqs. 41-44 (with the NOTES.md errata) and trajectory files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _support import central5

from parakin.analysis.trajectory import (
    SPRINT_Z3_MOTION,
    MotionLaw,
    TrajectoryFileError,
    differentiate,
    read_trajectory_csv,
)

LAW = SPRINT_Z3_MOTION


def test_phase_times_match_the_printed_values():
    # Eq. 44 with psi_dot_max = 7 pi/15 (printed 1.47), psi_ddot_max = 11.96:
    # printed t1 = 0.1926, t2 = 4.2857, t3 = 4.4783 (4 decimals) ...
    assert round(LAW.t1, 4) == 0.1926
    assert round(LAW.t2, 4) == 4.2857
    assert round(LAW.t3, 4) == 4.4783
    # ... and T = 0.3852 is a rounding slip of 0.385102 (NOTES.md)
    assert LAW.T == pytest.approx(0.385102, abs=5e-7)
    assert LAW.t2 == pytest.approx(30 / 7, rel=1e-15)


def test_starts_and_ends_at_rest_and_turns_once():
    p, pd, pdd = LAW.psi(np.array([0.0, LAW.t3]))
    assert p[0] == 0 and pd[0] == 0 and pdd[0] == 0
    assert p[1] == pytest.approx(2 * math.pi, abs=1e-14)
    assert abs(pd[1]) < 1e-14 and abs(pdd[1]) < 1e-12
    # at rest outside the motion
    p, pd, pdd = LAW.psi(np.array([-1.0, LAW.t3 + 1.0]))
    np.testing.assert_array_equal(pd, 0)
    np.testing.assert_array_equal(pdd, 0)
    assert p[1] == pytest.approx(2 * math.pi, abs=1e-15)


@pytest.mark.parametrize("which", ["0", "t1", "t2", "t3"])
def test_continuous_at_phase_boundaries(which):
    tb = {"0": 0.0, "t1": LAW.t1, "t2": LAW.t2, "t3": LAW.t3}[which]
    eps = 1e-9
    left, right = LAW.psi(np.array([tb - eps])), LAW.psi(np.array([tb + eps]))
    # over 2e-9 s each quantity moves by at most its derivative bound times
    # 2e-9 (|psi_ddot| <= 11.96, jerk <= 2 pi/T * 11.96 ~ 195): a jump would be O(1)
    for k, bound in enumerate((1.5, 12.0, 200.0)):
        assert abs(left[k][0] - right[k][0]) <= bound * 2 * eps + 1e-15


def test_derivatives_are_consistent():
    """psi_dot and psi_ddot are the derivatives of psi (catches the printed
    sin(2 pi t / T) typo in the deceleration branch)."""
    for t in np.r_[np.linspace(0.01, LAW.t1 - 0.01, 5), np.linspace(LAW.t1 + 0.01, LAW.t2 - 0.01, 5),
                   np.linspace(LAW.t2 + 0.01, LAW.t3 - 0.01, 5)]:
        d = central5(lambda h: LAW.psi(np.array([t + h]))[0][0], 1e-4)
        dd = central5(lambda h: LAW.psi(np.array([t + h]))[1][0], 1e-4)
        # 5-point, h = 1e-4: truncation ~h^4 * 200^4 / 30 ~ 1e-10, rounding ~ eps*6/h ~ 1e-11
        assert d == pytest.approx(LAW.psi(np.array([t]))[1][0], abs=1e-8)
        assert dd == pytest.approx(LAW.psi(np.array([t]))[2][0], abs=1e-6)


def test_sampling():
    tr = LAW.sample(dt=1e-3)
    assert tr.t[0] == 0 and tr.t[-1] == pytest.approx(LAW.t3, abs=1e-15)
    assert np.all(np.diff(tr.t) > 0) and np.max(np.diff(tr.t)) <= 1e-3 + 1e-15
    np.testing.assert_array_equal(tr.g[:, 1], math.radians(40))
    np.testing.assert_array_equal(tr.g[:, 2], 0.645)
    np.testing.assert_array_equal(tr.g_dot[:, 1:], 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"psi_dot_max": 0, "psi_ddot_max": 1}, "psi_dot_max must be positive"),
        ({"psi_dot_max": 1, "psi_ddot_max": -2}, "psi_ddot_max must be positive"),
        ({"psi_dot_max": float("nan"), "psi_ddot_max": 1}, "psi_dot_max must be positive and finite"),
        ({"psi_dot_max": 10, "psi_ddot_max": 1, "psi_total": 1.0}, "too short to reach psi_dot_max"),
        ({"psi_dot_max": 1, "psi_ddot_max": 1, "theta": float("inf")}, "theta must be a finite number"),
    ],
)
def test_bad_motion_law(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MotionLaw(**kwargs)


def test_differentiate_states_and_meets_its_error():
    rng = np.random.default_rng(0)
    t = np.sort(np.r_[0, rng.uniform(0, 1, 300), 1])
    y = np.column_stack([np.sin(3 * t), np.exp(t), t**3])
    d1, d2, (e1, e2) = differentiate(t, y)
    true1 = np.column_stack([3 * np.cos(3 * t), np.exp(t), 3 * t**2])
    true2 = np.column_stack([-9 * np.sin(3 * t), np.exp(t), 6 * t])
    err1, err2 = np.abs(d1 - true1).max(), np.abs(d2 - true2).max()
    # the estimate (difference to the 3-point result) is conservative
    assert err1 <= e1 and err2 <= e2
    # and the errors are what O(h^4), O(h^3) on this grid (h <~ 0.01) give
    assert err1 < 1e-6 and err2 < 1e-3


def write(tmp_path, text, name="traj.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_csv_with_and_without_derivatives(tmp_path):
    tr = LAW.sample(dt=0.01)
    rows = ["t,psi,theta,z"] + [",".join(repr(float(v)) for v in (t, g[0], g[1], g[2] * 1e3))
                                for t, g in zip(tr.t, tr.g)]
    got = read_trajectory_csv(write(tmp_path, "\n".join(rows)), length_scale=1e-3)
    np.testing.assert_allclose(got.g, tr.g, rtol=1e-15)
    assert got.derivative_error is not None
    # the law's jerk jumps at 0, t1, t2, t3: the stated estimate still covers it
    assert np.abs(got.g_dot - tr.g_dot).max() <= got.derivative_error[0]
    assert np.abs(got.g_ddot - tr.g_ddot).max() <= got.derivative_error[1]
    full = ["t,psi,theta,z,psi_dot,theta_dot,z_dot,psi_ddot,theta_ddot,z_ddot"] + [
        ",".join(repr(float(v)) for v in (t, *g, *gd, *gdd)) for t, g, gd, gdd in zip(tr.t, tr.g, tr.g_dot, tr.g_ddot)]
    got = read_trajectory_csv(write(tmp_path, "\n".join(full), "full.csv"))
    np.testing.assert_array_equal(got.g_ddot, tr.g_ddot)
    assert got.derivative_error is None


@pytest.mark.parametrize(
    "text, match",
    [
        ("t,psi,theta\n0,0,0\n", "missing column"),
        ("t,psi,theta,z\n" + "\n".join(f"{k},0,0,x" for k in range(8)), "'x' is not a number"),
        ("t,psi,theta,z\n" + "\n".join(f"{k},0,0,nan" for k in range(8)), "is not finite"),
        ("t,psi,theta,z\n" + "\n".join(f"{k % 4},0,0,0.6" for k in range(8)), "not increasing"),
        ("t,psi,theta,z\n" + "\n".join(f"{k // 2},0,0,0.6" for k in range(8)), "duplicate time"),
        ("t,psi,theta,z\n0,0,0,0.6\n1,0,0,0.6\n", "at least 7 samples"),
        ("t,psi,theta,z,psi_dot\n" + "\n".join(f"{k},0,0,0.6,0" for k in range(8)), "give all of"),
        ("", "empty file"),
        ("t,psi,theta,z\n" + "\n".join(f"{k},0,0" for k in range(8)), "has 3 fields"),
        ("t;psi;theta;z\n" + "\n".join(f"{k};0;0;0.6" for k in range(8)), "separated by commas, the header uses ';'"),
        # line numbers are the file's, blank lines included
        ("t,psi,theta,z\n\n0,0,0,0.6\n\n" + "\n".join(f"{k},0,0,0.6" for k in range(1, 8)) + "\n3,0,0,0.6",
         r"not increasing at line 12 \(t = 3 s after 7 s\)"),
        ("t,psi,theta,z\n\n\n" + "\n".join(f"{k},0,0,0.6" for k in range(8)) + "\n8,0,zero,0.6",
         "line 12, column theta: 'zero' is not a number"),
    ],
)
def test_bad_csv(tmp_path, text, match):
    with pytest.raises(TrajectoryFileError, match=match):
        read_trajectory_csv(write(tmp_path, text))


def test_read_csv_from_a_spreadsheet(tmp_path):
    """A UTF-8 byte-order mark, CRLF line ends and spaces in the header, as
    spreadsheet programs write them, read the same as a plain file."""
    tr = LAW.sample(dt=0.01)
    rows = [",".join(repr(float(v)) for v in (t, *g)) for t, g in zip(tr.t, tr.g)]
    plain = read_trajectory_csv(write(tmp_path, "t,psi,theta,z\n" + "\n".join(rows)))
    p = tmp_path / "excel.csv"
    p.write_bytes(("\ufefft, psi, theta, z\r\n" + "\r\n".join(rows) + "\r\n").encode("utf-8"))
    excel = read_trajectory_csv(p)
    for a, b in zip(plain, excel):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)


# -- units in the header: name[unit] (the CSV files parakin writes) --------------------------------------
def _rows(tr, k=1.0):
    return [",".join(repr(float(v)) for v in (t, g[0], g[1], g[2] * k)) for t, g in zip(tr.t, tr.g)]


def test_header_units_read_like_plain_names(tmp_path):
    """Old files (plain names) and new ones (name[unit], spaces allowed) give the same trajectory."""
    tr = LAW.sample(dt=0.01)
    plain = read_trajectory_csv(write(tmp_path, "t,psi,theta,z\n" + "\n".join(_rows(tr, 1e3))), length_scale=1e-3)
    for header in ("t[s],psi[rad],theta[rad],z[mm]", "t [s], psi [rad], theta[rad] ,z[ mm ]", "t[],psi,theta,z[mm]"):
        got = read_trajectory_csv(write(tmp_path, header + "\n" + "\n".join(_rows(tr, 1e3)), "u.csv"),
                                  length_scale=1e-3)
        for a, b in zip(plain, got):
            if isinstance(a, np.ndarray):
                np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(plain.g[:, 2], tr.g[:, 2], rtol=1e-15)
    # derivative columns with their units, in metres
    full = ["t[s],psi[rad],theta[rad],z[m],psi_dot[rad/s],theta_dot[rad/s],z_dot[m/s],"
            "psi_ddot[rad/s^2],theta_ddot[rad/s^2],z_ddot[m/s^2]"] + [
        ",".join(repr(float(v)) for v in (t, *g, *gd, *gdd)) for t, g, gd, gdd in zip(tr.t, tr.g, tr.g_dot, tr.g_ddot)]
    got = read_trajectory_csv(write(tmp_path, "\n".join(full), "full.csv"))
    np.testing.assert_array_equal(got.g_ddot, tr.g_ddot)
    assert got.derivative_error is None


@pytest.mark.parametrize("header, scale, match", [
    # a file in mm read as metres would put the platform 645 m high: refused, with the way out
    ("t[s],psi[rad],theta[rad],z[mm]", 1.0, r"column z\[mm\] is in mm, but this file is read with z in m; "
                                            r"a file in mm is read with the matching length unit"),
    ("t[s],psi[rad],theta[rad],z[m]", 1e-3, r"column z\[m\] is in m, but this file is read with z in mm"),
    ("t[s],psi[deg],theta[rad],z[m]", 1.0, r"column psi\[deg\] is in deg, but this file is read with psi in rad"),
    ("t[ms],psi,theta,z", 1.0, r"column t\[ms\] is in ms, but this file is read with t in s"),
    ("t,psi,theta,z,psi_dot[rad/s],theta_dot[rad/s],z_dot[mm/s]", 1.0, r"z_dot\[mm/s\] is in mm/s.* z_dot in m/s"),
    ("t,psi,theta,z[m],z[mm]", 1.0, "duplicate column names"),
])
def test_header_units_that_disagree_are_refused(tmp_path, header, scale, match):
    ncol = len(header.split(","))
    rows = [",".join([str(k * 0.01), "0.1", "0.5"] + ["0.6"] * (ncol - 3)) for k in range(8)]
    with pytest.raises(TrajectoryFileError, match=match):
        read_trajectory_csv(write(tmp_path, header + "\n" + "\n".join(rows)), length_scale=scale)


def test_header_units_of_other_columns_and_unknown_length_units_are_not_checked(tmp_path):
    tr = LAW.sample(dt=0.01)
    rows = [r + ",1" for r in _rows(tr)]
    got = read_trajectory_csv(write(tmp_path, "t[s],psi[rad],theta[rad],z[in],q1[furlong]\n" + "\n".join(rows)),
                              length_scale=0.0254)  # inches: no unit name to compare with
    np.testing.assert_allclose(got.g[:, 2], tr.g[:, 2] * 0.0254, rtol=1e-15)
    with pytest.raises(ValueError, match="3 coordinates need as many units, got 2"):
        read_trajectory_csv(write(tmp_path, "t,psi,theta,z\n" + "\n".join(_rows(tr))), units=("rad", "rad"))


def test_batched_fornberg_weights_are_the_scalar_ones_to_the_last_bit():
    """The derivatives of a file are computed for all samples at once: the same weights as
    Fornberg's scalar recursion (the reference, one stencil at a time) on a non-uniform grid."""
    from parakin.analysis.trajectory import _fornberg, _fornberg_batch

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(1e-4, 1e-2, 300))
    idx = np.clip(np.arange(len(t)) - 2, 0, len(t) - 5)[:, None] + np.arange(5)
    batch = _fornberg_batch(t, t[idx], 2)
    scalar = np.array([_fornberg(t[i], t[idx[i]], 2) for i in range(len(t))])
    np.testing.assert_array_equal(batch, scalar)
    # and what they are for: exact derivatives of a degree-4 polynomial (rounding only)
    y = (1 + 2 * t - 3 * t**2 + 0.5 * t**3 - 0.25 * t**4)[:, None]
    d1, d2, _ = differentiate(t, y)
    # rounding of |y| ~ 1 amplified by 1/h and 1/h^2 at the smallest spacing h = 1e-4: ~1e-12 and
    # ~1e-8 (measured 3e-12, 3e-9)
    np.testing.assert_allclose(d1[:, 0], 2 - 6 * t + 1.5 * t**2 - t**3, rtol=0, atol=1e-10)
    np.testing.assert_allclose(d2[:, 0], -6 + 3 * t - 3 * t**2, rtol=0, atol=1e-7)


def test_lines_of_empty_cells_are_blank_lines(tmp_path):
    """Spreadsheets end a sheet with lines of empty cells (",,,"): skipped like empty lines."""
    tr = LAW.sample(dt=0.01)
    rows = _rows(tr)
    text = "t[s],psi[rad],theta[rad],z[m]\n" + "\n".join(rows[:5]) + "\n,,,\n , ,,\n" + "\n".join(rows[5:]) + "\n,,,\n"
    got = read_trajectory_csv(write(tmp_path, text))
    np.testing.assert_array_equal(got.g, tr.g)
