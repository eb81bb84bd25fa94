"""Moving bodies of a description: the platform and each limb's links (rigid-body dynamics).

A description declares the inertia of its moving bodies (joints are massless,
the base is fixed)::

    gravity = [0, 0, -9.81]          # optional, m/s^2 on base axes (the default)

    [platform]                       # body frame: origin O' (r), axes R
    mass = 60.0                      # kg
    com = [0, 0, 0.10]               # m, on the body axes, from the body origin
    inertia = { diag = [2.5, 2.5, 1.2] }   # kg m^2 about the com, body axes

    [[limbs.bodies]]                 # repeated per limb (and per foreach expansion)
    name = "rod {i}"                 # {var}: the limb's foreach variables (plain substitution)
    after = 2                        # moves with joints 1..2 of the limb (1 = at the base);
                                     # or a component label: "P", "R", "U1", "S2", "C_R"
    origin = "P"                     # body origin: a point expression of the limb
    axes = ["s3", "s2", "m"]         # columns of the body frame (or one matrix expression);
                                     # may be left out only for a body that only translates
    mass = 5.0
    com = ["l3/2", 0, 0]
    inertia = [["..", 0, 0], [0, "..", 0], [0, 0, ".."]]   # or { diag = [...] }

``origin`` and ``axes`` are expressions of the pose like the limb's points and
axes (evaluated with the limb's ``let`` names); ``mass``, ``com`` and
``inertia`` are expressions of the geometry parameters only (a rod's inertia
may depend on its length), evaluated at run time with the current geometry:
they are run-time inputs of the generated dynamics evaluators, not part of
the derivation.  The body axes must be orthonormal and right-handed (checked
by ``derive/`` at sample poses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from parakin.errors import DescriptionError
from parakin.mechanisms import resource_limits as limits
from parakin.mechanisms.expr import Expr, ExprError, compile_expr

__all__ = ["BodySpec", "DEFAULT_GRAVITY", "component_labels", "parse_platform", "parse_limb_bodies",
           "parse_gravity", "check_body_names", "inertia_table"]

DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
_INERTIA_KEYS = ("mass", "com", "inertia")


@dataclass(frozen=True)
class BodySpec:
    """One rigid body.

    ``count`` is the number of 1-DOF joint components (from the base) the body
    moves with; None for the platform (it moves with every limb).  ``axes`` is
    None (base axes: a translating body), one matrix expression, or three
    column expressions.  ``com`` (3) and ``inertia`` (3 x 3, about the com)
    are on the body axes."""

    name: str
    count: int | None
    origin: Expr
    axes: Expr | tuple[Expr, ...] | None
    mass: Expr
    com: tuple[Expr, ...]
    inertia: tuple[tuple[Expr, ...], ...]


def _err(where, msg):
    raise DescriptionError(f"{where}: {msg}")


def _expr(where, text) -> Expr:
    try:
        return compile_expr(text, where)
    except ExprError as exc:  # its message starts with `where` already: not again
        raise DescriptionError(str(exc)) from None


def component_labels(joints) -> list[str]:
    """Labels of a limb's 1-DOF joint components from the base (as in the limb model)."""
    out = []
    for j in joints:
        if j.type in ("P", "R", "H"):
            out.append(j.type)
        elif j.type == "C":
            out += ["C_R", "C_P"]
        else:
            out += [f"{j.type}{m + 1}" for m in range(j.dof)]
    return out


def _params_only(where, e: Expr, params) -> Expr:
    extra = e.names - set(params)
    if extra:
        _err(where, f"inertial values may use the geometry parameters only ({', '.join(params)}), "
                    f"not {', '.join(sorted(extra))}")
    return e


def inertia_table(where, table, params, *, defaults=None) -> tuple[Expr, tuple, tuple]:
    """``mass``, ``com`` and ``inertia`` of a body table as expressions of the parameters.

    ``defaults`` (mass, com, inertia) fills in missing keys (inertia override
    files); without it ``mass`` is required and com/inertia default to 0."""
    mass = defaults[0] if defaults else None
    com = defaults[1] if defaults else tuple(_expr(where, 0) for _ in range(3))
    inertia = defaults[2] if defaults else tuple(tuple(_expr(where, 0) for _ in range(3)) for _ in range(3))
    if "mass" in table:
        mass = _params_only(f"{where}.mass", _expr(f"{where}.mass", table["mass"]), params)
    elif mass is None:
        _err(where, "missing key mass [kg]")
    if "com" in table:
        c = table["com"]
        if not isinstance(c, list) or len(c) != 3:
            _err(f"{where}.com", "expected a list of 3 expressions (centre of mass on the body axes [m])")
        com = tuple(_params_only(f"{where}.com", _expr(f"{where}.com[{k}]", v), params) for k, v in enumerate(c))
    if "inertia" in table:
        t = table["inertia"]
        w = f"{where}.inertia"
        if isinstance(t, dict):
            if set(t) != {"diag"} or not isinstance(t["diag"], list) or len(t["diag"]) != 3:
                _err(w, "expected { diag = [Ixx, Iyy, Izz] } or a 3x3 list of lists [kg m^2]")
            d = [_params_only(w, _expr(f"{w}.diag[{k}]", v), params) for k, v in enumerate(t["diag"])]
            z = _expr(w, 0)
            inertia = ((d[0], z, z), (z, d[1], z), (z, z, d[2]))
        elif isinstance(t, list) and len(t) == 3 and all(isinstance(row, list) and len(row) == 3 for row in t):
            inertia = tuple(tuple(_params_only(w, _expr(f"{w}[{i}][{j}]", v), params) for j, v in enumerate(row))
                            for i, row in enumerate(t))
        else:
            _err(w, "expected { diag = [Ixx, Iyy, Izz] } or a 3x3 list of lists [kg m^2]")
    return mass, com, inertia


