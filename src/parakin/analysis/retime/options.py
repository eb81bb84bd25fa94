"""The options of :func:`~parakin.analysis.retime.retime`, checked before any work: the
actuator and motor limits (gathered in one :class:`_Limits`), the transmissions, the grid,
the sampling period and the backend."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from parakin import budget
from parakin.analysis.retime.path import GeometricPath
from parakin.analysis.retime.solver import _toppra
from parakin.dynamics.motor import Transmission
from parakin.mechanism import Mechanism, get
from parakin.runtime.evaluators import BACKEND_CHOICES


@dataclass(frozen=True)
class _Limits:
    """The limits of a retiming, per actuator (f,), None where not given: ``v_max`` (the rate
    limits, lowered by the motor speed limits), ``a_max``, ``f_max``, ``tau_max``, ``n_max``,
    and ``trans`` the f transmissions (with the motor limits)."""

    v_max: np.ndarray
    a_max: np.ndarray
    f_max: np.ndarray | None
    tau_max: np.ndarray | None
    n_max: np.ndarray | None
    trans: tuple[Transmission, ...] | None
    ends: tuple[float, float] = (0.0, 0.0)  # s_dot at s = 0 and 1 [1/s] (rest to rest by default)
    f_rate: np.ndarray | None = None  # force and motor torque rate limits (with jerk limits only)
    tau_rate: np.ndarray | None = None

    def as_dict(self) -> dict:
        """:attr:`RetimeResult.limits <parakin.analysis.retime.result.RetimeResult.limits>`."""
        return {"q_dot_max": self.v_max, "q_ddot_max": self.a_max, "force_max": self.f_max,
                "motor_torque_max": self.tau_max, "motor_speed_max": self.n_max}


def _limit(value, name, f, unit, allow_none=False):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or isinstance(value, str):
        raise ValueError(f"retime: {name} must be positive numbers [{unit}] (a scalar or one per actuator), "
                         f"got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"retime: {name} must be positive numbers [{unit}], got {value!r}") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != f):
        raise ValueError(f"retime: {name} must be a scalar or have shape ({f},) (one per actuator), "
                         f"got shape {arr.shape}")
    arr = np.broadcast_to(arr, (f,)).copy()
    if not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"retime: {name} must be positive and finite [{unit}], got {value!r}")
    return arr


def _transmissions(f, transmission, motor_torque_max, motor_speed_max):
    """The f transmissions of the motor limits (None without them)."""
    trans = None
    if motor_torque_max is not None or motor_speed_max is not None:
        which = "motor_torque_max" if motor_torque_max is not None else "motor_speed_max"
        if transmission is None:
            raise ValueError(f"retime: {which} needs a transmission (transmission=parakin.dynamics.motor.Transmission(lead, "
                             "ratio, efficiency, rotor_inertia), one or one per actuator)")
        trans = (transmission,) * f if isinstance(transmission, Transmission) else tuple(transmission)
        if len(trans) != f or not all(isinstance(t, Transmission) for t in trans):
            raise ValueError(f"retime: transmission must be one parakin.dynamics.motor.Transmission or {f} of them")
    elif transmission is not None:
        raise ValueError("retime: transmission applies only with motor_torque_max or motor_speed_max")
    return trans


def _check_limits(f, q_dot_max, q_ddot_max, force_max, motor_torque_max, motor_speed_max, transmission,
                  loads) -> _Limits:
    """The limits; ``loads``: the options inertia, wrench and force (they need a force or motor
    torque limit)."""
    trans = _transmissions(f, transmission, motor_torque_max, motor_speed_max)
    v_max = _limit(q_dot_max, "q_dot_max", f, "m/s or rad/s")
    a_max = _limit(q_ddot_max, "q_ddot_max", f, "m/s^2 or rad/s^2")
    f_max = _limit(force_max, "force_max", f, "N or N m", allow_none=True)
    tau_max = _limit(motor_torque_max, "motor_torque_max", f, "N m", allow_none=True)
    n_max = _limit(motor_speed_max, "motor_speed_max", f, "rpm", allow_none=True)
    if n_max is not None:  # the motor speed limit as a rate limit of the actuator
        v_max = np.minimum(v_max, n_max * 2 * math.pi / 60 * np.array([t.k for t in trans]))
    if f_max is None and tau_max is None and any(x is not None for x in loads):
        raise ValueError("retime: inertia, wrench and force apply only with force_max or motor_torque_max")
    return _Limits(v_max, a_max, f_max, tau_max, n_max, trans)


# Peak memory per grid point and per column (n_g coordinates + f actuators) of the path's
# coefficients and toppra's constraint arrays and solve: measured 1.14 kB per grid point on the
# 3-PRS (3 + 3 columns) between 20000 and 40000 points, rounded up.
GRID_BYTES_PER_COLUMN = 200


def _check_options(gridpoints, dt, backend, columns=6):
    """The grid (and its memory: ``columns`` = n_g + f), dt and the backend."""
    if isinstance(gridpoints, bool) or not isinstance(gridpoints, (int, np.integer)) or gridpoints < 10:
        raise ValueError(f"retime: gridpoints must be an integer >= 10, got {gridpoints!r}")
    budget.check(float(gridpoints) * columns * GRID_BYTES_PER_COLUMN, f"retime: gridpoints = {gridpoints}",
                 "lower gridpoints (--gridpoints; 1000 resolve the limits within a few %)")
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"retime: dt must be a positive number of seconds, got {dt!r}")
    if backend not in BACKEND_CHOICES:  # ('auto' is resolved by the methods retime calls)
        raise ValueError(f"retime: backend must be 'auto', 'numpy', 'casadi' or 'c', got {backend!r}")


def _ends(s_dot_ends) -> tuple[float, float]:
    """The path rates at the ends, two finite numbers >= 0 [1/s]."""
    try:
        ends = tuple(float(x) for x in s_dot_ends)
    except (TypeError, ValueError):
        ends = ()
    if len(ends) != 2 or not all(math.isfinite(x) and x >= 0 for x in ends):
        raise ValueError(f"retime: s_dot_ends must be two path rates >= 0 [1/s] (at s = 0 and 1), got {s_dot_ends!r}")
    return ends


def _prepare(mechanism, path, q_dot_max, q_ddot_max, force_max, motor_torque_max, motor_speed_max, transmission,
             loads, gridpoints, dt, backend, s_dot_ends=(0.0, 0.0), rates=(None, None)):
    """``(mech, gpath, lim, toppra)``, the options of :func:`~parakin.analysis.retime.retime`
    checked in its order: the limits, the grid, dt and backend, toppra's import, the path."""
    mech = mechanism if isinstance(mechanism, Mechanism) else get(mechanism)
    f_rate, tau_rate = (_limit(v, n, mech.f, u, allow_none=True) for v, n, u in zip(
        rates, ("force_rate_max", "motor_torque_rate_max"), ("N/s or N m/s", "N m/s")))
    motor = motor_torque_max is not None or motor_speed_max is not None
    lim = _check_limits(mech.f, q_dot_max, q_ddot_max, force_max, motor_torque_max, motor_speed_max,
                        transmission if motor or tau_rate is None else None,
                        () if f_rate is not None or tau_rate is not None else loads)  # (a rate limit takes the loads)
    trans = lim.trans
    if tau_rate is not None:
        if transmission is None:
            raise ValueError("retime: motor_torque_rate_max needs a transmission (transmission=parakin.dynamics.motor."
                             "Transmission(lead, ratio, efficiency, rotor_inertia), one or one per actuator)")
        trans = _transmissions(mech.f, transmission, tau_rate, None)
    lim = dataclasses.replace(lim, ends=_ends(s_dot_ends), f_rate=f_rate, tau_rate=tau_rate, trans=trans)
    _check_options(gridpoints, dt, backend, len(mech.coordinates) + mech.f)
    toppra = _toppra()
    gpath = path if isinstance(path, GeometricPath) else GeometricPath(path, len(mech.coordinates))
    return mech, gpath, lim, toppra
