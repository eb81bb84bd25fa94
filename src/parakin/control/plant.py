"""The fixed-step RK4 of the closed-loop equations of motion in actuator coordinates, and the drives' saturation.

The plant is :class:`parakin.dynamics.bound_forward.BoundForwardDynamics`
(``mech.bind('forward_dynamics')``): each stage finds the pose by forward
kinematics warm-started from the last one, so the state stays on the closed
chain's constraint manifold.

**Saturation by the motors' torque limits** (:func:`saturate`), the rotor's
inertia torque included.

A drive limits its motor's torque, and the motor turns its rotor as well as the
transmission: with the model of :mod:`parakin.dynamics.motor`,

    tau_m = J_rotor q_ddot / k + (k F / eta if F q_dot >= 0 else eta k F)

for the actuator force F [N or N m] and the plant's acceleration q_ddot under
the forces (the rotor is not part of the plant: the motor supplies its torque on
top of what the transmission passes on).  At a tick where the commanded forces u
would need ``|tau_m| > tau_max`` of some motor, the saturated motors give
``+-tau_max`` and their forces are what is left after the rotor's share, the
other actuators keep their commands.  The plant's accelerations are affine in
the forces (``q_ddot = a0 + A F``, A = M^-1 from f + 1 evaluations of the forward
dynamics at that state), so for a set of saturated motors and their signs the
forces solve linear equations (``tau_m,i(F) = +-tau_max,i`` for those, ``F_i = u_i``
for the others).  The set is the one that is consistent: every free motor
within its limit, every saturated one short of its command in the direction of
its limit (``+-(F_i - u_i) <= 0``: a motor that could give its command with less
torque is not at its limit).  Since ``d tau_m / d F = (J_rotor / k) A + diag(k / eta
or eta k)`` is a positive diagonal times a symmetric positive definite matrix
plus a positive diagonal (a P-matrix on each branch of the transmission), this
box-constrained problem has one solution; the sets are tried fewest saturated first (3^f - 1 at most, only at
the ticks where a motor would exceed its limit).  The C loop of the built-in controller
(:mod:`parakin.runtime.c_simulation`) runs the same search with ``A = M^-1``, ``a0 = -M^-1 h``
from the tick's generated M and h.

So the motor torque of the recorded forces and accelerations (``motor_load``,
what ``parakin control`` writes) is within the limit at every tick, and equal
to it where the saturation flag is set.  The forces are held between ticks
(zero-order hold); the rotor's share follows the acceleration within a tick, so
the limit holds at the ticks, not between them.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from parakin.dynamics.bound_forward import BoundForwardDynamics
from parakin.dynamics.motor import Transmission, motor_load
from parakin.errors import SimulationError

__all__ = ["rk4_step", "MotorLimit", "motor_limit", "saturate"]


def rk4_step(plant: BoundForwardDynamics, q: np.ndarray, q_dot: np.ndarray, force: np.ndarray, dt: float,
             a1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of ``(q, q_dot)' = (q_dot, q_ddot)`` with the forces held.

    Parameters
    ----------
    plant : BoundForwardDynamics
        The equations of motion (``mech.bind('forward_dynamics')``).
    q, q_dot : ndarray, shape (f,)
        The state [m or rad; per s].
    force : ndarray, shape (f,)
        Actuator forces, constant over the step (zero-order hold) [N or N m].
    dt : float
        The step [s].
    a1 : ndarray, shape (f,), optional
        The accelerations at (q, q_dot) if already evaluated.

    Returns
    -------
    (q, q_dot) : ndarrays, shape (f,)
        The state after ``dt`` (local error O(dt^5)).
    """
    a1 = plant.accelerations(q, q_dot, force)[0] if a1 is None else a1
    v2 = q_dot + 0.5 * dt * a1
    a2 = plant.accelerations(q + 0.5 * dt * q_dot, v2, force)[0]
    v3 = q_dot + 0.5 * dt * a2
    a3 = plant.accelerations(q + 0.5 * dt * v2, v3, force)[0]
    v4 = q_dot + dt * a3
    a4 = plant.accelerations(q + dt * v3, v4, force)[0]
    q_new = q + dt / 6 * (q_dot + 2 * v2 + 2 * v3 + v4)
    qd_new = q_dot + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return q_new, qd_new

_REL = 1e-12  # a torque within this fraction of its limit is at it (the linear solve's round-off)


class MotorLimit(NamedTuple):
    """The motors' torque limits and the transmissions they act through (f of each)."""

    transmissions: tuple[Transmission, ...]
    torque: np.ndarray  # [N m], (f,), positive


