"""Screw algebra on arrays: twists, wrenches, Lie brackets (paper Section II-III).

Every function accepts

* NumPy array-likes with any leading batch shape, ``(..., 3)`` vectors and
  ``(..., 6)`` screws, broadcast against each other, returning ``(..., 6)`` or
  ``(...)``;
* SymPy matrices (``6x1`` or ``1x6``), returning SymPy;
* CasADi ``SX``/``MX``/``DM`` columns, returning CasADi.

The formulas themselves are in :mod:`parakin.formulas.screw_formulas`, written once for
all three.

Conventions (documentation: Conventions and errata): a twist is ``(v; w)``, the linear
velocity of the reference point then the angular velocity, both on base-frame
axes (Eq. 3); a wrench is ``(f; m)``, the force then the moment about the
reference point.  Joint twists are referred to the current position of the
platform reference point O'.  Units: metres, radians, seconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import NUMPY, backend_of
from parakin.inputs import as_real_array, broadcast_batch

__all__ = [
    "revolute_twist",
    "prismatic_twist",
    "helical_twist",
    "line_force_wrench",
    "lie_bracket",
    "reciprocal_product",
    "move_twist",
    "move_wrench",
]

_UNIT_TOL = 1e-9


def _args(func: str, **named):
    """Split named arguments into component tuples with one backend.

    ``named`` maps an argument name to ``(value, n)`` with n the number of
    components (0 for a scalar)."""
    backend = backend_of(*(v for v, _ in named.values()))
    out = {}
    batch = {}
    for name, (value, n) in named.items():
        if n == 0:
            if backend is NUMPY:
                arr = as_real_array(value, name, func, "(...)")
                batch[name] = arr.shape
                out[name] = arr
            else:
                out[name] = value
            continue
        comps = backend.split(value, n, name, func)
        if backend is NUMPY:
            batch[name] = comps[0].shape
        out[name] = comps
    if backend is NUMPY and len(batch) > 1:
        broadcast_batch(func, **batch)
    return backend, out


def _finish(func: str, backend, result):
    """NumPy results must be finite (finite inputs so large that a product
    overflows get a clear error, not an inf and a RuntimeWarning)."""
    if backend is NUMPY and not np.all(np.isfinite(result)):
        raise ValueError(f"{func}: the result overflows (inputs too large for double precision)")
    return result


def _check_unit(func: str, name: str, comps, backend) -> None:
    if backend is not NUMPY:
        return  # symbolic axes are the caller's responsibility
    norm = np.sqrt(sf.dot(comps, comps))
    if np.any(np.abs(norm - 1.0) > _UNIT_TOL):
        worst = float(np.max(np.abs(norm - 1.0)))
        raise ValueError(
            f"{func}: {name} must be a unit vector (| |s| - 1 | <= {_UNIT_TOL:g}); "
            f"largest deviation {worst:.3g}. Normalize it first."
        )


def revolute_twist(axis: ArrayLike, point: ArrayLike) -> Any:
    """Unit twist of a revolute joint, ``(p x s; s)``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit vector s along the joint axis (base axes).
    point : array_like, shape (..., 3)
        A point p on the axis, measured from the reference point [m].

    Returns
    -------
    twist : ndarray, shape (..., 6)
        ``(p x s; s)``: velocity [m/s] of the reference point and angular
        velocity [rad/s] per unit joint rate [rad/s].
    """
    be, a = _args("revolute_twist", axis=(axis, 3), point=(point, 3))
    _check_unit("revolute_twist", "axis", a["axis"], be)
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("revolute_twist", be, be.join(sf.revolute(a["axis"], a["point"])))


def prismatic_twist(axis: ArrayLike) -> Any:
    """Unit twist of a prismatic joint along s, ``(s; 0)``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit vector s along the sliding direction (base axes).

    Returns
    -------
    twist : ndarray, shape (..., 6)
    """
    be, a = _args("prismatic_twist", axis=(axis, 3))
    _check_unit("prismatic_twist", "axis", a["axis"], be)
    return be.join(sf.prismatic(a["axis"]))


def helical_twist(axis: ArrayLike, point: ArrayLike, pitch: ArrayLike) -> Any:
    """Unit twist of a helical (screw) joint, ``(p x s + h s; s)``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit vector s along the screw axis.
    point : array_like, shape (..., 3)
        A point on the axis, from the reference point [m].
    pitch : array_like, shape (...)
        Pitch h [m/rad]: advance per radian of rotation.

    Returns
    -------
    twist : ndarray, shape (..., 6)
    """
    be, a = _args("helical_twist", axis=(axis, 3), point=(point, 3), pitch=(pitch, 0))
    _check_unit("helical_twist", "axis", a["axis"], be)
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("helical_twist", be, be.join(sf.helical(a["axis"], a["point"], a["pitch"])))


def line_force_wrench(direction: ArrayLike, point: ArrayLike) -> Any:
    """Unit force along a line, ``(s; p x s)``, moment about the reference point.

    Parameters
    ----------
    direction : array_like, shape (..., 3)
        Unit vector along the line of action.
    point : array_like, shape (..., 3)
        A point on the line, from the reference point [m].

    Returns
    -------
    wrench : ndarray, shape (..., 6)
    """
    be, a = _args("line_force_wrench", direction=(direction, 3), point=(point, 3))
    _check_unit("line_force_wrench", "direction", a["direction"], be)
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("line_force_wrench", be, be.join(sf.line_force(a["direction"], a["point"])))


def lie_bracket(twist1: ArrayLike, twist2: ArrayLike) -> Any:
    """Lie bracket of two twists, ``[$1, $2] = (w1 x v2 - w2 x v1; w1 x w2)``.

    The ordering is the one of the paper (Eqs. 10-11) and of the documentation's Conventions and errata; with
    joints numbered from the base, the accelerator of a serial chain is
    ``sum_j $_j th_ddot_j + sum_{j<k} th_dot_j th_dot_k [$_j, $_k]``.

    Parameters
    ----------
    twist1, twist2 : array_like, shape (..., 6)
        Twists referred to the same point, on the same axes.

    Returns
    -------
    bracket : ndarray, shape (..., 6)
        Referred to the same point as the inputs.
    """
    be, a = _args("lie_bracket", twist1=(twist1, 6), twist2=(twist2, 6))
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("lie_bracket", be, be.join(sf.bracket(a["twist1"], a["twist2"])))


def reciprocal_product(wrench: ArrayLike, twist: ArrayLike) -> Any:
    """Reciprocal (virtual power) product of a wrench and a twist, ``f.v + m.w``.

    Both must be referred to the same point; the product does not depend on
    which point that is.

    Parameters
    ----------
    wrench : array_like, shape (..., 6)
        ``(f; m)``, moment about the reference point.
    twist : array_like, shape (..., 6)
        ``(v; w)``, velocity of the reference point.

    Returns
    -------
    power : ndarray, shape (...)
        Zero when wrench and twist are reciprocal.
    """
    be, a = _args("reciprocal_product", wrench=(wrench, 6), twist=(twist, 6))
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("reciprocal_product", be, sf.reciprocal(a["wrench"], a["twist"]))


def move_twist(twist: ArrayLike, displacement: ArrayLike) -> Any:
    """Refer a twist to another point: ``(v + w x r; w)``.

    Also valid for an accelerator ``A = (v_dot - w x v; w_dot)`` when both
    points are fixed to the moving body (then ``A' = (A_v + w_dot x r; w_dot)``).

    Parameters
    ----------
    twist : array_like, shape (..., 6)
    displacement : array_like, shape (..., 3)
        r = new reference point minus old one [m], base axes.

    Returns
    -------
    twist : ndarray, shape (..., 6)
    """
    be, a = _args("move_twist", twist=(twist, 6), displacement=(displacement, 3))
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("move_twist", be, be.join(sf.move_twist(a["twist"], a["displacement"])))


def move_wrench(wrench: ArrayLike, displacement: ArrayLike) -> Any:
    """Refer a wrench to another point: ``(f; m + f x r)``.

    Parameters
    ----------
    wrench : array_like, shape (..., 6)
    displacement : array_like, shape (..., 3)
        r = new reference point minus old one [m], base axes.

    Returns
    -------
    wrench : ndarray, shape (..., 6)
    """
    be, a = _args("move_wrench", wrench=(wrench, 6), displacement=(displacement, 3))
    with np.errstate(over="ignore", invalid="ignore"):
        return _finish("move_wrench", be, be.join(sf.move_wrench(a["wrench"], a["displacement"])))
