"""The platform's stiffness K in CasADi SX for the design objectives (exact gradients in the geometry).

:mod:`parakin.stiffness.model` computes K with NumPy arrays (``np.linalg``, batched
(n, 6, 6) stacks), so it cannot run on CasADi symbols as it is; its screws and points do
(:class:`parakin.mechanisms.model.MechanismModel` is written on the backend module), so this
module restates the same model on the CasADi backend, per sample, with the pose ``g`` and the
``geometry`` symbolic:

* ``K_i = W_i (W_i^T C_i W_i)^-1 W_i^T``, ``K = sum_i K_i`` at O' on base axes, by
  :func:`parakin.mechanisms.compliance.limb_stiffness` (the formulas of
  :mod:`parakin.formulas.stiffness`, which the generated ``stiffness`` evaluator is derived
  from too): per limb ``W_i^T C_i W_i`` from the beams' strain coordinates (a round section
  needs no section frame), the bearings and the drive, then an LDL^T factorization.

The compliance values (moduli, sections, springs) are the description's evaluated at the
design's starting geometry: they are numbers, not functions of the decision variables (a
decision variable that a compliance expression uses is refused, by name).  The beams' ends,
axes and the wrenches follow the geometry exactly.  ``tests/test_design_objectives.py``
checks K against :meth:`Mechanism.stiffness` (NumPy) to 1e-10 relative.
"""

from __future__ import annotations

from parakin.formulas.backend import backend_of
from parakin.mechanisms.compliance import limb_stiffness
from parakin.mechanisms.model import MechanismModel
from parakin.stiffness.compliance import compliance_values
from parakin.stiffness.generated import layout_value

__all__ = ["compliance_parameters", "platform_mass_sx", "smooth_compliance", "smooth_period",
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


def stiffness_sx(mech, g, geometry, constrained, start: dict):
    """K (6 x 6 SX) at O' on base axes at the pose ``g`` (SX) and ``geometry`` (SX, the parameters' order).

    Parameters
    ----------
    mech : Mechanism
    g, geometry, constrained : casadi.SX columns
        The pose, the parameters [m or rad], the constrained coordinates (the generated ``pose``'s).
    start : dict
        The starting geometry's values [m or rad]: the compliance values are evaluated there.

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
    K = ca.SX.zeros(6, 6)
    lvs = compliance_values(mech.spec, start, None, where="design")
    for lm, lv in zip(model.limbs, lvs, strict=True):
        Ki = limb_stiffness(be, lm, lambda what, k, q, lv=lv: layout_value(lv, what, k, q), model.r, "K")
        for r in range(6):
            for c in range(6):
                K[r, c] += Ki[(min(r, c), max(r, c))]
    return K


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
