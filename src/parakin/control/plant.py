"""The fixed-step RK4 of the closed-loop equations of motion in actuator coordinates.

The plant is :class:`parakin.dynamics.bound_forward.BoundForwardDynamics`
(``mech.bind('forward_dynamics')``): each stage finds the pose by forward
kinematics warm-started from the last one, so the state stays on the closed
chain's constraint manifold.
"""

from __future__ import annotations

import numpy as np

from parakin.dynamics.bound_forward import BoundForwardDynamics

__all__ = ["rk4_step"]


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
