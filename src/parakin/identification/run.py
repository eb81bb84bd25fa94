"""Identification of a mechanism from measured data: the base parameters, friction, drive, and
an inertia file for simulations and controllers.

The model per sample (rows of the f actuators, actuator-force units; :mod:`.friction`):

    f_measured = Y_b(g, g_dot, g_ddot) pi_b + Y_f(q_dot) phi + Y_m(q_ddot) J_m + e

with the base regressor Y_b of :mod:`.base`, solved by ordinary or weighted least squares
(:mod:`.estimate`).  Standard parameters for the inertia file: with ``standard=True`` the
physically consistent estimate (:mod:`.consistent`, an SDP); otherwise the standard values
closest to the prior (the description's, in the scaled norm of :func:`_scales`) with
``K pi = pi_b``: they give the identified forces exactly, and are refused for the file when
they are not physical.

Rates computed from the positions (:mod:`.data`) carry a differentiation error the noise-based
standard deviations do not see.  Where the measurement holds the reference scheme's rates, the
model is fitted with them too and the difference of the two estimates is the rates' error
(``rate_error``): the reference is the more accurate, so the difference is the stated scheme's
error to leading order, while the force noise, the same in both fits, cancels in it.  It is
added to the standard deviations in quadrature (``std = sqrt(std_noise^2 + rate_error^2)``, the
covariance by its outer product) and, where it exceeds the noise part of a parameter's, a
one-line warning says so (:class:`UserWarning`; the command prints it).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from parakin import budget, files
from parakin.dynamics.inertia import InertiaError, body_inertia, check_body
from parakin.dynamics.motor import Transmission, TransmissionError
from parakin.identification import consistent as _sdp
from parakin.identification.base import SYMBOLS, BaseParameters, base_parameters
from parakin.identification.data import Measurement, poses, read_measurements
from parakin.identification.estimate import (
    IdentificationError,
    LeastSquares,
    MissingDriveError,
    least_squares,
)
from parakin.identification.friction import (
    DEFAULT_WIDTH,
    TERMS,
    friction_names,
    friction_regressor,
    rotor_names,
    rotor_regressor,
)

__all__ = ["Identification", "identify", "inertia_file_text", "model_regressor"]


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found.

    Attributes
    ----------
    base : BaseParameters
        The base parameters (names, the combination matrix K).
    names : tuple of str
        Every estimated parameter: the base ones, then friction ``F_c1 ..``, then ``J_m1 ..``.
    estimate : LeastSquares
        ``theta`` and ``std`` in the order of ``names`` (kg, kg m, kg m^2, N, N s/m, ...).
    t : ndarray, shape (n,)
        The samples used [s].
    measured, predicted : ndarray, shape (n, f)
        The measured and the fitted forces in actuator-force units [N or N m].
    standard : ndarray, shape (10 n_bodies,)
        Standard parameters reproducing the identified base ones (module docstring).
    consistent : bool
        Whether ``standard`` is the physically consistent SDP estimate.
    filter : str or None
        How the rates were computed (None: measured).
    body_names : tuple of str
    length : float
        The characteristic length [m] (the scale of rounding in the file).
    rate_error : ndarray, shape (p,), or None
        The estimates' error from computed rates (module docstring); None for measured rates.
    noise_std : ndarray, shape (p,), or None
        The standard deviations from the force noise alone (``estimate.std`` includes the rates' error).
    warnings : tuple of str
        One-line warnings (the rates' error dominating).
    transmission : tuple of Transmission, or None
        The drives (:class:`~parakin.dynamics.motor.Transmission`, one per actuator) where rotor
        inertias were identified: the inertia file's ``[transmission]`` table holds them.
    units : tuple of str
        The SI unit of every estimate, in the order of ``names`` (kg, kg m, kg m^2, N, N s/m, ...).
    """

    base: BaseParameters
    names: tuple[str, ...]
    estimate: LeastSquares
    t: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    standard: np.ndarray
    consistent: bool
    filter: str | None = None
    body_names: tuple[str, ...] = field(default=())
    length: float = 1.0
    rate_error: np.ndarray | None = None
    noise_std: np.ndarray | None = None
    warnings: tuple[str, ...] = ()
    transmission: tuple | None = None
    units: tuple[str, ...] = ()

    @property
    def base_values(self) -> np.ndarray:
        """The base parameters' estimates (r,)."""
        return self.estimate.theta[:self.base.count]


