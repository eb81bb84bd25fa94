"""The compliance of a description's limbs: actuator springs and Euler-Bernoulli beams (elastostatics).

A limb may declare what deforms in it (the base and the platform are rigid; a
joint is ideal unless its bearing is given)::

    [limbs.compliance]
    actuator = 1.0e8                 # N/m along (N m/rad about) the actuated joint; or a list of
                                     # springs in series: [k_screw, k_nut, k_bearings]

    [[limbs.compliance.beams]]       # a straight Euler-Bernoulli beam between two limb points
    name = "rod {i}"                 # {var}: the limb's foreach variables
    after = 2                        # the link it is part of: it moves with joints 1..2 (or a
                                     # component label, as for [[limbs.bodies]])
    from = "P"                       # its ends: point expressions of the limb
    to = "A"
    E = 210e9                        # Young's and shear moduli [Pa]
    G = 81e9
    section = { circle = 0.02 }      # { circle = radius }, { tube = [radius, wall] },
                                     # { rectangle = [width, height], width_along = "s2" },
                                     # { A = .., Iy = .., Iz = .., J = .., y_along = "s2" }

    [[limbs.compliance.bearings]]    # a passive joint's bearing (optional; default: ideal)
    joint = 3                        # the joint number (1 = the joint at the base); it needs a point
    translation = 5.0e8              # N/m at the joint's point, in every direction (the joint's own
    rotation = 2.0e6                 # motion stays free); N m/rad about axes through its point
                                     # (either may be left out: rigid that way)

A bearing is a spring at the joint's point in series with the joint: isotropic
translational and rotational stiffnesses whose components along the joint's own
motion are idle (the free joint takes them), so only the directions the joint
does not move in deform (a revolute's radial, axial and tilt; a spherical
joint's translations).

``actuator``, ``E``, ``G``, the section's sizes and a bearing's stiffnesses are expressions of the
geometry parameters only (a rod's section may depend on its length),
evaluated at run time like the inertia (:mod:`parakin.stiffness.compliance`
checks the values and takes overrides); ``from``, ``to``, ``width_along`` and
``y_along`` are expressions of the pose like the limb's points.  A section's
``width_along`` (``y_along``) gives the direction of the section's local y axis
(projected normal to the beam); the beam's local x runs from ``from`` to ``to``.
"""

from __future__ import annotations

from dataclasses import dataclass

from parakin.errors import DescriptionError
from parakin.formulas import screw_formulas as sf
from parakin.formulas import stiffness as st
from parakin.mechanisms.bodies import component_labels
from parakin.mechanisms.expr import Expr, ExprError, compile_expr

__all__ = ["BeamSpec", "BearingSpec", "LimbCompliance", "SECTION_KINDS", "parse_limb_compliance", "parse_bearings",
           "section_table", "check_beam_names", "compliance_layout", "round_section",
           "limb_stiffness"]

#: section kind: (the keys of its table, the key of its orientation or None)
SECTION_KINDS = {
    "circle": (("circle",), None),
    "tube": (("tube",), None),
    "rectangle": (("rectangle", "width_along"), "width_along"),
    "general": (("A", "Iy", "Iz", "J", "y_along"), "y_along"),
}
MAX_BEAMS = 16  # beams per limb: a limb has at most 6 joints, so 7 links; a few beams each
MAX_SPRINGS = 8  # actuator springs in series (screw, nut, bearings, coupling, ...)


@dataclass(frozen=True)
class BeamSpec:
    """One beam of a limb: ``count`` joint components it moves with (as :class:`~parakin.mechanisms.bodies.BodySpec`),
    its ends, moduli, and the section: ``kind`` (a key of :data:`SECTION_KINDS`), ``sizes``
    (radius; radius, wall; width, height; or A, Iy, Iz, J) and ``axis`` (the section's y
    direction, None for a round section)."""

    name: str
    count: int
    start: Expr
    end: Expr
    E: Expr
    G: Expr
    kind: str
    sizes: tuple[Expr, ...]
    axis: Expr | None


@dataclass(frozen=True)
class BearingSpec:
    """A passive joint's bearing: ``joint`` its 0-based joint index, ``count`` the joint components
    up to and including it, the stiffnesses [N/m, N m/rad] (None: rigid that way)."""

    joint: int
    count: int
    translation: Expr | None
    rotation: Expr | None


