"""Run-time compliance values: the description's, overrides, checks (the inputs of the elastostatics).

The description's ``[limbs.compliance]`` (:mod:`parakin.mechanisms.compliance`)
gives each limb's actuator springs and beams as expressions of the geometry
parameters; they are evaluated with the current geometry, like the inertia.
Overrides (a dict, or a compliance file of the same tables, TOML, untrusted:
parsed with :mod:`tomllib`, every value through the description's expression
language)::

    actuator = 2.0e8                 # N/m (N m/rad): every actuated limb; or a list in series
    [actuators]                      # or per limb, by name
    "limb 1" = [3.0e8, 4.0e8]

    [beams."rod 1"]                  # by beam name: the keys given replace the description's
    E = 70e9
    section = { tube = [0.025, 0.004] }

    [bearings]                       # passive joints' bearings by limb name: replace the limb's
    "limb 1" = [{ joint = 2, translation = 4.0e8, rotation = 3.0e6 }]   # ([] : ideal joints)

Checks (:class:`ComplianceError`, a ValueError naming the limb and the beam):
finite positive stiffnesses and moduli within :data:`PLAUSIBLE`, positive
section sizes (a tube's wall less than its radius); at a pose
(:mod:`parakin.stiffness.model`) a beam of zero length and a section axis
along the beam.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from parakin import files
from parakin.errors import DescriptionError, FileAccessError
from parakin.formulas.backend import NUMPY
from parakin.mechanisms.compliance import (
    BeamSpec,
    BearingSpec,
    actuator_springs,
    parse_bearings,
    section_table,
)
from parakin.mechanisms.expr import ExprError

__all__ = ["ComplianceError", "PLAUSIBLE", "Beam", "Bearing", "LimbValues", "compliance_values",
           "load_compliance_file", "section_properties", "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 1_000_000  # a compliance file lists a few limbs and beams; refuse anything huge


class ComplianceError(ValueError):
    """Compliance values are invalid (the message names the limb or the beam and why)."""


#: ``quantity: (low, high, unit, why)``: a value outside is refused naming where it came from.
PLAUSIBLE = {
    "stiffness": (1.0, 1e13, "N/m or N m/rad", "1 N/m (a soft spring) to 1e13 (far beyond any drive: "
                  "a rigid one is left out of [limbs.compliance])"),
    "modulus": (1e6, 1e13, "Pa", "1 MPa (rubber) to 10 TPa (beyond diamond's 1.2 TPa)"),
    "size": (1e-6, 1e2, "m", "a radius, wall, width or height of 1 um to 100 m"),
    "area": (1e-12, 1e4, "m^2", "the areas of sections 1 um to 100 m across"),
    "second moment": (1e-24, 1e8, "m^4", "the second moments of sections 1 um to 100 m across"),
}


@dataclass(frozen=True)
class Beam:
    """A beam's values: ``spec`` (ends, orientation), E, G [Pa], A [m^2], Iy, Iz, J [m^4]."""

    spec: BeamSpec
    E: float
    G: float
    A: float
    Iy: float
    Iz: float
    J: float


@dataclass(frozen=True)
class Bearing:
    """A passive joint's bearing: ``spec`` (its joint), the compliances 1/k translational [m/N] and
    rotational [rad/(N m)] at the joint's point (0: rigid that way)."""

    spec: BearingSpec
    translation: float
    rotation: float


@dataclass(frozen=True)
class LimbValues:
    """A limb's compliance values: the actuator's compliance 1/k (sum over the springs in series)
    [m/N or rad/(N m)], 0 for a rigid or no drive; its beams; its passive joints' bearings."""

    name: str
    actuator_compliance: float
    beams: tuple[Beam, ...]
    bearings: tuple[Bearing, ...] = ()


def _check(quantity: str, value: float, where: str) -> float:
    low, high, unit, why = PLAUSIBLE[quantity]
    if not (math.isfinite(value) and low <= value <= high):
        raise ComplianceError(f"{where}: {value!r} is outside {low:g}..{high:g} {unit} ({why})")
    return value


def _value(expr, geometry: dict, where: str) -> float:
    try:
        v = expr.evaluate(dict(geometry), NUMPY)
    except (ExprError, ZeroDivisionError, ValueError, OverflowError) as exc:
        raise ComplianceError(f"{where}: {exc}") from None
    if isinstance(v, tuple):
        raise ComplianceError(f"{where}: expected a number, got a vector")
    return float(v)