def model_regressor(mech: Any, base: BaseParameters, g, g_dot, g_ddot, q_dot, q_ddot, *, friction=TERMS,
                    width: float = DEFAULT_WIDTH, rotor_k=None, gravity=(0.0, 0.0, -9.81), geometry: Any = None,
                    standard: bool = False) -> np.ndarray:
    """The identification model's regressor ``W`` (n, f, p): base (or all standard) columns,
    friction, rotor inertia (with ``rotor_k``, the transmission ratios)."""
    Y = np.asarray(mech.dynamics_regressor(g, g_dot, g_ddot, gravity=gravity, geometry=geometry))
    parts = [Y if standard else base.regressor(Y)]
    if friction:
        parts.append(friction_regressor(q_dot, friction, width))
    if rotor_k is not None:
        parts.append(rotor_regressor(q_ddot, rotor_k))
    return np.concatenate(parts, axis=-1)


def identify(data: Any, mech: Any, *, base: BaseParameters | None = None, friction=TERMS,
             width: float = DEFAULT_WIDTH, transmission=None, torque_constant=None, rotor: bool = False,
             weighted: bool = True, standard: bool = False, gravity=(0.0, 0.0, -9.81), geometry: Any = None,
             inertia: Any = None, g0=None, cutoff: float | None = None, length_scale: float = 1.0,
             effort: str | None = None) -> Identification:
    """Identify the base parameters (and friction, rotor inertia) of ``mech`` from measured data.

    Parameters
    ----------
    data : Measurement or path-like
        Measured actuator positions and efforts (a CSV: :mod:`parakin.identification.data`).
    mech : Mechanism
    base : BaseParameters, optional
        Default :func:`~parakin.identification.base.base_parameters` of ``mech``.
    friction : sequence of str
        Friction terms per actuator (:data:`~parakin.identification.friction.TERMS`; () for none).
    width : float
        Width of the smooth Coulomb sign [m/s or rad/s].
    transmission : Transmission or sequence of f, optional
        The drives (:class:`parakin.dynamics.motor.Transmission`): needed for motor torques,
        currents and ``rotor``.
    torque_constant : float or sequence of f, optional
        K_t [N m/A] for currents.
    rotor : bool
        Estimate the rotor inertias J_m [kg m^2] too.
    weighted : bool
        Weighted (default) or ordinary least squares.
    standard : bool
        Also the physically consistent standard parameters (an SDP; needs cvxpy).
    gravity : array_like, shape (3,)
        [m/s^2], base axes.
    geometry, inertia : optional
        The mechanism's parameters; the prior inertial values (default the description's).
    g0 : array_like, shape (n_g,), optional
        Initial guess of the first pose's forward kinematics (default the home pose).
    cutoff : float, optional
        Low-pass cutoff [Hz] where rates are computed from the positions (a CSV's; refused for a
        CSV that gives its rates).
    length_scale : float
        Metres per length unit of a CSV's lengths.
    effort : {'f', 'tau_m', 'i'}, optional
        Which effort columns of a CSV to read (:func:`~parakin.identification.data.read_measurements`).

    Returns
    -------
    Identification

    Raises
    ------
    IdentificationError
        Unusable data (the message says why), data that do not excite the parameters, a
        missing transmission or torque constant (:class:`~.estimate.MissingDriveError`), a
        cutoff for a file that gives its rates, an infeasible SDP.

    Warns
    -----
    UserWarning
        Rates computed from the positions whose error moves an estimate by more than its noise's
        standard deviation (module docstring; included in the standard deviations).
    """
    meas = _read(data, mech, length_scale, cutoff, effort)
    base = base if base is not None else base_parameters(mech, geometry=geometry, inertia=inertia, gravity=gravity)
    tr = _transmissions(mech, transmission, meas.kind, rotor)
    k = None if tr is None else np.array([d.k for d in tr])
    y = _to_force(meas, k, torque_constant, mech.f)
    prior = mech.inertial_parameters(inertia, geometry=geometry)
    model = dict(friction=friction, width=width, rotor_k=k if rotor else None, gravity=gravity, geometry=geometry)
    W, y_known, est = _fit(mech, base, (meas.q, meas.q_dot, meas.q_ddot), y, prior, model, g0, weighted)
    names = base.names + (friction_names(mech.f, friction) if friction else ()) + (rotor_names(mech.f) if rotor else ())
    est, rate_error, noise_std, notes = _rates_error(mech, base, meas, y, prior, model, g0, weighted, est, names)
    length = mech.characteristic_length(mech.geometry_values("identify", geometry))
    if standard:
        pi, est = _consistent(mech, base, W, y_known, est, prior, length)
    else:
        pi = closest_standard(base, est.theta[:base.count], prior, length)
    units = parameter_units(base, _units(mech), friction if friction else (), rotor)
    return Identification(base, names, est, meas.t, y, W @ est.theta + (y - y_known), pi, standard, meas.filter,
                          tuple(mech.body_names), length, rate_error, noise_std, notes, tr if rotor else None, units)


