"""Validity policy: which samples of an evaluation are valid, and the errors that say why not.

``derive/`` attaches diagnostic output ports to each generated evaluator
(MANIFEST.json ``signatures``); which ones an evaluator has decides which
guards run on its result (:func:`guards_of`):

``reach``, ``min_reach``
    the limbs' reach measures (the description's ``reach``): negative where a
    limb cannot reach the pose -> :class:`~parakin.UnreachablePoseError`;
``min_transmission``
    the smallest dimensionless transmission measure of the limbs (the
    description's, or the Hadamard ratio of the unit-scaled J_i): at most
    ``singularity_tol`` -> actuation singularity
    (:class:`~parakin.SingularConfigurationError`); every evaluator with it
    divides by a transmission, so its outputs also get the a-posteriori
    accuracy check of :mod:`parakin.core.accuracy`;
``pivot_ratio``
    the QR pivot ratio of the unit-scaled J (an upper bound of 1/cond): at
    most ``singularity_tol`` -> J is singular or ill-conditioned.

Every output is also checked for overflow (finite inputs too large for double
precision: a non-finite output, or a NaN measure), a ``ValueError``.  With
``errors='raise'`` the first bad sample raises (naming it, its limb and the
measure); with ``errors='mask'`` bad samples are marked invalid and set to NaN.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from parakin.errors import SingularConfigurationError, UnreachablePoseError
from parakin.results import Masked
from parakin.runtime import evaluators as ev
from parakin.runtime.c_status import is_limit_port
from parakin.runtime.evaluators import resolve_backend
from parakin.runtime.tolerances import SCREEN, WIDENING, output_threshold

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["DEFAULT_SINGULARITY_TOL", "DIAGNOSTICS", "GUARD_OF", "guards_of", "check_options", "sample_label",
           "screen_accepts", "validity", "result"]

# A transmission measure c is computed with relative error ~eps / c^2 when it
# is a square root of a difference (the 3-PRS rod cosine sqrt(1 - s3x^2 -
# s3y^2)); below 1e-4 that exceeds 1e-8 and joint rates grow like 1/c.  The
# same threshold bounds the QR pivot ratio (cond(J) >~ 1e4 is reported).
# Velocity-level outputs (J, q_a_dot, twists) then err by at most ~eps/c^2
# (measured: 1e-9 at c = 1e-4, 1e-6 only at c ~ 1e-5); acceleration-level
# ones are checked beyond that by the error estimate of parakin.core.accuracy.
DEFAULT_SINGULARITY_TOL = 1e-4

# diagnostic output port of a generated evaluator -> the guard it feeds
GUARD_OF = {"reach": "reach", "min_reach": "reach", "min_transmission": "transmission", "pivot_ratio": "pivot"}
DIAGNOSTICS = frozenset(GUARD_OF)


def guards_of(outputs: Iterable[str]) -> frozenset[str]:
    """The guards an evaluator's output ports call for.

    Parameters
    ----------
    outputs : iterable of str
        Output port names (MANIFEST.json ``signatures``).

    Returns
    -------
    frozenset of str
        Among ``'reach'``, ``'transmission'``, ``'pivot'``.
    """
    return frozenset(GUARD_OF[o] for o in outputs if o in GUARD_OF)


def check_options(func: str, backend: str, errors: str, singularity_tol: float) -> str:
    """Check the common keyword arguments; resolve ``backend='auto'``.

    Parameters
    ----------
    func : str
        The public function (for the message).
    backend, errors, singularity_tol
        As the public functions take them.

    Returns
    -------
    str
        The backend that evaluates, one of ``'numpy'``, ``'casadi'``, ``'c'``
        (:func:`parakin.runtime.evaluators.resolve_backend`: ``'auto'`` is decided once per process).

    Raises
    ------
    ValueError
        Naming the bad argument.
    """
    backend = resolve_backend(backend, func)
    if errors not in ("raise", "mask"):
        raise ValueError(f"{func}: errors must be 'raise' or 'mask', got {errors!r}")
    if isinstance(singularity_tol, bool) or not (isinstance(singularity_tol, (int, float)) and 0 <= singularity_tol < 1):
        raise ValueError(f"{func}: singularity_tol must be a number in [0, 1), got {singularity_tol!r}")
    return backend


_RATES, _ACCELERATIONS = ("g_dot", "q_a_dot"), ("g_ddot", "q_a_ddot")  # (as parakin.runtime.c_status)
_REACH, _MEASURES = ("reach", "min_reach"), ("min_transmission", "pivot_ratio")


def screen_accepts(name: str, out: Mapping[str, np.ndarray], inputs: Mapping[str, np.ndarray], tol: float,
                   length: float, accuracy: bool) -> bool:
    """The C kernels' status screen (:mod:`parakin.runtime.c_status`) on the other backends' outputs:
    True when every sample's status would be 0, so that :func:`validity` and
    :func:`parakin.core.accuracy.check_accuracy` accept every sample (they are skipped).

    The same tests and thresholds as the C text, written from the same numbers
    (:mod:`parakin.runtime.tolerances`): every reach measure >= 0, every transmission and pivot
    measure > ``tol`` (with ``accuracy``: >= the screen), every output finite and (with
    ``accuracy``) its squared norm at least the widened noise threshold of the batch's largest
    rate and acceleration.  Conservative: a squared norm that overflows counts as overflow.

    Parameters
    ----------
    name : str
        The evaluator (its joint-limit margin ports are the limit check's, not screened here).
    out : mapping of str to ndarray
        Its outputs, ``(n,) + port shape``.
    inputs : mapping of str to ndarray
        Its batched inputs ``(n, k)`` (the rates and accelerations set the threshold).
    tol : float
        ``singularity_tol``.
    length : float
        The characteristic length L [m].
    accuracy : bool
        Whether the evaluator is under the accuracy contract.

    Returns
    -------
    bool
    """
    if len(next(iter(out.values()), ())) == 1:  # one sample: the same tests without NumPy's reductions
        return _screen_one(name, out, inputs, tol, length, accuracy)
    with np.errstate(invalid="ignore", over="ignore"):
        v = max((float(np.abs(inputs[p]).max(initial=0.0)) for p in _RATES if p in inputs), default=0.0)
        a = max((float(np.abs(inputs[p]).max(initial=0.0)) for p in _ACCELERATIONS if p in inputs), default=0.0)
        scale = max(length, 1.0)
        thr = output_threshold(v * scale, a * scale, length)
        thr2 = thr * thr * (1.0 + WIDENING) if accuracy and thr > 0.0 else -1.0
        for p, y in out.items():
            if not y.size or is_limit_port(p, name):
                continue
            # (one reduction per test: the minimum of an array holding a NaN is NaN, which fails them)
            if p in _REACH:
                if not float(y.min()) >= 0.0:
                    return False
            elif p in _MEASURES:
                m = float(y.min())
                if not m > tol or (accuracy and not m >= SCREEN):
                    return False
            else:
                flat = y.reshape(len(y), -1)
                ss = np.einsum("ij,ij->i", flat, flat)
                if not (float(ss.min()) >= thr2 and float(ss.max()) < math.inf):
                    return False
    return True


def _max_abs(x: np.ndarray) -> float:
    """``np.abs(x).max(initial=0.0)`` of a small array: NaN wins, as in NumPy's reduction."""
    m = 0.0
    for v in x.ravel().tolist():
        v = abs(v)
        if v > m or v != v:
            m = v
    return m


def _screen_one(name: str, out: Mapping[str, np.ndarray], inputs: Mapping[str, np.ndarray], tol: float,
                length: float, accuracy: bool) -> bool:
    """:func:`screen_accepts` of one sample in Python floats (~0.1 us a test instead of ~1.5 us a
    NumPy reduction): a minimum passes a test exactly where every element does (NaN fails both).
    The squared norm is summed in another order than einsum's, as the C screen's is: the threshold
    it is compared with is widened by WIDENING (1e-9) against such rounding, so a sample within
    rounding of it goes to the exact check either way (the results cannot differ)."""
    largest = [0.0, 0.0]  # (Python's max over the ports, as screen_accepts takes it: NaN only if first)
    for k, ports in enumerate((_RATES, _ACCELERATIONS)):
        first = True
        for p in ports:
            if p in inputs:
                x = _max_abs(inputs[p])
                largest[k] = x if first else max(largest[k], x)
                first = False
    v, a = largest
    scale = max(length, 1.0)
    thr = output_threshold(v * scale, a * scale, length)
    thr2 = thr * thr * (1.0 + WIDENING) if accuracy and thr > 0.0 else -1.0
    for p, y in out.items():
        if not y.size or is_limit_port(p, name):
            continue
        values = y.ravel().tolist()
        if p in _REACH:
            for x in values:
                if not x >= 0.0:
                    return False
        elif p in _MEASURES:
            for x in values:
                if not x > tol or (accuracy and not x >= SCREEN):
                    return False
        else:
            ss = 0.0
            for x in values:
                ss += x * x  # (Python floats overflow to inf, not an exception)
            if not (ss >= thr2 and ss < math.inf):
                return False
    return True


def sample_label(batch: tuple[int, ...], k: int) -> str:
    """How messages name sample k of a batch.

    Parameters
    ----------
    batch : tuple of int
        The batch shape.
    k : int
        Flat index of the sample.

    Returns
    -------
    str
        ``sample 5 (batch index (1, 2))`` (just ``sample 5`` for a 1-d batch).
    """
    if len(batch) <= 1:
        return f"sample {k}"
    return f"sample {k} (batch index {tuple(int(i) for i in np.unravel_index(k, batch))})"


def result(value: Any, valid: np.ndarray, errors: str) -> Any:
    """What a public function returns.

    Parameters
    ----------
    value : object
        The result (NaN in invalid samples with ``errors='mask'``).
    valid : ndarray of bool, shape (...)
        The valid samples.
    errors : {'raise', 'mask'}

    Returns
    -------
    object
        ``value`` itself, or ``Masked(value, valid)`` with ``errors='mask'``.
    """
    return Masked(value, valid) if errors == "mask" else value


def _diagnose(mech: MechanismLike, g_sample: np.ndarray, geometry: tuple[float, ...]) -> dict:
    """Every limb's measures at one sample (for the message)."""
    out = ev.evaluate("diagnostics", {"g": np.asarray(g_sample, dtype=float).reshape(1, -1)}, geometry, 1,
                      "numpy", mech.key)
    return {k: v[0] for k, v in out.items()}


def validity(mech: MechanismLike, func: str, out: Mapping[str, np.ndarray], flat: Mapping[str, np.ndarray],
             batch: tuple[int, ...], geometry: tuple[float, ...], tol: float, guards: frozenset[str],
             errors: str) -> np.ndarray:
    """Valid samples of one evaluation (or the error of the first invalid one).

    Parameters
    ----------
    mech : MechanismLike
        Whose evaluator ran (its description names limbs and measures).
    func : str
        The public function (for messages).
    out : mapping of str to ndarray
        The evaluator's outputs, ``(n,) + port shape`` each.
    flat : mapping of str to ndarray
        Its inputs, ``(n, k)`` each.
    batch : tuple of int
        The batch shape (n = prod(batch)).
    geometry : tuple of float
        The parameter values.
    tol : float
        ``singularity_tol``.
    guards : frozenset of str
        Which guards run (:func:`guards_of` the evaluator's outputs).
    errors : {'raise', 'mask'}

    Returns
    -------
    valid : ndarray of bool, shape (n,)

    Raises
    ------
    UnreachablePoseError, SingularConfigurationError, ValueError
        With ``errors='raise'``, at the first invalid sample.
    """
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf in the fast-path sums
        n = math.prod(batch)
        valid = np.ones(n, dtype=bool)
        if n == 0:
            return valid
        if "reach" in guards:
            valid &= _reach(mech, func, out, flat, batch, geometry, errors)
        # a NaN measure means overflow inside the evaluator (reported below as such)
        overflow = np.zeros(n, dtype=bool)
        for name in ("min_transmission", "pivot_ratio"):
            if name in out:
                overflow |= np.isnan(out[name][:, 0])
        if "transmission" in guards:
            valid &= _transmission(mech, func, out, flat, batch, geometry, tol, valid, errors)
        if "pivot" in guards:
            valid &= _pivot(func, out, batch, tol, valid, errors)
        return valid & _overflow(func, out, flat, batch, overflow, valid, errors)


def _reach(mech, func, out, flat, batch, geometry, errors):
    n = math.prod(batch)
    rmin = out["min_reach"][:, 0] if "min_reach" in out else out["reach"].min(axis=1)
    if not rmin.min() < 0:
        return np.ones(n, dtype=bool)
    bad = rmin < 0
    if errors == "raise":
        limbs = mech.spec.limbs
        reach_limbs = [lb for lb in limbs if lb.reach is not None]
        k = int(np.flatnonzero(bad)[0])
        d = _diagnose(mech, flat["g"][k], geometry)
        i = int(np.argmin(d["reach"]))
        lb = reach_limbs[i]
        short = f"; {d['shortfall'][i] * 1e3:.4g} mm short" if "shortfall" in d else ""
        count = int(bad.sum())
        raise UnreachablePoseError(
            f"{func}: the pose is unreachable at {sample_label(batch, k)}: {lb.name} cannot reach "
            f"({lb.reach_doc or lb.reach.text} = {d['reach'][i]:.3g} < 0{short})"
            + (f"; {count} of {n} samples are unreachable" if count > 1 else ""),
            samples=np.flatnonzero(bad),
            limbs=np.array([limbs.index(reach_limbs[j]) + 1 for j in np.flatnonzero(d["reach"] < 0)]),
        )
    return ~bad


def _transmission(mech, func, out, flat, batch, geometry, tol, valid, errors):
    tmin = out["min_transmission"][:, 0]
    if tmin.min() > tol:  # (NaN: overflow, reported by _overflow)
        return np.ones_like(valid)
    bad = (tmin <= tol) & valid
    if bad.any() and errors == "raise":
        limbs = mech.spec.limbs
        k = int(np.flatnonzero(bad)[0])
        d = _diagnose(mech, flat["g"][k], geometry)
        i = int(np.nanargmin(d["transmission"]))
        lb = limbs[i]
        what = lb.transmission_doc or (lb.transmission.text if lb.transmission is not None
                                       else "transmission (Hadamard ratio of its unit-scaled J_i)")
        raise SingularConfigurationError(
            f"{func}: actuation singularity at {sample_label(batch, k)}: {lb.name}: {what} = "
            f"{d['transmission'][i]:.3g} <= singularity_tol = {tol:g}",
            samples=np.flatnonzero(bad),
        )
    return ~bad


def _pivot(func, out, batch, tol, valid, errors):
    ratio = out["pivot_ratio"][:, 0]
    if ratio.min() > tol:
        return np.ones_like(valid)
    bad = (ratio <= tol) & valid
    if bad.any() and errors == "raise":
        k = int(np.flatnonzero(bad)[0])
        raise SingularConfigurationError(
            f"{func}: J is singular or ill-conditioned at {sample_label(batch, k)}: QR pivot "
            f"ratio {ratio[k]:.3g} <= singularity_tol = {tol:g} (constraint or actuation "
            "singularity); see conditioning()",
            samples=np.flatnonzero(bad),
        )
    return ~bad


def _overflow(func, out, flat, batch, overflow, valid, errors):
    """Overflow is never returned silently: a non-finite output of finite inputs, or a NaN measure."""
    n = math.prod(batch)
    ok = np.ones(n, dtype=bool)
    for name, arr in out.items():
        if name in DIAGNOSTICS or (math.isfinite(np.sum(arr)) and not overflow.any()):
            continue
        bad = (~np.isfinite(arr.reshape(n, -1 if n else 1)).all(axis=1) | overflow) & valid & ok
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            if errors == "raise":
                biggest = max(float(np.max(np.abs(v[k]))) for v in flat.values())
                raise ValueError(
                    f"{func}: {name} overflows (is not finite) at {sample_label(batch, k)}: the inputs, up "
                    f"to {biggest:.3g} in magnitude there, are too large to evaluate in double precision")
            ok &= ~bad
    return ok