@dataclass(frozen=True)
class LimbCompliance:
    """A limb's declared compliance: the actuator's springs in series [N/m or N m/rad] (empty:
    a rigid drive, or no actuator), its beams and its passive joints' bearings."""

    actuator: tuple[Expr, ...] = ()
    beams: tuple[BeamSpec, ...] = ()
    bearings: tuple[BearingSpec, ...] = ()


def _err(where, msg):
    raise DescriptionError(f"{where}: {msg}")


def _expr(where, text, params=None) -> Expr:
    try:
        e = compile_expr(text, where)
    except ExprError as exc:
        raise DescriptionError(str(exc)) from None
    if params is not None and e.names - set(params):
        _err(where, f"compliance values may use the geometry parameters only ({', '.join(params)}), "
                    f"not {', '.join(sorted(e.names - set(params)))}")
    return e


def _keys(where, table, allowed, required=()):
    if not isinstance(table, dict):
        _err(where, f"expected a table, got {type(table).__name__}")
    unknown = set(table) - set(allowed)
    if unknown:
        _err(where, f"unknown key(s) {', '.join(sorted(unknown))} (allowed: {', '.join(allowed)})")
    missing = [k for k in required if k not in table]
    if missing:
        _err(where, f"missing key(s) {', '.join(missing)}")


def actuator_springs(where, value, params) -> tuple[Expr, ...]:
    """``actuator``: one stiffness or a list of springs in series, expressions of the parameters."""
    values = value if isinstance(value, list) else [value]
    if not values or len(values) > MAX_SPRINGS:
        _err(where, f"expected one stiffness or a list of 1 to {MAX_SPRINGS} springs in series")
    return tuple(_expr(f"{where}[{k}]", v, params) for k, v in enumerate(values))


def section_table(where, table, params) -> tuple[str, tuple[Expr, ...], Expr | None]:
    """A ``section`` table: (kind, sizes, orientation expression or None)."""
    if not isinstance(table, dict):
        _err(where, "expected a table: { circle = r }, { tube = [r, wall] }, "
                    "{ rectangle = [width, height], width_along = .. } or { A, Iy, Iz, J, y_along }")
    kind = next((k for k in ("circle", "tube", "rectangle") if k in table), "general")
    keys, axis_key = SECTION_KINDS[kind]
    _keys(where, table, keys, keys)
    if kind == "circle":
        sizes = (_expr(f"{where}.circle", table["circle"], params),)
    elif kind in ("tube", "rectangle"):
        pair = table[kind]
        if not (isinstance(pair, list) and len(pair) == 2):
            _err(f"{where}.{kind}", "expected [radius, wall]" if kind == "tube" else "expected [width, height]")
        sizes = tuple(_expr(f"{where}.{kind}[{k}]", v, params) for k, v in enumerate(pair))
    else:
        sizes = tuple(_expr(f"{where}.{k}", table[k], params) for k in ("A", "Iy", "Iz", "J"))
    axis = _expr(f"{where}.{axis_key}", table[axis_key]) if axis_key else None
    return kind, sizes, axis


def _count(where, after, joints) -> int:
    labels = component_labels(joints)
    dofs = [j.dof for j in joints]
    if isinstance(after, bool) or not isinstance(after, (int, str)):
        _err(where, "expected a joint number (1 = the joint at the base) or a component label")
    if isinstance(after, int):
        if not 1 <= after <= len(joints):
            _err(where, f"joint number {after} is not in 1..{len(joints)}")
        return sum(dofs[:after])
    if labels.count(after) != 1:
        _err(where, f"{after!r} is not exactly one of the limb's joint components ({', '.join(labels)})")
    return labels.index(after) + 1


