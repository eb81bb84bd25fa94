"""K, deflections and natural frequencies of a mechanism at a batch of poses (NumPy, chunked).

The helpers of :class:`~parakin.stiffness.methods.StiffnessMethods`: they take a
:class:`~parakin.core.protocol.MechanismLike`, check reach and joint limits through
the generated inverse kinematics, evaluate the description's screws and points
(:class:`parakin.mechanisms.model.MechanismModel`) and the limbs' compliance
(:mod:`parakin.stiffness.model`) in chunks of :data:`CHUNK` poses (a bounded
working set: about 30 (6 x 6) arrays per limb and pose), and decide which
samples are singular: K (scaled to N/m by the characteristic length L) with an
eigenvalue below :data:`RANK_TOL` times its largest has lost rank (an actuation
or constraint singularity, or a limb's wrenches dependent).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from parakin.core.validity import check_options
from parakin.errors import SingularConfigurationError
from parakin.inputs import flat_batch
from parakin.stiffness.compliance import compliance_values
from parakin.stiffness.load_term import loaded_limb_stiffness
from parakin.stiffness.model import limb_elastics

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["CHUNK", "RANK_TOL", "elastics", "stiffness_flat", "loaded_stiffness_flat", "scaling", "pose_values"]

CHUNK = 4096  # poses per chunk: ~30 arrays of 288 B per limb and pose, a few MB in all
RANK_TOL = 1e-12  # far above rounding (1e-16 x the eigenvalue spread), far below a real stiffness ratio


def scaling(L: float) -> np.ndarray:
    """diag(1, 1, 1, 1/L, 1/L, 1/L): S K S has units N/m throughout (rotations as arcs of length L)."""
    return np.array([1.0, 1.0, 1.0, 1.0 / L, 1.0 / L, 1.0 / L])


def pose_values(mech: MechanismLike, g: np.ndarray, geo: dict) -> dict:
    """The description's names at poses g (n, n_g): parameters, coordinates, constrained coordinates."""
    values = dict(geo)
    values.update({c: g[:, k] for k, c in enumerate(mech.coordinates)})
    if mech.spec.pose.constrained:
        cc = mech.constrained_coordinates(g, geometry=geo)
        values.update({c: cc[:, k] for k, c in enumerate(mech.spec.pose.constrained)})
    return values


def elastics(mech: MechanismLike, func: str, g: Any, geometry: Any, compliance: Any, backend: str, errors: str,
             limits: Any) -> tuple[tuple[int, ...], np.ndarray, np.ndarray, list]:
    """The limbs' elastics at every valid pose of ``g``.

    Returns
    -------
    batch : tuple of int
    flat : ndarray, shape (n, n_g)
        The poses (invalid ones replaced by the home pose, so that every chunk computes).
    valid : ndarray of bool, shape (n,)
        Reachable, inside the limits (``errors='mask'``; with ``'raise'`` all True or raised).
    limbs : list of list of LimbElastics
        Per chunk, per limb.
    """
    check_options(func, backend, errors, 0.0)  # (named after the public function, not its helpers)
    geo = dict(zip(mech.parameters, mech.geometry_values(func, geometry), strict=True))
    values = compliance_values(mech.spec, geo, compliance, where=func)
    batch, flat = flat_batch(func, {"g": (g, len(mech.coordinates))})
    poses = flat["g"]
    ik = mech.inverse_kinematics(poses, geometry=geo, backend=backend, errors=errors, limits=limits)
    valid = np.asarray(ik.valid, dtype=bool) if errors == "mask" else np.ones(len(poses), dtype=bool)
    if not valid.all():
        poses = poses.copy()
        poses[~valid] = mech.home_pose
    chunks = [limb_elastics(mech.spec, pose_values(mech, poses[s:s + CHUNK], geo), len(poses[s:s + CHUNK]), values, func)
              for s in range(0, len(poses), CHUNK)]
    return batch, poses, valid, chunks


def stiffness_flat(mech: MechanismLike, func: str, chunks: list, valid: np.ndarray, geo: tuple, errors: str
                   ) -> np.ndarray:
    """K (n, 6, 6) [N/m, N, N m/rad] from the chunks, symmetrized; singular samples raise or are
    marked invalid in ``valid`` (in place) and NaN."""
    K = np.concatenate([sum(lb.K for lb in limbs) for limbs in chunks]) if chunks else np.zeros((0, 6, 6))
    K = 0.5 * (K + np.swapaxes(K, -1, -2))  # rounding only: each K_i is symmetric in exact arithmetic
    s = scaling(mech.characteristic_length(geo))
    ev = np.linalg.eigvalsh(K * s[:, None] * s[None, :])
    singular = ~(ev[:, 0] > RANK_TOL * np.abs(ev[:, -1])) & valid
    if singular.any():
        if errors == "raise":
            k = int(np.flatnonzero(singular)[0])
            raise SingularConfigurationError(
                f"{func}: sample {k}: the stiffness has lost rank (smallest/largest eigenvalue of the unit-scaled "
                f"K {ev[k, 0] / ev[k, -1]:.2e} < {RANK_TOL:g}): an actuation or constraint singularity, the "
                "platform moves with no elastic resistance", samples=np.flatnonzero(singular))
        valid &= ~singular
    K[~valid] = np.nan
    return K


def loaded_stiffness_flat(chunks: list, K: np.ndarray, valid: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """The total stiffness (n, 6, 6) under the external wrench (n, 6) at O' [N; N m]: per limb the
    load term (:mod:`parakin.stiffness.load_term`) under its share F_i = K_i K^-1 w of the linear
    model's equilibrium; ``K`` the linear stiffness (NaN where not ``valid``, kept NaN there)."""
    out = np.full_like(K, np.nan)
    s = 0
    for limbs in chunks:
        n = limbs[0].K.shape[0]
        ok = valid[s:s + n]
        if ok.any():
            dx = np.linalg.solve(K[s:s + n][ok], wrench[s:s + n][ok][..., None])  # (m, 6, 1)
            out[s:s + n][ok] = sum(loaded_limb_stiffness(_rows(lb, ok), (lb.K[ok] @ dx)[..., 0]) for lb in limbs)
        s += n
    return out


def _rows(lb, ok: np.ndarray):
    """The limb's elastics at the samples ``ok`` only."""
    act = None if lb.actuator is None else (lb.actuator[0][ok], lb.actuator[1])
    return replace(lb, C=lb.C[ok], W=lb.W[ok], K=lb.K[ok], beams=[(T[ok], Cl[ok]) for T, Cl in lb.beams],
                   actuator=act, twists=lb.twists[ok])
