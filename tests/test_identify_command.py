"""``parakin identify`` and the identified files (issue 28's open items): the rotor inertias in the
inertia file's [transmission] table, every printed estimate with its unit, the command's own option
names in its messages, an unused --cutoff refused, and the Python messages naming the keywords."""

from __future__ import annotations

import json

import _identification_data as sim
import numpy as np
import pytest

import parakin
from parakin.cli import main
from parakin.dynamics.motor import Transmission, transmission_file
from parakin.identification.base import base_parameters
from parakin.identification.data import Measurement
from parakin.identification.estimate import IdentificationError
from parakin.identification.run import identify

K_T = 0.4  # N m/A
J_M = np.array([1.2e-3, 1.5e-3, 0.9e-3])  # kg m^2
LEAD, RATIO = 0.02, 2.0


@pytest.fixture(scope="module")
def record():
    """300 samples of the test motion with measured rates, and the motor currents of lossless drives
    written out here: i = (k f + J_m q_ddot / k) / K_t (parakin.dynamics.motor's balance at efficiency 1),
    friction without the offset (an offset and a vertical slider's rotor are not told apart)."""
    mech = parakin.get("prs3")
    t, g, gd, gdd = sim.motion(mech, n=300)
    m = mech.motion(g, gd, gdd)
    k = LEAD / (2 * np.pi * RATIO)
    force = sim.forces(mech, g, gd, gdd, m.q_a_dot) - sim.FRICTION[2]
    current = (k * force + J_M * m.q_a_ddot / k) / K_T
    return mech, t, m, current


@pytest.fixture(scope="module")
def base(record):
    return base_parameters(record[0], samples=60)


