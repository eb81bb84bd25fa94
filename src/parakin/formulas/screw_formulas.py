"""Screw-algebra formulas on component tuples, for any backend.

These are the formulas of parakin, written once.  A 3-vector is a 3-tuple and
a screw a 6-tuple of scalars, where a scalar may be a NumPy array (a whole
batch), a SymPy expression or a CasADi scalar; only ``+``, ``-`` and ``*`` are
used, so literal zeros stay literal zeros in symbolic backends and the
generated code does not compute them.  :mod:`parakin.screws.screw` wraps these for
arrays of shape ``(..., 6)``, SymPy matrices and CasADi columns; the mechanism
models and ``derive/`` call them directly.

Conventions (paper Eqs. 3, 10-13; "Conventions and errata" in the documentation):

* twist ``(v; w)``: linear velocity of the reference point, then angular
  velocity, on base-frame axes;
* wrench ``(f; m)``: force, then moment about the reference point;
* reciprocal product of a wrench and a twist: ``f.v + m.w``;
* Lie bracket ``[$1, $2] = (w1 x v2 - w2 x v1; w1 x w2)``.
"""

from __future__ import annotations

Vec3 = tuple
Screw = tuple


def cross(a: Vec3, b: Vec3) -> Vec3:
    """Cross product ``a x b`` of two 3-tuples."""
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def dot(a: Vec3, b: Vec3):
    """Dot product of two equally long tuples."""
    total = a[0] * b[0]
    for x, y in zip(a[1:], b[1:], strict=True):
        total = total + x * y
    return total


def add(a: tuple, b: tuple) -> tuple:
    return tuple(x + y for x, y in zip(a, b, strict=True))


def sub(a: tuple, b: tuple) -> tuple:
    return tuple(x - y for x, y in zip(a, b, strict=True))


def scale(k, a: tuple) -> tuple:
    return tuple(k * x for x in a)


def lin(screw: Screw) -> Vec3:
    """First three components (v of a twist, f of a wrench)."""
    return tuple(screw[:3])


def ang(screw: Screw) -> Vec3:
    """Last three components (w of a twist, m of a wrench)."""
    return tuple(screw[3:])


def revolute(axis: Vec3, point: Vec3) -> Screw:
    """Unit twist of a revolute joint: ``(p x s; s)``, p from the reference point."""
    return cross(point, axis) + tuple(axis)


def prismatic(axis: Vec3) -> Screw:
    """Unit twist of a prismatic joint along s: ``(s; 0)``."""
    return tuple(axis) + (0, 0, 0)


def helical(axis: Vec3, point: Vec3, pitch) -> Screw:
    """Unit twist of a helical joint, pitch h [m/rad]: ``(p x s + h s; s)``."""
    return add(cross(point, axis), scale(pitch, axis)) + tuple(axis)


def line_force(direction: Vec3, point: Vec3) -> Screw:
    """Unit force along a line through ``point``: ``(s; p x s)``."""
    return tuple(direction) + cross(point, direction)


def couple(axis: Vec3) -> Screw:
    """Pure couple about ``axis``: ``(0; s)``."""
    return (0, 0, 0) + tuple(axis)


def bracket(t1: Screw, t2: Screw) -> Screw:
    """Lie bracket ``[t1, t2] = (w1 x v2 - w2 x v1; w1 x w2)``."""
    v1, w1, v2, w2 = lin(t1), ang(t1), lin(t2), ang(t2)
    return sub(cross(w1, v2), cross(w2, v1)) + cross(w1, w2)


def reciprocal(wrench: Screw, twist: Screw):
    """Reciprocal (virtual-power) product ``f.v + m.w``."""
    return dot(wrench, twist)


def move_twist(twist: Screw, r: Vec3) -> Screw:
    """Refer a twist (or accelerator) to a new point displaced by ``r``
    (new minus old, base axes): ``v' = v + w x r``."""
    w = ang(twist)
    return add(lin(twist), cross(w, r)) + w


def move_wrench(wrench: Screw, r: Vec3) -> Screw:
    """Refer a wrench to a new point displaced by ``r``: ``m' = m + f x r``."""
    f = lin(wrench)
    return f + add(ang(wrench), cross(f, r))
