"""Absurd but finite inputs never give inf/NaN results with exit 0 (issue 30, Critical 4), a bad
PARAKIN_NUM_THREADS is one line for every command, and three messages say what is true.

On 0.3.0 each case here wrote inf or NaN with exit 0 (NumPy's RuntimeWarnings on stderr, even
with --quiet), ended in a traceback ("All-NaN slice encountered", OverflowError, a
ValueError from the thread count), or gave a message that was not true.  The command line
runs in-process (``parakin.cli.main``) with every warning recorded: a refused input is exit
2, one line on stderr, no warning, no output folder.

The ranges claimed safe (``parakin.dynamics.inertia.PLAUSIBLE``) are checked independently at
their ends: every input at the end of its range at once gives finite forces, torques, speeds,
powers and RMS values along the Sprint Z3 motion, and the RMS of a constant signal is that
constant (not the code's own output).
"""

from __future__ import annotations

import itertools
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import parakin
from parakin.analysis import retime as rt
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw
from parakin.cli import main
from parakin.dynamics.inertia import PLAUSIBLE, InertiaError
from parakin.dynamics.motor import (
    SPRINT_Z3_TRANSMISSION,
    Transmission,
    TransmissionError,
    cycle_rms,
    motor_load,
)

DT = ["--dt", "0.01"]  # 448 samples: the cases fail (or not) the same as at 0.001 s, 10 times faster
QUIET = ["--no-plots", "--quiet"]


def run_cli(capsys, argv):
    """(exit status, stdout, stderr lines, recorded warnings) of ``parakin argv`` in-process."""
    capsys.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err.splitlines(), [w for w in caught if issubclass(w.category, RuntimeWarning)]


def refused(capsys, tmp_path, argv, *needles):
    """``argv`` (simulate, or any command with its own --out) is refused: exit 2, one stderr line
    with every needle, no RuntimeWarning, nothing written."""
    out = tmp_path / "out"
    code, _, err, caught = run_cli(capsys, [*argv, "--out", str(out)])
    assert code == 2, err
    assert len(err) == 1, err
    assert "error:" in err[0] and all(n in err[0] for n in needles), err[0]
    assert "RuntimeWarning" not in err[0] and not caught, [str(w.message) for w in caught]
    assert not out.exists()
    return err[0]


