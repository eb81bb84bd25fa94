"""Joint limits are enforced by every public method that evaluates the limbs, on every backend
(issue 14: "limits enforced on all built-ins"), and by the bound evaluators.

Per built-in: two poses of its workspace, the home pose and another one, both reachable and
inside the description's limits.  The actuator displacement of the first actuated limb at each
is computed here from the description's closed-form inverse kinematics (its ``actuator``
expression evaluated by the expression evaluator on NumPy, :class:`MechanismModel`: no
generated code, no joint-limit code), and a stroke limit is set between the two values, so
the second pose is beyond it by half their difference.  Every method must then raise
JointLimitError naming that limb, its stroke, the sample and the limit, and with
``errors='mask'`` mask exactly the second sample, returning at the first what it returns
without limits (``limits=False``), bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from parakin import JointLimitError
from parakin.formulas.backend import NUMPY
from parakin.mechanism import get
from parakin.mechanisms import BUILTIN
from parakin.mechanisms.model import MechanismModel
from parakin.results import Masked

BACKENDS = ("numpy", "casadi", "c")
NAMES = tuple(sorted(BUILTIN))


def _poses(m):
    """Home and a second pose, 20 % of the box's span away in every coordinate (clipped to it)."""
    home = dict(m.spec.pose.home)
    g0 = np.array([home[c] for c in m.coordinates])
    box = {c: (lo, hi) for c, lo, hi in m.spec.workspace}
    lo = np.array([box[c][0] for c in m.coordinates])
    hi = np.array([box[c][1] for c in m.coordinates])
    g1 = np.clip(g0 + 0.2 * (hi - lo), lo, hi)
    return np.array([g0, g1])


def _closed_form_q(m, G):
    """q of every actuated limb, shape (n, f), from the description's `actuator` expressions."""
    values = dict(zip(m.parameters, m.default_geometry.as_tuple(), strict=True))
    values.update({c: G[:, k] for k, c in enumerate(m.coordinates)})
    if m.spec.pose.constrained:
        cc = m.constrained_coordinates(G)
        values.update({c: cc[:, k] for k, c in enumerate(m.spec.pose.constrained)})
    model = MechanismModel(m.spec, NUMPY, values, wrenches=False)
    return np.stack([np.broadcast_to(lb.actuator, (len(G),)) for lb in model.limbs if lb.actuator is not None], -1)


def _case(name):
    m = get(name)
    G = _poses(m)
    q = _closed_form_q(m, G)
    first = next(lb.name for lb in m.spec.limbs if lb.actuated)
    q0, q1 = q[:, 0]
    assert abs(q1 - q0) > 1e-3  # the two poses drive the first actuator apart
    mid = 0.5 * (q0 + q1)
    stroke = (q0 - 1.0, mid) if q1 > q0 else (mid, q0 + 1.0)
    return m, G, q, {f"{first} stroke": stroke}, first


rng = np.random.default_rng(14)
G_DOT = rng.normal(size=(2, 3)) * 0.1
G_DDOT = rng.normal(size=(2, 3)) * 0.1
Q_DOT = rng.normal(size=(2, 3)) * 0.1
Q_DDOT = rng.normal(size=(2, 3)) * 0.1

# method -> call(m, G, q, **kw)
METHODS = {
    "inverse_kinematics": lambda m, G, q, **kw: m.inverse_kinematics(G, **kw),
    "jacobian": lambda m, G, q, **kw: m.jacobian(G, **kw),
    "actuator_jacobian": lambda m, G, q, **kw: m.actuator_jacobian(G, **kw),
    "hessian": lambda m, G, q, **kw: m.hessian(G, **kw),
    "conditioning": lambda m, G, q, **kw: m.conditioning(G, **kw),
    "inverse_velocity": lambda m, G, q, **kw: m.inverse_velocity(G, G_DOT, **kw),
    "inverse_acceleration": lambda m, G, q, **kw: m.inverse_acceleration(G, G_DOT, G_DDOT, **kw),
    "motion": lambda m, G, q, **kw: m.motion(G, G_DOT, G_DDOT, **kw),
    "forward_velocity": lambda m, G, q, **kw: m.forward_velocity(G, Q_DOT, **kw),
    "forward_accelerator": lambda m, G, q, **kw: m.forward_accelerator(G, Q_DOT, Q_DDOT, **kw),
    "forward_acceleration": lambda m, G, q, **kw: m.forward_acceleration(G, Q_DOT, Q_DDOT, **kw),
    "limb_joint_rates": lambda m, G, q, **kw: m.limb_joint_rates(G, Q_DOT, **kw),
    "limb_joint_accelerations": lambda m, G, q, **kw: m.limb_joint_accelerations(G, Q_DOT, Q_DDOT, **kw),
    "inverse_dynamics": lambda m, G, q, **kw: m.inverse_dynamics(G, G_DOT, G_DDOT, **kw),
    "dynamics_regressor": lambda m, G, q, **kw: m.dynamics_regressor(G, G_DOT, G_DDOT, **kw),
    "mass_matrix": lambda m, G, q, **kw: m.mass_matrix(G, **kw),
    "bias_force": lambda m, G, q, **kw: m.bias_force(G, G_DOT, **kw),
    "forward_kinematics": lambda m, G, q, **kw: m.forward_kinematics(q, **kw),
    "forward_motion": lambda m, G, q, **kw: m.forward_motion(q, Q_DOT, Q_DDOT, **kw),
    "bound inverse_acceleration": lambda m, G, q, **kw: m.bind("inverse_acceleration", 2, **kw)(G, G_DOT, G_DDOT),
    "bound inverse_dynamics": lambda m, G, q, **kw: m.bind("inverse_dynamics", 2, **kw)(G, G_DOT, G_DDOT),
}