def section_properties(kind: str, sizes: tuple[float, ...], where: str) -> tuple[float, float, float, float]:
    """A, Iy, Iz, J [m^2, m^4] of a section (Iy: bending about the local y, the width's axis
    for a rectangle; J: Saint-Venant torsion constant).

    Circle of radius r: A = pi r^2, I = pi r^4 / 4, J = 2 I.  Tube (radius r, wall t): the
    difference of two circles.  Rectangle of width b (along local y) and height h:
    Iy = b h^3 / 12, Iz = h b^3 / 12, J = a c^3 (1/3 - 0.21 (c/a) (1 - c^4 / (12 a^4))) with
    a >= c the longer and shorter sides (Roark's Formulas for Stress and Strain, 7th ed.,
    Table 10.7 case 4, within 4 % of the exact series).
    """
    if kind == "general":  # A, Iy, Iz, J as given
        names = ("A", "Iy", "Iz", "J")
        return tuple(_check("area" if k == 0 else "second moment", s, f"{where}.{names[k]}")
                     for k, s in enumerate(sizes))
    for k, s in enumerate(sizes):
        _check("size", s, f"{where}[{k}]")
    if kind == "circle":
        r = sizes[0]
        i = math.pi * r**4 / 4
        return math.pi * r**2, i, i, 2 * i
    if kind == "tube":
        r, t = sizes
        if t >= r:
            raise ComplianceError(f"{where}: a tube's wall ({t} m) must be less than its radius ({r} m)")
        ri = r - t
        i = math.pi * (r**4 - ri**4) / 4
        return math.pi * (r**2 - ri**2), i, i, 2 * i
    b, h = sizes  # a rectangle
    a, c = max(b, h), min(b, h)
    return b * h, b * h**3 / 12, h * b**3 / 12, a * c**3 * (1 / 3 - 0.21 * c / a * (1 - c**4 / (12 * a**4)))


def _beam(b: BeamSpec, geometry: dict, where: str) -> Beam:
    w = f"{where}: beam {b.name!r}"
    E = _check("modulus", _value(b.E, geometry, f"{w}: E"), f"{w}: E")
    G = _check("modulus", _value(b.G, geometry, f"{w}: G"), f"{w}: G")
    sizes = tuple(_value(s, geometry, f"{w}: section") for s in b.sizes)
    return Beam(b, E, G, *section_properties(b.kind, sizes, f"{w}: section"))


def _bearing(b: BearingSpec, geometry: dict, where: str) -> Bearing:
    w = f"{where}: bearing of joint {b.joint + 1}"
    return Bearing(b, *(0.0 if e is None else _springs((e,), geometry, f"{w}: {key}")
                        for e, key in ((b.translation, "translation"), (b.rotation, "rotation"))))


def _springs(exprs, geometry: dict, where: str) -> float:
    return sum(1.0 / _check("stiffness", _value(e, geometry, where), where) for e in exprs)


def compliance_values(spec, geometry: dict, compliance=None, where: str = "compliance") -> tuple[LimbValues, ...]:
    """Every limb's compliance values at ``geometry``, the overrides applied and checked.

    Parameters
    ----------
    spec : MechanismSpec
        The description (its limbs' ``compliance``).
    geometry : dict
        Parameter values [m or rad] the expressions are evaluated with.
    compliance : None, dict, str or Path
        None: the description's values; a dict or a compliance file (the module docstring).
    where : str
        Named in messages.

    Returns
    -------
    tuple of LimbValues
        One per limb, in the order of ``spec.limbs``.

    Raises
    ------
    ComplianceError
        Unknown limb or beam names, unknown keys, or values out of range (naming them).
    """
    if isinstance(compliance, (str, Path)):
        compliance = load_compliance_file(compliance)
    over = _overrides(spec, compliance, where)
    out = []
    for lb in spec.limbs:
        lc = lb.compliance
        springs = over["actuators"].get(lb.name, over["actuator"] if lb.actuated else ())
        springs = springs if springs else (lc.actuator if lc is not None else ())
        beams = []
        for b in (lc.beams if lc is not None else ()):
            if b.name in over["beams"]:
                b = replace(b, **over["beams"][b.name])
            beams.append(_beam(b, geometry, f"{where}: {lb.name}"))
        declared = lc.bearings if lc is not None else ()
        bearings = tuple(_bearing(b, geometry, f"{where}: {lb.name}") for b in over["bearings"].get(lb.name, declared))
        out.append(LimbValues(lb.name, _springs(springs, geometry, f"{where}: {lb.name}: actuator"), tuple(beams),
                              bearings))
    return tuple(out)


