"""Calls of the simulation library (:mod:`parakin.runtime.c_simulation`): its functions and the
generated kernels' addresses it takes, and one state's forward dynamics with packed arguments."""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from parakin.errors import CompilerUnavailableError
from parakin.runtime import c_build, c_call_slots, c_sources
from parakin.runtime.artifacts import stem
from parakin.runtime.c_simulation import KERNELS, SIMULATION
from parakin.runtime.tolerances import FORWARD_MAX_ITERATIONS, FORWARD_TOL

__all__ = ["OneState", "chart", "params", "pointers", "simulate_function"]

_P = ctypes.c_void_p


def pointers(key: str) -> Any:
    """The kernels' addresses the simulation library takes: forward_kinematics_limited, then
    :data:`parakin.runtime.c_simulation.KERNELS` (all in the forward library)."""
    prefix = f"parakin_{stem(key)}_"
    lib = c_build.c_library(key, c_sources.FORWARD).lib
    return (_P * (1 + len(KERNELS)))(*(ctypes.cast(getattr(lib, prefix + n), _P).value
                                       for n in ("forward_kinematics_limited", *KERNELS)))


def simulate_function(key: str) -> Any:
    """``<prefix>simulate`` of the simulation library, with its argument types."""
    fn = getattr(c_build.c_library(key, SIMULATION).lib, f"parakin_{stem(key)}_simulate")
    fn.restype = ctypes.c_long
    L = ctypes.c_long
    fn.argtypes = [_P] * 5 + [L] + [_P] * 3 + [L, L] + [_P] * 8 + [_P] * 7 + [_P, _P]
    return fn


def chart(mech: Any) -> tuple[np.ndarray, int]:
    """(1.0 for each periodic coordinate, the index of the nonnegative one or -1)."""
    names, pose = list(mech.coordinates), mech.spec.pose
    periodic = np.array([1.0 if c in pose.periodic else 0.0 for c in names])
    return periodic, names.index(pose.nonnegative) if pose.nonnegative is not None and pose.flip else -1


def params(K_p: float, K_d: float, dt: float, singularity_tol: float) -> np.ndarray:
    """The ``params`` vector of the library's functions."""
    return np.array([K_p, K_d, dt, FORWARD_TOL, FORWARD_MAX_ITERATIONS, singularity_tol])


class _Packed(ctypes.Structure):
    _fields_ = [("fns", _P), ("geometry", _P), ("limits", _P), ("gravity", _P), ("periodic", _P),
                ("nonneg", ctypes.c_long), ("params", _P), ("inertia", _P), ("q", _P), ("q_dot", _P),
                ("force", _P), ("g", _P), ("g_dot", _P), ("g_ddot", _P), ("q_ddot", _P)]


class OneState:
    """``<prefix>forward_dynamics_packed`` with its buffers: ``q``, ``q_dot``, ``force`` in,
    ``g`` (the warm start, then the pose), ``g_dot``, ``g_ddot``, ``q_ddot`` out (``buffers`` by
    name, ``views`` in that order; the outputs are the rows ``q_ddot, g, g_dot, g_ddot`` of
    ``out``).  ``fast``: ``(call, handle)`` of the compiled extension, ``call(handle, q, q_dot,
    force)`` copies the three (float64, shape (f,), C-contiguous; else -1, nothing called) and
    returns the code; None where the extension is not available.

    Parameters
    ----------
    mech : Mechanism
        f == n_g.
    geometry : sequence of float
        The geometry values.
    limits : ndarray or None
        The flat joint-limit vector checked at the poses.
    inertia, gravity : ndarray
        The inertial parameters (10 n_bodies,) and gravity (3,).
    singularity_tol : float
        The threshold of the kernels' transmission and pivot-ratio outputs.
    """

    def __init__(self, mech: Any, geometry: Any, limits: np.ndarray | None, inertia: np.ndarray, gravity: np.ndarray,
                 singularity_tol: float) -> None:
        n = mech.f
        self._fns = pointers(mech.key)
        fn = getattr(c_build.c_library(mech.key, SIMULATION).lib, f"parakin_{stem(mech.key)}_forward_dynamics_packed")
        fn.restype, fn.argtypes = ctypes.c_int, [_P]
        periodic, nonneg = chart(mech)
        # the outputs are the rows of one (4, f) array: a caller copies them with one copy
        self.out = np.zeros((4, n))
        keep = {"geometry": np.array(geometry, dtype=float), "gravity": np.array(gravity, dtype=float),
                "periodic": periodic, "params": params(0.0, 0.0, 0.0, singularity_tol),
                "inertia": np.array(inertia, dtype=float), **{k: np.zeros(n) for k in ("q", "q_dot", "force")},
                **dict(zip(("q_ddot", "g", "g_dot", "g_ddot"), self.out, strict=True))}
        if limits is not None:
            keep["limits"] = np.ascontiguousarray(limits, dtype=float)
        self.buffers = keep
        self.views = tuple(keep[k] for k in ("q", "q_dot", "force", "g", "g_dot", "g_ddot", "q_ddot"))
        self._args = _Packed(ctypes.cast(self._fns, _P).value, *(keep[k].ctypes.data if k in keep else None for k in
                                                                 ("geometry", "limits", "gravity", "periodic")),
                             nonneg, *(keep[k].ctypes.data for k in ("params", "inertia", "q", "q_dot", "force", "g",
                                                                     "g_dot", "g_ddot", "q_ddot")))
        self._fn, self._arg = fn, ctypes.byref(self._args)
        self.fast = None
        try:  # the compiled extension's call (parakin.runtime.c_call_slots): q, q_dot, force copied in
            ext = c_call_slots.fastcall_module()
        except CompilerUnavailableError:
            ext = None
        if ext is not None:
            bufs = [keep[k] for k in ("q", "q_dot", "force")]
            self.fast = (ext.call, ext.make(ctypes.cast(fn, _P).value, ctypes.addressof(self._args),
                                            tuple(b.ctypes.data for b in bufs), tuple(b.shape for b in bufs)))

    def __call__(self) -> int:
        """Evaluate on the buffers; 0, or the failure code of :mod:`parakin.runtime.c_simulation`."""
        return self._fn(self._arg)
