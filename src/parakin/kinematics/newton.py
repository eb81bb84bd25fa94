"""Forward position kinematics (Newton's method) and the platform motion from the actuators alone.

:func:`forward_kinematics` solves ``q(g) = q*`` by Newton's method with the
actuator Jacobian ``dq/dg = J_a [J_v; J_w]`` (minimum-norm steps, backtracking)
and reports the pose in the description's canonical chart
(:func:`canonical_chart`, ``pose.canonical``).  :func:`forward_motion` adds
the twist ``J^+ (q_a_dot; 0)`` (Eq. 7) and the accelerator (Eq. 19) at that
pose, with the pose's own uncertainty (Newton's next step) checked against the
accuracy contract.  :class:`parakin.mechanism.Mechanism` exposes both as
methods (documented there).
"""

from __future__ import annotations

import ctypes
import math
import threading
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.joint_limits import enforce
from parakin.core.validity import DEFAULT_SINGULARITY_TOL, check_options, result, sample_label
from parakin.errors import CompilerUnavailableError, SingularConfigurationError
from parakin.formulas.backend import NUMPY
from parakin.inputs import flat_batch
from parakin.mechanisms import DescriptionError
from parakin.results import ForwardMotion, Masked, ordinary_acceleration
from parakin.runtime import c_call_slots as call_slots
from parakin.runtime import c_forward as forward_c
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads
from parakin.runtime.evaluators import DEFAULT_BACKEND, resolve_backend
from parakin.runtime.memo import on_clear
from parakin.runtime.tolerances import (
    ACCURACY_ATOL,
    ACCURACY_RTOL,
    FORWARD_MAX_ITERATIONS,
    FORWARD_MAX_ITERATIONS_MAX,
    FORWARD_TOL,
    FORWARD_TOL_MAX,
)

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["forward_kinematics", "canonical_chart", "forward_motion", "newton_options"]


def newton_options(func: str, tol: Any, max_iterations: Any = FORWARD_MAX_ITERATIONS) -> tuple[float, int]:
    """``tol`` and ``max_iterations`` of Newton's method, checked.

    Parameters
    ----------
    func : str
        The method, for the message.
    tol : float
        A real number in (0, FORWARD_TOL_MAX] (1e-3; m or rad: the actuators' units).
    max_iterations : int
        An integer in [1, FORWARD_MAX_ITERATIONS_MAX] (10000); booleans are neither.

    Returns
    -------
    tol : float
    max_iterations : int

    Raises
    ------
    ValueError
        Out of range, not finite, or not a number (one line, naming the default)."""
    ok = isinstance(tol, (int, float, np.integer, np.floating)) and not isinstance(tol, (bool, np.bool_))
    if not (ok and 0 < tol <= FORWARD_TOL_MAX):  # (NaN fails both comparisons)
        raise ValueError(f"{func}: tol must be positive, finite and at most {FORWARD_TOL_MAX:g} (m or rad, the "
                         f"actuators' units; default {FORWARD_TOL:g}), got {tol!r}")
    ok = isinstance(max_iterations, (int, np.integer)) and not isinstance(max_iterations, (bool, np.bool_))
    if not (ok and 1 <= max_iterations <= FORWARD_MAX_ITERATIONS_MAX):
        raise ValueError(f"{func}: max_iterations must be a positive integer of at most {FORWARD_MAX_ITERATIONS_MAX} "
                         f"(default {FORWARD_MAX_ITERATIONS}), got {max_iterations!r}")
    return float(tol), int(max_iterations)


