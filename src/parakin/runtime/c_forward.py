"""Forward kinematics and forward motion on backend 'c': one call of the generated
Newton kernels (``generated/<name>/<name>_forward.c``, compiled with the other
kernels).

The kernels take the same steps as the NumPy reference
(:meth:`parakin.Mechanism.forward_kinematics`): minimum-norm Newton steps,
the backtracking line search, the convergence test ``max |q(g) - q| <= tol``
and the canonical chart; they return one status per sample (0 converged,
1 not).  This module only passes arrays; validation is the caller's.
"""

from __future__ import annotations

import ctypes
import threading
from typing import Any

import numpy as np

from parakin.errors import GeneratedArtifactError
from parakin.runtime import artifacts, c_build, c_sources
from parakin.runtime import threads as batch_threads
from parakin.runtime.c_sources import MotionPacked, Packed
from parakin.runtime.memo import loaded
from parakin.runtime.tolerances import (
    ACCURACY_ATOL,
    ACCURACY_RTOL,
    SCREEN,
    WIDENING,
    output_threshold,
)

STATUS_OK, STATUS_NO_CONVERGENCE = 0, 1

_D = ctypes.c_void_p


@loaded
def _kernel(mechanism: str, name: str):
    lib = c_build.c_library(mechanism, c_sources.FORWARD).lib
    try:
        fn = getattr(lib, f"parakin_{artifacts.stem(mechanism)}_{name}")
    except AttributeError:
        raise GeneratedArtifactError(
            f"the generated C kernels of {mechanism!r} have no {name} (generated before forward kinematics in C); "
            "run `make regenerate` (or derive the description again)") from None
    fn.restype = ctypes.c_long
    # q, g0, geometry (+ q_a_dot, q_a_ddot; + limits, params); g, residual, status (+ twist,
    # accelerator; + the ordinary acceleration)
    ins, outs = {"forward_kinematics": (3, 3), "forward_kinematics_limited": (4, 3), "forward_motion": (5, 5),
                 "forward_motion_screened": (7, 6)}[name]
    fn.argtypes = [ctypes.c_long] + [_D] * ins + [ctypes.c_double, ctypes.c_long] + [_D] * outs
    return fn


def _c(a):
    return np.ascontiguousarray(a, dtype=np.float64)


# Newton costs ~50x a closed-form kernel per sample: a thread pays from a few thousand samples
FORWARD_MIN_CHUNK = 4096


def _chunked(kernel, n: int, threads: int, batched: list, shared: list, outputs: list) -> None:
    """``kernel`` over the batch, in chunks on up to ``threads`` threads (one call when they do not pay).

    ``batched``/``outputs``: (array, values per sample); ``shared``: the scalar arguments between them.
    Each sample is solved by its own call of the per-sample function, so a chunk's results are those
    of one call over the whole batch."""
    bounds = batch_threads.chunk_bounds(n, threads, 64, FORWARD_MIN_CHUNK)

    def task(c):
        s, e = bounds[c], bounds[c + 1]
        ins = [a.ctypes.data + a.itemsize * k * s for a, k in batched]
        outs = [a.ctypes.data + a.itemsize * k * s for a, k in outputs]
        kernel(e - s, *ins, *shared, *outs)

    batch_threads.run([lambda c=c: task(c) for c in range(len(bounds) - 1)], threads)


