"""The MJCF export (issue 25, section 3) checked in MuJoCo itself.

MuJoCo is an independent rigid-body engine: it builds its own tree kinematics from the
exported bodies and joints, its own mass matrix and bias forces (``mj_inverse``), its own
constraint Jacobians of the connect and weld equalities.  Agreement with parakin's
closed-loop inverse dynamics therefore checks the export (frames, axes, inertia, the cut of
the loops) and the state mapping (qpos, qvel, qacc from Eqs. 8 and 20) together.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

import parakin
from parakin.analysis.default_paths import PATHS
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw
from parakin.cli import main
from parakin.export.mjcf import SOLVER, mjcf_model, quaternion
from parakin.export.mjcf_layout import limb_layouts
from parakin.export.mjcf_state import mujoco_state

mujoco = pytest.importorskip("mujoco")  # in the dev extra: CI runs these

from parakin.export.mujoco_run import inverse_forces, load, track  # noqa: E402

BUILTINS = ["prs3", "rps3", "tricept", "delta", "exechon"]


def _path(name):
    """A short motion of each built-in through its workspace (few samples: each costs one MuJoCo call)."""
    if name in PATHS:
        return PATHS[name].sample(dt=PATHS[name].duration / 20)
    if name == "rps3":  # the paper's motion law at the 3-RPS's own height and a smaller tilt
        return MotionLaw(psi_dot_max=1.0, psi_ddot_max=5.0, theta=0.3, z=0.45).sample(dt=0.2)
    return SPRINT_Z3_MOTION.sample(dt=0.05)


def _interior_pose(mech, frac=0.3):
    lo = np.array([w[1] for w in mech.spec.workspace])
    hi = np.array([w[2] for w in mech.spec.workspace])
    return lo + frac * (hi - lo)


def _closure(m, d):
    return float(np.abs(d.efc_pos[:d.ne]).max(initial=0.0))


@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_loads_with_its_joints_masses_and_closed_loops(name):
    mech = parakin.get(name)
    model = mjcf_model(mech)
    m, d = load(model)
    # joint count: every 1-DOF joint component of every limb is a MuJoCo DOF, except a limb's
    # last spherical joint, which is the connect equality (3 rotations about its centre)
    kinds = [int(m.jnt_type[i]) for i in range(m.njnt)]
    dofs = {int(mujoco.mjtJoint.mjJNT_HINGE): 1, int(mujoco.mjtJoint.mjJNT_SLIDE): 1, int(mujoco.mjtJoint.mjJNT_BALL): 3}
    assert kinds.count(int(mujoco.mjtJoint.mjJNT_FREE)) == 1
    connects = [lay for lay in limb_layouts(mech.spec) if lay.closure == "connect"]
    assert sum(dofs.get(k, 0) for k in kinds) + 3 * len(connects) == sum(lb.n for lb in mech.spec.limbs)
    assert m.nu == mech.f
    # masses: every declared body by name, and the platform's shared with its tips in total
    masses = dict(zip(mech.body_names, mech.inertial_parameters().reshape(-1, 10)[:, 0], strict=True))
    for body, mass in masses.items():
        if body != "platform":
            assert m.body(body.replace(" ", "_")).mass[0] == mass
    tips = [m.body(i).name for i in range(m.nbody) if m.body(i).name.endswith("_tip")]
    assert math.isclose(m.body("platform").mass[0] + sum(m.body(t).mass[0] for t in tips), masses["platform"],
                        rel_tol=1e-15)
    assert math.isclose(float(m.body_mass.sum()), sum(masses.values()), rel_tol=1e-14)
    # closure residual: at the home pose (MuJoCo's qpos0) and at a pose inside the workspace,
    # where the joint values come from parakin's pose (both exact up to rounding: 1e-9 m is the bar)
    mujoco.mj_forward(m, d)
    assert _closure(m, d) < 1e-9
    qpos, _, _ = mujoco_state(mech, model, _interior_pose(mech)[None])
    d.qpos[:] = qpos[0]
    mujoco.mj_forward(m, d)
    assert _closure(m, d) < 1e-9
    assert np.allclose(d.qpos[:3], mech.pose(_interior_pose(mech)[None])[0][0], atol=0, rtol=0)


def test_the_reference_pose_is_mujocos_qpos0():
    mech = parakin.get("prs3")
    g_ref = np.array([0.3, 0.2, 0.62])
    model = mjcf_model(mech, g_ref=g_ref)
    m, _ = load(model)
    qpos, _, _ = mujoco_state(mech, model, g_ref[None])
    # the free joint's position and orientation and zero for every limb joint (rounding of the
    # frames' compositions: a few ulp of the 0.6 m positions)
    assert np.allclose(m.qpos0, qpos[0], rtol=0, atol=1e-14)
    assert np.allclose(qpos[0, 7:], 0.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize("name", BUILTINS)
def test_mujoco_inverse_dynamics_gives_parakins_actuator_forces(name):
    """MuJoCo's inverse dynamics of the tree with the closure forces solved (rigid loops) against
    ``inverse_dynamics``; for the prs3 the paper's Sprint Z3 motion."""
    mech = parakin.get(name)
    tr = _path(name)
    force, residual = inverse_forces(mech, mjcf_model(mech), tr.g, tr.g_dot, tr.g_ddot)
    ref = mech.inverse_dynamics(tr.g, tr.g_dot, tr.g_ddot, limits=False).force
    # the states satisfy MuJoCo's loop closures and their velocity constraints to rounding
    assert residual < 1e-12
    # Two exact rigid-body models in double precision: observed <= 5e-14 relative to the peak force
    # (the Delta's, whose forces are 2.5 N m and whose thin rods' zero axial inertia is written as
    # INERTIA_FLOOR = 1e-12 kg m^2); 1e-10 leaves room for the least-squares solve's conditioning
    # (cond([B, J_eq^T]) ~ 1e3 times the rounding of qfrc_inverse)
    assert np.abs(force - ref).max() <= 1e-10 * np.abs(ref).max()


