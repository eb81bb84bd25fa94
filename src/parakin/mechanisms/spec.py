"""Declarative descriptions of lower-mobility parallel manipulators.

A description (a TOML file read into these dataclasses) says, once:

* the geometry parameters (with defaults and units), the characteristic
  length that makes screws dimensionless, and the conditions any values of
  them must meet (``[[conditions]]``, e.g. the 3-PRS's |b - a| < l3);
* the generalized coordinates g, the constrained coordinates (if any) and the
  platform pose R(g, ...), r(g, ...) of O' (with the constraint equations the
  constrained coordinates must satisfy, solved by ``derive/``);
* every limb: named intermediate quantities (``let``: its closed-form inverse
  kinematics), its joints from the base as P, R, H, C, U, S (compositions of
  1-DOF screws) with axes and points in the base frame, which joint is
  actuated and its displacement, optional reach and transmission measures,
  constraint equations and restriction twists.

The wrenches of actuation and constraint are *not* part of a description:
``derive/`` finds them as reciprocal screws of each limb's twist system.

Both families of the paper are covered: (1) f constrained active limbs
(n_i < 6), (2) f unconstrained active limbs (n_i = 6) plus one properly
constrained passive limb.  The built-in descriptions (``parakin/mechanisms/*.toml`` in the
package) are the examples; "Description format" in the documentation is the reference.
The parsed description's types (:class:`MechanismSpec` and the types of its tables) are
defined in :mod:`parakin.mechanisms.spec_types` and re-exported here.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path

from parakin import files
from parakin.errors import DescriptionError, FileAccessError
from parakin.formulas.backend import NUMPY
from parakin.mechanisms import bodies as _bodies
from parakin.mechanisms import compliance as _compliance
from parakin.mechanisms import limit_table as _joint_limits
from parakin.mechanisms import resource_limits as limits
from parakin.mechanisms.expr import Expr, ExprError, compile_expr
from parakin.mechanisms.locate import with_line
from parakin.mechanisms.names import IDENTIFIER, unusable_reason
from parakin.mechanisms.spec_types import (
    JOINT_DOF,
    ConditionSpec,
    Coordinate,
    JointSpec,
    LimbSpec,
    MechanismSpec,
    Parameter,
    PoseSpec,
)

__all__ = ["DescriptionError", "Coordinate", "Parameter", "ConditionSpec", "JointSpec", "LimbSpec", "PoseSpec",
           "MechanismSpec", "load_description", "parse_description"]

RESERVED = {"pi", "R", "r", "sin", "cos", "tan", "sqrt", "atan2", "dot", "cross", "norm", "unit",
            "rot_x", "rot_y", "rot_z", "transpose", "abs", "revolute", "prismatic", "helical", "force"}


def _err(where, msg):
    raise DescriptionError(f"{where}: {msg}")


def _keys(where, table, allowed, required=()):
    if not isinstance(table, dict):
        _err(where, f"expected a table, got {type(table).__name__}")
    unknown = set(table) - set(allowed)
    if unknown:
        _err(where, f"unknown key(s) {', '.join(sorted(unknown))} (allowed: {', '.join(allowed)})")
    missing = [k for k in required if k not in table]
    if missing:
        _err(where, f"missing key(s) {', '.join(missing)}")


def _expr(where, text) -> Expr:
    try:
        return compile_expr(text, where)
    except ExprError as exc:
        raise DescriptionError(str(exc)) from None


def _name(where, value, generated: bool = True):
    """A name that becomes an identifier of generated code (see :mod:`.names`); ``generated=False``
    for ``let``/``foreach`` names, which the generated code only uses with the limb number appended."""
    reason = "one of the expression language's words" if value in RESERVED else unusable_reason(value)
    if reason and not generated and IDENTIFIER.fullmatch(value) and reason == "used by the generated code itself":
        reason = None
    if reason:
        _err(where, f"{str(value)[:40]!r} is not a usable name: {reason}")
    return value


def _text(where, value, limit=limits.MAX_TEXT_CHARS) -> str:
    """A free-text field (title, doc, ...): a string of bounded length; it reaches generated code
    only as an escaped literal (derive/literals.py)."""
    if not isinstance(value, str):
        _err(where, f"expected a string, got {type(value).__name__}")
    if len(value) > limit:
        _err(where, f"text of {len(value)} characters exceeds the limit of {limit}")
    return value


def _count(where, items, limit, what):
    if len(items) > limit:
        _err(where, f"{len(items)} {what} exceed the limit of {limit}")
    return items


_PLACEHOLDER = re.compile(r"\{([^{}]*)\}")


def _fill(where, template, variables: dict) -> str:
    """A limb name template ``"leg {i}"``: each ``{var}`` replaced by the value of a ``foreach``
    variable (or ``{index}``, the limb's number); plain substitution, never ``str.format``
    (whose field syntax reaches attributes and pads to any width)."""
    template = _text(f"{where}.name", template, limits.MAX_LIMB_NAME_CHARS)

    def value(match):
        key = match.group(1)
        if key not in variables:
            _err(f"{where}.name", f"template {template!r}: {{{key[:40]}}} is not a loop variable "
                 f"(use {', '.join('{' + k + '}' for k in variables)})")
        return str(variables[key])

    name = _PLACEHOLDER.sub(value, template)
    if "{" in _PLACEHOLDER.sub("", template) or "}" in _PLACEHOLDER.sub("", template):
        _err(f"{where}.name", f"template {template!r}: unmatched brace")
    return _text(f"{where}.name", name, limits.MAX_LIMB_NAME_CHARS)


def _joint(where, table) -> JointSpec:
    _keys(where, table, ("type", "axis", "axes", "point", "pitch", "actuated"), ("type",))
    jt = table["type"]
    if jt not in JOINT_DOF:
        _err(f"{where}.type", f"joint type {str(jt)[:40]!r} is not one of {', '.join(JOINT_DOF)}")
    if "axis" in table and "axes" in table:
        _err(where, "give axis or axes, not both")
    raw = table.get("axes", [table["axis"]] if "axis" in table else [])
    if not isinstance(raw, list):
        _err(where, "axes must be a list of expressions")
    axes = tuple(_expr(f"{where}.axes", a) for a in raw)
    want = {"P": 1, "R": 1, "H": 1, "C": 1, "U": 2, "S": 3}[jt]
    if not (len(axes) == want or (jt == "S" and not axes)):
        _err(where, f"a {jt} joint needs {want} axis expression(s), got {len(axes)}")
    needs_point = jt != "P"
    if needs_point and "point" not in table:
        _err(where, f"a {jt} joint needs a point on its axis")
    if jt == "P" and "point" in table:
        _err(where, "a P joint has no point (its twist is (s; 0))")
    if (jt == "H") != ("pitch" in table):
        _err(where, "pitch is required for H joints and only for them")
    act = table.get("actuated", False)
    if not isinstance(act, bool):
        _err(where, "actuated must be true or false")
    if act and jt not in ("P", "R", "H"):
        _err(where, f"only a 1-DOF joint (P, R, H) can be actuated, not {jt}")
    return JointSpec(jt, axes, _expr(f"{where}.point", table["point"]) if "point" in table else None,
                     _expr(f"{where}.pitch", table["pitch"]) if "pitch" in table else None, act)


def _expand_limbs(where, table) -> list[tuple[dict, dict]]:
    """A ``[[limbs]]`` table as (limb table, ``foreach`` variables) pairs, one per expanded limb."""
    if not isinstance(table, dict):
        _err(where, f"expected a table, got {type(table).__name__}")
    if "foreach" not in table:
        return [(table, {})]
    loop = table["foreach"]
    if not isinstance(loop, dict) or not loop:
        _err(where, "foreach must be a table of equally long lists")
    lengths = {len(v) if isinstance(v, list) else -1 for v in loop.values()}
    if len(lengths) != 1 or -1 in lengths:
        _err(where, "foreach lists must all have the same length")
    count = lengths.pop()
    if count > limits.MAX_FOREACH:
        _err(f"{where}.foreach", f"{count} values exceed the limit of {limits.MAX_FOREACH}")
    for name in loop:
        _name(f"{where}.foreach", name, generated=False)
    out = []
    for k in range(count):
        variables = {name: values[k] for name, values in loop.items()}
        t = {key: val for key, val in table.items() if key != "foreach"}
        t["name"] = _fill(where, table.get("name", "limb {index}"), dict(variables, index=k + 1))
        out.append((t, variables))
    return out


def _limb(where, table, taken: set, params=(), variables=None, path="") -> LimbSpec:
    allowed = ("name", "let", "joints", "actuator", "reach", "reach_doc", "shortfall", "transmission",
               "transmission_doc", "constraints", "restriction", "reference", "wrenches", "bodies", "limits",
               "compliance")
    _keys(where, table, allowed, ("joints",))
    variables = variables or {}
    lets = []
    for name, value in variables.items():
        lets.append((_name(f"{where}.foreach", name, generated=False), _expr(f"{where}.foreach.{name}", value)))
    let_table = table.get("let") or {}
    if not isinstance(let_table, dict):
        _err(f"{where}.let", "expected a table of name = expression")
    _count(f"{where}.let", let_table, limits.MAX_LETS, "names")
    for name, value in let_table.items():
        if name in taken:
            _err(f"{where}.let", f"{name!r} would shadow a parameter or coordinate")
        lets.append((_name(f"{where}.let", name, generated=False), _expr(f"{where}.let.{name}", value)))
    if not isinstance(table["joints"], list):
        _err(f"{where}.joints", "expected an array of tables [[limbs.joints]]")
    _count(f"{where}.joints", table["joints"], limits.MAX_JOINTS, "joints")
    joints = tuple(_joint(f"{where}.joints[{k}]", j) for k, j in enumerate(table["joints"]))
    if not joints:
        _err(where, "a limb needs at least one joint")
    n_act = sum(j.actuated for j in joints)
    if n_act > 1:
        _err(where, "at most one joint of a limb is actuated")
    if n_act and "actuator" not in table:
        _err(where, "an actuated limb needs `actuator`, the expression of the actuated joint's displacement")
    if not n_act and "actuator" in table:
        _err(where, "`actuator` given but no joint is actuated")
    n = sum(j.dof for j in joints)
    if n > 6:
        _err(where, f"connectivity {n} > 6")

    def opt(key):
        return _expr(f"{where}.{key}", table[key]) if key in table else None

    def many(key):
        val = table.get(key, [])
        if not isinstance(val, list):
            _err(f"{where}.{key}", "expected a list of expressions")
        return tuple(_expr(f"{where}.{key}[{k}]", v) for k, v in enumerate(val))

    restriction = many("restriction")
    if restriction and len(restriction) != 6 - n:
        _err(where, f"{6 - n} restriction twists complete {n} joint twists; got {len(restriction)}")
    if not restriction and n < 5:
        _err(where, f"a limb with {n} < 5 joints needs its {6 - n} restriction twists (`restriction`)")
    wrenches = many("wrenches")
    if wrenches and len(wrenches) != 6:
        _err(where, f"`wrenches` gives the 6 reciprocal wrenches of J_i^-1 (one per generalized twist), got {len(wrenches)}")
    bodies = _bodies.parse_limb_bodies(where, table.get("bodies", []), joints, variables, params, _fill)
    name = _text(f"{where}.name", table.get("name", where), limits.MAX_LIMB_NAME_CHARS)
    joint_limits = _joint_limits.parse_limb_limits(f"{where}.limits", table.get("limits", {}), _expr, _err, _keys,
                                                   _text)
    if joint_limits.stroke is not None and n_act == 0:
        _err(f"{where}.limits.stroke", "a stroke limit needs an actuated joint")
    compliance = _compliance.parse_limb_compliance(f"{where}.compliance", table.get("compliance"), joints,
                                                   variables, params, _fill)
    return LimbSpec(name, tuple(lets), joints, opt("actuator"), opt("reach"),
                    _text(f"{where}.reach_doc", table.get("reach_doc", "")), opt("shortfall"), opt("transmission"),
                    _text(f"{where}.transmission_doc", table.get("transmission_doc", "")), many("constraints"),
                    restriction, opt("reference"), wrenches, bodies, joint_limits, path, compliance)


def _canonical(where, table, coords):
    """``pose.canonical``: periodic angles, and a coordinate kept >= 0 by a map
    to the same pose (e.g. the 3-PRS's (psi, theta) -> (psi + pi, -theta))."""
    _keys(where, table, ("periodic", "nonnegative", "flip"))
    units = {c.name: c.unit for c in coords}
    periodic = table.get("periodic", [])
    if not isinstance(periodic, list) or any(units.get(k) != "rad" for k in periodic):
        _err(where, f"periodic must list angle coordinates (unit rad), got {periodic!r}")
    nonneg = table.get("nonnegative")
    flip = table.get("flip", {})
    if (nonneg is None) != (not flip):
        _err(where, "nonnegative and flip go together: the coordinate, and the map to the same pose that negates it")
    if nonneg is not None and nonneg not in units:
        _err(where, f"nonnegative must name a coordinate, got {nonneg!r}")
    if not isinstance(flip, dict) or any(k not in units for k in flip):
        _err(where, f"flip maps coordinates to expressions of the coordinates, got {flip!r}")
    exprs = tuple((k, _expr(f"{where}.flip.{k}", v)) for k, v in flip.items())
    for k, e in exprs:
        if not e.names <= set(units):
            _err(f"{where}.flip.{k}", f"may use the coordinates only, not {', '.join(sorted(e.names - set(units)))}")
    return tuple(periodic), nonneg, exprs


def parse_description(data: dict, source: str = "", text: str = "") -> MechanismSpec:
    """Build a :class:`MechanismSpec` from a parsed TOML document.

    Parameters
    ----------
    data : dict
        The document (``tomllib.loads`` of the file).
    source : str
        Where it came from (for messages).
    text : str
        The file's text (bounded; hashed into generated/).

    Returns
    -------
    MechanismSpec

    Raises
    ------
    DescriptionError
        Anything wrong with the description, including a malformed value deep inside (a string
        where a table belongs) and every limit of :mod:`parakin.mechanisms.resource_limits`.
    """
    where = source or "description"
    if len(text) > limits.MAX_FILE_BYTES:
        _err(where, f"description of {len(text)} characters exceeds the limit of {limits.MAX_FILE_BYTES} bytes")
    try:
        return _parse(data, where, source, text)
    except DescriptionError as exc:  # `file.key: message` -> `file:line: key: message` (tomllib gives no positions)
        raise DescriptionError(with_line(str(exc), where, text)) from None
    except (TypeError, AttributeError, KeyError, IndexError) as exc:  # a value of the wrong kind somewhere
        raise DescriptionError(f"{where}: malformed description ({type(exc).__name__}: {str(exc)[:200]})") from None
    except (RecursionError, MemoryError, OverflowError) as exc:
        raise DescriptionError(f"{where}: description too large or too deeply nested ({type(exc).__name__}; "
                               "see parakin.mechanisms.resource_limits)") from None


def _parse(data: dict, where: str, source: str, text: str) -> MechanismSpec:
    _keys(where, data, ("name", "title", "family", "description", "length", "parameters", "pose", "limbs",
                        "workspace", "conditions", "platform", "gravity"), ("name", "family", "parameters", "pose",
                                                                              "limbs"))
    name = data["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]{0,63}", name):
        _err(f"{where}.name", f"name {str(name)[:80]!r} must be lower-case letters, digits and _, at most 64, "
             "starting with a letter (it names generated files and C symbols)")
    _name(f"{where}.name", name)
    title = _text(f"{where}.title", data.get("title", name), 1000)
    for key in ("parameters", "limbs"):
        if not isinstance(data[key], list):
            _err(f"{where}.{key}", "expected an array of tables")
    params = _parameters(f"{where}.parameters", data["parameters"])
    pnames = [p.name for p in params]
    length = data.get("length", pnames[0] if pnames else "")
    if length not in pnames:
        _err(where, f"length must name a parameter (the characteristic length), got {length!r}")
    pspec, taken = _pose(f"{where}.pose", data["pose"], pnames)
    limbs = []
    for k, lt in enumerate(data["limbs"]):
        for expanded, variables in _expand_limbs(f"{where}.limbs[{k}]", lt):
            limbs.append(_limb(f"{where}.limbs[{k}] ({expanded.get('name', '')})", expanded, taken, pnames,
                               variables, f"limbs[{k}]"))
            _count(f"{where}.limbs", limbs, limits.MAX_LIMBS, "limbs")
    _check_structure(where, data["family"], limbs, pspec)
    ws = []
    for k, v in (data.get("workspace") or {}).items():
        if k not in [c.name for c in pspec.coordinates] or not (isinstance(v, list) and len(v) == 2 and v[0] <= v[1]):
            _err(f"{where}.workspace", f"{k}: expected a coordinate name with [low, high]")
        ws.append((k, float(v[0]), float(v[1])))
    conditions = _conditions(f"{where}.conditions", data.get("conditions", []), params)
    platform = _bodies.parse_platform(f"{where}.platform", data["platform"], pnames) if "platform" in data else None
    _bodies.check_body_names(where, platform, limbs)
    _compliance.check_beam_names(where, limbs)
    gravity = _bodies.parse_gravity(f"{where}.gravity", data["gravity"]) if "gravity" in data else _bodies.DEFAULT_GRAVITY
    return MechanismSpec(name, title, data["family"], tuple(params), length, pspec, tuple(limbs),
                         tuple(ws), conditions, _text(f"{where}.description", data.get("description", "")), source,
                         text, platform, gravity)


SIGNS = {"positive": "a positive", "nonnegative": "a nonnegative", "any": "a"}
"""The sign ranges a parameter may declare (``sign``, default ``positive``), as messages write them."""


def _parameters(where, items) -> list[Parameter]:
    """``[[parameters]]``: names, defaults in their sign range, units m (a length) or rad (an angle)."""
    _count(where, items, limits.MAX_PARAMETERS, "parameters")
    params = []
    for k, p in enumerate(items):
        w = f"{where}[{k}]"
        _keys(w, p, ("name", "default", "unit", "sign", "doc"), ("name", "default"))
        unit, sign = p.get("unit", "m"), p.get("sign", "positive")
        if unit not in ("m", "rad"):
            _err(w, "unit must be 'm' (a length) or 'rad' (an angle)")
        if sign not in SIGNS:
            _err(w, f"sign must be {', '.join(repr(x) for x in SIGNS)}, got {str(sign)[:40]!r}")
        default = p["default"]
        if isinstance(default, bool) or not isinstance(default, (int, float)) or not in_range(float(default), sign):
            _err(w, f"default must be {SIGNS[sign]} number [{unit}] (sign = {sign!r}), finite")
        params.append(Parameter(_name(w, p["name"]), float(default), unit, _text(f"{w}.doc", p.get("doc", "")), sign))
    return params


def in_range(value: float, sign: str) -> bool:
    """Whether ``value`` is finite and in the sign range ``sign`` (a key of :data:`SIGNS`)."""
    finite = value == value and abs(value) != float("inf")
    return finite and (sign == "any" or value > 0 or (sign == "nonnegative" and value == 0))


def _pose(w, pose, pnames) -> tuple[PoseSpec, set]:
    """``[pose]``: the coordinates, the constrained ones, R and r, their closed forms, the home pose
    and the canonical chart; with the names a limb's ``let`` must not shadow."""
    _keys(w, pose, ("coordinates", "constrained", "R", "r", "solution", "home", "canonical"), ("coordinates", "R", "r"))
    if not isinstance(pose["coordinates"], list):
        _err(f"{w}.coordinates", "expected an array of tables")
    _count(f"{w}.coordinates", pose["coordinates"], limits.MAX_COORDINATES, "coordinates")
    _count(f"{w}.constrained", pose.get("constrained", []), limits.MAX_COORDINATES, "constrained coordinates")
    coords = []
    for k, c in enumerate(pose["coordinates"]):
        _keys(f"{w}.coordinates[{k}]", c, ("name", "unit", "doc"), ("name", "unit"))
        if c["unit"] not in ("rad", "m"):
            _err(f"{w}.coordinates[{k}]", "unit must be 'rad' or 'm'")
        coords.append(Coordinate(_name(f"{w}.coordinates[{k}].name", c["name"]), c["unit"],
                                 _text(f"{w}.coordinates[{k}].doc", c.get("doc", ""))))
    constrained = tuple(_name(f"{w}.constrained", c) for c in pose.get("constrained", []))
    taken = set(pnames) | {c.name for c in coords} | set(constrained)
    if len(taken) != len(pnames) + len(coords) + len(constrained):
        _err(w, "parameter, coordinate and constrained-coordinate names must be distinct")
    # the generated code's inputs also include <coordinate>_dot, <coordinate>_ddot, q<k>_dot, q<k>_ddot
    derived = {f"{c.name}{s}" for c in coords for s in ("_dot", "_ddot")}
    derived |= {f"q{k + 1}{s}" for k in range(len(coords)) for s in ("_dot", "_ddot")}
    clash = sorted(taken & derived)
    if clash:
        _err(w, f"{', '.join(clash)}: a name that the generated code gives to a rate or acceleration")
    solution = tuple((k, _expr(f"{w}.solution.{k}", v)) for k, v in (pose.get("solution") or {}).items())
    if solution and {k for k, _ in solution} != set(constrained):
        _err(w, "solution must give every constrained coordinate")
    home = tuple((k, float(v)) for k, v in (pose.get("home") or {}).items())
    return PoseSpec(tuple(coords), _expr(f"{w}.R", pose["R"]), _expr(f"{w}.r", pose["r"]), constrained,
                    solution, home, *_canonical(f"{w}.canonical", pose.get("canonical", {}), coords)), taken


def _check_structure(where, family, limbs, pose: PoseSpec) -> None:
    """The family's limbs, f actuators for the f coordinates, N >= 6 wrench rows, and enough
    constraint equations for the constrained coordinates."""
    f = sum(lb.actuated for lb in limbs)
    if family == 1:
        if not all(lb.actuated and lb.n < 6 for lb in limbs):
            _err(where, "family 1: every limb is actuated and constrained (n_i < 6)")
    elif family == 2:
        passive = [lb for lb in limbs if not lb.actuated]
        if len(passive) != 1 or not all(lb.n == 6 for lb in limbs if lb.actuated) or passive[0].n == 6:
            _err(where, "family 2: f unconstrained actuated limbs (n_i = 6) plus one constrained passive limb")
    else:
        _err(where, f"family must be 1 or 2, got {family!r}")
    if f != len(pose.coordinates):
        _err(where, f"{f} actuated joints for {len(pose.coordinates)} generalized coordinates")
    n_rows = f + sum(6 - lb.n for lb in limbs)
    if n_rows < 6:
        _err(where, f"N = f + sum(6 - n_i) = {n_rows} < 6: the wrenches cannot determine the platform twist")
    constraint_count = sum(len(lb.constraints) for lb in limbs)
    if pose.constrained and not pose.solution and constraint_count < len(pose.constrained):
        _err(where, f"{len(pose.constrained)} constrained coordinates but only {constraint_count} constraint equations")


def _conditions(where, items, params) -> tuple[ConditionSpec, ...]:
    """``[[conditions]]``: ``smaller < than``, expressions of the parameters only, met by their defaults."""
    pnames = [p.name for p in params]
    defaults = {p.name: p.default for p in params}
    if not isinstance(items, list):
        _err(where, "expected an array of tables [[conditions]]")
    _count(where, items, limits.MAX_CONDITIONS, "conditions")
    out = []
    for k, table in enumerate(items):
        w = f"{where}[{k}]"
        _keys(w, table, ("smaller", "than", "label", "unit", "doc"), ("smaller", "than"))
        sides = [_expr(f"{w}.{key}", table[key]) for key in ("smaller", "than")]
        for key, e in zip(("smaller", "than"), sides, strict=True):
            if not e.names <= set(pnames):
                _err(f"{w}.{key}", f"may use the parameters only, not {', '.join(sorted(e.names - set(pnames)))}")
        unit = table.get("unit", "m")
        if unit not in ("m", "rad", ""):
            _err(f"{w}.unit", "unit must be 'm', 'rad' or '' (dimensionless)")
        cond = ConditionSpec(sides[0], sides[1], _text(f"{w}.label", table.get("label", ""), 200), unit,
                             _text(f"{w}.doc", table.get("doc", "")))
        try:  # the description's own defaults must meet it
            lhs, rhs = (float(e.evaluate(defaults, NUMPY)) for e in sides)
        except ExprError as exc:
            raise DescriptionError(f"{w}: {exc}") from None
        if not lhs < rhs:
            _err(w, f"the default parameters do not meet it: {cond.label or cond.smaller.text} = {lhs:g} is not "
                 f"smaller than {cond.than.text} = {rhs:g}")
        out.append(cond)
    return tuple(out)


def load_description(path: str | os.PathLike) -> MechanismSpec:
    """Read a description file (TOML), bounded in size.

    Parameters
    ----------
    path : path-like
        The ``.toml`` file.

    Returns
    -------
    MechanismSpec

    Raises
    ------
    DescriptionError
        Unreadable, larger than the limit, not TOML, or not a valid description.
    """
    path = Path(path)
    try:  # a regular file, bounded: a huge file or /dev/zero must not fill memory, a FIFO must not hang
        text = files.read_bytes(path, limit=limits.MAX_FILE_BYTES, what="description file").decode("utf-8")
    except FileAccessError as exc:
        raise DescriptionError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise DescriptionError(f"{path}: cannot read ({exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(f"{path}: not valid TOML ({exc})") from None
    except (RecursionError, MemoryError) as exc:  # e.g. arrays nested thousands deep
        raise DescriptionError(f"{path}: not readable TOML (nested too deeply: {type(exc).__name__})") from None
    return parse_description(data, str(path), text)