def _read(data, mech, length_scale, cutoff, effort) -> Measurement:
    """The measurement (a CSV read), checked against the mechanism and the memory budget."""
    meas = data if isinstance(data, Measurement) else read_measurements(
        data, mech.f, actuator_units=_units(mech), length_scale=length_scale, cutoff=cutoff, effort=effort)
    n = len(meas.t)
    if meas.q.shape[1] != mech.f:
        raise IdentificationError(f"the measurement has {meas.q.shape[1]} actuators, {mech.name} has {mech.f}")
    # the standard regressor, the model's and their weighted copies (4 arrays of n f 10 n_bodies),
    # twice where the rates' error is estimated
    budget.check((8 if meas.reference else 4) * 8 * n * mech.f * (10 * len(mech.body_names) + 4 * mech.f),
                 f"identification from {n} samples", "use fewer samples (resample the data)")
    return meas


_INERTIAL_UNITS = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m"}  # the rest: inertias, kg m^2
_FRICTION_UNITS = {"m": {"coulomb": "N", "viscous": "N s/m", "offset": "N"},
                   "rad": {"coulomb": "N m", "viscous": "N m s/rad", "offset": "N m"}}


def parameter_units(base: BaseParameters, actuator_units, friction=TERMS, rotor: bool = False) -> tuple[str, ...]:
    """The SI unit of every identified parameter, in the order of :attr:`Identification.names`.

    A base parameter is its independent standard parameter plus multiples of others (K has 1 in
    that column, :mod:`.base`), so it has that parameter's unit; friction terms have the actuator's
    force units ('m': N, N s/m; 'rad': N m, N m s/rad), rotor inertias kg m^2."""
    out = [_INERTIAL_UNITS.get(SYMBOLS[k % 10], "kg m^2") for k in base.independent]
    terms = [t for t in TERMS if t in tuple(friction)]
    out += [_FRICTION_UNITS[u][t] for u in actuator_units for t in terms]
    return tuple(out + ["kg m^2"] * (len(actuator_units) if rotor else 0))


def _fit(mech, base, motion, y, prior, model, g0, weighted):
    """The model's regressor W, the forces less the known parameters' and the least squares."""
    q, q_dot, q_ddot = motion
    g, gd, gdd = poses(mech, q, q_dot, q_ddot, geometry=model["geometry"], g0=g0)
    W = model_regressor(mech, base, g, gd, gdd, q_dot, q_ddot, **model)
    Yfull = np.asarray(mech.dynamics_regressor(g, gd, gdd, gravity=model["gravity"], geometry=model["geometry"]))
    y_known = y - base.known_force(Yfull, prior)
    return W, y_known, least_squares(W, y_known, weighted=weighted)