def test_mujoco_simulation_driven_by_parakins_feedforward_follows_the_sprint_z3_path():
    """3(b): MuJoCo's own forward simulation (soft, stiff closures; implicit integrator at 0.1 ms)
    driven by ``inverse_dynamics`` along the first 0.5 s of the Sprint Z3 motion (the ramp up to
    cruise): feedforward alone, and with a PD on the actuator errors to close the loop."""
    mech = parakin.get("prs3")
    model = mjcf_model(mech, g_ref=SPRINT_Z3_MOTION.sample(t=np.array([0.0])).g[0])
    t = np.arange(0.0, 0.5, SOLVER["timestep"])
    tr = SPRINT_Z3_MOTION.sample(t=t)
    ff = track(mech, model, t, tr.g, tr.g_dot, tr.g_ddot, every=50)
    # measured 1.05e-6 m actuator drift after 0.5 s (it grows: open loop, the 4.48 s cycle drifts
    # away, docs/mujoco.md); 1e-5 m shows a wrong force: the same forces on a 1 % heavier
    # platform drift 6.8 mm in these 0.5 s (measured)
    assert ff.actuator_error < 1e-5
    assert ff.position_error.max() < 1e-5
    # PD (kp 2e5 N/m, kd 2e3 N s/m on 15-50 kg of moving mass): measured 8.8e-7 m; a bound that
    # holds over the whole cycle (9.2e-7 m measured for 4.48 s)
    pd = track(mech, model, t, tr.g, tr.g_dot, tr.g_ddot, kp=2e5, kd=2e3, every=50)
    assert pd.actuator_error < 2e-6
    # the closures stay within what the stiff solver settings reach (measured 4.8e-9 m)
    assert pd.closure.max() < 1e-7


