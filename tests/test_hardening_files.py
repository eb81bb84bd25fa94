"""Issue 30, "one reader and one writer are the only ways parakin touches files": every case
failed on 0.3.0 (a read of /dev/zero until memory ran out, a hang on a FIFO, a write through
a link out of the output folder, ./Makefile overwritten by ``export-c ""``, a RecursionError,
an NPZ member read before its header was checked, a partial result set after SIGTERM).

The special-file cases run in one child process under an address-space limit and a timeout,
so that a regression ends in a failure, not in a machine out of memory or a hung suite."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from parakin import budget, files
from parakin.analysis import workspace as ws
from parakin.analysis.trajectory import TrajectoryFileError, read_trajectory_csv
from parakin.cli import _common
from parakin.cli import app as cli
from parakin.dynamics.inertia import InertiaError, load_inertia_file
from parakin.errors import FileAccessError, MemoryBudgetError

QUICK = ["simulate", "--dt", "0.05", "--no-plots", "--quiet"]  # 90 samples: well under a second
DEV_ZERO = Path("/dev/zero")
needs_dev_zero = pytest.mark.skipif(not DEV_ZERO.exists(), reason="no /dev/zero")


def _one_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def _main(argv, capsys) -> tuple[int, str]:
    status = cli.main(argv)
    return status, capsys.readouterr().err


# --- special files, in a child under a memory cap and a timeout ---------------------------------
CHILD = """
import json, resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from parakin.cli.app import main
from parakin.analysis import workspace as ws
out = {}
for name, argv in json.loads(sys.argv[1]).items():
    t0 = time.monotonic()
    if argv[0] == "load":
        try:
            ws.load(argv[1])
            out[name] = ["loaded", ""]
        except ValueError as exc:
            out[name] = [type(exc).__name__, str(exc)]
    else:
        out[name] = [main(argv), ""]
    out[name].append(time.monotonic() - t0)
