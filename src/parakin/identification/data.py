"""Measured data for identification: a CSV of actuator positions and forces (or motor torques,
or currents), read bounded, differentiated with a stated zero-phase filter, and turned into poses.

Columns (any order, extra columns ignored; a header cell may state its unit, ``q1[mm]``): ``t`` [s];
the actuator positions ``q1 .. qf`` [m (or the file's length unit) or rad]; optionally all of
``q1_dot ..`` and all of ``q1_ddot ..``; and the measured effort, one group of: ``f1 .. ff``
(actuator forces [N or N m], what ``parakin simulate`` writes), ``tau_m1 ..`` (motor torques
[N m]) or ``i1 ..`` (motor currents [A]); with several groups the forces are read (or the one
asked for).

Rates and accelerations the file does not give are computed so (:func:`filtered_derivatives`):
a 4th-order Butterworth low-pass run forward and backward (:func:`scipy.signal.filtfilt`: zero
phase, effective order 8) at ``cutoff`` [Hz] on the positions, then central differences of
fourth order (five-point stencils; relative error (w h)^4 / 30 for the rate and (w h)^4 / 90
for the acceleration of a harmonic of angular frequency w at the step h, against (w h)^2 / 3
of nested second-order differences, which biased a 100 Hz record of a 2 s period motion by 16
standard deviations); the samples within three cutoff periods of either end are dropped (the
filter's start-up).  The error these rates carry is estimated (:func:`reference_derivatives`):
the same positions through the filter "twiced" (its in-band error squared) and sixth-order
stencils (their error (w h)^2 / 5 times smaller); :func:`~parakin.identification.run.identify`
fits both and reports the difference of the two estimates as the rates' error, added to the
standard deviations (module docstring of :mod:`parakin.identification.run`).

The measured efforts are not filtered.  Filtering the forces and the regressor's columns with
the same low-pass, then decimating (Gautier's "parallel filtering": M. Gautier, "Dynamic
identification of robots with power model", ICRA 1997; W. Khalil and E. Dombre, *Modeling,
Identification and Control of Robots*, 2002, ch. 12; FIGAROH's ``low_pass_filter_data`` runs
the same zero-phase Butterworth on positions and forces) removes what lies above the band of
the motion, a torque ripple or noise the model does not have; it cannot remove an error of the
rates inside that band, which is where the differences' error lies (measured: nested
second-order differences at 100 Hz biased an estimate by 16 standard deviations, 19 with
parallel filtering and decimation by 2).  With white noise on the forces, filtering them only
correlates the samples the standard deviations take as independent.
The samples must be uniform in time (within 1e-6 of the mean step).

The poses: forward kinematics of every q (:meth:`~parakin.mechanism.Mechanism.forward_kinematics`),
then ``g_dot = J_q^-1 q_dot`` and ``g_ddot = J_q^-1 (q_ddot - c)`` with ``J_q = dq/dg`` and
``c`` the actuator accelerations of ``(g, g_dot)`` at ``g_ddot = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from parakin import inputs
from parakin.analysis import csv_table
from parakin.analysis.trajectory import split_unit
from parakin.identification.estimate import IdentificationError
from parakin.runtime.evaluators import DEFAULT_BACKEND

__all__ = ["Measurement", "read_measurements", "measurement_from_positions", "filtered_derivatives",
           "reference_derivatives", "poses", "EFFORTS"]

EFFORTS = {"f": "force", "tau_m": "torque", "i": "current"}
"""Column prefix of each kind of measured effort."""

FK_TOL = 1e-14
"""Forward kinematics' tolerance on q [m or rad]: 100 rounding units at 1 m (a sample that rounding
keeps above it is solved to the default tolerance instead).  The default 1e-12
leaves pose errors of 5e-12, which bias noise-free estimates by 2e-8 relative (measured on the
3-PRS); 1e-14 brings them to 1e-11."""

_SETTLE = 3  # cutoff periods dropped at either end: the filter's start-up (measured below 1e-4 after 3)

_UNIFORM = 1e-6  # relative deviation of a time step from the mean the filter accepts


@dataclass(frozen=True)
class Measurement:
    """Measured actuator motion and effort, SI units.

    Attributes
    ----------
    t : ndarray, shape (n,)
        [s], strictly increasing.
    q, q_dot, q_ddot : ndarray, shape (n, f)
        Actuator positions, rates, accelerations [m or rad, per s, per s^2].
    effort : ndarray, shape (n, f)
        The measured forces [N or N m], motor torques [N m] or currents [A].
    kind : {'force', 'torque', 'current'}
    filter : str or None
        How the rates and accelerations were computed (None: measured).
    reference : tuple of 3 ndarray (n, f), optional
        Positions, rates and accelerations of the more accurate reference scheme
        (:func:`reference_derivatives`) where the rates were computed: the rates' error
        estimate of :func:`~parakin.identification.run.identify`.

    Raises
    ------
    IdentificationError
        Arrays of other shapes, non-finite values, times not increasing, an unknown ``kind``
        (one line naming the argument).
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    q_ddot: np.ndarray
    effort: np.ndarray
    kind: str
    filter: str | None = None
    reference: tuple | None = None

    def __post_init__(self):
        if self.kind not in EFFORTS.values():
            raise IdentificationError(f"Measurement: kind must be one of {', '.join(EFFORTS.values())} "
                                      f"(forces, motor torques, currents), got {self.kind!r}")
        t = _finite_array("t", self.t, 1)
        if len(t) < 2 or not np.all(np.diff(t) > 0):
            raise IdentificationError(f"Measurement: t must be at least 2 strictly increasing times [s], got "
                                      f"{len(t)} {'samples' if len(t) < 2 else 'not increasing'}")
        object.__setattr__(self, "t", t)
        q = _finite_array("q", self.q, 2)
        try:  # (the one shape check and its wording: parakin.inputs)
            inputs.real_array(q, "q", "Measurement", (len(t), "f"), nonempty=True, batched=False,
                              hint=" (one row per time of t)")
        except ValueError as e:
            raise IdentificationError(str(e)) from None
        object.__setattr__(self, "q", q)
        for name in ("q_dot", "q_ddot", "effort"):
            a = _finite_array(name, getattr(self, name), 2)
            if a.shape != q.shape:
                raise IdentificationError(f"Measurement: {name} must have the shape of q, {q.shape}, got {a.shape}")
            object.__setattr__(self, name, a)
        if self.reference is not None:
            ref = tuple(_finite_array("reference", a, 2) for a in self.reference)
            if len(ref) != 3 or any(a.shape != q.shape for a in ref):
                raise IdentificationError(f"Measurement: reference must be 3 arrays of the shape of q, {q.shape}")
            object.__setattr__(self, "reference", ref)


