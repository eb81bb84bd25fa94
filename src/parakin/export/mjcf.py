"""``parakin export-mjcf``: a MuJoCo model (MJCF) of any described mechanism with bodies.

:func:`mjcf_model` writes the description as one MJCF document (the cut of the
closed chains into a tree is in :mod:`parakin.export.mjcf_layout`): the
platform a free body, each limb a chain of bodies with the description's
inertia (the current geometry and inertia overrides evaluated), the loops closed by
``connect`` (at a limb's last spherical joint) and ``weld`` equalities, a
``motor`` on every actuated joint (``ctrl`` is the actuator force [N] or torque
[N m], positive along the joint, as parakin's ``inverse_dynamics``), the
description's gravity and stiff solver settings (:data:`SOLVER`).  Joint values
are displacements from the reference pose the model is written at (MuJoCo's
``qpos0``); :func:`parakin.export.mjcf_state.mujoco_state` gives qpos, qvel and
qacc at any pose from parakin's kinematics.

Nothing here imports MuJoCo: the tests load the file with the ``mujoco`` package
(``pip install parakin[mujoco]``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from parakin import files
from parakin.dynamics.inertia import body_inertia
from parakin.errors import JointLimitError
from parakin.export.mjcf_layout import MjcfJoint, MjcfModel, limb_layouts, mujoco_name, quaternion
from parakin.export.mjcf_state import joint_ranges
from parakin.kinematics.link_frames import frames

__all__ = ["SOLVER", "INERTIA_FLOOR", "MjcfJoint", "MjcfModel", "mjcf_model", "write_mjcf", "quaternion"]

SOLVER = {
    # 0.1 ms steps: the equality constraints' time constant is 2 steps (MuJoCo's safe minimum),
    # so a closure error decays in about 0.2 ms; impedance 0.9999 (MuJoCo's maximum) makes the
    # constraints as stiff as the soft-constraint model allows: the closure residual stays below
# 5.1e-9 m along the Sprint Z3 cycle under a PD (docs/mujoco.md)
    "timestep": 1e-4,
    "integrator": "implicitfast",
    "solver": "Newton",
    "iterations": 200,
    "tolerance": 1e-12,
    "eq_solref": (2e-4, 1.0),
    "eq_solimp": (0.9999, 0.9999, 0.001, 0.5, 2.0),
}
"""The solver settings written into every model (``<option>`` and the equalities' defaults)."""

INERTIA_FLOOR = 1e-12
"""[kg m^2] MuJoCo refuses a moving body with a principal moment of inertia of zero (a point
mass such as the 3-PRS carriage, a thin rod's axial moment): such moments are written as
this.  No effect on a body that only translates; elsewhere at most 1e-12 kg m^2 times the
body's angular acceleration (1e-9 N m at 1000 rad/s^2)."""


def _num(x) -> str:
    v = np.ravel(np.asarray(x, dtype=float))
    if not np.all(np.isfinite(v)):  # never a NaN or inf in the file
        raise ValueError(f"mjcf_model: a non-finite value {v.tolist()} in the model (check the geometry and pose)")
    return " ".join(repr(float(e)) for e in v)


def _local(R, p, point):
    return R.T @ (np.asarray(point) - p)


def _inertial(parent, mass, com, inertia, share=1.0):
    lam, V = np.linalg.eigh(np.asarray(inertia, dtype=float) * share)
    Ic = (V * np.maximum(lam, INERTIA_FLOOR)) @ V.T
    ET.SubElement(parent, "inertial", pos=_num(com), mass=repr(float(mass * share)),
                  fullinertia=_num([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]))


def _joints(el, lb, grp, gi, k, jframes, Rc, pc, names) -> list[MjcfJoint]:
    """The MuJoCo joints of one group (body ``el``) on its child frame (Rc, pc) at the reference."""
    if grp.joint is None:
        return []
    j = lb.joints[grp.joint]
    point, axes = jframes[grp.joint]
    point = point[0] if point is not None else pc
    pos = _local(Rc, pc, point)
    kinds = {"P": ["slide"], "R": ["hinge"], "U": ["hinge", "hinge"], "C": ["hinge", "slide"], "S": ["ball"]}[j.type]
    out = []
    for m, kind in enumerate(kinds):
        axis = Rc.T @ axes[0 if j.type == "C" else m][0]
        label = j.type if len(kinds) == 1 else f"{j.type}{m + 1}"
        name = mujoco_name(f"{lb.name} j{grp.joint + 1} {label}")
        comps = grp.components if kind == "ball" else (grp.components[m],)
        attrs = {"name": name, "type": kind, "pos": _num(pos)}
        if kind != "ball":
            attrs["axis"] = _num(axis)
        ET.SubElement(el, "joint", **attrs)
        out.append(MjcfJoint(name, kind, k, comps, gi, tuple(float(a) for a in axis)))
        if j.actuated:
            names.append(name)
    return out


def mjcf_model(mech, *, geometry: Any = None, inertia: Any = None, gravity: Any = None,
               g_ref: Any = None) -> MjcfModel:
    """The MuJoCo model of a mechanism (see the module's docstring).

    Parameters
    ----------
    mech : Mechanism
        A description with bodies ([platform], [[limbs.bodies]]).
    geometry : None, Parameters or dict, optional
        Parameter values (default the description's).
    inertia : None, dict, str, Path or array_like, optional
        As :meth:`Mechanism.inertial_parameters` (default the description's).
    gravity : array_like (3,), optional
        [m/s^2] on base axes (default the description's).
    g_ref : array_like (n_g,), optional
        The reference pose (qpos0) [m or rad]; default the description's home pose.

    Returns
    -------
    MjcfModel

    Raises
    ------
    ValueError
        No bodies, a joint type MuJoCo lacks (H), a limb whose links are not declared,
        an unreachable reference pose, non-finite gravity.
    """
    layouts = limb_layouts(mech.spec)
    geo = mech.geometry_values("mjcf_model", geometry)
    geod = dict(zip(mech.parameters, geo, strict=True))
    g0 = np.asarray(mech.home_pose if g_ref is None else g_ref, dtype=float).reshape(1, -1)
    _inside_limits(mech, g0, geod)
    grav = np.asarray(mech.spec.gravity if gravity is None else gravity, dtype=float).reshape(3)
    if not np.all(np.isfinite(grav)):
        raise ValueError("mjcf_model: gravity must be 3 finite numbers [m/s^2]")
    pis = mech.inertial_parameters(inertia, geometry=geod).reshape(-1, 10)
    fr = frames(mech, g0, geod)
    L = mech.characteristic_length(geo)
    root = _document(mech, g0[0], geod, grav)
    world = ET.SubElement(root, "worldbody")
    Rp, rp = fr["platform"][0][0], fr["platform"][1][0]
    n_tips = sum(1 for lay in layouts for grp in lay.groups if grp.body is None)
    share = 1.0 / (1 + n_tips)  # the platform's inertia, shared with its tips (module docstring)
    plat = ET.SubElement(world, "body", name="platform", pos=_num(rp), quat=_num(quaternion(Rp)))
    ET.SubElement(plat, "freejoint", name="platform")
    _inertial(plat, *body_inertia(pis[0]), share)
    ET.SubElement(plat, "geom", type="cylinder", size=_num([_platform_radius(mech, fr, rp, L), 0.02 * L]),
                  rgba="0.3 0.5 0.8 1")
    joints = [MjcfJoint("platform", "free", -1, (), -1)]
    actuators: list[str] = []
    equality = ET.Element("equality")
    first_body = 1
    for lay in layouts:
        joints += _limb(world, equality, mech, lay, fr, pis, first_body, share, L, actuators)
        first_body += len(mech.spec.limbs[lay.index].bodies)
    root.append(equality)
    act = ET.SubElement(root, "actuator")
    for name in actuators:
        ET.SubElement(act, "motor", name=f"{name}_motor", joint=name, gear="1")
    g_ref_t = tuple(float(v) for v in g0[0])
    limits = joint_ranges(mech, MjcfModel("", tuple(joints), tuple(actuators), g_ref_t, geod, layouts))
    _write_ranges(root, limits)
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode") + "\n"
    return MjcfModel(xml, tuple(joints), tuple(actuators), g_ref_t, geod, layouts, limits)


def _inside_limits(mech, g0: np.ndarray, geod: dict) -> None:
    """Refuse (one line) a reference pose that is unreachable or beyond a declared joint limit."""
    mech.inverse_kinematics(g0, geometry=geod, limits=False)  # reachable (one-line error otherwise)
    try:
        mech.joint_limits(g0, geometry=geod)
    except JointLimitError as exc:
        raise ValueError(f"mjcf_model: the reference pose is beyond a joint limit ({str(exc).split(': ', 2)[-1]}); "
                         "give a pose inside the limits (--pose, g_ref)") from None


def _write_ranges(root: ET.Element, limits: tuple) -> None:
    """The joint limits as ``range`` (``limited``) of their joints, and in the header what is not."""
    by_joint = {name: rng for _, name, rng in limits if name is not None}
    for el in root.iter("joint"):
        if el.get("name") in by_joint:
            el.set("limited", "true")
            el.set("range", _num(by_joint[el.get("name")]))
    written = [f"{lim} on {name}" for lim, name, _ in limits if name is not None]
    left = [lim for lim, name, _ in limits if name is None]
    root[0].text += ("Joint limits: " + ("; ".join(written) or "none") + " (joint ranges in m or rad from qpos0). "
                     + (f"Not expressible as MuJoCo ranges (cones), checked by parakin only: {'; '.join(left)}. "
                        if left else ""))


def _document(mech, g0, geod, grav) -> ET.Element:
    """The ``<mujoco>`` element with its header comment, compiler, option and defaults."""
    root = ET.Element("mujoco", model=mujoco_name(mech.name))
    root.append(ET.Comment(_header(mech, g0, geod)))
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=repr(SOLVER["timestep"]), gravity=_num(grav),
                  integrator=SOLVER["integrator"], solver=SOLVER["solver"], iterations=str(SOLVER["iterations"]),
                  tolerance=repr(SOLVER["tolerance"]))
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", rgba="0.6 0.6 0.7 1")
    ET.SubElement(default, "equality", solref=_num(SOLVER["eq_solref"]), solimp=_num(SOLVER["eq_solimp"]))
    return root