def forward_kinematics(mech: MechanismLike, q: ArrayLike, *, g0: ArrayLike | None = None, geometry: Any = None,
                       tol: float = FORWARD_TOL, max_iterations: int = FORWARD_MAX_ITERATIONS, errors: str = "raise",
                       backend: str = DEFAULT_BACKEND, limits: Any = None, threads: int | None = None) -> Any:
    """Newton's method for :meth:`parakin.mechanism.Mechanism.forward_kinematics`.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    q, g0, geometry, tol, max_iterations, errors, limits, threads
        As :meth:`parakin.mechanism.Mechanism.forward_kinematics` (documented there).
    backend : {'auto', 'numpy', 'casadi', 'c'}
        'auto': see :func:`parakin.runtime.evaluators.resolve_backend`; 'c': the generated Newton kernel (:mod:`parakin.runtime.c_forward`, the same steps in C);
        otherwise the NumPy iteration below (the reference).

    Returns
    -------
    g : ndarray, shape (..., n_g), or Masked
        The pose in the canonical chart.
    """
    small = _small_batch(mech, {"q": q}, "g", g0, geometry, backend, errors, limits, threads) if type(tol) is float and (
        0.0 < tol <= FORWARD_TOL_MAX) and type(max_iterations) is int and 1 <= max_iterations <= FORWARD_MAX_ITERATIONS_MAX else None
    if small is not None:  # (every check below passes but the arrays' finite values: the kernel's status tells)
        batch, flat, constants = small
        return _forward_c(mech, flat, batch, constants[0], tol, max_iterations, 1, limits, errors,
                          lambda: _with_guess("forward_kinematics", mech, {"q": (q, mech.f)}, "g", None), constants)
    backend = check_options("forward_kinematics", backend, errors, 0.0)
    tol, max_iterations = newton_options("forward_kinematics", tol, max_iterations)
    f, ng, _ = _sizes(mech)
    batch, flat = _with_guess("forward_kinematics", mech, {"q": (q, f)}, "g", g0)
    n = math.prod(batch)
    nthreads = batch_threads.for_batch(threads, "forward_kinematics", n)  # (a single pose: no environment read)
    geo = mech.geometry_values("forward_kinematics", geometry)
    target = flat["q"]
    if backend == "c":
        return _forward_c(mech, flat, batch, geo, tol, max_iterations, nthreads, limits, errors)

    g = flat["g"].copy()  # (the iterate, updated in place)

    def residual(gg, rows):
        out = ev.evaluate("inverse_kinematics", {"g": gg}, geo, len(gg), "numpy", mech.key)
        res = out["q"] - target[rows]
        if "reach" in out:
            res[(out["reach"] < 0).any(axis=1)] = np.inf  # unreachable: reject the step
        return res

    err = np.full(n, np.inf)
    res = residual(g, np.arange(n)) if n else np.zeros((0, mech.f))
    err[:] = np.max(np.abs(res), axis=1) if n else 0
    active = err > tol
    steps = np.zeros(n, dtype=int)  # Newton iterations run per sample, for the message
    for _ in range(max_iterations):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        steps[idx] += 1
        out = ev.evaluate("actuator_jacobian", {"g": g[idx]}, geo, len(idx), "numpy", mech.key)
        # an unreachable guess has a NaN J_q (LAPACK's SVD fails on it): no step, so it stalls
        J_q = np.where(np.isfinite(out["J_q"]).all(axis=(1, 2))[:, None, None], out["J_q"], 0.0)
        with np.errstate(invalid="ignore", over="ignore"):
            step = -np.einsum("nij,nj->ni", np.linalg.pinv(J_q), np.where(np.isfinite(res[idx]), res[idx], 0))
        r0 = err[idx]
        alpha = np.ones(len(idx))
        for _ in range(30):  # backtracking: accept the first alpha that reduces the residual
            trial = g[idx] + alpha[:, None] * step
            with np.errstate(invalid="ignore"):
                r_new = residual(trial, idx)
            e_new = np.max(np.abs(r_new), axis=1)
            ok = e_new < r0
            if ok.all():
                break
            alpha = np.where(ok, alpha, alpha / 2)
        g[idx] = np.where(ok[:, None], trial, g[idx])
        res[idx] = np.where(ok[:, None], r_new, res[idx])
        err[idx] = np.where(ok, e_new, err[idx])
        active[idx] = ok & (err[idx] > tol)  # stalled samples (no decrease) stop here
    valid = err <= tol
    g[valid] = canonical_chart(mech, g[valid], geo)
    return _finish(mech, g, err, valid, batch, flat, tol, steps, errors, ng, geo, limits, backend)


