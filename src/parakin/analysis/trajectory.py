"""Trajectories in the generalized coordinates g = (psi, theta, z).

* :class:`MotionLaw`: the accelerate-cruise-decelerate profile of the paper's
  Eqs. 41-44 with the errata listed in the documentation's "Conventions and
  errata" (the deceleration branch is ``-psi_ddot_max sin(2 pi (t - t2) / T)``; ``t2 = psi_total / psi_dot_max``),
  with constant theta and z.
* :func:`read_trajectory_csv`: a user trajectory from a CSV file of
  ``t, psi, theta, z`` and optionally their derivatives; missing derivatives
  are computed by :func:`differentiate` (5-point finite-difference weights on
  the given, possibly non-uniform, time grid) with an error estimate.
  Header cells may carry their unit, ``name[unit]`` (``z[mm]``), as the CSV
  files that parakin writes do (:func:`split_unit`, :func:`with_unit`).

Units: s, rad, m.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from parakin import budget
from parakin.analysis import csv_table

__all__ = [
    "MotionLaw",
    "SPRINT_Z3_MOTION",
    "Trajectory",
    "differentiate",
    "read_trajectory_csv",
    "split_unit",
    "with_unit",
    "TrajectoryFileError",
]


class Trajectory(NamedTuple):
    """Samples of g(t) and its derivatives.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    g, g_dot, g_ddot : ndarray, shape (n, n_g)
        Generalized coordinates and their rates and accelerations (SI units).
    derivative_error : (float, float) or None
        Estimated max |error| of the finite-difference (g_dot, g_ddot), None if given.
    """

    t: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    g_ddot: np.ndarray
    derivative_error: tuple[float, float] | None = None  # estimated max |error| of (g_dot, g_ddot)


def _positive(name, value, unit):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"MotionLaw: {name} must be a number [{unit}], got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"MotionLaw: {name} must be positive and finite [{unit}], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class MotionLaw:
    """Accelerate-cruise-decelerate rotation in psi at constant theta and z (Eqs. 41-44).

    ``psi_ddot = psi_ddot_max sin(2 pi t / T)`` on ``[0, t1]``, 0 on
    ``(t1, t2]``, ``-psi_ddot_max sin(2 pi (t - t2) / T)`` on ``(t2, t3]``,
    with ``T = pi psi_dot_max / psi_ddot_max`` (Eq. 44), ``t1 = T / 2``,
    ``t2 = psi_total / psi_dot_max`` and ``t3 = t2 + T / 2``: psi, psi_dot and
    psi_ddot are continuous, the motion starts and ends at rest and reaches
    ``psi_start + psi_total``.  Before 0 and after t3 the head is at rest.

    Parameters
    ----------
    psi_dot_max : float
        Cruise rate [rad/s].
    psi_ddot_max : float
        Peak angular acceleration [rad/s^2].
    psi_total : float
        Total precession angle [rad] (2 pi: one turn).
    theta : float
        Constant nutation [rad].
    z : float
        Constant height of O' [m].
    psi_start : float
        Initial precession [rad].
    """

    psi_dot_max: float
    psi_ddot_max: float
    psi_total: float = 2 * math.pi
    theta: float = math.radians(40)
    z: float = 0.645
    psi_start: float = 0.0

    def __post_init__(self):
        _positive("psi_dot_max", self.psi_dot_max, "rad/s")
        _positive("psi_ddot_max", self.psi_ddot_max, "rad/s^2")
        _positive("psi_total", self.psi_total, "rad")
        for name in ("theta", "z", "psi_start"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise ValueError(f"MotionLaw: {name} must be a finite number, got {v!r}")
        if self.t2 < self.t1:
            need = math.pi * self.psi_dot_max * (self.psi_dot_max / (2 * self.psi_ddot_max))  # (inf, never OverflowError)
            raise ValueError(
                f"MotionLaw: psi_total = {self.psi_total:g} rad is too short to reach psi_dot_max = "
                f"{self.psi_dot_max:g} rad/s at psi_ddot_max = {self.psi_ddot_max:g} rad/s^2 "
                f"(the ramps alone turn {need:g} rad); lower psi_dot_max or raise psi_ddot_max"
            )

    @property
    def T(self) -> float:
        """Cycle time of the sine ramps, ``pi psi_dot_max / psi_ddot_max`` [s] (Eq. 44)."""
        return math.pi * self.psi_dot_max / self.psi_ddot_max

    @property
    def t1(self) -> float:
        """End of the acceleration ramp [s]."""
        return self.T / 2

    @property
    def t2(self) -> float:
        """Start of the deceleration ramp [s]."""
        return self.psi_total / self.psi_dot_max

    @property
    def t3(self) -> float:
        """End of the motion [s]."""
        return self.t2 + self.T / 2

    def psi(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The precession psi and its derivatives at times ``t`` (Eqs. 41-44).

        Parameters
        ----------
        t : array_like, shape (...)
            Times [s]; before 0 the platform rests at psi = 0, after t3 at psi_total.

        Returns
        -------
        psi, psi_dot, psi_ddot : ndarray, shape (...)
            [rad], [rad/s], [rad/s^2].

        Raises
        ------
        ValueError
            ``t`` contains NaN or infinite values.
        """
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise ValueError("MotionLaw.psi: t contains NaN or infinite values")
        T, t1, t2, t3 = self.T, self.t1, self.t2, self.t3
        vm, am = self.psi_dot_max, self.psi_ddot_max
        w = 2 * math.pi / T
        k = T / (2 * math.pi)
        acc = (t >= 0) & (t <= t1)
        cru = (t > t1) & (t <= t2)
        dec = (t > t2) & (t <= t3)
        after = t > t3
        p = np.zeros_like(t)
        pd = np.zeros_like(t)
        pdd = np.zeros_like(t)
        ta, td = t[acc], t[dec] - t2
        pdd[acc] = am * np.sin(w * ta)
        pd[acc] = -am * k * np.cos(w * ta) + vm / 2
        p[acc] = -am * k * k * np.sin(w * ta) + vm / 2 * ta
        pd[cru] = vm
        p[cru] = vm * t[cru] - vm * T / 4
        pdd[dec] = -am * np.sin(w * td)  # erratum: (t - t2), not t
        pd[dec] = am * k * np.cos(w * td) + vm / 2
        p[dec] = am * k * k * np.sin(w * td) + vm / 2 * (t[dec] + t2) - vm * T / 4
        p[after] = self.psi_total
        return p + self.psi_start, pd, pdd

    def times(self, dt: float = 1e-3) -> np.ndarray:
        """Sample times of the whole motion.

        Parameters
        ----------
        dt : float
            Time step [s], positive.

        Returns
        -------
        t : ndarray, shape (n,)
            0, dt, 2 dt, ... and t3 itself [s].

        Raises
        ------
        ValueError
            ``dt`` is not a positive finite number.
        """
        dt = _positive("dt", dt, "s")
        budget.check((self.t3 / dt + 2) * SAMPLE_BYTES, f"MotionLaw.sample: dt = {dt:g} s over the motion's "
                     f"{self.t3:.6g} s ({self.t3 / dt + 2:.3g} samples)", "raise dt, psi_dot_max or psi_ddot_max")
        n = int(math.floor(self.t3 / dt + 1e-9))
        t = np.arange(n + 1) * dt
        if self.t3 - t[-1] > 1e-12:
            t = np.append(t, self.t3)
        return t

    def sample(self, t: ArrayLike | None = None, dt: float = 1e-3) -> Trajectory:
        """The motion as generalized coordinates of the 3-PRS (or 3-RPS).

        Parameters
        ----------
        t : array_like, shape (n,), optional
            Times [s] (default :meth:`times` of ``dt``).
        dt : float
            Time step [s] when ``t`` is not given.

        Returns
        -------
        Trajectory
            ``t`` (n,) and ``g``, ``g_dot``, ``g_ddot`` (n, 3): (psi, theta, z) [rad, rad, m]
            and their rates and accelerations.
        """
        t = self.times(dt) if t is None else np.asarray(t, dtype=float)
        p, pd, pdd = self.psi(t)
        n = t.shape[0]
        g = np.column_stack([p, np.full(n, self.theta), np.full(n, self.z)])
        gd = np.column_stack([pd, np.zeros(n), np.zeros(n)])
        gdd = np.column_stack([pdd, np.zeros(n), np.zeros(n)])
        return Trajectory(t, g, gd, gdd, None)


