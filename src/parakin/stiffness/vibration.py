"""From K: deflections, scalar measures, and the platform's natural frequencies on the elastic limbs.

All on base axes at O' (a deflection on the platform's axes with ``axes='tool'``):
displacements (dr; dphi) [m; rad], wrenches (f; m) [N; N m].
"""

from __future__ import annotations

import numpy as np

from parakin.dynamics.inertia import body_inertia, inertial_parameters
from parakin.inputs import flat_batch
from parakin.results import Masked
from parakin.stiffness.model import skew

__all__ = ["deflection", "measures", "platform_mass_matrix", "frequencies"]


def _platform_point(func: str, point, R: np.ndarray) -> np.ndarray:
    """d = R p (n, 3) [m]: a platform point from O' on base axes (0 without ``point``)."""
    if point is None:
        return np.zeros(R.shape[:-1])
    _, flat = flat_batch(func, {"point": (point, 3)})
    p = flat["point"]
    if len(p) not in (1, len(R)):
        raise ValueError(f"{func}: point has {len(p)} samples, the poses {len(R)} (one point, or one per pose)")
    return np.einsum("nij,nj->ni", R, np.broadcast_to(p, (len(R), 3)))


def deflection(func: str, batch: tuple, K: np.ndarray, R: np.ndarray, valid: np.ndarray, wrench, point, axes: str,
               errors: str):
    """dx (batch, 6): K dx_O' = w_O' with the wrench moved to O', then dx moved to the point."""
    if axes not in ("base", "tool"):
        raise ValueError(f"{func}: axes must be 'base' or 'tool', got {axes!r}")
    n = len(K)
    _, flat = flat_batch(func, {"wrench": (wrench, 6)})
    w = flat["wrench"]
    if len(w) not in (1, n):
        raise ValueError(f"{func}: wrench has {len(w)} samples, the poses {n} (one wrench, or one per pose)")
    w = np.array(np.broadcast_to(w, (n, 6)))
    if axes == "tool":  # components on the platform's axes R -> base axes
        w = np.concatenate([np.einsum("nij,nj->ni", R, w[:, :3]), np.einsum("nij,nj->ni", R, w[:, 3:])], -1)
    d = _platform_point(func, point, R)
    w[:, 3:] += np.cross(d, w[:, :3])  # the moment about O' of the force through the point
    dx = np.full((n, 6), np.nan)
    dx[valid] = np.linalg.solve(K[valid], w[valid][..., None])[..., 0]
    dx[:, :3] += np.cross(dx[:, 3:], d)  # the point moves with the platform: dr_p = dr + dphi x d
    if axes == "tool":
        dx = np.concatenate([np.einsum("nji,nj->ni", R, dx[:, :3]), np.einsum("nji,nj->ni", R, dx[:, 3:])], -1)
    dx = dx.reshape(batch + (6,))
    return Masked(dx, valid.reshape(batch)) if errors == "mask" else dx


def _compliance_at(K: np.ndarray, valid: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The compliance (n, 6, 6) at the platform point O' + d: C' = A C A^T with A moving twists."""
    C = np.full_like(K, np.nan)
    C[valid] = np.linalg.inv(K[valid])
    A = np.tile(np.eye(6), (len(K), 1, 1))
    A[:, :3, 3:] = -skew(d)  # v_p = v + dphi x d = v - [d]x dphi
    return A @ C @ np.swapaxes(A, -1, -2)


def measures(func: str, K: np.ndarray, R: np.ndarray, valid: np.ndarray, point) -> dict:
    """Scalar measures (n,) at the point: smallest translational and rotational stiffness, along
    and across the tool axis (the platform's z)."""
    C = _compliance_at(K, valid, _platform_point(func, point, R))
    Ct, Cr = C[:, :3, :3], C[:, 3:, 3:]
    out = {"min_translational": np.full(len(K), np.nan), "min_rotational": np.full(len(K), np.nan),
           "tool_axial": np.full(len(K), np.nan), "tool_lateral": np.full(len(K), np.nan)}
    v = valid
    out["min_translational"][v] = 1.0 / np.linalg.eigvalsh(Ct[v])[:, -1]
    out["min_rotational"][v] = 1.0 / np.linalg.eigvalsh(Cr[v])[:, -1]
    a = R[:, :, 2]
    out["tool_axial"][v] = 1.0 / np.einsum("ni,nij,nj->n", a, Ct, a)[v]
    across = R[:, :, :2]  # the platform's x and y: the plane normal to the tool axis
    out["tool_lateral"][v] = 1.0 / np.linalg.eigvalsh(np.swapaxes(across, -1, -2) @ Ct @ across)[v][:, -1]
    return out


def platform_mass_matrix(spec, geo: dict, inertia, R: np.ndarray) -> np.ndarray:
    """M (n, 6, 6) [kg, kg m, kg m^2]: the platform's spatial inertia at O' on base axes for (dr; dphi)."""
    if spec.platform is None:
        raise ValueError(f"{spec.name}: natural_frequencies needs the platform's inertia ([platform] in the "
                         "description)")
    m, com, Ic = body_inertia(inertial_parameters(spec, geo, inertia)[:10])
    if not m > 0:
        raise ValueError(f"{spec.name}: natural_frequencies needs a platform of positive mass (got {m} kg)")
    c = R @ com
    cx = skew(c)
    M = np.zeros(R.shape[:-2] + (6, 6))
    M[:, :3, :3] = m * np.eye(3)
    M[:, :3, 3:] = -m * cx
    M[:, 3:, :3] = m * cx
    M[:, 3:, 3:] = R @ Ic @ np.swapaxes(R, -1, -2) - m * cx @ cx
    return M


def frequencies(K: np.ndarray, M: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """f (n, 6) [Hz] ascending and mass-normalized modes (n, 6, 6) of K x = w^2 M x (Cholesky of M)."""
    n = len(K)
    f, X = np.full((n, 6), np.nan), np.full((n, 6, 6), np.nan)
    if not valid.any():
        return f, X
    Lc = np.linalg.cholesky(M[valid])
    Li = np.linalg.inv(Lc)
    lam, Y = np.linalg.eigh(Li @ K[valid] @ np.swapaxes(Li, -1, -2))
    f[valid] = np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)
    X[valid] = np.swapaxes(Li, -1, -2) @ Y
    return f, X
