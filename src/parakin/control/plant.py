"""The closed-loop equations of motion of one state, bound once, and their fixed-step RK4.

A simulation evaluates the forward dynamics at one state about 10^5 times:
:class:`Plant` binds the four generated evaluators it needs once
(:meth:`~parakin.mechanism.Mechanism.bind`: forward kinematics, ``actuator_jacobian``,
``inverse_dynamics`` on the n_g + 1 samples of :mod:`parakin.dynamics.equations`,
``inverse_acceleration``) and evaluates, at a state (q, q_dot) and forces tau,

1. ``g``: Newton's forward kinematics warm-started from the last pose, in the chart
   continuous with it (:func:`parakin.kinematics.continuity.continuous_with`), so the pose
   is on the constraint manifold at every stage to Newton's tolerance (no drift to
   stabilize, unlike a simulation in redundant coordinates);
2. ``g_dot = J_q^-1 q_dot``;
3. ``force = M_id g_ddot + h_id`` (inverse dynamics is affine in g_ddot), so
   ``g_ddot = M_id^-1 (tau - h_id)``;
4. ``q_ddot = inverse_acceleration(g, g_dot, g_ddot)``.

This is :meth:`~parakin.mechanism.Mechanism.forward_dynamics` (the same equations, in
batches) for one state with preallocated buffers.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from parakin.kinematics.continuity import continuous_with

__all__ = ["Plant", "rk4_step"]

_FAR = 1.0  # [rad or m]: a step between warm starts this large is a chart change (a flip), not motion


class Plant:
    """Forward dynamics of one state with bound evaluators.

    Parameters
    ----------
    mech : Mechanism
        A mechanism with bodies and f == n_g.
    inertia, gravity, geometry
        As :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (the plant's true values).
    backend : {'c', 'numpy'}
        'c' (default): the bound C kernels; 'numpy' the generated NumPy (the reference, slow).
    g0 : array_like, shape (n_g,), optional
        The first warm start (default the home pose).
    """

    def __init__(self, mech: Any, *, inertia: Any = None, gravity: Any = None, geometry: Any = None,
                 backend: str = "c", g0: Any = None) -> None:
        ng, f = len(mech.coordinates), mech.f
        if ng != f:
            raise ValueError(f"simulate: {mech.name} has {ng} pose coordinates and {f} actuators; the "
                             "equations of motion in actuator coordinates need as many of each")
        self.mech, self.ng = mech, ng
        kw = dict(geometry=geometry, backend=backend)
        self._fk = mech.bind("forward_kinematics", **kw)
        self._aj = mech.bind("actuator_jacobian", **kw)
        self._id = mech.bind("inverse_dynamics", ng + 1, inertia=inertia, gravity=gravity, **kw)
        self._ia = mech.bind("inverse_acceleration", **kw)
        self._id1 = mech.bind("inverse_dynamics", inertia=inertia, gravity=gravity, **kw)
        self._zero = np.zeros(ng)
        self.g = np.array(mech.home_pose if g0 is None else g0, dtype=float)
        self._G = np.zeros((ng + 1, ng))
        self._Gd = np.zeros((ng + 1, ng))
        self._Gdd = np.eye(ng + 1, ng)
        self._periodic = [list(mech.coordinates).index(n) for n in mech.spec.pose.periodic]
        self._simple = mech.spec.pose.nonnegative is None

    def pose(self, q: np.ndarray) -> np.ndarray:
        """The pose of q by Newton from the last pose, continuous with it (updates the warm start)."""
        g0 = self.g
        g = self._fk(q, g0).copy()
        # the 2 pi k nearest the start, in floats (a 3-vector costs less so); the general
        # chart change (a flip) only where that leaves the pose far from its start
        for i in self._periodic:
            g[i] = g0[i] + (math.pi - (math.pi - (g[i] - g0[i])) % (2 * math.pi))
        if not self._simple and max(abs(a - b) for a, b in zip(g, g0)) > _FAR:
            g = continuous_with(self.mech, g, g0)
        self.g = g
        return g

    def accelerations(self, q: np.ndarray, q_dot: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(q_ddot, g, g_dot, g_ddot)`` at the state (q [m or rad], q_dot) under actuator forces ``force``.

        Raises
        ------
        ValueError, SingularConfigurationError, JointLimitError
            The bound evaluators' errors (a state Newton cannot reach, a singular pose, a limit).
        """
        g = self.pose(q)
        J = self._aj(g)
        g_dot = np.linalg.solve(J, q_dot)
        G, Gd = self._G, self._Gd
        G[...] = g
        Gd[...] = g_dot
        F = self._id(G, Gd, self._Gdd).force
        h = F[-1]
        M_id = (F[:-1] - h).T  # column k: the force of e_k
        g_ddot = np.linalg.solve(M_id, force - h)
        q_ddot = self._ia(g, g_dot, g_ddot).copy()
        return q_ddot, g, g_dot, g_ddot


    def pose_rates(self, g: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """``g_dot = J_q^-1 q_dot`` at the pose g (a new array, shape (n_g,))."""
        return np.linalg.solve(self._aj(g), q_dot)

    def forces(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """Inverse dynamics in actuator coordinates: the forces [N or N m] that give the actuator
        accelerations ``q_ddot`` at the state (q, q_dot) (a new array, shape (f,))."""
        g = self.pose(q)
        J = self._aj(g)
        g_dot = np.linalg.solve(J, q_dot)
        b = self._ia(g, g_dot, self._zero)  # J_q_dot g_dot: q_ddot = J_q g_ddot + b
        g_ddot = np.linalg.solve(J, q_ddot - b)
        return self._id1(g, g_dot, g_ddot).force.copy()


def rk4_step(plant: Plant, q: np.ndarray, q_dot: np.ndarray, force: np.ndarray, dt: float,
             a1: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One classical Runge-Kutta step of ``(q, q_dot)' = (q_dot, q_ddot)`` with the forces held.

    Parameters
    ----------
    plant : Plant
        The equations of motion.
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
