"""The platform's stiffness K in CasADi SX for the design objectives (exact gradients in the geometry).

:mod:`parakin.stiffness.model` computes K with NumPy arrays (``np.linalg``, batched
(n, 6, 6) stacks), so it cannot run on CasADi symbols as it is; its screws and points do
(:class:`parakin.mechanisms.model.MechanismModel` is written on the backend module), so this
module restates the same model on the CasADi backend, per sample, with the pose ``g`` and the
``geometry`` symbolic:

* each beam X -> Y: ``C_beam = T^T C_loc T``, T the wrench transform to Y on the beam's axes,
  C_loc the Euler-Bernoulli cantilever compliance (:func:`parakin.stiffness.model.cantilever_compliance`'s
  entries); the actuator spring ``t_a t_a^T / k_a``; a bearing ``T_b^T C_b T_b``;
* ``K_i = W_i (W_i^T C_i W_i)^-1 W_i^T``, ``K = sum_i K_i`` at O' on base axes.

The compliance values (moduli, sections, springs) are the description's evaluated at the
design's starting geometry: they are numbers, not functions of the decision variables (a
decision variable that a compliance expression uses is refused, by name).  The beams' ends,
axes and the wrenches follow the geometry exactly.  ``tests/test_design_objectives.py``
checks K against :meth:`Mechanism.stiffness` (NumPy) to 1e-10 relative.
"""

from __future__ import annotations

import numpy as np

from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY, backend_of
from parakin.mechanisms.model import MechanismModel
from parakin.stiffness.compliance import compliance_values
from parakin.stiffness.evaluate import pose_values

__all__ = ["compliance_parameters", "platform_mass_sx", "round_axes", "smooth_compliance", "smooth_period",
           "stiffness_sx"]


def compliance_parameters(spec) -> set:
    """The parameter names the description's compliance expressions use (moduli, sections, springs)."""
    names: set = set()
    for limb in spec.limbs:
        comp = getattr(limb, "compliance", None)
        if comp is None:
            continue
        for b in comp.beams:
            for e in (b.E, b.G, *b.sizes):
                names |= set(e.names)
        for e in comp.actuator or ():
            names |= set(e.names)
        for b in comp.bearings:
            for e in (b.translation, b.rotation):
                names |= set(e.names) if e is not None else set()
    return names


def _skew(ca, d):
    return ca.vertcat(ca.horzcat(0, -d[2], d[1]), ca.horzcat(d[2], 0, -d[0]), ca.horzcat(-d[1], d[0], 0))


def _transform(ca, R, d):
    """T (6 x 6): a wrench (f; m about O') -> the same at O' + d on the axes R (columns)."""
    Rt = R.T
    return ca.vertcat(ca.horzcat(Rt, ca.SX.zeros(3, 3)), ca.horzcat(-Rt @ _skew(ca, d), Rt))


def _cantilever(ca, L, b):
    C = ca.SX.zeros(6, 6)
    E, G = b.E, b.G
    C[0, 0] = L / (E * b.A)
    C[3, 3] = L / (G * b.J)
    C[1, 1] = L ** 3 / (3 * E * b.Iz)
    C[1, 5] = C[5, 1] = L ** 2 / (2 * E * b.Iz)
    C[5, 5] = L / (E * b.Iz)
    C[2, 2] = L ** 3 / (3 * E * b.Iy)
    C[2, 4] = C[4, 2] = -(L ** 2) / (2 * E * b.Iy)
    C[4, 4] = L / (E * b.Iy)
    return C


def _frame(ca, ex, axis):
    """Beam axes (3 x 3): x along, y the section's axis projected, z = x cross y."""
    y = axis - ca.dot(axis, ex) * ex
    y = y / ca.norm_2(y)
    return ca.horzcat(ex, y, ca.cross(ex, y))


def _limb_compliance(ca, be, lm, lv, origin, axis_index):
    C = ca.SX.zeros(6, 6)
    for i, beam in enumerate(lv.beams):
        b = beam.spec
        X = ca.vertcat(*b.start.evaluate(lm.env, be))
        Y = ca.vertcat(*b.end.evaluate(lm.env, be))
        L = ca.norm_2(Y - X)
        ex = (Y - X) / L
        if b.axis is not None:
            axis = ca.vertcat(*b.axis.evaluate(lm.env, be))
        else:
            axis = ca.DM.eye(3)[:, axis_index[i]]
        T = _transform(ca, _frame(ca, ex, axis), Y - origin)
        C += T.T @ _cantilever(ca, L, beam) @ T
    for b in lv.bearings:
        p = ca.vertcat(*lm.spec.joints[b.spec.joint].point.evaluate(lm.env, be))
        T = _transform(ca, ca.SX.eye(3), p - origin)
        Cb = ca.diag(ca.vertcat(*[b.translation] * 3, *[b.rotation] * 3))
        C += T.T @ Cb @ T
    if lm.actuated is not None and lv.actuator_compliance > 0:
        back = sf.scale(-1, lm.ref_offset)
        t = ca.vertcat(*sf.move_twist(lm.twists[lm.actuated], back))
        t = t / ca.norm_2(t[:3] if lm.spec.actuated_type == "P" else t[3:])
        C += lv.actuator_compliance * (t @ t.T)
    return C