def _forward_c(mech, flat, batch, geo, tol, max_iterations, nthreads, limits, errors, recheck=None, constants=None):
    """:func:`forward_kinematics` on backend 'c': the Newton kernel, which also checks the joint
    limits at the poses it finds (status 64).  ``recheck``: the arrays' checks that
    :func:`_small_batch` left to the status, run (raising their errors) where a status is set;
    ``constants``: its geometry, limits and length (the call through :func:`_small_kinematics`)."""
    ng = _sizes(mech)[1]
    lim = mech.limit_vector("forward_kinematics", limits)
    small = _small_kinematics(mech, flat, tol, max_iterations, constants) if constants is not None else None
    if small is not None:
        g, err, status = small
    else:
        if constants is not None:  # (no kernel: the arrays' errors first, then the kernel's below)
            flat = recheck()[1]
        g, err, status = forward_c.forward_kinematics(mech.key, flat["q"], flat["g"], geo, tol, max_iterations,
                                                      nthreads, lim)
    checked = lim is not None or limits is False or not mech.has_joint_limits  # (None else: bad limits=)
    if checked and not (status[0] if len(status) == 1 else status.any()):  # converged (and inside the limits)
        out = g.reshape(batch + (ng,))  # (the kernel's fresh output)
        return Masked(out, np.ones(batch, dtype=bool)) if errors == "mask" else out
    if recheck is not None:
        flat = recheck()[1]  # (a NaN or an infinite q raises here, as it would have before the kernel)
    inside = lim is not None and not (status == 64).any()  # (else the general check decides)
    # (the kernel does not count a sample's steps: it stops each one at convergence or a stall)
    return _finish(mech, g, err, status != 1, batch, flat, tol, f"at most {max_iterations}", errors, ng, geo,
                   limits, "c", inside)


_ND, _F64 = np.ndarray, np.dtype(np.float64)


def _small_batch(mech: MechanismLike, arrays: dict, key: str, g0: Any, geometry: Any, backend: Any, errors: Any,
                 limits: Any, threads: Any) -> tuple[tuple[int, ...], dict, tuple] | None:
    """``(batch, flat, constants)`` of a few samples on backend 'c' where the general path's checks
    cannot fail but for non-finite values, which the kernels' status sets a bit for (the caller
    then runs them).

    For the arguments a caller passes most (float64 arrays of one batch shape of at most
    :data:`parakin.runtime.c_forward._SMALL` samples, the default guess, geometry and limits, valid
    ``backend``, ``errors`` and ``threads``): their type tests instead of the conversions of
    :func:`parakin.inputs.flat_batch` (~5 us at one pose against a ~2 us Newton kernel); ``flat``
    holds the arrays (or views of shape (n, f)) and, as ``key``, the home pose; ``constants``: the
    default geometry, the limit vector (None: none) and the characteristic length.  None: the
    general path decides.  (The caller tests its own float options first.)"""
    if g0 is not None or geometry is not None or (limits is not None and limits is not False):
        return None
    if type(backend) is not str or type(errors) is not str or errors not in ("raise", "mask") or (
            threads is not None and (type(threads) is not int or threads < 1)):
        return None
    shape = None
    for x in arrays.values():
        if type(x) is not _ND or x.dtype is not _F64 or (shape is not None and x.shape != shape):
            return None
        shape = x.shape
    f, home1, geo, lim, length = _constants(mech)
    if not shape or shape[-1] != f or not 1 <= (n := math.prod(batch := shape[:-1])) <= forward_c._SMALL:
        return None
    if backend != "c" and (backend != "auto" or resolve_backend(backend, "forward_kinematics") != "c"):
        return None
    flat = {k: x if len(shape) == 2 else x[None] if len(shape) == 1 else x.reshape(n, f) for k, x in arrays.items()}
    flat[key] = home1 if n == 1 else np.tile(home1, (n, 1))  # (read only: the kernel copies it)
    return batch, flat, (geo, None if limits is False else lim, length)


