"""MuJoCo's state (qpos, qvel, qacc) of an exported model at poses, from parakin's kinematics.

* qpos: each link's frame at the pose (:func:`parakin.export.mjcf_layout.frames`)
  relative to its parent, against the same at the reference pose, solved in closed
  form for the joints of its body: a slide's displacement, a hinge's angle, a
  universal joint's two angles (the first from where it turns the second axis), a
  ball's quaternion; the platform's free joint is (r, quaternion of R).
* qvel, qacc: the limb joint rates and accelerations of Eqs. 8 and 20
  (:meth:`Mechanism.limb_joint_rates`, :meth:`Mechanism.limb_joint_accelerations`)
  for slides and hinges; a ball's angular velocity in its body frame,
  ``R_c^T sum_k theta_dot_k s_k``, and its derivative
  ``R_c^T (sum_k theta_ddot_k s_k + sum_{i<j} theta_dot_i theta_dot_j s_i x s_j)``
  (the angular part of the joint's Lie-bracket terms, as Eq. 20 defines its
  accelerations); the free joint's linear velocity and acceleration of O' on base
  axes and its angular velocity and acceleration on the platform's axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from parakin import inputs
from parakin.export.mjcf_layout import MjcfModel, quaternion
from parakin.kinematics.link_frames import frames

__all__ = ["mujoco_state", "qpos_from_frames", "joint_ranges"]


def _hinge_angle(ER: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The angle of rotations ER (n, 3, 3) about the unit axis a (3,)."""
    vee = np.stack([ER[:, 2, 1] - ER[:, 1, 2], ER[:, 0, 2] - ER[:, 2, 0], ER[:, 1, 0] - ER[:, 0, 1]], -1)
    return np.arctan2(0.5 * vee @ a, 0.5 * (np.trace(ER, axis1=1, axis2=2) - 1))


def _rot(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) about the unit axis a (3,) by angles q (n,) (Rodrigues)."""
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    s, c = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _group_values(joints, ER, Ep) -> list[np.ndarray]:
    """The values of one body's joints (its MjcfJoint list) from its relative motion (ER, Ep)."""
    kinds = [j.kind for j in joints]
    a = [np.asarray(j.axis) for j in joints]
    if kinds == ["slide"]:
        return [Ep @ a[0]]
    if kinds == ["hinge"]:
        return [_hinge_angle(ER, a[0])]
    if kinds == ["ball"]:
        return [quaternion(ER)]
    if kinds == ["hinge", "slide"]:  # C: the hinge, then the slide along the same axis
        return [_hinge_angle(ER, a[0]), Ep @ a[1]]
    # U: ER = Rot(a1, q1) Rot(a2, q2): Rot(a1, q1) turns a2 to ER a2
    u = a[1] - a[0] * (a[0] @ a[1])
    v = ER @ a[1]
    v = v - np.outer(v @ a[0], a[0])
    q1 = np.arctan2(np.cross(u, v) @ a[0], v @ u)
    q2 = _hinge_angle(np.swapaxes(_rot(a[0], q1), 1, 2) @ ER, a[1])
    return [q1, q2]


def _poses(mech, x, name: str, like: tuple[int, int] | None) -> np.ndarray:
    """``x`` as (n, n_g) poses or rates: one pose (n_g,) is one row; ``like``: g's shape, which rates
    (n, n_g) or (n_g,) broadcast to."""
    arr = inputs.row_array(x, name, "mujoco_state", len(mech.coordinates), like=like,
                           hint=f" ({', '.join(mech.coordinates)})")
    return arr if like is None else np.broadcast_to(arr, like)


def _link_frames(model, fr, lay):
    """Per group of a limb: its frame (R (n, 3, 3), p (n, 3))."""
    out = []
    for grp in lay.groups:
        out.append(fr["platform"] if grp.body is None else fr["limbs"][lay.index]["bodies"][grp.body])
    return out


