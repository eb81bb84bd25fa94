"""The command line under hostile conditions: no SymPy, signals, a full disk,
reruns into an old output folder, misspelled options.  Each ends in one line
on stderr and a defined exit status, never a traceback, and leaves the output
folder and the cache consistent."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from parakin.cli import _common
from parakin.cli import app as cli
from parakin.runtime import c_build

ROOT = Path(__file__).resolve().parents[1]
PARAKIN = shutil.which("parakin", path=str(Path(sys.executable).parent)) or shutil.which("parakin")
QUICK = ["simulate", "--dt", "0.05", "--no-plots"]  # 90 samples: a full run in well under a second

# A meta-path finder that makes `import sympy` fail as if it were not installed.
NO_SYMPY = '''import sys
class _NoSympy:
    def find_spec(self, name, path=None, target=None):
        if name == "sympy" or name.startswith("sympy."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, _NoSympy())
'''


def _description(tmp_path: Path) -> Path:
    desc = tmp_path / "my_robot.toml"
    desc.write_text((ROOT / "src/parakin/mechanisms/rps3.toml").read_text().replace('name = "rps3"', 'name = "my_robot"'))
    return desc


def _no_sympy_env(tmp_path: Path) -> dict:
    site = tmp_path / "nosympy"
    site.mkdir()
    (site / "sitecustomize.py").write_text(NO_SYMPY)
    return {**os.environ, "PYTHONPATH": str(site), "PARAKIN_CACHE_DIR": str(tmp_path / "cache")}


def _one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    return lines[0]


# --- no SymPy -----------------------------------------------------------------
def test_description_file_without_sympy_python_api(tmp_path, fresh_cache):
    desc = _description(tmp_path)
    code = ("import sys\nfrom parakin.mechanism import Mechanism\n"
            "try:\n    Mechanism(sys.argv[1])\nexcept Exception as exc:\n"
            "    print(type(exc).__name__, '|', exc)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(desc)], env=_no_sympy_env(tmp_path),
                          capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    kind, msg = proc.stdout.strip().split(" | ")
    assert kind == "GeneratedArtifactError" and "\n" not in msg
    assert "pip install 'parakin[derive]'" in msg and "my_robot.toml" in msg


def test_description_file_without_sympy_cli(tmp_path, fresh_cache):
    desc = _description(tmp_path)
    env = _no_sympy_env(tmp_path)
    # the check really hides SymPy
    assert subprocess.run([sys.executable, "-c", "import sympy"], env=env, capture_output=True).returncode == 1
    out = tmp_path / "out"
    proc = subprocess.run([PARAKIN, "simulate", "--mechanism", str(desc), "--out", str(out)], env=env,
                          capture_output=True, text=True)
    assert proc.returncode == 2
    line = _one_error_line(proc.stderr)
    assert line.startswith("parakin simulate: error:") and "pip install 'parakin[derive]'" in line
    assert not out.exists()
    # a built-in mechanism needs no SymPy
    proc = subprocess.run([PARAKIN, *QUICK, "--mechanism", "rps3", "--theta", "20", "--z", "0.3", "--out", str(out)],
                          env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


# --- signals ------------------------------------------------------------------
# The trajectory file is read slowly: a sitecustomize that makes parakin.files.read_bytes of
# path.csv mark that it is reading, then sleep (a FIFO did this before issue 30; FIFOs are now
# refused without being opened).
SLOW_READ = """import os, time
import parakin.files as _files
_real = _files.read_bytes
def read_bytes(path, **kw):
    if str(path).endswith("path.csv"):
        open(os.environ["PARAKIN_TEST_READING"], "w").close()
        time.sleep(120)
    return _real(path, **kw)
