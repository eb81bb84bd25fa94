"""The load-dependent (geometric) stiffness of a limb: the virtual-joint method with passive joints under load.

Pashkevich, Klimchik & Chablat, "Enhanced stiffness modeling of manipulators
with passive joints", Mech. Mach. Theory 46 (2011) 662-679, whose structure this follows.
Each limb is a serial chain, base first, of its joint components and its virtual
springs: a beam's 6 virtual joints at its loaded end Y (3 translations along its
local axes, then 3 rotations about them through Y: the chain's product of
exponentials in that order), stiffness ``C_loc^-1``, inserted after the ``after``
components it moves with (beams of one link in their declared order, after the
bearing of the joint before them: its 6 virtual joints the same way on base
axes at the joint's point, compliance ``C_b``); the
actuator's spring at the actuated joint (which is otherwise locked), stiffness
``k_a`` along its unit twist.  The passive joints q are free.

Let z be the chain's variables (springs theta and passive q), ``xi_k`` their
twists at O' on base axes, (v; w), and F = (f; m about O') the wrench the
platform exerts on the limb's end, fixed on base axes at the moving O'.  The
generalized forces are ``tau_k = xi_k(z) . F(z)``; at z = 0,
``d xi_k / d z_j = [xi_j, xi_k]`` for j before k (zero otherwise) and the moving
point adds ``w_k . (v_j x f)``, so

    H_kj = d tau_k / d z_j = (w_j x v_k) . f + (w_j x w_k) . m   (j before k),
                           =  w_k . (v_j x f)                     (otherwise),

symmetric for a pure force (its work has a potential), not under a moment.
Linearizing ``K_t theta = J_t^T F``, ``J_q^T F = 0`` and ``dx = J_t dtheta +
J_q dq`` with ``A = (K_t - H_tt)^-1 = (1 - C_t H_tt)^-1 C_t``:

    [[J_t A J_t^T, J_q + J_t A H_tq], [J_q^T + H_qt A J_t^T, H_qq + H_qt A H_tq]] [dF; dq] = [dx; 0],

the limb's total stiffness ``dF = K_i dx`` the top-left block of the inverse
(the signs as this linearization gives them; tests/test_stiffness_load.py checks
them against a nonlinear equilibrium).  With F = 0 it is
``W_i (W_i^T C_i W_i)^-1 W_i^T`` (:mod:`parakin.stiffness.model`).  Assumptions
beyond the linear model's: the limb's geometry is the one at the given pose
(its joints from the inverse kinematics there), its springs carrying F (the
configuration is not iterated to the deflected one: a relative change of K of
the order of |C F| / L); no beam-column effect inside a beam (its axial force
does not change its own bending stiffness).
"""

from __future__ import annotations

import warnings

import numpy as np

from parakin.errors import LoadInstabilityWarning
from parakin.stiffness.model import LimbElastics

__all__ = ["chain", "load_hessian", "loaded_limb_stiffness", "unstable_under_load"]


