"""Default paths of built-in mechanisms whose coordinates the paper's motion law does not move.

``parakin simulate --mechanism delta`` (and ``exechon``) without ``--trajectory``
runs the mechanism's path below: closed forms in t with exact rates and accelerations (no
finite differences), inside the description's ``[workspace]`` box and its example joint
limits (checked by tests/test_paths.py).

* **delta**, pick and place: out and back along a straight line in (x, y) from
  (-0.10, -0.05) to (0.10, 0.05) m at z = -0.50 m, lifted by an arch of 50 mm
  (z = z0 + h sin(pi sigma)), each way in 0.4 s with a cycloidal law sigma(t)
  (rest to rest: zero rate and acceleration at both ends, so the turn is smooth).
* **exechon**: a sweep theta = 0.2 sin(pi t), phi = 0.15 sin(2 pi t),
  z = 0.70 + 0.05 cos(pi t) (rad, rad, m) over 2 s.
* **tricept**: the same kind of sweep, theta1 = 0.2 sin(pi t),
  theta2 = 0.15 sin(2 pi t), rho = 0.60 + 0.10 cos(pi t) (rad, rad, m) over 2 s:
  the passive limb's U swings through most of its example range while the
  legs run through most of the box's extension.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from parakin import budget
from parakin.analysis.trajectory import Trajectory

__all__ = ["PATHS", "Path", "default_path"]


@dataclass(frozen=True)
class Path:
    """A closed-form path: ``evaluate(t) -> (g, g_dot, g_ddot)``, each (n, n_g), over [0, duration]."""

    title: str
    duration: float
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]

    def sample(self, dt: float = 1e-3) -> Trajectory:
        """Samples every ``dt`` [s] (the last one at ``duration``).

        Parameters
        ----------
        dt : float
            Sampling period [s], positive and at most the duration.

        Returns
        -------
        Trajectory
            t (n,), g, g_dot, g_ddot (n, n_g); exact derivatives (``derivative_error`` None).

        Raises
        ------
        ValueError
            A ``dt`` that is not positive or exceeds the duration, or more than 10^7 samples.
        """
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= self.duration):
            raise ValueError(f"--dt must be in (0, {self.duration:g}] s for this path, got {dt!r}")
        # t, g, g_dot, g_ddot (up to 6 coordinates) and as much again of temporaries, 8 bytes a
        # value (checked before the count is an int: duration / dt may overflow)
        budget.check((self.duration / dt + 1) * 16 * (1 + 3 * 6), f"{self.title}: dt = {dt:g} s over the path's "
                     f"{self.duration:g} s ({self.duration / dt + 1:.3g} samples)", "raise dt")
        n = int(math.floor(self.duration / dt + 1e-9)) + 1
        if n > 10**7:
            raise ValueError(f"--dt {dt:g} s gives {n} samples, more than 10^7")
        t = np.linspace(0.0, (n - 1) * dt, n)
        g, gd, gdd = self.evaluate(t)
        return Trajectory(t, g, gd, gdd)


def _cycloid(t: np.ndarray, T: float):
    """Rest-to-rest law on [0, T]: s = t/T - sin(2 pi t/T)/(2 pi), its first and second derivative."""
    w = 2 * math.pi / T
    return t / T - np.sin(w * t) / (2 * math.pi), (1 - np.cos(w * t)) / T, w * np.sin(w * t) / T


def _delta(t: np.ndarray):
    T = 0.4
    x0, y0, dx, dy, z0, h = -0.10, -0.05, 0.20, 0.10, -0.50, 0.05
    out = t <= T
    s, sd, sdd = _cycloid(np.where(out, t, t - T), T)
    sig, sigd, sigdd = np.where(out, s, 1 - s), np.where(out, sd, -sd), np.where(out, sdd, -sdd)
    c, sn = np.cos(math.pi * sig), np.sin(math.pi * sig)
    g = np.column_stack([x0 + dx * sig, y0 + dy * sig, z0 + h * sn])
    gd = np.column_stack([dx * sigd, dy * sigd, h * math.pi * c * sigd])
    gdd = np.column_stack([dx * sigdd, dy * sigdd, h * math.pi * (c * sigdd - math.pi * sn * sigd**2)])
    return g, gd, gdd


def _sweep(a1, a2, c3, a3):
    """g = (a1 sin(pi t), a2 sin(2 pi t), c3 + a3 cos(pi t)) and its derivatives."""
    p, q = math.pi, 2 * math.pi

    def evaluate(t):
        g = np.column_stack([a1 * np.sin(p * t), a2 * np.sin(q * t), c3 + a3 * np.cos(p * t)])
        gd = np.column_stack([a1 * p * np.cos(p * t), a2 * q * np.cos(q * t), -a3 * p * np.sin(p * t)])
        gdd = np.column_stack([-a1 * p**2 * np.sin(p * t), -a2 * q**2 * np.sin(q * t), -a3 * p**2 * np.cos(p * t)])
        return g, gd, gdd

    return evaluate


PATHS = {
    "delta": Path("pick and place: 224 mm out and back with a 50 mm arch, 0.4 s each way (cycloidal)", 0.8, _delta),
    "exechon": Path("sweep theta = 0.2 sin(pi t), phi = 0.15 sin(2 pi t), z = 0.70 + 0.05 cos(pi t), 2 s", 2.0,
                    _sweep(0.2, 0.15, 0.70, 0.05)),
    "tricept": Path("sweep theta1 = 0.2 sin(pi t), theta2 = 0.15 sin(2 pi t), rho = 0.60 + 0.10 cos(pi t), 2 s",
                    2.0, _sweep(0.2, 0.15, 0.60, 0.10)),
}


def default_path(key: str) -> Path | None:
    """The built-in mechanism ``key``'s default path (None for others and description files).

    Parameters
    ----------
    key : str
        :attr:`parakin.mechanism.Mechanism.key` (a built-in's name only for its packaged text).

    Returns
    -------
    Path or None
    """
    return PATHS.get(key)
