"""A frame finite-element model (PyNite) of a described mechanism at one pose: the FE oracle of K.

Each limb is built as a chain of 3D frame members from a fixed ground node:
its beams as Euler-Bernoulli members with their E, G, A, I, J; every 1-DOF
joint component as a "stub": a member from the joint's point p out along its
axis a to p + s a with the joint's freedom released at its far end (torsion
for a revolute, the axial displacement for a prismatic joint), then a rigid
member back to a new node at p, so the chain goes on at the same point with
the joint's relative motion free (no geometric offset, whatever s is).  An
actuated joint is a stub without the release whose axial (torsional) stiffness
is the drive's: E A / s = k_a (G J / s = k_a).  A spherical joint is three
revolute stubs about the base axes.  A passive joint's bearing is three stubs
along the base axes after the joint's, axial and torsional stiffness the
bearing's (:meth:`_Frame.bearing`).  The platform is a node at O' joined to
each limb's last node by a rigid member.

"Rigid" members have a finite stiffness: every rigid member of length l gets
E A = Kr l, E I = G J = Kr L^2 l (L the characteristic length), so its axial,
rotational (scaled by L^2) and bending stiffness are all >= Kr; Kr = RIGID times
the largest stiffness of the real parts.  The rigid parts' own compliance then
changes K by about 1/RIGID relative, and the global matrix's stiffness contrast
(about RIGID x 300 over the softest part) keeps its rounding near 1e-16 times
that; :func:`fe_stiffness` is run at two values of RIGID in the test to measure it.
"""

from __future__ import annotations

import types

import numpy as np
from Pynite import FEModel3D

from parakin.formulas.backend import NUMPY
from parakin.mechanisms.model import MechanismModel

RIGID = 1e7


def _vec(v) -> np.ndarray:
    return np.asarray(NUMPY.join(v), dtype=float).reshape(3)


def _whole(member) -> None:
    """PyNite splits a member at every node on its line (within 1e-12 of it): the out-and-back
    stubs put nodes at one place, which it would take for an intermediate node at the member's
    end and split into a zero-length piece.  Each member here is one element: split at no node."""
    nodes = member.model.nodes
    member.model.nodes = {member.i_node.name: member.i_node, member.j_node.name: member.j_node}
    try:
        type(member).descritize(member)
    finally:
        member.model.nodes = nodes


class _Frame:
    def __init__(self, L: float, kr: float):
        self.m = FEModel3D()
        self.m.add_material("rigid", 1.0, 1.0, 0.3, 0.0)  # E = G = 1: a section's values are its stiffness
        self.L, self.kr, self.count = L, kr, 0

    def node(self, p) -> str:
        self.count += 1
        name = f"N{self.count}"
        self.m.add_node(name, *map(float, p))
        return name

    def member(self, i: str, j: str, *, section=None, material="rigid", releases=None) -> str:
        self.count += 1
        name = f"M{self.count}"
        if section is None:  # rigid: E A = Kr l, E I = G J = Kr L^2 l (E = G = 1)
            n1, n2 = self.m.nodes[i], self.m.nodes[j]
            length = float(np.linalg.norm([n2.X - n1.X, n2.Y - n1.Y, n2.Z - n1.Z]))
            kr, L2 = self.kr, self.L**2
            section = (kr * length, kr * L2 * length, kr * L2 * length, kr * L2 * length)
        self.m.add_section(f"S{self.count}", *section)
        self.m.add_member(name, i, j, material, f"S{self.count}")
        member = self.m.members[name]
        member.descritize = types.MethodType(_whole, member)
        if releases:
            self.m.def_releases(name, **releases)
        return name

    def joint(self, cur: str, p, axis, kind: str, k_a: float | None) -> str:
        """A 1-DOF joint at p about/along the unit axis: a stub out and a rigid member back."""
        s = 0.5 * self.L
        out = self.node(np.asarray(p) + s * np.asarray(axis))
        kr, L2 = self.kr, self.L**2
        A, Iy, J = kr * s, kr * L2 * s, kr * L2 * s
        if k_a is None:
            self.member(cur, out, section=(A, Iy, Iy, J), releases={"Rxj" if kind == "R" else "Dxj": True})
        elif kind == "R":
            self.member(cur, out, section=(A, Iy, Iy, k_a * s))  # G J / s = k_a
        else:
            self.member(cur, out, section=(k_a * s, Iy, Iy, J))  # E A / s = k_a
        back = self.node(p)
        self.member(out, back)
        return back

    def bearing(self, cur: str, p, c_t: float, c_r: float) -> str:
        """A joint's bearing at p: three stubs out along the base axes and back, each with the axial
        stiffness E A / s = 1/c_t and the torsional G J / s = 1/c_r (rigid where c is 0), stiff in
        bending: in series, the compliance diag(c_t 1, c_r 1) at p on base axes."""
        s = 0.5 * self.L
        kr, L2 = self.kr, self.L**2
        for axis in np.eye(3):
            out = self.node(np.asarray(p) + s * axis)
            A = s / c_t if c_t > 0 else kr * s
            J = s / c_r if c_r > 0 else kr * L2 * s
            self.member(cur, out, section=(A, kr * L2 * s, kr * L2 * s, J))
            cur = self.node(p)
            self.member(out, cur)
        return cur


