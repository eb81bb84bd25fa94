"""Bad input, singularities, unreachable poses, broken artifacts: clear errors, masks.

A catalogue of distinct bad inputs across the API and the CLI, each asserting
the error type and that the message names the problem, then hypothesis
fuzzing of the public API: only the documented exception types may escape,
no warning may be emitted and no NaN returned outside ``errors='mask'``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from parakin import (
    CompilerUnavailableError,
    GeneratedArtifactError,
    SingularConfigurationError,
    UnreachablePoseError,
    prs3,
)
from parakin.analysis.trajectory import MotionLaw
from parakin.mechanism import get as get_mechanism
from parakin.runtime import artifacts
from parakin.runtime import evaluators as ev
from parakin.screws import limb, screw
from parakin.screws.parallel import Limb, ParallelManipulator

G0 = np.array([0.3, 0.7, 0.645])
GD0 = np.array([1.0, 0.2, 0.05])
ROOT = Path(__file__).resolve().parents[1]


def unreachable_theta(psi=0.3):
    """A tilt at which some rod cannot reach (the Sprint Z3 reaches up to ~110 deg)."""
    return np.array([psi, 2.4, 0.645])


def actuation_singular_pose(psi=0.3):
    """Bisect theta to where the first rod becomes horizontal: s1.s3 < 3e-5 (radicand < 1e-9)."""
    lo, hi = 0.7, 2.4

    def min_rad(th):
        return ev.evaluate("inverse_kinematics", {"g": np.array([[psi, th, 0.645]])},
                           prs3.SPRINT_Z3.as_tuple(), 1, "numpy")["reach"].min()

    assert min_rad(lo) > 0 > min_rad(hi)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if min_rad(mid) > 0:
            lo = mid
        else:
            hi = mid
        if 0 < min_rad(lo) < 1e-9:
            break
    assert 0 < min_rad(lo) < 1e-9
    return np.array([psi, lo, 0.645])


CATALOGUE = [
    # (id, call, exception type, message regex)
    ("g shape", lambda: prs3.inverse_kinematics(np.zeros(2)), ValueError, r"g must have shape \(\.\.\., 3\)"),
    ("g NaN", lambda: prs3.inverse_kinematics([0.1, np.nan, 0.6]), ValueError, r"g contains 1 NaN"),
    ("g inf", lambda: prs3.jacobian([np.inf, 0.1, 0.6]), ValueError, r"g contains 1 NaN or infinite"),
    ("g complex", lambda: prs3.hessian(np.array([0.1, 0.2, 0.6j])), ValueError, r"g must hold real numbers"),
    ("g strings", lambda: prs3.twist(["a", "b", "c"], GD0), ValueError, r"g must hold real numbers"),
    ("g booleans", lambda: prs3.pose([True, False, True]), ValueError, r"g must hold real numbers"),
    ("g ragged", lambda: prs3.pose([[0, 0, 0.6], [0, 0]]), ValueError, r"g must be an array"),
    ("g None", lambda: prs3.pose(None), ValueError, r"g must hold real numbers"),
    ("batch mismatch", lambda: prs3.inverse_velocity(np.zeros((2, 3)) + G0, np.zeros((4, 3))), ValueError,
     r"batch shapes do not broadcast: g \(2,\), g_dot \(4,\)"),
    ("g_ddot shape", lambda: prs3.inverse_acceleration(G0, GD0, np.zeros(2)), ValueError, r"g_ddot must have shape"),
    ("q_a_dot NaN", lambda: prs3.forward_velocity(G0, [0, np.nan, 0]), ValueError, r"q_a_dot contains 1 NaN"),
    ("backend", lambda: prs3.inverse_kinematics(G0, backend="fortran"), ValueError, r"backend must be one of"),
    ("errors", lambda: prs3.jacobian(G0, errors="ignore"), ValueError, r"errors must be 'raise' or 'mask'"),
    ("tol", lambda: prs3.jacobian(G0, singularity_tol=-1), ValueError, r"singularity_tol must be a number in \[0, 1\)"),
    ("geometry type", lambda: prs3.jacobian(G0, geometry=(0.25, 0.3125, 0.54)), ValueError,
     r"geometry must be a parakin.prs3.Geometry"),
    ("geometry negative", lambda: prs3.Geometry(a=-0.25), ValueError, r"a must be a positive finite length"),
    ("geometry inconsistent", lambda: prs3.Geometry(l3=0.05), ValueError, r"\|b - a\| = 0.0625 m must be smaller than l3"),
    ("geometry string", lambda: prs3.Geometry(b="wide"), ValueError, r"b must be a number"),
    ("geometry bool", lambda: prs3.Geometry(l3=True), ValueError, r"l3 must be a number"),
    ("geometry NaN", lambda: prs3.Geometry(a=float("nan")), ValueError, r"a must be a positive finite length"),
    ("unreachable", lambda: prs3.inverse_kinematics(unreachable_theta()), UnreachablePoseError,
     r"unreachable at sample 0: limb \d cannot reach \(1 - s3x\^2 - s3y\^2 .*= -[\d.]+ < 0; [\d.]+ mm short\)"),
    ("unreachable in batch", lambda: prs3.inverse_acceleration(np.stack([G0, unreachable_theta()]), GD0, GD0),
     UnreachablePoseError, r"unreachable at sample 1"),
    ("actuation singularity", lambda: prs3.inverse_velocity(actuation_singular_pose(), GD0), SingularConfigurationError,
     r"actuation singularity at sample 0: limb \d: s1 \. s3, the cosine between rod and slider = [\d.e-]+ <= singularity_tol"),
    ("pivot threshold", lambda: prs3.forward_velocity(G0, [0.1, 0, 0], singularity_tol=0.9), SingularConfigurationError,
     r"QR pivot ratio [\d.]+ <= singularity_tol = 0.9"),
    ("overflow", lambda: prs3.inverse_acceleration(G0, [1e200, 0, 0], [0, 0, 0]), ValueError,
     r"q_a_ddot overflows .* too large"),
    # overflow inside J (a NaN pivot ratio) is an overflow, not a singularity
    ("overflow in J", lambda: prs3.forward_accelerator([0.3, 0.7, 1e300], [1, 0, 0], [0, 0, 0]), ValueError,
     r"accelerator overflows .* too large"),
    ("conditioning length", lambda: prs3.conditioning(G0, length=0.0), ValueError, r"length must be a positive"),
    ("conditioning unreachable", lambda: prs3.conditioning(unreachable_theta()), UnreachablePoseError, r"unreachable"),
    ("motion law speed", lambda: MotionLaw(psi_dot_max=0.0, psi_ddot_max=1.0), ValueError, r"psi_dot_max must be positive"),
    ("motion law accel", lambda: MotionLaw(psi_dot_max=1.0, psi_ddot_max=-1.0), ValueError, r"psi_ddot_max must be positive"),
    ("motion law short", lambda: MotionLaw(psi_dot_max=5.0, psi_ddot_max=1.0, psi_total=1.0), ValueError,
     r"too short to reach psi_dot_max"),
    ("motion law dt", lambda: MotionLaw(1.0, 10.0).times(dt=-1e-3), ValueError, r"dt must be positive"),
    ("motion law t NaN", lambda: MotionLaw(1.0, 10.0).psi([0.0, np.nan]), ValueError, r"t contains NaN"),
    ("twist axis", lambda: screw.revolute_twist([0, 0, 2.0], [0, 0, 0]), ValueError, r"axis must be a unit vector"),
    ("limb rates", lambda: limb.limb_accelerator(np.zeros((3, 6)), np.zeros(4), np.zeros(3)), ValueError,
     r"theta_dot must have shape \(\.\.\., 3\)"),
    ("no limbs", lambda: ParallelManipulator([]), ValueError, r"non-empty sequence of Limb"),
    ("limb index", lambda: Limb(np.eye(6)[:5], np.zeros((1, 6)), np.zeros((1, 6)), actuated=5,
                                actuation_wrench=np.zeros(6)), ValueError, r"actuated must be a joint index in 0..4"),
    ("limb wrench shape", lambda: Limb(np.eye(6)[:5], np.zeros((2, 6)), np.zeros((1, 6))), ValueError,
     r"constraint_wrenches must have shape \(\.\.\., 1, 6\)"),
]


@pytest.mark.parametrize("call, exc, match", [c[1:] for c in CATALOGUE], ids=[c[0] for c in CATALOGUE])
def test_catalogue(call, exc, match):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way to the error
        with pytest.raises(exc, match=match) as info:
            call()
    assert type(info.value) is exc  # the documented type, not a broader or different one


def test_catalogue_is_large_enough():
    assert len(CATALOGUE) + len(CLI_CASES) >= 30


def test_errors_carry_the_offending_samples():
    g = np.stack([G0, unreachable_theta(), G0, unreachable_theta(1.0)])
    with pytest.raises(UnreachablePoseError) as info:
        prs3.inverse_kinematics(g)
    np.testing.assert_array_equal(info.value.samples, [1, 3])
    assert "2 of 4 samples are unreachable" in str(info.value)
    g2 = g.reshape(2, 2, 3)
    with pytest.raises(UnreachablePoseError, match=r"sample 1 \(batch index \(0, 1\)\)"):
        prs3.inverse_kinematics(g2)


@pytest.mark.parametrize("backend", ["numpy", "casadi", "c"])
def test_mask_mode_keeps_the_good_samples(backend):
    g = np.tile(G0, (6, 1))
    g[2] = unreachable_theta()
    g[4] = actuation_singular_pose()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = prs3.inverse_acceleration(g, GD0, GD0, backend=backend, errors="mask")
        # (limits=False: the singular pose is beyond the example S-joint cone, which is not the point here)
        ik = prs3.inverse_kinematics(g, backend=backend, errors="mask", limits=False)
    np.testing.assert_array_equal(res.valid, [True, True, False, True, False, True])
    assert np.isnan(res.value[[2, 4]]).all() and np.isfinite(res.value[res.valid]).all()
    good = prs3.inverse_acceleration(G0, GD0, GD0, backend=backend)
    np.testing.assert_allclose(res.value[res.valid], np.broadcast_to(good, (4, 3)), rtol=1e-14)
    # the IK is defined at the actuation singularity, not at the unreachable pose
    np.testing.assert_array_equal(ik.valid, [True, True, False, True, True, True])


def test_every_batched_function_has_a_mask_mode():
    for name in prs3.__all__:
        fn = getattr(prs3, name)
        # inertial_parameters and wrench_at_point are not evaluated per sample (no validity to mask)
        if callable(fn) and name not in ("Geometry", "Masked", "Motion", "ForwardMotion", "Prs3", "manipulator",
                                         "mechanism", "constrained_coordinates", "inertial_parameters",
                                         "wrench_at_point", "Dynamics"):
            args = {"inverse_kinematics": (G0,), "pose": (G0,), "coordinate_maps": (G0,), "jacobian": (G0,),
                    "hessian": (G0,), "twist": (G0, GD0), "accelerator": (G0, GD0, GD0),
                    "inverse_velocity": (G0, GD0), "inverse_acceleration": (G0, GD0, GD0),
                    "forward_velocity": (G0, GD0), "forward_accelerator": (G0, GD0, GD0),
                    "forward_acceleration": (G0, GD0, GD0), "actuator_jacobian": (G0,),
                    "limb_joint_rates": (G0, GD0), "limb_joint_accelerations": (G0, GD0, GD0),
                    "motion": (G0, GD0, GD0), "conditioning": (G0,),
                    "inverse_dynamics": (G0, GD0, GD0), "dynamics_regressor": (G0, GD0, GD0),
                    "forward_kinematics": (prs3.inverse_kinematics(G0),),
                    "forward_motion": (prs3.inverse_kinematics(G0), GD0, GD0),
                    "stiffness": (G0,), "deflection": (G0, [0.0, 0.0, 100.0, 0.0, 0.0, 0.0]),
                    "natural_frequencies": (G0,), "stiffness_measures": (G0,)}[name]
            res = fn(*args, errors="mask")
            assert isinstance(res, prs3.Masked) and bool(res.valid), name


def test_conditioning_is_dimensionally_consistent():
    """The same mechanism in millimetres has the same condition number."""
    g = np.array([[0.3, 0.7, 0.645], [1.2, 0.2, 0.6], [-2.0, 0.5, 0.7]])
    mm = prs3.Geometry(a=250.0, b=312.5, l3=540.0)
    c_m = prs3.conditioning(g)
    # (the example joint limits are in m: limits=False in millimetres, and at the singular pose, beyond them)
    c_mm = prs3.conditioning(g * [1, 1, 1000], geometry=mm, limits=False)
    np.testing.assert_allclose(c_mm, c_m, rtol=1e-12)
    # and it blows up at the actuation singularity
    assert prs3.conditioning(actuation_singular_pose(), limits=False) > 1e5  # ~1/c with c < 3e-5


def test_manipulator_refuses_unreachable_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(UnreachablePoseError):
            prs3.manipulator(unreachable_theta())


# --- broken generated artifacts ---------------------------------------------------
@pytest.fixture
def fake_generated(tmp_path, monkeypatch):
    """A private copy of generated/ importable as fakegen; returns its prs3 folder."""
    pkg = tmp_path / "fakegen"
    shutil.copytree(ROOT / "generated", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(artifacts, "_package", lambda m: f"fakegen.{m}")
    ev.clear_caches()
    yield pkg / "prs3"
    for mod in [m for m in sys.modules if m.startswith("fakegen")]:
        del sys.modules[mod]
    monkeypatch.undo()
    ev.clear_caches()


def test_fake_generated_copy_works(fake_generated):
    np.testing.assert_allclose(prs3.inverse_kinematics(G0), prs3.inverse_kinematics(G0, backend="casadi"))


def test_missing_manifest(fake_generated):
    (fake_generated / "MANIFEST.json").unlink()
    with pytest.raises(GeneratedArtifactError, match=r"missing or corrupt .*make regenerate"):
        prs3.inverse_kinematics(G0)


def test_corrupt_manifest(fake_generated):
    (fake_generated / "MANIFEST.json").write_text("{not json")
    with pytest.raises(GeneratedArtifactError, match=r"missing or corrupt"):
        prs3.inverse_kinematics(G0)


def test_edited_numpy_module(fake_generated):
    p = fake_generated / "numpy_prs3.py"
    p.write_text(p.read_text().replace("np.sqrt", "np.cbrt", 1))
    with pytest.raises(GeneratedArtifactError, match=r"numpy_prs3.py does not match MANIFEST.json"):
        prs3.inverse_kinematics(G0, backend="numpy")  # (the module is loaded by its first use)


def test_missing_casadi_file(fake_generated):
    (fake_generated / "casadi" / "prs3_jacobian.casadi").unlink()
    with pytest.raises(GeneratedArtifactError, match=r"prs3_jacobian.casadi is missing"):
        prs3.jacobian(G0, backend="casadi")
    np.testing.assert_allclose(prs3.jacobian(G0), prs3.jacobian(G0, backend="c"), atol=1e-15)  # others unaffected


def test_unreadable_casadi_file(fake_generated):
    """A .casadi file this CasADi cannot read (hash made to match, so the load itself fails)."""
    import hashlib

    f = fake_generated / "casadi" / "prs3_jacobian.casadi"
    f.write_bytes(b"this is not a serialized CasADi Function")
    man = json.loads((fake_generated / "MANIFEST.json").read_text())
    man["files"]["prs3/casadi/prs3_jacobian.casadi"] = hashlib.sha256(f.read_bytes()).hexdigest()
    (fake_generated / "MANIFEST.json").write_text(json.dumps(man))
    with pytest.raises(GeneratedArtifactError, match=r"cannot read prs3_jacobian.casadi .* casadi=="):
        prs3.jacobian(G0, backend="casadi")


def test_no_c_compiler(tmp_path, monkeypatch, fresh_cache):
    monkeypatch.setenv("CC", "no-such-compiler")
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing to find
    ev.clear_caches()
    try:
        with pytest.raises(CompilerUnavailableError, match=r"backend='c' needs a C compiler .* backend='numpy'"):
            prs3.inverse_kinematics(G0, backend="c")
    finally:
        monkeypatch.undo()
        ev.clear_caches()


def test_c_kernels_compile_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PARAKIN_CACHE_DIR", str(tmp_path))
    ev.clear_caches()
    try:
        path = ev.compile_c("prs3", "inverse_kinematics")
        assert path.parent == tmp_path and path.exists()
        mtime = path.stat().st_mtime_ns
        ev.clear_caches()
        assert ev.compile_c("prs3", "inverse_kinematics") == path and path.stat().st_mtime_ns == mtime  # reused, not rebuilt
    finally:
        monkeypatch.undo()
        ev.clear_caches()


# --- CLI ---------------------------------------------------------------------
PARAKIN = shutil.which("parakin", path=str(Path(sys.executable).parent)) or shutil.which("parakin")

CLI_CASES = [
    ("unknown option", ["simulate", "--frobnicate"], "unrecognized arguments"),
    ("theta not a number", ["simulate", "--theta", "forty"], "is not a number"),
    ("negative dt", ["simulate", "--dt", "-1"], "must be positive"),
    ("both sources", ["simulate", "--preset", "sprint-z3", "--trajectory", "x.csv"], "not allowed with argument"),
    ("missing column", ["simulate", "--trajectory", "{missing}"], "missing column(s) z"),
    ("non-numeric", ["simulate", "--trajectory", "{text}"], "is not a number"),
    ("unsorted times", ["simulate", "--trajectory", "{unsorted}"], "not increasing"),
    ("duplicate times", ["simulate", "--trajectory", "{duplicate}"], "duplicate time"),
    ("out is a file", ["simulate", "--no-plots", "--dt", "0.05", "--out", "{file}"], "error"),
]


@pytest.mark.parametrize("argv", [c[1] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input(tmp_path, argv):
    match = dict((tuple(c[1]), c[2]) for c in CLI_CASES)[tuple(argv)]
    rows = "\n".join(f"{k * 0.01},0.1,0.5,0.6" for k in range(10))
    files = {
        "missing": "t,psi,theta\n" + "\n".join(f"{k},0,0" for k in range(10)),
        "text": "t,psi,theta,z\n" + rows + "\n0.2,0.1,fifty,0.6",
        "unsorted": "t,psi,theta,z\n" + rows + "\n0.05,0.1,0.5,0.6",
        "duplicate": "t,psi,theta,z\n" + rows + "\n0.09,0.1,0.5,0.6",
        "file": "I am a file, not a folder",
    }
    paths = {}
    for key, text in files.items():
        paths[key] = tmp_path / f"{key}.csv"
        paths[key].write_text(text)
    argv = [a.format(**paths) for a in argv]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "out")]
    proc = subprocess.run([PARAKIN, *argv, *out], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert len(lines) == 1 and match in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


# --- fuzzing -------------------------------------------------------------------
DOCUMENTED = (ValueError,)  # UnreachablePoseError, SingularConfigurationError are ValueErrors
FUNCS3 = {
    "inverse_kinematics": 1, "pose": 1, "coordinate_maps": 1, "jacobian": 1, "hessian": 1, "conditioning": 1,
    "twist": 2, "inverse_velocity": 2, "forward_velocity": 2, "limb_joint_rates": 2,
    "accelerator": 3, "inverse_acceleration": 3, "forward_accelerator": 3, "forward_acceleration": 3,
    "limb_joint_accelerations": 3,
    "motion": 3, "forward_motion": 3,
}

shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)
arrays = st.one_of(
    hnp.arrays(np.float64, shapes, elements=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True), st.floats(-4, 4), st.floats(-4, 4))),
    hnp.arrays(np.float32, shapes, elements=st.floats(-4, 4, width=32)),
    hnp.arrays(np.int64, shapes, elements=st.integers(-3, 3)),
    # well-shaped batches of plausible magnitude, so that valid paths run too
    hnp.arrays(np.float64, st.tuples(st.integers(0, 3), st.just(3)), elements=st.floats(-1, 1)),
)


def _finite_where_valid(result):
    if isinstance(result, prs3.Masked):
        vals, valid = result.value, np.asarray(result.valid)
        for v in (vals if isinstance(vals, tuple) else (vals,)):
            v = np.asarray(v)
            good = v[valid] if v.ndim >= valid.ndim and v.shape[: valid.ndim] == valid.shape else v
            assert np.isfinite(good).all()
        return
    for v in (result if isinstance(result, tuple) else (result,)):
        assert np.isfinite(np.asarray(v)).all() or np.asarray(v).dtype == object


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mechanism=st.sampled_from(["prs3", "rps3", "tricept"]),
       name=st.sampled_from(sorted(FUNCS3) + ["forward_kinematics"]), data=st.data(), mask=st.booleans())
def test_fuzz_public_api(mechanism, name, data, mask):
    args = [data.draw(arrays) for _ in range(FUNCS3.get(name, 1))]
    fn = getattr(prs3 if mechanism == "prs3" else get_mechanism(mechanism), name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            res = fn(*args, errors="mask" if mask else "raise")
        except DOCUMENTED:
            event("documented error")
            return
    event("evaluated")
    if name == "conditioning":
        c = res.value if mask else res
        assert np.all((np.asarray(c) >= 1 - 1e-12) | np.isnan(c) | np.isinf(c))
        return
    _finite_where_valid(res)


@settings(max_examples=100, deadline=None)
@given(a=arrays, b=arrays, func=st.sampled_from(["lie_bracket", "reciprocal_product", "move_twist"]))
def test_fuzz_screw_api(a, b, func):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            out = getattr(screw, func)(a, b)
        except DOCUMENTED:
            return
    assert np.isfinite(out).all() or not np.isfinite(np.asarray(a, float)).all()