def test_parakins_computed_torque_controller_closes_the_loop_on_mujocos_plant():
    """3(b): parakin's own controller (computed torque on parakin's model, 20 Hz bandwidth,
    critically damped, the reference sampled at MuJoCo's 0.1 ms steps) driving MuJoCo's simulation
    of the exported model along the first 0.5 s of the Sprint Z3 motion."""
    from parakin.control.computed_torque import ComputedTorque

    mech = parakin.get("prs3")
    model = mjcf_model(mech, g_ref=SPRINT_Z3_MOTION.sample(t=np.array([0.0])).g[0])
    t = np.arange(0.0, 0.5, SOLVER["timestep"])
    tr = SPRINT_Z3_MOTION.sample(t=t)
    q_r = mech.inverse_kinematics(tr.g, limits=False)
    qd_r = mech.inverse_velocity(tr.g, tr.g_dot, limits=False)
    qdd_r = mech.inverse_acceleration(tr.g, tr.g_dot, tr.g_ddot, limits=False)

    def reference(tk):
        k = min(int(round(tk / SOLVER["timestep"])), len(t) - 1)
        return q_r[k], qd_r[k], qdd_r[k]

    controller = ComputedTorque(mech, reference, bandwidth=20.0, damping=1.0, g0=tr.g[0])
    run = track(mech, model, t, tr.g, tr.g_dot, tr.g_ddot, controller=controller, every=50)
    # the two models agree to 1e-14 (mj_inverse above), so what is left is MuJoCo's soft closures
    # and its implicit integrator against parakin's rigid model: measured 1.28e-6 m, the bound of
    # the PD run above (2e-6 m); a 1 % inertia error would show as millimetres (see above)
    assert run.actuator_error < 2e-6
    assert run.closure.max() < 1e-7
    # a controller that does not act (zero force) lets the platform fall: the test can fail
    idle = track(mech, model, t[:2000], tr.g[:2000], tr.g_dot[:2000], tr.g_ddot[:2000],
                 controller=lambda tk, q, qd: np.zeros(3), every=50)
    assert idle.actuator_error > 1e-3


def test_an_unexportable_description_is_a_clear_error():
    spec = parakin.get("prs3").spec
    with pytest.raises(ValueError, match="declare \\[platform\\]"):
        limb_layouts(dataclasses.replace(spec, platform=None))
    limb = spec.limbs[0]
    helical = dataclasses.replace(limb, joints=(dataclasses.replace(limb.joints[0], type="H"),) + limb.joints[1:])
    with pytest.raises(ValueError, match="H joint has no MuJoCo joint type"):
        limb_layouts(dataclasses.replace(spec, limbs=(helical,) + spec.limbs[1:]))
    no_rod = dataclasses.replace(limb, bodies=limb.bodies[:1])  # P then R and S with no link between
    with pytest.raises(ValueError, match="needs a declared body after every joint"):
        limb_layouts(dataclasses.replace(spec, limbs=(no_rod,) + spec.limbs[1:]))


def test_quaternion_matches_mujocos_conversion():
    rng = np.random.default_rng(3)
    R = np.linalg.qr(rng.normal(size=(40, 3, 3)))[0]
    R *= np.sign(np.linalg.det(R))[:, None, None]  # rotations
    R[0] = np.diag([1.0, -1.0, -1.0])  # half turns: the branches where w = 0
    R[1] = np.diag([-1.0, 1.0, -1.0])
    R[2] = np.diag([-1.0, -1.0, 1.0])
    for Rk, q in zip(R, quaternion(R), strict=True):
        ref = np.empty(4)
        mujoco.mju_mat2Quat(ref, Rk.reshape(-1))
        ref *= 1 if ref[0] > 0 or (ref[0] == 0 and np.dot(ref, q) >= 0) else -1
        assert np.allclose(q, ref, rtol=0, atol=1e-15)


