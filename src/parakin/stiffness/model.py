"""The elastostatic model: each limb a serial chain of Euler-Bernoulli beams and joint springs.

Matrix structural analysis of a serial limb (Przemieniecki, Theory of Matrix
Structural Analysis, 1968, Ch. 5; for parallel manipulators Pashkevich,
Chablat & Wenger, Mech. Mach. Theory 44 (2009) 966-982, whose passive
joints are projected out the same way).  Assumptions: small deformations
(linear elasticity about the pose), massless limbs loaded only at their ends,
straight prismatic Euler-Bernoulli beams (no shear deformation), rigid base
and platform, ideal passive joints (no friction, no clearance) unless a bearing
is declared, an actuated joint as a linear spring along (about) its axis.

* Every section of a serial limb carries the whole wrench w (f; m at O', base
  axes) the limb exerts on the platform, so the compliances add: a beam from
  X to Y, clamped at X and loaded at Y, has on its local axes (x from X to Y)
  the cantilever compliance ``C_loc`` (axial L/(EA), torsion L/(GJ), bending
  L^3/(3EI), L^2/(2EI), L/(EI)); the wrench at Y on its axes is ``T w`` with
  ``T = [[R^T, 0], [-R^T [d]x, R^T]]`` (d = Y - O') and its end twist, referred
  to O', is ``T^T (u; theta)``: ``C_beam = T^T C_loc T``.  The actuator adds
  ``t_a t_a^T / k_a`` (t_a its unit joint twist at O'; springs in series add
  their compliances); a passive joint's bearing adds ``T_b^T C_b T_b``, C_b =
  diag(1/k_t, 1/k_r) at the joint's point on base axes (its components along the
  joint's free motion are idle: W_i is reciprocal to it).  ``C_i`` is the sum: the platform's small displacement
  (dr; dphi) [m; rad] at O' produced by w if every passive joint were locked.
* A passive joint moves freely: the limb transmits only wrenches w = W_i lam
  reciprocal to its passive joint twists, W_i (6 x m_i) its actuation and
  constraint wrenches (its rows of J, Eq. 6).  The platform's displacement is
  dx = C_i w + (passive twists) dq, so W_i^T dx = W_i^T C_i W_i lam and
  ``K_i = W_i (W_i^T C_i W_i)^-1 W_i^T`` (rank m_i: a free direction has
  stiffness 0, never a large number); ``K = sum_i K_i`` maps (dr; dphi) to the
  wrench (f; m about O') [N; N m] that holds it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY
from parakin.mechanisms.expr import ExprError
from parakin.mechanisms.model import MechanismModel
from parakin.stiffness.compliance import ComplianceError, LimbValues

__all__ = ["LimbElastics", "cantilever_compliance", "wrench_transform", "limb_elastics", "skew"]

_ALONG = 1e-6  # a section axis within 1e-6 rad of the beam: no plane for the section (a typo)
_SHORT = 1e-9  # a beam shorter than 1 nm (of a machine of metres) is a zero-length beam


@dataclass
class LimbElastics:
    """One limb at n poses: ``C`` (n, 6, 6) [m/N, ...] its compliance at O' with the passive joints
    locked, ``W`` (n, 6, m) the wrenches it can transmit (columns at O'), ``K`` (n, 6, 6) its
    stiffness; ``beams``: per beam (T (n, 6, 6), C_loc (n, 6, 6)); ``actuator``: (t_a (n, 6),
    1/k_a) or None; for the load term (:mod:`parakin.stiffness.load_term`): ``twists`` (n, 6, n_j)
    the joint components' twists at O', base first, ``actuated`` the actuated component's index,
    ``after`` per beam the number of components it moves with; ``bearings``: per passive joint's
    bearing (T (n, 6, 6) at its point on base axes, C_b (n, 6, 6)) and ``bearing_after`` the
    components up to and including its joint."""

    name: str
    C: np.ndarray
    W: np.ndarray
    K: np.ndarray
    beams: list
    actuator: tuple | None
    twists: np.ndarray | None = None
    actuated: int | None = None
    after: tuple = ()
    bearings: list = field(default_factory=list)
    bearing_after: tuple = ()


def skew(d: np.ndarray) -> np.ndarray:
    """[d]x (..., 3, 3) with [d]x v = d x v."""
    z = np.zeros(d.shape[:-1])
    return np.stack([np.stack([z, -d[..., 2], d[..., 1]], -1), np.stack([d[..., 2], z, -d[..., 0]], -1),
                     np.stack([-d[..., 1], d[..., 0], z], -1)], -2)


def cantilever_compliance(L, E, G, A, Iy, Iz, J) -> np.ndarray:
    """Tip compliance (..., 6, 6) of a cantilever on its local axes: tip wrench (f; m) -> tip (u; theta).

    x along the beam; Iy for bending about y (deflection along z).  Euler-Bernoulli
    (Timoshenko & Gere, Mechanics of Materials, cantilever tables).
    """
    L = np.asarray(L, dtype=float)
    C = np.zeros(L.shape + (6, 6))
    C[..., 0, 0] = L / (E * A)
    C[..., 3, 3] = L / (G * J)
    C[..., 1, 1] = L**3 / (3 * E * Iz)
    C[..., 1, 5] = C[..., 5, 1] = L**2 / (2 * E * Iz)
    C[..., 5, 5] = L / (E * Iz)
    C[..., 2, 2] = L**3 / (3 * E * Iy)
    C[..., 2, 4] = C[..., 4, 2] = -(L**2) / (2 * E * Iy)
    C[..., 4, 4] = L / (E * Iy)
    return C


def wrench_transform(R: np.ndarray, d: np.ndarray) -> np.ndarray:
    """T (..., 6, 6): a wrench (f; m about O') on base axes -> the same wrench at the point O' + d on
    the axes R (columns): ``(R^T f; R^T (m - d x f))``."""
    Rt = np.swapaxes(R, -1, -2)
    T = np.zeros(R.shape[:-2] + (6, 6))
    T[..., :3, :3] = Rt
    T[..., 3:, 3:] = Rt
    T[..., 3:, :3] = -Rt @ skew(d)
    return T


def _vec(v, n: int) -> np.ndarray:
    return np.broadcast_to(NUMPY.join(v), (n, 3)).astype(float)


def _frame(ex: np.ndarray, axis: np.ndarray | None, where: str) -> np.ndarray:
    """Beam axes (n, 3, 3), columns x (along), y (the section's axis projected), z = x cross y."""
    if axis is None:  # a round section: any y normal to the beam (the least aligned base axis)
        axis = np.eye(3)[np.argmin(np.abs(ex), axis=-1)]
    y = axis - np.sum(axis * ex, -1, keepdims=True) * ex
    ny = np.linalg.norm(y, axis=-1)
    bad = ny <= _ALONG * np.linalg.norm(axis, axis=-1)
    if bad.any():
        raise ComplianceError(f"{where}: the section's axis is along the beam (give one across it)")
    y = y / ny[:, None]
    return np.stack([ex, y, np.cross(ex, y)], axis=-1)


def _beam_terms(limb, lv: LimbValues, origin: np.ndarray, n: int, where: str) -> list:
    out = []
    for beam in lv.beams:
        b = beam.spec
        w = f"{where}: beam {b.name!r}"
        try:
            X, Y = (_vec(e.evaluate(limb.env, NUMPY), n) for e in (b.start, b.end))
            axis = _vec(b.axis.evaluate(limb.env, NUMPY), n) if b.axis is not None else None
        except ExprError as exc:
            raise ComplianceError(f"{w}: {exc}") from None
        L = np.linalg.norm(Y - X, axis=-1)
        if (L <= _SHORT).any():
            raise ComplianceError(f"{w}: zero length (its ends from and to coincide)")
        R = _frame((Y - X) / L[:, None], axis, w)
        out.append((wrench_transform(R, Y - origin), cantilever_compliance(L, beam.E, beam.G, beam.A, beam.Iy,
                                                                           beam.Iz, beam.J)))
    return out


def _bearing_terms(limb, lv: LimbValues, origin: np.ndarray, n: int, where: str) -> list:
    """Per bearing (T, C_b): a spring at the joint's point p, C_b = diag(c_t 1, c_r 1) on base axes
    moved to O' by T (the joint's own motion, in series, takes the components along it)."""
    out = []
    for b in lv.bearings:
        try:
            p = _vec(limb.spec.joints[b.spec.joint].point.evaluate(limb.env, NUMPY), n)
        except ExprError as exc:
            raise ComplianceError(f"{where}: bearing of joint {b.spec.joint + 1}: {exc}") from None
        Cb = np.zeros((n, 6, 6))
        Cb[:, :3, :3] = b.translation * np.eye(3)
        Cb[:, 3:, 3:] = b.rotation * np.eye(3)
        out.append((wrench_transform(np.broadcast_to(np.eye(3), (n, 3, 3)), p - origin), Cb))
    return out


def _actuator_twist(lm, back, n: int) -> np.ndarray:
    """The actuated joint's unit twist at O' (n, 6): a unit direction (P) or unit axis (R, H)."""
    t = np.broadcast_to(NUMPY.join(sf.move_twist(lm.twists[lm.actuated], back)), (n, 6))
    unit = np.linalg.norm(t[:, :3] if lm.spec.actuated_type == "P" else t[:, 3:], axis=-1)
    return t / unit[:, None]


def limb_elastics(spec, values: dict, n: int, limbs: tuple[LimbValues, ...], where: str) -> list[LimbElastics]:
    """Each limb's C, W and K at n poses (``values``: parameter and (n,) coordinate values)."""
    model = MechanismModel(spec, NUMPY, values)
    origin = _vec(model.r, n)
    out = []
    for lm, lv in zip(model.limbs, limbs, strict=True):
        back = sf.scale(-1, lm.ref_offset)
        wr = [NUMPY.join(sf.move_wrench(lm.adj[j], back)) for j in
              ([lm.actuated] if lm.actuated is not None else []) + list(range(lm.n, 6))]
        W = np.stack([np.broadcast_to(w, (n, 6)) for w in wr], axis=-1)
        beams = _beam_terms(lm, lv, origin, n, f"{where}: {lm.spec.name}")
        C = sum((np.swapaxes(T, -1, -2) @ Cl @ T for T, Cl in beams), np.zeros((n, 6, 6)))
        bearings = _bearing_terms(lm, lv, origin, n, f"{where}: {lm.spec.name}")
        C = C + sum((np.swapaxes(T, -1, -2) @ Cb @ T for T, Cb in bearings), np.zeros((n, 6, 6)))
        act = None
        if lm.actuated is not None and lv.actuator_compliance > 0:
            t = _actuator_twist(lm, back, n)
            act = (t, lv.actuator_compliance)
            C = C + lv.actuator_compliance * t[:, :, None] * t[:, None, :]
        tw = np.stack([np.broadcast_to(NUMPY.join(sf.move_twist(t, back)), (n, 6)) for t in lm.twists], axis=-1)
        out.append(LimbElastics(lm.spec.name, C, W, _project(C, W, lm.spec.name, where), beams, act, tw,
                                lm.actuated, tuple(b.spec.count for b in lv.beams), bearings,
                                tuple(b.spec.count for b in lv.bearings)))
    return out


def _project(C: np.ndarray, W: np.ndarray, name: str, where: str) -> np.ndarray:
    """K_i = W (W^T C W)^-1 W^T; refuses a limb rigid along a wrench it transmits (no finite K)."""
    Wt = np.swapaxes(W, -1, -2)
    M = Wt @ C @ W
    # unit-free test: M's eigenvalues against the product of W's and C's scales
    scale = np.linalg.norm(W, axis=(-2, -1)) ** 2 * np.linalg.norm(C, axis=(-2, -1))
    ev = np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))
    rigid = ~(ev[..., 0] > 1e-12 * scale)
    if rigid.any():
        raise ComplianceError(f"{where}: {name}: no compliance along a wrench it transmits (declare its "
                              "actuator's stiffness and its beams in [limbs.compliance], or compliance=)")
    return W @ np.linalg.solve(M, Wt)
