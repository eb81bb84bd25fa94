"""The tree of a MuJoCo model of a description, and every link's frame at a pose (no MuJoCo needed).

MuJoCo simulates trees; a parallel mechanism is cut open into one:

* the platform is a free body (a ``freejoint``, 6 DOF);
* each limb is a chain of bodies from the base: one MuJoCo body per declared
  ``[[limbs.bodies]]`` link, carrying the joint between the previous link and
  it (P as a ``slide``, R as a ``hinge``, U as two hinges in one body, the
  first axis fixed in the parent, the second in the child, C as a hinge and a
  slide on one axis, S as a ``ball``);
* the loop is closed where the limb meets the platform: a limb that ends in a
  spherical joint by a ``connect`` equality at its centre (the S joint *is* the
  connect); any other last joint is carried by a *tip* body (the joint's child,
  with the platform's frame) welded to the platform by a ``weld`` equality.
  A tip body takes an equal share of the platform's mass and inertia (MuJoCo
  refuses massless moving leaves): while the welds hold, the platform and its
  tips are one rigid body with the description's inertia.

Joint values are the displacements from the *reference pose* at which the
model is written (MuJoCo's ``qpos0``, default the description's home pose):
:func:`parakin.kinematics.link_frames.frames` gives each link's frame at a pose, from which
:mod:`parakin.export.mjcf_state` solves the joint values in closed form.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = ["Group", "LimbLayout", "limb_layouts", "mujoco_name", "MjcfJoint", "MjcfModel", "quaternion"]

# MuJoCo joint kinds of the description's joint types (H has no MuJoCo joint: refused)
_KINDS = {"P": ("slide",), "R": ("hinge",), "U": ("hinge", "hinge"), "C": ("hinge", "slide"), "S": ("ball",)}


def mujoco_name(text: str) -> str:
    """A description name as an MJCF name: letters, digits and ``_`` (``'rod 1'`` -> ``'rod_1'``)."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_") or "x"


@dataclass(frozen=True)
class Group:
    """One MuJoCo body of a limb: the joint it carries and the link it is.

    ``joint`` is the index of the description joint between the previous body and
    this one (None: rigidly fixed to the previous one), ``components`` the indices of
    its 1-DOF components in the limb (as in :meth:`Mechanism.limb_joint_rates`),
    ``body`` the declared body's index in the limb's bodies (None: a tip body, with
    the platform's frame, welded to the platform)."""

    name: str
    joint: int | None
    components: tuple[int, ...]
    body: int | None


@dataclass(frozen=True)
class LimbLayout:
    """A limb as a MuJoCo chain: its bodies from the base and how the loop closes.

    ``closure`` is ``'connect'`` (the last joint, a spherical one at the point of joint
    ``closure_joint``, is the connect equality) or ``'weld'`` (the last body welded to
    the platform)."""

    index: int
    groups: tuple[Group, ...]
    closure: str
    closure_joint: int | None


def _component_starts(joints) -> list[int]:
    starts, k = [], 0
    for j in joints:
        starts.append(k)
        k += j.dof
    return starts


def limb_layouts(spec) -> tuple[LimbLayout, ...]:
    """Every limb of a description cut into MuJoCo bodies (see the module's docstring).

    Raises
    ------
    ValueError
        No bodies declared, a helical joint, or two joints between consecutive links
        (each joint but a limb's last needs its moving link declared as a body).
    """
    if spec.platform is None:
        raise ValueError(f"{spec.name}: the MJCF export needs the bodies' inertia: declare [platform] and "
                         "[[limbs.bodies]] in the description")
    out = []
    for k, lb in enumerate(spec.limbs):
        for j in lb.joints:
            if j.type not in _KINDS:
                raise ValueError(f"{spec.name}: {lb.name}: a {j.type} joint has no MuJoCo joint type "
                                 f"(the MJCF export supports {', '.join(_KINDS)})")
        starts = _component_starts(lb.joints)
        ends = [s + j.dof for s, j in zip(starts, lb.joints, strict=True)]
        groups, done = [], 0
        for b_index, body in sorted(enumerate(lb.bodies), key=lambda ib: ib[1].count):
            groups.append(Group(mujoco_name(body.name), *_joint_between(spec, lb, starts, ends, done, body.count),
                                b_index))
            done = body.count
        n = ends[-1] if ends else 0
        last = len(lb.joints) - 1
        if done < n and lb.joints[last].type == "S" and starts[last] == done:
            out.append(LimbLayout(k, tuple(groups), "connect", last))
            continue
        if done < n:
            groups.append(Group(mujoco_name(f"{lb.name} tip"), *_joint_between(spec, lb, starts, ends, done, n), None))
        out.append(LimbLayout(k, tuple(groups), "weld", None))
    return tuple(out)


def _joint_between(spec, lb, starts, ends, done, count) -> tuple[int | None, tuple[int, ...]]:
    """The one joint whose components are done..count-1 (None when count == done)."""
    if count == done:
        return None, ()
    if done in starts and count in ends and starts.index(done) == ends.index(count):
        j = starts.index(done)
        return j, tuple(range(done, count))
    raise ValueError(f"{spec.name}: {lb.name}: the MJCF export needs a declared body after every joint but the "
                     f"limb's last (components {done + 1}..{count} are more than one joint or part of one)")


@dataclass(frozen=True)
class MjcfJoint:
    """One MuJoCo joint: ``kind`` 'free', 'slide', 'hinge' or 'ball'; ``limb`` its limb's
    index (-1: the platform's free joint); ``components`` its 1-DOF components in the limb
    (as in ``limb_joint_rates``); ``group`` its body in the limb's layout."""

    name: str
    kind: str
    limb: int
    components: tuple[int, ...]
    group: int
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MjcfModel:
    """An exported model: the MJCF ``xml`` text, its joints in MuJoCo's order (qpos and qvel
    follow it), the actuated joints' names (the order of ``ctrl``, the mechanism's actuators),
    the reference pose ``g_ref`` (qpos0), the parameter values it was written with, and
    ``limits``: per declared joint limit (name, the MuJoCo joint whose ``range`` it is or None,
    that range [m or rad from qpos0] or None), :func:`parakin.export.mjcf_state.joint_ranges`."""

    xml: str
    joints: tuple[MjcfJoint, ...]
    actuators: tuple[str, ...]
    g_ref: tuple[float, ...]
    geometry: dict
    layouts: tuple
    limits: tuple = ()


def quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (w, x, y, z), w >= 0, of rotation matrices R (..., 3, 3) (Shepperd's method).

    Returns
    -------
    ndarray, shape (..., 4)
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    d = np.diagonal(R, axis1=-2, axis2=-1)
    cand = np.stack([tr, d[..., 0], d[..., 1], d[..., 2]], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    # the largest of 4 w^2, 4 x^2, ... decides which formula divides by a number >= 1/2
    big = 0.5 * np.sqrt(np.maximum(1 + 2 * np.take_along_axis(cand, k[..., None], -1)[..., 0] - tr, 0))
    s = 0.25 / big
    a = R[..., 2, 1] - R[..., 1, 2]
    b = R[..., 0, 2] - R[..., 2, 0]
    c = R[..., 1, 0] - R[..., 0, 1]
    xy, xz, yz = R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1]
    rows = [np.stack([big, a * s, b * s, c * s], -1), np.stack([a * s, big, xy * s, xz * s], -1),
            np.stack([b * s, xy * s, big, yz * s], -1), np.stack([c * s, xz * s, yz * s, big], -1)]
    for i, row in enumerate(rows):
        q = np.where((k == i)[..., None], row, q)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)
