"""The equations of motion, ``force = M q_a_ddot + h`` (symbolic, for derive/).

Virtual work on the pose coordinates, then the actuator coordinates through J_q:

* a body's twist per unit pose rate g_dot_i, ``V_b^(i)``, is what derive/dynamics.py's body
  kinematics gives for the platform twist ``t^(i) = [J_v; J_w] e_i`` (the coordinate maps)
  at rest: limb joint rates ``J_i^-1 t^(i)`` (Eq. 4) and partial sums of the joint twists;
* ``M_g[i, j] = sum_b V_b^(i) . I_b V_b^(j)`` (the Hessian of the kinetic energy in g_dot),
  written for i <= j and mirrored, so M_g is symmetric in every rounding;
* ``h_g[i] = sum_b V_b^(i) . W_b - W_ext . t^(i)`` with the Newton-Euler wrenches W_b of
  derive/dynamics.py at ``g_ddot = 0`` (velocity terms and gravity): ``J_q^T force = M_g
  g_ddot + h_g``, the constraint wrenches doing no work on the feasible V_b^(i);
* with ``q_a_ddot = J_q g_ddot + b`` (``b`` Eq. 18 at ``g_ddot = 0``) and ``J_q^-1 =
  adj(J_q) / det(J_q)`` (f x f, division-free adjugate): ``M = J_q^-T M_g J_q^-1`` (mirrored
  from r <= k) and ``h = J_q^-T h_g - M b``.

Neither J^+ nor the QR of J is on the way (the pivot ratio, a diagnostic, still reads the
QR): a single state's evaluation is a short dependency chain, which is what a control loop
pays (the latency of one sample, not the throughput of a batch).  One CSE over M, h and
their pose forms (``equations_of_motion``) shares the pose, the limb adjugates and the body
frames; ``mass_matrix`` is M and M_g alone.
"""

from __future__ import annotations

import sympy as sp

from parakin.formulas import linalg_formulas as la
from parakin.formulas import screw_formulas as sf

from .dynamics import BodyKinematics, body_wrench
from .program import Evaluator, from_table

_ZERO3 = (sp.Integer(0),) * 3
_ZERO6 = (sp.Integer(0),) * 6


def pose_columns(d):
    """Per pose coordinate i: the bodies' twists per unit g_dot_i (BodyKinematics at rest with
    the accelerator ``t^(i) = [J_v; J_w] e_i``), and t^(i) itself."""
    ng, B = len(d.g), d.B
    out = []
    for i in range(ng):
        t = tuple(B.define(f"tg{i}_{c}", e) for c, e in enumerate(list(d.J_v[:, i]) + list(d.J_w[:, i])))
        out.append((BodyKinematics(d, f"Vg{i}_", twist=_ZERO6, accelerator=t).bodies, t))
    return out


def _symmetric(n, entry):
    """The n x n symmetric matrix of ``entry(r, k)`` for r <= k, mirrored."""
    M = [[sp.Integer(0)] * n for _ in range(n)]
    for r in range(n):
        for k in range(r, n):
            M[r][k] = M[k][r] = entry(r, k)
    return M


def pose_mass_matrix(d, pis, columns):
    """M_g (n_g x n_g): ``M_g[i][j] = sum_b V_b^(i) . I_b V_b^(j)``."""
    B = d.B
    momenta = []  # per coordinate j: (body index, I_b V_b^(j) at the reference point)
    for j, (bodies, _) in enumerate(columns):
        per_body = []
        for b, ((_body, _lb, d_off, Rb, _V, A), pi) in enumerate(zip(bodies, pis, strict=True)):
            if any(x != 0 for x in pi):
                W = body_wrench(pi, d_off, Rb, _ZERO6, A, _ZERO3)
                per_body.append((b, tuple(B.define(f"Mw{j}_{b}_{c}", e) for c, e in enumerate(W))))
        momenta.append(per_body)
    return _symmetric(len(columns), lambda i, j: B.define(f"Mg_{i}_{j}", sum(
        (sf.reciprocal(W, columns[i][0][b][5]) for b, W in momenta[j]), sp.Integer(0))))


def pose_bias(d, pis, grav, wrench, columns):
    """h_g (n_g,): the virtual work of the Newton-Euler wrenches at ``g_ddot = 0`` on V_b^(i)."""
    B = d.B
    A_0 = accelerator_without_g_ddot(d)
    kin = BodyKinematics(d, "eh", twist=d.twist, accelerator=A_0)
    wrenches = []
    for b, ((_body, _lb, d_off, Rb, V, A), pi) in enumerate(zip(kin.bodies, pis, strict=True)):
        if any(x != 0 for x in pi):
            W = body_wrench(pi, d_off, Rb, V, A, grav)
            wrenches.append((b, tuple(B.define(f"ehW{b}_{c}", e) for c, e in enumerate(W))))
    h = []
    for i, (bodies, t) in enumerate(columns):
        total = sum((sf.reciprocal(W, bodies[b][5]) for b, W in wrenches), sp.Integer(0))
        h.append(B.define(f"hg_{i}", total - sf.reciprocal(wrench, t)))
    return h, A_0


