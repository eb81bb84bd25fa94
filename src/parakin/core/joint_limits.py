"""Run-time side of the joint limits: margins, JointLimitError, masks.

The generated ``joint_limits`` evaluator (derive/joint_limits.py) gives, per
declared limit, a margin that is >= 0 exactly inside the limit (stroke: in
the actuator's unit; angles: ``cos(phi - centre) - cos(half width)``) and the
cosine/sine pair of every limited angle.  Here the pair becomes the angle
itself (``phi = centre + arctan2(sin(phi - centre), cos(phi - centre))``, so
a range crossing +-pi is handled) and the margin in radians,
``min(phi - min, max - phi)``; the sign test uses the generated margin.

Enforcement (:func:`enforce`): every public method whose evaluator looks at
the limbs' joints (inverse kinematics, J, H, rates, accelerations, limb joint
rates, dynamics, conditioning, forward kinematics and motion; the
``limits`` flag of :data:`parakin.core.evaluator_table.EVALUATORS`) also
evaluates the margins, on the same backend, and raises
:class:`~parakin.JointLimitError` at the first sample beyond a limit (masks
it with ``errors='mask'``).  The pose maps (``pose``, ``twist``,
``accelerator``, ``coordinate_maps``) describe the platform alone and, like
reach, are not checked.  The check evaluates the generated ``limit_check``
(the sign of the smallest margin per sample, a vectorized C loop).  On backend 'c' the
method's own kernel call decides the all-inside case: its status runs
``limit_check`` on the same poses and sets bit 64 where a margin is < 0
(:mod:`parakin.runtime.c_status`; the bound evaluators, the small batches and the
chunked large ones alike), and only a batch with that bit set comes here;
only where a margin is negative are the angles and values of
``joint_limits`` computed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from parakin.core.validity import sample_label
from parakin.errors import JointLimitError
from parakin.mechanisms.limit_table import default_limits as _spec_default_limits
from parakin.mechanisms.limit_table import limit_names
from parakin.runtime import evaluators as ev

__all__ = ["LimitMargins", "default_limits", "enforce", "limit_names", "margins"]


class LimitMargins(NamedTuple):
    """Per sample and limit: ``value`` (q [m or rad] for a stroke, the angle [rad]),
    ``margin`` (distance to the nearer end of the range, same unit; < 0 beyond it),
    ``valid`` (every limit respected); ``names[k]`` like ``"limb 2 S"``."""

    value: np.ndarray  # (..., n_limits)
    margin: np.ndarray  # (..., n_limits)
    valid: np.ndarray  # (...,) bool
    names: tuple


def default_limits(spec) -> np.ndarray:
    """The description's limits, ``(n_limits, 2)``: [min, max] per limit (m or rad)."""
    return np.array(_spec_default_limits(spec), dtype=float).reshape(-1, 2)


def margins(mech, func, flat_g, batch, geometry, limits, backend, errors, consider=None) -> LimitMargins:
    """Evaluate the margins of ``flat_g`` (n, n_g) and raise :class:`JointLimitError` for the
    first sample beyond a limit unless ``errors == 'mask'``; ``consider`` (n,) bool: only those
    samples may raise (the others are invalid for another reason already)."""
    spec = mech.spec
    names = limit_names(spec)
    lim = as_limits(func, limits, default_limits(spec), names, spec)
    n = flat_g.shape[0]
    if not names:
        return LimitMargins(np.empty(batch + (0,)), np.empty(batch + (0,)), np.ones(batch, bool), ())
    with np.errstate(invalid="ignore"):  # NaN margins of unreachable samples (reported by reach)
        out = ev.evaluate("joint_limits", {"g": flat_g, "limits": np.ascontiguousarray(lim.reshape(-1))}, geometry,
                          n, backend, mech.key)
    cos_margin = out["margin"]
    value = np.empty_like(cos_margin)
    margin = np.empty_like(cos_margin)
    q = None
    a = 0
    strokes = [k for k, (_, _, kind) in enumerate(names) if kind == "stroke"]
    if strokes:
        with np.errstate(invalid="ignore"):
            q = ev.evaluate("inverse_kinematics", {"g": flat_g}, geometry, n, backend, mech.key)["q"]
    s_index = 0
    actuated = [i for i, lb in enumerate(spec.limbs) if lb.actuated]
    for k, (limb, _, kind) in enumerate(names):
        lo, hi = lim[k]
        if kind == "stroke":
            limb_index = next(i for i, lb in enumerate(spec.limbs) if lb.name == limb)
            value[:, k] = q[:, actuated.index(limb_index)]
            margin[:, k] = cos_margin[:, k]
            s_index += 1
        else:
            c, s = out["angle_cos"][:, a], out["angle_sin"][:, a]
            mid = 0.5 * (lo + hi)
            rel = np.arctan2(s * math.cos(mid) - c * math.sin(mid), c * math.cos(mid) + s * math.sin(mid))
            value[:, k] = mid + rel
            margin[:, k] = np.minimum(value[:, k] - lo, hi - value[:, k])
            a += 1
    bad_each = cos_margin < 0
    valid = ~bad_each.any(axis=1)
    raising = ~valid if consider is None else ~valid & consider
    if raising.any() and errors == "raise":
        k = int(np.flatnonzero(raising)[0])
        j = int(np.argmin(np.where(bad_each[k], margin[k], np.inf)))
        limb, joint, kind = names[j]
        unit = "m" if kind == "stroke" and _stroke_unit(spec, limb) == "m" else "rad"
        lo, hi = lim[j]
        side = f"min {lo:.6g}" if value[k, j] < 0.5 * (lo + hi) else f"max {hi:.6g}"
        what = "stroke" if kind == "stroke" else ("cone half-angle" if kind == "cone" else "range")
        count = int(raising.sum())
        raise JointLimitError(
            f"{func}: joint limit crossed at {sample_label(batch, k)}: {limb}: {joint} "
            f"{'displacement' if kind == 'stroke' else 'angle'} = {value[k, j]:.6g} {unit} beyond its {what} "
            f"({side} {unit}; by {-margin[k, j]:.3g} {unit})"
            + (f"; {count} of {n} samples cross a limit" if count > 1 else ""),
            samples=np.flatnonzero(raising), limits=[" ".join(names[i][:2]) for i in np.flatnonzero(bad_each[k])])
    shape = batch + (len(names),)
    return LimitMargins(value.reshape(shape), margin.reshape(shape), valid.reshape(batch),
                        tuple(f"{limb} {joint}" for limb, joint, _ in names))