def _limb(world, equality, mech, lay, fr, pis, first_body, share, L, actuators) -> list[MjcfJoint]:
    """One limb's chain of bodies under ``world`` and its closure in ``equality``; its joints."""
    lb = mech.spec.limbs[lay.index]
    lf = fr["limbs"][lay.index]
    Rp, rp = fr["platform"][0][0], fr["platform"][1][0]
    parent, Rpar, ppar = world, np.eye(3), np.zeros(3)
    joints = []
    for gi, grp in enumerate(lay.groups):
        if grp.body is None:
            Rc, pc = Rp, rp
        else:
            Rc, pc = lf["bodies"][grp.body][0][0], lf["bodies"][grp.body][1][0]
        el = ET.SubElement(parent, "body", name=grp.name, pos=_num(Rpar.T @ (pc - ppar)),
                           quat=_num(quaternion(Rpar.T @ Rc)))
        joints += _joints(el, lb, grp, gi, lay.index, lf["joints"], Rc, pc, actuators)
        if grp.body is None:
            _inertial(el, *body_inertia(pis[0]), share)
        else:
            _inertial(el, *body_inertia(pis[first_body + grp.body]))
        _link_geom(el, lay, gi, lf["joints"], Rc, pc, rp, 0.04 * L)
        parent, Rpar, ppar = el, Rc, pc
    _closure(equality, lay, lb, lf, parent, Rpar, ppar, Rp, rp)
    return joints