def accelerator_without_g_ddot(d):
    """The platform accelerator at ``g_ddot = 0``: ``(g_dot^T H_v g_dot - w x v; g_dot^T H_w g_dot)``."""
    B, gd = d.B, sp.Matrix(d.g_dot)
    v, w = d.twist[:3], d.twist[3:]
    v_dot = [(gd.T * d.H_v[i] * gd)[0] for i in range(3)]
    w_dot = [(gd.T * d.H_w[i] * gd)[0] for i in range(3)]
    lin = sf.sub(tuple(v_dot), sf.cross(w, v))
    return tuple(B.define(f"A0_{c}", e) for c, e in enumerate(list(lin) + w_dot))


def acceleration_bias(d, A_0):
    """``b = J_q_dot g_dot``: the actuator accelerations at ``g_ddot = 0`` (Eq. 18 with A_0)."""
    rates = d.joint_rates_from_twist(d.twist, "eh")
    bias = d.bias(rates)
    out = []
    for r, (lb, j) in enumerate(d.rows[: d.f]):
        AA = sf.move_twist(A_0, lb.ref_offset)
        out.append(d.B.define(f"b_{r}", sf.reciprocal(lb.adj[j], AA) / lb.norms[j] - bias[r]))
    return out


def actuator_form(d, M_g, h_g, b):
    """``M = J_q^-T M_g J_q^-1`` (mirrored) and ``h = J_q^-T h_g - M b`` (h None without h_g)."""
    B, f = d.B, d.f
    adj, det = la.adjugate(B, tuple(tuple(row) for row in d.actuator_jacobian()), "Jq_adj")
    inv_det = B.define("Jq_inv_det", 1 / det)
    Jinv = [[B.define(f"Jq_inv{i}_{k}", adj[i][k] * inv_det) for k in range(f)] for i in range(f)]
    T = [[B.define(f"MgJi{i}_{k}", sum((M_g[i][j] * Jinv[j][k] for j in range(f)), sp.Integer(0)))
          for k in range(f)] for i in range(f)]
    M = _symmetric(f, lambda r, k: B.define(f"M_{r}_{k}", sum((Jinv[i][r] * T[i][k] for i in range(f)),
                                                                 sp.Integer(0))))
    if h_g is None:
        return M, None
    h = [B.define(f"h_{r}", sum((Jinv[i][r] * h_g[i] for i in range(f)), sp.Integer(0))
                  - sum((M[r][k] * b[k] for k in range(f)), sp.Integer(0))) for r in range(f)]
    return M, h


def _mass_units(d) -> str:
    """kg for sliders, kg m^2 for revolutes (mixed: kg, kg m, kg m^2 entries)."""
    kinds = {lb.spec.actuated_type == "P" for lb in d.limbs if lb.actuated is not None}
    return "kg" if kinds == {True} else "kg m^2" if kinds == {False} else "kg, kg m or kg m^2 by the actuators' units"


def evaluators(d, ins, port, diag, pivot, pis, grav, wrench, force_units) -> list[Evaluator]:
    """``mass_matrix`` (M, M_g) and ``equations_of_motion`` (M, h, M_g, h_g from one CSE)."""
    f = d.f
    if len(d.g) != f:  # (the actuator form needs J_q square)
        return []
    columns = pose_columns(d)
    M_g = pose_mass_matrix(d, pis, columns)
    h_g, A_0 = pose_bias(d, pis, grav, wrench, columns)
    M, h = actuator_form(d, M_g, h_g, acceleration_bias(d, A_0))
    mu = _mass_units(d)
    m_port = port("M", (f, f), M, "force = M q_a_ddot + h: symmetric, positive definite at regular poses", mu)
    h_port = port("h", (f,), h, "the actuator forces at q_a_ddot = 0: velocity terms, gravity, minus the external "
                                "wrench's share", force_units)
    mg_port = port("M_g", (f, f), M_g, "J_q^T force = M_g g_ddot + h_g: the Hessian of the kinetic energy in g_dot")
    hg_port = port("h_g", (f,), h_g, "J_q^T force at g_ddot = 0")
    return [from_table("mass_matrix", ins, [m_port, mg_port] + diag + [pivot]),
            from_table("equations_of_motion", ins, [m_port, h_port, mg_port, hg_port] + diag + [pivot])]
