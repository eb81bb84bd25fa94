"""The memory budget (parakin.budget): every size a user types is estimated before anything is
allocated, and a request past the budget is refused in one line saying what it would need and
what to change (issue 30, Critical 1); and retime warns when its output samples exceed a limit
(issue 30, Minor: a path that reverses).

The command-line cases run in a subprocess under an address-space cap (RLIMIT_AS 3 GiB), so that
a regression fails with a MemoryError or a crash there instead of taking the machine's memory."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from parakin import budget
from parakin.errors import MemoryBudgetError

CAP = 3 << 30  # the subprocesses' address space
CHILD = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({cap}, {cap}))
    from parakin.cli.app import main
    sys.exit(main(sys.argv[1:]))
""")


def _run_capped(args, tmp_path, env=None, timeout=120):
    """``parakin ARGS`` in a subprocess capped at CAP: (exit status, stderr lines, seconds)."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", CHILD.format(cap=CAP), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})
    return proc.returncode, proc.stderr.splitlines(), time.perf_counter() - t0


# --- parakin.budget itself ---------------------------------------------------------------
def test_parse_size_reads_binary_and_decimal_units():
    assert budget.parse_size("8G") == 8 << 30
    assert budget.parse_size("8GiB") == 8 << 30
    assert budget.parse_size("8GB") == 8 * 10**9
    assert budget.parse_size("500M") == 500 << 20
    assert budget.parse_size("2.5GiB") == int(2.5 * (1 << 30))
    assert budget.parse_size("2000000") == 2_000_000
    for bad in ("abc", "", "8X", "-1G", "1k", "nanG", "1e30"):  # not a size, or outside 1 MiB .. 1 EiB
        with pytest.raises(MemoryBudgetError, match="--max-memory"):
            budget.parse_size(bad)


def test_budget_from_the_environment_and_limit_overrides_it(monkeypatch):
    monkeypatch.delenv(budget.ENV, raising=False)
    assert budget.max_memory() == budget.DEFAULT_MAX_MEMORY
    monkeypatch.setenv(budget.ENV, "100M")
    assert budget.max_memory() == 100 << 20
    with budget.limit("2G"):
        assert budget.max_memory() == 2 << 30
        with budget.limit(None):  # None keeps it
            assert budget.max_memory() == 2 << 30
    assert budget.max_memory() == 100 << 20
    monkeypatch.setenv(budget.ENV, "lots")
    with pytest.raises(MemoryBudgetError, match=budget.ENV):
        budget.max_memory()


def test_check_message_is_one_line_with_the_need_the_budget_and_the_change():
    with budget.limit("1G"):
        budget.check(1 << 30, "exactly the budget", "nothing")  # fits
        with pytest.raises(MemoryBudgetError) as err:
            budget.check(3 * (1 << 40), "--dt 1e-12 s over 3 s", "raise --dt")
        for nan in (math.nan, math.inf):
            with pytest.raises(MemoryBudgetError):
                budget.check(nan, "a", "b")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg == ("--dt 1e-12 s over 3 s would need 3 TiB, more than the memory budget of 1 GiB; raise --dt "
                   "(or raise --max-memory / PARAKIN_MAX_MEMORY)")


# --- the Python API (capped subprocesses too: on a regression the call would allocate) ----------
API_CHILD = textwrap.dedent("""
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({cap}, {cap}))
    import numpy as np
    from parakin import budget
    from parakin.errors import MemoryBudgetError
    calls = [{calls}]
    with budget.limit("256M"):
        for call in calls:
            try:
                call()
                print("RAN")
            except MemoryBudgetError as exc:
                print("REFUSED", exc)