_CONSTANTS: dict[int, tuple] = {}  # id(spec) -> (spec, f, home (1, n_g), geometry, limit vector, length)


def _constants(mech: MechanismLike) -> tuple:
    """f, the home pose as one read-only sample (1, n_g), the default geometry, the description's
    limit vector (None: no limits) and the characteristic length, computed once per description."""
    spec = mech.spec
    hit = _CONSTANTS.get(id(spec))
    if hit is None or hit[0] is not spec:  # (a new description object: never an id reused by another)
        f, _, home = _sizes(mech)
        geo = mech.geometry_values("forward_kinematics", None)
        hit = _CONSTANTS[id(spec)] = (spec, f, home[None], geo, mech.limit_vector("forward_kinematics", None),
                                      mech.characteristic_length(geo))
    return hit[1:]


def _with_guess(func: str, mech: MechanismLike, named: dict, key: str, g0: Any) -> tuple[tuple[int, ...], dict]:
    """:func:`parakin.inputs.flat_batch` of ``named`` and the initial guess ``g0`` as ``key``; the
    default guess, the description's home pose (finite, of the right size), is copied to every
    sample without being checked again at every call."""
    _, ng, home = _sizes(mech)
    if g0 is not None:
        return flat_batch(func, {**named, key: (g0, ng)})
    batch, flat = flat_batch(func, named)
    flat[key] = g = np.empty((math.prod(batch), ng))  # (np.broadcast_to costs ~3 us at one pose)
    g[...] = home
    return batch, flat


_SIZES: dict[int, tuple] = {}  # id(spec) -> (spec, f, n_g, home pose as a read-only array)


def _sizes(mech: MechanismLike) -> tuple[int, int, np.ndarray]:
    """f, n_g and the home pose (a read-only array) of the description, computed once per description
    (``spec.f`` counts the limbs at every call: ~1 us a time at one pose)."""
    spec = mech.spec
    hit = _SIZES.get(id(spec))
    if hit is None or hit[0] is not spec:  # (a new description object: never an id reused by another)
        home = np.array(mech.home_pose, dtype=float)
        home.flags.writeable = False
        hit = _SIZES[id(spec)] = (spec, mech.f, len(home), home)
    return hit[1:]


def _finish(mech, g, err, valid, batch, flat, tol, steps, errors, ng, geo, limits, backend, inside=False):
    """The result of either backend: the error for the first sample that did not converge, or the
    mask; then the joint limits at the converged poses (JointLimitError, or masked; ``inside``:
    the C kernel found every converged pose inside them).  ``steps``: the Newton iterations run
    per sample, or the text for the C kernel's (which does not count them)."""
    if not valid.all() and errors == "raise":
        k = int(np.flatnonzero(~valid)[0])
        ran = steps if isinstance(steps, str) else int(steps[k])
        raise ValueError(
            f"forward_kinematics: no convergence at {sample_label(batch, k)}: residual {err[k]:.3g} > tol = "
            f"{tol:g} after {ran} Newton iterations from g0 = {flat['g'][k].tolist()} (q unreachable, "
            "or g0 in another assembly mode or across a singularity)")
    if not inside:
        valid = enforce(mech, "forward_kinematics", np.ascontiguousarray(g), batch, geo, limits,
                        "c" if backend == "c" else "numpy", errors, valid)
    g_out = g.copy()
    if errors == "mask":
        g_out[~valid] = np.nan
    return result(g_out.reshape(batch + (ng,)), valid.reshape(batch), errors)

