"""Angles on the command line, in one rule for every command.

Every angle is in degrees unless a unit is written (``10deg``, ``0.2rad``), every angular rate in
deg/s (``rad/s``, ``rpm``), every angular acceleration in deg/s^2 (``rad/s2``), a jerk in deg/s^3.
An option whose bare number meant radians before 0.4 (simulate's ``--psi-dot-max``, the angles of
``show``'s and ``export-mjcf``'s ``--pose``, the rates and limits of revolute actuators) must not
silently change meaning: there a bare number other than 0 is refused in one line that names the
units to write.  Lengths keep ``--length-unit``.  Everything is returned in SI (rad, rad/s, ...).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

import numpy as np

from parakin.cli._common import UsageError, coordinate_units

#: the release from which bare numbers are degrees everywhere (named in the refusals)
RELEASE = "0.4"

_DEG = math.pi / 180
#: angle units a value may end with, per power of time: their size in rad (per s, per s^2, per s^3)
ANGLE_SUFFIXES = ({"deg": _DEG, "rad": 1.0},
                  {"deg/s": _DEG, "rad/s": 1.0, "rpm": 2 * math.pi / 60},
                  {"deg/s2": _DEG, "rad/s2": 1.0, "deg/s^2": _DEG, "rad/s^2": 1.0},
                  {"deg/s3": _DEG, "rad/s3": 1.0, "deg/s^3": _DEG, "rad/s^3": 1.0})
#: the unit a bare number is in, per power of time (degrees, as the rule says)
BARE = ("deg", "deg/s", "deg/s2", "deg/s3")
#: what a bare number meant before 0.4 where it was radians
WAS_RAD = ("rad", "rad/s", "rad/s2", "rad/s3")


def _split(text: str, units: dict) -> tuple[str, str | None]:
    """(the number's text, its unit or None), spaces and case ignored: ``'14 RPM'`` -> ``('14', 'rpm')``."""
    t = text.strip().lower().replace(" ", "")
    unit = next((u for u in sorted(units, key=len, reverse=True) if t.endswith(u)), None)
    return (t[: -len(unit)] if unit else t), unit


def has_unit(text: str, per: int = 0) -> bool:
    """Whether ``text`` ends with an angle unit of :data:`ANGLE_SUFFIXES` (per s^per)."""
    return _split(text, ANGLE_SUFFIXES[per])[1] is not None


def _number(text: str, shown: str, kind: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{shown!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{shown!r} is not finite")
    if kind == "positive" and v <= 0:
        raise ValueError(f"{shown!r} must be positive")
    return v


def _write_a_unit(v: float, per: int) -> str:
    """The refusal of a bare number that meant rad (per s^per) before 0.4, with the value in the units to write."""
    was = WAS_RAD[per]
    ways = [f"{v:.4g}{was}", f"{v / _DEG:.4g}{BARE[per]}"] + ([f"{v * 60 / (2 * math.pi):.4g}rpm"] if per == 1 else [])
    return f"write a unit: {', '.join(ways[:-1])} or {ways[-1]} (bare numbers were {was} before {RELEASE})"


def angle_value(text: str, per: int = 0, kind: str = "any", legacy: bool = False) -> float:
    """An angle (``per`` 0), angular rate (1), acceleration (2) or jerk (3) typed as ``text`` in rad (per s^per).

    A bare number is in deg (per s^per); with ``legacy`` (it meant rad before 0.4) a bare number other than
    0 is refused.  ``kind`` 'positive': the value must be > 0.  A ValueError (one line) otherwise."""
    units = ANGLE_SUFFIXES[per]
    num, unit = _split(text, units)
    try:
        v = _number(num, text, kind)
    except ValueError as exc:
        bare = f"write one, bare numbers were {WAS_RAD[per]} before {RELEASE}" if legacy else BARE[per]
        raise ValueError(f"{exc} (a number, optionally with one of the units {', '.join(units)}; none: {bare})") from None
    if unit is None and legacy and v != 0:
        raise ValueError(_write_a_unit(v, per))
    return v * units[unit or BARE[per]]


def angle(per: int = 0, kind: str = "any", legacy: bool = False):
    """argparse option type of :func:`angle_value` (its value in rad, per s^per)."""
    def conv(text):
        try:
            return angle_value(text, per, kind, legacy)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return conv


def tokens(text: str) -> list[str]:
    """argparse option type of a comma-separated list whose entries may carry units (converted later,
    when the mechanism says which entries are angles)."""
    parts = [p.strip() for p in text.split(",")]
    if not all(parts):
        raise argparse.ArgumentTypeError(f"{text!r} has an empty entry (a comma-separated list of numbers)")
    return parts


def length_value(text: str, scale: float, lu: str, kind: str = "any") -> float:
    """A length (per s^per) typed bare in ``--length-unit`` (``lu``; ``scale`` its size in m) -> SI."""
    t = text.strip()
    try:
        return _number(t, t, kind) * scale
    except ValueError as exc:
        raise ValueError(f"{exc} (a length: a bare number, in --length-unit, here {lu})") from None


def coordinates_si(names: Sequence[str], units: Sequence[str], vals: Sequence[str], scale: float, lu: str,
                   legacy: bool = False) -> np.ndarray:
    """Pose coordinates typed as ``vals`` (their ``names`` and SI ``units`` 'm' or 'rad') -> SI: lengths
    bare in --length-unit, angles as :func:`angle_value` (``legacy``: a bare angle was rad before 0.4)."""
    out = []
    for name, unit, text in zip(names, units, vals, strict=True):
        try:
            out.append(length_value(text, scale, lu) if unit == "m" else angle_value(text, 0, "any", legacy))
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    return np.array(out)


def actuator_si(types: Sequence[str], vals: Sequence[str], per: int, scale: float, lu: str,
                kind: str = "any") -> np.ndarray:
    """Actuator values (displacements, rates, accelerations, jerks: ``per`` 0..3) typed as ``vals``, one
    for every actuator or one each (``types`` 'P' or 'R'; the count checked by the caller) -> SI (f,): a slider's bare in --length-unit
    (per s^per), a revolute actuator's an angle (per s^per) with a unit (bare numbers were rad before 0.4)."""
    texts = list(vals) * len(types) if len(vals) == 1 else list(vals)
    out = []
    for i, (ty, text) in enumerate(zip(types, texts, strict=True)):
        try:
            out.append(length_value(text, scale, lu, kind) if ty == "P" else angle_value(text, per, kind, legacy=True))
        except ValueError as exc:
            what = "slider" if ty == "P" else "revolute actuator"
            raise ValueError(f"actuator {i + 1} ({what}): {exc}") from None
    return np.array(out)


def pose_si(mech, vals: Sequence[str], opt: str, length, legacy: bool = False) -> np.ndarray:
    """A pose option (``--pose``, ``--g0``) of ``mech`` typed as ``vals`` (its :func:`tokens`) -> SI (n_g,), or a
    :class:`~parakin.cli._common.UsageError` naming the option and the coordinate (``length``: the run's
    :class:`~parakin.cli._common.LengthUnit`; ``legacy``: a bare angle there was rad before 0.4)."""
    names = mech.coordinates
    if len(vals) != len(names):
        raise UsageError(f"{opt} needs {len(names)} values ({','.join(names)}), got {len(vals)}")
    try:
        return coordinates_si(names, coordinate_units(mech), vals, length.scale, length.name,
                              legacy)
    except ValueError as exc:
        raise UsageError(f"{opt}: {exc}") from None


def per_actuator_si(mech, vals: Sequence[str] | None, opt: str, per: int, length, positive: bool = False,
                    default=None):
    """An actuator option (one value for every actuator or one each, its :func:`tokens`) -> SI (f,), as
    :func:`~parakin.cli._common.per_actuator` with the units of :func:`actuator_si` (``per``: the power of
    time: 0 displacements, 1 rates, 2 accelerations, 3 jerks); ``default`` when not given."""
    if vals is None:
        return default
    if len(vals) not in (1, mech.f):
        need = (f"one positive value or {mech.f} (one per actuator), got {len(vals)}" if positive
                else f"1 or {mech.f} values for {mech.name}, got {len(vals)}")
        raise UsageError(f"{opt} needs {need}")
    types = [lb.actuated_type for lb in mech.spec.limbs if lb.actuated]
    try:
        return actuator_si(types, vals, per, length.scale, length.name, "positive" if positive else "any")
    except ValueError as exc:
        raise UsageError(f"{opt}: {exc}") from None