def _rates_error(mech, base, meas, y, prior, model, g0, weighted, est, names):
    """The estimate with the rates' error in its standard deviations, the error, the noise part,
    the warnings (module docstring); the estimate unchanged for measured rates."""
    if meas.reference is None:
        return est, None, None, ()
    ref = _fit(mech, base, meas.reference, y, prior, model, g0, weighted)[2]
    err = est.theta - ref.theta
    noise_std = est.std
    std = np.sqrt(noise_std**2 + err**2)
    est = replace(est, std=std, cov=est.cov + np.outer(err, err))
    ratio = np.abs(err) / np.where(noise_std > 0, noise_std, np.inf)
    notes = ()
    if ratio.max() > 1:
        i = int(np.argmax(ratio))
        notes = (f"the rates computed from the positions move the estimates by up to {ratio[i]:.3g} times their "
                 f"noise's standard deviation ({names[i]}; included in the standard deviations): raise the "
                 "cutoff or sample faster for a fast motion, lower it for noisy positions, or give measured "
                 "rates (q1_dot.., q1_ddot..)",)
        warnings.warn(notes[0], UserWarning, stacklevel=3)
    return est, err, noise_std, notes


def _consistent(mech, base, W, y_known, est, prior, length):
    """The SDP's standard parameters and the estimate with its theta (consistent.py)."""
    Ww = (W / est.sigma[None, :, None]).reshape(-1, W.shape[-1])
    R = np.linalg.qr(Ww, mode="r")
    pi, extra = _sdp.consistent_estimate(base.K, R, est.theta, prior, _massive(base, len(mech.body_names)),
                                         _free(base, len(prior)), length)
    theta = np.concatenate([base.values(pi), extra])
    res = y_known - W @ theta  # the consistent fit (equal to the LS one when stage 1 succeeds)
    return pi, replace(est, theta=theta, residual=res, rms=np.sqrt(np.mean(res**2, axis=0)))


def closest_standard(base: BaseParameters, pi_b, prior, length: float) -> np.ndarray:
    """The standard parameters nearest ``prior`` (scaled: mass, first moments per L, inertias
    per L^2) with ``K pi = pi_b`` and the known ones at the prior."""
    D = _sdp.scales(np.asarray(prior, dtype=float), length)
    KD = base.K * D[None, :]
    dz = np.linalg.lstsq(KD, np.asarray(pi_b) - base.K @ prior, rcond=None)[0]
    return prior + D * dz


def _massive(base: BaseParameters, nb: int) -> list[int]:
    known = set(base.known)
    return [b for b in range(nb) if not all(10 * b + k in known for k in range(10))]


def _free(base: BaseParameters, n: int) -> list[int]:
    known = set(base.known)
    return [k for k in range(n) if k not in known]


def _units(mech) -> list[str]:
    return ["m" if lb.actuated_type == "P" else "rad" for lb in mech.spec.limbs if lb.actuated]


def _transmissions(mech, transmission, kind: str, rotor: bool):
    """The drives (f,), or None where they are not needed."""
    if transmission is None:
        if kind != "force" or rotor:
            raise MissingDriveError("rotor inertias" if rotor else f"motor {kind}s", "the transmission (lead, ratio)",
                                    "transmission")
        return None
    tr = (transmission,) * mech.f if not isinstance(transmission, (tuple, list)) else tuple(transmission)
    if len(tr) != mech.f:
        raise IdentificationError(f"transmission: expected 1 or {mech.f} (one per actuator), got {len(tr)}")
    return tr


def _to_force(meas: Measurement, k, torque_constant, f: int) -> np.ndarray:
    """The measured efforts in actuator-force units (friction.py: K_t i / k, tau_m / k)."""
    if meas.kind == "force":
        return meas.effort
    tau = meas.effort
    if meas.kind == "current":
        if torque_constant is None:
            raise MissingDriveError("currents", "the motors' torque constant K_t [N m/A]", "torque_constant")
        kt = np.broadcast_to(np.asarray(torque_constant, dtype=float), (f,))
        if not np.all(np.isfinite(kt) & (kt > 0)):
            raise IdentificationError(f"the torque constant must be positive [N m/A], got {kt.tolist()}")
        tau = meas.effort * kt
    return tau / k