# Peak memory per sample of MotionLaw.sample (t, psi and its rates, g, g_dot, g_ddot (n, 3) and
# their temporaries): measured 124 bytes (peak RSS at 0.6 and 1.3 million samples), rounded up.
SAMPLE_BYTES = 160

SPRINT_Z3_MOTION = MotionLaw(psi_dot_max=7 * math.pi / 15, psi_ddot_max=11.96)
"""The paper's example: 14 rpm (7 pi / 15 rad/s, printed 1.47), 11.96 rad/s^2,
one turn, theta = 40 deg, z = 645 mm."""


# --- user trajectories ---------------------------------------------------
def _fornberg(x0: float, x: np.ndarray, order: int) -> np.ndarray:
    """Finite-difference weights for derivatives 0..order at x0 from nodes x (Fornberg 1988)."""
    n = len(x)
    c = np.zeros((n, order + 1))
    c1, c4 = 1.0, x[0] - x0
    c[0, 0] = 1.0
    for i in range(1, n):
        mn = min(i, order)
        c2, c5, c4 = 1.0, c4, x[i] - x0
        for j in range(i):
            c3 = x[i] - x[j]
            c2 *= c3
            if j == i - 1:
                for k in range(mn, 0, -1):
                    c[i, k] = c1 * (k * c[i - 1, k - 1] - c5 * c[i - 1, k]) / c2
                c[i, 0] = -c1 * c5 * c[i - 1, 0] / c2
            for k in range(mn, 0, -1):
                c[j, k] = (c4 * c[j, k] - k * c[j, k - 1]) / c3
            c[j, 0] = c4 * c[j, 0] / c3
        c1 = c2
    return c


