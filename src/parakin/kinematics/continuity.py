"""A warm-started pose continuous with its start.

Forward kinematics reports the pose in the description's canonical chart
(``pose.canonical``: the 3-PRS's psi in (-pi, pi], theta >= 0).  A control loop
or a simulation that warm-starts Newton from the last pose wants the same pose
in the chart of its start instead: psi running from 0 to 2 pi is then 2 pi at
the end, not 0, and an error against a set point is not off by 2 pi.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from parakin.formulas.backend import NUMPY

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["continuous_with", "StartChart"]

_TWO_PI = 2.0 * np.pi


def _unwrapped(g: np.ndarray, g0: np.ndarray, periodic: list[int]) -> np.ndarray:
    out = g.copy()
    for i in periodic:  # the 2 pi k nearest g0 (a half-turn step is taken upwards)
        out[..., i] = g0[..., i] + (np.pi - np.mod(np.pi - (g[..., i] - g0[..., i]), _TWO_PI))
    return out


def continuous_with(mech: MechanismLike, g: np.ndarray, g0: np.ndarray) -> np.ndarray:
    """The poses ``g`` written in the chart nearest ``g0``.

    Where the description maps a pose to another chart (``pose.canonical``'s ``flip``,
    the 3-PRS's (psi + pi, -theta)) and ``g0`` is in the other chart (its
    ``nonnegative`` coordinate of the other sign), the pose is flipped into it; then each
    periodic coordinate is moved by the multiple of 2 pi nearest ``g0``.  The pose (r, R)
    is unchanged.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism (its description's ``pose.canonical``).
    g : ndarray, shape (..., n_g)
        Poses, e.g. in the canonical chart [m or rad].
    g0 : ndarray, shape (..., n_g)
        The starts (broadcast against ``g``) [m or rad].

    Returns
    -------
    ndarray, shape (..., n_g)
        The same poses, continuous with ``g0``.
    """
    pose = mech.spec.pose
    names = list(mech.coordinates)
    periodic = [names.index(n) for n in pose.periodic]
    g0 = np.broadcast_to(g0, g.shape)
    if pose.nonnegative is not None and pose.flip:
        i = names.index(pose.nonnegative)
        other = (g0[..., i] < 0) != (g[..., i] < 0)  # the start is in the other chart
        if other.any():
            env = {n: g[..., k] for k, n in enumerate(names)}
            flipped = g.copy()
            for name, expr in pose.flip:
                flipped[..., names.index(name)] = expr.evaluate(env, NUMPY)
            g = np.where(other[..., None], flipped, g)
    return _unwrapped(g, g0, periodic)


class StartChart:
    """:func:`continuous_with` for one mechanism, its indices found once (a control loop's
    warm-started poses: a few array operations a call).

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    """

    def __init__(self, mech: MechanismLike) -> None:
        pose = mech.spec.pose
        names = list(mech.coordinates)
        self.mech = mech
        self._periodic = [names.index(n) for n in pose.periodic]
        self._nonneg = names.index(pose.nonnegative) if pose.nonnegative is not None and pose.flip else None

    def __call__(self, g: np.ndarray, g0: np.ndarray) -> np.ndarray:
        """``g`` in the chart of ``g0`` (shapes (..., n_g)); written into ``g`` when it is writeable."""
        k = self._nonneg
        if g.ndim == 1:  # one pose: float arithmetic (numpy's per-call overhead is the cost here)
            if k is not None and (float(g0[k]) < 0) != (float(g[k]) < 0):
                g[...] = continuous_with(self.mech, g, g0)
                return g
            for i in self._periodic:
                a, b = float(g[i]), float(g0[i])
                g[i] = b + (math.pi - (math.pi - (a - b)) % _TWO_PI)
            return g
        if k is not None and ((g0[..., k] < 0) != (g[..., k] < 0)).any():
            g[...] = continuous_with(self.mech, g, g0)
            return g
        for i in self._periodic:
            d = g[..., i] - g0[..., i]
            g[..., i] = g0[..., i] + (np.pi - np.mod(np.pi - d, _TWO_PI))
        return g
