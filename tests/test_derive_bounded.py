"""A user's derivation is bounded: a child process with hard limits (issue 30, critical 5).

Before, ``Mechanism("my_robot.toml")`` derived in-process under a CPU-time signal that a
long SymPy call (or a thread other than the main one) could miss: a derivation, and
``make test``, could run forever.  Now it runs in ``python -m parakin.derive.child``, killed
by ``RLIMIT_CPU`` at its budget or by the parent at its wall-clock deadline, with one line
naming the stage; nothing is left in the cache; a line on stderr says at once that a
derivation runs; and a flipped actuator axis is refused before deriving, in a second.

The children here are made to derive forever by a ``sitecustomize`` module on their
``PYTHONPATH`` (it runs at every interpreter start): it switches the in-process watchdog
off (the failure seen: its signal never came) and puts a SymPy ``simplify`` that takes
hours (test_rotary's) or a sleep into the first stage, solving the constraints.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from parakin.mechanism import Mechanism
from parakin.mechanisms import DescriptionError, load, load_description
from parakin.runtime import description_cache

HERE = Path(__file__).resolve().parent
RRS3 = HERE / "descriptions" / "rrs3.toml"
STAGE = "solving the constraints for phi, x, y; give their closed forms in [pose.solution]"

SITECUSTOMIZE = '''
import os, time
if os.environ.get("DERIVE_FOREVER"):
    import sympy as sp
    from parakin.derive import mechanism as m

    m.Watchdog.__enter__ = lambda self: (setattr(self, "t0", time.process_time()), setattr(self, "stages", []),
                                         self)[-1]
    m.Watchdog.check = lambda self: None

    def forever(*args):
        with open(os.environ["DERIVE_PID_FILE"], "w") as fh:
            fh.write(str(os.getpid()))
        if os.environ["DERIVE_FOREVER"] == "sleep":
            time.sleep(3600)
        x = sp.Symbol("x")
        sp.simplify(sp.expand((sum(sp.sin(k * x) ** 3 for k in range(1, 9)) + 1) ** 6))  # hours

    m.solve_constraints = forever
'''


@pytest.fixture
def forever(tmp_path, monkeypatch):
    """Children of this test derive forever: ``forever("simplify")`` or ``forever("sleep")``;
    returns the file where the child writes its pid once it is stuck."""
    folder = tmp_path / "site"
    folder.mkdir()
    (folder / "sitecustomize.py").write_text(SITECUSTOMIZE)
    pid_file = tmp_path / "child.pid"

    def make(how):
        monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(folder)] + sys.path))
        monkeypatch.setenv("DERIVE_FOREVER", how)
        monkeypatch.setenv("DERIVE_PID_FILE", str(pid_file))
        return pid_file
    return make


def _leftovers(cache: Path) -> list[str]:
    return sorted(p.name for p in (cache / "mechanisms").iterdir()) if (cache / "mechanisms").exists() else []


def _gone(pid: int, seconds: float = 5.0) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def test_a_derivation_stuck_in_sympy_is_killed_at_its_cpu_budget(tmp_path, fresh_cache, forever, monkeypatch,
                                                                  capfd):
    """Killed by RLIMIT_CPU at a 1 s budget, although the watchdog is off and SymPy would run
    for hours; one line naming the stage; nothing in the cache; the announcement came first."""
    from parakin.derive import generate

    pid_file = forever("simplify")
    monkeypatch.setattr(generate, "DERIVE_BUDGET_S", 1.0)
    path = tmp_path / "rrs3_user.toml"
    path.write_text(RRS3.read_text())
    t0 = time.monotonic()
    with pytest.raises(DescriptionError) as info:
        Mechanism(str(path))
    assert time.monotonic() - t0 < 30  # the budget (CPU) plus the child's start, not hours
    assert str(info.value) == f"rrs3: derivation exceeded its budget of 1 s CPU time while {STAGE}"
    assert _gone(int(pid_file.read_text()))
    assert _leftovers(fresh_cache) == []  # no MANIFEST.json, no build folder
    err = capfd.readouterr().err
    assert f"parakin: deriving {path} (first use; about 20-60 s, cached afterwards in " in err


def test_a_child_that_hangs_without_using_cpu_is_killed_at_its_wall_limit(tmp_path, forever):
    pid_file = forever("sleep")
    spec = load_description(RRS3)
    t0 = time.monotonic()
    with pytest.raises(DescriptionError) as info:
        description_cache.derive_in_child(spec, tmp_path / "out", budget=60, wall=2)
    assert time.monotonic() - t0 < 2 + description_cache.STARTUP_S  # SymPy's import, then 2 s
    assert str(info.value) == f"rrs3: derivation exceeded its time limit of 2 s (wall clock) while {STAGE}"
    assert _gone(int(pid_file.read_text()))


PARENT = """
import sys
from parakin.mechanism import Mechanism
Mechanism(sys.argv[1])
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "sigkill"])
def test_the_parent_s_end_ends_the_child_and_the_announcement_comes_at_once(tmp_path, fresh_cache, forever, sig):
    """The announcement is on stderr while the child derives (before, a first use was silent for
    20-25 s); SIGINT to the parent alone (not its process group) ends the child too (the parent
    kills it), and so does SIGKILL (the child ends at the end of its request pipe)."""
    pid_file = forever("sleep")
    path = tmp_path / "rrs3_user.toml"
    path.write_text(RRS3.read_text())
    # SIGINT at its default in the child: a shell's background job (`make test &`) ignores it, and exec keeps that
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(path)], stderr=subprocess.PIPE, text=True,
                              preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = parent.stderr.readline()
        assert line.startswith(f"parakin: deriving {path} (first use; about 20-60 s"), line
        end = time.monotonic() + 30
        while not pid_file.exists() or not pid_file.read_text():  # the child is in its (endless) stage
            assert time.monotonic() < end and parent.poll() is None
            time.sleep(0.05)
        child = int(pid_file.read_text())
        parent.send_signal(sig)
        assert parent.wait(timeout=10) != 0
        if sig == signal.SIGINT:
            assert "KeyboardInterrupt" in parent.stderr.read()
        assert _gone(child)
        if sig == signal.SIGKILL:  # a killed parent leaves its build folder to the next run's clean-up
            from parakin.runtime import cache as _cache

            _cache.remove_stale_builds(fresh_cache / "mechanisms")
        assert _leftovers(fresh_cache) == []
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.wait()