def _fornberg_batch(x0: np.ndarray, x: np.ndarray, order: int) -> np.ndarray:
    """:func:`_fornberg` for many stencils at once: x0 (n,), nodes x (n, m) -> weights
    (n, m, order + 1), the same operations in the same order for every stencil (so the
    same weights, to the last bit), looped over the m nodes instead of the n samples."""
    n, m = x.shape
    c = np.zeros((n, m, order + 1))
    c1, c4 = np.ones(n), x[:, 0] - x0
    c[:, 0, 0] = 1.0
    for i in range(1, m):
        mn = min(i, order)
        c2, c5, c4 = np.ones(n), c4, x[:, i] - x0
        for j in range(i):
            c3 = x[:, i] - x[:, j]
            c2 = c2 * c3
            if j == i - 1:
                for k in range(mn, 0, -1):
                    c[:, i, k] = c1 * (k * c[:, i - 1, k - 1] - c5 * c[:, i - 1, k]) / c2
                c[:, i, 0] = -c1 * c5 * c[:, i - 1, 0] / c2
            for k in range(mn, 0, -1):
                c[:, j, k] = (c4 * c[:, j, k] - k * c[:, j, k - 1]) / c3
            c[:, j, 0] = c4 * c[:, j, 0] / c3
        c1 = c2
    return c