def motor_limit(value: Any, f: int) -> MotorLimit | None:
    """``simulate``'s ``motor_limit``: None, or ``(transmission(s), torque limit(s))`` checked.

    Parameters
    ----------
    value : None or (Transmission or sequence of f Transmission, float or array_like (f,))
        The transmissions and the motors' torque limits [N m].
    f : int
        The actuators.

    Returns
    -------
    MotorLimit or None

    Raises
    ------
    ValueError
        Not a pair, not f transmissions, a limit that is not positive and finite.
    """
    if value is None:
        return None
    try:
        trans, torque = value
    except (TypeError, ValueError):
        raise ValueError(f"simulate: motor_limit must be (transmissions, torque limits), got {value!r}") from None
    tr = (trans,) * f if isinstance(trans, Transmission) else tuple(trans)
    if len(tr) != f or not all(isinstance(t, Transmission) for t in tr):
        raise ValueError(f"simulate: motor_limit needs one Transmission or {f} (one per actuator), got {trans!r}")
    try:
        tau = np.broadcast_to(np.asarray(torque, dtype=float), (f,)).copy()
    except (TypeError, ValueError):
        tau = np.full(f, np.nan)
    if not (np.isfinite(tau).all() and (tau > 0).all()):
        raise ValueError(f"simulate: the motor torque limits must be positive [N m], one or {f}, got {torque!r}")
    return MotorLimit(tr, tau)


def saturate(acc: Callable[[np.ndarray], np.ndarray], q_dot: np.ndarray, force: np.ndarray,
             q_ddot: np.ndarray, limit: MotorLimit) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The forces the motors can give at one state, and the accelerations under them.

    Parameters
    ----------
    acc : callable
        ``acc(F) -> q_ddot`` (f,): the plant's accelerations at this state under forces F.
    q_dot : ndarray, shape (f,)
        The actuator rates [m/s or rad/s].
    force, q_ddot : ndarray, shape (f,)
        The commanded forces [N or N m] and ``acc(force)``.
    limit : MotorLimit

    Returns
    -------
    force : ndarray, shape (f,)
        As commanded where the motor torque allows it, else the force at the torque limit.
    q_ddot : ndarray, shape (f,)
        ``acc(force)``.
    saturated : ndarray of bool, shape (f,)
        The actuators whose motor is at its limit.
    """
    tr, top = limit
    tau = motor_load(force, q_dot, q_ddot, tr).torque
    if not (np.abs(tau) > top * (1 + _REL)).any():
        return force, q_ddot, np.zeros(len(force), dtype=bool)
    f = len(force)
    scale = np.maximum(np.abs(force), 1.0)  # (affine: any step is exact but for round-off)
    A = np.column_stack([(acc(force + scale[j] * np.eye(f)[j]) - q_ddot) / scale[j] for j in range(f)])
    lin = (A, q_ddot - A @ force)  # q_ddot = a0 + A F
    for signs in _patterns(f):  # fewest saturated first: the first consistent one is the solution
        F = _forces_at(np.array(signs, dtype=float), force, q_dot, lin, limit)
        if F is not None:
            return F, acc(F), np.array(signs) != 0
    raise SimulationError("simulate: no forces within the motor torque limits satisfy the drives at this state "
                          "(check the transmissions and the limits)")


@functools.cache
def _patterns(f: int) -> tuple[tuple[int, ...], ...]:
    """Every assignment free (0), at +limit (1), at -limit (-1) of f motors but all free, fewest saturated first."""
    return tuple(sorted((p for p in itertools.product((0, 1, -1), repeat=f) if any(p)),
                        key=lambda p: sum(map(abs, p))))


def _forces_at(signs: np.ndarray, u: np.ndarray, q_dot: np.ndarray, lin: tuple, limit: MotorLimit):
    """The forces with the motors of ``signs`` at +-their limits and the others as commanded (u), if they are
    consistent (module docstring: free motors within their limits, saturated ones short of their command in
    the direction of the limit), else None."""
    (A, a0), (tr, top) = lin, limit
    k = np.array([t.k for t in tr])
    eta = np.array([t.efficiency for t in tr])
    rotor = np.array([t.rotor_inertia for t in tr]) / k
    sat, F, one = signs != 0, u.copy(), np.eye(len(u))
    for _ in range(3):  # the transmission's branch (motoring k / eta, generating eta k) of each saturated force
        coef = np.where(F * q_dot >= 0, k / eta, eta * k)
        F = np.linalg.solve(np.where(sat[:, None], rotor[:, None] * A + np.diag(coef), one),
                            np.where(sat, signs * top - rotor * a0, u))
        if np.array_equal(np.where(F * q_dot >= 0, k / eta, eta * k)[sat], coef[sat]):
            break
    else:
        return None
    tau = motor_load(F, q_dot, a0 + A @ F, tr).torque
    short = signs[sat] * (F[sat] - u[sat]) <= _REL * np.maximum(np.abs(u[sat]), 1.0)
    return F if short.all() and (np.abs(tau[~sat]) <= top[~sat] * (1 + _REL)).all() else None
