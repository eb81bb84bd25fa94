"""Motor sizing: motor torque and speed from actuator forces through a transmission.

Each actuator is driven by a rotary motor through a transmission: for a
prismatic actuator a ball screw of lead ``lead`` [m/rev] behind a gear of
ratio ``ratio`` (motor revolutions per screw revolution), for a revolute
actuator the gear alone.  The transmission's kinematic ratio (actuator
displacement per motor angle) is

    k = lead / (2 pi ratio)   [m/rad]    (prismatic)
    k = 1 / ratio             [rad/rad]  (revolute)

so the motor's angular velocity and acceleration are ``w_m = q_dot / k``,
``w_m_dot = q_ddot / k`` and its speed ``n_m = 60 w_m / (2 pi)`` [rpm].

Torque model (the motor shaft's balance, rigid transmission, Coulomb-like
efficiency):

    tau_m = J_rotor * w_m_dot + tau_t

``J_rotor`` [kg m^2] is the inertia turning with the motor shaft, referred to
it (rotor, and if the user lumps them in: coupling, screw / gear inertia
divided by ratio^2).  ``tau_t`` is the torque the motor delivers into the
transmission for the actuator force ``F`` (the force the actuator exerts on
its moving link, :meth:`parakin.mechanism.Mechanism.inverse_dynamics`), with
the efficiency ``eta`` always costing the motor:

* motoring, ``F q_dot > 0`` (the motor drives the load; also at rest,
  ``F q_dot = 0``, the conservative choice for holding):
  ``tau_t = k F / eta`` -- the motor supplies the load power plus the losses;
* generating, ``F q_dot < 0`` (the load back-drives the motor, braking):
  ``tau_t = eta k F`` -- the losses absorb part of the returned power.

The rotor's own inertia torque is added on the motor side, after the
transmission (it does not pass through the screw's losses).  Returned power
at the motor shaft is ``tau_m w_m`` [W].  A ball screw's efficiency in
back-driving is in practice somewhat lower than forward; one ``eta`` for both
directions is the common sizing model (state another by a second computation).

Sprint Z3 preset (:data:`SPRINT_Z3_TRANSMISSION`): ILLUSTRATIVE values, not
published data: lead 20 mm, ratio 1 (direct drive), efficiency 0.9, rotor
inertia 1.2e-3 kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from parakin.dynamics.inertia import plausible, read_inertia_toml

__all__ = ["Transmission", "MotorLoad", "SPRINT_Z3_TRANSMISSION", "motor_load", "transmissions", "transmission_file",
           "TransmissionError"]

_KEYS = ("lead", "ratio", "efficiency", "rotor_inertia")


class TransmissionError(ValueError):
    """A transmission's parameters are invalid (the message names the parameter)."""


@dataclass(frozen=True)
class Transmission:
    """One actuator's transmission.

    Parameters
    ----------
    lead : float or None
        Ball-screw lead [m/rev] for a prismatic actuator; None for a revolute
        actuator (gear alone).
    ratio : float
        Gear ratio: motor revolutions per screw (or joint) revolution, > 0.
    efficiency : float
        Transmission efficiency eta in (0, 1].
    rotor_inertia : float
        Inertia turning with the motor shaft, referred to it [kg m^2], >= 0.

    Raises
    ------
    TransmissionError
        A value that is not finite or out of its range, or outside its plausible range
        (:data:`parakin.dynamics.inertia.PLAUSIBLE`: lead 1e-5..1 m/rev, ratio 1e-2..1e4,
        efficiency 0.01..1, rotor inertia 0..100 kg m^2).
    """

    lead: float | None = 0.020
    ratio: float = 1.0
    efficiency: float = 0.9
    rotor_inertia: float = 0.0

    def __post_init__(self):
        for name in _KEYS:
            v = getattr(self, name)
            if name == "lead" and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
                raise TransmissionError(f"transmission: {name} must be a finite number, got {v!r}")
        if self.lead is not None and not self.lead > 0:
            raise TransmissionError(f"transmission: lead must be positive [m/rev], got {self.lead!r}")
        if not self.ratio > 0:
            raise TransmissionError(f"transmission: ratio must be positive, got {self.ratio!r}")
        if not 0 < self.efficiency <= 1:
            raise TransmissionError(f"transmission: efficiency must be in (0, 1], got {self.efficiency!r}")
        if not self.rotor_inertia >= 0:
            raise TransmissionError(f"transmission: rotor_inertia must be >= 0 [kg m^2], got {self.rotor_inertia!r}")
        for name in _KEYS:  # (the ranges of parakin.dynamics.inertia.PLAUSIBLE, with their reasons)
            if getattr(self, name) is not None:
                plausible(name, getattr(self, name), f"transmission: {name}", TransmissionError)

    @property
    def k(self) -> float:
        """Kinematic ratio: actuator displacement per motor angle [m/rad, or rad/rad]."""
        return (self.lead if self.lead is not None else 2 * math.pi) / (2 * math.pi * self.ratio)


