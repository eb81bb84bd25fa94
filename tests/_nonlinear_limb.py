"""An oracle for the load term: the nonlinear static equilibrium of one limb under a finite wrench.

The limb as the exact product of exponentials of its chain (joint components,
a beam's end as 6 virtual joints: 3 translations along its local axes then 3
rotations about them, a joint's bearing the same on base axes at its point, the
actuator's spring at its joint), origin at O', the
springs preloaded so that the undeformed chain (z = 0) is in equilibrium under
the limb's share F0 (the configuration the code evaluates K at).  For a small
prescribed platform displacement (dr; dphi) the unknowns are the chain's
variables z and the wrench F (f; m about the moving O', base axes) on the limb's
end; the equations: the pose closes, each spring's force K_t (z_t - z_t0) equals
its generalized force ``xi_k(z) . F`` (``xi_k(z) = Ad(e^{xi_1 z_1} ...
e^{xi_{k-1} z_{k-1}}) xi_k``, F moved to the base origin), and each passive joint's
generalized force is zero.  Solved by a CasADi Newton rootfinder; central
differences of F over the displacement give the limb's total stiffness.  Nothing
here uses Lie brackets or the code's block formula.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _exp(xi, z):
    """(R, p) of exp(xi z) for a twist (v; w) at the origin: w unit (a screw) or zero (a translation)."""
    v, w = xi[:3], xi[3:]
    if np.linalg.norm(w) < 1e-12:
        return ca.DM.eye(3), ca.DM(v) * z
    W = ca.skew(ca.DM(w))
    R = ca.DM.eye(3) + ca.sin(z) * W + (1 - ca.cos(z)) * (W @ W)
    h = float(np.dot(w, v))
    p = (ca.DM.eye(3) - R) @ ca.cross(ca.DM(w), ca.DM(v)) + ca.DM(w) * h * z
    return R, p


def _elements(le, i):
    """Pose i's chain: [(twist (6,), stiffness block or None)] base first, a beam after the ``after``
    components it moves with, the actuator's spring at the actuated component."""
    out = []
    nj = le.twists.shape[-1]
    six = list(zip(le.bearings, le.bearing_after)) + list(zip(le.beams, le.after))  # a joint's bearing first
    for pos in range(nj + 1):
        for (T, Cl), after in six:
            if after == pos:
                keep = np.flatnonzero(np.diag(Cl[i]) > 0)  # a bearing rigid in rotation: no rotations
                Kb = np.linalg.inv(Cl[i][np.ix_(keep, keep)])
                out += [(T[i][k], Kb if n == 0 else None) for n, k in enumerate(keep)]  # rows of T: columns of T^T
        if pos == nj:
            break
        if pos == le.actuated:
            if le.actuator is not None:
                out.append((le.actuator[0][i], np.array([[1.0 / le.actuator[1]]])))
            continue
        t = le.twists[i, :, pos]
        wn = np.linalg.norm(t[3:])
        out.append((t / wn if wn > 1e-12 else t / np.linalg.norm(t[:3]), None))
    return out


def _residual(elements, F0, kscale):
    """The CasADi function (z, F, target p, target R) -> residual, its variable count, the springs."""
    N = len(elements)
    z, F = ca.SX.sym("z", N), ca.SX.sym("F", 6)
    pt, Rt = ca.SX.sym("pt", 3), ca.SX.sym("Rt", 3, 3)
    R, p = ca.SX.eye(3), ca.SX.zeros(3)
    taus = []
    for k, (xi, _) in enumerate(elements):
        v, w = ca.DM(xi[:3]), ca.DM(xi[3:])
        taus.append((R @ v + ca.cross(p, R @ w), R @ w))  # Ad(g_1..k-1) xi_k: its spatial twist now
        Rk, pk = _exp(xi, z[k])
        R, p = R @ Rk, R @ pk + p
    f, m0 = F[:3], F[3:] + ca.cross(p, F[:3])  # the wrench at the moving O' moved to the origin
    tau = ca.vertcat(*[ca.dot(vs, f) + ca.dot(ws, m0) for vs, ws in taus])
    J0 = np.stack([xi for xi, _ in elements], axis=-1)
    eqs, k = [], 0
    while k < N:
        xi, Kb = elements[k]
        if Kb is None:
            eqs.append(tau[k] / kscale)  # a passive joint: no generalized force
            k += 1
            continue
        s = Kb.shape[0]
        zt0 = -np.linalg.solve(Kb, J0[:, k:k + s].T @ F0)  # the preload: z = 0 in equilibrium under F0
        eqs.append((ca.DM(Kb) @ (z[k:k + s] - ca.DM(zt0)) - tau[k:k + s]) / kscale)
        k += s
    E = R @ Rt.T
    eqs += [p - pt, 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])]
    x = ca.vertcat(z, F)
    return ca.Function("res", [x, ca.vertcat(pt, ca.reshape(Rt, 9, 1))], [ca.vertcat(*eqs)]), N


def limb_stiffness(le, i: int, F0: np.ndarray, h: float = 1e-6, kscale: float = 1e7) -> np.ndarray:
    """The limb's total stiffness (6, 6) at pose i under its share F0 (6,): central differences of
    the equilibrium wrench over displacements h [m or rad] of the platform at O'."""
    res, N = _residual(_elements(le, i), np.asarray(F0, float), kscale)
    solve = ca.rootfinder("eq", "newton", res, {"abstol": 1e-13, "max_iter": 30, "error_on_fail": True})
    x0 = np.concatenate([np.zeros(N), F0])
    K = np.zeros((6, 6))
    for c in range(6):
        Fs = []
        for sgn in (1.0, -1.0):
            pt, phi = np.zeros(3), np.zeros(3)
            (pt if c < 3 else phi)[c % 3] = sgn * h
            Rt = _rodrigues(phi)
            x = np.asarray(solve(x0, np.concatenate([pt, Rt.reshape(-1, order="F")]))).ravel()
            Fs.append(x[N:])
        K[:, c] = (Fs[0] - Fs[1]) / (2 * h)
    return K


def _rodrigues(phi: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(phi)
    if a == 0:
        return np.eye(3)
    W = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]) / a
    return np.eye(3) + np.sin(a) * W + (1 - np.cos(a)) * W @ W