def _overrides(spec, compliance, where: str) -> dict:
    """The overrides as expressions: ``{"actuator": springs, "actuators": {limb: springs},
    "beams": {beam: {field: value}}}``."""
    out: dict = {"actuator": (), "actuators": {}, "beams": {}, "bearings": {}}
    if compliance is None:
        return out
    if not isinstance(compliance, dict):
        raise ComplianceError(f"{where}: expected None, a dict or a compliance file (TOML), "
                              f"got {type(compliance).__name__}")
    unknown = set(compliance) - {"actuator", "actuators", "beams", "bearings"}
    if unknown:
        raise ComplianceError(f"{where}: unknown key(s) {', '.join(sorted(map(str, unknown)))} "
                              "(allowed: actuator, actuators, beams, bearings)")
    params = spec.parameter_names
    limbs = {lb.name: lb for lb in spec.limbs}
    beams = {b.name for lb in spec.limbs if lb.compliance is not None for b in lb.compliance.beams}
    try:
        if "actuator" in compliance:
            out["actuator"] = actuator_springs(f"{where}.actuator", _plain(compliance["actuator"]), params)
        for name, value in _table(compliance, "actuators", where).items():
            if name not in limbs or not limbs[name].actuated:
                raise ComplianceError(f"{where}.actuators: {name!r} is not an actuated limb "
                                      f"({', '.join(n for n, lb in limbs.items() if lb.actuated)})")
            out["actuators"][name] = actuator_springs(f"{where}.actuators.{name}", _plain(value), params)
        for name, table in _table(compliance, "beams", where).items():
            if name not in beams:
                raise ComplianceError(f"{where}.beams: {name!r} is not a beam ({', '.join(sorted(beams))})")
            out["beams"][name] = _beam_override(f"{where}.beams.{name}", table, params)
        for name, tables in _table(compliance, "bearings", where).items():
            if name not in limbs:
                raise ComplianceError(f"{where}.bearings: {name!r} is not a limb ({', '.join(limbs)})")
            out["bearings"][name] = parse_bearings(f"{where}.bearings.{name}", _plain(tables), limbs[name].joints,
                                                   params)
    except DescriptionError as exc:
        raise ComplianceError(str(exc)) from None
    return out


def _table(compliance: dict, key: str, where: str) -> dict:
    t = compliance.get(key, {})
    if not isinstance(t, dict):
        raise ComplianceError(f"{where}.{key}: expected a table by name")
    return t


def _beam_override(where: str, table, params) -> dict:
    if not isinstance(table, dict) or set(table) - {"E", "G", "section"}:
        raise ComplianceError(f"{where}: expected a table of E, G and section")
    out = {}
    for key in ("E", "G"):
        if key in table:
            out[key] = actuator_springs(f"{where}.{key}", _plain(table[key]), params)[0]
    if "section" in table:
        kind, sizes, axis = section_table(f"{where}.section", _plain(table["section"]), params)
        out.update(kind=kind, sizes=sizes, axis=axis)
    return out


def _plain(value):
    """Numbers and expression strings (nested in lists and tables) for the expression parser."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, bool) or not isinstance(value, (int, float, str)) and not hasattr(value, "__float__"):
        raise ComplianceError(f"expected numbers or expressions, got {value!r}")
    if isinstance(value, str):
        return value
    if not math.isfinite(float(value)):
        raise ComplianceError(f"values must be finite, got {value!r}")
    return float(value)


def load_compliance_file(path) -> dict:
    """Read a compliance file (TOML, the module docstring), at most :data:`MAX_FILE_BYTES`."""
    path = Path(path)
    try:
        text = files.read_bytes(path, limit=MAX_FILE_BYTES, what="compliance file").decode("utf-8")
    except FileAccessError as exc:
        raise ComplianceError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise ComplianceError(f"{path}: cannot read ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ComplianceError(f"{path}: not valid TOML ({exc})") from None
    except (RecursionError, MemoryError) as exc:
        raise ComplianceError(f"{path}: not readable TOML (nested too deeply: {type(exc).__name__})") from None
