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
from functools import cache

import numpy as np

from . import _evaluators as ev
from .errors import GeneratedArtifactError

STATUS_OK, STATUS_NO_CONVERGENCE = 0, 1

_D = ctypes.c_void_p


@cache
def _kernel(mechanism: str, name: str):
    lib = ev._c_library(mechanism, ev.FORWARD).lib
    try:
        fn = getattr(lib, f"parakin_{ev._name(mechanism)}_{name}")
    except AttributeError:
        raise GeneratedArtifactError(
            f"the generated C kernels of {mechanism!r} have no {name} (generated before forward kinematics in C); "
            "run `make regenerate` (or derive the description again)") from None
    fn.restype = ctypes.c_long
    ins = 3 if name == "forward_kinematics" else 5  # q, g0, geometry (+ q_a_dot, q_a_ddot)
    outs = 3 if name == "forward_kinematics" else 5  # g, residual, status (+ twist, acceleration)
    fn.argtypes = [ctypes.c_long] + [_D] * ins + [ctypes.c_double, ctypes.c_long] + [_D] * outs
    return fn


def _c(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def forward_kinematics(mechanism: str, q, g0, geometry, tol: float, max_iterations: int):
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

    Returns
    -------
    g : ndarray, shape (n, n_g)
        Poses (canonical chart where converged, else the last iterate).
    residual : ndarray, shape (n,)
        ``max_i |q_i(g) - q_i|`` at ``g`` (``inf``: a limb out of reach).
    status : ndarray of int32, shape (n,)
        0 converged, 1 not.
    """
    q, g0, geo = _c(q), _c(g0), _c(geometry)
    n = len(q)
    g = np.empty_like(g0)
    res = np.empty(n)
    status = np.empty(n, dtype=np.int32)
    if n:
        _kernel(mechanism, "forward_kinematics")(n, q.ctypes.data, g0.ctypes.data, geo.ctypes.data, float(tol),
                                                  int(max_iterations), g.ctypes.data, res.ctypes.data,
                                                  status.ctypes.data)
    return g, res, status


def forward_motion(mechanism: str, q, q_a_dot, q_a_ddot, g0, geometry, tol: float, max_iterations: int):
    """Pose, twist and acceleration from actuator positions, rates and accelerations: one C call.

    Parameters
    ----------
    q, q_a_dot, q_a_ddot : ndarray, shape (n, f)
        Actuator positions [m or rad], rates [m/s or rad/s], accelerations [m/s^2 or rad/s^2].
    g0 : ndarray, shape (n, n_g)
    geometry : sequence of float
    tol : float
    max_iterations : int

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
        _kernel(mechanism, "forward_motion")(n, q.ctypes.data, qd.ctypes.data, qdd.ctypes.data, g0.ctypes.data,
                                              geo.ctypes.data, float(tol), int(max_iterations), g.ctypes.data,
                                              tw.ctypes.data, ac.ctypes.data, res.ctypes.data, status.ctypes.data)
    return g, tw, ac, res, status


def clear_caches() -> None:
    _kernel.cache_clear()
