"""The limbs' bodies' inertia reflected to the platform (``natural_frequencies(..., limbs=True)``).

Model: for a small platform displacement dx (at O', base axes) each limb moves as the rigid
chain of its generalized twists, ``theta_i = J_i^-1 dx`` (Eq. 4: the joint displacements, then
the restriction-twist ones); a body that moves with the first k joint components has the
displacement ``sum_{l<k} $_l theta_l``, the same kinematics as the rigid-body dynamics
(``derive/dynamics.py``).  The restriction components, the limb's elastic give along its
constraint wrenches, move no body (the deformation is lumped at the platform end).  So for
the platform's allowed motions the reflected inertia is exact, and along the constrained
directions it is the bodies' share carried by the joints alone.  Body i's spatial inertia
M_b at O' on base axes gives ``M_limbs = sum_b B_b^T M_b B_b`` with ``B_b`` the map dx ->
body displacement.
"""

from __future__ import annotations

import numpy as np

from parakin.dynamics.inertia import body_inertia
from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY
from parakin.mechanisms.model import MechanismModel
from parakin.stiffness.model import skew

__all__ = ["spatial_inertia", "limb_mass_matrix"]


def spatial_inertia(mass: float, c: np.ndarray, I: np.ndarray) -> np.ndarray:
    """(n, 6, 6) [kg, kg m, kg m^2] of a body for twists (v at O'; w), base axes: c (n, 3) the
    centre of mass from O', I (n, 3, 3) the inertia about it."""
    cx = skew(c)
    M = np.zeros(c.shape[:-1] + (6, 6))
    M[..., :3, :3] = mass * np.eye(3)
    M[..., :3, 3:] = -mass * cx
    M[..., 3:, :3] = mass * cx
    M[..., 3:, 3:] = I - mass * cx @ cx
    return M


def _frame(axes, env, n: int) -> np.ndarray:
    if axes is None:
        return np.broadcast_to(np.eye(3), (n, 3, 3))
    if isinstance(axes, tuple):
        cols = [np.broadcast_to(NUMPY.join(a.evaluate(env, NUMPY)), (n, 3)) for a in axes]
        return np.stack(cols, axis=-1)
    M = axes.evaluate(env, NUMPY)
    return np.stack([np.broadcast_to(NUMPY.join(row), (n, 3)) for row in M], axis=-2)


def limb_mass_matrix(spec, values: dict, n: int, pi: np.ndarray) -> np.ndarray:
    """M_limbs (n, 6, 6): the limbs' bodies reflected to (dr; dphi) at O' (``pi``: the stacked
    inertial parameters of :attr:`MechanismSpec.bodies`, the platform first)."""
    model = MechanismModel(spec, NUMPY, values)
    origin = np.broadcast_to(NUMPY.join(model.r), (n, 3))
    out = np.zeros((n, 6, 6))
    k = 1  # index of the body in spec.bodies (0: the platform)
    for lm in model.limbs:
        back = sf.scale(-1, lm.ref_offset)
        gen = [np.broadcast_to(NUMPY.join(sf.move_twist(t, back)), (n, 6)) for t in lm.generalized]
        rows = [np.broadcast_to(NUMPY.join(sf.move_wrench(w, back)), (n, 6)) / np.reshape(lm.norms[j], (-1, 1))
                for j, w in enumerate(lm.adj)]
        Jinv = np.stack(rows, axis=-2)  # (n, 6, 6): theta = J_i^-1 dx
        for body in lm.spec.bodies:
            mass, com, Ic = body_inertia(pi[10 * k:10 * k + 10])
            k += 1
            if mass == 0:
                continue
            Rb = _frame(body.axes, lm.env, n)
            o = np.broadcast_to(NUMPY.join(body.origin.evaluate(lm.env, NUMPY)), (n, 3))
            c = o + Rb @ com - origin
            Mb = spatial_inertia(mass, c, Rb @ Ic @ np.swapaxes(Rb, -1, -2))
            T = np.stack(gen[:body.count], axis=-1)  # (n, 6, count): the body's joint twists at O'
            B = T @ Jinv[:, :body.count, :]
            out += np.swapaxes(B, -1, -2) @ Mb @ B
    return out
