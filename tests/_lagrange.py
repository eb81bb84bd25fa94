"""Independent oracle of the rigid-body dynamics: Lagrange's equations by CasADi AD.

Uses only the closed-form pose maps: the constrained coordinates from the
generated CasADi ``pose`` Function (closed forms, no J), the description's
point and axis expressions evaluated on CasADi SX for every body frame
(origin o(g), axes R_b(g)), and the actuators' closed-form inverse
kinematics q(g).  No screws, no J, no H, no Newton-Euler:

* kinetic energy per body, from the 10 parameters pi_b (first moment h_b and
  inertia I_o about the body origin, body axes):
  ``T_b = m |o_dot|^2 / 2 + o_dot . (w x R_b h_b) + w . (R_b I_o R_b^T w) / 2``
  with ``o_dot = (do/dg) g_dot`` and ``[w]x = R_b_dot R_b^T``, both by AD;
* potential energy ``V_b = -gravity . (m o + R_b h_b)``;
* ``Q_g = d/dt dL/dg_dot - dL/dg`` by AD (second derivatives along g_dot, g_ddot);
* the external wrench's generalized force from the platform's velocity by AD;
* ``force = (dq/dg)^-T (Q_g - Q_ext)`` with dq/dg by AD of q(g).

Everything is linear in pi, so the same Function also gives energies and the
regressor's columns.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from parakin.formulas.backend import backend_of
from parakin.mechanism import get
from parakin.mechanisms.model import MechanismModel
from parakin.runtime import artifacts


def _mat(M):
    return ca.vertcat(*[ca.horzcat(*row) for row in M])


def _vec(v):
    return ca.vertcat(*v)


def _axes(body, env, be):
    if body.axes is None:
        return ca.SX.eye(3)
    if isinstance(body.axes, tuple):
        cols = [_vec(a.evaluate(env, be)) for a in body.axes]
        return ca.horzcat(*cols)
    return _mat(body.axes.evaluate(env, be))


def _omega(Rb, g, gd):
    Rd = ca.reshape(ca.jtimes(ca.reshape(Rb, 9, 1), g, gd), 3, 3)
    S = Rd @ Rb.T
    return ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]) / 2


@cache
def lagrange(name: str, geometry: tuple | None = None):
    """CasADi Function (g, g_dot, g_ddot, pi, gravity, wrench) -> (force, T, V, P_ext, dT/dt,
    dV/dt, q_dot) at ``geometry`` (parameter values in order; default the description's)."""
    mech = get(name)
    spec = mech.spec
    ng = len(mech.coordinates)
    g, gd, gdd = ca.SX.sym("g", ng), ca.SX.sym("gd", ng), ca.SX.sym("gdd", ng)
    nb = len(spec.bodies)
    pi = ca.SX.sym("pi", 10 * nb)
    grav = ca.SX.sym("grav", 3)
    wrench = ca.SX.sym("wrench", 6)
    geo = mech.default_geometry.as_dict() if geometry is None else dict(zip(mech.parameters, geometry, strict=True))
    values = dict(geo)
    values.update({c: g[k] for k, c in enumerate(mech.coordinates)})
    if spec.pose.constrained:
        pose = artifacts.casadi_function(mech.key, "pose")
        cc = pose(g=g, geometry=ca.DM(list(geo.values())))["constrained"]
        values.update({c: cc[k] for k, c in enumerate(spec.pose.constrained)})
    be = backend_of(g)
    model = MechanismModel(spec, be, values, wrenches=False)
    frames = [(_vec(model.r), _mat(model.R))]
    for lb in model.limbs:
        for body in lb.spec.bodies:
            frames.append((_vec(body.origin.evaluate(lb.env, be)), _axes(body, lb.env, be)))
    T = V = 0
    for k, (o, Rb) in enumerate(frames):
        p = pi[10 * k:10 * k + 10]
        m, hb = p[0], p[1:4]
        Io = ca.vertcat(ca.horzcat(p[4], p[5], p[6]), ca.horzcat(p[5], p[7], p[8]), ca.horzcat(p[6], p[8], p[9]))
        od = ca.jtimes(o, g, gd)
        w = _omega(Rb, g, gd)
        h = Rb @ hb
        T += m * ca.dot(od, od) / 2 + ca.dot(od, ca.cross(w, h)) + ca.dot(w, Rb @ Io @ Rb.T @ w) / 2
        V += -ca.dot(grav, m * o + h)
    L = T - V
    dL_dgd = ca.gradient(L, gd)
    Q = ca.jtimes(dL_dgd, g, gd) + ca.jtimes(dL_dgd, gd, gdd) - ca.gradient(L, g)
    r, R = frames[0]
    P_ext = ca.dot(wrench[:3], ca.jtimes(r, g, gd)) + ca.dot(wrench[3:], _omega(R, g, gd))
    Q_ext = ca.gradient(P_ext, gd)
    q = ca.vertcat(*[lb.actuator for lb in model.limbs if lb.actuator is not None])
    Jq = ca.jacobian(q, g)
    force = ca.solve(Jq.T, Q - Q_ext)
    dT = ca.jtimes(T, g, gd) + ca.jtimes(T, gd, gdd)
    dV = ca.jtimes(V, g, gd)
    return ca.Function(f"lagrange_{mech.name}", [g, gd, gdd, pi, grav, wrench],
                       [force, T, V, P_ext, dT, dV, ca.jtimes(q, g, gd)],
                       ["g", "g_dot", "g_ddot", "pi", "gravity", "wrench"],
                       ["force", "T", "V", "P_ext", "dT", "dV", "q_dot"])


def evaluate(name, g, gd, gdd, pi, gravity, wrench, geometry=None):
    """The oracle on a batch (n, .); returns a dict of (n, k) arrays."""
    F = lagrange(name, None if geometry is None else tuple(float(x) for x in geometry))
    g, gd, gdd = (np.atleast_2d(x) for x in (g, gd, gdd))
    n = len(g)
    wrench = np.broadcast_to(np.asarray(wrench, float), (n, 6))
    M = F.map(n)
    out = M(g=g.T, g_dot=gd.T, g_ddot=gdd.T, pi=np.asarray(pi, float), gravity=np.asarray(gravity, float),
            wrench=wrench.T)
    return {k: np.asarray(v.full()).T for k, v in out.items()}
