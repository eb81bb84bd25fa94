"""Joint limits of a description: the ``[limbs.limits]`` table (parsing only).

A limb may declare

* ``stroke = [min, max]``: the range of its actuated joint's displacement
  (m for P, rad for R and H), the actuator stroke;
* ``angles``: a list of passive joint ranges, each one of

  - a **relative angle** about an axis (a revolute joint, or one angle of a
    universal joint): ``{ joint = "R", about = "s2", from = "s1", to = "s3",
    range = [min, max] }``: the signed angle, right-handed about ``about``,
    from the direction ``from`` (fixed in the link before the joint) to the
    direction ``to`` (fixed in the link after it), both projected onto the
    plane normal to ``about``;
  - a **cone** (a spherical joint, or any joint whose range is a cone):
    ``{ joint = "S", cone = "s3", axis = "R @ [0, 0, 1]", half_angle = h }``:
    the angle between the direction ``cone`` and the stated ``axis`` must not
    exceed h.

Directions are expressions of the limb (its ``let`` names, the pose); the
numbers are the *default* limits, in rad for angles: limits are run-time
inputs of the generated evaluators (``limits``, two numbers per limit in the
order of :attr:`JointLimitSpec.key`), like the geometry.

The generated margins use no inverse trigonometry (the expression printers
have none): an angle phi with range [lo, hi] is within it exactly when
``cos(phi - m) >= cos(h)`` with ``m = (lo + hi)/2`` and ``h = (hi - lo)/2``
(h <= pi), evaluated from the cosine/sine pair of phi; a cone is the case
``m = 0``.  The run-time side turns the pair into the angle itself (NumPy's
arctan2) for reports in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from parakin.mechanisms.expr import Expr

__all__ = ["AngleLimit", "JointLimitSpec", "MAX_ANGLE_LIMITS", "default_limits", "limit_names", "parse_limb_limits"]

MAX_ANGLE_LIMITS = 12  # passive joint ranges per limb (a limb has at most 6 joint DOFs; two per DOF is ample)


@dataclass(frozen=True)
class AngleLimit:
    """One passive joint range: ``kind`` 'relative' (``about``, ``start``, ``end``) or 'cone'
    (``cone``, ``axis``); ``low``, ``high`` in rad (a cone: 0, half angle)."""

    joint: str
    kind: str
    low: float
    high: float
    about: Expr | None = None
    start: Expr | None = None
    end: Expr | None = None
    cone: Expr | None = None
    axis: Expr | None = None
    doc: str = ""


@dataclass(frozen=True)
class JointLimitSpec:
    """A limb's limits: the actuator stroke (or None) and its passive joint ranges."""

    stroke: tuple[float, float] | None = None
    angles: tuple[AngleLimit, ...] = ()

    @property
    def count(self) -> int:
        return (self.stroke is not None) + len(self.angles)


def _number(err, where, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        err(where, f"expected a finite number, got {str(v)[:40]!r}")
    return float(v)


def _pair(err, where, v):
    if not isinstance(v, list) or len(v) != 2:
        err(where, "expected [min, max]")
    lo, hi = _number(err, where, v[0]), _number(err, where, v[1])
    if not lo < hi:
        err(where, f"min {lo:g} must be below max {hi:g}")
    return lo, hi


def parse_limb_limits(where, table, expr, err, keys, text) -> JointLimitSpec:
    """Parse one limb's ``limits`` table.

    Parameters
    ----------
    where : str
        Location for messages (``file.toml: limbs[0] (limb 1).limits``).
    table : dict
        The TOML table.
    expr, err, keys, text : callable
        The description parser's helpers (compile an expression, raise a
        DescriptionError, check keys, check free text), so messages look alike.

    Raises
    ------
    DescriptionError
        Unknown keys, a range that is not [min, max] with min < max, an angle range
        wider than 2 pi, a cone half-angle outside (0, pi), too many limits.
    """
    keys(where, table, ("stroke", "angles"))
    stroke = _pair(err, f"{where}.stroke", table["stroke"]) if "stroke" in table else None
    raw = table.get("angles", [])
    if not isinstance(raw, list):
        err(f"{where}.angles", "expected a list of tables")
    if len(raw) > MAX_ANGLE_LIMITS:
        err(f"{where}.angles", f"{len(raw)} angle limits exceed the limit of {MAX_ANGLE_LIMITS}")
    angles = []
    for k, a in enumerate(raw):
        w = f"{where}.angles[{k}]"
        if isinstance(a, dict) and "cone" in a:
            keys(w, a, ("joint", "cone", "axis", "half_angle", "doc"), ("joint", "cone", "axis", "half_angle"))
            h = _number(err, f"{w}.half_angle", a["half_angle"])
            if not 0 < h < math.pi:
                err(f"{w}.half_angle", f"a cone half-angle must be in (0, pi) rad, got {h:g}")
            angles.append(AngleLimit(text(f"{w}.joint", a["joint"], 40), "cone", 0.0, h,
                                     cone=expr(f"{w}.cone", a["cone"]), axis=expr(f"{w}.axis", a["axis"]),
                                     doc=text(f"{w}.doc", a.get("doc", ""))))
        else:
            keys(w, a, ("joint", "about", "from", "to", "range", "doc"), ("joint", "about", "from", "to", "range"))
            lo, hi = _pair(err, f"{w}.range", a["range"])
            if hi - lo > 2 * math.pi:
                err(f"{w}.range", f"an angle range spans at most 2 pi rad, got {hi - lo:g}")
            angles.append(AngleLimit(text(f"{w}.joint", a["joint"], 40), "relative", lo, hi,
                                     about=expr(f"{w}.about", a["about"]), start=expr(f"{w}.from", a["from"]),
                                     end=expr(f"{w}.to", a["to"]), doc=text(f"{w}.doc", a.get("doc", ""))))
    return JointLimitSpec(stroke, tuple(angles))


def limit_names(spec) -> tuple:
    """``(limb name, joint label, kind)`` per limit of a MechanismSpec, in the order of the
    generated ``limits`` input: limb by limb, the stroke first, then the angles as declared."""
    out = []
    for lb in spec.limbs:
        if lb.limits.stroke is not None:
            out.append((lb.name, "stroke", "stroke"))
        out += [(lb.name, a.joint, a.kind) for a in lb.limits.angles]
    return tuple(out)


def default_limits(spec) -> list:
    """The description's limits, [min, max] per limit in the order of :func:`limit_names` (m or rad)."""
    rows = []
    for lb in spec.limbs:
        if lb.limits.stroke is not None:
            rows.append(list(lb.limits.stroke))
        rows += [[a.low, a.high] for a in lb.limits.angles]
    return rows