def _stencil_derivatives(t: np.ndarray, y: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    n = len(t)
    half = width // 2
    lo = np.clip(np.arange(n) - half, 0, n - width)      # each sample's stencil start
    idx = lo[:, None] + np.arange(width)                 # (n, width)
    w = _fornberg_batch(t, t[idx], 2)                    # (n, width, 3)
    ys = y[idx]                                          # (n, width, k)
    d1 = np.einsum("nw,nwk->nk", w[:, :, 1], ys)
    d2 = np.einsum("nw,nwk->nk", w[:, :, 2], ys)
    return d1, d2


def differentiate(t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """First and second time derivatives of sampled data.

    Method: at every sample, the derivatives of the degree-4 polynomial through
    the 5 nearest samples (centred where possible, one-sided at the ends),
    with Fornberg's weights for arbitrary spacing.  Truncation error: O(h^4)
    for the first derivative and O(h^3) for the second (O(h^4) where the grid
    is uniform and the stencil centred), h the local spacing, for smooth data;
    near a kink (a jump in the next derivative) it falls to O(h) for the
    highest derivative.  Data noise of size e is amplified to ~e/h and ~e/h^2.

    The returned error estimate is the largest difference from the 3-point
    (degree 2) result.  It is conservative: it estimates the 3-point error,
    which exceeds the 5-point error for smooth data by a factor ~1/h^2 and
    also near kinks (measured on the Sprint Z3 motion law, whose jerk jumps
    four times: 10x to 40x above the true error).

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing times [s], n >= 7.
    y : array_like, shape (n, k)

    Returns
    -------
    y_dot, y_ddot : ndarray, shape (n, k)
    error : (float, float)
        Conservative estimate of max |error| of y_dot and y_ddot (units of y per
        s and per s^2).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or len(t) < 7:
        raise ValueError("differentiate: need at least 7 samples to differentiate")
    if not np.all(np.diff(t) > 0):
        raise ValueError("differentiate: times must be strictly increasing")
    d1, d2 = _stencil_derivatives(t, y, 5)
    e1, e2 = _stencil_derivatives(t, y, 3)
    return d1, d2, (float(np.max(np.abs(d1 - e1))), float(np.max(np.abs(d2 - e2))))


def with_unit(name: str, unit: str) -> str:
    """A CSV header cell with its unit: ``with_unit("z_dot", "mm/s") == "z_dot[mm/s]"``.

    The header of every CSV file that parakin writes names each column so
    (``t[s]``, ``psi[rad]``, ``q1_ddot[m/s^2]``, ``f1[N]``, ``tau_m1[N m]``):
    one header line, which spreadsheets, ``pandas.read_csv`` and
    ``numpy.loadtxt(skiprows=1)`` read as it is.

    Parameters
    ----------
    name : str
        The column's name (``"z_dot"``).
    unit : str
        Its unit (``"mm/s"``; ``"N m"`` with a space, as SI writes products).

    Returns
    -------
    str
        The header cell.
    """
    return f"{name}[{unit}]"


def split_unit(cell: str) -> tuple[str, str | None]:
    """A CSV header cell as (name, unit): ``"z[mm]" -> ("z", "mm")``, ``"z" -> ("z", None)``.

    Spaces around the name and the unit are ignored (``"z [mm]"``); empty
    brackets mean no unit.

    Parameters
    ----------
    cell : str
        One cell of a CSV header.

    Returns
    -------
    name : str
    unit : str or None
        None when the cell states no unit.
    """
    cell = cell.strip()
    if cell.endswith("]") and "[" in cell:
        name, _, unit = cell[:-1].partition("[")
        return name.strip(), unit.strip() or None
    return cell, None


# names of the length units a file's lengths can be read in (metres per unit)
LENGTH_UNITS = {1.0: "m", 1e-3: "mm"}


def _expected_units(name: str, coordinates, units, length_scale) -> str | None:
    """The unit header cell ``name`` must state, or None when any is accepted."""
    if name == "t":
        return "s"
    for c, u in zip(coordinates, units, strict=True):
        for suffix, per in (("", ""), ("_dot", "/s"), ("_ddot", "/s^2")):
            if name == c + suffix:
                base = "rad" if u == "rad" else LENGTH_UNITS.get(float(length_scale))
                return None if base is None else base + per
    return None


class TrajectoryFileError(ValueError):
    """A trajectory CSV file cannot be used (message says why and where)."""


def read_trajectory_csv(path: str | os.PathLike, length_scale: float = 1.0,
                        coordinates: Sequence[str] = ("psi", "theta", "z"),
                        units: Sequence[str] = ("rad", "rad", "m")) -> Trajectory:
    """Read ``t`` and the generalized coordinates (and optionally their derivatives) from a CSV file.

    The header names the columns (any order; extra columns are ignored):
    ``t`` [s] and the coordinates (default the 3-PRS's ``psi, theta`` [rad],
    ``z`` [length unit]), optionally ``<name>_dot`` and ``<name>_ddot`` for
    every coordinate (all of a group, or none).  Missing groups are computed
    by :func:`differentiate`.  A header cell may state its unit as
    ``name[unit]`` (the CSV files parakin writes do: ``t[s]``, ``psi[rad]``,
    ``z[mm]``, ``z_dot[mm/s]``, ``z_ddot[mm/s^2]``); a stated unit must be
    the one the file is read in (s; rad; ``m`` for ``length_scale=1``, ``mm``
    for ``1e-3``), else the file is refused rather than misread.

    Parameters
    ----------
    path : path-like
    length_scale : float
        Metres per length unit of the file (1e-3 for mm).
    coordinates, units : sequences of str
        The mechanism's coordinate names and units ('rad' or 'm').

    Returns
    -------
    Trajectory
        ``t`` (n,) [s], ``g``, ``g_dot``, ``g_ddot`` (n, n_g) in SI units, and the
        finite-difference error estimate (None when the file gave the derivatives).

    Raises
    ------
    TrajectoryFileError
        Missing columns, non-numeric or non-finite values, unsorted or
        duplicate times, too few samples, a stated unit other than the one
        the file is read in.
    ValueError
        ``units`` and ``coordinates`` of different lengths.
    """
    path = Path(path)
    if len(tuple(units)) != len(tuple(coordinates)):
        raise ValueError(f"read_trajectory_csv: {len(tuple(coordinates))} coordinates need as many units, "
                         f"got {len(tuple(units))}")
    coordinates = tuple(coordinates)
    try:
        data, lines, given = _read(path, coordinates, units, length_scale)
    except csv_table.TableError as exc:
        raise TrajectoryFileError(str(exc)) from None
    t = data[:, 0]
    _check_times(path, t, lines)
    m = len(coordinates)
    scale = np.array([length_scale if u == "m" else 1.0 for u in units])
    g = data[:, 1:1 + m] * scale
    k = 1 + m
    gd = gdd = None
    if "dot" in given:
        gd = data[:, k:k + m] * scale
        k += m
    if "ddot" in given:
        gdd = data[:, k:k + m] * scale
    err = None
    if gd is None or gdd is None:
        d1, d2, (e1, e2) = differentiate(t, g)
        if gd is None:
            gd = d1
        if gdd is None:
            gdd = d2
        err = (e1 if "dot" not in given else 0.0, e2 if "ddot" not in given else 0.0)
    return Trajectory(t, g, gd, gdd, err)


# differentiate()'s work arrays per sample (stencil indices, weights, gathered values of both stencils;
# tracemalloc's peak over 1e5 samples of 3 coordinates: 0.33 KiB), with room
_DIFFERENTIATE_BYTES_PER_SAMPLE = 1024


def _read(path: Path, coordinates: tuple, units, length_scale) -> tuple[np.ndarray, np.ndarray, set]:
    """The wanted columns of the data lines (t, the coordinates, the derivative groups given),
    the line number of each and the groups given ("dot", "ddot"), read as :mod:`parakin.analysis.csv_table` does (bounded,
    streaming, budget-checked before allocating)."""
    raw, upper = csv_table.read_lines(path)
    numbered = csv_table.rows(path, raw)
    first = next(numbered, None)
    if first is None:
        raise TrajectoryFileError(f"{path}: empty file")
    cells, named, col, groups = _header(path, first[1], coordinates)
    wanted = ["t", *coordinates] + [n for names in groups.values() for n in names if n in col]
    _check_units(path, cells, named, col, wanted, coordinates, units, length_scale)
    # beyond the table: g, g_dot, g_ddot scaled, and differentiate()'s weights and work arrays
    per_row = 8 * 3 * len(coordinates) + _DIFFERENTIATE_BYTES_PER_SAMPLE * (len(wanted) < 1 + 3 * len(coordinates))
    data, lines = csv_table.read_table(path, numbered, upper - 1, len(cells), [col[name] for name in wanted],
                                       wanted, per_row)
    if len(data) < 7:
        raise TrajectoryFileError(f"{path}: need at least 7 samples, found {len(data)}")
    return data, lines, {k for k, names in groups.items() if names[0] in col}


def _header(path: Path, first: list, coordinates: tuple) -> tuple:
    """``(cells, named, col, groups)`` of the header line ``first``: its stripped cells, their
    ``(name, unit)``, the column of each name and the names of the derivative groups."""
    cells = [h.strip() for h in first]
    named = [split_unit(h) for h in cells]
    header = [n for n, _ in named]  # the names; the units are checked by _check_units
    missing = [c for c in ("t", *coordinates) if c not in header]
    if missing and len(header) == 1:
        sep = next((c for c in ";\t| " if c in header[0]), None)
        if sep is not None:
            raise TrajectoryFileError(f"{path}: fields must be separated by commas, the header uses {sep!r}")
    if missing:
        raise TrajectoryFileError(f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(cells)})")
    if len(set(header)) != len(header):
        raise TrajectoryFileError(f"{path}: duplicate column names in the header")
    col = {name: k for k, name in enumerate(header)}
    groups = {"dot": [f"{c}_dot" for c in coordinates], "ddot": [f"{c}_ddot" for c in coordinates]}
    for names in groups.values():
        present = [n for n in names if n in col]
        if present and len(present) != len(names):
            raise TrajectoryFileError(f"{path}: give all of {', '.join(names)} or none (found {', '.join(present)})")
    return cells, named, col, groups


def _check_units(path, cells, named, col, wanted, coordinates, units, length_scale) -> None:
    """Refuse a stated unit other than the one the file is read in."""
    for name in wanted:
        stated, expected = named[col[name]][1], _expected_units(name, coordinates, units, length_scale)
        if stated is not None and expected is not None and stated != expected:
            if expected.startswith("rad") or name == "t":
                hint = ""
            else:
                hint = (f"; a file in {stated.split('/')[0]} is read with the matching length unit "
                        f"(--length-unit, or length_scale in read_trajectory_csv)")
            raise TrajectoryFileError(f"{path}: column {cells[col[name]]} is in {stated}, but this file is read "
                                      f"with {name} in {expected}{hint}")


def _check_times(path, t, line) -> None:
    """Refuse duplicate or decreasing times ``t``; ``line``: the line number of each sample."""
    dt = np.diff(t)
    if np.any(dt == 0):
        k = int(np.flatnonzero(dt == 0)[0])
        raise TrajectoryFileError(f"{path}: duplicate time t = {t[k]:g} s at lines {line[k]} and {line[k + 1]}")
    if np.any(dt < 0):
        k = int(np.flatnonzero(dt < 0)[0])
        raise TrajectoryFileError(
            f"{path}: times are not increasing at line {line[k + 1]} (t = {t[k + 1]:g} s after {t[k]:g} s)")
