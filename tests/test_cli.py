"""The `parakin` command end to end (in a temporary folder)."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from parakin import prs3
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw
from parakin.cli import main
from parakin.cli._common import CSV_COLUMNS

# the console script installed next to this interpreter (the venv's bin/)
PARAKIN = shutil.which("parakin", path=str(Path(sys.executable).parent)) or shutil.which("parakin")

HEADER = ("t,psi,theta,z,q1,q2,q3,q1_dot,q2_dot,q3_dot,q1_ddot,q2_ddot,q3_ddot,vx,vy,vz,wx,wy,wz,"
          "vx_dot,vy_dot,vz_dot,wx_dot,wy_dot,wz_dot")
DYNAMICS_HEADER = "f1,f2,f3,p1,p2,p3,tau_m1,tau_m2,tau_m3,n_m1,n_m2,n_m3"


def read_header(path):
    """The header of a CSV file as (names, units): cells ``name[unit]`` (a cell without
    brackets has unit None).  Written here without parakin's own parser."""
    with path.open() as fh:
        cells = next(csv.reader(fh))
    parts = [re.fullmatch(r"([^\[\]]+)(?:\[([^\[\]]*)\])?", c) for c in cells]
    assert all(parts), cells
    return [m.group(1) for m in parts], [m.group(2) for m in parts]


def read_csv(path):
    """(column names without their units, data): old (plain) and new (name[unit]) headers alike."""
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return read_header(path)[0], np.array(rows[1:], dtype=float)


@pytest.fixture(scope="module")
def preset_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert PARAKIN, "the parakin command is not installed"
    proc = subprocess.run([PARAKIN, "simulate", "--preset", "sprint-z3", "--out", str(out)],
                          capture_output=True, text=True)
    return out, proc


def test_preset_run_writes_everything(preset_run):
    out, proc = preset_run
    assert proc.returncode == 0, proc.stderr
    for name in ("trajectory.csv", "summary.txt", "summary.json", "fig4a_actuated_joints.png",
                 "fig4b_reference_point_linear.png", "fig4c_platform_angular.png"):
        assert (out / name).stat().st_size > 0, name
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.part"))
    assert "peak" in proc.stdout and "verification" in proc.stdout


# every column's unit, as a reader of the file needs it (lengths in m; --length-unit mm: below)
UNITS = ("s,rad,rad,m,m,m,m,m/s,m/s,m/s,m/s^2,m/s^2,m/s^2,m/s,m/s,m/s,rad/s,rad/s,rad/s,"
         "m/s^2,m/s^2,m/s^2,rad/s^2,rad/s^2,rad/s^2")
DYNAMICS_UNITS = "N,N,N,W,W,W,N m,N m,N m,rpm,rpm,rpm"


def test_csv_header_and_agreement_with_the_api(preset_run):
    out, _ = preset_run
    header, data = read_csv(out / "trajectory.csv")
    # the kinematic columns first, then the dynamics' (issue 13 item 3: tests/test_cli_dynamics.py)
    assert ",".join(header) == HEADER + "," + DYNAMICS_HEADER
    assert ",".join(header[:len(CSV_COLUMNS)]) == HEADER == ",".join(CSV_COLUMNS)
    # one header line whose cells carry their units: name[unit]
    assert ",".join(read_header(out / "trajectory.csv")[1]) == UNITS + "," + DYNAMICS_UNITS
    assert (out / "trajectory.csv").read_text().startswith("t[s],psi[rad],theta[rad],z[m],q1[m],")
    tr = SPRINT_Z3_MOTION.sample(dt=1e-3)
    np.testing.assert_array_equal(data[:, 0], tr.t)  # %.17g round-trips exactly
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    expected = np.hstack([tr.t[:, None], tr.g, m.q, m.q_a_dot, m.q_a_ddot, m.twist, m.acceleration])
    np.testing.assert_array_equal(data[:, :len(CSV_COLUMNS)], expected + 0.0)


def test_summary_peaks_and_verification(preset_run):
    out, _ = preset_run
    info = json.loads((out / "summary.json").read_text())
    assert info["samples"] == len(SPRINT_Z3_MOTION.times()) and info["invalid_samples"] == 0
    assert info["phases_s"]["t2"] == pytest.approx(30 / 7)
    assert "phases [s]:   computed   printed in the paper" in (out / "summary.txt").read_text()
    tr = SPRINT_Z3_MOTION.sample()
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    peaks = {p["quantity"]: p for p in info["peaks"]}
    j = int(np.argmax(np.abs(m.q_a_ddot[:, 0])))
    assert peaks["|q1_ddot|"]["peak"] == pytest.approx(abs(m.q_a_ddot[j, 0]), rel=1e-15)
    assert peaks["|q1_ddot|"]["t"] == pytest.approx(tr.t[j], abs=1e-15)
    # the independent AD check agrees to machine precision (exact methods; 1e-12 relative)
    for v in info["verification"]:
        assert v["relative"] < 1e-12, v