def stiffness_sx(mech, g, geometry, constrained, start: dict, axis_index: list):
    """K (6 x 6 SX) at O' on base axes at the pose ``g`` (SX) and ``geometry`` (SX, the parameters' order).

    Parameters
    ----------
    mech : Mechanism
    g, geometry, constrained : casadi.SX columns
        The pose, the parameters [m or rad], the constrained coordinates (the generated ``pose``'s).
    start : dict
        The starting geometry's values [m or rad]: the compliance values are evaluated there.
    axis_index : list of list of int
        Per limb, per round beam: the base axis its section frame starts from (see :func:`round_axes`).

    Returns
    -------
    casadi.SX, (6, 6)
        [N/m, N/rad; N, N m/rad].
    """
    import casadi as ca

    be = backend_of(geometry)
    values = {k: geometry[i] for i, k in enumerate(mech.parameters)}
    values.update({c: g[k] for k, c in enumerate(mech.coordinates)})
    values.update({c: constrained[k] for k, c in enumerate(mech.spec.pose.constrained)})
    model = MechanismModel(mech.spec, be, values)
    origin = ca.vertcat(*model.r)
    K = ca.SX.zeros(6, 6)
    lvs = compliance_values(mech.spec, start, None, where="design")
    for lm, lv, axes in zip(model.limbs, lvs, axis_index, strict=True):
        back = sf.scale(-1, lm.ref_offset)
        rows = ([lm.actuated] if lm.actuated is not None else []) + list(range(lm.n, 6))
        W = ca.horzcat(*[ca.vertcat(*sf.move_wrench(lm.adj[j], back)) for j in rows])
        C = _limb_compliance(ca, be, lm, lv, origin, axes)
        K += W @ ca.solve(W.T @ C @ W, W.T)
    return 0.5 * (K + K.T)


def round_axes(mech, start: dict, g0) -> list:
    """Per limb, per beam: the base axis a section frame without ``axis`` starts from, chosen at the pose ``g0``.

    The NumPy model takes the base axis least aligned with the beam at each pose; here it is
    fixed (at ``g0``) so that K is one smooth expression.  Only round sections (circle, tube:
    Iy = Iz) have no axis, and their compliance does not depend on that choice.
    """
    values = pose_values(mech, np.atleast_2d(np.asarray(g0, float)), start)
    model = MechanismModel(mech.spec, NUMPY, values)
    lvs = compliance_values(mech.spec, start, None, where="design")
    out = []
    for lm, lv in zip(model.limbs, lvs, strict=True):
        idx = []
        for beam in lv.beams:
            X = NUMPY.join(beam.spec.start.evaluate(lm.env, NUMPY)).reshape(-1, 3)[0]
            Y = NUMPY.join(beam.spec.end.evaluate(lm.env, NUMPY)).reshape(-1, 3)[0]
            idx.append(int(np.argmin(np.abs((Y - X) / np.linalg.norm(Y - X)))))
        out.append(idx)
    return out


def _matrix_power_trace(ca, A, k: int):
    """tr(A^k) by repeated squaring (k a power of two)."""
    for _ in range(k.bit_length() - 1):
        A = A @ A
    return ca.trace(A)


def smooth_compliance(K, block: str, k: int):
    """``tr(C_b^k)^(1/k)`` (SX scalar) of the block of C = K^-1: >= its largest eigenvalue, so the
    reciprocal is a lower bound of the smallest stiffness of the block, within a factor ``3^(1/k)``.

    ``block``: ``'translational'`` (the force block [m/N]: :meth:`Mechanism.stiffness_measures`'
    ``min_translational`` at O') or ``'rotational'`` (the couple block [rad/(N m)]: ``min_rotational``).
    """
    import casadi as ca

    C = ca.solve(K, ca.SX.eye(6))
    Cb = C[:3, :3] if block == "translational" else C[3:, 3:]
    return _matrix_power_trace(ca, 0.5 * (Cb + Cb.T), k) ** (1.0 / k)


def platform_mass_sx(inertia, R):
    """The platform's spatial inertia M (6 x 6 SX) at O' on base axes for (dr; dphi) from its ten
    inertial parameters at O' on its axes (m, m c, I_O') and its orientation R (3 x 3)."""
    import casadi as ca

    m, h = inertia[0], R @ inertia[1:4]
    Io = ca.vertcat(ca.horzcat(inertia[4], inertia[5], inertia[6]), ca.horzcat(inertia[5], inertia[7], inertia[8]),
                    ca.horzcat(inertia[6], inertia[8], inertia[9]))
    hx = _skew(ca, h)
    return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -hx), ca.horzcat(hx, R @ Io @ R.T))


def smooth_period(K, M, k: int):
    """``tr((K^-1 M)^k)^(1/k)`` [s^2/rad^2]: >= 1/omega_min^2 of K x = omega^2 M x (the eigenvalues of
    K^-1 M, similar to the SPD L^T K^-1 L, are 1/omega_j^2), within a factor 6^(1/k)."""
    import casadi as ca

    return _matrix_power_trace(ca, ca.solve(K, M), k) ** (1.0 / k)
