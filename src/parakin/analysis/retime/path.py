"""The geometric path g(s), s in [0, 1], that :func:`~parakin.analysis.retime.retime` times:
samples through a cubic spline or a callable, the paper's precession, and a path from the
pose samples of a timed trajectory (parametrized by actuator chord length)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.runtime.evaluators import DEFAULT_BACKEND


class GeometricPath:
    """A path g(s), s in [0, 1], with its first two derivatives.

    Parameters
    ----------
    path : array_like (m, n_g), tuple (s, G) or callable
        Samples of g at uniformly spaced s in [0, 1] (m >= 4), or samples
        ``G`` (m, n_g) at strictly increasing ``s`` (m,) from 0 to 1; both are
        interpolated by a C2 cubic spline with not-a-knot end conditions
        (``scipy.interpolate.CubicSpline``: error O(h^4) in g, O(h^3) in g',
        O(h^2) in g'' for smooth data, h the sample spacing).  Or a callable
        ``path(s) -> (g, g', g'')`` taking an array s (k,) and returning three
        arrays (k, n_g) (units of g per unit s and per unit s^2), or four with
        g''' (per unit s^3; jerk limits need it; a spline's is piecewise constant).
    n_g : int
        Number of generalized coordinates.
    """

    def __init__(self, path: Any, n_g: int) -> None:
        self.n_g = n_g
        if callable(path):
            self._func = path
            self.kind = "callable"
            return
        if isinstance(path, tuple) and len(path) == 2:
            s = _real(path[0], "path s", 1)
            G = _real(path[1], "path samples", 2)
        else:
            G = _real(path, "path", 2)
            s = np.linspace(0.0, 1.0, G.shape[0]) if G.ndim == 2 else None
        if G.shape[1] != n_g:
            raise ValueError(f"retime: path samples must have shape (m, {n_g}) (one column per coordinate), "
                             f"got {G.shape}")
        if G.shape[0] < 4:
            raise ValueError(f"retime: path needs at least 4 samples for its cubic spline, got {G.shape[0]}")
        if s.shape != (G.shape[0],):
            raise ValueError(f"retime: path s must have shape ({G.shape[0]},) like its samples, got {s.shape}")
        if s[0] != 0.0 or s[-1] != 1.0 or not np.all(np.diff(s) > 0):
            raise ValueError("retime: path s must increase strictly from 0 to 1")
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(s, G, axis=0, bc_type="not-a-knot")
        d1, d2, d3 = spline.derivative(1), spline.derivative(2), spline.derivative(3)
        # the spline's third derivative is constant between its knots (the jerk coefficient jumps there)
        self._func = lambda ss: (spline(ss), d1(ss), d2(ss), d3(ss))
        self.kind = "spline"

    def __call__(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g, g', g'') at the path parameters ``s`` (k,), each (k, n_g)."""
        return self._derivatives(s, 3)

    def third(self, s: ArrayLike) -> np.ndarray:
        """The path's third derivative by s, for jerk limits.

        Parameters
        ----------
        s : array_like, shape (k,)
            Path parameters in [0, 1].

        Returns
        -------
        ndarray, shape (k, n_g)
            [coordinate units per unit s^3].

        Raises
        ------
        ValueError
            A callable path that returns only (g, g', g'').
        """
        return self._derivatives(s, 4)[3]

    def _derivatives(self, s, count):
        s = np.asarray(s, dtype=float)
        out = self._func(s)
        if not (isinstance(out, (tuple, list)) and len(out) in (3, 4)):
            raise ValueError("retime: a callable path must return (g, g', g'') (or (g, g', g'', g''') for jerk "
                             "limits)")
        if len(out) < count:
            raise ValueError("retime: jerk limits need the path's third derivative: a callable path must return "
                             "(g, g', g'', g''') (sprint_z3_path(order=3) does), or give the path as samples")
        res = []
        for name, arr in zip(("g", "g'", "g''", "g'''"), out[:count]):
            try:
                arr = np.asarray(arr, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"retime: path {name} is not a real array") from None
            if arr.shape != s.shape + (self.n_g,):
                raise ValueError(f"retime: path {name} must have shape {s.shape + (self.n_g,)} for s of shape "
                                 f"{s.shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"retime: path {name} has NaN or infinite values")
            res.append(arr)
        return tuple(res)


def _real(value, name, ndim):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"retime: {name} must be a real array") from None
    if arr.ndim != ndim:
        raise ValueError(f"retime: {name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"retime: {name} has NaN or infinite values")
    return arr


def sprint_z3_path(psi_total: float = 2 * math.pi, theta: float = math.radians(40),
                   z: float = 0.645, order: int = 2) -> Callable[[ArrayLike], tuple[np.ndarray, ...]]:
    """The paper's precession as a geometric path: ``g(s) = (psi_total s, theta, z)``.

    Parameters
    ----------
    psi_total : float
        Precession over the path [rad] (default one turn).
    theta : float
        Nutation [rad] (default 40 deg).
    z : float
        Height of O' [m].
    order : int
        The highest derivative returned: 2 (g, g', g'') or 3 (also the third, for jerk limits).

    Returns
    -------
    callable
        ``s -> (g, g', g'')`` (order 2, or with the third derivative, order 3) for s of any
        shape (...), each (..., 3); exact: g' = (psi_total, 0, 0), the others 0.
    """
    if order not in (2, 3):
        raise ValueError(f"sprint_z3_path: order must be 2 or 3, got {order!r}")

    def path(s):
        s = np.asarray(s, dtype=float)
        g = np.stack([psi_total * s, np.full_like(s, theta), np.full_like(s, z)], axis=-1)
        d1 = np.zeros_like(g)
        d1[..., 0] = psi_total
        return (g, d1, np.zeros_like(g)) + ((np.zeros_like(g),) if order == 3 else ())

    return path


def chord_parameter(q: ArrayLike) -> np.ndarray:
    """Cumulative chord length of actuator-space samples, normalized to [0, 1].

    Parameters
    ----------
    q : ndarray, shape (m, f)
        Actuator positions along a path [m or rad].

    Returns
    -------
    s : ndarray, shape (m,)
        Non-decreasing, s[0] = 0, s[-1] = 1.

    Raises
    ------
    ValueError
        If the path does not move the actuators (zero length).
    """
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    total = steps.sum()
    if not total > 0:
        raise ValueError("retime: the path has zero length (the actuators do not move)")
    return np.concatenate([[0.0], np.cumsum(steps) / total])


def path_from_samples(mechanism: Any, G: ArrayLike, *, geometry: Any = None,
                      backend: str = DEFAULT_BACKEND, limits: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """A geometric path ``(s, G)`` from pose samples, parametrized by actuator chord length.

    The samples of a timed trajectory (e.g. a CSV file) rest at its ends and
    may dwell: uniform s would make g'(s) vanish there.  Here s is the
    cumulative chord length of q(G) (:func:`chord_parameter`); samples less
    than 1e-9 of the length after the previous kept one are dropped (a rest),
    the last sample is kept.

    Parameters
    ----------
    mechanism : Mechanism
    G : array_like, shape (m, n_g)
        Pose samples in order along the path.
    geometry, backend, limits : see :mod:`parakin.mechanism`.

    Returns
    -------
    s : ndarray, shape (k,), strictly increasing from 0 to 1
    G : ndarray, shape (k, n_g), the kept samples

    Raises
    ------
    ValueError
        Zero length, bad shape; UnreachablePoseError / SingularConfigurationError
        for a sample outside the workspace.
    """
    G = _real(G, "path samples", 2)
    q = mechanism.inverse_kinematics(G, geometry=geometry, backend=backend, limits=limits)
    s = chord_parameter(q)
    keep = [0]
    for j in range(1, len(s)):
        if s[j] - s[keep[-1]] > 1e-9:
            keep.append(j)
    keep[-1] = len(s) - 1
    s_keep = s[keep]
    s_keep[-1] = 1.0
    return s_keep, G[keep]