def forward_kinematics(mechanism: str, q, g0, geometry, tol: float, max_iterations: int, threads: int = 1,
                       limits=None):
    """Newton on ``n`` samples in C.

    Parameters
    ----------
    q : ndarray, shape (n, f)
        Actuator displacements [m or rad].
    g0 : ndarray, shape (n, n_g)
        Initial guesses.
    geometry : sequence of float
    tol : float
        Bound on ``max_i |q_i(g) - q_i|`` [actuator units].
    max_iterations : int
    threads : int
        Threads at most (:func:`parakin.runtime.threads.requested`).
    limits : ndarray, shape (n_limits * 2,), optional
        ``limit_check``'s limits vector: the joint limits are checked at the converged poses
        (status 64 where one is crossed); None: not checked.

    Returns
    -------
    g : ndarray, shape (n, n_g)
        Poses (canonical chart where converged, else the last iterate).
    residual : ndarray, shape (n,)
        ``max_i |q_i(g) - q_i|`` at ``g`` (``inf``: a limb out of reach).
    status : ndarray of int32, shape (n,)
        0 converged (and inside the limits), 1 not converged, 64 converged beyond a limit.
    """
    n = len(q)
    if 0 < n <= _SMALL:  # preallocated buffers and one packed argument (reading addresses costs ~1 us each)
        s = _slot(mechanism, n, q.shape[1], g0.shape[1], len(geometry))
        s.q[...] = q
        s.g0[...] = g0
        s.set_options(geometry, tol, max_iterations, limits)
        s.fn(s.arg)
        return s.g.copy(), s.res.copy(), s.status.copy()
    lim = _c(limits) if limits is not None else None
    q, g0, geo = _c(q), _c(g0), _c(geometry)
    g = np.empty_like(g0)
    res = np.empty(n)
    status = np.empty(n, dtype=np.int32)
    if n:
        ng, f = g0.shape[1], q.shape[1]
        _chunked(_kernel(mechanism, "forward_kinematics_limited"), n, threads,
                 [(q, f), (g0, ng), (geo, 0), (lim, 0) if lim is not None else (_NULL, 0)],
                 [float(tol), int(max_iterations)], [(g, ng), (res, 1), (status, 1)])
    return g, res, status


_SMALL = 64  # batches up to this size go through a per-thread slot


class _Options:
    """What a slot's packed argument holds besides the batch: set only where it changed (a ctypes
    field costs ~0.1 us to write, the geometry's copy ~0.5 us, reading an address ~1 us)."""

    geo: np.ndarray
    args: Any
    lim: np.ndarray | None
    _last: tuple | None = None

    def set_options(self, geometry, tol: float, max_iterations: int, limits) -> None:
        """The geometry (sequence of float), Newton's options and the limits (None: none)."""
        opts = (tuple(geometry), tol, max_iterations)
        if opts != self._last:  # (the geometry tuple and the options: equal values, the same doubles)
            self.geo[...] = opts[0]
            self.args.tol, self.args.max_iterations = float(tol), int(max_iterations)
            self._last = opts
        # (the description's limits: the same array at every call, whose memory the kernel reads)
        lim = None if limits is None else limits if limits is self.lim else _c(limits)
        if lim is not self.lim:
            self.lim = lim
            self.args.limits = lim.ctypes.data if lim is not None else None


class _Slot(_Options):
    """Buffers of one batch size and the packed argument of ``forward_kinematics_packed``."""

    def __init__(self, mechanism: str, n: int, f: int, ng: int, n_geo: int) -> None:
        self.q, self.g0, self.geo = np.zeros((n, f)), np.zeros((n, ng)), np.zeros(n_geo)
        self.g, self.res, self.status = np.zeros((n, ng)), np.zeros(n), np.zeros(n, dtype=np.int32)
        self.fn = packed_kernel(mechanism)
        self.lim = None  # the limits array whose address args holds (kept alive here)
        self.args = Packed(n, self.q.ctypes.data, self.g0.ctypes.data, self.geo.ctypes.data, 0.0, 1,
                           self.g.ctypes.data, self.res.ctypes.data, self.status.ctypes.data, None)
        self.arg = ctypes.c_void_p(ctypes.addressof(self.args))


class _Slots(threading.local):
    def __init__(self) -> None:
        self.slots: dict = {}


_local = _Slots()


def _slot(mechanism: str, n: int, f: int, ng: int, n_geo: int) -> _Slot:
    key = (mechanism, n, f, ng, n_geo)
    s = _local.slots.get(key)
    if s is None or s.fn is not packed_kernel(mechanism):  # (new kernels after clear_caches)
        if len(_local.slots) >= 16:
            _local.slots.clear()
        s = _local.slots[key] = _Slot(mechanism, n, f, ng, n_geo)
    return s