def canonical_chart(mech: MechanismLike, g: np.ndarray, geo: tuple[float, ...]) -> np.ndarray:
    """Poses in the description's canonical chart (``pose.canonical``).

    The ``nonnegative`` coordinate is made >= 0 by its ``flip`` map, periodic
    angles are reported in (-pi, pi]; each change is checked to leave the pose
    (r, R) as it was.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism (its description's ``pose.canonical``).
    g : ndarray, shape (n, n_g)
        Poses.
    geo : tuple of float
        The parameter values.

    Returns
    -------
    ndarray, shape (n, n_g)
        The same poses in the canonical chart.

    Raises
    ------
    DescriptionError
        The description's flip maps a pose to another one.
    """
    pose = mech.spec.pose
    names = list(mech.coordinates)
    out = g.copy()
    if pose.nonnegative is not None:
        neg = out[:, names.index(pose.nonnegative)] < 0
        if neg.any():
            env = {n: g[neg, i] for i, n in enumerate(names)}
            for name, expr in pose.flip:
                out[neg, names.index(name)] = expr.evaluate(env, NUMPY)
    for name in pose.periodic:
        i = names.index(name)
        out[:, i] = np.pi - np.mod(np.pi - out[:, i], 2 * np.pi)
    changed = np.flatnonzero(np.any(out != g, axis=1))
    if len(changed):
        before = ev.evaluate("pose", {"g": g[changed]}, geo, len(changed), "numpy", mech.key)
        after = ev.evaluate("pose", {"g": out[changed]}, geo, len(changed), "numpy", mech.key)
        # the same pose up to rounding of O(1) trigonometry (and |r| ~ 1 m)
        dev = np.maximum(np.abs(before["r"] - after["r"]).max(axis=1),
                         np.abs(before["R"] - after["R"]).reshape(len(changed), -1).max(axis=1))
        if dev.max() > 1e-9:
            k = int(changed[np.argmax(dev)])
            raise DescriptionError(
                f"{mech.name}: pose.canonical maps g = {g[k].tolist()} to {out[k].tolist()}, another pose "
                f"(differs by {dev.max():.3g}); fix the description's flip or periodic coordinates")
    return out

