"""An exported model run in MuJoCo: its inverse dynamics and a simulation driven by parakin's forces.

Needs the ``mujoco`` package (``pip install parakin[mujoco]``; imported inside the functions).

* :func:`inverse_forces`: MuJoCo's inverse dynamics of the tree (``mj_inverse`` with the
  constraints switched off: ``M qacc + bias``) at states from parakin's kinematics
  (:func:`parakin.export.mjcf_state.mujoco_state`), then the actuator forces u and the
  closure forces lambda solved from ``B u + J_eq^T lambda = qfrc_inverse`` (least squares;
  J_eq the equality constraints' Jacobian).  Rigid closures, so this is the exact
  closed-loop inverse dynamics, independent of the soft-constraint model.
* :func:`track`: a forward MuJoCo simulation (its own integrator and soft, stiff
  constraints) driven by parakin's feedforward ``inverse_dynamics`` forces along a
  trajectory, plus an optional PD on the actuator errors; reports how far it drifts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from parakin.export.mjcf import MjcfModel
from parakin.export.mjcf_state import mujoco_state

__all__ = ["load", "inverse_forces", "Tracking", "track"]


def load(model: MjcfModel):
    """The MuJoCo model and data of an exported model (dense constraint Jacobians).

    Returns
    -------
    (mujoco.MjModel, mujoco.MjData)
    """
    import mujoco

    m = mujoco.MjModel.from_xml_string(model.xml)
    m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    return m, mujoco.MjData(m)


def _actuated_dofs(m, model: MjcfModel) -> list[int]:
    return [int(m.joint(name).dofadr[0]) for name in model.actuators]


def inverse_forces(mech, model: MjcfModel, g, g_dot, g_ddot) -> tuple[np.ndarray, float]:
    """Actuator forces from MuJoCo's inverse dynamics with the closure forces solved.

    Parameters
    ----------
    mech : Mechanism
    model : MjcfModel
    g, g_dot, g_ddot : array_like, shape (n, n_g)
        States [m, rad; /s; /s^2].

    Returns
    -------
    force : ndarray, shape (n, f)
        [N or N m], positive along each actuated joint (as ``inverse_dynamics``).
    residual : float
        The largest closure residual [m, rad] and constraint velocity ``|J_eq qvel|``
        [m/s, rad/s] over the states: how exactly the states satisfy the model's loops.
    """
    import mujoco

    m, d = load(model)
    qpos, qvel, qacc = mujoco_state(mech, model, g, g_dot, g_ddot)
    act = _actuated_dofs(m, model)
    B = np.zeros((m.nv, len(act)))
    B[act, range(len(act))] = 1.0
    off = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    out, worst = np.empty((qpos.shape[0], len(act))), 0.0
    for k in range(qpos.shape[0]):
        m.opt.disableflags &= ~off
        d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
        mujoco.mj_forward(m, d)  # the equality rows of efc_J at this state
        J = d.efc_J.reshape(d.nefc, m.nv)[:d.ne]
        worst = max(worst, float(np.abs(d.efc_pos[:d.ne]).max(initial=0.0)), float(np.abs(J @ qvel[k]).max(initial=0.0)))
        m.opt.disableflags |= off  # the tree alone: M qacc + bias
        d.qacc[:] = qacc[k]
        mujoco.mj_inverse(m, d)
        sol = np.linalg.lstsq(np.hstack([B, J.T]), d.qfrc_inverse, rcond=None)[0]
        out[k] = sol[:len(act)]
    m.opt.disableflags &= ~off
    return out, worst


@dataclass(frozen=True)
class Tracking:
    """A MuJoCo simulation along a trajectory: per sample time ``t`` (n,), the actuator
    positions ``q`` and the reference ``q_ref`` (n, f) [m or rad], the platform origin's
    position error ``position_error`` (n,) [m] against parakin's pose, and the largest
    closure residual ``closure`` (n,) [m or rad] of the model's equality constraints."""

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    position_error: np.ndarray
    closure: np.ndarray

    @property
    def actuator_error(self) -> float:
        """Largest ``|q - q_ref|`` over the run [m or rad]."""
        return float(np.abs(self.q - self.q_ref).max())


def track(mech, model: MjcfModel, t, g, g_dot, g_ddot, *, kp: float = 0.0, kd: float = 0.0,
          controller=None, every: int = 10) -> Tracking:
    """Simulate the exported model in MuJoCo along a trajectory, driven by parakin's forces.

    Each MuJoCo step (``model``'s timestep) applies ``ctrl = F_ff + kp (q_ref - q) +
    kd (q_dot_ref - q_dot)``, with ``F_ff = inverse_dynamics`` of the reference, held over the
    step; the reference is the trajectory sampled at the step times.  With ``controller``
    (for example parakin's :class:`~parakin.control.computed_torque.ComputedTorque`), ``ctrl =
    controller(t, q, q_dot)`` of MuJoCo's actuator state instead: parakin's controller closing
    the loop on MuJoCo's plant.

    Parameters
    ----------
    mech : Mechanism
    model : MjcfModel
    t : array_like, shape (n,)
        Step times [s] (the first is the start; spaced by the model's timestep).
    g, g_dot, g_ddot : array_like, shape (n, n_g)
        The reference at the step times.
    kp, kd : float
        PD gains on the actuator errors [N/m or N m/rad; N s/m or N m s/rad] (0: feedforward only).
    every : int
        Record every ``every``-th step.
    controller : callable, optional
        ``controller(t, q, q_dot) -> force`` (f,) [N or N m] at each step; then ``kp``, ``kd`` and
        the feedforward are not used.

    Returns
    -------
    Tracking
    """
    import mujoco

    m, d = load(model)
    t = np.asarray(t, dtype=float)
    qpos, qvel, _ = mujoco_state(mech, model, g[:1], g_dot[:1], g_ddot[:1])
    ff = mech.inverse_dynamics(g, g_dot, g_ddot, geometry=model.geometry, limits=False).force
    q_ref = mech.inverse_kinematics(g, geometry=model.geometry, limits=False)
    qd_ref = mech.inverse_velocity(g, g_dot, geometry=model.geometry, limits=False)
    r_ref = mech.pose(g, geometry=model.geometry)[0]  # (r, R)
    q0 = mech.inverse_kinematics(np.asarray([model.g_ref]), geometry=model.geometry, limits=False)[0]
    act = _actuated_dofs(m, model)
    qadr = [int(m.joint(name).qposadr[0]) for name in model.actuators]
    d.qpos[:], d.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(m, d)
    rec = range(0, len(t), every)
    out_q, out_e, out_c = [], [], []
    for k in range(len(t)):
        q, qd = q0 + d.qpos[qadr], d.qvel[act]
        if k % every == 0:
            mujoco.mj_forward(m, d)  # the closure residual of this state (mj_step's is of the one before)
            out_q.append(q.copy())
            out_e.append(float(np.linalg.norm(d.qpos[:3] - r_ref[k])))  # the free joint's position: O'
            out_c.append(float(np.abs(d.efc_pos[:d.ne]).max(initial=0.0)))
        if controller is None:
            d.ctrl[:] = ff[k] + kp * (q_ref[k] - q) + kd * (qd_ref[k] - qd)
        else:
            d.ctrl[:] = controller(float(t[k]), q, qd)
        mujoco.mj_step(m, d)
    idx = np.fromiter(rec, dtype=int)
    return Tracking(t[idx], np.array(out_q), q_ref[idx], np.array(out_e), np.array(out_c))
