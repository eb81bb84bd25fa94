"""What the evaluators return: masked results and the named tuples of several outputs.

Shapes: ``(...)`` is the batch shape of the inputs, f the number of actuators,
n_g of generalized coordinates.  SI units; twists and accelerations are the
platform's at O' on base axes.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

__all__ = ["Masked", "Motion", "ForwardMotion", "Dynamics", "ForwardDynamics", "Result", "ordinary_acceleration"]

Result = Any
"""What an evaluating method returns: its documented value, or ``Masked(value, valid)`` with ``errors='mask'``."""


class Masked(NamedTuple):
    """Result of ``errors='mask'``: ``value`` has NaN where ``valid`` is False.

    Attributes
    ----------
    value : ndarray, tuple or named tuple
        What the function returns with ``errors='raise'``.
    valid : ndarray of bool, shape (...)
        The batch's valid samples.
    """

    value: Any
    valid: np.ndarray


class Motion(NamedTuple):
    """Kinematic quantities along a path (see :meth:`parakin.mechanism.Mechanism.motion`).

    Attributes
    ----------
    q : ndarray, shape (..., f)
        Actuated joint displacements [m or rad].
    q_a_dot : ndarray, shape (..., f)
        Actuator rates [m/s or rad/s].
    q_a_ddot : ndarray, shape (..., f)
        Actuator accelerations [m/s^2 or rad/s^2].
    twist : ndarray, shape (..., 6)
        (v [m/s]; w [rad/s]) of the platform at O'.
    acceleration : ndarray, shape (..., 6)
        (v_dot [m/s^2]; w_dot [rad/s^2]), the ordinary acceleration.
    """

    q: np.ndarray
    q_a_dot: np.ndarray
    q_a_ddot: np.ndarray
    twist: np.ndarray
    acceleration: np.ndarray


class ForwardMotion(NamedTuple):
    """Platform motion from actuator inputs alone (see :meth:`parakin.mechanism.Mechanism.forward_motion`).

    Attributes
    ----------
    g : ndarray, shape (..., n_g)
        Generalized coordinates of the pose [m, rad].
    twist : ndarray, shape (..., 6)
        (v [m/s]; w [rad/s]) of the platform at O'.
    accelerator : ndarray, shape (..., 6)
        A = (v_dot - w x v; w_dot) [m/s^2; rad/s^2] (Eq. 13).
    acceleration : ndarray, shape (..., 6)
        (v_dot [m/s^2]; w_dot [rad/s^2]), the ordinary acceleration.
    """

    g: np.ndarray
    twist: np.ndarray
    accelerator: np.ndarray
    acceleration: np.ndarray


class Dynamics(NamedTuple):
    """Result of :meth:`parakin.mechanism.Mechanism.inverse_dynamics`.

    Attributes
    ----------
    force : ndarray, shape (..., f)
        The force [N] (torque [N m] for a revolute actuator) each actuator exerts
        on its moving link, positive where q grows.
    constraint : ndarray, shape (..., N - f)
        Intensities of the constraint wrenches J_c in the wrenches the limbs exert
        on the platform [N times the inverse unit of J_c's force part].
    power : ndarray, shape (..., f)
        ``force * q_a_dot`` [W].
    """

    force: np.ndarray
    constraint: np.ndarray
    power: np.ndarray


def ordinary_acceleration(twist: np.ndarray, accelerator: np.ndarray) -> np.ndarray:
    """Ordinary acceleration ``(v_dot; w_dot)`` of O' from the accelerator (Eq. 13).

    Parameters
    ----------
    twist : ndarray, shape (..., 6)
        ``(v; w)`` [m/s; rad/s].
    accelerator : ndarray, shape (..., 6)
        ``A = (v_dot - w x v; w_dot)`` [m/s^2; rad/s^2].

    Returns
    -------
    ndarray, shape (..., 6)
        ``(A_v + w x v; A_w)`` [m/s^2; rad/s^2].
    """
    v, w = twist[..., :3], twist[..., 3:]
    return np.concatenate([accelerator[..., :3] + np.cross(w, v), accelerator[..., 3:]], axis=-1)


class ForwardDynamics(NamedTuple):
    """Result of :meth:`parakin.mechanism.Mechanism.forward_dynamics`.

    Attributes
    ----------
    q_a_ddot : ndarray, shape (..., f)
        Actuator accelerations [m/s^2 or rad/s^2], ``M^-1 (force - h)``.
    g : ndarray, shape (..., n_g)
        The pose (forward kinematics warm-started from g0, continuous with it) [m or rad].
    g_dot : ndarray, shape (..., n_g)
        Its rates, ``J_q^-1 q_a_dot`` [m/s or rad/s].
    g_ddot : ndarray, shape (..., n_g)
        Its accelerations, ``J_q^-1 (q_a_ddot - J_q_dot g_dot)`` [m/s^2 or rad/s^2].
    """

    q_a_ddot: np.ndarray
    g: np.ndarray
    g_dot: np.ndarray
    g_ddot: np.ndarray