def _at(fr: _Frame, cur: str, p) -> str:
    """Continue the chain at p: a rigid member to a new node there unless cur is at p."""
    n = fr.m.nodes[cur]
    if np.linalg.norm(np.array([n.X, n.Y, n.Z]) - p) < 1e-12:
        return cur
    new = fr.node(p)
    fr.member(cur, new)
    return new


def _limb(fr: _Frame, lm, lv, platform: str, O: np.ndarray) -> None:
    env = lm.env
    joints = lm.spec.joints
    points = [_vec(j.point.evaluate(env, NUMPY)) if j.point is not None else None for j in joints]
    beams = [(b, _vec(b.spec.start.evaluate(env, NUMPY)), _vec(b.spec.end.evaluate(env, NUMPY))) for b in lv.beams]
    first = next(p for p in points if p is not None)
    cur = fr.node(first)
    fr.m.def_support(cur, True, True, True, True, True, True)
    here, count = first, 0
    for j, p in zip(joints, points, strict=True):
        here = p if p is not None else here
        cur = _at(fr, cur, here)
        axes = [_vec(a.evaluate(env, NUMPY)) for a in j.axes] or list(np.eye(3))
        for a in axes[: j.dof]:
            kind = "P" if j.type == "P" else "R"
            k_a = 1.0 / lv.actuator_compliance if j.actuated and lv.actuator_compliance > 0 else None
            cur = fr.joint(cur, here, a / np.linalg.norm(a), kind, k_a)
            count += 1
            for b in lv.bearings:
                if b.spec.count == count:  # the joint's bearing, in series after it
                    cur = fr.bearing(cur, here, b.translation, b.rotation)
            for b, X, Y in beams:
                if b.spec.count == count:
                    cur = _at(fr, cur, X)
                    material = f"beam {b.spec.name}"
                    fr.m.add_material(material, b.E, b.G, 0.3, 0.0)
                    end = fr.node(Y)
                    name = fr.member(cur, end, section=(b.A, b.Iy, b.Iz, b.J), material=material)
                    if b.spec.axis is not None:  # the section's y axis: PyNite's turned about x onto it
                        _orient(fr.m.members[name], _vec(b.spec.axis.evaluate(env, NUMPY)))
                    cur, here = end, Y
    n = fr.m.nodes[cur]
    if np.linalg.norm(np.array([n.X, n.Y, n.Z]) - O) < 1e-12:  # the chain ends at O': its node is the platform's
        _merge_end(fr, cur, platform)
    else:
        fr.member(cur, platform)


def _orient(member, axis: np.ndarray) -> None:
    """Turn the member's local y (PyNite's default, then ``rotation`` degrees about its x by
    Rodrigues' formula) onto ``axis`` projected normal to the member."""
    x, y0 = member.T()[0, :3], member.T()[1, :3]
    y = axis - (axis @ x) * x
    member.rotation = float(np.degrees(np.arctan2(np.cross(y0, y) @ x, y0 @ y)))
    assert np.allclose(member.T()[1, :3], y / np.linalg.norm(y), atol=1e-12)


def _merge_end(fr: _Frame, cur: str, platform: str) -> None:
    """The chain's last node is at O': join it to the platform node by a rigid detour (out along x
    by L/2 and back), as two nodes at one place cannot share a member."""
    O = fr.m.nodes[platform]
    mid = fr.node((O.X + 0.5 * fr.L, O.Y, O.Z))
    fr.member(cur, mid)
    fr.member(mid, platform)


def fe_stiffness(mech, g, *, rigid: float = RIGID, compliance=None) -> np.ndarray:
    """K (6, 6) at O' on base axes from the frame model: 6 unit loads at O', the compliance, inverted."""
    geo = dict(zip(mech.parameters, mech.default_geometry.as_tuple(), strict=True))
    values = dict(geo)
    g = np.asarray(g, dtype=float)
    values.update({c: np.array([g[k]]) for k, c in enumerate(mech.coordinates)})
    if mech.spec.pose.constrained:
        cc = mech.constrained_coordinates(g[None], geometry=geo)
        values.update({c: cc[:, k] for k, c in enumerate(mech.spec.pose.constrained)})
    model = MechanismModel(mech.spec, NUMPY, values, wrenches=False)
    limbs = mech.compliance_values(compliance)
    kmax = max(max(([1.0 / lv.actuator_compliance] if lv.actuator_compliance else [0.0])
                   + [b.E * b.A / 0.1 for b in lv.beams]) for lv in limbs)  # (a beam's axial, as if 0.1 m)
    L = mech.characteristic_length(mech.default_geometry.as_tuple())
    fr = _Frame(L, rigid * kmax)
    O = _vec(model.r)
    platform = fr.node(O)
    for lm, lv in zip(model.limbs, limbs, strict=True):
        _limb(fr, lm, lv, platform, O)
    dirs = ("FX", "FY", "FZ", "MX", "MY", "MZ")
    for d in dirs:
        fr.m.add_node_load(platform, d, 1.0, case=d)
        fr.m.add_load_combo(d, {d: 1.0})
    fr.m.analyze_linear(check_stability=False, sparse=False)
    node = fr.m.nodes[platform]
    C = np.array([[getattr(node, k)[d] for k in ("DX", "DY", "DZ", "RX", "RY", "RZ")] for d in dirs]).T
    return np.linalg.inv(0.5 * (C + C.T))

