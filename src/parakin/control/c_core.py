"""The simulation loop of the built-in computed-torque controller in C (:mod:`parakin.runtime.c_simulation`).

:func:`run` is :func:`parakin.control.simulation._run` with the built-in controller
in one C call: the same steps (pose, measured state, controller, saturation, RK4 with
the forces held) on the generated kernels of the forward library, taken as function
pointers, the motors' torque limits included.  It returns None where the C loop stops (no convergence, a joint limit, a
singular pose, the flipped chart of a start): the caller then runs the Python loop,
which raises the ordinary error with its message (or, for a flipped start, simulates).
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from parakin.control.plant import MotorLimit
from parakin.runtime import c_dynamics

__all__ = ["run"]


def _motor_vector(motor: MotorLimit) -> np.ndarray:
    """The C loop's motor array: k, eta, J_rotor / k, the torque limit [N m], f of each."""
    tr, top = motor
    k = np.array([t.k for t in tr])
    return np.ascontiguousarray(np.concatenate([k, [t.efficiency for t in tr],
                                                np.array([t.rotor_inertia for t in tr]) / k, top]), dtype=float)

def _d(a: np.ndarray) -> Any:
    return a.ctypes.data


def run(mech: Any, geo: tuple, inertia_plant: np.ndarray, inertia_model: np.ndarray, gravity: np.ndarray,
        limits: np.ndarray | None, gains: tuple[float, float], dt: float, sub: int, singularity_tol: float,
        ref: tuple[np.ndarray, np.ndarray, np.ndarray], noise: tuple[np.ndarray, np.ndarray], force_limit: np.ndarray,
        g_start: np.ndarray, motor: MotorLimit | None = None) -> dict | None:
    """The recorded arrays of :func:`parakin.control.simulation._run`, or None (see the module docstring).

    Parameters
    ----------
    mech : Mechanism
        f == n_g.
    geo : tuple of float
        The geometry values.
    inertia_plant, inertia_model : ndarray, shape (10 n_bodies,)
        The plant's and the controller's inertial parameters.
    gravity : ndarray, shape (3,)
        [m/s^2].
    limits : ndarray or None
        The flat joint-limit vector checked at the poses (None: not checked).
    gains : (float, float)
        K_p [1/s^2], K_d [1/s].
    dt, sub : float, int
        The RK4 step [s] and steps per tick.
    singularity_tol : float
        The threshold of the kernels' transmission and pivot-ratio outputs.
    ref : (q_r, q_r_dot, q_r_ddot), each (n, f)
        The reference at the ticks.
    noise : (ndarray, ndarray), each (n, f)
        The measurement noise added at each tick to q and q_dot.
    force_limit : ndarray, shape (f,)
        Saturation (inf: none).
    g_start : ndarray, shape (n_g,)
        The first warm start.
    motor : MotorLimit or None
        The motors' torque limits (:func:`parakin.control.plant.saturate`, after ``force_limit``).

    Returns
    -------
    dict or None
    """
    sim, fns = c_dynamics.simulate_function(mech.key), c_dynamics.pointers(mech.key)
    n, f = ref[0].shape
    periodic, nonneg = c_dynamics.chart(mech)
    params = c_dynamics.params(gains[0], gains[1], dt, singularity_tol)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (geo, gravity, periodic, params, inertia_plant,
                                                             inertia_model, *ref, *noise, force_limit, g_start)]
    lim = None if limits is None else np.ascontiguousarray(limits, dtype=float)
    mot = None if motor is None else _motor_vector(motor)
    rec = {k: np.zeros((n, f)) for k in ("q", "q_dot", "q_ddot", "g", "g_dot", "command", "force")}
    sat = np.zeros((n, f), dtype=np.uint8)
    code = ctypes.c_int(0)
    geo_a, grav_a, per_a, par_a, ip, im, qr, qdr, qddr, nq, nqd, fl, gs = arrays
    k = sim(fns, _d(geo_a), None if lim is None else _d(lim), _d(grav_a), _d(per_a), ctypes.c_long(nonneg),
            _d(par_a), _d(ip), _d(im), ctypes.c_long(n), ctypes.c_long(sub), _d(qr), _d(qdr), _d(qddr), _d(nq),
            _d(nqd), _d(fl), None if mot is None else _d(mot), _d(gs), *(_d(rec[x]) for x in ("q", "q_dot", "q_ddot", "g", "g_dot", "command", "force")),
            _d(sat), ctypes.byref(code))
    if k != -1:
        return None
    rec["saturated"] = sat.astype(bool)
    return rec