def test_a_flipped_actuator_is_refused_before_deriving(tmp_path, fresh_cache, monkeypatch):
    """Before: refused after the whole derivation (about 37 s here).  Now: no child is started,
    the numeric check of the description refuses it in a second or two (SymPy's import)."""
    def no_derivation(*args, **kwargs):
        raise AssertionError("a derivation was started")

    monkeypatch.setattr(description_cache, "derive_in_child", no_derivation)
    text = load("tricept").text
    assert text.count('axis = "u"') == 1
    path = tmp_path / "tricept_flipped.toml"
    path.write_text(text.replace('axis = "u"', 'axis = "-u"'))
    t0 = time.monotonic()
    with pytest.raises(DescriptionError, match=r"leg 1: actuated joint joints\[1\] \(P, axis '-u'\): dL/dtheta1 = "
                       r"0\.2846\d+ \(derivative of the actuator expression\) but the joint's rate from the screws, "
                       r"J_a \[J_v; J_w\], is -0\.2846\d+ at g = \(theta1 = 0, theta2 = 0, rho = 0\.6\)"):
        Mechanism(str(path))
    assert time.monotonic() - t0 < 10
    assert _leftovers(fresh_cache) == []


@pytest.mark.parametrize("name", ["tricept", "exechon", "delta"])
def test_the_numeric_model_is_the_generated_evaluators(name):
    """The early check reads the description evaluated numerically; its inputs agree with the
    generated evaluators of the built-ins (to the differences' error), so it refuses nothing
    the check after the derivation accepts."""
    import numpy as np

    from parakin.mechanisms import consistency
    from parakin.runtime import evaluators as ev

    spec = load(name)
    geo = tuple(spec.defaults()[p] for p in spec.parameter_names)
    rng = np.random.default_rng(5)
    g = consistency._home(spec) + rng.uniform(-0.02, 0.02, (7, len(spec.coordinate_names)))
    numeric = consistency.model_evaluator(spec)
    for fn in ("inverse_kinematics", "diagnostics", "actuator_jacobian") + (("pose",) if spec.pose.constrained else ()):
        generated = ev.evaluate(fn, {"g": np.ascontiguousarray(g)}, geo, len(g), "numpy", name)
        for out, value in numeric(fn, g).items():
            np.testing.assert_allclose(value, np.reshape(generated[out], value.shape), rtol=0, atol=1e-11,
                                       err_msg=f"{name} {fn} {out}")
    assert consistency.check_before_deriving(spec) == consistency.POSES


def test_the_watchdog_s_own_stop_in_the_child_is_the_same_one_line_error(tmp_path):
    """Where the watchdog works (a real derivation over its budget, no patch), its message comes
    back through the pipe unchanged, and the child's folder holds nothing."""
    spec = load_description(RRS3)
    with pytest.raises(DescriptionError, match=r"^rrs3: derivation exceeded its budget of 0.5 s CPU time while "
                                               r"(solving|verifying|differentiating|staging|writing|building)"):
        description_cache.derive_in_child(spec, tmp_path / "out", budget=0.5)
    assert not (tmp_path / "out" / "rrs3" / "MANIFEST.json").exists()


def test_the_child_does_not_import_modules_from_the_user_s_working_folder(tmp_path, forever, monkeypatch):
    """``python -m`` puts the working folder first on sys.path; the child runs in its own folder,
    so a casadi.py where the user stands is not imported (it would end the child here; casadi is
    first imported after the interpreter's start, unlike sympy, which the sitecustomize imports)."""
    pid_file = forever("sleep")
    here = tmp_path / "here"
    here.mkdir()
    (here / "casadi.py").write_text("raise SystemExit('the casadi.py of the working folder was imported')\n")
    monkeypatch.chdir(here)
    with pytest.raises(DescriptionError, match=r"time limit of 1 s \(wall clock\) while solving the constraints"):
        description_cache.derive_in_child(load_description(RRS3), tmp_path / "out", budget=60, wall=1)
    assert _gone(int(pid_file.read_text()))