def qpos_from_frames(model: MjcfModel, fr: dict, fr0: dict) -> np.ndarray:
    """qpos (n, nq) from the link frames at the poses (``fr``) and at the reference (``fr0``)."""
    R, r = fr["platform"]
    cols = [r, quaternion(R)]
    by_group = {}
    for j in model.joints[1:]:
        by_group.setdefault((j.limb, j.group), []).append(j)
    for lay in model.layouts:
        now, ref = _link_frames(model, fr, lay), _link_frames(model, fr0, lay)
        n = r.shape[0]
        Rp, pp = np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        Rp0, pp0 = np.eye(3), np.zeros(3)
        for gi in range(len(lay.groups)):
            (Rc, pc), (Rc0, pc0) = now[gi], (ref[gi][0][0], ref[gi][1][0])
            R0, p0 = Rp0.T @ Rc0, Rp0.T @ (pc0 - pp0)  # the body's pose in its parent at qpos0
            Rr = np.swapaxes(Rp, 1, 2) @ Rc
            pr = np.einsum("nji,nj->ni", Rp, pc - pp)
            ER, Ep = R0.T @ Rr, (pr - p0) @ R0
            if (lay.index, gi) in by_group:
                cols += [np.asarray(v).reshape(n, -1) for v in _group_values(by_group[(lay.index, gi)], ER, Ep)]
            Rp, pp, Rp0, pp0 = Rc, pc, Rc0, pc0
    return np.concatenate([np.asarray(c).reshape(r.shape[0], -1) for c in cols], axis=1)


def _ball_rates(axes, rates, accs, Rc):
    """A ball's qvel and qacc (n, 3) on its body axes from its components' rates and accelerations."""
    s = np.stack(axes, axis=1)  # (n, 3 components, 3)
    w = np.einsum("nk,nki->ni", rates, s)
    dw = np.einsum("nk,nki->ni", accs, s)
    for i in range(3):
        for j in range(i + 1, 3):
            dw = dw + (rates[:, i] * rates[:, j])[:, None] * np.cross(s[:, i], s[:, j])
    return np.einsum("nji,nj->ni", Rc, w), np.einsum("nji,nj->ni", Rc, dw)