def test_export_mjcf_command_writes_a_model_mujoco_loads(tmp_path, capsys):
    out = tmp_path / "tricept.xml"
    assert main(["export-mjcf", "--mechanism", "tricept", "--out", str(out), "--param", "a=0.11"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nu == 3 and "parameters: a = 0.11" in out.read_text()
    assert "wrote" in capsys.readouterr().out
    # --pose in mm: MuJoCo's qpos0 is that pose
    assert main(["export-mjcf", "--mechanism", "tricept", "--out", str(out), "--pose", "0.1rad,-0.2rad,650",
                 "--length-unit", "mm"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    mech = parakin.get("tricept")
    assert np.allclose(m.qpos0[:3], mech.pose(np.array([[0.1, -0.2, 0.65]]))[0][0], rtol=0, atol=1e-15)
    capsys.readouterr()
    assert main(["export-mjcf", "--mechanism", "tricept", "--out", ""]) == 2
    assert capsys.readouterr().err.strip() == "parakin export-mjcf: error: --out is empty; give the .xml file to write"


def test_the_mujoco_page_s_code_runs():
    """docs/mujoco.md's Python runs (top to bottom, as the page reads)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "mujoco.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.M | re.S)
    assert blocks
    namespace: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/mujoco.md, Python block {k}", "exec"), namespace)
    assert namespace["run"].actuator_error < 2e-6  # the PD's bound of the test above


def test_export_mjcf_never_writes_through_a_link(tmp_path, capsys):
    target = tmp_path / "elsewhere.xml"
    target.write_text("keep")
    link = tmp_path / "model.xml"
    link.symlink_to(target)
    assert main(["export-mjcf", "--out", str(link)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("parakin export-mjcf: error: ") and len(err.splitlines()) == 1 and "link" in err
    assert target.read_text() == "keep"


def _mujoco_limited_joints(m, d, qpos):
    """The joints whose range MuJoCo's own constraint machinery finds crossed at qpos (its active
    joint-limit rows, made by mj_fwdPosition): MuJoCo's reading of the written range, units included."""
    d.qpos[:] = qpos
    mujoco.mj_fwdPosition(m, d)
    rows = [i for i in range(d.nefc) if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT]
    return {m.joint(int(d.efc_id[i])).name for i in rows}


@pytest.mark.parametrize("name", BUILTINS)
def test_the_joint_limits_are_mujoco_ranges_of_the_right_joints(name):
    """Every stroke and relative-angle limit of the description is the limited range of one MuJoCo
    joint, read back from the loaded model: a stroke's range is the stroke minus the actuator's
    displacement at qpos0 (inverse_kinematics; the slide along the actuator).  Then MuJoCo's own
    limit constraints against parakin's margins at poses over the workspace, some beyond a limit:
    MuJoCo finds exactly the joints whose parakin limit is crossed (cones, which no MuJoCo range
    is, left out), so the ranges are the limits in MuJoCo's units and from qpos0."""
    mech = parakin.get(name)
    model = mjcf_model(mech)
    m, d = load(model)
    names, table = mech.limit_table
    q_ref = mech.inverse_kinematics(np.array([model.g_ref]))[0]
    written = {}
    for (lim, joint, rng), (limb, label, kind) in zip(model.limits, names, strict=True):
        assert (joint is None) == (kind == "cone"), lim
        if joint is None:
            continue
        j = m.joint(joint)
        assert j.limited[0] == 1 and np.array_equal(j.range, rng)
        written[joint] = lim
        if kind == "stroke":
            k = [lb.name for lb in mech.spec.limbs].index(limb)
            np.testing.assert_allclose(j.range, np.array(table[names.index((limb, label, kind))]) - q_ref[k],
                                       rtol=0, atol=1e-14)
    assert sum(int(m.jnt_limited[i]) for i in range(m.njnt)) == len(written)
    rng = np.random.default_rng(7)  # (poses over the workspace's box and 0.6 of it beyond on each side)
    lo, hi = (np.array([w[i] for w in mech.spec.workspace]) for i in (1, 2))
    g = rng.uniform(lo - 0.6 * (hi - lo), hi + 0.6 * (hi - lo), (300, len(lo)))
    g = g[mech.inverse_kinematics(g, limits=False, errors="mask").valid]
    margin = mech.joint_limits(g, errors="mask").margin
    qpos, _, _ = mujoco_state(mech, model, g)
    crossed_some, column = 0, {jn: list(mech.limits).index(lim) for jn, lim in written.items()}
    for k in range(len(g)):
        # a margin within 1e-12 of zero is MuJoCo's to decide either way (rounding of the range)
        assert not np.any(np.abs(margin[k]) < 1e-12)
        beyond = {jn for jn, i in column.items() if margin[k][i] < 0}
        assert _mujoco_limited_joints(m, d, qpos[k]) == beyond, (k, g[k])
        crossed_some += bool(beyond)
    assert 40 <= crossed_some < len(g) - 40  # both cases, often (45 to 229 poses of 195 to 300 reachable)


def test_export_mjcf_refuses_a_pose_beyond_a_joint_limit_naming_the_joint(tmp_path, capsys):
    out = tmp_path / "z3.xml"
    # z = 1.0 m at psi = theta = 0 needs a stroke of 0.4636 m, past the 0.45 m of every limb
    assert main(["export-mjcf", "--mechanism", "prs3", "--out", str(out), "--pose", "0,0,1.0"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "beyond a joint limit (limb 1: stroke" in err and "max 0.45 m" in err
    assert not out.exists()
    assert main(["export-mjcf", "--mechanism", "prs3", "--out", str(out), "--pose", "0,0,0.9"]) == 0
    assert 'limited="true"' in out.read_text()
    with pytest.raises(ValueError, match=r"beyond a joint limit \(limb 1: S angle"):
        mjcf_model(parakin.get("prs3"), g_ref=[0.3, 1.2, 0.645])


@pytest.mark.parametrize("g, g_dot, match", [
    (0.5, None, r"g must have shape \(n, 3\) with n >= 1 or \(3,\) \(psi, theta, z\), got shape \(\)"),
    (np.zeros((2, 4)), None, r"got shape \(2, 4\)"), (np.zeros((0, 3)), None, r"got shape \(0, 3\)"),
    (np.zeros((2, 2, 3)), None, r"got shape \(2, 2, 3\)"), ([[0.1, 0.2, 0.62], [0.1, 0.2]], None, "must be an array"),
    ([[np.nan, 0.2, 0.62]], None, "g contains 1 NaN"), ([[0.1, 0.2, 0.62]] * 2, np.zeros((3, 3)), r"g_dot .*like g"),
    ([[0.1, 0.2, 0.62]] * 2, np.full((2, 3), np.inf), "g_dot contains 6 NaN"),
])
def test_mujoco_state_refuses_odd_shapes_in_one_line(g, g_dot, match):
    mech = parakin.get("prs3")
    with pytest.raises(ValueError, match="^mujoco_state: .*" + match) as e:
        mujoco_state(mech, mjcf_model(mech), g, g_dot)
    assert "\n" not in str(e.value)


def test_mujoco_state_of_one_pose_is_its_row_and_one_rate_broadcasts():
    mech = parakin.get("prs3")
    model = mjcf_model(mech)
    g = np.array([[0.1, 0.2, 0.62], [0.3, 0.25, 0.6]])
    rate = np.array([1.0, 0.1, -0.05])
    rows = mujoco_state(mech, model, g, np.tile(rate, (2, 1)))
    one = mujoco_state(mech, model, g[1], rate)
    both = mujoco_state(mech, model, g, rate)
    for a, b, c in zip(rows, one, both, strict=True):  # (a batch of one rounds apart: 1e-14 of the 0.6 m)
        assert b.shape[0] == 1 and np.allclose(a[1:], b, rtol=0, atol=1e-14) and np.array_equal(a, c)
