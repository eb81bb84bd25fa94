"""backend='auto', the default (issue 29, item 1): 'c' when a C compiler works, else 'numpy'
(said once on stderr), ``$PARAKIN_BACKEND`` over both, an explicit ``backend=`` over all; and the
public API's matrix gives under each choice what that backend gives when named.

The matrix compares bits, not tolerances: 'auto' must take the very path of the backend it
resolves to (the same kernels, the same screen), so any difference is a routing bug.  How far
the two backends may differ from each other (1e-12 relative where cond <= 100) is
test_backend_agreement.py's, checked here again on the default calls of both choices."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from parakin.cli.app import main
from parakin.mechanism import get
from parakin.runtime import c_build
from parakin.runtime import evaluators as ev
from parakin.runtime.evaluators import FALLBACK_MESSAGE

G = np.array([[0.3, 0.5, 0.64], [2.0, 0.4, 0.6], [-1.0, 0.2, 0.66], [0.1, 0.05, 0.62]])


@pytest.fixture
def decide_again(monkeypatch):
    """The once-per-process decision made afresh in the test and again after it (with the
    environment monkeypatch restores)."""
    ev.forget_backend()
    yield monkeypatch
    ev.forget_backend()


def _no_compiler(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv(ev.BACKEND_ENV, raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or clang on it


def test_auto_is_c_where_the_compiler_works_and_says_nothing(decide_again, capsys):
    decide_again.delenv(ev.BACKEND_ENV, raising=False)
    assert c_build.compiler_works()  # (the suite compiles kernels: this machine has one)
    assert ev.resolve_backend("auto", "f") == "c"
    assert capsys.readouterr().err == ""


def test_no_compiler_falls_back_to_numpy_once_with_one_message(decide_again, tmp_path, capsys):
    _no_compiler(decide_again, tmp_path)
    m = get("prs3")
    first = m.inverse_kinematics(G)
    second = m.jacobian(G)
    assert capsys.readouterr().err == FALLBACK_MESSAGE + "\n"  # once, not per call
    np.testing.assert_array_equal(first, m.inverse_kinematics(G, backend="numpy"))
    np.testing.assert_array_equal(second, m.jacobian(G, backend="numpy"))
    assert "install gcc or pass backend='numpy'" in FALLBACK_MESSAGE


def test_a_compiler_that_fails_on_the_kernels_flags_is_no_compiler(decide_again, tmp_path, capsys):
    """Found is not enough: the probe is built with the kernels' flags (-march=native ...)."""
    cc = tmp_path / "cc"
    cc.write_text("#!/bin/sh\necho 'error: unknown CPU' >&2\nexit 1\n")
    cc.chmod(cc.stat().st_mode | stat.S_IXUSR)
    decide_again.setenv("CC", str(cc))
    decide_again.delenv(ev.BACKEND_ENV, raising=False)
    assert ev.resolve_backend("auto", "f") == "numpy"
    assert capsys.readouterr().err == FALLBACK_MESSAGE + "\n"


def test_the_environment_overrides_auto_and_an_explicit_backend_overrides_it(decide_again, tmp_path, capsys):
    _no_compiler(decide_again, tmp_path)
    decide_again.setenv(ev.BACKEND_ENV, "casadi")
    assert ev.resolve_backend("auto", "f") == "casadi"
    assert ev.resolve_backend("numpy", "f") == "numpy"
    assert capsys.readouterr().err == ""  # chosen by the user: nothing to say