def mujoco_state(mech, model: MjcfModel, g: ArrayLike, g_dot: ArrayLike | None = None,
                 g_ddot: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's qpos, qvel and qacc of an exported model at poses (see the module's docstring).

    Parameters
    ----------
    mech : Mechanism
        The mechanism the model was exported from.
    model : MjcfModel
        From :func:`parakin.export.mjcf.mjcf_model` (its geometry is used).
    g, g_dot, g_ddot : array_like, shape (n, n_g)
        Poses, their rates and accelerations [m, rad; /s; /s^2] (rates default 0).

    Returns
    -------
    qpos : ndarray, shape (n, nq)
    qvel, qacc : ndarray, shape (n, nv)
        In the order of ``model.joints`` (MuJoCo's): free joint (3 + 4 / 6), then each limb's.

    Raises
    ------
    ValueError
        In one line naming the argument: not (n, n_g) or (n_g,) finite numbers with n >= 1, rates
        of another shape than g (or one pose's rates, broadcast), an unreachable pose.
    """
    g = _poses(mech, g, "g", None)
    n = g.shape[0]
    g_dot = np.zeros_like(g) if g_dot is None else _poses(mech, g_dot, "g_dot", g.shape)
    g_ddot = np.zeros_like(g) if g_ddot is None else _poses(mech, g_ddot, "g_ddot", g.shape)
    kw = {"geometry": model.geometry, "limits": False}
    fr = frames(mech, g, model.geometry)
    qpos = qpos_from_frames(model, fr, frames(mech, np.asarray([model.g_ref]), model.geometry))
    qa_dot = mech.inverse_velocity(g, g_dot, **kw)
    qa_ddot = mech.inverse_acceleration(g, g_dot, g_ddot, **kw)
    rates = mech.limb_joint_rates(g, qa_dot, **kw)
    accs = mech.limb_joint_accelerations(g, qa_dot, qa_ddot, **kw)
    twist = mech.twist(g, g_dot, geometry=model.geometry)
    A = mech.accelerator(g, g_dot, g_ddot, geometry=model.geometry)
    R = fr["platform"][0]
    v, w = twist[:, :3], twist[:, 3:]
    vel = [v, np.einsum("nji,nj->ni", R, w)]
    acc = [A[:, :3] + np.cross(w, v), np.einsum("nji,nj->ni", R, A[:, 3:])]  # ordinary acceleration of O'
    for j in model.joints[1:]:
        comps = list(j.components)
        if j.kind == "ball":
            lay = model.layouts[j.limb]
            grp = lay.groups[j.group]
            link = fr["platform"] if grp.body is None else fr["limbs"][j.limb]["bodies"][grp.body]
            axes = fr["limbs"][j.limb]["joints"][grp.joint][1]
            qv, qa = _ball_rates(axes, rates[:, j.limb, comps], accs[:, j.limb, comps], link[0])
            vel.append(qv)
            acc.append(qa)
        else:
            vel.append(rates[:, j.limb, comps])
            acc.append(accs[:, j.limb, comps])
    return qpos, np.concatenate(vel, axis=1).reshape(n, -1), np.concatenate(acc, axis=1).reshape(n, -1)


_MATCH_TOL = 1e-9  # [m or rad] a limit's value minus +-the joint's over the sample poses: constant to round-off
_SAMPLES, _STEP = 12, 0.1  # poses about the reference, each coordinate moved up to 0.1 (m or rad)


def _qpos_columns(model: MjcfModel) -> list[int]:
    """The first qpos column of each of ``model.joints`` (free 7, ball 4, slide and hinge 1)."""
    cols, at = [], 0
    for j in model.joints:
        cols.append(at)
        at += {"free": 7, "ball": 4}.get(j.kind, 1)
    return cols


def joint_ranges(mech, model: MjcfModel) -> tuple[tuple[str, str | None, tuple[float, float] | None], ...]:
    """Each declared joint limit as the range of the MuJoCo joint whose value it is, where one is.

    A stroke (the actuated joint's displacement) and a relative angle about a joint's axis are
    a slide's or a hinge's value up to sign and offset: ``limit value = s x + c`` with x the
    joint's displacement from the reference pose (MuJoCo's qpos), s = +-1 and c the limit's
    value at the reference.  The joint is found numerically: the one of the limit's limb whose
    ``s x`` differs from the limit's value by a constant (to 1e-9) over poses about the
    reference (angles modulo 2 pi), where both move.  Its range is then ``[(lo - c)/s, (hi - c)/s]``
    sorted, in m or rad.  A cone (the angle between a link's axis and a stated axis) is no
    MuJoCo range (a ball's range bounds its whole rotation from qpos0, twist included): None.

    Parameters
    ----------
    mech : Mechanism
    model : MjcfModel
        Its joints, layouts, reference pose and geometry (the XML is not read).

    Returns
    -------
    tuple of (limit name, MuJoCo joint name or None, (lo, hi) or None)
        In the order of ``mech.limits``.
    """
    (names, table), g0 = mech.limit_table, np.asarray([model.g_ref])
    if not names:
        return ()
    rng = np.random.default_rng(0)
    G = np.concatenate([g0, g0 + rng.uniform(-_STEP, _STEP, (_SAMPLES, g0.shape[1]))])
    G = G[mech.inverse_kinematics(G, geometry=model.geometry, limits=False, errors="mask").valid]
    values = mech.joint_limits(G, geometry=model.geometry, errors="mask").value
    qpos = qpos_from_frames(model, frames(mech, G, model.geometry), frames(mech, g0, model.geometry))
    cols, limbs = _qpos_columns(model), [lb.name for lb in mech.spec.limbs]
    out = []
    for i, (limb, joint, kind) in enumerate(names):
        found = None
        for j, col in zip(model.joints, cols, strict=True):
            if kind == "cone" or found or j.limb != limbs.index(limb) or j.kind not in ("slide", "hinge"):
                continue
            x, v = qpos[:, col], values[:, i]
            for s in (1.0, -1.0):
                d = v - s * x
                if kind == "relative":  # (angles: modulo 2 pi about the reference's)
                    d = d[0] + np.mod(d - d[0] + np.pi, 2 * np.pi) - np.pi
                if len(G) > 2 and np.ptp(x) > 1e3 * _MATCH_TOL and np.ptp(d) < _MATCH_TOL:
                    found = (j.name, tuple(sorted(((table[i][0] - d[0]) / s, (table[i][1] - d[0]) / s))))
                    break
        out.append((f"{limb} {joint}", *(found or (None, None))))
    return tuple(out)