def _finite_array(name: str, value, ndim: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise IdentificationError(f"Measurement: {name} must be an array of numbers") from None
    if a.ndim != ndim:
        raise IdentificationError(f"Measurement: {name} must be a {ndim}-d array "
                                  f"({'(n,)' if ndim == 1 else '(n, f)'}), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise IdentificationError(f"Measurement: {name} has NaN or infinite values")
    return a


def measurement_from_positions(t, q, effort, kind: str = "force", cutoff: float | None = None) -> Measurement:
    """A :class:`Measurement` of positions and efforts only: rates and accelerations by
    :func:`filtered_derivatives`, the reference scheme's by :func:`reference_derivatives`, the
    filter's start-up samples dropped.

    Parameters
    ----------
    t : array_like, shape (n,)
        Uniform times [s].
    q, effort : array_like, shape (n, f)
        Actuator positions [m or rad] and efforts (as :class:`Measurement`).
    kind : {'force', 'torque', 'current'}
    cutoff : float, optional
        [Hz]; default a tenth of the sampling rate.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    q_f, qd, qdd, keep, how = filtered_derivatives(t, q, cutoff)
    ref = reference_derivatives(t, q, cutoff)
    return Measurement(t[keep], q_f[keep], qd[keep], qdd[keep], np.asarray(effort, dtype=float)[keep], kind, how,
                       tuple(a[keep] for a in ref))


def read_measurements(path, f: int, *, actuator_units=None, length_scale: float = 1.0,
                      cutoff: float | None = None, effort: str | None = None) -> Measurement:
    """A measured CSV (columns in the module docstring) as a :class:`Measurement`.

    Parameters
    ----------
    path : path-like
    f : int
        The mechanism's actuators.
    actuator_units : sequence of str, optional
        'm' or 'rad' per actuator (default all 'm').
    length_scale : float
        Metres per length unit of the file (1e-3 for mm).
    cutoff : float, optional
        Low-pass cutoff [Hz] for the derivatives the file lacks (default a tenth of the sampling rate).
    effort : {'f', 'tau_m', 'i'}, optional
        The effort columns to read (default: the one group the file has; the forces when it has
        several, as ``parakin simulate``'s output).

    Raises
    ------
    IdentificationError
        Missing or partial column groups, a stated unit other than the one read, bad cells,
        unsorted times, too few samples (csv_table's checks and bounds apply).
    """
    path = Path(path)
    units = list(actuator_units or ["m"] * f)
    try:
        raw, upper = csv_table.read_lines(path, what="measurement CSV")
        numbered = csv_table.rows(path, raw)
        first = next(numbered, None)
        if first is None:
            raise IdentificationError(f"{path}: empty file")
        named = [split_unit(c) for c in first[1]]
        col = {n: k for k, (n, _) in enumerate(named)}
        wanted, kind = _columns(path, col, f, effort)
        _check_units(path, named, col, wanted, units, length_scale, kind)
        data, _ = csv_table.read_table(path, numbered, upper - 1, len(named), [col[w] for w in wanted], wanted,
                                       8 * 8 * f)
    except csv_table.TableError as exc:
        raise IdentificationError(str(exc)) from None
    if len(data) < 16:
        raise IdentificationError(f"{path}: need at least 16 samples, found {len(data)}")
    t = data[:, 0]
    if not np.all(np.diff(t) > 0):
        raise IdentificationError(f"{path}: times must be strictly increasing")
    scale = np.array([length_scale if u == "m" else 1.0 for u in units])
    q = data[:, 1:1 + f] * scale
    rest = data[:, 1 + f:]
    given = len(wanted) - 1 - 2 * f  # q and the effort, plus f or 2f derivative columns
    effort = rest[:, -f:]
    if given == 2 * f:
        if cutoff is not None:
            raise IdentificationError(f"{path}: the file gives the rates and accelerations (q1_dot.., q1_ddot..), "
                                      f"used as measured: a cutoff ({cutoff!r} Hz) filters only computed ones; "
                                      "leave it out")
        return Measurement(t, q, rest[:, :f] * scale, rest[:, f:2 * f] * scale, effort, kind)
    return measurement_from_positions(t, q, effort, kind, cutoff)


def _columns(path, col, f, effort=None) -> tuple[list[str], str]:
    q = [f"q{i + 1}" for i in range(f)]
    missing = [c for c in ["t", *q] if c not in col]
    if missing:
        raise IdentificationError(f"{path}: missing column(s) {', '.join(missing)} (t, q1..q{f} and the forces)")
    wanted = ["t", *q]
    for suffix in ("_dot", "_ddot"):
        names = [c + suffix for c in q]
        present = [n for n in names if n in col]
        if present and len(present) != f:
            raise IdentificationError(f"{path}: give all of {', '.join(names)} or none")
        if suffix == "_ddot" and present and "q1_dot" not in col:
            raise IdentificationError(f"{path}: accelerations q1_ddot.. need the rates q1_dot.. too")
        wanted += present
    if "q1_dot" in col and "q1_ddot" not in col:  # measured rates would be silently recomputed otherwise
        raise IdentificationError(f"{path}: rates q1_dot.. without accelerations q1_ddot..: give both, or leave "
                                  "the rates out to compute both from the positions")
    kinds = [p for p in EFFORTS if all(f"{p}{i + 1}" in col for i in range(f))]
    if effort is not None:
        kinds = [p for p in kinds if p == effort]
    elif "f" in kinds:  # forces first: parakin simulate writes them with the motor torques
        kinds = ["f"]
    if len(kinds) != 1:
        found = ", ".join(kinds) or "none"
        raise IdentificationError(f"{path}: give one group of measured efforts, f1..f{f} (actuator forces), "
                                  f"tau_m1..tau_m{f} (motor torques) or i1..i{f} (currents); found {found}")
    return wanted + [f"{kinds[0]}{i + 1}" for i in range(f)], EFFORTS[kinds[0]]


def _check_units(path, named, col, wanted, units, length_scale, kind) -> None:
    length = {1.0: "m", 1e-3: "mm"}.get(float(length_scale))
    effort_unit = {"torque": "N m", "current": "A"}
    for name in wanted:
        stated = named[col[name]][1]
        if stated is None:
            continue
        if name == "t":
            expected = "s"
        elif name.startswith("q"):
            i = int(name[1:].split("_")[0]) - 1
            base = "rad" if units[i] == "rad" else length
            per = "/s^2" if name.endswith("_ddot") else "/s" if name.endswith("_dot") else ""
            expected = None if base is None else base + per
        elif kind == "force":
            i = int(name[1:]) - 1
            expected = "N m" if units[i] == "rad" else "N"
        else:
            expected = effort_unit[kind]
        if expected is not None and stated != expected:
            raise IdentificationError(f"{path}: column {name}[{stated}] is in {stated}, but this file is read with "
                                      f"{name} in {expected}")


def filtered_derivatives(t, x, cutoff: float | None = None, *, derivatives: bool = True):
    """Zero-phase low-pass filtered ``x`` and its first two derivatives (module docstring).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Uniform times [s].
    x : ndarray, shape (n, k)
    cutoff : float, optional
        [Hz], below the Nyquist frequency; default a tenth of the sampling rate.
    derivatives : bool
        Also the derivatives (else they are None).

    Returns
    -------
    x_f, x_dot, x_ddot : ndarray, shape (n, k)
        The derivatives by fourth-order central differences of ``x_f``.
    keep : slice
        The samples away from the ends (three cutoff periods).
    how : str
        The filter, stated.

    Raises
    ------
    IdentificationError
        Non-uniform times, a cutoff at or beyond the Nyquist frequency, too few samples.
    """
    h, fs, fc, trim = _sampling(t, cutoff)
    xf = _lowpass(x, fs, fc)
    how = (f"4th-order Butterworth low-pass at {fc:g} Hz run forward and backward (zero phase), "
           f"then 4th-order central differences; {trim} samples dropped at either end")
    if not derivatives:
        return xf, None, None, slice(trim, len(xf) - trim), how
    return xf, _differences(xf, h, 1, 4), _differences(xf, h, 2, 4), slice(trim, len(xf) - trim), how


def reference_derivatives(t, x, cutoff: float | None = None):
    """The reference scheme of the rates' error estimate: the same low-pass "twiced" (Tukey's
    twicing, ``2 B x - B B x``: the filter applied to its own residual and that added back) and
    sixth-order central differences (module docstring).

    Twicing squares the filter's in-band error, ``1 - |H|^2`` becomes ``(1 - |H|^2)^2``, and keeps
    its stop band: above the cutoff it passes twice the (already small) gain, so noise on the
    positions reaches the reference's rates about as much as the stated ones' (a filter at twice
    the cutoff would pass an octave more of it and report noise as the rates' error: measured, a
    1 kHz record of 1 um encoder steps with a 20 Hz cutoff warned on every draw).

    Returns
    -------
    x_f, x_dot, x_ddot : ndarray, shape (n, k)
        Valid on the samples :func:`filtered_derivatives` keeps for the same ``cutoff``.
    """
    h, fs, fc, _ = _sampling(t, cutoff)
    xf = _lowpass(x, fs, fc)
    xr = 2 * xf - _lowpass(xf, fs, fc)
    return xr, _differences(xr, h, 1, 6), _differences(xr, h, 2, 6)


def _sampling(t, cutoff):
    """(h [s], fs [Hz], the cutoff [Hz], samples dropped at either end) after the checks."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    h = float(dt.mean())
    if np.max(np.abs(dt - h)) > _UNIFORM * h:
        raise IdentificationError("computing rates needs uniformly sampled times (within 1e-6 of the mean step); "
                                  "resample the data or give q1_dot.. and q1_ddot..")
    fs = 1.0 / h
    fc = fs / 10 if cutoff is None else float(cutoff)
    if not (math.isfinite(fc) and 0 < fc < fs / 2):
        raise IdentificationError(f"the cutoff must be in (0, {fs / 2:g}) Hz (the Nyquist frequency), got {fc!r}")
    trim = math.ceil(_SETTLE * fs / fc)  # >= 7 samples: the widest stencil's 3 end samples are dropped too
    if len(t) <= 2 * trim + 8:
        raise IdentificationError(f"{len(t)} samples are too few for a {fc:g} Hz filter at {fs:g} Hz (it drops "
                                  f"{trim} samples at either end): record longer or raise the cutoff")
    return h, fs, fc, trim


def _lowpass(x, fs: float, fc: float) -> np.ndarray:
    import scipy.signal

    b, a = scipy.signal.butter(4, fc / (fs / 2))
    x = np.asarray(x, dtype=float)
    # padded by 20 cutoff periods (odd extension) rather than scipy's 15 samples: its start-up
    # then stays below 2e-4 of a slow signal's second derivative 3 periods in (measured)
    pad = min(len(x) - 1, 20 * math.ceil(fs / fc))
    return scipy.signal.filtfilt(b, a, x, axis=0, padlen=pad)


# central-difference stencils (offsets -m..m) and their denominators, by (derivative, order):
# the Taylor-series coefficients of Fornberg's tables (Math. Comp. 51, 1988, table 1)
_STENCILS = {(1, 4): ((1, -8, 0, 8, -1), 12), (2, 4): ((-1, 16, -30, 16, -1), 12),
             (1, 6): ((-1, 9, -45, 0, 45, -9, 1), 60), (2, 6): ((2, -27, 270, -490, 270, -27, 2), 180)}


def _differences(x: np.ndarray, h: float, derivative: int, order: int) -> np.ndarray:
    """The derivative of ``x`` (n, k) along axis 0 by a central stencil of ``order``; the ``order / 2``
    end samples by second-order one-sided differences (inside the samples dropped anyway)."""
    coeffs, den = _STENCILS[(derivative, order)]
    out = np.gradient(x, h, axis=0, edge_order=2)
    if derivative == 2:
        out = np.gradient(out, h, axis=0, edge_order=2)
    n, m = len(x), len(coeffs) // 2
    out[m:n - m] = sum(c * x[k:n - 2 * m + k] for k, c in enumerate(coeffs) if c) / (den * h**derivative)
    return out


def poses(mech: Any, q, q_dot, q_ddot, *, geometry: Any = None, g0=None, backend: str = DEFAULT_BACKEND):
    """Poses, coordinate rates and accelerations ``(g, g_dot, g_ddot)`` (n, n_g) of actuator data.

    Forward kinematics from ``g0`` (default the home pose) for every sample, then the rates and
    accelerations by the actuator Jacobian (module docstring).

    Raises
    ------
    IdentificationError
        A sample forward kinematics cannot solve or a singular one (the error names it).
    """
    try:
        q = np.asarray(q, dtype=float)
        res = mech.forward_kinematics(q, g0=g0, geometry=geometry, backend=backend, tol=FK_TOL, errors="mask")
        g, bad = np.array(res.value), ~np.asarray(res.valid)
        if bad.any():  # where rounding keeps the residual above 1e-14: the default tolerance (or its error)
            g[bad] = np.asarray(mech.forward_kinematics(q[bad], g0=g0, geometry=geometry, backend=backend))
        Jq = np.asarray(mech.actuator_jacobian(g, geometry=geometry))
        g_dot = np.linalg.solve(Jq, np.asarray(q_dot, dtype=float)[..., None])[..., 0]
        c = np.asarray(mech.inverse_acceleration(g, g_dot, np.zeros_like(g), geometry=geometry))
        g_ddot = np.linalg.solve(Jq, (np.asarray(q_ddot, dtype=float) - c)[..., None])[..., 0]
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise IdentificationError(f"the measured actuator positions: {exc}") from None
    return g, g_dot, g_ddot