def test_a_bad_environment_value_is_one_line_naming_the_variable(decide_again, tmp_path, capsys):
    decide_again.setenv(ev.BACKEND_ENV, "fortran")
    with pytest.raises(ValueError, match=r"^PARAKIN_BACKEND must be one of numpy, casadi, c .*got 'fortran'$"):
        get("prs3").inverse_kinematics(G)
    assert main(["simulate", "--preset", "sprint-z3", "--no-plots", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("parakin simulate: error: PARAKIN_BACKEND must be one of") and err.count("\n") == 1
    with pytest.raises(ValueError, match=r"inverse_kinematics: backend must be one of \('auto', 'numpy', "):
        get("prs3").inverse_kinematics(G, backend="C")


def test_every_default_is_auto():
    """One default everywhere a backend is taken: the methods, the bound evaluators, the command line."""
    import inspect

    m = get("prs3")
    methods = [getattr(m, name) for name in dir(m) if not name.startswith("_")]
    # (evaluate, the one evaluation path, takes the backend its callers resolved: no default)
    with_backend = [fn for fn in methods if callable(fn) and "backend" in _parameters(fn) and fn != m.evaluate]
    assert len(with_backend) >= 20
    for fn in with_backend:
        assert _parameters(fn)["backend"].default == "auto", fn.__name__
    from parakin.analysis.retime import retime
    from parakin.analysis.workspace import workspace_map
    from parakin.bound import BoundEvaluator, BoundForwardKinematics, BoundForwardMotion

    for fn in (BoundEvaluator, BoundForwardKinematics, BoundForwardMotion, retime, workspace_map):
        assert inspect.signature(fn).parameters["backend"].default == "auto", fn
    for command in ("simulate", "workspace", "retime"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
    # (argparse's defaults themselves: the summary names the backend that ran, see test_cli.py)


def _parameters(fn):
    import inspect

    return inspect.signature(fn).parameters


def _matrix(m, rng):
    """The public API's calls (test_backend_agreement.py's, with the dynamics, the forward problems
    and a bound evaluator), each as keyword arguments -> value."""
    n = len(G)
    gd, gdd = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 5
    qd, qdd = rng.normal(size=(n, 3)) * 0.1, rng.normal(size=(n, 3))
    q = m.inverse_kinematics(G, backend="numpy")
    return {
        "inverse_kinematics": lambda **k: m.inverse_kinematics(G, **k),
        "pose": lambda **k: m.pose(G, **k),
        "coordinate_maps": lambda **k: m.coordinate_maps(G, **k),
        "twist": lambda **k: m.twist(G, gd, **k),
        "accelerator": lambda **k: m.accelerator(G, gd, gdd, **k),
        "jacobian": lambda **k: m.jacobian(G, **k),
        "actuator_jacobian": lambda **k: m.actuator_jacobian(G, **k),
        "hessian": lambda **k: m.hessian(G, **k),
        "inverse_velocity": lambda **k: m.inverse_velocity(G, gd, **k),
        "inverse_acceleration": lambda **k: m.inverse_acceleration(G, gd, gdd, **k),
        "inverse_acceleration N=1": lambda **k: m.inverse_acceleration(G[0], gd[0], gdd[0], **k),
        "motion": lambda **k: m.motion(G, gd, gdd, **k),
        "forward_velocity": lambda **k: m.forward_velocity(G, qd, **k),
        "forward_accelerator": lambda **k: m.forward_accelerator(G, qd, qdd, **k),
        "forward_acceleration": lambda **k: m.forward_acceleration(G, qd, qdd, **k),
        "limb_joint_rates": lambda **k: m.limb_joint_rates(G, qd, **k),
        "limb_joint_accelerations": lambda **k: m.limb_joint_accelerations(G, qd, qdd, **k),
        "conditioning": lambda **k: m.conditioning(G, **k),
        "inverse_dynamics": lambda **k: m.inverse_dynamics(G, gd, gdd, **k),
        "joint_limits": lambda **k: m.joint_limits(G, **k).margin,
        "forward_kinematics": lambda **k: m.forward_kinematics(q, g0=G, **k),
        "forward_motion": lambda **k: tuple(m.forward_motion(q, qd, qdd, g0=G, **k)),
        "bound inverse_acceleration": lambda **k: m.bind("inverse_acceleration", **k)(G[0], gd[0], gdd[0]).copy(),
    }


def _parts(value):
    return [np.asarray(v) for v in value] if isinstance(value, tuple) else [np.asarray(value)]


@pytest.mark.parametrize("choice", ["numpy", "c"])
def test_the_public_api_under_each_choice_is_that_backend(decide_again, choice):
    decide_again.setenv(ev.BACKEND_ENV, choice)
    other = {"numpy": "c", "c": "numpy"}[choice]
    m = get("prs3")
    for name, call in _matrix(m, np.random.default_rng(29)).items():
        default, named, crossed = call(), call(backend=choice), call(backend=other)
        for x, y, z in zip(_parts(default), _parts(named), _parts(crossed), strict=True):
            assert x.shape == y.shape and x.dtype == y.dtype, name
            np.testing.assert_array_equal(x, y, err_msg=f"{name}: 'auto' ({choice}) is not backend={choice!r}")
            # the backends' documented agreement: these poses are well conditioned (cond <= 4)
            x, z = x.reshape(x.shape[0] if x.ndim > 1 else 1, -1), z.reshape(z.shape[0] if z.ndim > 1 else 1, -1)
            diff = np.linalg.norm(x - z, axis=-1)
            assert (diff <= 1e-12 * np.linalg.norm(z, axis=-1) + 1e-15).all(), f"{name}: {choice} vs {other}"
    assert m.conditioning(G, backend="numpy").max() <= 100


def test_the_command_line_summary_names_the_backend_that_ran(decide_again, tmp_path):
    decide_again.setenv(ev.BACKEND_ENV, "numpy")
    out = tmp_path / "r"
    assert main(["simulate", "--preset", "sprint-z3", "--no-plots", "--quiet", "--no-dynamics", "--out", str(out)]) == 0
    assert "simulation, backend numpy" in (out / "summary.txt").read_text().splitlines()[0]
    assert os.environ[ev.BACKEND_ENV] == "numpy"