""")


def _api_refusals(imports, calls, timeout=90):
    """Each of ``calls`` (Python expressions) in one subprocess capped at CAP, with a budget of
    256 MiB: the message of each MemoryBudgetError ("RAN" if it ran; no other exception)."""
    code = imports + "\n" + API_CHILD.format(cap=CAP, calls=", ".join(f"lambda: {c}" for c in calls))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout.splitlines()
    assert len(out) == len(calls), out
    return out


def test_motion_law_and_default_path_samples_are_bounded():
    from parakin.analysis.trajectory import SPRINT_Z3_MOTION

    out = _api_refusals("from parakin.analysis.default_paths import default_path\n"
                        "from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw",
                        ["SPRINT_Z3_MOTION.sample(dt=1e-9)", "MotionLaw(psi_dot_max=3e-4, psi_ddot_max=11.96).sample()",
                         "default_path('delta').sample(dt=5e-324)"])
    assert out[0].startswith("REFUSED MotionLaw.sample") and "4.48e+09 samples" in out[0] and "raise dt" in out[0]
    assert out[1].startswith("REFUSED") and "2.09e+07 samples" in out[1]
    assert out[2].startswith("REFUSED") and "inf samples" in out[2]  # no OverflowError
    # what fits still runs: 0, 1 ms, ... and t3 itself
    assert len(SPRINT_Z3_MOTION.sample(dt=1e-3).t) == math.floor(SPRINT_Z3_MOTION.t3 / 1e-3) + 2


def test_workspace_map_grid_and_sweep_are_bounded():
    pytest.importorskip("dask")
    out = _api_refusals("import dask.array as da\nfrom parakin.analysis import workspace as wsm",
                        ["wsm.workspace_map('prs3', resolution=1000)",
                         "wsm.workspace_grid('prs3', resolution=(10**9, 1, 1))",
                         "wsm.geometry_sweep('prs3', {'a': np.linspace(0.2, 0.3, 400)}, resolution=100)",
                         # explicit axes: 3 million poses, 7 quantities (their fields alone: 3 x 192 MB)
                         "wsm.workspace_map('prs3', {'psi': np.zeros(3 * 10**6), 'theta': [0.5], 'z': [0.6]})",
                         "wsm.workspace_map('prs3', da.zeros((10**7, 3), chunks=(65536, 3)))"])
    assert out[0].startswith("REFUSED workspace_map: a map of 1e+09 poses"), out[0]
    assert out[1].startswith("REFUSED workspace_grid") and "1e+09 axis points" in out[1]
    assert out[2].startswith("REFUSED geometry_sweep: 400 maps"), out[2]
    assert out[3].startswith("REFUSED workspace_map: a map of 3e+06 poses (3000000 x 1 x 1"), out[3]
    assert out[4].startswith("REFUSED workspace_map: a map of 1e+07 poses (10000000, 7 quantities)"), out[4]


def test_retime_grid_and_output_samples_are_bounded():
    pytest.importorskip("toppra")
    out = _api_refusals("from parakin.analysis import retime as rt\npath = rt.sprint_z3_path()",
                        ["rt.retime('prs3', path, q_dot_max=1.5, q_ddot_max=1.6, gridpoints=10**8)",
                         # the duration is known only after the solve (50 grid points: fast)
                         "rt.retime('prs3', path, q_dot_max=1e-12, q_ddot_max=1.6, gridpoints=50)",
                         "rt.retime('prs3', path, q_dot_max=1.5, q_ddot_max=1.6, gridpoints=50, dt=1e-12)",
                         "rt.retime('prs3', path, q_dot_max=1.5, q_ddot_max=1.6, gridpoints=50)"])
    assert out[0].startswith("REFUSED retime: gridpoints = 100000000"), out[0]
    assert out[1].startswith("REFUSED retime: the motion lasts") and "raise dt" in out[1], out[1]
    assert out[2].startswith("REFUSED") and "dt = 1e-12 s" in out[2], out[2]
    assert out[3] == "RAN"


def test_heat_maps_refuse_more_slices_than_a_figure_shows(tmp_path):
    pytest.importorskip("matplotlib")
    from parakin.analysis import workspace as wsm
    from parakin.plots import workspace as wp

    axes = {"psi": [0.0, 0.1], "theta": [0.3, 0.4], "z": np.linspace(0.55, 0.7, wp.MAX_SLICES + 1)}
    wmap = wsm.workspace_map("prs3", axes, quantities=("condition",), progress=False)
    with pytest.raises(ValueError, match=f"{wp.MAX_SLICES + 1} slices, more than the {wp.MAX_SLICES}"):
        wp.slice_heat_maps(wmap, tmp_path / "s.png")
    assert not (tmp_path / "s.png").exists()


# --- the command line, capped ------------------------------------------------------------
SLICES = ",".join(f"{0.5 + 0.25 * i / 1999:.6f}" for i in range(2000))
CASES = {
    "retime-slow-rate": (["retime", "--q-dot-max", "1e-5", "--q-ddot-max", "1.6", "--no-plots", "--out", "r"],
                         "output samples"),
    "retime-tiny-rate": (["retime", "--q-dot-max", "1e-12", "--q-ddot-max", "1.6", "--no-plots", "--out", "r"],
                         "output samples"),
    "retime-tiny-dt": (["retime", "--q-dot-max", "1.5", "--q-ddot-max", "1.6", "--dt", "1e-12", "--no-plots",
                        "--out", "r"], "dt = 1e-12 s"),
    "retime-gridpoints": (["retime", "--q-dot-max", "1.5", "--q-ddot-max", "1.6", "--gridpoints", "100000000",
                           "--no-plots", "--out", "r"], "--gridpoints"),
    "workspace-long-axis": (["workspace", "--resolution", "1000000000,1,1", "--no-plots", "--out", "w"],
                            "1e+09 poses"),
    "workspace-cube": (["workspace", "--resolution", "1000", "--out", "w"], "1e+09 poses"),
    "workspace-slices": (["workspace", "--slice", SLICES, "--out", "w"], "--slice: 2000 values"),
    "simulate-slow-law": (["simulate", "--psi-dot-max", "3e-4rad/s", "--no-dynamics", "--no-plots", "--out", "s"],
                          "2.09e+07 samples"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_cli_sizes_are_refused_in_one_line(case, tmp_path):
    args, words = CASES[case]
    rc, err, seconds = _run_capped(args, tmp_path)
    assert rc == 2, err[-5:]
    assert len(err) == 1, err[-5:]
    assert words in err[0]
    assert "memory budget" in err[0] or case == "workspace-slices"
    assert seconds < 30  # a refusal, not a run (0.3.0: minutes of growth, or a traceback)
    assert not any(tmp_path.iterdir())  # nothing written


def test_max_memory_option_and_environment_set_the_budget(tmp_path):
    """The default Sprint Z3 run (4479 samples, ~16 MiB by the estimate) fits the default budget
    but not 8 MiB, given by --max-memory or PARAKIN_MAX_MEMORY; a bad size is one line too."""
    from parakin.cli.app import main

    base = ["simulate", "--no-plots", "--quiet", "--out", str(tmp_path / "s")]
    rc, err, _ = _run_capped(base + ["--max-memory", "8M"], tmp_path)
    assert rc == 2 and len(err) == 1 and "more than the memory budget of 8 MiB" in err[0], err
    rc, err, _ = _run_capped(base, tmp_path, env={budget.ENV: "8M"})
    assert rc == 2 and len(err) == 1 and "more than the memory budget of 8 MiB" in err[0], err
    assert not (tmp_path / "s").exists()
    assert main(["workspace", "--max-memory", "lots", "--out", str(tmp_path / "w")]) == 2
    assert main(["retime", "--q-dot-max", "1", "--q-ddot-max", "1", "--max-memory", "1k",
                 "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "w").exists() and not (tmp_path / "r").exists()


def test_simulate_checks_the_rows_of_a_trajectory_file(tmp_path, capsys):
    """3001 rows (37 columns of trajectory.csv with the dynamics, ~10.6 MiB by the estimate) are
    refused under a budget of 4 MiB, naming the file; they run under 100 MiB."""
    from parakin.cli.app import main

    t = np.linspace(0.0, 2.0, 3001)
    (tmp_path / "long.csv").write_text("t,psi,theta,z\n" + "".join(f"{float(x)!r},{math.sin(float(x))!r},0.5,0.6\n"
                                                                     for x in t))
    base = ["simulate", "--trajectory", str(tmp_path / "long.csv"), "--no-plots", "--quiet"]
    assert main(base + ["--max-memory", "4M", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "long.csv (3e+03 samples)" in err[0] and "memory budget of 4 MiB" in err[0], err
    assert not (tmp_path / "a").exists()
    assert main(base + ["--max-memory", "100M", "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "trajectory.csv").exists()


# --- retime of a path that reverses ------------------------------------------------------
def _fd_accelerations(csv_path):
    """Largest |q_ddot| of trajectory.csv by central second differences of its q columns (where
    three samples are dt apart), and the time there: independent of retime's own q_ddot."""
    header = csv_path.read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    cols = [i for i, h in enumerate(header) if h.split("[")[0] in ("q1", "q2", "q3")]
    t, q = data[:, 0], data[:, cols]
    h = t[1] - t[0]
    even = np.abs(np.diff(t, 2)) < 1e-12
    acc = np.abs(q[2:] - 2 * q[1:-1] + q[:-2]).max(axis=1) / h**2
    k = int(np.argmax(np.where(even, acc, 0)))
    return float(acc[k]), float(t[k + 1])