def enforce(mech, func: str, flat_g: np.ndarray, batch: tuple, geometry: tuple, limits, backend: str,
            errors: str, valid: np.ndarray) -> np.ndarray:
    """The samples of an evaluation that are valid and inside every declared joint limit.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism (its description's limits).
    func : str
        The public method (for the message).
    flat_g : ndarray, shape (n, n_g)
        The poses evaluated.
    batch : tuple of int
        The batch shape (n = prod(batch)).
    geometry : tuple of float
        The parameter values.
    limits : None, False, dict or array_like (n_limits, 2)
        None: the description's limits; a dict or an array: overrides (:func:`as_limits`);
        False: no limit is checked.
    backend : {'numpy', 'casadi', 'c'}
        The backend the margins are evaluated on (the method's, 'auto' resolved).
    errors : {'raise', 'mask'}
    valid : ndarray of bool, shape (n,)
        The samples valid so far (the others are not looked at).

    Returns
    -------
    ndarray of bool, shape (n,)
        ``valid`` and inside every limit.

    Raises
    ------
    JointLimitError
        With ``errors='raise'``, at the first valid sample beyond a limit (names the limb,
        the joint, the value and the limit).
    ValueError
        Bad ``limits``.
    """
    names, default = mech.limit_table
    n = flat_g.shape[0]
    if limits is False or not names or not (valid[0] if n == 1 else valid.any()):  # (one sample: no reduction)
        return valid
    lim = default if limits is None else as_limits(func, limits, default, names, mech.spec)
    inputs = {"g": flat_g, "limits": np.ascontiguousarray(lim.reshape(-1))}
    check, port = _check(mech)
    if backend == "c":  # the kernel's status (bit 64: a margin < 0) decides the all-inside case
        _, bad = ev.evaluate_status(check, inputs, geometry, n, mech.key, 0.0, 0.0, 1.0, False)
        if not bad:
            return valid
    elif n == 1 and backend == "numpy":  # one sample (its own errstate): the signs without NumPy's reductions
        margin = ev.evaluate(check, inputs, geometry, n, backend, mech.key)[port]
        if not (valid[0] and any(x < 0.0 for x in margin.ravel().tolist())):
            return valid
    else:  # the margins' signs first; the values (angles, the IK for strokes) only where one is < 0
        with np.errstate(invalid="ignore"):
            margin = ev.evaluate(check, inputs, geometry, n, backend, mech.key)[port]
        if not (valid & (margin < 0).any(axis=1)).any():
            return valid
    res = margins(mech, func, flat_g, batch, geometry, limits, backend, errors, consider=valid)
    return valid & res.valid.reshape(n)


def _check(mech) -> tuple[str, str]:
    """The evaluator and port of the sign check: ``limit_check`` (one number per sample), or
    ``joint_limits`` in generated folders written before it existed."""
    return ("limit_check", "min_limit_margin") if "limit_check" in ev.manifest(mech.key)["signatures"] else (
        "joint_limits", "margin")


def as_limits(func, limits, default, names, spec) -> np.ndarray:
    """``limits``: None (the description's), an array (n_limits, 2), or a dict by limit name
    (``{"limb 1 stroke": (lo, hi)}``) overriding some; checked: finite, min < max."""
    if limits is None:
        return default
    if isinstance(limits, dict):
        keys = [f"{limb} {joint}" for limb, joint, _ in names]
        unknown = set(limits) - set(keys)
        if unknown:
            raise ValueError(f"{func}: unknown limit(s) {', '.join(sorted(map(str, unknown)))} (limits: {', '.join(keys)})")
        lim = default.copy()
        for key, v in limits.items():
            lim[keys.index(key)] = _pair(func, key, v)
        return lim
    try:
        arr = np.array(limits, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{func}: limits must be None, a dict by limit name or an array ({len(names)}, 2)") from None
    if arr.shape != default.shape:
        raise ValueError(f"{func}: limits need the shape {default.shape} ([min, max] per limit), got {arr.shape}")
    for k, row in enumerate(arr):
        _pair(func, " ".join(names[k][:2]), row)
    return arr


def _pair(func, key, v):
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"{func}: limit {key}: expected [min, max], got {v!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{func}: limit {key}: expected finite min < max, got [{lo:g}, {hi:g}]")
    return lo, hi


def _stroke_unit(spec, limb) -> str:
    lb = next(lb for lb in spec.limbs if lb.name == limb)
    return "m" if lb.actuated_type == "P" else "rad"