_ROUNDING = 1e-13  # relative to the body's m L^2: values below are rounding of zero


def inertia_file_text(ident: Identification, source: str = "") -> str:
    """An inertia file (``--inertia`` format, :mod:`parakin.dynamics.inertia`) with the identified
    standard parameters: mass, com and inertia about the com per body.

    Raises
    ------
    IdentificationError
        A body whose values are not physical (run the consistent estimate: ``standard=True``).
    """
    how = "physically consistent estimate (SDP)" if ident.consistent else \
        "standard values nearest the description's that give the identified base parameters"
    lines = [f"# identified by parakin{' from ' + source if source else ''}: {how}",
             f"# {ident.base.count} base parameters; masses kg, lengths m, inertias kg m^2 about the com", ""]
    length = ident.length
    for b, name in enumerate(ident.body_names):
        m, c, I = body_inertia(ident.standard[10 * b:10 * b + 10])
        if m == 0 and not np.any(ident.standard[10 * b:10 * b + 10]):
            continue
        I = (I + I.T) / 2
        # rounding of an exact zero (a point-mass carriage: 1e-26 kg m^2 from K's solve) is zero
        I[np.abs(I) < _ROUNDING * max(m * length**2, float(np.abs(I).max()))] = 0.0
        try:
            check_body(name, m, c, I)
        except InertiaError as exc:
            raise IdentificationError(f"{exc}: these values fit the forces but are not physical; ask for the "
                                      "physically consistent estimate (--standard, standard=True)") from None
        rows = ", ".join("[" + ", ".join(_num(v) for v in row) + "]" for row in I)
        lines += [f'[bodies."{name}"]', f"mass = {_num(m)}", f"com = [{', '.join(_num(v) for v in c)}]",
                  f"inertia = [{rows}]", ""]
    return "\n".join(lines + _transmission_lines(ident))


def _transmission_lines(ident: Identification) -> list[str]:
    """The ``[transmission]`` table (:func:`parakin.dynamics.motor.transmissions`) with the identified
    rotor inertias, the drives' lead, ratio and efficiency as given; none without rotor inertias."""
    if ident.transmission is None:
        return []
    J = ident.estimate.theta[-len(ident.transmission):]
    try:
        drives = [Transmission(d.lead, d.ratio, d.efficiency, float(j)) for d, j in zip(ident.transmission, J)]
    except TransmissionError as exc:
        raise IdentificationError(f"the identified rotor inertias {J.tolist()} [kg m^2]: {exc}: not physical; "
                                  "identify without them, or record a motion that accelerates the actuators "
                                  "more") from None
    leads = [d.lead for d in drives]
    lines = ["# the drives as given, with the identified rotor inertias [kg m^2, at the motor shaft]",
             "[transmission]"]
    if all(v is not None for v in leads):
        lines.append(f"lead = [{', '.join(_num(v) for v in leads)}]")
    elif any(v is not None for v in leads):  # the table holds one list per key: no place for a mixed one
        return ["# rotor inertias [kg m^2]: " + ", ".join(f"J_m{i + 1} = {_num(j)}" for i, j in enumerate(J)),
                "# (prismatic and revolute drives mixed: no [transmission] table can hold their leads)", ""]
    lines += [f"{key} = [{', '.join(_num(getattr(d, key)) for d in drives)}]"
              for key in ("ratio", "efficiency", "rotor_inertia")]
    return lines + [""]


def _num(v: float) -> str:
    if not math.isfinite(v):
        raise IdentificationError("an identified value is not finite")
    return repr(float(v) + 0.0)


def write_inertia_file(path, ident: Identification, source: str = "") -> Path:
    """Write :func:`inertia_file_text` through :func:`parakin.files.write_text` (atomic)."""
    files.write_text(Path(path), inertia_file_text(ident, source), what="inertia file")
    return Path(path)