def forward_motion(mech: MechanismLike, q: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *,
                   g0: ArrayLike | None = None, geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                   singularity_tol: float = DEFAULT_SINGULARITY_TOL, tol: float = FORWARD_TOL, limits: Any = None, threads: int | None = None) -> Any:
    """Newton, then J^+, for :meth:`parakin.mechanism.Mechanism.forward_motion`.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    q, q_a_dot, q_a_ddot, g0, geometry, backend, errors, singularity_tol, tol, limits, threads
        As :meth:`parakin.mechanism.Mechanism.forward_motion` (documented there).

    Returns
    -------
    ForwardMotion, or Masked of it
    """
    small = _small_batch(mech, {"q": q, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, "g0", g0, geometry, backend, errors,
                         limits, threads) if type(tol) is float and 0.0 < tol <= FORWARD_TOL_MAX and type(
        singularity_tol) in (float, int) and 0 <= singularity_tol < 1 else None
    # backend 'c': one C call evaluates everything and screens every check below; where a status
    # is set, the separate calls decide validity (their errors, masks and messages) and the values
    # stay those of the one call (a sample's values do not depend on the other samples)
    if small is not None:  # (every check of the arguments passes but their finite values: the status tells)
        batch, flat, constants = small
        fast = _one_call(mech, flat, geometry, singularity_tol, tol, limits, threads, constants)
        if fast is not None and not (fast[1][0] if len(fast[1]) == 1 else fast[1].any()):
            out = fast[0] if len(batch) == 1 else ForwardMotion(*(x.reshape(batch + x.shape[1:]) for x in fast[0]))
            return Masked(out, np.ones(batch, dtype=bool)) if errors == "mask" else out
        backend = "c"  # (what 'auto' resolved to; a NaN or an infinite input raises below, as before the call)
    else:
        backend = check_options("forward_motion", backend, errors, singularity_tol)
        newton_options("forward_motion", tol)
    f, ng, _ = _sizes(mech)
    batch, flat = _with_guess("forward_motion", mech, {"q": (q, f), "q_a_dot": (q_a_dot, f), "q_a_ddot": (q_a_ddot, f)},
                              "g0", g0)
    if small is None:
        fast = _one_call(mech, flat, geometry, singularity_tol, tol, limits, threads) if backend == "c" else None
        if fast is not None and not fast[1].any():
            out = ForwardMotion(*(x.reshape(batch + x.shape[1:]) for x in fast[0]))
            return Masked(out, np.ones(batch, dtype=bool)) if errors == "mask" else out
    fk = mech.forward_kinematics(flat["q"], g0=flat["g0"], geometry=geometry, tol=tol, errors=errors,
                                 backend="c" if backend == "c" else "numpy", limits=limits, threads=threads)
    # (the limits were checked at Newton's poses: not again, and not at the perturbed poses below)
    kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol, limits=False, threads=threads)
    if errors == "raise":
        twist = mech.forward_velocity(fk, flat["q_a_dot"], **kw)
        A = mech.forward_accelerator(fk, flat["q_a_dot"], flat["q_a_ddot"], **kw)
        _pose_error(mech, fk, flat, twist, A, np.ones(len(fk), dtype=bool), batch, kw, "raise")
        out = fast[0] if fast is not None else ForwardMotion(fk, twist, A, ordinary_acceleration(twist, A))
        return ForwardMotion(*(x.reshape(batch + x.shape[1:]) for x in out))
    # evaluate where Newton failed at the guess instead, then mask those samples
    g = np.where(fk.valid[:, None], fk.value, flat["g0"])
    twist = mech.forward_velocity(g, flat["q_a_dot"], **kw)
    A = mech.forward_accelerator(g, flat["q_a_dot"], flat["q_a_ddot"], **kw)
    valid = fk.valid & twist.valid & A.valid
    valid = _pose_error(mech, g, flat, twist.value, A.value, valid, batch, kw, "mask")
    out = fast[0] if fast is not None else ForwardMotion(g, twist.value, A.value,
                                                         ordinary_acceleration(twist.value, A.value))
    out = ForwardMotion(*(np.where(valid[:, None], x, np.nan).reshape(batch + x.shape[1:]) for x in out))
    return Masked(out, valid.reshape(batch))


def _one_call(mech: MechanismLike, flat: dict, geometry: Any, singularity_tol: float, tol: float, limits: Any,
              threads: int | None, constants: tuple | None = None) -> tuple[ForwardMotion, np.ndarray] | None:
    """:func:`forward_motion` on backend 'c' in one C call per chunk (``forward_motion_screened``):
    Newton, twist, accelerator, the ordinary acceleration, and as status bits every check of
    the separate calls (convergence, the joint limits at Newton's poses, validity and the
    accuracy screen of forward_velocity and forward_accelerator, :func:`_pose_error`): a
    status of 0 implies that they accept the sample.  Returns the flat motion and the status,
    or None for what the separate calls refuse with their own messages (bad threads or
    limits) and an empty batch (a bad tol is refused before).  ``constants``: the geometry, limit
    vector and length :func:`_small_batch` found (its options need no check)."""
    n = len(flat["q"])
    if constants is not None:  # (a small batch: one thread; the packed entry point computes the thresholds)
        return _small_motion(mech, flat, singularity_tol, tol, constants)
    if n == 0:
        return None
    nthreads = batch_threads.for_batch(threads, "forward_kinematics", n)  # (its message, as the separate calls)
    geo = mech.geometry_values("forward_kinematics", geometry)  # (the separate calls' message)
    lim = mech.limit_vector("forward_kinematics", limits)
    if lim is None and limits is not False and mech.has_joint_limits:
        return None  # refused limits: the separate calls' message
    # (small batches: the packed entry point computes the thresholds from the rates itself)
    rates = (flat["q_a_dot"], flat["q_a_ddot"]) if n > forward_c._SMALL else ()
    params = forward_c.screen_parameters(singularity_tol, mech.characteristic_length(geo), *rates)
    g, twist, A, acc, status = forward_c.forward_motion_screened(
        mech.key, flat["q"], flat["q_a_dot"], flat["q_a_ddot"], flat["g0"], geo, lim, params, tol, FORWARD_MAX_ITERATIONS, nthreads)
    return ForwardMotion(g, twist, A, acc), status