#: Illustrative Sprint Z3 ball-screw drive (no published values): lead 20 mm, direct drive,
#: efficiency 0.9, rotor inertia 1.2e-3 kg m^2.
SPRINT_Z3_TRANSMISSION = Transmission(lead=0.020, ratio=1.0, efficiency=0.9, rotor_inertia=1.2e-3)


class MotorLoad(NamedTuple):
    """Motor operating points along a motion, shapes (..., f)."""

    torque: np.ndarray  # motor torque [N m]
    speed: np.ndarray  # motor angular velocity [rad/s]
    rpm: np.ndarray  # motor speed [rev/min]
    power: np.ndarray  # mechanical power at the motor shaft, torque * speed [W]


def transmissions(table, actuator_types) -> tuple[Transmission, ...]:
    """One :class:`Transmission` per actuator from a table (an inertia file's ``[transmission]``).

    Parameters
    ----------
    table : dict
        Keys ``lead`` [m/rev], ``ratio``, ``efficiency``, ``rotor_inertia``
        [kg m^2]; each a number (every actuator) or a list of one number per
        actuator.  Missing keys: ratio 1, efficiency 1, rotor inertia 0; lead
        is required for prismatic actuators and refused for revolute ones.
    actuator_types : sequence of str
        ``'P'`` or ``'R'`` per actuator (f entries).

    Returns
    -------
    tuple of Transmission, length f

    Raises
    ------
    TransmissionError
        Unknown keys, lists of the wrong length, non-numbers, out-of-range values.
    """
    f = len(actuator_types)
    if not isinstance(table, dict):
        raise TransmissionError(f"transmission: expected a table with keys {', '.join(_KEYS)}, got {table!r}")
    unknown = sorted(set(table) - set(_KEYS))
    if unknown:
        raise TransmissionError(f"transmission: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(_KEYS)})")
    per = {}
    for key, value in table.items():
        vals = value if isinstance(value, list) else [value] * f
        if len(vals) != f:
            raise TransmissionError(f"transmission: {key} needs 1 or {f} values (one per actuator), got {len(vals)}")
        for v in vals:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TransmissionError(f"transmission: {key} must be numbers, got {v!r}")
        per[key] = [float(v) for v in vals]
    out = []
    for i, kind in enumerate(actuator_types):
        lead = per["lead"][i] if "lead" in per else None
        if kind == "P" and lead is None:
            raise TransmissionError(f"transmission: actuator {i + 1} is prismatic: give the screw lead [m/rev]")
        if kind != "P" and lead is not None:
            raise TransmissionError(f"transmission: actuator {i + 1} is revolute: a screw lead does not apply")
        out.append(Transmission(lead=lead, ratio=per.get("ratio", [1.0] * f)[i],
                                efficiency=per.get("efficiency", [1.0] * f)[i],
                                rotor_inertia=per.get("rotor_inertia", [0.0] * f)[i]))
    return tuple(out)