def _out_and_back(folder):
    """A trajectory file: z up 100 mm and down again in 2 s (psi = 0, theta = 20 deg)."""
    t = np.linspace(0.0, 2.0, 201)
    rows = "".join(f"{float(ti)!r},0.0,{math.radians(20)!r},{0.6 + 0.1 * math.sin(math.pi * float(ti) / 2)!r}\n"
                   for ti in t)
    (folder / "ob.csv").write_text("t,psi,theta,z\n" + rows)
    return folder / "ob.csv"


def test_retime_of_a_path_that_reverses_keeps_its_limits(tmp_path, capsys):
    """An out-and-back path: its turn falls between two grid points, where 0.3.0 passed at speed
    (its samples' accelerations 256 times --q-ddot-max, exit 0, no word).  Now the grid is refined
    there: finite differences of the written positions keep the limit within 1 %, no warning."""
    pytest.importorskip("toppra")
    from parakin.cli.app import main

    limit = 1.6
    assert main(["retime", "--trajectory", str(_out_and_back(tmp_path)), "--q-dot-max", "0.5", "--q-ddot-max",
                 str(limit), "--no-plots", "--quiet", "--out", str(tmp_path / "ob")]) == 0
    assert capsys.readouterr().err == ""
    peak, _ = _fd_accelerations(tmp_path / "ob" / "trajectory.csv")
    assert peak <= 1.01 * limit
    summary = (tmp_path / "ob" / "summary.txt").read_text()
    assert "WARNING" not in summary
    assert int(summary.split("grid: ")[1].split()[0]) > 1000  # refined