def inertia_file(tmp_path, text, name="inertia.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


# --- the transmission of an inertia file ------------------------------------------------
@pytest.mark.parametrize("table, key", [
    ("lead = 1e308", "lead"),  # 0.3.0: inf motor torques, NaN RMS, exit 0
    ("lead = 0.02\nratio = 1e-308", "ratio"),  # inf torques
    ("lead = 0.02\nrotor_inertia = 1e308", "rotor_inertia"),  # inf torques
    ("lead = 5e-324", "lead"),  # traceback: All-NaN slice encountered
    ("lead = 0.02\nefficiency = 5e-324", "efficiency"),  # k f / eta: inf
    ("lead = 0.02\nratio = 1e6", "ratio"),  # finite but no drive: refused by its range
])
def test_an_implausible_transmission_is_one_line_naming_the_file_and_key(capsys, tmp_path, table, key):
    path = inertia_file(tmp_path, f"[transmission]\n{table}\n")
    line = refused(capsys, tmp_path, ["simulate", "--inertia", path, *DT, *QUIET], path, key, "plausible range")
    lo, hi, _, _ = PLAUSIBLE[key]
    assert f"[{lo:g}, {hi:g}]" in line


@pytest.mark.parametrize("table, key", [
    ('[bodies.platform]\nmass = 1e6', "mass"),
    ('[bodies."rod 1"]\ncom = [0, 0, 1e3]', "com"),
    ('[bodies.platform]\ninertia = { diag = [1e7, 1e7, 1e7] }', "inertia"),
])
def test_implausible_inertia_is_one_line_naming_the_file_body_and_key(capsys, tmp_path, table, key):
    path = inertia_file(tmp_path, table + "\n")
    refused(capsys, tmp_path, ["simulate", "--inertia", path, *DT, *QUIET], path, key, "plausible range")


# --- the dynamics options ---------------------------------------------------------------
@pytest.mark.parametrize("argv, option", [
    (["--tool-force", "1e308,0,0"], "--tool-force"),  # 0.3.0: inf RMS forces and torques, exit 0
    (["--gravity", "0,0,1e308"], "--gravity"),  # traceback: All-NaN slice encountered
    (["--tool-force", "1,0,0", "--tool-point", "1e308,0,0"], "--tool-point"),  # inf RMS
    (["--tool-force", "1,0,0", "--tool-point", "20000,0,0", "--length-unit", "mm"], "--tool-point"),  # 20 m
    (["--gravity", "0,0,-2e3"], "--gravity"),  # 200 g
])
def test_implausible_dynamics_options_are_one_line_naming_the_option(capsys, tmp_path, argv, option):
    refused(capsys, tmp_path, ["simulate", *argv, *DT, *QUIET], option, "plausible range")


def test_psi_dot_max_beyond_double_precision_is_one_line(capsys, tmp_path):
    # 0.3.0: OverflowError traceback from psi_dot_max**2
    refused(capsys, tmp_path, ["simulate", "--psi-dot-max", "1e308rad/s", *QUIET], "psi_dot_max")
    with pytest.raises(ValueError, match="too short to reach psi_dot_max"):
        MotionLaw(psi_dot_max=1e308, psi_ddot_max=11.96)


def test_every_sample_invalid_with_allow_invalid_is_one_line(capsys, tmp_path):
    # 0.3.0: traceback (All-NaN slice encountered in the peaks)
    refused(capsys, tmp_path, ["simulate", "--z", "1e308", "--allow-invalid", *DT, *QUIET], "every sample is invalid")


def trajectory(tmp_path, psi_dot):
    """9 samples at one pose of the 3-PRS with a given (huge) precession rate, derivatives given."""
    path = tmp_path / f"rate{psi_dot:g}.csv"
    rows = [f"{0.01 * k:g},0.3,0.5,0.645,{psi_dot!r},0,0,0,0,0" for k in range(9)]
    path.write_text("t,psi,theta,z,psi_dot,theta_dot,z_dot,psi_ddot,theta_ddot,z_ddot\n" + "\n".join(rows) + "\n")
    return str(path)


def test_forces_that_overflow_at_evaluated_samples_are_an_error_not_nan_in_the_csv(capsys, tmp_path):
    # at 1e140 rad/s the kinematics are finite, the Newton-Euler wrenches (rates squared) are not:
    # 0.3.0 wrote NaN forces and zero motor torques at samples the kinematics call valid, exit 0
    mech = parakin.get("prs3")
    g, gd = np.array([[0.3, 0.5, 0.645]]), np.array([[1e140, 0.0, 0.0]])
    with np.errstate(over="ignore"):  # (the API's accuracy estimate squares the rates)
        assert mech.motion(g, gd, 0 * gd, errors="mask").valid.all()  # (what the case is about)
    refused(capsys, tmp_path, ["simulate", "--trajectory", trajectory(tmp_path, 1e140), *QUIET],
            "actuator force f1", "is not finite at t = 0 s (sample 0)")


def test_large_but_finite_results_give_finite_rms_and_peaks(capsys, tmp_path):
    # at 1e100 rad/s every result is finite but the squares in the RMS and in |v_dot| are not:
    # 0.3.0 wrote RMS force and torque inf and warned; the signal is constant, so its RMS is its value
    out = tmp_path / "out"
    code, _, err, caught = run_cli(capsys, ["simulate", "--trajectory", trajectory(tmp_path, 1e100), *QUIET,
                                            "--out", str(out)])
    assert code == 0 and not err and not caught, (err, [str(w.message) for w in caught])
    info = json.loads((out / "summary.json").read_text())
    for row in info["dynamics"]["actuators"]:
        assert math.isfinite(row["rms_force"]) and row["rms_force"] == pytest.approx(row["peak_abs_force"], rel=1e-12)
    for row in info["dynamics"]["motor"]["motors"]:
        assert row["rms_torque_Nm"] == pytest.approx(row["peak_abs_torque_Nm"], rel=1e-12)
    peaks = {p["quantity"]: p["peak"] for p in info["peaks"]}
    a = mech_acceleration(1e100)
    assert peaks["|v_dot|"] == pytest.approx(math.hypot(*a), rel=1e-12)


def mech_acceleration(psi_dot):
    """v_dot of O' at the trajectory's pose and rate, by the API (its norm is what the summary checks)."""
    mech = parakin.get("prs3")
    with np.errstate(over="ignore"):  # (the API's accuracy estimate squares the rates)
        m = mech.motion(np.array([0.3, 0.5, 0.645]), np.array([psi_dot, 0.0, 0.0]), np.zeros(3))
    return tuple(m.acceleration[:3])


# --- PARAKIN_NUM_THREADS ------------------------------------------------------------------
@pytest.mark.parametrize("value", ["abc", "0", "-3", "1e9"])
@pytest.mark.parametrize("argv", [["simulate", *DT, *QUIET], ["simulate", "--mechanism", "delta", *QUIET],
                                  ["forward", "--q", "0.4,0.45,0.42"], ["info"]])
def test_a_bad_thread_count_is_the_same_line_for_every_command(capsys, tmp_path, monkeypatch, value, argv):
    # 0.3.0: simulate ended in a traceback (its conditioning stage read the variable unguarded)
    monkeypatch.setenv("PARAKIN_NUM_THREADS", value)
    out = tmp_path / "out"
    code, _, err, _ = run_cli(capsys, [*argv, *(["--out", str(out)] if argv[0] == "simulate" else [])])
    assert code == 2 and len(err) == 1, err
    assert err[0] == (f"parakin {argv[0]}: error: PARAKIN_NUM_THREADS must be a positive integer (threads), got "
                      f"{value!r}; unset it to use every available core")
    assert not out.exists()


# --- messages ---------------------------------------------------------------------------
def test_preset_for_a_mechanism_with_a_default_path_says_so(capsys, tmp_path):
    # 0.3.0: "give delta a --trajectory": simulate has a default path for the Delta
    line = refused(capsys, tmp_path, ["simulate", "--mechanism", "delta", "--preset", "sprint-z3", *QUIET])
    assert "leave out --preset for delta's default path" in line
    code, _, err, _ = run_cli(capsys, ["simulate", "--mechanism", "delta", *QUIET, "--out", str(tmp_path / "d")])
    assert code == 0, err  # (and it is true)


def test_retime_without_a_path_for_the_mechanism_names_where_to_get_one(capsys, tmp_path):
    line = refused(capsys, tmp_path, ["retime", "--mechanism", "delta", "--q-dot-max", "1rad/s", "--q-ddot-max", "1rad/s2",
                                      *QUIET])
    assert "retime has no other built-in path" in line
    assert "'parakin simulate --mechanism delta' writes" in line


def test_toppra_failure_without_force_max_does_not_ask_to_raise_it(monkeypatch):
    # a motion toppra finds no solution for (forced here: the real cases are rare numerics):
    # 0.3.0 said "raise force_max" whatever the limits were
    algorithm = pytest.importorskip("toppra.algorithm")
    monkeypatch.setattr(algorithm.TOPPRA, "compute_parameterization",
                        lambda self, *a, **k: (None, None, None, None))
    mech = parakin.get("prs3")
    law = SPRINT_Z3_MOTION
    path = rt.sprint_z3_path(law.psi_total, law.theta, law.z)
    with pytest.raises(ValueError, match="no motion along this path") as exc:
        rt.retime(mech, path, q_dot_max=0.5, q_ddot_max=20.0, gridpoints=20)
    assert "force_max" not in str(exc.value) and "gridpoints" in str(exc.value)
    with pytest.raises(ValueError, match="raise motor_torque_max") as exc:
        rt.retime(mech, path, q_dot_max=0.5, q_ddot_max=20.0, gridpoints=20, motor_torque_max=50.0,
                  transmission=SPRINT_Z3_TRANSMISSION)
    assert "force_max" not in str(exc.value)
    with pytest.raises(ValueError, match="raise force_max"):
        rt.retime(mech, path, q_dot_max=0.5, q_ddot_max=20.0, gridpoints=20, force_max=1e4)


def test_workspace_box_in_the_wrong_unit_says_so(capsys, tmp_path):
    # metres typed with --length-unit mm: every pose "joint at limit"; 0.3.0 gave no hint
    argv = ["workspace", "--resolution", "3", "--no-plots", "--quiet", "--out"]
    code, out, err, _ = run_cli(capsys, [*argv, str(tmp_path / "a"), "--range", "z=0.5,0.75", "--length-unit", "mm"])
    assert code == 0 and "WARNING: z stays below" in out and "(use --length-unit m)" in out, (out, err)
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["unit_warnings"]
    code, out, err, _ = run_cli(capsys, [*argv, str(tmp_path / "b"), "--range", "z=500,750"])
    assert code == 0 and "(use --length-unit mm)" in out, (out, err)
    code, out, err, _ = run_cli(capsys, [*argv, str(tmp_path / "c")])  # the declared box: no hint
    assert code == 0 and "--length-unit" not in out, out


# --- the public API ---------------------------------------------------------------------
@pytest.mark.parametrize("kw", [dict(lead=1e308), dict(lead=5e-324), dict(ratio=1e-308), dict(rotor_inertia=1e308),
                                dict(efficiency=1e-300)])
def test_implausible_transmissions_are_refused(kw):
    key = next(iter(kw))
    with pytest.raises(TransmissionError, match=f"transmission: {key}: .* outside the plausible range"):
        Transmission(**{"lead": 0.02, **kw})


def test_motor_load_refuses_a_result_that_overflows():
    # 0.3.0 returned power = inf (torque 3.5e297 times speed 3.1e12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match=r"motor power of actuator 1 is not finite at sample 1"):
            motor_load([[1.0], [1e300]], [[1.0], [1e10]], [[0.0], [0.0]], Transmission(lead=0.02))


def test_cycle_rms_of_large_finite_values_is_finite():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rms = cycle_rms(np.array([0.0, 1.0, 2.0]), np.array([[1e200, -3e200], [1e200, -3e200], [1e200, -3e200]]))
    np.testing.assert_allclose(rms, [1e200, 3e200], rtol=1e-15)


G = np.array([[0.1, 0.3, 0.6]] * 2)


@pytest.mark.parametrize("kw, match", [
    (dict(gravity=[0, 0, 1e308]), "gravity: 1e.308 m/s.2 is outside"),  # 0.3.0 with errors='mask': all masked
    (dict(gravity=[0, 0, 2e3]), "gravity"),
    (dict(wrench=[1e308, 0, 0, 0, 0, 0]), r"wrench \(force part\)"),  # 0.3.0: forces of 1e306, valid
    (dict(wrench=[0, 0, 0, 0, 0, 1e10]), r"wrench \(moment part"),
    (dict(inertia={"platform": {"mass": 1e6}}), "mass"),
    (dict(inertia={"platform": {"inertia": {"diag": [2e6, 2e6, 2e6]}}}), "inertia"),
])
def test_inverse_dynamics_refuses_implausible_inputs(kw, match):
    mech = parakin.get("prs3")
    for errors in ("raise", "mask"):
        with pytest.raises(ValueError, match=match):
            mech.inverse_dynamics(G, 0.1 + 0 * G, 0.1 + 0 * G, errors=errors, **kw)


def test_implausible_pi_vector_is_refused_without_a_warning():
    mech = parakin.get("prs3")
    pi = np.array(mech.inertial_parameters(), dtype=float)
    pi[0], pi[1] = 1e-300, 1.0  # 0.3.0: com = 1e300 (and warned for the division of a tinier mass)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InertiaError, match="body 'platform': mass"):
            mech.inertial_parameters(pi)


def test_wrench_at_point_refuses_implausible_inputs():
    mech = parakin.get("prs3")
    with pytest.raises(ValueError, match="wrench_at_point: force"):
        mech.wrench_at_point([1e308, 0, 0], [0, 0, 0.2], axes="base")
    with pytest.raises(ValueError, match="wrench_at_point: point"):
        mech.wrench_at_point([1, 0, 0], [0, 0, 1e308], axes="base")


# --- the ends of the ranges are safe --------------------------------------------------------
def extreme_inertia(mech):
    """Every body at the end of the ranges: 100 t, its centre of mass 100 m out on each axis, 1e6 kg m^2."""
    lo, hi = PLAUSIBLE["mass"][1], PLAUSIBLE["com"][1]
    return {b.name: {"mass": lo, "com": [hi, -hi, hi], "inertia": {"diag": [PLAUSIBLE["inertia"][1]] * 3}}
            for b in mech.spec.bodies}


def test_every_input_at_the_end_of_its_range_gives_finite_results():
    mech = parakin.get("prs3")
    traj = SPRINT_Z3_MOTION.sample(dt=0.01)
    m = mech.motion(traj.g, traj.g_dot, traj.g_ddot)
    f_hi, m_hi, p_hi, g_hi = (PLAUSIBLE[k][1] for k in ("force", "moment", "point", "gravity"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (no RuntimeWarning either)
        wrench = mech.wrench_at_point([f_hi, -f_hi, f_hi], [p_hi, p_hi, -p_hi], g=traj.g)
        assert np.abs(wrench[:, 3:]).max() <= m_hi  # the moment's range holds what the point and force give
        d = mech.inverse_dynamics(traj.g, traj.g_dot, traj.g_ddot, inertia=extreme_inertia(mech),
                                  gravity=[g_hi, -g_hi, g_hi], wrench=wrench)
        assert np.isfinite(d.force).all() and np.isfinite(d.power).all()
        ends = {k: PLAUSIBLE[k][:2] for k in ("lead", "ratio", "efficiency", "rotor_inertia")}
        for lead, ratio, eta, rotor in itertools.product(*ends.values()):
            t = Transmission(lead=lead, ratio=ratio, efficiency=eta, rotor_inertia=rotor)
            load = motor_load(d.force, m.q_a_dot, m.q_a_ddot, t)
            for x in load:
                assert np.isfinite(x).all() and np.isfinite(cycle_rms(traj.t, x)).all()
        assert np.isfinite(cycle_rms(traj.t, d.force)).all()


def test_the_command_line_at_the_end_of_the_ranges_writes_finite_files(capsys, tmp_path):
    mech = parakin.get("prs3")
    lines = [f'[bodies."{name}"]\nmass = {t["mass"]:g}\ncom = {t["com"]}\ninertia = {{ diag = {t["inertia"]["diag"]} }}'
             for name, t in extreme_inertia(mech).items()]
    lines.append(f"[transmission]\nlead = {PLAUSIBLE['lead'][0]:g}\nratio = {PLAUSIBLE['ratio'][1]:g}\n"
                 f"efficiency = {PLAUSIBLE['efficiency'][0]:g}\nrotor_inertia = {PLAUSIBLE['rotor_inertia'][1]:g}")
    path = inertia_file(tmp_path, "\n".join(lines) + "\n")
    out = tmp_path / "out"
    f, p, g = (f"{PLAUSIBLE[k][1]:g}" for k in ("force", "point", "gravity"))
    code, _, err, caught = run_cli(capsys, ["simulate", "--inertia", path, "--tool-force", f"{f},-{f},{f}",
                                            "--tool-point", f"{p},{p},-{p}", "--gravity", f"{g},-{g},{g}", *DT,
                                            *QUIET, "--out", str(out)])
    assert code == 0 and not err and not caught, err
    rows = (out / "trajectory.csv").read_text().splitlines()[1:]
    data = np.array([r.split(",") for r in rows], dtype=float)
    # 25 kinematic, 12 dynamics columns and, with --tool-force, the tool deflection's 4 (tool_dx.. tool_axial)
    assert data.shape[1] == 25 + 12 + 4 and np.isfinite(data).all()
    assert "NaN" not in (out / "summary.json").read_text() and "Infinity" not in (out / "summary.json").read_text()


def test_the_dynamics_page_states_the_ranges_of_the_code():
    page = (Path(__file__).resolve().parents[1] / "docs" / "dynamics.md").read_text()
    for key, (lo, hi, unit, why) in PLAUSIBLE.items():
        assert f"| `{key}` | {lo:g} | {hi:g} | {unit or '-'} | {why} |" in page, key


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_no_command_writes_a_summary_with_a_non_finite_value(tmp_path, bad):
    """The one result writer of simulate, retime and workspace refuses a summary holding NaN or inf
    anywhere (nested too), and writes nothing; on 0.3.0 it wrote `NaN`/`Infinity` (not JSON)."""
    from parakin.cli._common import UsageError, write_results

    out = tmp_path / "out"
    info = {"peaks": {"force": [1.0, bad]}, "ok": 1.0}
    with pytest.raises(UsageError, match=r"summary\.peaks\.force\[1\] is"):
        write_results(out, {"trajectory.csv": b"t\n0\n"}, info, "")
    assert not out.exists()