def test_python_dash_m_and_length_unit_mm(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "parakin", "simulate", "--out", str(tmp_path), "--length-unit", "mm",
                           "--no-plots", "--dt", "0.01", "--backend", "c"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    _, data = read_csv(tmp_path / "trajectory.csv")
    # lengths in mm, angles in rad, forces in N whatever the length unit
    assert ",".join(read_header(tmp_path / "trajectory.csv")[1]) == (
        "s,rad,rad,mm,mm,mm,mm,mm/s,mm/s,mm/s,mm/s^2,mm/s^2,mm/s^2,mm/s,mm/s,mm/s,rad/s,rad/s,rad/s,"
        "mm/s^2,mm/s^2,mm/s^2,rad/s^2,rad/s^2,rad/s^2," + DYNAMICS_UNITS)
    tr = SPRINT_Z3_MOTION.sample(dt=0.01)
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    np.testing.assert_allclose(data[:, 3], 645.0, rtol=1e-15)  # z in mm
    # --backend c against the NumPy API: same program, libmvec vs libm (1e-12, as in test_backends_agree)
    np.testing.assert_allclose(data[:, 4:7], m.q * 1e3, rtol=1e-12)
    np.testing.assert_allclose(data[:, 16:19], m.twist[:, 3:], rtol=1e-12, atol=1e-15)  # angles stay rad
    assert not list(tmp_path.glob("*.png"))


def test_user_trajectory_file(tmp_path):
    tr = SPRINT_Z3_MOTION.sample(dt=0.005)
    path = tmp_path / "path.csv"
    rows = ["t,psi,theta,z,psi_dot,theta_dot,z_dot,psi_ddot,theta_ddot,z_ddot"]
    rows += [",".join(repr(float(v)) for v in (t, *g, *gd, *gdd)) for t, g, gd, gdd in zip(tr.t, tr.g, tr.g_dot, tr.g_ddot)]
    path.write_text("\n".join(rows) + "\n")
    assert main(["simulate", "--trajectory", str(path), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    _, data = read_csv(tmp_path / "o" / "trajectory.csv")
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot)
    np.testing.assert_array_equal(data[:, 10:13], m.q_a_ddot + 0.0)


def test_help_explains_the_options(capsys):
    with pytest.raises(SystemExit) as e:
        main(["simulate", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for opt in ("--a", "--b", "--l3", "--psi-dot-max", "--psi-ddot-max", "--theta", "--z", "--dt",
                "--backend", "--length-unit", "--trajectory", "--out"):
        assert opt in text
    assert "CAD check" in text and "Units" in text


@pytest.mark.parametrize(
    "argv, match",
    [
        (["simulate", "--dt", "0"], "must be positive"),
        (["simulate", "--psi-dot-max", "abc"], "is not a number"),
        (["simulate", "--a", "nan"], "is not finite"),
        (["simulate", "--backend", "fortran"], "invalid choice"),
        (["simulate", "--length-unit", "inch"], "invalid choice"),
        (["simulate", "--a", "0.9"], "must be smaller than l3"),
        (["simulate", "--psi-total", "1", "--psi-dot-max", "10rad/s"], "too short to reach"),
        (["simulate", "--trajectory", "/nonexistent.csv"], "cannot read"),
        (["simulate", "--l3", "0.1"], "samples are invalid"),  # rods too short for 40 deg of tilt
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, argv, match):
    out = tmp_path / "out"
    proc = subprocess.run([PARAKIN, *argv, *(["--out", str(out)] if argv[0] == "simulate" else [])],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    msg = [ln for ln in proc.stderr.strip().splitlines() if "error" in ln]
    assert len(msg) == 1 and match in msg[0], proc.stderr
    assert not out.exists()  # nothing written


def test_trajectory_options_conflict(tmp_path, capsys):
    p = tmp_path / "t.csv"
    p.write_text("t,psi,theta,z\n" + "\n".join(f"{k * 0.01},0,0.5,0.6" for k in range(10)))
    assert main(["simulate", "--trajectory", str(p), "--theta", "30", "--out", str(tmp_path / "o")]) == 2
    assert "apply to --preset only" in capsys.readouterr().err


def test_invalid_samples_are_reported_and_allowed_on_request(tmp_path, capsys):
    p = tmp_path / "t.csv"
    # the tilt rises until the rods cannot reach (above ~110 deg for the Sprint Z3)
    theta = np.linspace(1.0, 2.6, 40)
    p.write_text("t,psi,theta,z\n" + "\n".join(f"{k * 0.01},0.1,{float(th)!r},0.6" for k, th in enumerate(theta)))
    assert main(["simulate", "--trajectory", str(p), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "samples are invalid" in err and "nothing written" in err
    assert not (tmp_path / "o").exists()
    assert main(["simulate", "--trajectory", str(p), "--out", str(tmp_path / "o"), "--no-plots",
                 "--allow-invalid"]) == 0
    _, data = read_csv(tmp_path / "o" / "trajectory.csv")
    bad = np.isnan(data[:, 4])
    assert bad.any() and not bad.all() and "WARNING" in capsys.readouterr().out
    assert math.isnan(data[bad][0, 10])


def test_motion_law_drives_any_psi_theta_z_mechanism(tmp_path):
    """The 3-RPS also has coordinates (psi, theta, z): the preset law moves it too."""
    from parakin.mechanism import get

    out = tmp_path / "o"
    assert main(["simulate", "--mechanism", "rps3", "--theta", "20", "--z", "0.3", "--dt", "0.01",
                 "--no-plots", "--out", str(out)]) == 0
    _, data = read_csv(out / "trajectory.csv")
    law = MotionLaw(psi_dot_max=SPRINT_Z3_MOTION.psi_dot_max, psi_ddot_max=SPRINT_Z3_MOTION.psi_ddot_max,
                    psi_total=SPRINT_Z3_MOTION.psi_total, theta=math.radians(20), z=0.3)
    tr = law.sample(dt=0.01)
    m = get("rps3").motion(tr.g, tr.g_dot, tr.g_ddot)
    np.testing.assert_array_equal(data[:, 10:13], m.q_a_ddot + 0.0)
    info = json.loads((out / "summary.json").read_text())
    assert info["mechanism"] == "rps3" and info["phases_s"]["t2"] == pytest.approx(30 / 7)
    for v in info["verification"]:  # exact methods on both sides: 1e-12 relative
        assert v["relative"] < 1e-12, v


def test_a_default_path_is_plotted(tmp_path):
    """The Delta's default path (no motion law, no --trajectory file) draws its figures too."""
    pytest.importorskip("matplotlib")
    out = tmp_path / "o"
    assert main(["simulate", "--mechanism", "delta", "--dt", "0.05", "--quiet", "--out", str(out)]) == 0
    assert {"fig4a_actuated_joints.png", "fig4b_reference_point_linear.png",
            "fig4c_platform_angular.png"} <= {p.name for p in out.iterdir()}


def test_coarse_sampling_is_flagged(tmp_path, capsys):
    assert main(["simulate", "--dt", "0.05", "--no-plots", "--out", str(tmp_path / "o")]) == 0
    assert "WARNING: dt = 0.05 s gives fewer than 20 samples per ramp" in capsys.readouterr().out
    assert main(["simulate", "--dt", "0.005", "--no-plots", "--out", str(tmp_path / "p")]) == 0
    assert "WARNING" not in capsys.readouterr().out
    # the default dt (1 ms) is flagged too when the ramps are very short (t1 = 2.3 ms)
    assert main(["simulate", "--psi-ddot-max", "1000rad/s2", "--no-plots", "--out", str(tmp_path / "q")]) == 0
    assert "WARNING: dt = 0.001 s gives fewer than 20 samples per ramp" in capsys.readouterr().out


def test_geometry_and_motion_options_reach_the_computation(tmp_path):
    out = tmp_path / "o"
    assert main(["simulate", "--a", "0.24", "--b", "0.3", "--l3", "0.55", "--psi-dot-max", "1.2rad/s",
                 "--psi-ddot-max", "9rad/s2", "--psi-total", "180", "--theta", "30", "--z", "0.62", "--dt", "0.002",
                 "--no-plots", "--out", str(out)]) == 0
    law = MotionLaw(psi_dot_max=1.2, psi_ddot_max=9.0, psi_total=math.pi, theta=math.radians(30), z=0.62)
    tr = law.sample(dt=0.002)
    m = prs3.motion(tr.g, tr.g_dot, tr.g_ddot, geometry=prs3.Geometry(a=0.24, b=0.3, l3=0.55))
    _, data = read_csv(out / "trajectory.csv")
    np.testing.assert_array_equal(data[:, :4], np.column_stack([tr.t, tr.g]) + 0.0)
    np.testing.assert_array_equal(data[:, 4:13], np.hstack([m.q, m.q_a_dot, m.q_a_ddot]) + 0.0)
    info = json.loads((out / "summary.json").read_text())
    assert info["geometry_SI"] == {"a": 0.24, "b": 0.3, "l3": 0.55}
    assert info["phases_s"] == {"T": law.T, "t1": law.t1, "t2": law.t2, "t3": law.t3}
    # the paper printed the phases of its own motion law only: no such column for a modified law
    summary = (out / "summary.txt").read_text()
    assert "phases [s]:   computed\n" in summary and "printed in the paper" not in summary
    assert tr.g[-1, 0] == pytest.approx(math.pi, abs=1e-12)  # psi(t3) = psi_total


# -- units in the CSV header: what simulate writes, simulate and retime read back -------------------------
def test_simulate_reads_back_its_own_csv_in_either_length_unit(tmp_path, capsys):
    """A file written with name[unit] cells is an input again (simulate --trajectory and retime's
    path); read with the wrong --length-unit it is refused, not misread by a factor 1000."""
    first = tmp_path / "mm"
    assert main(["simulate", "--length-unit", "mm", "--dt", "0.005", "--no-plots", "--no-dynamics",
                 "--out", str(first)]) == 0
    again = tmp_path / "again"
    assert main(["simulate", "--trajectory", str(first / "trajectory.csv"), "--length-unit", "mm", "--no-plots",
                 "--no-dynamics", "--out", str(again)]) == 0
    _, a = read_csv(first / "trajectory.csv")
    _, b = read_csv(again / "trajectory.csv")
    # the file's own g_dot, g_ddot columns are not read (their names are psi_dot...: not in this file),
    # so the second run differentiates g: same t, g and q exactly, rates to the 5-point error
    np.testing.assert_array_equal(b[:, :7], a[:, :7])
    capsys.readouterr()
    assert main(["simulate", "--trajectory", str(first / "trajectory.csv"), "--no-plots", "--out",
                 str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert "column z[mm] is in mm, but this file is read with z in m" in err and "--length-unit" in err
    assert not (tmp_path / "m").exists()
    # retime takes the same file as its geometric path
    assert main(["retime", "--trajectory", str(first / "trajectory.csv"), "--length-unit", "mm",
                 "--q-dot-max", "200", "--q-ddot-max", "1600", "--no-plots", "--out", str(tmp_path / "r")]) == 0
    names, units = read_header(tmp_path / "r" / "trajectory.csv")
    assert names == CSV_COLUMNS and units[3] == "mm" and units[1] == "rad" and units[10] == "mm/s^2"


# -- progress on stderr (parakin.progress) and --quiet ------------------------------------------------------
class _Terminal:
    """stderr as a terminal: tqdm's disable=None shows the bar."""

    def __init__(self):
        import io

        self.buf = io.StringIO()

    def isatty(self):
        return True

    def write(self, text):
        return self.buf.write(text)

    def flush(self):
        pass


SHORT = {"simulate": ["simulate", "--dt", "0.01", "--no-plots"],
         "retime": ["retime", "--q-dot-max", "0.2", "--q-ddot-max", "1.6", "--gridpoints", "200", "--no-plots"],
         "workspace": ["workspace", "--resolution", "3", "--no-plots", "--backend", "numpy", "--quantity", "condition"]}


@pytest.mark.parametrize("command", sorted(SHORT))
def test_progress_on_a_terminal_and_never_with_quiet(tmp_path, monkeypatch, capsys, command):
    from parakin import progress

    monkeypatch.delenv(progress.ENV, raising=False)
    argv = SHORT[command] + ["--out", str(tmp_path / "o")]
    # not a terminal (the test's captured stderr): nothing, however long the run
    assert main(argv) == 0
    assert capsys.readouterr().err == ""
    # a terminal: the bar once the run takes longer than DELAY_S (0 here, so that a short run shows it)
    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(argv) == 0
    shown = term.buf.getvalue()
    assert f"{command} prs3" in shown and "100.0%" in shown and shown.endswith("\n"), shown
    if command != "workspace":  # the stages of the run, by name
        assert f"{command} prs3 [trajectory.csv]" in shown
    # --quiet: nothing on stderr, even on a terminal and with PARAKIN_PROGRESS=1
    monkeypatch.setenv(progress.ENV, "1")
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(argv + ["--quiet"]) == 0
    assert term.buf.getvalue() == ""


@pytest.mark.parametrize("command", sorted(SHORT))
def test_progress_forced_into_a_pipe(tmp_path, command):
    """PARAKIN_PROGRESS=1 shows the bar when stderr is not a terminal (a log file, CI); 0 hides it."""
    argv = [PARAKIN, *SHORT[command], "--out", str(tmp_path / "o")]
    shown = subprocess.run(argv, capture_output=True, text=True, env=dict(os.environ, PARAKIN_PROGRESS="1"))
    assert shown.returncode == 0, shown.stderr
    assert f"{command} prs3" in shown.stderr and "100.0%" in shown.stderr
    hidden = subprocess.run(argv, capture_output=True, text=True, env=dict(os.environ, PARAKIN_PROGRESS="0"))
    assert hidden.returncode == 0 and hidden.stderr == ""
    assert hidden.stdout.count("wrote") == 1


def test_an_error_clears_the_bar_and_stands_on_its_own_line(tmp_path):
    proc = subprocess.run([PARAKIN, "simulate", "--l3", "0.1", "--no-plots", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, env=dict(os.environ, PARAKIN_PROGRESS="1"))
    assert proc.returncode == 2
    assert "simulate prs3 [motion]" in proc.stderr  # the bar was shown ...
    last = proc.stderr.rstrip("\n").split("\n")[-1].split("\r")[-1]
    assert last.startswith("parakin simulate: error:") and "samples are invalid" in last  # ... and cleared


def test_quiet_silences_the_compilation_note(tmp_path, monkeypatch, capsys):
    from parakin.runtime import c_build
    from parakin.runtime import evaluators as ev

    real = ev.compile_c

    def compile_c(key, *names, **kw):  # as a first use in a fresh cache announces itself
        c_build.announce(key, names[0] if names else "all", tmp_path)
        return real(key, *names, **kw)

    monkeypatch.setattr(ev, "compile_c", compile_c)
    argv = ["simulate", "--dt", "0.05", "--no-plots", "--backend", "c", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    assert "compiling C kernels for prs3" in capsys.readouterr().err
    assert main(argv + ["--quiet"]) == 0
    assert capsys.readouterr().err == "" and c_build.ANNOUNCE  # and the setting is restored afterwards


def test_help_and_docstrings_point_to_the_documentation(capsys):
    """An installed user has neither the repository's NOTES.md nor src/parakin/mechanisms/:
    --help and the docstrings name the documentation's pages instead."""
    import importlib
    import inspect
    import pkgutil

    import parakin

    texts = {}
    for command in ("simulate", "forward", "info", "workspace", "compile", "retime", "export-c"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        texts[f"parakin {command} --help"] = capsys.readouterr().out
    for info in pkgutil.walk_packages(parakin.__path__, "parakin."):
        if info.name.startswith(("parakin._generated", "parakin.derive", "parakin.__main__")):
            continue
        with warnings.catch_warnings():  # (the one-release aliases of 0.3's paths warn on import)
            warnings.simplefilter("ignore", DeprecationWarning)
            mod = importlib.import_module(info.name)
        for name, obj in [(info.name, mod)] + inspect.getmembers(mod):
            if obj is mod or getattr(obj, "__module__", None) == mod.__name__:
                texts[f"{info.name}.{name}"] = inspect.getdoc(obj) or ""
    cited = [where for where, text in texts.items() if "NOTES.md" in text or "src/parakin/mechanisms" in text]
    assert not cited, cited
    assert "Conventions and errata" in texts["parakin simulate --help"]
    assert "Description format" in texts["parakin simulate --help"]


def test_the_documented_summary_is_current(tmp_path):
    """docs/summary.txt (quoted in the tutorial) is what `make run` prints, but for the timing."""
    assert main(["simulate", "--preset", "sprint-z3", "--no-plots", "--quiet", "--out", str(tmp_path)]) == 0
    ours = (tmp_path / "summary.txt").read_text().splitlines()
    documented = (Path(__file__).resolve().parents[1] / "docs" / "summary.txt").read_text().splitlines()
    timing = re.compile(r"^samples: \d+, evaluated in [\d.]+ ms$")
    assert [ln for ln in documented if not timing.match(ln)] == [ln for ln in ours if not timing.match(ln)]


def test_without_matplotlib_the_figures_say_how_to_get_them(tmp_path, monkeypatch, capsys):
    """`pip install parakin` (no [plot] extra): the README's first command exits 2 with the
    install line, nothing written; --no-plots works."""
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    out = tmp_path / "results"
    assert main(["simulate", "--preset", "sprint-z3", "--dt", "0.01", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("parakin simulate: error: plots need matplotlib: pip install 'parakin[plot]' "
                   "(or use --no-plots)") and not out.exists()
    assert main(["simulate", "--preset", "sprint-z3", "--dt", "0.01", "--no-plots", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "summary.txt", "trajectory.csv"]