def parse_limb_compliance(where, table, joints, variables, params, fill) -> LimbCompliance | None:
    """``[limbs.compliance]`` of one (expanded) limb (None if absent); ``fill(where, template,
    variables)`` fills a beam's name template (the parser's safe substitution)."""
    if table is None:
        return None
    _keys(where, table, ("actuator", "beams", "bearings", "doc"))
    actuated = any(j.actuated for j in joints)
    if "actuator" in table and not actuated:
        _err(f"{where}.actuator", "the limb has no actuated joint")
    springs = actuator_springs(f"{where}.actuator", table["actuator"], params) if "actuator" in table else ()
    beams = table.get("beams", [])
    if not isinstance(beams, list) or len(beams) > MAX_BEAMS:
        _err(f"{where}.beams", f"expected an array of at most {MAX_BEAMS} tables [[limbs.compliance.beams]]")
    out = []
    for k, b in enumerate(beams):
        w = f"{where}.beams[{k}]"
        _keys(w, b, ("name", "after", "from", "to", "E", "G", "section", "doc"),
              ("name", "after", "from", "to", "E", "G", "section"))
        kind, sizes, axis = section_table(f"{w}.section", b["section"], params)
        out.append(BeamSpec(fill(w, b["name"], variables), _count(f"{w}.after", b["after"], joints),
                            _expr(f"{w}.from", b["from"]), _expr(f"{w}.to", b["to"]),
                            _expr(f"{w}.E", b["E"], params), _expr(f"{w}.G", b["G"], params), kind, sizes, axis))
    bearings = parse_bearings(f"{where}.bearings", table.get("bearings", []), joints, params)
    return LimbCompliance(springs, tuple(out), bearings)


def parse_bearings(where, tables, joints, params) -> tuple[BearingSpec, ...]:
    """``[[limbs.compliance.bearings]]`` (or an override's array): at most one per passive joint
    with a point."""
    if not isinstance(tables, list) or len(tables) > len(joints):
        _err(where, f"expected an array of at most {len(joints)} tables [[limbs.compliance.bearings]]")
    out = []
    for k, b in enumerate(tables):
        w = f"{where}[{k}]"
        _keys(w, b, ("joint", "translation", "rotation", "doc"), ("joint",))
        j = b["joint"]
        j = int(j) if isinstance(j, float) and j.is_integer() else j  # (a Python override's 2.0)
        if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= len(joints):
            _err(f"{w}.joint", f"expected a joint number in 1..{len(joints)}, got {j!r}")
        if joints[j - 1].actuated:
            _err(f"{w}.joint", f"joint {j} is the actuated one (its drive's stiffness is the actuator's)")
        if joints[j - 1].point is None:
            _err(f"{w}.joint", f"joint {j} has no point (a bearing acts at the joint's point)")
        if any(o.joint == j - 1 for o in out):
            _err(f"{w}.joint", f"joint {j} has two bearings")
        if "translation" not in b and "rotation" not in b:
            _err(w, "give translation [N/m] or rotation [N m/rad] (or both)")
        t, r = (_expr(f"{w}.{key}", b[key], params) if key in b else None for key in ("translation", "rotation"))
        out.append(BearingSpec(j - 1, sum(jt.dof for jt in joints[:j]), t, r))
    return tuple(out)


def check_beam_names(where, limbs) -> None:
    """Beam names are unique (they key the compliance overrides)."""
    names = [b.name for lb in limbs if lb.compliance is not None for b in lb.compliance.beams]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        _err(where, f"beam names must be unique, repeated: {', '.join(dup)}")


def round_section(kind: str) -> bool:
    """Whether a section kind has Iy = Iz and no orientation (circle, tube)."""
    return SECTION_KINDS[kind][1] is None


def compliance_layout(limbs) -> tuple[tuple[str, int, int, str], ...]:
    """The entries of the generated ``stiffness`` evaluator's ``compliance`` input, in order.

    Per limb (in order): ``("actuator", limb, 0, "c_a")`` if it is actuated; per beam ``("beam",
    limb, beam, q)`` with q in ``1/(EA), 1/(GJ), 1/(EI)`` (a round section) or ``1/(EA), 1/(GJ),
    1/(EIy), 1/(EIz)``; per bearing ``("bearing", limb, bearing, q)`` with q in ``c_t, c_r``.
    derive/ builds the input port from it, the run time fills the vector from it: one layout.
    """
    out = []
    for i, lb in enumerate(limbs):
        lc = lb.compliance
        if lb.actuated:
            out.append(("actuator", i, 0, "c_a"))
        for k, b in enumerate(lc.beams if lc is not None else ()):
            qs = ("1/(EA)", "1/(GJ)") + (("1/(EI)",) if round_section(b.kind) else ("1/(EIy)", "1/(EIz)"))
            out += [("beam", i, k, q) for q in qs]
        for k, _ in enumerate(lc.bearings if lc is not None else ()):
            out += [("bearing", i, k, q) for q in ("c_t", "c_r")]
    return tuple(out)