def chain(le: LimbElastics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The limb's chain at O': twists Z (n, 6, N) base first, a spring mask (N,), spring compliances
    C_t (n, n_t, n_t) in the springs' order."""
    n = le.C.shape[0]
    cols, spring, blocks = [], [], []
    # 6-dof springs: a joint's bearing right after it, then the link's beams in their declared order
    six = list(zip(le.bearings, le.bearing_after, strict=True)) + list(zip(le.beams, le.after, strict=True))
    nj = le.twists.shape[-1]
    for pos in range(nj + 1):
        for (T, Cl), _ in (e for e in six if e[1] == pos):
            cols.append(np.swapaxes(T, -1, -2))  # T^T: unit twists of the spring's axes at its point, at O'
            spring += [True] * 6
            blocks.append(Cl)
        if pos == nj:
            break
        if pos == le.actuated:
            if le.actuator is not None:  # a rigid drive: the joint is locked and adds no variable
                t, c = le.actuator
                cols.append(t[:, :, None])
                spring.append(True)
                blocks.append(np.full((n, 1, 1), c))
            continue
        cols.append(le.twists[:, :, pos:pos + 1])
        spring.append(False)
    Z = np.concatenate(cols, axis=-1)
    sizes = [b.shape[-1] for b in blocks]
    Ct = np.zeros((n, sum(sizes), sum(sizes)))
    o = 0
    for b, s in zip(blocks, sizes, strict=True):
        Ct[:, o:o + s, o:o + s] = b
        o += s
    return Z, np.array(spring, dtype=bool), Ct


def load_hessian(Z: np.ndarray, F: np.ndarray) -> np.ndarray:
    """H (n, N, N): ``H[k, j] = d tau_k / d z_j`` at z = 0 for the chain's twists Z (n, 6, N) at O'
    under the wrench F (n, 6) at O' (module docstring)."""
    v, w = Z[:, :3, :], Z[:, 3:, :]
    f, m = F[:, None, :3], F[:, None, 3:]
    vt, wt = np.swapaxes(v, 1, 2), np.swapaxes(w, 1, 2)  # (n, N, 3)
    P = np.einsum("nka,nja->nkj", wt, np.cross(vt, f))  # w_k . (v_j x f)
    Q = np.einsum("nja,nka->nkj", np.cross(m, wt), wt)  # (w_j x w_k) . m = w_k . (m x w_j)
    N = Z.shape[-1]
    before = np.tri(N, N, -1, dtype=bool)  # [k, j]: j before k
    return np.where(before, np.swapaxes(P, 1, 2) + Q, P)


def loaded_limb_stiffness(le: LimbElastics, F: np.ndarray) -> np.ndarray:
    """The limb's total stiffness (n, 6, 6) at O' on base axes under its share F (n, 6) [N; N m]."""
    Z, s, Ct = chain(le)
    H = load_hessian(Z, F)
    n, nt = Ct.shape[0], Ct.shape[-1]
    Js, Jq = Z[:, :, s], Z[:, :, ~s]
    Hss, Hsq, Hqs, Hqq = H[:, s][:, :, s], H[:, s][:, :, ~s], H[:, ~s][:, :, s], H[:, ~s][:, :, ~s]
    A = np.linalg.solve(np.eye(nt) - Ct @ Hss, Ct)
    Jst = np.swapaxes(Js, 1, 2)
    top = np.concatenate([Js @ A @ Jst, Jq + Js @ A @ Hsq], axis=-1)
    bottom = np.concatenate([np.swapaxes(Jq, 1, 2) + Hqs @ A @ Jst, Hqq + Hqs @ A @ Hsq], axis=-1)
    M = np.concatenate([top, bottom], axis=-2)
    rhs = np.zeros((n, M.shape[-1], 6))
    rhs[:, :6, :] = np.eye(6)
    return np.linalg.solve(M, rhs)[:, :6, :]


def unstable_under_load(func: str, K: np.ndarray, valid: np.ndarray, g: np.ndarray, s: np.ndarray,
                        errors: str, tol: float) -> np.ndarray:
    """The loaded samples (n,) whose total stiffness ``K`` (n, 6, 6) is not positive definite, warned
    about (:class:`~parakin.errors.LoadInstabilityWarning`: the first one's pose ``g`` and smallest
    eigenvalue) and, with ``errors='mask'``, marked invalid in ``valid`` (in place) and NaN in ``K``.

    The test is the energy's: dx^T K dx > 0 for every dx, i.e. the symmetric part of K positive definite
    (the whole K for a pure force, whose K is symmetric), on the unit-scaled ``S K S`` (``s`` the diagonal
    of :func:`~parakin.stiffness.evaluate.scaling`: N/m throughout) with the tolerance ``tol`` of the
    linear model's rank test relative to its largest eigenvalue."""
    n = len(K)
    lam = np.full((n, 6), np.nan)
    if valid.any():
        S = K[valid] * s[:, None] * s[None, :]
        lam[valid] = np.linalg.eigvalsh(0.5 * (S + np.swapaxes(S, -1, -2)))
    lost = valid & ~(lam[:, 0] > tol * np.abs(lam[:, -1]))
    if lost.any():
        k = int(np.flatnonzero(lost)[0])
        many = f"; {int(lost.sum())} of {n} samples" if lost.sum() > 1 else ""
        warnings.warn(f"{func}: sample {k} (g = ({', '.join(f'{v:.6g}' for v in g[k])})): the total stiffness under "
                      f"the wrench is not positive definite (smallest eigenvalue of its symmetric part, rotations "
                      f"scaled by L = {1 / s[3]:.4g} m: {lam[k, 0]:.4g} N/m): the load exceeds what the limbs hold "
                      f"stably (a buckling-like loss of stability){many}"
                      + ("; masked (NaN)" if errors == "mask" else ""), LoadInstabilityWarning, stacklevel=3)
        if errors == "mask":
            valid &= ~lost
            K[lost] = np.nan
    return lost