def _csv(path, t, m, effort, prefix):
    cols = [("t[s]", t[:, None]), ("q{}[m]", m.q), ("q{}_dot[m/s]", m.q_a_dot), ("q{}_ddot[m/s^2]", m.q_a_ddot),
            (prefix + "{}", effort)]
    header = ",".join(c.format(i + 1) if "{}" in c else c for c, a in cols for i in range(a.shape[1]))
    np.savetxt(path, np.column_stack([a for _, a in cols]), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


def _drives(tmp_path):
    (tmp_path / "drives.toml").write_text(f"[transmission]\nlead = {LEAD}\nratio = {RATIO}\nefficiency = 1.0\n")
    return str(tmp_path / "drives.toml")


def test_rotor_inertias_go_into_the_inertia_file_and_every_value_has_its_unit(record, tmp_path, capsys):
    """Noise-free currents: the written file's [transmission] table holds the rotor inertias (1e-6
    relative: the least squares' rounding on the smallest columns) with the lead and ratio given; the
    file loads for simulate (bodies and drives); every printed estimate and table row has its SI
    unit (masses kg, first moments kg m, inertias kg m^2, Coulomb N, viscous N s/m, J_m kg m^2)."""
    mech, t, m, current = record
    data = _csv(tmp_path / "i.csv", t, m, current, "i")
    out = tmp_path / "out"
    assert main(["identify", str(data), "--inertia", _drives(tmp_path), "--torque-constant", str(K_T), "--rotor",
                 "--friction", "coulomb,viscous", "--no-plots", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    drives = transmission_file(out / "identified_inertia.toml", ["P"] * 3)
    np.testing.assert_allclose([d.rotor_inertia for d in drives], J_M, rtol=1e-6)
    assert [(d.lead, d.ratio, d.efficiency) for d in drives] == [(LEAD, RATIO, 1.0)] * 3
    mech.inertial_parameters(out / "identified_inertia.toml")  # the bodies load too
    summary = json.loads((out / "summary.json").read_text())["parameters"]
    inertial = [n for n in summary if not n.startswith(("F_", "J_m"))]  # the base parameters' formulas
    assert len(inertial) == 19
    # the unit of a formula's leading symbol (prs3's formulas all start with a coefficient-1 term)
    expected = {n: ("kg" if n.startswith("m_") else "kg m" if n[:3] in ("mx_", "my_", "mz_") else "kg m^2")
                for n in inertial}
    expected.update({f"F_c{i}": "N" for i in (1, 2, 3)} | {f"F_v{i}": "N s/m" for i in (1, 2, 3)}
                    | {f"J_m{i}": "kg m^2" for i in (1, 2, 3)})
    assert {n: p["unit"] for n, p in summary.items()} == expected
    for name, unit in expected.items():  # the printed line: name, value +- std, unit
        line = next(ln for ln in printed.splitlines() if ln.strip().startswith(name + " "))
        assert line.endswith(" " + unit), line
    table = (out / "parameters.csv").read_text().splitlines()
    assert table[0] == "name,value,std,unit" and all(r.rsplit(",", 1)[1] == expected[r.split('"')[1]]
                                                     for r in table[1:])


def test_torques_without_a_transmission_name_the_command_s_option(record, tmp_path, capsys):
    """The command names --inertia and its [transmission] table (not identify()'s keyword), for motor
    torques, currents and --rotor; currents without K_t name --torque-constant; one line each."""
    mech, t, m, current = record
    torque = _csv(tmp_path / "tau.csv", t, m, current * K_T, "tau_m")
    amps = _csv(tmp_path / "i.csv", t, m, current, "i")
    runs = [([str(torque)], "motor torques need the transmission"),
            ([str(amps), "--torque-constant", "0.4"], "motor currents need the transmission"),
            ([str(amps), "--inertia", _drives(tmp_path)], "currents need the motors' torque constant")]
    for argv, what in runs:
        assert main(["identify", *argv, "--no-plots", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and what in err and "=" not in err, err
        assert ("--torque-constant" if "constant" in what else "--inertia FILE.toml with a [transmission]") in err


def test_the_python_messages_name_the_keywords(record, base):
    mech, t, m, current = record
    data = Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, current, "current")
    with pytest.raises(IdentificationError, match=r"need the transmission \(lead, ratio\): give transmission=$"):
        identify(data, mech, base=base)
    tr = Transmission(lead=LEAD, ratio=RATIO, efficiency=1.0)
    with pytest.raises(IdentificationError, match="give torque_constant=$"):
        identify(data, mech, base=base, transmission=tr)


def test_a_cutoff_for_a_file_with_rates_is_refused(record, tmp_path, capsys):
    """--cutoff filters computed rates only: with the file's own rates it is refused in one line,
    -1 as well as a valid 5 Hz (before: accepted and unused)."""
    mech, t, m, current = record
    data = _csv(tmp_path / "f.csv", t, m, sim.forces(mech, *sim.motion(mech, n=300)[1:], m.q_a_dot), "f")
    for cutoff in ("-1", "5"):
        assert main(["identify", str(data), "--cutoff", cutoff, "--no-plots", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "filters only computed ones; leave it out" in err, err
    with pytest.raises(IdentificationError, match="leave it out"):
        identify(data, mech, cutoff=5.0)


def test_the_rates_error_warning_on_the_command_line(tmp_path, capsys):
    """Positions and forces only, a 3 Hz cutoff below the motion's 2.5 Hz top harmonic's margin: the
    command prints the warning as one stderr line, keeps it in the summary, and summary.json gives
    each parameter's rates' error and noise part, whose quadrature sum is its standard deviation."""
    mech = parakin.get("prs3")
    t, g, gd, gdd = sim.motion(mech, n=400, period=4.0)
    m = mech.motion(g, gd, gdd)
    F = sim.forces(mech, g, gd, gdd, m.q_a_dot) + 0.05 * np.random.default_rng(5).standard_normal((400, 3))
    header = "t[s],q1[m],q2[m],q3[m],f1[N],f2[N],f3[N]"
    np.savetxt(tmp_path / "d.csv", np.column_stack([t, m.q, F]), delimiter=",", header=header, comments="",
               fmt="%.17g")
    out = tmp_path / "out"
    with pytest.warns(UserWarning, match="rates computed from the positions"):
        assert main(["identify", str(tmp_path / "d.csv"), "--cutoff", "3", "--no-plots", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and captured.err.startswith("parakin identify: warning: the rates computed")
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["warnings"]) == 1 and "warning: the rates computed" in (out / "summary.txt").read_text()
    for p in summary["parameters"].values():
        assert p["std"] == pytest.approx(np.hypot(p["noise_std"], p["rate_error"]), rel=1e-12)


def test_a_negative_rotor_inertia_keeps_the_file_from_being_written(record, base):
    """The [transmission] table refuses a negative rotor inertia (parakin.dynamics.motor's check): the
    file text is refused in one line naming the values, rather than written and failing to load."""
    from dataclasses import replace

    from parakin.identification.run import inertia_file_text

    mech, t, m, current = record
    tr = Transmission(lead=LEAD, ratio=RATIO, efficiency=1.0)
    ident = identify(Measurement(t, m.q, m.q_a_dot, m.q_a_ddot, current, "current"), mech, base=base,
                     width=sim.WIDTH, transmission=tr, torque_constant=K_T, rotor=True, friction=("coulomb", "viscous"))
    assert "rotor_inertia = [" in inertia_file_text(ident)
    theta = ident.estimate.theta.copy()
    theta[-2] = -1e-4
    with pytest.raises(IdentificationError, match=r"rotor inertias .* not physical") as exc:
        inertia_file_text(replace(ident, estimate=replace(ident.estimate, theta=theta)))
    assert "\n" not in str(exc.value)


def test_rates_without_accelerations_are_refused_not_recomputed(record, tmp_path, capsys):
    """A file with q1_dot.. but no q1_ddot..: its measured rates would have been dropped and recomputed
    from the positions without a word; it is one line naming both ways out."""
    mech, t, m, current = record
    path = tmp_path / "rates.csv"
    cols = np.column_stack([t, m.q, m.q_a_dot, current])
    header = ",".join(["t[s]"] + [f"q{i}[m]" for i in (1, 2, 3)] + [f"q{i}_dot[m/s]" for i in (1, 2, 3)]
                      + [f"i{i}" for i in (1, 2, 3)])
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.17g")
    assert main(["identify", str(path), "--no-plots", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rates q1_dot.. without accelerations q1_ddot..: give both" in err, err
