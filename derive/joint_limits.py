"""The ``joint_limits`` evaluator: the margin to every declared joint limit.

For each limit of each limb (``[limbs.limits]``, see
:mod:`parakin.mechanisms.limit_table`), in limb order, stroke first:

* stroke [lo, hi] of the actuated joint: ``margin = min(q - lo, hi - q)``
  (m or rad, the actuator's unit), from the closed-form inverse kinematics;
* a relative angle phi about the unit axis a from the direction u to v:
  ``c = u.v - (u.a)(v.a)``, ``s = (u x v).a`` (u, v projected onto the plane
  normal to a; the projection leaves s unchanged), normalized by
  ``sqrt(c^2 + s^2)``: (cos phi, sin phi) with no inverse trigonometry;
  ``margin = cos(phi - m) - cos(h)`` with m, h the range's centre and half
  width, >= 0 exactly inside the range (h <= pi);
* a cone about the axis a of half-angle h for the direction d:
  ``cos phi = d.a / (|d| |a|)``, ``sin phi = |d x a| / (|d| |a|)``,
  ``margin = cos phi - cos h``.

The limits are the input port ``limits`` (lo, hi per limit, shared by the
batch): run-time parameters like the geometry.  A second evaluator,
``limit_check``, gives one number per sample with the sign of the smallest
margin (its sign is what every evaluation of the joints checks; one output
per sample, so its C loop vectorizes).  Its angle terms have the margin's sign
without a square root or a division (the divider ran most of its cost): with
``A = c cos(m) + s sin(m)`` and ``r^2 = c^2 + s^2`` the angle is inside its range
when ``A >= cos(h) r``, and since ``x -> x |x|`` is strictly increasing that is
``A |A| - cos(h) |cos(h)| r^2 >= 0`` for any h (``r >= 0``).  Strokes keep their
margin; a cone's ``s = |d x a|`` keeps its square root.  The angles' cosine/sine
pairs are outputs too, so that the run time reports the angle itself
(arctan2) and its margin in radians.
"""

from __future__ import annotations

import sympy as sp

from parakin.formulas import screw_formulas as sf
from parakin.mechanisms.limit_table import limit_names
from parakin.mechanisms.spec import DescriptionError

from .program import Evaluator, from_table


def _vec(where, v):
    if not (isinstance(v, tuple) and len(v) == 3 and not isinstance(v[0], tuple)):
        raise DescriptionError(f"{where}: a limit direction must be a 3-vector expression")
    return v


def evaluators(d, ins, port) -> list[Evaluator]:
    """The ``joint_limits`` evaluator, or nothing when the description declares no limits."""
    spec, B = d.spec, d.B
    labels = limit_names(spec)
    if not labels:
        return []
    n = len(labels)
    lim = [(sp.Symbol(f"limit{k}_lo", real=True), sp.Symbol(f"limit{k}_hi", real=True)) for k in range(n)]
    B.reserve(s.name for pair in lim for s in pair)
    margins, cosines, sines, angle_names = [], [], [], []
    signs = []  # limit_check's terms: the margins' signs, cheaply
    k = 0
    for lb in d.limbs:
        ls = lb.spec.limits
        if ls.stroke is not None:
            q = lb.actuator
            margins.append(sp.Min(q - lim[k][0], lim[k][1] - q))
            signs.append(margins[-1])
            k += 1
        for a in ls.angles:
            where = f"{spec.name}: {lb.spec.name}: limits ({a.joint})"

            def ev(e, what, where=where, lb=lb):
                try:
                    return _vec(f"{where}.{what}", e.evaluate(lb.env, B))
                except DescriptionError:
                    raise
                except Exception as exc:  # an expression error names the key already
                    raise DescriptionError(f"{where}.{what}: {exc}") from None

            tag = f"lim{k}"
            if a.kind == "relative":
                axis = ev(a.about, "about")
                na = B.define(f"{tag}_axis_norm", sp.sqrt(sf.dot(axis, axis)))
                ua = tuple(B.define(f"{tag}_axis_{c}", x / na) for c, x in zip("xyz", axis, strict=True))
                u, v = ev(a.start, "from"), ev(a.end, "to")
                c = B.define(f"{tag}_c", sf.dot(u, v) - sf.dot(u, ua) * sf.dot(v, ua))
                s = B.define(f"{tag}_s", sf.dot(sf.cross(u, v), ua))
            else:
                dvec, axis = ev(a.cone, "cone"), ev(a.axis, "axis")
                c = B.define(f"{tag}_c", sf.dot(dvec, axis))
                x = sf.cross(dvec, axis)
                s = B.define(f"{tag}_s", sp.sqrt(sf.dot(x, x)))
            rn = B.define(f"{tag}_rnorm", 1 / sp.sqrt(c * c + s * s))
            cos_phi, sin_phi = B.define(f"{tag}_cos", c * rn), B.define(f"{tag}_sin", s * rn)
            lo, hi = lim[k]
            mid, half = (lo + hi) / 2, (hi - lo) / 2
            margins.append(cos_phi * sp.cos(mid) + sin_phi * sp.sin(mid) - sp.cos(half))
            A, ch = c * sp.cos(mid) + s * sp.sin(mid), sp.cos(half)
            signs.append(A * sp.Abs(A) - ch * sp.Abs(ch) * (c * c + s * s))
            cosines.append(cos_phi)
            sines.append(sin_phi)
            angle_names.append(f"{lb.spec.name} {a.joint}")
            k += 1
    doc = "; ".join(f"{limb} {joint} ({kind})" for limb, joint, kind in labels)
    ins = dict(ins)
    ins["limits"] = port("limits", (2 * n,), [x for pair in lim for x in pair], f"min, max per limit ({doc}): m or rad")
    outs = [port("margin", (n,), margins, "per limit: stroke min(q - min, max - q) in the actuator's unit; "
                 "angle cos(phi - centre) - cos(half width), dimensionless; < 0: beyond the limit")]
    if cosines:
        outs += [port("angle_cos", (len(cosines),), cosines, "cos phi of each angle limit (" + ", ".join(angle_names) + ")", "1"),
                 port("angle_sin", (len(sines),), sines, "sin phi of each angle limit", "1")]
    # the check every evaluation of the joints runs: one number per sample (the margins' nine or six
    # wide output groups keep gcc from vectorizing the sample loop of joint_limits itself)
    smallest = [sp.Min(*signs)] if n > 1 else signs
    check = port("min_limit_margin", (1,), smallest, "the sign of the smallest margin of joint_limits: < 0 "
                 "exactly when a limit is crossed, -inf where an input is not finite (mixed units, angles "
                 "squared: only its sign is meant)")
    limit_check = from_table("limit_check", ins, [check])
    limit_check.negative_unless_finite = True  # a controller testing < 0 must not take a NaN pose as inside
    return [from_table("joint_limits", ins, outs), limit_check]
