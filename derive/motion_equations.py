"""The equations of motion, ``force = M q_a_ddot + h`` (symbolic, for derive/).

The inverse dynamics of derive/dynamics.py is linear in the actuator accelerations: with
the platform twist ``$_t`` and the actuator accelerations q_a_ddot, the platform
accelerator is ``A = J^+ (q_ddot + b(th))`` (Eq. 19: ``q_ddot`` is q_a_ddot followed by
zeros for the restriction rows, ``b`` the bias of the limb joint rates th), and every
body's accelerator is linear in A (partial sums of Eq. 13 with ``theta_ddot_i = J_i^-1
(A - th^T H_i th)``, Eq. 20).  So

* ``M[:, k]`` is the virtual work of the bodies' wrenches at rest (``$_t = 0``, no
  gravity, no external wrench) with ``A = J^+ e_k``: a body's accelerator is then
  ``V_b^(k)``, its twist per unit rate of actuator k, and its Newton-Euler wrench
  ``I_b V_b^(k)``; projected on the virtual twists of column r of J^+ (derive/dynamics.py's
  step 4 for the actuator rows): ``M[r, k] = sum_b V_b^(r) . I_b V_b^(k)``, written for
  r <= k and mirrored, so M is symmetric in every rounding (the kinetic energy
  ``q_a_dot^T M q_a_dot / 2``);
* ``h`` is the inverse dynamics' force at ``q_a_ddot = 0`` with the true twist (from
  g_dot), gravity and external wrench: ``A_0 = J^+ b(th)``;
* the pose coordinates' form, ``J_q^T force = M_g g_ddot + h_g``, follows from
  ``q_a_ddot = J_q g_ddot + b_q`` (``b_q`` Eq. 18 at ``g_ddot = 0``): ``M_g = J_q^T M J_q``
  (mirrored) and ``h_g = J_q^T (h + M b_q)``.

Only J^+ (never J_q^-1) is inverted, so M and h exist wherever J is regular, also where
the pose coordinates are singular (theta = 0 of the 3-PRS, its home pose: J_q is singular
there, M_g only semidefinite).  ``J^+ x`` is applied through the QR factors of the
unit-scaled J (derive/mechanism.py: ``J^+ = D_c R^-1 Q^T D_r``), a back substitution per
right-hand side, never forming J^+.  One CSE over M, h, M_g, h_g (``equations_of_motion``)
shares the pose, J, its QR, the limb adjugates and the body frames; ``mass_matrix`` is M
and M_g alone.
"""

from __future__ import annotations

import sympy as sp

from parakin.formulas import screw_formulas as sf

from .dynamics import BodyKinematics, body_wrench, generalized_forces
from .program import Evaluator, from_table

_ZERO3 = (sp.Integer(0),) * 3
_ZERO6 = (sp.Integer(0),) * 6


def apply_pinv(d, x, tag):
    """``J^+ x`` (6,) for an N-vector x, by ``D_c R^-1 Q^T D_r x`` (a back substitution with
    the QR factors of the unit-scaled J; no entry of J^+ formed)."""
    B = d.B
    Q, R, dr, dc = d.qr
    u = [dr[r] * x[r] for r in range(d.N)]
    y = [sum((Q[j][r] * u[r] for r in range(d.N) if u[r] != 0), sp.Integer(0)) for j in range(6)]
    z = [sp.Integer(0)] * 6
    for j in reversed(range(6)):
        acc = y[j] - sum((R[j][i] * z[i] for i in range(j + 1, 6)), sp.Integer(0))
        z[j] = B.define(f"{tag}z_{j}", acc / R[j][j])
    return tuple(B.define(f"{tag}A_{c}", dc[c] * z[c]) for c in range(6))


def _symmetric(n, entry):
    """The n x n symmetric matrix of ``entry(r, k)`` for r <= k, mirrored."""
    M = [[sp.Integer(0)] * n for _ in range(n)]
    for r in range(n):
        for k in range(r, n):
            M[r][k] = M[k][r] = entry(r, k)
    return M


def mass_matrix(d, pis):
    """M (f x f): ``M[r][k] = sum_b V_b^(r) . I_b V_b^(k)`` for r <= k, mirrored."""
    f, B = d.f, d.B
    columns = []  # per actuator k: the bodies' twists per unit rate (BodyKinematics' accelerators)
    for k in range(f):
        A_k = apply_pinv(d, [sp.Integer(1 if r == k else 0) for r in range(d.N)], f"Mc{k}_")
        columns.append(BodyKinematics(d, f"Mc{k}_", twist=_ZERO6, accelerator=A_k).bodies)
    momenta = []  # per actuator k, per body with mass: I_b V_b^(k) at the reference point
    for k in range(f):
        per_body = []
        for b, ((_body, _lb, d_off, Rb, _V, A), pi) in enumerate(zip(columns[k], pis, strict=True)):
            if any(x != 0 for x in pi):
                W = body_wrench(pi, d_off, Rb, _ZERO6, A, _ZERO3)
                per_body.append((b, tuple(B.define(f"Mw{k}_{b}_{c}", e) for c, e in enumerate(W))))
        momenta.append(per_body)
    return _symmetric(f, lambda r, k: B.define(f"M_{r}_{k}", sum(
        (sf.reciprocal(W, columns[r][b][5]) for b, W in momenta[k]), sp.Integer(0))))