def _point(where, value) -> tuple:
    if not (isinstance(value, tuple) and len(value) == 3 and not isinstance(value[0], tuple)):
        raise DescriptionError(f"{where}: expected a 3-vector expression")
    return value


def limb_stiffness(be, lm, coefficient, origin: tuple, tag: str) -> dict:
    """One limb's stiffness ``W A^-1 W^T`` at O' on base axes, entries ``(r, c)`` with r <= c.

    The model of :mod:`parakin.stiffness.model` on any backend (:mod:`parakin.formulas.stiffness`):
    W the limb's actuation and constraint wrenches (adjugate rows of its twist matrix, moved to
    O'), ``A = W^T C W`` from its beams (round or oriented by the description's axis), its
    bearings and its drive, never a 6x6 C.  derive/stiffness.py stages it on SymPy (the generated
    evaluator), :mod:`parakin.design.stiffness` on CasADi.

    Parameters
    ----------
    be : Backend
        The kind of numbers (``define`` names intermediates).
    lm : LimbModel
        The limb at the pose (:class:`parakin.mechanisms.model.MechanismModel`'s).
    coefficient : callable
        ``(what, k, q) -> value``: an entry of :func:`compliance_layout` for this limb (numbers
        or symbols): ``("actuator", 0, "c_a")``, ``("beam", k, "1/(EA)")``, ``("bearing", k, "c_t")``, ...
    origin : 3-tuple
        O' [m].
    tag : str
        A prefix for the named intermediates.
    """
    spec, lc = lm.spec, lm.spec.compliance
    back = sf.scale(-1, lm.ref_offset)
    rows = ([lm.actuated] if lm.actuated is not None else []) + list(range(lm.n, 6))
    W = tuple(tuple(be.define(f"{tag}W{j}_{c}", x) for c, x in enumerate(sf.move_wrench(lm.adj[j], back)))
              for j in rows)
    terms = []
    for k, beam in enumerate(lc.beams if lc is not None else ()):
        w = f"{spec.name}: beam {beam.name!r}"
        X = _point(f"{w}: from", beam.start.evaluate(lm.env, be))
        Y = _point(f"{w}: to", beam.end.evaluate(lm.env, be))
        axis = None if round_section(beam.kind) else _point(f"{w}: section axis", beam.axis.evaluate(lm.env, be))
        coords, L = st.beam_coordinates(be, W, X, Y, origin, axis, f"{tag}b{k}")
        qs = ("1/(EA)", "1/(GJ)", "1/(EI)") if axis is None else ("1/(EA)", "1/(GJ)", "1/(EIy)", "1/(EIz)")
        co = tuple(coefficient("beam", k, q) for q in qs)
        terms.append(lambda j, i, c=coords, L=L, co=co: st.beam_form(c, L, co, j, i))
    for k, bearing in enumerate(lc.bearings if lc is not None else ()):
        p = _point(f"{spec.name}: bearing of joint {bearing.joint + 1}",
                   spec.joints[bearing.joint].point.evaluate(lm.env, be))
        coords = st.bearing_coordinates(be, W, p, origin, f"{tag}r{k}")
        co = (coefficient("bearing", k, "c_t"), coefficient("bearing", k, "c_r"))
        terms.append(lambda j, i, c=coords, co=co: st.bearing_form(c, co, j, i))
    if lm.actuated is not None:
        t = sf.move_twist(lm.twists[lm.actuated], back)
        part = t[:3] if spec.actuated_type == "P" else t[3:]
        unit = be.define(f"{tag}_inv_t", 1 / be.sqrt(sf.dot(part, part)))
        p = st.actuator_coordinate(be, W, sf.scale(unit, t), f"{tag}a")
        ca = coefficient("actuator", 0, "c_a")
        terms.append(lambda j, i, p=p, ca=ca: ca * p[j] * p[i])
    A = {jk: be.define(f"{tag}A{jk[0]}{jk[1]}", v) for jk, v in st.gram(len(W), terms).items()}
    return st.ldl_stiffness(be, W, A, f"{tag}K")
