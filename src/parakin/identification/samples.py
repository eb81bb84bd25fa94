"""Random valid samples of a mechanism's declared workspace, for the rank of its regressor.

The poses are drawn uniformly in the description's ``[workspace]`` box, the coordinate rates
and accelerations from a normal distribution (1 rad/s and L/s for a length coordinate, L the
characteristic length; twice that per s for the accelerations): the regressor's rank is a
property of the mechanism almost everywhere, and these scales keep every term of the
dynamics (inertia, Coriolis, gravity) of a similar size.  Samples the evaluators refuse
(unreachable, singular, beyond a joint limit) are drawn again.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from parakin import budget

__all__ = ["workspace_samples", "MAX_SAMPLES"]

MAX_SAMPLES = 1_000_000
"""Most samples drawn at once: the stacked regressor of 1e6 samples of 3 actuators and 80 parameters
is 1.9 GB; a base-parameter count needs a few hundred."""

_ROUNDS = 20  # draws of the missing samples before giving up (a workspace box mostly outside the reach)


def workspace_samples(mech: Any, n: int, *, seed: int = 0, geometry: Any = None,
                      gravity=(0.0, 0.0, -9.81)) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``n`` valid samples ``(g, g_dot, g_ddot)`` of the declared workspace, and their regressor.

    Parameters
    ----------
    mech : Mechanism
    n : int
        Samples wanted, 1 to :data:`MAX_SAMPLES`.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    geometry : None, Parameters or dict
        The mechanism's parameters.
    gravity : array_like, shape (3,)
        [m/s^2], base axes.

    Returns
    -------
    g, g_dot, g_ddot : ndarray, shape (n, n_g)
        [m or rad, per s, per s^2].
    Y : ndarray, shape (n, f, 10 n_bodies)
        :meth:`~parakin.mechanism.Mechanism.dynamics_regressor` at the samples.

    Raises
    ------
    ValueError
        ``n`` out of range, a description without a ``[workspace]`` box, or too few valid
        samples in it.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        raise ValueError(f"workspace_samples: n must be an integer in [1, {MAX_SAMPLES}], got {n!r}")
    n = int(n)
    budget.check(n * mech.f * 10 * len(mech.body_names) * 8 * 3, f"regressor of {n} samples",
                 "use fewer samples")
    lo, hi, rate = _box(mech, geometry)
    rng = np.random.default_rng(seed)
    got: list[tuple] = []
    have = 0
    for _ in range(_ROUNDS):
        m = 2 * (n - have) + 8
        g = lo + (hi - lo) * rng.random((m, len(lo)))
        gd = rate * rng.standard_normal((m, len(lo)))
        gdd = 2 * rate * rng.standard_normal((m, len(lo)))
        # on the NumPy reference backend whatever the default: the pivoted QR of the base parameters
        # meets exact ties (symmetric limbs, unit-norm columns), which the last bits of Y decide, so
        # the base chosen, and its names, would otherwise depend on the backend
        res = mech.dynamics_regressor(g, gd, gdd, gravity=gravity, geometry=geometry, errors="mask",
                                      backend="numpy")
        ok = np.asarray(res.valid)
        got.append((g[ok], gd[ok], gdd[ok], np.asarray(res.value)[ok]))
        have += int(ok.sum())
        if have >= n:
            break
    if have < n:
        raise ValueError(f"{mech.name}: only {have} of {n} random poses of the [workspace] box are valid "
                         "(reachable, not singular, inside the joint limits): check the box")
    return tuple(np.concatenate(parts)[:n] for parts in zip(*got, strict=True))  # type: ignore[return-value]


def _box(mech: Any, geometry: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The workspace box (lo, hi) and the rate scale per coordinate."""
    box = {name: (lo, hi) for name, lo, hi in mech.spec.workspace}
    missing = [c for c in mech.coordinates if c not in box]
    if missing:
        raise ValueError(f"{mech.name}: the description's [workspace] box does not bound {', '.join(missing)}: "
                         "declare it (see the description format) to sample the workspace")
    length = mech.characteristic_length(mech.geometry_values("workspace_samples", geometry))
    units = [c.unit for c in mech.spec.pose.coordinates]
    lo = np.array([box[c][0] for c in mech.coordinates], dtype=float)
    hi = np.array([box[c][1] for c in mech.coordinates], dtype=float)
    rate = np.array([length if u == "m" else 1.0 for u in units])
    if not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi >= lo)) or not math.isfinite(length):
        raise ValueError(f"{mech.name}: the [workspace] box must be finite with min <= max")
    return lo, hi, rate