def _closure(equality, lay, lb, lf, last, Rl, pl, Rp, rp) -> None:
    """The limb's loop closure: a connect at its last spherical joint, else a weld."""
    name = mujoco_name(f"{lb.name} closure")
    body1 = last.get("name") if last.tag == "body" else "world"
    if lay.closure == "connect":
        point = lf["joints"][lay.closure_joint][0][0]
        ET.SubElement(equality, "connect", name=name, body1=body1, body2="platform", anchor=_num(_local(Rl, pl, point)))
    else:
        rel = np.concatenate([Rl.T @ (rp - pl), quaternion(Rl.T @ Rp)])
        ET.SubElement(equality, "weld", name=name, body1=body1, body2="platform", relpose=_num(rel))


def _link_geom(el, lay, gi, jframes, Rc, pc, rp, radius) -> None:
    """A capsule along the link, from its joint's point to the next joint's (visual only)."""
    grp = lay.groups[gi]
    start = jframes[grp.joint][0] if grp.joint is not None and jframes[grp.joint][0] is not None else None
    start = start[0] if start is not None else pc
    nxt = lay.groups[gi + 1] if gi + 1 < len(lay.groups) else None
    if nxt is not None and nxt.joint is not None and jframes[nxt.joint][0] is not None:
        end = jframes[nxt.joint][0][0]
    elif nxt is None and lay.closure == "connect":
        end = jframes[lay.closure_joint][0][0]
    elif nxt is None:
        end = rp
    else:
        return
    if np.linalg.norm(end - start) > 1e-9:
        ET.SubElement(el, "geom", type="capsule", size=repr(radius),
                      fromto=_num(np.concatenate([_local(Rc, pc, start), _local(Rc, pc, end)])))