def motor_load(force, q_dot, q_ddot, transmission) -> MotorLoad:
    """Motor torque and speed of every actuator along a motion (model in the module docstring).

    Parameters
    ----------
    force : array_like, shape (..., f)
        Actuator forces [N, or N m for revolute actuators], as returned by
        ``inverse_dynamics(...).force``.
    q_dot, q_ddot : array_like, shape (..., f)
        Actuator rates [m/s or rad/s] and accelerations [m/s^2 or rad/s^2].
    transmission : Transmission or sequence of f Transmission

    Returns
    -------
    MotorLoad
        ``torque`` [N m] ``= J_rotor q_ddot / k + (k F / eta if F q_dot >= 0
        else eta k F)``, ``speed = q_dot / k`` [rad/s], ``rpm`` and ``power``
        [W], each (..., f).

    Raises
    ------
    ValueError
        Shapes that do not broadcast or do not end in f; non-finite inputs; a result
        that is not finite (it overflows double precision; the message names the
        quantity and the first sample).
    """
    F, qd, qdd = (np.asarray(x, dtype=float) for x in (force, q_dot, q_ddot))
    try:
        F, qd, qdd = np.broadcast_arrays(F, qd, qdd)
    except ValueError:
        raise ValueError(f"motor_load: force, q_dot and q_ddot do not broadcast: shapes {F.shape}, {qd.shape}, "
                         f"{qdd.shape}") from None
    if F.ndim < 1:
        raise ValueError("motor_load: force, q_dot, q_ddot need the actuators on a last axis (..., f), got scalars")
    f = F.shape[-1]
    tr = (transmission,) * f if isinstance(transmission, Transmission) else tuple(transmission)
    if len(tr) != f or not all(isinstance(t, Transmission) for t in tr):
        raise ValueError(f"motor_load: expected one Transmission or {f} of them (one per actuator)")
    for name, arr in (("force", F), ("q_dot", qd), ("q_ddot", qdd)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"motor_load: {name} has NaN or infinite values")
    k = np.array([t.k for t in tr])
    eta = np.array([t.efficiency for t in tr])
    J = np.array([t.rotor_inertia for t in tr])
    with np.errstate(all="ignore"):  # an overflow is reported below, by quantity and sample
        motoring = F * qd >= 0  # at rest too: holding is sized like driving (the larger torque)
        tau_t = np.where(motoring, k * F / eta, eta * k * F)
        torque = J * qdd / k + tau_t
        speed = qd / k
        load = MotorLoad(torque, speed, speed * (60 / (2 * math.pi)), torque * speed)
    for name, arr in zip(("torque", "speed", "rpm", "power"), load, strict=True):
        _first_non_finite("motor_load", f"motor {name}", arr)
    return load


def _first_non_finite(func: str, name: str, arr) -> None:
    """Raise ValueError (one line naming ``name``, the actuator and the first non-finite sample)
    unless every entry of ``arr`` (..., f) is finite."""
    arr = np.asarray(arr)
    if arr.size == 0 or np.isfinite(arr).all():
        return
    bad = ~np.isfinite(arr.reshape(-1, arr.shape[-1]) if arr.ndim else arr.reshape(1, 1))
    j = int(np.flatnonzero(bad.any(axis=1))[0])
    i = int(np.flatnonzero(bad[j])[0])
    raise ValueError(f"{func}: {name} of actuator {i + 1} is not finite at sample {j}: the inputs are too large to "
                     "evaluate in double precision (check their units and magnitudes)")


def transmission_file(path, actuator_types) -> tuple[Transmission, ...] | None:
    """The ``[transmission]`` table of an inertia file (see :mod:`parakin.dynamics.inertia`), or None without one.

    Parameters
    ----------
    path : str or Path
        The inertia file (TOML; untrusted: parsed with :mod:`tomllib`, bounded in size).
    actuator_types : sequence of str
        ``'P'`` or ``'R'`` per actuator.

    Raises
    ------
    parakin.dynamics.inertia.InertiaError, TransmissionError
        Unreadable file, bad tables or values (the message names the file).
    """
    table = read_inertia_toml(path).get("transmission")
    if table is None:
        return None
    try:
        return transmissions(table, actuator_types)
    except TransmissionError as exc:
        raise TransmissionError(f"{path}: {exc}") from None


def cycle_rms(t, x) -> np.ndarray:
    """Root mean square over the time span, ``sqrt(int x^2 dt / (t[-1] - t[0]))`` (trapezoidal rule).

    The thermal figure motor catalogues use (a motor's continuous rating is
    compared with it).  Samples with NaN (``--allow-invalid``) are left out.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s], increasing (uniform or not).
    x : ndarray, shape (n, ...)

    Returns
    -------
    ndarray, shape x.shape[1:]
        In x's unit; for a single sample, |x| itself.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape[0] < 2:
        return np.abs(x[0])
    ok = np.all(np.isfinite(x.reshape(x.shape[0], -1)), axis=1)
    t, x = t[ok], x[ok]
    if t.shape[0] < 2:
        return np.full(x.shape[1:], np.nan)
    # scaled by the peak, so that x^2 cannot overflow: the RMS of finite values is finite
    peak = np.abs(x).max(axis=0)
    scale = np.where(peak > 0, peak, 1.0)
    return scale * np.sqrt(np.trapezoid((x / scale) ** 2, t, axis=0) / (t[-1] - t[0]))