class _MotionSlots(threading.local):
    def __init__(self) -> None:
        self.slots: dict = {}
        self.generation = _slot_generation


_slot_generation = 0  # counts clear_caches(): every thread's slots of older kernels are dropped
_motion_slots = _MotionSlots()


@on_clear
def _forget_motion_slots() -> None:
    global _slot_generation
    _slot_generation += 1


def _small_slot(mech: MechanismLike, flat: dict, names: tuple[str, ...], constants: tuple,
                motion: bool) -> tuple | None:
    """This thread's slot of :mod:`parakin.runtime.c_forward` for the mechanism, the kind of call and
    the arrays' shape, its guess (the home pose), geometry and limits copied in once: ``(mech,
    slot, its inputs, the extension's call or None, its handle, the screen's parameters by
    singularity_tol)``.  The extension (:func:`parakin.runtime.c_call_slots.fastcall_module`)
    copies the arrays ``names`` of ``flat`` in and calls the packed kernel (~0.1 us an array
    instead of ~0.3 us a NumPy copy and ~0.5 us a ctypes call); None where it is not built."""
    local = _motion_slots
    if local.generation != _slot_generation:
        local.slots.clear()
        local.generation = _slot_generation
    shape = flat[names[0]].shape
    key = (id(mech), shape, motion, constants[1] is None)  # (with the limits or without: limits=False)
    hit = local.slots.get(key)
    if hit is None or hit[0] is not mech:  # (never the slot of another object that had the same id)
        geo, lim, _ = constants
        n, f, ng = shape[0], shape[1], flat["g0" if motion else "g"].shape[1]
        try:
            s = (forward_c._MotionSlot if motion else forward_c._Slot)(mech.key, n, f, ng, len(geo))
        except (AttributeError, RuntimeError):  # (kernels missing or not compiled: the general path raises,
            return None                          # after its checks of the arrays, as it did)
        s.g0[...] = flat["g0" if motion else "g"]
        s.set_options(geo, 0.0, FORWARD_MAX_ITERATIONS, lim)
        bufs = [s.q, s.qd, s.qdd] if motion else [s.q]
        try:
            ext = call_slots.fastcall_module()
        except CompilerUnavailableError:
            ext = None
        call = handle = None
        if ext is not None:  # (the buffers' shapes as the arrays come: their bytes are the same)
            handle = ext.make(ctypes.cast(s.fn, ctypes.c_void_p).value, ctypes.addressof(s.args),
                              tuple(b.ctypes.data for b in bufs), tuple(flat[k].shape for k in names))
            call = ext.call
        if len(local.slots) >= 16:
            local.slots.clear()
        hit = local.slots[key] = (mech, s, bufs, call, handle, {})
    return hit


def _small_run(hit: tuple, flat: dict, names: tuple[str, ...]) -> None:
    """One call of the kernel of :func:`_small_slot`'s slot on the arrays ``names`` of ``flat``."""
    _, s, bufs, call, handle, _ = hit
    if call is None or call(handle, *(flat[k] for k in names)) < 0:  # (-1: an array it does not copy)
        for buf, k in zip(bufs, names, strict=True):
            buf[...] = flat[k]
        s.fn(s.arg)


_MOTION_INPUTS = ("q", "q_a_dot", "q_a_ddot")


