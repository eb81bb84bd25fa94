"""The external wrench along the path: given on the base's or the tool's axes, through O' or a
platform point (the tool tip), and turned into the wrench at O' on base axes that the inverse
dynamics takes at every grid point, and its derivative along s (for the force rate limits).

A wrench ``(f; m)`` on ``axes='tool'`` is fixed to the platform (the spindle's): on base axes it is
``(R f; R m)``, R = R(g) the platform's rotation.  Its force acts through the platform point
``point`` (platform axes from O', p on base axes ``R point``), ``m`` is a couple; at O' on base axes

    W(g) = (F; M + p x F),   F = f or R f,   M = m or R m.

Along the path, dR/ds = [w]x R with ``w`` the platform's angular twist for g_dot = g' (its angular
velocity per unit s), so dF/ds = 0 or w x F, dM/ds likewise, dp/ds = w x p and

    dW/ds = (dF/ds; dM/ds + (w x p) x F + p x dF/ds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from parakin.dynamics.inertia import plausible
from parakin.inputs import real_array

__all__ = ["PathWrench", "path_wrench"]

AXES = ("base", "tool")


@dataclass(frozen=True)
class PathWrench:
    """A wrench that moves with the platform: ``wrench`` (6,) [N; N m] on ``axes``, its force through
    ``point`` (3,) [m, platform axes from O']."""

    wrench: np.ndarray
    point: np.ndarray
    axes: str

    def _parts(self, mech: Any, g: np.ndarray, geometry: Any):
        R = np.asarray(mech.pose(g, geometry=geometry)[1])  # (n, 3, 3)
        f, m = self.wrench[:3], self.wrench[3:]
        if self.axes == "tool":
            F, M = R @ f, R @ m
        else:
            F, M = np.broadcast_to(f, R.shape[:-1]), np.broadcast_to(m, R.shape[:-1])
        return R, F, M, R @ self.point

    def at(self, mech: Any, g: np.ndarray, geometry: Any = None) -> np.ndarray:
        """W(g) (n, 6): the wrench at O' on base axes at the poses ``g`` (n, n_g)."""
        _, F, M, p = self._parts(mech, g, geometry)
        return np.concatenate([F, M + np.cross(p, F)], axis=-1)

    def rate(self, mech: Any, g: np.ndarray, g1: np.ndarray, geometry: Any = None) -> np.ndarray:
        """dW/ds (n, 6) along the path (g, g' = dg/ds) (see the module's formula)."""
        _, F, M, p = self._parts(mech, g, geometry)
        w = np.asarray(mech.twist(g, g1, geometry=geometry, backend="numpy"))[:, 3:]
        dF, dM = (np.cross(w, F), np.cross(w, M)) if self.axes == "tool" else (np.zeros_like(F), np.zeros_like(M))
        return np.concatenate([dF, dM + np.cross(np.cross(w, p), F) + np.cross(p, dF)], axis=-1)


def path_wrench(wrench: Any, point: Any, axes: str) -> Any:
    """``wrench`` as :func:`~parakin.analysis.retime.retime` passes it to the inverse dynamics: unchanged
    when it is on base axes through O' (a constant, the default), else a :class:`PathWrench`."""
    func = "retime"
    if axes not in AXES:
        raise ValueError(f"{func}: wrench_axes must be 'base' or 'tool' (the platform's axes), got {axes!r}")
    if point is None and axes == "base":
        return wrench
    if wrench is None:
        raise ValueError(f"{func}: wrench_point and wrench_axes='tool' describe a wrench: give wrench=(fx, fy, fz, "
                         "mx, my, mz)")
    w = real_array(wrench, "wrench", func, (6,), batched=False)
    p = np.zeros(3) if point is None else real_array(point, "wrench_point", func, (3,), batched=False)
    plausible("force", w[:3], f"{func}: wrench (force part)")
    plausible("moment", w[3:], f"{func}: wrench (moment part)")
    plausible("point", p, f"{func}: wrench_point")
    return PathWrench(w, p, axes)


def wrench_at(mech: Any, wrench: Any, g: np.ndarray, geometry: Any = None) -> Any:
    """The inverse dynamics' ``wrench`` at the poses ``g``: W(g) of a :class:`PathWrench`, else itself."""
    return wrench.at(mech, g, geometry) if isinstance(wrench, PathWrench) else wrench