@pytest.mark.parametrize("coordinate", ["z", "psi"])
def test_retime_api_refines_the_grid_at_a_reversal(coordinate):
    """The same through the Python API, out and back in z (100 mm) or in psi (180 deg; 0.3.0: 97
    times the limit, and a grid that simply halved its intervals hit the turn exactly, where every
    q' = 0, and refused the path as one that stops): the grid grows near s = 1/2 only, and the
    motion's accelerations (inverse kinematics of r.g, second differences) keep the limit within 1 %
    (z) or 5 % (psi: the spline through the dense samples at the turn wiggles on a finer scale than
    the refinement's probes; the documented O(1/N) excess between grid points; the command warns
    above 1 %)."""
    pytest.importorskip("toppra")
    import parakin
    from parakin.analysis import retime as rt

    mech = parakin.get("prs3")
    t = np.linspace(0.0, 2.0, 201 if coordinate == "z" else 401)
    G = np.column_stack([np.zeros_like(t), np.full_like(t, math.radians(20)), np.full_like(t, 0.6)])
    G[:, 2 if coordinate == "z" else 0] += (0.1 if coordinate == "z" else math.pi) * np.sin(np.pi * t / 2)
    r = rt.retime(mech, rt.path_from_samples(mech, G), q_dot_max=0.5 if coordinate == "z" else 0.3, q_ddot_max=1.6)
    ds = np.diff(r.s)
    assert len(r.s) > 1000 and np.all(ds > 0)
    assert np.all(np.abs(r.s[1:][ds < 0.99 / 999] - 0.5) < 0.05)  # the new points: at the turn
    q = mech.inverse_kinematics(r.g)
    even = np.abs(np.diff(r.t, 2)) < 1e-12
    acc = np.abs(q[2:] - 2 * q[1:-1] + q[:-2]).max(axis=1)[even] / (r.t[1] - r.t[0]) ** 2
    assert acc.max() <= (1.01 if coordinate == "z" else 1.05) * 1.6


def test_retime_warns_when_its_samples_still_exceed_a_limit(tmp_path, capsys):
    """10 grid points (at most 40 after refinement) cannot resolve the turn: the samples exceed
    --q-ddot-max, finite differences of the written positions confirm it, and the warning names
    the limit, the actuator and the time (0.3.0: exit 0, no word); the paper's path gives none."""
    pytest.importorskip("toppra")
    from parakin.cli.app import main

    limit = 1.6
    assert main(["retime", "--trajectory", str(_out_and_back(tmp_path)), "--q-dot-max", "0.5", "--q-ddot-max",
                 str(limit), "--gridpoints", "10", "--no-plots", "--out", str(tmp_path / "ob")]) == 0
    err = capsys.readouterr().err
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1, err
    assert "actuator 1 exceeds q_ddot_max = 1.6 m/s^2 on the output samples" in warning[0]
    peak, at = _fd_accelerations(tmp_path / "ob" / "trajectory.csv")
    assert peak > 1.1 * limit  # the excess is real
    assert abs(float(warning[0].split(" at t = ")[1].split()[0]) - at) < 0.005
    assert "WARNING: actuator 1 exceeds q_ddot_max" in (tmp_path / "ob" / "summary.txt").read_text()

    assert main(["retime", "--q-dot-max", "1.5", "--q-ddot-max", str(limit), "--no-plots",
                 "--out", str(tmp_path / "z3")]) == 0
    assert "warning" not in capsys.readouterr().err
    peak, _ = _fd_accelerations(tmp_path / "z3" / "trajectory.csv")
    assert peak <= 1.01 * limit