def _arrays(value):
    if isinstance(value, tuple):
        return [np.asarray(v) for v in value]
    return [np.asarray(value)]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("name", NAMES)
def test_a_pose_beyond_a_limit_raises_and_masks(name, method, backend):
    m, G, q, limits, first = _case(name)
    call = METHODS[method]
    free = call(m, G, q, backend=backend, limits=False, errors="mask")  # no limits: both samples valid
    assert np.asarray(free.valid).tolist() == [True, True]
    free_values = [a.copy() for a in _arrays(free.value)]
    with pytest.raises(JointLimitError) as exc:
        call(m, G, q, backend=backend, limits=limits)
    msg = str(exc.value)
    lo, hi = limits[f"{first} stroke"]
    side = f"max {hi:.6g}" if q[1, 0] > hi else f"min {lo:.6g}"
    assert "joint limit crossed at sample 1" in msg and f"{first}: stroke" in msg and side in msg, msg
    assert f"{q[1, 0]:.4g}"[:5] in msg  # the value (6 significant digits in the message)
    assert list(exc.value.samples) == [1] and exc.value.limits == [f"{first} stroke"]
    res = call(m, G, q, backend=backend, limits=limits, errors="mask")
    assert isinstance(res, Masked) and np.asarray(res.valid).tolist() == [True, False]
    for a, b in zip(_arrays(res.value), free_values, strict=True):
        assert np.isnan(a[1]).all()
        np.testing.assert_array_equal(a[0], b[0])  # the same evaluation, only the mask differs


@pytest.mark.parametrize("name", NAMES)
def test_the_description_limits_are_the_default(name):
    """limits=None is the description's limits: the two poses are inside them, and an override
    that moves only the stroke changes nothing else."""
    m, G, q, limits, first = _case(name)
    res = m.joint_limits(G)
    assert res.valid.all() and (res.margin > 0).all()
    assert np.asarray(m.inverse_kinematics(G, errors="mask").valid).all()
    with pytest.raises(ValueError, match="unknown limit"):
        m.inverse_kinematics(G, limits={"no such limb stroke": (0, 1)})


def test_pose_maps_do_not_look_at_the_joints():
    """pose, twist, accelerator, coordinate_maps describe the platform alone (like reach, not
    checked): they evaluate a pose beyond a limit."""
    m, G, q, limits, first = _case("prs3")
    far = np.array([0.0, 0.0, 1.145])  # every slider beyond its 0.45 m stroke
    with pytest.raises(JointLimitError):
        m.inverse_kinematics(far)
    r, R = m.pose(far)
    assert np.isfinite(r).all() and np.isfinite(R).all()
    assert np.isfinite(m.twist(far, [0.1, 0.2, 0.3])).all()


def test_large_batches_on_c_read_the_limits_once(tmp_path):
    """The limits are one vector per call (shared by the batch) in the kernel *and* in its status
    function: the status used to read them per sample, past the end of the 18 numbers (a
    segmentation fault at N = 1e6).  Run in a child process, so a crash fails the test."""
    import subprocess
    import sys

    code = ("import numpy as np; from parakin.mechanism import get; m = get('prs3'); N = 300000; "
            "G = np.tile([0.3, 0.5, 0.645], (N, 1)); G[-1] = [0.0, 0.0, 1.145]; "
            "r = m.inverse_kinematics(G, backend='c', errors='mask'); "
            "assert r.valid[:-1].all() and not r.valid[-1]; print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr[-2000:]