def _small_motion(mech: MechanismLike, flat: dict, singularity_tol: float, tol: float,
                  constants: tuple) -> tuple[ForwardMotion, np.ndarray] | None:
    """:func:`_one_call` of :func:`_small_batch`'s arrays through :func:`_small_slot` (the inputs
    and the kernel of ``forward_motion_screened``: the same values)."""
    hit = _small_slot(mech, flat, _MOTION_INPUTS, constants, True)
    if hit is None:
        return None
    s, params = hit[1], hit[5]
    if tol != s._last[1]:
        s.set_options(s._last[0], tol, FORWARD_MAX_ITERATIONS, s.lim)
    p = params.get(singularity_tol)
    if p is None:  # (the screen's parameters by singularity_tol: copied in when it changes)
        p = params[singularity_tol] = forward_c.screen_parameters(singularity_tol, constants[2])
    if p is not s.params_from:
        s.params[...] = s.params_from = p
    _small_run(hit, flat, _MOTION_INPUTS)
    return ForwardMotion(s.g.copy(), s.tw.copy(), s.ac.copy(), s.acc.copy()), s.status.copy()


def _small_kinematics(mech: MechanismLike, flat: dict, tol: float, max_iterations: int,
                      constants: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``forward_c.forward_kinematics`` of :func:`_small_batch`'s arrays through :func:`_small_slot`
    (the same inputs and kernel: the same values)."""
    hit = _small_slot(mech, flat, ("q",), constants, False)
    if hit is None:
        return None
    s = hit[1]
    if tol != s._last[1] or max_iterations != s._last[2]:
        s.set_options(s._last[0], tol, max_iterations, s.lim)
    _small_run(hit, flat, ("q",))
    return s.g.copy(), s.res.copy(), s.status.copy()


def _pose_error(mech, g, flat, twist, A, valid, batch, kw, errors):
    """Accuracy of :meth:`forward_motion` beyond the evaluators' own: the pose g
    from Newton's method is off by about its next step ``dg = -J_q^+ (q(g) - q*)``
    (rounding-level residual times cond(J_q), large near a singularity); g,
    twist and accelerator must stay within the accuracy contract when g moves
    by dg (estimate: twice the change).  Returns the valid samples."""
    idx = np.flatnonzero(valid)
    if len(idx) == 0:
        return valid
    geo = mech.geometry_values("forward_motion", kw["geometry"])
    gi = g[idx]
    qi = ev.evaluate("inverse_kinematics", {"g": gi}, geo, len(idx), "numpy", mech.key)["q"]
    J_q = ev.evaluate("actuator_jacobian", {"g": gi}, geo, len(idx), "numpy", mech.key)["J_q"]
    with np.errstate(all="ignore"):
        dg = -np.einsum("nij,nj->ni", np.linalg.pinv(J_q), qi - flat["q"][idx])
    mask = dict(kw, errors="mask")
    tw2 = mech.forward_velocity(gi + dg, flat["q_a_dot"][idx], **mask)
    A2 = mech.forward_accelerator(gi + dg, flat["q_a_dot"][idx], flat["q_a_ddot"][idx], **mask)
    bad = ~(tw2.valid & A2.valid)
    what = np.full(len(idx), "", dtype=object)
    for label, y, change in (("g", gi, dg), ("twist", twist[idx], tw2.value - twist[idx]),
                             ("accelerator", A[idx], A2.value - A[idx])):
        e = 2 * np.linalg.norm(change, axis=1)
        b = ~(e <= ACCURACY_RTOL * np.linalg.norm(y, axis=1) + ACCURACY_ATOL)
        what[b & (what == "")] = label
        bad |= b
    if bad.any() and errors == "raise":
        j = int(np.flatnonzero(bad)[0])
        raise SingularConfigurationError(
            f"forward_motion: the pose is determined by q only to {np.linalg.norm(dg[j]):.3g} at "
            f"{sample_label(batch, int(idx[j]))} (Newton's next step; J_q is ill-conditioned there), so "
            f"{what[j] or 'the motion'} cannot be computed to {ACCURACY_RTOL:g} relative",
            samples=idx[bad])
    out = valid.copy()
    out[idx[bad]] = False
    return out
