"""Base (identifiable) inertial parameters: which combinations of the standard ones the forces determine.

The actuator forces are linear in the standard parameters, ``force = Y pi`` (10 per body,
:meth:`~parakin.mechanism.Mechanism.dynamics_regressor`), but many columns of Y are
linear combinations of others for every motion (a carriage that only slides contributes
its mass, and that mass adds to its rod's; a body's moments about its joint axis lump
together), so only combinations are identifiable.  Stacking Y over random samples of the
workspace (:func:`~parakin.identification.samples.workspace_samples`), with unit-norm
columns, the QR decomposition with column pivoting ``Y_n P = Q R`` gives the rank ``r``:
the number of diagonal entries ``|R_kk| > tol |R_00|``.  The first r pivoted columns
``Y_1`` are independent; the rest ``Y_2 = Y_1 beta`` with ``beta = R_11^-1 R_12`` (rescaled
to the columns' units), so

    force = Y_1 (pi_1 + beta pi_2) = Y_b pi_b,     pi_b = K pi,

K (r, 10 n_bodies) holding the identity on the independent columns and beta on the others
(Gautier 1990; Khalil & Dombre, *Modeling, Identification and Control of Robots*, 2002, ch. 12).
The count is structural (it does not depend on the samples, nor on the parameter values);
a column whose parameter is known (a massless body, a value the user fixes) is left out
before the decomposition and its force moved to the measured side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from parakin.identification.samples import workspace_samples

__all__ = ["BaseParameters", "base_parameters", "standard_names", "DEFAULT_TOL", "DEFAULT_SAMPLES"]

DEFAULT_TOL = 1e-8
"""Rank tolerance relative to the largest pivot of the unit-norm columns.  A dependent column
leaves a pivot at rounding level (measured 3e-16 to 7e-16 for the built-ins, 60 and 100 samples:
the generated code's rounding); the weakest identifiable combination of the built-ins leaves 5e-3
to 0.2 (a small body's moment about a nearly still axis; tricept the smallest): 1e-8 sits in that
gap with five orders above and seven below, and :attr:`BaseParameters.gap` reports it (1e13 to
7e14 measured)."""

DEFAULT_SAMPLES = 100
"""Samples stacked (f rows each): 300 rows for 70 to 80 columns, four times what the rank needs."""

_ZERO_COLUMN = 1e-10
"""A column whose norm is below this times the largest column's is zero (rounding of an exact zero:
measured 1e-16 relative in the built-ins; the weakest real columns are near 1e-3)."""

SYMBOLS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
"""The 10 standard parameters of a body (:mod:`parakin.dynamics.inertia`): mass, first moment,
inertia about the body origin on body axes."""


def standard_names(body_names) -> tuple[str, ...]:
    """Names of the stacked standard parameters: ``m_platform``, ``mx_rod1``, ..., ``Izz_rod3``
    (the body's name without spaces)."""
    return tuple(f"{s}_{b.replace(' ', '')}" for b in body_names for s in SYMBOLS)


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a mechanism: ``pi_b = K pi`` and ``force = Y[..., independent] pi_b``.

    Attributes
    ----------
    standard : tuple of str
        The standard parameters' names (10 n_bodies,), :func:`standard_names`.
    known : tuple of int
        Indices of the standard parameters taken as known (left out; their force is the
        caller's to subtract: :meth:`known_force`).
    independent : tuple of int
        Indices of the standard parameters whose columns are the base regressor (r,).
    K : ndarray, shape (r, 10 n_bodies)
        The combination matrix; zero columns for the known parameters.
    names : tuple of str
        A readable formula per base parameter, e.g. ``"m_rod1 + m_carriage1"``.
    tol : float
        The rank tolerance used (relative to the largest pivot).
    pivots : ndarray, shape (p_free,)
        ``|R_kk| / |R_00|`` of the unit-norm stacked regressor, in pivot order.
    """

    standard: tuple[str, ...]
    known: tuple[int, ...]
    independent: tuple[int, ...]
    K: np.ndarray
    names: tuple[str, ...]
    tol: float
    pivots: np.ndarray

    @property
    def count(self) -> int:
        """The number of base parameters r."""
        return len(self.independent)

    @property
    def gap(self) -> float:
        """The smallest kept pivot over the largest dropped one (inf when none is dropped): how
        clearly the rank is decided."""
        r = self.count
        return float("inf") if r == len(self.pivots) else float(self.pivots[r - 1] / max(self.pivots[r], 1e-300))

    def values(self, pi) -> np.ndarray:
        """The base parameters ``K pi`` (r,) of standard parameters ``pi`` (10 n_bodies,)."""
        return self.K @ np.asarray(pi, dtype=float)

    def regressor(self, Y) -> np.ndarray:
        """The base regressor ``Y_b`` (..., f, r) of a standard regressor ``Y`` (..., f, 10 n_bodies)."""
        return np.asarray(Y)[..., list(self.independent)]

    def known_force(self, Y, pi) -> np.ndarray:
        """The force (..., f) of the known parameters of ``pi``: ``Y[..., known] pi[known]``."""
        k = list(self.known)
        return np.asarray(Y)[..., k] @ np.asarray(pi, dtype=float)[k]


def base_parameters(mech: Any, *, samples: int = DEFAULT_SAMPLES, seed: int = 0, tol: float = DEFAULT_TOL,
                    known: Any = "massless", geometry: Any = None, inertia: Any = None,
                    gravity=(0.0, 0.0, -9.81)) -> BaseParameters:
    """The base parameters of a mechanism, from its regressor over random workspace samples.

    Parameters
    ----------
    mech : Mechanism
    samples : int
        Random valid samples of the ``[workspace]`` box stacked (f rows each).
    seed : int
        Their seed (the count does not depend on it; the choice of columns may, where two
        are equally good).
    tol : float
        Rank tolerance relative to the largest pivot (:data:`DEFAULT_TOL`), in (0, 1).
    known : 'massless', None or sequence of str
        Standard parameters taken as known and left out: ``'massless'`` those of the bodies
        of zero mass in ``inertia`` (a neglected link: all 10 are 0); None: none; or names
        from :func:`standard_names`.
    geometry : None, Parameters or dict
        The mechanism's parameters (the combinations' coefficients depend on them).
    inertia : as for :meth:`~parakin.mechanism.Mechanism.inertial_parameters`
        Only for ``known='massless'``.
    gravity : array_like, shape (3,)
        [m/s^2]; a zero gravity leaves the parameters only gravity excites unidentifiable.

    Returns
    -------
    BaseParameters

    Raises
    ------
    ValueError
        A tolerance outside (0, 1), unknown parameter names, a workspace without valid samples.
    """
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ValueError(f"base_parameters: tol must be a number in (0, 1), got {tol!r}")
    names = standard_names(mech.body_names)
    fixed = _known(mech, names, known, geometry, inertia)
    free = [k for k in range(len(names)) if k not in fixed]
    _, _, _, Y = workspace_samples(mech, samples, seed=seed, geometry=geometry, gravity=gravity)
    A = Y.reshape(-1, Y.shape[-1])[:, free]
    independent, beta, pivots = _decompose(A, tol)
    K = np.zeros((len(independent), len(names)))
    dependent = [k for k in range(len(free)) if k not in set(independent)]
    for row, col in enumerate(independent):
        K[row, free[col]] = 1.0
    for j, col in enumerate(dependent):
        K[:, free[col]] = beta[:, j]
    ind = tuple(free[c] for c in independent)
    return BaseParameters(names, tuple(fixed), ind, K, tuple(_formula(K[i], names) for i in range(len(ind))),
                          float(tol), pivots)


def _known(mech, names, known, geometry, inertia) -> list[int]:
    if known is None:
        return []
    if isinstance(known, str):
        if known != "massless":
            raise ValueError(f"base_parameters: known must be 'massless', None or parameter names, got {known!r}")
        pi = mech.inertial_parameters(inertia, geometry=geometry)
        return [10 * b + k for b in range(len(mech.body_names)) if pi[10 * b] == 0 for k in range(10)]
    index = {n: k for k, n in enumerate(names)}
    bad = [n for n in known if n not in index]
    if bad:
        raise ValueError(f"base_parameters: unknown parameter name(s) {', '.join(map(repr, bad))} "
                         f"(names like {names[0]!r}, {names[11]!r}: base.standard_names)")
    return sorted(index[n] for n in known)


def _decompose(A: np.ndarray, tol: float) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Independent columns of A (pivot order), beta with ``A[:, dep] = A[:, ind] beta`` and the
    relative pivots, from the pivoted QR of A with unit-norm columns (zero columns last)."""
    import scipy.linalg

    norms = np.linalg.norm(A, axis=0)
    # a column that is zero but for rounding (a parameter without effect: 1e-17 where others are 1)
    # must stay zero, not be scaled up to unit norm, where its rounding would look like a direction
    live = norms > _ZERO_COLUMN * max(float(norms.max(initial=0.0)), 1e-300)
    scale = np.where(live, norms, 1.0)
    _, R, perm = scipy.linalg.qr(np.where(live, A / scale, 0.0), mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    pivots = d / d[0] if d.size and d[0] > 0 else np.zeros(A.shape[1])
    if d.size < A.shape[1]:  # fewer rows than columns: the rest are dependent
        pivots = np.concatenate([pivots, np.zeros(A.shape[1] - d.size)])
    r = int(np.count_nonzero(pivots > tol))
    ind, dep = list(perm[:r]), [int(k) for k in range(A.shape[1]) if k not in set(perm[:r])]
    dep_pos = [int(np.flatnonzero(perm == k)[0]) for k in dep]
    beta_n = scipy.linalg.solve_triangular(R[:r, :r], R[:r, dep_pos]) if r and dep else np.zeros((r, len(dep)))
    beta_n[np.abs(beta_n) < 1e-10] = 0.0  # rounding of an exact zero (the normalized entries are O(1))
    beta = beta_n / scale[ind][:, None] * scale[dep][None, :]
    return [int(k) for k in ind], beta, pivots


def _formula(row: np.ndarray, names) -> str:
    """``"m_rod1 + 0.54 mx_rod1 - Izz_carriage1"``: the independent column first, then the others by size."""
    terms = [(k, c) for k, c in enumerate(row) if c != 0]
    first = [t for t in terms if t[1] == 1.0][:1]
    rest = sorted((t for t in terms if t not in first), key=lambda t: -abs(t[1]))
    out = []
    for i, (k, c) in enumerate(first + rest):
        sign = "-" if c < 0 else "+"
        mag = abs(c)
        coef = "" if abs(mag - 1) < 1e-9 else f"{mag:.6g} "
        out.append(f"{'-' if sign == '-' else ''}{coef}{names[k]}" if i == 0 else f" {sign} {coef}{names[k]}")
    return "".join(out)