def _platform_radius(mech, fr, rp, L) -> float:
    """The platform disc's radius (visual only): its farthest limb joint from O' (0.2 L if none)."""
    ends = [lf["joints"][-1][0][0] for lf in fr["limbs"] if lf["joints"] and lf["joints"][-1][0] is not None]
    return max([float(np.linalg.norm(p - rp)) for p in ends] + [0.0]) or 0.2 * L


def _header(mech, g0, geod) -> str:
    pose = ", ".join(f"{c} = {v:.17g}" for c, v in zip(mech.coordinates, g0, strict=True))
    params = ", ".join(f"{k} = {v:.17g}" for k, v in geod.items())
    s = SOLVER
    return (f" {mech.spec.title}: written by parakin export-mjcf from the description {mech.name!r}. "
            f"Reference pose (qpos0): {pose}; parameters: {params}. Units SI (m, kg, s, rad). "
            "The platform is a free body; each limb a chain from the base; a limb's last spherical joint "
            "is a connect equality, any other last joint sits on a tip body welded to the platform (the tips "
            "share the platform's mass and inertia equally). Stiff constraints: timestep "
            f"{s['timestep']:g} s, equality solref {_num(s['eq_solref'])} (time constant 2 steps), solimp "
            f"{_num(s['eq_solimp'])}: the closure residual stays below 5.1e-9 m along the Sprint Z3 cycle "
            "under a PD (measured; the parakin documentation's MuJoCo page). ")


def write_mjcf(mech, path: str | Path, **options: Any) -> MjcfModel:
    """Write :func:`mjcf_model` to ``path`` (atomically, through :mod:`parakin.files`).

    Parameters
    ----------
    mech : Mechanism
    path : str or Path
        The ``.xml`` file (replaced atomically; a symbolic link there is refused).
    **options
        ``geometry``, ``inertia``, ``gravity``, ``g_ref`` as for :func:`mjcf_model`.

    Returns
    -------
    MjcfModel
    """
    model = mjcf_model(mech, **options)
    if not all(math.isfinite(float(x)) for x in model.g_ref):
        raise ValueError("write_mjcf: the reference pose must be finite")
    files.write_text(path, model.xml, what="MJCF file")
    return model
