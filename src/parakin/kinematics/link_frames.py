"""Every link's frame and every joint's point and axes of a description at poses, evaluated in NumPy.

The description's ``[[limbs.bodies]]`` origins and axes, its joints' points and axes and
the platform's (R, r), from :class:`parakin.mechanisms.model.MechanismModel` at the pose
(with the constrained coordinates solved): what the MJCF export
(:mod:`parakin.export.mjcf`) writes its bodies from and what ``mech.plot``
(:mod:`parakin.kinematics.view`) draws.
"""

from __future__ import annotations

import numpy as np

from parakin.formulas.backend import NUMPY
from parakin.mechanisms.model import MechanismModel

__all__ = ["frames"]


def _column_matrix(value) -> np.ndarray:
    """A 3 x 3 matrix (..., 3, 3) from a matrix expression's value (rows) or three columns."""
    return np.moveaxis(np.array(np.broadcast_arrays(*[np.asarray(x, float) for row in value for x in row])), 0, -1)


def _vec(value, n) -> np.ndarray:
    v = np.stack(np.broadcast_arrays(*[np.asarray(x, dtype=float) for x in value]), axis=-1)
    return np.array(np.broadcast_to(v.reshape(-1, 3), (n, 3)))


def frames(mech, g: np.ndarray, geometry=None) -> dict:
    """Frames of every link and the joints' points and axes at poses ``g`` (on base axes, SI).

    Parameters
    ----------
    mech : MechanismLike
    g : ndarray, shape (n, n_g)
        Poses (reachable; not checked against the joint limits).
    geometry : None, Parameters or dict, optional

    Returns
    -------
    dict
        ``'platform'``: (R (n, 3, 3), r (n, 3)); ``'limbs'``: per limb a dict with
        ``'bodies'`` (per declared body (R, p), its axes as columns and its origin) and
        ``'joints'`` (per joint (point (n, 3) or None, axes list of (n, 3))).
    """
    g = np.asarray(g, dtype=float)
    n = g.shape[0]
    geo = mech.geometry_values("frames", geometry)
    values = dict(zip(mech.parameters, geo, strict=True))
    values.update({c: g[:, k] for k, c in enumerate(mech.coordinates)})
    if mech.spec.pose.constrained:
        cc = mech.constrained_coordinates(g, geometry=dict(zip(mech.parameters, geo, strict=True)))
        values.update({c: cc[:, k] for k, c in enumerate(mech.spec.pose.constrained)})
    model = MechanismModel(mech.spec, NUMPY, values, wrenches=False)
    R = np.broadcast_to(_column_matrix(model.R).reshape(-1, 3, 3), (n, 3, 3))
    r = _vec(model.r, n)
    limbs = []
    for lm in model.limbs:
        env = lm.env
        bodies = []
        for body in lm.spec.bodies:
            p = _vec(body.origin.evaluate(env, NUMPY), n)
            if body.axes is None:
                axes = np.broadcast_to(np.eye(3), (n, 3, 3))
            elif isinstance(body.axes, tuple):
                cols = [_vec(a.evaluate(env, NUMPY), n) for a in body.axes]
                axes = np.stack(cols, axis=-1)
            else:
                axes = np.broadcast_to(_column_matrix(body.axes.evaluate(env, NUMPY)).reshape(-1, 3, 3), (n, 3, 3))
            bodies.append((np.array(axes), p))
        joints = []
        for j in lm.spec.joints:
            point = _vec(j.point.evaluate(env, NUMPY), n) if j.point is not None else None
            axes = [_vec(a.evaluate(env, NUMPY), n) for a in j.axes] or [np.broadcast_to(e, (n, 3)) for e in np.eye(3)]
            joints.append((point, axes))
        limbs.append({"bodies": bodies, "joints": joints})
    return {"platform": (np.array(R), r), "limbs": limbs}