def _keys(where, table, allowed, required=()):
    if not isinstance(table, dict):
        _err(where, f"expected a table, got {type(table).__name__}")
    unknown = set(table) - set(allowed)
    if unknown:
        _err(where, f"unknown key(s) {', '.join(sorted(unknown))} (allowed: {', '.join(allowed)})")
    missing = [k for k in required if k not in table]
    if missing:
        _err(where, f"missing key(s) {', '.join(missing)}")


def parse_platform(where, table, params) -> BodySpec:
    """The ``[platform]`` table: the platform's body frame is O' with axes R."""
    _keys(where, table, ("mass", "com", "inertia", "doc"), ("mass",))
    mass, com, inertia = inertia_table(where, table, params)
    return BodySpec("platform", None, _expr(where, "r"), _expr(where, "R"), mass, com, inertia)


def parse_limb_bodies(where, bodies, joints, variables, params, fill) -> tuple[BodySpec, ...]:
    """The ``[[limbs.bodies]]`` of one (expanded) limb; ``fill(where, template, variables)``
    fills a name template (the description parser's safe substitution)."""
    if not isinstance(bodies, list):
        _err(where, "bodies must be an array of tables ([[limbs.bodies]])")
    if len(bodies) > limits.MAX_BODIES:
        _err(where, f"{len(bodies)} bodies exceed the limit of {limits.MAX_BODIES} per limb")
    labels = component_labels(joints)
    dofs = [j.dof for j in joints]
    out = []
    for k, b in enumerate(bodies):
        w = f"{where}.bodies[{k}]"
        _keys(w, b, ("name", "after", "origin", "axes", "mass", "com", "inertia", "doc"),
              ("name", "after", "origin", "mass"))
        name = fill(w, b["name"], variables)  # plain substitution, never str.format
        after = b["after"]
        if isinstance(after, bool) or not isinstance(after, (int, str)):
            _err(f"{w}.after", "expected a joint number (1 = the joint at the base) or a component label")
        if isinstance(after, int):
            if not 1 <= after <= len(joints):
                _err(f"{w}.after", f"joint number {after} is not in 1..{len(joints)}")
            count = sum(dofs[:after])
        else:
            if labels.count(after) != 1:
                _err(f"{w}.after", f"{after!r} is not exactly one of the limb's joint components "
                                   f"({', '.join(labels)})")
            count = labels.index(after) + 1
        axes = b.get("axes")
        if axes is None:
            moved = [lab for lab in labels[:count] if lab != "P" and lab != "C_P"]
            if moved:
                _err(w, f"the body rotates with {', '.join(moved)}: give its axes (3 column expressions)")
        elif isinstance(axes, str):
            axes = _expr(f"{w}.axes", axes)
        elif isinstance(axes, list) and len(axes) == 3:
            axes = tuple(_expr(f"{w}.axes[{m}]", a) for m, a in enumerate(axes))
        else:
            _err(f"{w}.axes", "expected 3 column expressions or one matrix expression")
        mass, com, inertia = inertia_table(w, b, params)
        out.append(BodySpec(name, count, _expr(f"{w}.origin", b["origin"]), axes, mass, com, inertia))
    return tuple(out)


def parse_gravity(where, value) -> tuple[float, float, float]:
    if not (isinstance(value, list) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        _err(where, "gravity must be a list of 3 numbers [m/s^2] on base axes")
    if not all(math.isfinite(v) for v in value):
        _err(where, "gravity must be finite")
    return tuple(float(v) for v in value)


def check_body_names(where, platform, limbs) -> None:
    """Body names are unique (they key the inertia overrides); limb bodies need a platform body."""
    names = [b.name for lb in limbs for b in lb.bodies]
    if names and platform is None:
        _err(where, "limb bodies are declared but not the [platform] body")
    if platform is not None:
        names.append(platform.name)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        _err(where, f"body names must be unique, repeated: {', '.join(dup)}")