_files.read_bytes = read_bytes
"""


def _slow_read_env(tmp_path: Path) -> tuple[dict, Path]:
    site = tmp_path / "slowread"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SLOW_READ)
    marker = tmp_path / "reading"
    return {**os.environ, "PYTHONPATH": str(site), "PARAKIN_TEST_READING": str(marker)}, marker


def _wait_until_reading(marker: Path, proc, timeout=120):
    """Wait until the process is inside `simulate`, reading the trajectory."""
    t0 = time.monotonic()
    while not marker.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "simulate never read the trajectory"
        time.sleep(0.05)


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _ctrl_c_as_from_a_terminal():
    """The child's SIGINT as a terminal leaves it (the default action).  A shell's background job
    (``make test &`` in a script) starts with SIGINT ignored, and exec keeps an ignored signal
    ignored: without this the interrupted child would never see the signal these tests send."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_simulate_interrupted(tmp_path, signum, status):
    out = tmp_path / "out"
    assert cli.main([*QUICK, "--out", str(out)]) == 0  # an earlier run, to be left as it is
    before = _snapshot(out)
    path = tmp_path / "path.csv"
    path.write_text("t,psi,theta,z\n")
    env, marker = _slow_read_env(tmp_path)
    proc = subprocess.Popen([PARAKIN, "simulate", "--trajectory", str(path), "--no-plots", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_ctrl_c_as_from_a_terminal)
    try:
        _wait_until_reading(marker, proc)
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status
    assert _one_error_line(stderr) == "parakin simulate: interrupted; nothing written"
    assert _snapshot(out) == before  # no .part file, nothing replaced


SLOW_CC = """if [ "$1" = "--version" ]; then exec {cc} --version; fi
: > {marker}
exec sleep 120
"""


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_compile_interrupted(tmp_path, fresh_cache, signum, status):
    cache, marker = tmp_path / "cache", tmp_path / "compiling"
    slow = tmp_path / "slowcc"
    slow.write_text("#!/bin/sh\n" + SLOW_CC.format(cc=c_build.find_compiler(), marker=marker))
    slow.chmod(slow.stat().st_mode | stat.S_IXUSR)
    env = {**os.environ, "PARAKIN_CACHE_DIR": str(cache), "CC": str(slow)}
    proc = subprocess.Popen([PARAKIN, "compile", "--mechanism", "prs3"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=_ctrl_c_as_from_a_terminal)
    t0 = time.monotonic()
    while not marker.exists():
        assert proc.poll() is None and time.monotonic() - t0 < 120, proc.communicate()
        time.sleep(0.05)
    try:
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # the sleeping "compiler" if it survived
    assert proc.returncode == status
    assert _one_error_line(stderr) == "parakin compile: interrupted; nothing written"
    left = [p.name for p in cache.iterdir() if not p.name.endswith(".lock")]
    assert left == [], left  # no build folder, no library without its record


def test_a_signal_while_renaming_the_results_is_deferred(tmp_path, monkeypatch):
    """SIGINT during the renames: the whole new result set is in place, then exit 130."""
    out = tmp_path / "out"
    real_replace = os.replace
    sent = []

    def replace(src, dst):
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    try:
        status = cli.main([*QUICK, "--out", str(out)])
    except KeyboardInterrupt:
        pytest.fail("the signal interrupted the renames")
    assert status == 130 and sent
    info = json.loads((out / "summary.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "summary.txt", "trajectory.csv"]
    for name, digest in info["files"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name


# --- disk full, reruns ------------------------------------------------------------
def test_disk_full_leaves_no_part_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    assert cli.main([*QUICK, "--out", str(out)]) == 0
    before = _snapshot(out)
    calls = []

    def full(fh, data):
        calls.append(len(data))
        if len(calls) == 2:
            fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
        fh.write(data)

    monkeypatch.setattr(_common, "_write_bytes", full)
    capsys.readouterr()
    assert cli.main([*QUICK, "--theta", "30", "--out", str(out)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "No space left on device" in line and str(out) in line and "nothing written" in line
    assert _snapshot(out) == before  # no .part file, the earlier results intact


def test_disk_full_in_a_new_folder_leaves_no_folder(tmp_path, monkeypatch, capsys):
    def full(fh, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(_common, "_write_bytes", full)
    assert cli.main([*QUICK, "--out", str(tmp_path / "new")]) == 2
    assert not (tmp_path / "new").exists()


def test_a_rerun_removes_the_earlier_runs_figures_but_no_user_file(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "out"
    assert cli.main(["simulate", "--dt", "0.05", "--out", str(out)]) == 0
    figures = sorted(p.name for p in out.glob("*.png"))
    assert len(figures) == 5  # Fig. 4's three, the dynamics' forces/powers and torque-speed
    (out / "notes.txt").write_text("mine")
    (out / figures[0]).write_bytes(b"edited by the user")  # no longer what parakin wrote: kept
    assert cli.main([*QUICK, "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["notes.txt", figures[0], "summary.json", "summary.txt", "trajectory.csv"])
    assert (out / figures[0]).read_bytes() == b"edited by the user"
    assert json.loads((out / "summary.json").read_text())["files"].keys() == {"summary.txt", "trajectory.csv"}


def test_a_retime_rerun_removes_the_earlier_runs_figures_but_no_user_file(tmp_path):
    """retime lists what it writes in summary.json as simulate does: a second run into the same
    folder with fewer outputs (--no-plots) removes the first run's figures."""
    pytest.importorskip("matplotlib")
    pytest.importorskip("toppra")
    out = tmp_path / "out"
    argv = ["retime", "--q-dot-max", "0.5", "--q-ddot-max", "5", "--gridpoints", "100", "--dt", "0.01",
            "--backend", "numpy", "--quiet", "--out", str(out)]
    assert cli.main(argv) == 0
    figures = ["retime_limits.png", "retime_phase_plane.png"]
    assert sorted(p.name for p in out.iterdir()) == sorted([*figures, "summary.json", "summary.txt", "trajectory.csv"])
    info = json.loads((out / "summary.json").read_text())
    assert info["files"].keys() == {*figures, "summary.txt", "trajectory.csv"}
    for name, digest in info["files"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    (out / "notes.txt").write_text("mine")
    assert cli.main([*argv, "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json", "summary.txt", "trajectory.csv"]
    assert json.loads((out / "summary.json").read_text())["files"].keys() == {"summary.txt", "trajectory.csv"}


def test_a_forged_record_cannot_delete_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    mine = out / "data.csv"
    mine.write_text("mine")
    digest = hashlib.sha256(b"keep").hexdigest()
    (out / "summary.json").write_text(json.dumps(
        {"files": {"../victim.txt": digest, "data.csv": hashlib.sha256(b"mine").hexdigest()}}))
    assert cli.main([*QUICK, "--out", str(out)]) == 0
    assert victim.read_text() == "keep" and mine.read_text() == "mine"


# --- argparse -------------------------------------------------------------------
@pytest.mark.parametrize("argv, expected", [
    (["simulat"], "invalid choice: 'simulat'"),
    (["simulate", "--presett", "sprint-z3"], "unrecognized arguments: --presett sprint-z3 (did you mean --preset?)"),
    (["simulate", "--lenght-unit=mm"], "(did you mean --length-unit?)"),
    (["forward", "--q", "1,2,3", "--gO", "0,0,0"], "(did you mean --g0?)"),
    (["simulate", "--backend", "numpi"], "(did you mean numpy?)"),
    (["compil"], "(did you mean compile?)"),
    (["forward"], "the following arguments are required: --q"),
])
def test_argparse_errors_are_one_line_with_a_suggestion(argv, expected, capsys):
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    line = _one_error_line(captured.err)
    assert expected in line and line.endswith("--help'") and "usage:" not in captured.err + captured.out
    if argv[0] in ("simulat", "compil"):
        assert line.startswith("parakin: error:") and "(did you mean" in line
    else:
        assert line.startswith(f"parakin {argv[0]}: error:")