def bias_force(d, pis, grav, wrench):
    """h (f,): the inverse dynamics' actuator forces at q_a_ddot = 0 (twist from g_dot)."""
    rates = d.joint_rates_from_twist(d.twist, "eh")
    bias = d.bias(rates)
    A_0 = apply_pinv(d, [d.B.define(f"ehb_{r}", bias[r]) for r in range(d.N)], "eh")
    kin = BodyKinematics(d, "eh", twist=d.twist, accelerator=A_0)
    F = generalized_forces(kin, pis, grav, wrench, "eh")
    return [d.B.define(f"h_{r}", F[r]) for r in range(d.f)]


def accelerator_without_g_ddot(d):
    """The platform accelerator at ``g_ddot = 0``: ``(g_dot^T H_v g_dot - w x v; g_dot^T H_w g_dot)``."""
    B, gd = d.B, sp.Matrix(d.g_dot)
    v, w = d.twist[:3], d.twist[3:]
    v_dot = [(gd.T * d.H_v[i] * gd)[0] for i in range(3)]
    w_dot = [(gd.T * d.H_w[i] * gd)[0] for i in range(3)]
    lin = sf.sub(tuple(v_dot), sf.cross(w, v))
    return tuple(B.define(f"A0_{c}", e) for c, e in enumerate(list(lin) + w_dot))


def acceleration_bias(d):
    """``b_q = J_q_dot g_dot``: the actuator accelerations at ``g_ddot = 0`` (Eq. 18)."""
    A_0 = accelerator_without_g_ddot(d)
    rates = d.joint_rates_from_twist(d.twist, "eh")
    bias = d.bias(rates)
    out = []
    for r, (lb, j) in enumerate(d.rows[: d.f]):
        AA = sf.move_twist(A_0, lb.ref_offset)
        out.append(d.B.define(f"bq_{r}", sf.reciprocal(lb.adj[j], AA) / lb.norms[j] - bias[r]))
    return out


def pose_form(d, M, h):
    """``M_g = J_q^T M J_q`` (mirrored) and ``h_g = J_q^T (h + M b_q)`` (None without h)."""
    B, f = d.B, d.f
    Jq = [[B.define(f"Jq{r}_{c}", e) for c, e in enumerate(row)] for r, row in enumerate(d.actuator_jacobian())]
    T = [[B.define(f"MJq{r}_{c}", sum((M[r][k] * Jq[k][c] for k in range(f)), sp.Integer(0))) for c in range(f)]
         for r in range(f)]
    M_g = _symmetric(f, lambda i, j: B.define(f"Mg_{i}_{j}", sum((Jq[r][i] * T[r][j] for r in range(f)),
                                                                   sp.Integer(0))))
    if h is None:
        return M_g, None
    b = acceleration_bias(d)
    hb = [h[r] + sum((M[r][k] * b[k] for k in range(f)), sp.Integer(0)) for r in range(f)]
    return M_g, [B.define(f"hg_{i}", sum((Jq[r][i] * hb[r] for r in range(f)), sp.Integer(0))) for i in range(f)]


def _mass_units(d) -> str:
    """kg for sliders, kg m^2 for revolutes (mixed: kg, kg m, kg m^2 entries)."""
    kinds = {lb.spec.actuated_type == "P" for lb in d.limbs if lb.actuated is not None}
    return "kg" if kinds == {True} else "kg m^2" if kinds == {False} else "kg, kg m or kg m^2 by the actuators' units"


def evaluators(d, ins, port, diag, pivot, pis, grav, wrench, force_units) -> list[Evaluator]:
    """``mass_matrix`` (M, M_g) and ``equations_of_motion`` (M, h, M_g, h_g from one CSE)."""
    f = d.f
    if len(d.g) != f:  # (the pose form needs J_q square)
        return []
    M = mass_matrix(d, pis)
    h = bias_force(d, pis, grav, wrench)
    M_g, h_g = pose_form(d, M, h)
    mu = _mass_units(d)
    m_port = port("M", (f, f), M, "force = M q_a_ddot + h: symmetric, positive definite at regular poses", mu)
    h_port = port("h", (f,), h, "the actuator forces at q_a_ddot = 0: velocity terms, gravity, minus the external "
                                "wrench's share", force_units)
    mg_port = port("M_g", (f, f), M_g, "J_q^T force = M_g g_ddot + h_g: the Hessian of the kinetic energy in g_dot")
    hg_port = port("h_g", (f,), h_g, "J_q^T force at g_ddot = 0")
    return [from_table("mass_matrix", ins, [m_port, mg_port] + diag + [pivot]),
            from_table("equations_of_motion", ins, [m_port, h_port, mg_port, hg_port] + diag + [pivot])]