print(json.dumps(out))
"""


@needs_dev_zero
def test_devices_and_fifos_are_refused_at_once(tmp_path):
    """/dev/zero behind a link as the inertia file, the trajectory, an earlier summary.json
    and a workspace map; a FIFO as the inertia file, the trajectory and the description:
    each one line, exit 2 (a ValueError for load), in well under the timeout (0.3.0: read
    until memory ran out, or waited forever)."""
    zero = tmp_path / "zero"
    zero.symlink_to(DEV_ZERO)
    for name in ("inertia.toml", "path.csv", "map.npz"):
        (tmp_path / name).symlink_to(DEV_ZERO)
    for name in ("fifo_inertia.toml", "fifo_path.csv", "fifo_robot.toml"):
        os.mkfifo(tmp_path / name)
    stale = tmp_path / "stale"
    stale.mkdir()
    (stale / "summary.json").symlink_to(DEV_ZERO)
    t = str(tmp_path)
    cases = {
        "inertia": [*QUICK, "--inertia", f"{t}/inertia.toml", "--out", f"{t}/o1"],
        "trajectory": ["simulate", "--no-plots", "--trajectory", f"{t}/path.csv", "--out", f"{t}/o2"],
        "summary": [*QUICK, "--out", str(stale)],
        "load": ["load", f"{t}/map.npz"],
        "fifo inertia": [*QUICK, "--inertia", f"{t}/fifo_inertia.toml", "--out", f"{t}/o3"],
        "fifo trajectory": ["simulate", "--no-plots", "--trajectory", f"{t}/fifo_path.csv", "--out", f"{t}/o4"],
        "fifo description": [*QUICK, "--mechanism", f"{t}/fifo_robot.toml", "--out", f"{t}/o5"],
    }
    proc = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cases)], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in proc.stderr
    expect = {
        "inertia": "inertia.toml: the inertia file must be a regular file, this is a character device",
        "trajectory": "path.csv: the trajectory CSV must be a regular file, this is a character device",
        "summary": "stale/summary.json is a symbolic link; parakin never writes through a link",
        "fifo inertia": "fifo_inertia.toml: the inertia file must be a regular file, this is a FIFO",
        "fifo trajectory": "fifo_path.csv: the trajectory CSV must be a regular file, this is a FIFO",
        "fifo description": "fifo_robot.toml: the description file must be a regular file, this is a FIFO",
    }
    for name, text in expect.items():
        assert got[name][0] == 2, (name, got[name], proc.stderr)
        assert any(text in ln and ln.startswith("parakin simulate: error:") for ln in lines), (name, lines)
    assert got["load"][:2] == ["FileAccessError", f"{t}/map.npz: the workspace map must be a regular file, "
                                                  "this is a character device"]
    assert len(lines) == len(expect)  # one line each
    assert max(v[2] for v in got.values()) < 30
    assert not any((tmp_path / f"o{k}").exists() for k in range(1, 6))


# --- the inertia file ----------------------------------------------------------------------
@pytest.mark.parametrize("text", ["a = " + "[" * 5000 + "]" * 5000 + "\n",
                                  "a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n"])
def test_an_inertia_file_nested_thousands_deep_is_refused(tmp_path, text):
    f = tmp_path / "deep.toml"
    f.write_text(text)
    with pytest.raises(InertiaError, match=r"deep\.toml: not readable TOML \(nested too deeply: RecursionError\)"):
        load_inertia_file(f)


# --- the trajectory CSV --------------------------------------------------------------------
def _csv(path: Path, n: int, derivatives: bool = False) -> Path:
    t = np.arange(n) * 1e-3
    cols = [t, 0.1 * np.sin(t), 0.2 * np.cos(t), 0.6 + 0.01 * t]
    head = "t,psi,theta,z"
    if derivatives:
        cols += [np.cos(t)] * 3 + [np.sin(t)] * 3
        head += ",psi_dot,theta_dot,z_dot,psi_ddot,theta_ddot,z_ddot"
    with open(path, "w") as fh:
        fh.write(head + "\n")
        np.savetxt(fh, np.column_stack(cols), delimiter=",", fmt="%.17g")
    return path


def test_trajectory_rows_are_checked_against_the_budget_before_parsing(tmp_path, monkeypatch):
    from parakin.analysis import csv_table

    path = _csv(tmp_path / "path.csv", 20000)
    with budget.limit(1 << 20), pytest.raises(MemoryBudgetError, match=r"^reading .*path\.csv \(20000 data lines\) "
                                                                        r"would need .* more than the memory budget"):
        read_trajectory_csv(path)
    calls = []
    monkeypatch.setattr(np, "empty", lambda *a, **k: calls.append(a) or pytest.fail("allocated before the check"))
    with budget.limit(1 << 20), pytest.raises(MemoryBudgetError):
        read_trajectory_csv(path)
    monkeypatch.undo()
    monkeypatch.setattr(csv_table, "MAX_TRAJECTORY_ROWS", 1000)
    with pytest.raises(TrajectoryFileError, match=r"path\.csv: 20001 lines, more than the 1000 samples"):
        read_trajectory_csv(path)


def test_the_streaming_reader_names_the_bad_cell_of_a_later_chunk(tmp_path):
    from parakin.analysis import csv_table

    path = _csv(tmp_path / "path.csv", csv_table.CHUNK_ROWS * 2 + 50)
    lines = path.read_text().splitlines()
    bad = csv_table.CHUNK_ROWS + 7  # a line of the second chunk
    lines[bad] = lines[bad].replace(",", ",x", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TrajectoryFileError, match=rf"line {bad + 1}, column psi: 'x.*' is not a number"):
        read_trajectory_csv(path)
    good = _csv(tmp_path / "good.csv", csv_table.CHUNK_ROWS * 2 + 50)
    traj = read_trajectory_csv(good)
    assert len(traj.t) == csv_table.CHUNK_ROWS * 2 + 50 and traj.t[-1] == pytest.approx(1e-3 * (len(traj.t) - 1))


def test_the_streaming_reader_counts_lines_ending_in_a_lone_cr(tmp_path):
    """(A guard of the line count that sizes the table: the csv module also ends a line at \\r.)"""
    path = tmp_path / "mac.csv"
    path.write_bytes(b"t,psi,theta,z\r" + b"".join(b"%g,0,0,0.6\r" % (k * 1e-3) for k in range(9)))
    assert len(read_trajectory_csv(path).t) == 9


RSS_CHILD = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from parakin.analysis.trajectory import read_trajectory_csv
import numpy as np
np.empty(1)
def status(key):
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith(key + ":"))
before = status("VmRSS")
try:  # reset the peak (VmHWM) to the resident size now: the imports' peak (compiling bytecode) is not the read's
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    peak = lambda: status("VmHWM")
except OSError:  # no clear_refs: ru_maxrss, which may still hold a peak of the imports (an upper bound)
    peak = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
read_trajectory_csv(sys.argv[1])
print(peak() - before)
"""


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="no /proc")
def test_a_trajectory_csv_takes_memory_near_its_size(tmp_path):
    """0.3.0 kept a list of Python strings of every cell: 6.8 times the file's size for 10
    columns (23 times for 37).  Now the file's bytes, the table and the result arrays."""
    path = _csv(tmp_path / "big.csv", 60000, derivatives=True)  # 10 columns, ~12 MB
    size = path.stat().st_size
    proc = subprocess.run([sys.executable, "-c", RSS_CHILD, str(path)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    peak = int(proc.stdout)
    assert peak < 4 * size, (peak / size)  # 0.3.0: 6.8 times; now 2.4


# --- writing: links, empty paths -----------------------------------------------------------
def test_export_c_refuses_a_link_in_dir_and_writes_nothing(tmp_path, capsys):
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    d = tmp_path / "d"
    d.mkdir()
    (d / "main.c").symlink_to(precious)
    status, err = _main(["export-c", str(d)], capsys)
    assert status == 2
    assert _one_line(err) == (f"parakin export-c: error: {d}/main.c is a symbolic link; parakin never writes "
                              "through a link (remove it or choose another path)")
    assert precious.read_text() == "keep me" and sorted(p.name for p in d.iterdir()) == ["main.c"]
    (d / "main.c").unlink()
    status, _ = _main(["export-c", str(d)], capsys)
    assert status == 0 and "main.c" in {p.name for p in d.iterdir()}
    assert not any(p.name.endswith(".part") for p in d.iterdir())


@pytest.mark.parametrize("argv", [["export-c", ""], [*QUICK, "--out", ""],
                                  ["retime", "--q-dot-max", "1", "--q-ddot-max", "10", "--no-plots", "--out", ""],
                                  ["workspace", "--resolution", "2", "--no-plots", "--out", ""]])
def test_an_empty_output_path_is_refused(tmp_path, monkeypatch, capsys, argv):
    monkeypatch.chdir(tmp_path)
    status, err = _main(argv, capsys)
    assert status == 2
    line = _one_line(err)
    assert "the output folder is empty; give a folder name (. for the current one)" in line, line
    assert list(tmp_path.iterdir()) == []  # 0.3.0: ./Makefile, ./main.c, ./summary.txt, ./trajectory.csv


def test_a_link_among_the_results_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main([*QUICK, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    precious = tmp_path / "precious.csv"
    precious.write_text("keep me")
    (out / "trajectory.csv").unlink()
    (out / "trajectory.csv").symlink_to(precious)
    capsys.readouterr()
    status, err = _main([*QUICK, "--dt", "0.04", "--out", str(out)], capsys)
    assert status == 2 and "trajectory.csv is a symbolic link; parakin never writes through a link" in _one_line(err)
    assert (out / "trajectory.csv").is_symlink() and precious.read_text() == "keep me"
    assert (out / "summary.json").read_bytes() == before["summary.json"]  # nothing replaced


def test_workspace_save_never_writes_through_a_link(tmp_path):
    precious = tmp_path / "precious.npz"
    precious.write_bytes(b"keep me")
    link = tmp_path / "map.npz"
    link.symlink_to(precious)
    m = ws.workspace_map("prs3", resolution=2, quantities=("condition",))
    with pytest.raises(FileAccessError, match=r"map\.npz is a symbolic link"):
        m.save(link)
    assert precious.read_bytes() == b"keep me"
    assert ws.load(m.save(tmp_path / "real.npz"))["condition"].shape == (2, 2, 2)


def test_an_earlier_summary_json_nested_deep_is_no_earlier_run(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("[" * 100000 + "]" * 100000)
    status, err = _main([*QUICK, "--out", str(out)], capsys)
    assert status == 0 and "Traceback" not in err  # 0.3.0: RecursionError
    assert json.loads((out / "summary.json").read_text())["files"]


# --- workspace.load: headers before data ---------------------------------------------------------
def _npz(path: Path, members: dict, compress=zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compress) as zf:
        for name, item in members.items():
            if isinstance(item, bytes):
                zf.writestr(f"{name}.npy", item)
                continue
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(item), allow_pickle=False)
            zf.writestr(f"{name}.npy", buf.getvalue())
    return path


def _small_map_members() -> dict:
    m = ws.workspace_map("prs3", resolution=2, quantities=("condition",))
    out = {f"data_{k}": v for k, v in m.data.items()}
    out.update({f"axis_{k}": v for k, v in m.axes.items()})
    out["attrs"] = np.array(json.dumps(m.attrs))
    return out


def test_load_refuses_attrs_nested_deep(tmp_path):
    members = _small_map_members()
    members["attrs"] = np.array("[" * 100000 + "]" * 100000)
    with pytest.raises(ValueError, match=r"not a workspace map NPZ file \(bad attrs: RecursionError\)"):
        ws.load(_npz(tmp_path / "deep.npz", members))


def _header_only(shape, descr) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def test_load_refuses_zero_size_and_object_dtypes(tmp_path):
    attrs = _small_map_members()["attrs"]
    # 1e18 elements of nothing: 0.3.0 loaded it as a map
    members = {"attrs": attrs, "data_status": _header_only((10**9, 10**9), "|V0")}
    with pytest.raises(ValueError, match=r"member 'data_status.npy' has dtype .*, not one a workspace map uses"):
        ws.load(_npz(tmp_path / "void.npz", members))
    members["data_status"] = _header_only((10**9,), "<U0")
    with pytest.raises(ValueError, match="not one a workspace map uses"):
        ws.load(_npz(tmp_path / "u0.npz", members))


def test_load_checks_every_header_before_reading_data(tmp_path, monkeypatch):
    """A member of 50 MB of zeros (a few hundred KB compressed) whose shape does not fit the
    map's 2x2x2 grid is refused from its header, without decompressing it (0.3.0 read it all)."""
    members = _small_map_members()
    big = np.zeros(6_250_000)  # 50 MB
    buf = io.BytesIO()
    np.lib.format.write_array(buf, big)
    members["data_condition"] = buf.getvalue()
    del big, buf
    path = _npz(tmp_path / "bomb.npz", members, compress=zipfile.ZIP_DEFLATED)
    assert path.stat().st_size < 2_000_000
    read = []
    real = np.lib.format.read_array

    def spy(fh, *a, **k):
        read.append(getattr(fh, "name", "?"))
        return real(fh, *a, **k)

    monkeypatch.setattr(np.lib.format, "read_array", spy)
    with pytest.raises(ValueError, match=r"arrays of different shapes \(condition is \(6250000,\), the map's grid is "
                                         r"\(2, 2, 2\)\)"):
        ws.load(path)
    assert [n for n in read if n != "attrs.npy"] == []  # no data member was read
    with budget.limit(16 << 20), pytest.raises(MemoryBudgetError, match=r"^loading .*bomb\.npz"):
        ws.load(path)


# --- SIGTERM while the results are written ---------------------------------------------------
def _earlier_run(folder: Path) -> dict:
    """A complete earlier result set, plus a figure it wrote that the next run (--no-plots)
    removes as stale: the interrupted run must leave all of it, or the whole new set."""
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main([*QUICK, "--out", str(folder)]) == 0
    fig = b"an earlier run's figure"
    (folder / "fig4a_actuated_joints.png").write_bytes(fig)
    info = json.loads((folder / "summary.json").read_text())
    info["files"]["fig4a_actuated_joints.png"] = hashlib.sha256(fig).hexdigest()
    (folder / "summary.json").write_text(json.dumps(info))
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def _outcome(out: Path, old: dict) -> str:
    now = {p.name: p.read_bytes() for p in out.iterdir()}
    if now == old:
        return "old"
    info = json.loads(now["summary.json"])
    complete = set(now) == set(info["files"]) | {"summary.json"} and all(
        hashlib.sha256(now[n]).hexdigest() == d for n, d in info["files"].items())
    return "new" if complete and now["trajectory.csv"] != old["trajectory.csv"] else f"partial {sorted(now)}"


def _interrupted_run(tmp_path, template, deliver) -> tuple[int, str, str, bool]:
    """One run into a copy of the earlier set, ``deliver`` installed (it sends SIGTERM once)."""
    out = tmp_path / "out"
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(template, out)
    err = io.StringIO()
    sent = deliver()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            status = cli.main([*QUICK, "--dt", "0.04", "--out", str(out)])
    finally:
        sys.settrace(None)
    return status, err.getvalue(), out, bool(sent)


def _check(status, err, out, old):
    state = _outcome(out, old)
    assert status == 143, (status, err)
    assert state in ("old", "new"), state
    assert _one_line(err) == ("parakin simulate: interrupted; nothing written" if state == "old" else
                              f"parakin simulate: interrupted after the results were written completely to {out}/")


def test_sigterm_at_each_rename_and_removal(tmp_path, monkeypatch):
    """SIGTERM at every os.replace and unlink of the write (fast; the next test tries every line)."""
    template = tmp_path / "template"
    old = _earlier_run(template)
    real_replace, real_unlink = os.replace, Path.unlink
    for k in range(5):  # 3 renames, 1 stale figure removed, and one step past them
        calls = []

        def deliver():
            def step():
                calls.append(1)
                if len(calls) == k + 1:
                    signal.raise_signal(signal.SIGTERM)
            monkeypatch.setattr(os, "replace", lambda a, b: (step(), real_replace(a, b))[1])
            monkeypatch.setattr(Path, "unlink", lambda self, *a: (step(), real_unlink(self, *a))[1])
            return True

        status, err, out, _ = _interrupted_run(tmp_path, template, deliver)
        monkeypatch.undo()
        if len(calls) <= k:
            assert status == 0
            continue
        _check(status, err, out, old)


def test_sigterm_at_every_line_of_the_write(tmp_path, monkeypatch):
    """SIGTERM at each line run in parakin.cli._common and parakin.files from the start of
    write_results to the end of the command (the stale-file scan, the staging, the renames,
    the clean-up, the handler swaps): always exit 143 and the old set or the whole new one.
    0.3.0 left a .part file (a signal between mkstemp and recording it) and said "nothing
    written" after writing everything."""
    template = tmp_path / "template"
    old = _earlier_run(template)
    # the ~1500 runs parse their (same) arguments with one parser: building it (13 commands'
    # options) was a third of each run's CPU, before the write and the trace begin
    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    watch = {_common.__file__, files.__file__}
    import parakin.cli.simulate as simulate

    real = simulate.write_results
    k, seen = 0, {"old": 0, "new": 0}
    while True:
        count = [0]
        sent = []

        def local(frame, event, arg, count=count, sent=sent, k=k):
            if event == "line" and not sent:
                if count[0] == k:
                    sent.append(f"{frame.f_code.co_name}:{frame.f_lineno}")
                    signal.raise_signal(signal.SIGTERM)
                count[0] += 1
            return local

        def traced(*a, **kw):
            sys.settrace(lambda frame, event, arg: local if frame.f_code.co_filename in watch else None)
            return real(*a, **kw)

        simulate.write_results = traced
        try:
            status, err, out, _ = _interrupted_run(tmp_path, template, lambda: True)
        finally:
            simulate.write_results = real
        if not sent:
            assert status == 0 and _outcome(out, old) == "new"
            break
        try:
            _check(status, err, out, old)
        except AssertionError as exc:
            raise AssertionError(f"SIGTERM at {sent[0]} (line {k} of the write): {exc}") from None
        seen[_outcome(out, old)] += 1
        k += 1
    assert seen["old"] > 50 and seen["new"] > 10, seen  # both sides of the renames were tried


def test_interrupted_during_staging_leaves_no_part_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    template = tmp_path / "template"
    old = _earlier_run(template)
    shutil.copytree(template, out)
    real = _common._write_bytes
    calls = []

    def write(fh, data):
        calls.append(1)
        if len(calls) == 2:
            signal.raise_signal(signal.SIGTERM)
        real(fh, data)

    monkeypatch.setattr(_common, "_write_bytes", write)
    status, err = _main([*QUICK, "--dt", "0.04", "--out", str(out)], capsys)
    assert status == 143 and _one_line(err) == "parakin simulate: interrupted; nothing written"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old


def test_the_command_restores_the_signal_handlers(tmp_path):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main([*QUICK, "--out", str(tmp_path / "out")]) == 0
    assert {s: signal.getsignal(s) for s in before} == before



def test_a_signal_whose_exception_is_lost_still_ends_the_run_with_its_status(tmp_path, monkeypatch, capsys):
    """A handler's exception raised inside a finalizer is only printed by Python (``Exception
    ignored in ...``) and the run goes on: it must not end with exit 0 as if no signal came
    (0.3.0 did)."""
    lost = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: lost.append(u.exc_type))

    class Finalized:
        def __del__(self):
            signal.raise_signal(signal.SIGTERM)

    real = _common._earlier_outputs

    def scan(out):
        obj = Finalized()
        del obj  # SIGTERM handled inside __del__: the Interrupted raised there is lost
        return real(out)

    monkeypatch.setattr(_common, "_earlier_outputs", scan)
    out = tmp_path / "out"
    status, err = _main([*QUICK, "--out", str(out)], capsys)
    assert lost == [_common.Interrupted]
    assert status == 143
    assert _one_line(err) == f"parakin: interrupted after the results were written completely to {out}/"