def forward_motion(mechanism: str, q, q_a_dot, q_a_ddot, g0, geometry, tol: float, max_iterations: int,
                   threads: int = 1):
    """Pose, twist and acceleration from actuator positions, rates and accelerations: one C call.

    Parameters
    ----------
    q, q_a_dot, q_a_ddot : ndarray, shape (n, f)
        Actuator positions [m or rad], rates [m/s or rad/s], accelerations [m/s^2 or rad/s^2].
    g0 : ndarray, shape (n, n_g)
    geometry : sequence of float
    tol : float
    max_iterations : int
    threads : int

    Returns
    -------
    g : ndarray, shape (n, n_g)
    twist : ndarray, shape (n, 6)
        (v, w) [m/s, rad/s], as ``forward_velocity`` at g.
    acceleration : ndarray, shape (n, 6)
        The accelerator [m/s^2, rad/s^2], as ``forward_accelerator`` at g.
    residual : ndarray, shape (n,)
    status : ndarray of int32, shape (n,)
    """
    q, qd, qdd, g0, geo = _c(q), _c(q_a_dot), _c(q_a_ddot), _c(g0), _c(geometry)
    n = len(q)
    g = np.empty_like(g0)
    tw, ac = np.empty((n, 6)), np.empty((n, 6))
    res = np.empty(n)
    status = np.empty(n, dtype=np.int32)
    if n:
        ng, f = g0.shape[1], q.shape[1]
        _chunked(_kernel(mechanism, "forward_motion"), n, threads, [(q, f), (qd, f), (qdd, f), (g0, ng), (geo, 0)],
                 [float(tol), int(max_iterations)], [(g, ng), (tw, 6), (ac, 6), (res, 1), (status, 1)])
    return g, tw, ac, res, status


# the parameters of forward_motion_screened: singularity_tol, the accuracy screen, the squared
# twist and accelerator thresholds, ACCURACY_RTOL, ACCURACY_ATOL, then (the packed entry point,
# which computes the two thresholds from its own inputs) the characteristic length
N_PARAMS = 7


_PARAMS: dict = {}  # (singularity_tol, length) -> screen_parameters without rates


def screen_parameters(singularity_tol: float, length: float, q_a_dot=None, q_a_ddot=None) -> np.ndarray:
    """``params`` of ``forward_motion_screened``: the thresholds of :mod:`parakin.runtime.c_status` (the
    per-sample screen of :func:`parakin.core.validity.validity` and :func:`parakin.core.accuracy.check_accuracy`)
    for ``forward_velocity`` (rates only) and ``forward_accelerator`` (rates and accelerations),
    from the whole batch's largest rate and acceleration, as :func:`parakin.core.accuracy.check_accuracy`
    takes them (None: left to the packed entry point, which reads its own inputs)."""
    if q_a_dot is None:  # (the small batches' case: one read-only array per tol and length)
        key = (float(singularity_tol), float(length))
        p = _PARAMS.get(key)
        if p is None:
            if len(_PARAMS) >= 64:
                _PARAMS.clear()
            p = _PARAMS[key] = np.array([key[0], SCREEN, -1.0, -1.0, ACCURACY_RTOL, ACCURACY_ATOL, key[1]])
            p.flags.writeable = False
        return p
    p = np.array([float(singularity_tol), SCREEN, -1.0, -1.0, ACCURACY_RTOL, ACCURACY_ATOL, float(length)])
    if q_a_dot is not None:
        scale = max(length, 1.0)
        v = float(np.abs(q_a_dot).max(initial=0.0)) * scale
        a = float(np.abs(q_a_ddot).max(initial=0.0)) * scale
        for k, acc in ((2, 0.0), (3, a)):
            thr = output_threshold(v, acc, length)
            p[k] = thr * thr * (1.0 + WIDENING) if thr > 0.0 else -1.0  # squared, widened as parakin.runtime.c_status
    return p


