"""Friction and drive parameters of the actuators, linear like the inertial ones.

Per actuator i, in actuator-force units (N, or N m for a revolute actuator; the force the
actuator exerts on its moving link, positive along q):

    f_friction,i = F_c,i tanh(q_dot_i / w) + F_v,i q_dot_i + F_0,i

Coulomb friction ``F_c`` with a smooth sign (the hyperbolic tangent of the rate over the
width ``w``, so that the regressor is differentiable in q_dot: an exciting trajectory's
optimiser needs that), viscous friction ``F_v`` [N s/m or N m s/rad] and an offset ``F_0``
(a sensor bias, an unbalanced cable).  Each term adds a column to actuator i's row only.

Drive: a motor of rotor inertia ``J_m`` [kg m^2] drives the actuator through a transmission
of ratio k (actuator displacement per motor angle, :attr:`parakin.dynamics.motor.Transmission.k`).
The motor torque is ``tau_m = k (f + f_friction) + J_m q_ddot / k`` (the rigid, lossless
balance of :mod:`parakin.dynamics.motor`; the losses are what the friction terms identify),
and a current ``i = tau_m / K_t`` with the torque constant ``K_t`` [N m/A].  Data given as
motor torques or currents are therefore turned into actuator-force units by
``f_measured = K_t i / k`` (or ``tau_m / k``), and the rotor inertia is one more column,
``q_ddot_i / k_i^2``, whose parameter is ``J_m,i`` itself.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TERMS", "DEFAULT_WIDTH", "friction_regressor", "friction_names", "rotor_regressor", "rotor_names"]

TERMS = ("coulomb", "viscous", "offset")
"""The friction terms, in the order of their columns."""

DEFAULT_WIDTH = 1e-3
"""Width w of the smooth sign [m/s or rad/s]: tanh(q_dot / w) is within 1e-3 of sign(q_dot)
above 4 mm/s, a rate a recorded motion passes through in milliseconds."""


def friction_regressor(q_dot, terms=TERMS, width: float = DEFAULT_WIDTH) -> np.ndarray:
    """The friction columns: ``f_friction = Y_f @ (F_c,1, F_v,1, F_0,1, F_c,2, ...)``.

    Parameters
    ----------
    q_dot : array_like, shape (..., f)
        Actuator rates [m/s or rad/s].
    terms : sequence of str
        A subset of :data:`TERMS`, in that order per actuator.
    width : float
        Width of the smooth sign [m/s or rad/s], > 0.

    Returns
    -------
    Y_f : ndarray, shape (..., f, f len(terms))
        Block diagonal: actuator i's terms in columns ``i len(terms) ...``.

    Raises
    ------
    ValueError
        An unknown term or a width that is not a positive finite number.
    """
    terms = _terms(terms)
    if not (isinstance(width, (int, float)) and np.isfinite(width) and width > 0):
        raise ValueError(f"friction: width must be a positive number [m/s or rad/s], got {width!r}")
    qd = np.asarray(q_dot, dtype=float)
    f = qd.shape[-1]
    cols = {"coulomb": np.tanh(qd / width), "viscous": qd, "offset": np.ones_like(qd)}
    per = np.stack([cols[t] for t in terms], axis=-1)  # (..., f, nt)
    out = np.zeros(qd.shape + (f * len(terms),))
    for i in range(f):
        out[..., i, i * len(terms):(i + 1) * len(terms)] = per[..., i, :]
    return out


def friction_names(f: int, terms=TERMS) -> tuple[str, ...]:
    """``("F_c1", "F_v1", "F_01", "F_c2", ...)``: the friction parameters' names."""
    short = {"coulomb": "F_c", "viscous": "F_v", "offset": "F_0"}
    return tuple(f"{short[t]}{i + 1}" for i in range(f) for t in _terms(terms))


def rotor_regressor(q_ddot, k) -> np.ndarray:
    """The rotor-inertia columns: ``J_m,i q_ddot_i / k_i^2`` in actuator i's row.

    Parameters
    ----------
    q_ddot : array_like, shape (..., f)
        Actuator accelerations [m/s^2 or rad/s^2].
    k : array_like, shape (f,)
        Transmission ratios [m/rad or rad/rad], > 0.

    Returns
    -------
    ndarray, shape (..., f, f)
        Diagonal; the parameters are the rotor inertias [kg m^2].
    """
    qdd = np.asarray(q_ddot, dtype=float)
    k = np.broadcast_to(np.asarray(k, dtype=float), qdd.shape[-1:])
    if not np.all(np.isfinite(k) & (k > 0)):
        raise ValueError(f"rotor inertia: the transmission ratios k must be positive, got {k.tolist()}")
    return qdd[..., :, None] * np.eye(qdd.shape[-1]) / k**2


def rotor_names(f: int) -> tuple[str, ...]:
    """``("J_m1", ...)``: the rotor inertias' names [kg m^2]."""
    return tuple(f"J_m{i + 1}" for i in range(f))


def _terms(terms) -> tuple[str, ...]:
    terms = tuple(terms)
    bad = [t for t in terms if t not in TERMS]
    if bad or len(set(terms)) != len(terms):
        raise ValueError(f"friction: terms must be distinct names among {', '.join(TERMS)}, got {list(terms)}")
    return tuple(t for t in TERMS if t in terms)
