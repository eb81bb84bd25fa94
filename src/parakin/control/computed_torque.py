"""The computed-torque controller: inverse dynamics along the reference plus PD on the actuator errors.

At a measured state (q, q_dot) and the reference (q_r, q_r_dot, q_r_ddot), with
the errors ``e = q_r - q`` and ``e_dot = q_r_dot - q_dot``,

    tau = M^(q) (q_r_ddot + K_d e_dot + K_p e) + h^(q, q_dot)

with M^ and h^ the model's mass matrix and bias force
(:meth:`~parakin.mechanism.Mechanism.mass_matrix`, :meth:`~parakin.mechanism.Mechanism.bias_force`;
the model's inertia may differ from the plant's).  At zero error it is the
feedforward ``inverse_dynamics`` of the reference; with an exact model the
closed loop is ``e_ddot + K_d e_dot + K_p e = 0`` for every actuator: a
second-order system of natural frequency ``w_n = 2 pi bandwidth`` and damping
ratio ``zeta``, ``K_p = w_n^2``, ``K_d = 2 zeta w_n``.  With the model's inertia
``s`` times the plant's (every body), ``e_ddot + s K_d e_dot + s K_p e =
-(s - 1) M^-1 (M q_r_ddot + h)``: the error a mismatch causes follows from the gains.

Sampled at the period T with zero-order hold, each actuator's error is a double
integrator under a PD held over the period: ``x_k+1 = [[1, T], [0, 1]] x_k -
[T^2/2, T] (K_p e_k + K_d e_dot_k)``, of characteristic polynomial ``z^2 + (K_p
T^2/2 + K_d T - 2) z + (K_p T^2/2 - K_d T + 1)``.  Jury's conditions give it
stable exactly for ``K_d T < 2`` and ``K_p T / 2 < K_d`` (the third, ``K_p T^2 > 0``,
always holds; for zeta > 1 the root condition below 1/zeta is implied), i.e.
``w T < min(1 / zeta, 4 zeta)``: critically damped, the bandwidth must stay
below ``rate / (2 pi)`` (159 Hz at 1 kHz: the Nyquist frequency ``rate / 2``
over pi, about a third of it).  :func:`max_bandwidth` states it; the simulation refuses
a bandwidth past it (well below it, the sampled loop behaves as the continuous one).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from parakin.runtime.evaluators import DEFAULT_BACKEND

__all__ = ["ComputedTorque", "gains", "max_bandwidth", "check_sampling", "scaled_inertia"]


def gains(bandwidth: float, damping: float = 1.0) -> tuple[float, float]:
    """``(K_p [1/s^2], K_d [1/s])`` of the error dynamics of natural frequency ``2 pi bandwidth``.

    Parameters
    ----------
    bandwidth : float
        The natural frequency of the error dynamics [Hz], positive.
    damping : float
        The damping ratio zeta (1: critically damped), positive.

    Returns
    -------
    (float, float)

    Raises
    ------
    ValueError
        A bandwidth or damping that is not a positive finite number.
    """
    for name, v in (("bandwidth", bandwidth), ("damping", damping)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"computed torque: {name} must be a positive number, got {v!r}")
    w = 2 * math.pi * bandwidth
    return w * w, 2 * damping * w


def max_bandwidth(damping: float, control_rate: float) -> float:
    """The bandwidth [Hz] past which the sampled PD's error dynamics are unstable (module docstring).

    ``w T < min(1 / zeta, 4 zeta)`` with ``w = 2 pi bandwidth``, ``T = 1 / control_rate``: the
    exact stability bound of the exact model's error dynamics under zero-order hold (a model
    whose inertia is s > 1 times the plant's scales both gains by s and lowers it by s).

    Parameters
    ----------
    damping : float
        zeta, positive.
    control_rate : float
        The controller's sampling rate [Hz], positive.

    Returns
    -------
    float
    """
    return min(1.0 / damping, 4.0 * damping) * control_rate / (2 * math.pi)


def check_sampling(bandwidth: float, damping: float, control_rate: float, func: str = "simulate") -> None:
    """Raise ValueError (one line: the bound and the options to change) for a bandwidth at or past
    :func:`max_bandwidth`, where the sampled loop diverges (and for what :func:`gains` refuses)."""
    gains(bandwidth, damping)
    top = max_bandwidth(damping, control_rate)
    if bandwidth >= top:
        raise ValueError(
            f"{func}: bandwidth {bandwidth:g} Hz is too high for the control rate {control_rate:g} Hz: the sampled PD "
            f"(zero-order hold) is unstable from 2 pi bandwidth / control_rate = min(1/zeta, 4 zeta), here "
            f"{top:.4g} Hz at damping {damping:g} (keep the bandwidth well below it, a tenth of the control rate "
            f"or less): lower bandwidth (--bandwidth) or raise control_rate (--control-rate)")


def scaled_inertia(mech: Any, scale: Any, inertia: Any = None, geometry: Any = None) -> np.ndarray:
    """The inertial parameters with each body's ten scaled (a body of ``scale`` times the density).

    Parameters
    ----------
    mech : Mechanism
        The mechanism.
    scale : float or dict of str to float
        One factor for every body, or factors by body name (:attr:`~parakin.mechanism.Mechanism.body_names`;
        missing ones 1).
    inertia, geometry
        The parameters scaled (as :meth:`~parakin.mechanism.Mechanism.inertial_parameters`).

    Returns
    -------
    ndarray, shape (10 n_bodies,)

    Raises
    ------
    ValueError
        An unknown body or a factor that is not positive and finite.
    """
    pi = np.array(mech.inertial_parameters(inertia, geometry=geometry), dtype=float)
    names = mech.body_names
    factors = dict.fromkeys(names, scale) if not isinstance(scale, dict) else {n: 1.0 for n in names} | scale
    for name, s in factors.items():
        if name not in names:
            raise ValueError(f"mismatch: unknown body {name!r}; the bodies are {', '.join(names)}")
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
            raise ValueError(f"mismatch: the factor of {name!r} must be a positive number, got {s!r}")
        k = names.index(name)
        pi[10 * k:10 * k + 10] *= s
    return pi


class ComputedTorque:
    """Computed-torque control of a mechanism along a reference (see the module docstring).

    Parameters
    ----------
    mech : Mechanism
        The mechanism (the model's description and geometry).
    reference : callable
        ``reference(t) -> (q_r, q_r_dot, q_r_ddot)``, each (f,), at a time t [s].
    bandwidth, damping : float
        The error dynamics' natural frequency [Hz] (default 10) and damping ratio (default 1).
    inertia, gravity, geometry
        The model's (default the description's): a mismatched model is the plant's inertia
        scaled (:func:`scaled_inertia`).
    backend : {'c', 'numpy'}
        Of the model's bound evaluators.
    g0 : array_like, shape (n_g,), optional
        The first warm start of the model's forward kinematics.

    Attributes
    ----------
    K_p, K_d : float
        The gains [1/s^2, 1/s].
    """

    def __init__(self, mech: Any, reference: Any, *, bandwidth: float = 10.0, damping: float = 1.0,
                 inertia: Any = None, gravity: Any = None, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                 g0: Any = None) -> None:
        self.K_p, self.K_d = gains(bandwidth, damping)
        self.reference = reference
        self._model = mech.bind("forward_dynamics", inertia=inertia, gravity=gravity, geometry=geometry, backend=backend,
                                 g0=g0)

    def __call__(self, t: float, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """The actuator forces [N or N m] at time t [s] for the measured q, q_dot (each (f,))."""
        q_r, qd_r, qdd_r = self.reference(t)
        v = qdd_r + self.K_d * (qd_r - q_dot) + self.K_p * (q_r - q)
        return self._model.forces(q, q_dot, v)