def forward_motion_screened(mechanism: str, q, q_a_dot, q_a_ddot, g0, geometry, limits, params, tol: float,
                            max_iterations: int, threads: int = 1):
    """:func:`forward_motion` with the runtime's checks as per-sample status bits: one C call per chunk.

    Parameters
    ----------
    q, q_a_dot, q_a_ddot, g0, geometry, tol, max_iterations, threads
        As :func:`forward_motion`.
    limits : ndarray, shape (n_limits * 2,), or None
        ``limit_check``'s limits vector (None: no joint limit checked).
    params : ndarray, shape (N_PARAMS,)
        :func:`screen_parameters`.

    Returns
    -------
    g, twist, accelerator, acceleration : ndarray, shapes (n, n_g), (n, 6), (n, 6), (n, 6)
        The pose, the twist, the accelerator and the ordinary acceleration.
    status : ndarray of int32, shape (n,)
        0 where the separate calls of :meth:`parakin.Mechanism.forward_motion` accept the
        sample (the bits: ``SCREEN_DOC`` in derive/newton_c.py).
    """
    n = len(q)
    if 0 < n <= _SMALL:  # preallocated buffers and one packed argument (the thresholds computed in C)
        s = _motion_slot(mechanism, n, q.shape[1], g0.shape[1], len(geometry))
        s.q[...], s.qd[...], s.qdd[...], s.g0[...] = q, q_a_dot, q_a_ddot, g0
        if params is not s.params_from or params.flags.writeable:  # (screen_parameters' read-only arrays)
            s.params[...] = params
            s.params_from = params
        s.set_options(geometry, tol, max_iterations, limits)
        s.fn(s.arg)
        return s.g.copy(), s.tw.copy(), s.ac.copy(), s.acc.copy(), s.status.copy()
    q, qd, qdd, g0, geo = _c(q), _c(q_a_dot), _c(q_a_ddot), _c(g0), _c(geometry)
    lim = _c(limits) if limits is not None else None
    par = _c(params)
    g = np.empty_like(g0)
    tw, ac, acc = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    res = np.empty(n)
    status = np.empty(n, dtype=np.int32)
    if n:
        ng, f = g0.shape[1], q.shape[1]
        shared = [(geo, 0), (lim, 0) if lim is not None else (_NULL, 0), (par, 0)]
        _chunked(_kernel(mechanism, "forward_motion_screened"), n, threads,
                 [(q, f), (qd, f), (qdd, f), (g0, ng), *shared], [float(tol), int(max_iterations)],
                 [(g, ng), (tw, 6), (ac, 6), (acc, 6), (res, 1), (status, 1)])
    return g, tw, ac, acc, status


class _MotionSlot(_Options):
    """Buffers of one batch size and the packed argument of ``forward_motion_packed``."""

    def __init__(self, mechanism: str, n: int, f: int, ng: int, n_geo: int) -> None:
        self.q, self.qd, self.qdd = np.zeros((n, f)), np.zeros((n, f)), np.zeros((n, f))
        self.g0, self.geo, self.params = np.zeros((n, ng)), np.zeros(n_geo), np.zeros(N_PARAMS)
        self.g, self.tw, self.ac, self.acc = np.zeros((n, ng)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
        self.res, self.status = np.zeros(n), np.zeros(n, dtype=np.int32)
        self.fn = motion_packed_kernel(mechanism)
        self.params_from = None  # the array params were copied from (read only: screen_parameters)
        self.lim = None  # the limits array whose address args holds (kept alive here)
        addr = [a.ctypes.data for a in (self.q, self.qd, self.qdd, self.g0, self.geo)]
        outs = [a.ctypes.data for a in (self.g, self.tw, self.ac, self.acc, self.res, self.status)]
        self.args = MotionPacked(n, *addr, None, self.params.ctypes.data, 0.0, 1, *outs, f)
        self.arg = ctypes.c_void_p(ctypes.addressof(self.args))


def _motion_slot(mechanism: str, n: int, f: int, ng: int, n_geo: int) -> _MotionSlot:
    key = ("motion", mechanism, n, f, ng, n_geo)
    s = _local.slots.get(key)
    if s is None or s.fn is not motion_packed_kernel(mechanism):  # (new kernels after clear_caches)
        if len(_local.slots) >= 16:
            _local.slots.clear()
        s = _local.slots[key] = _MotionSlot(mechanism, n, f, ng, n_geo)
    return s


class _Null:
    """A NULL array argument for :func:`_chunked` (no limits)."""

    class ctypes:  # noqa: N801 (the attribute numpy arrays have)
        data = 0

    itemsize = 8


_NULL = _Null()


@loaded
def motion_packed_kernel(mechanism: str):
    """``forward_motion_packed`` without argtypes (its one argument is a prebuilt c_void_p)."""
    fn = getattr(c_build.c_library(mechanism, c_sources.FORWARD).lib, f"parakin_{artifacts.stem(mechanism)}_forward_motion_packed")
    fn.restype, fn.argtypes = ctypes.c_long, None
    return fn


@loaded
def packed_kernel(mechanism: str):
    """``forward_kinematics_packed`` without argtypes (its one argument is a prebuilt c_void_p)."""
    fn = getattr(c_build.c_library(mechanism, c_sources.FORWARD).lib, f"parakin_{artifacts.stem(mechanism)}_forward_kinematics_packed")
    fn.restype, fn.argtypes = ctypes.c_long, None
    return fn
