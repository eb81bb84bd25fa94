"""``parakin identify``: inertial and friction parameters from measured actuator positions and forces."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from parakin.cli._common import (
    IDENTIFY_OUTPUTS,
    UsageError,
    actuator_units,
    figures,
    finite,
    folder_option_type,
    length_unit_option,
    mechanism_option,
    param_option,
    setup,
    values,
    write_results,
)
from parakin.cli._units import angle_value, per_actuator_si, tokens
from parakin.dynamics.inertia import InertiaError
from parakin.dynamics.motor import TransmissionError, transmission_file
from parakin.identification.estimate import IdentificationError, MissingDriveError
from parakin.identification.excitation import exciting_trajectory
from parakin.identification.friction import DEFAULT_WIDTH, TERMS
from parakin.identification.run import identify, inertia_file_text
from parakin.plots import identification as plots

HELP = """\
Identify a mechanism's base inertial parameters (the combinations of masses, first
moments and inertias the actuator forces determine), each actuator's friction
(Coulomb with a smooth sign tanh(q_dot / width), viscous, offset) and optionally
the rotor inertias, from a CSV of measured motion, by weighted least squares
(weights from the residual variance per actuator; --ols for ordinary), with
standard deviations.

DATA.csv: columns t [s], q1..qf (actuator positions: lengths in --length-unit,
angles in rad), optionally all of q1_dot.. and all of q1_ddot.. (else computed by
a zero-phase 4th-order Butterworth filter at --cutoff, then 4th-order central
differences, their error estimated and added to the standard deviations),
and one group of efforts: f1..ff (actuator forces [N or N m], what parakin
simulate writes; read first when a file has several groups, or --effort),
tau_m1.. (motor torques [N m]) or i1.. (currents [A], with --torque-constant);
torques and currents need the --inertia file's [transmission] table (lead, ratio).

Writes OUT/identified_inertia.toml (an --inertia file for simulate and the
controllers: with --standard the physically consistent estimate, a semidefinite
programme that needs pip install 'parakin[identify]'; without, the standard
values nearest the description's that give the identified base parameters; with
--rotor, a [transmission] table with the drives given and the identified rotor
inertias), OUT/parameters.csv (name, value, standard deviation, SI unit),
OUT/summary.txt and .json
(residual RMS per actuator, condition number) and OUT/identify_fit.png
(measured against predicted forces).

--design (without DATA.csv) writes instead OUT/exciting_trajectory.csv: a
periodic Fourier trajectory of the pose coordinates around the middle of the
description's [workspace] box, inside it and the joint limits, optimised by
IPOPT for a well-conditioned base regressor; record it on the machine (or run
parakin simulate --trajectory OUT/exciting_trajectory.csv), then identify.
"""

OUTPUTS = IDENTIFY_OUTPUTS  # (parakin.cli._common: the names an earlier run may leave)


def add_parser(sub):
    s = sub.add_parser("identify", help="identify inertial and friction parameters from measured motion and forces",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("data", type=Path, nargs="?", metavar="DATA.csv",
                   help="measured actuator positions and forces (or none, with --design)")
    mechanism_option(s)
    s.add_argument("--out", type=folder_option_type, default=Path("identified"), metavar="DIR",
                   help="output folder (default: identified)")
    length_unit_option(s, "unit of lengths in the data and options (default: m)")
    param_option(s)
    s.add_argument("--inertia", type=Path, metavar="FILE.toml",
                   help="prior inertial values (default: the description's) and the [transmission] table")
    s.add_argument("--friction", default=",".join(TERMS), metavar="TERMS",
                   help=f"friction terms per actuator, comma-separated from {', '.join(TERMS)}, or none "
                        "(default: all)")
    s.add_argument("--width", metavar="RATE",
                   help=f"width of the smooth Coulomb sign [m/s; revolute actuators with a unit, 0.6deg/s or "
                        f"0.01rad/s; default {DEFAULT_WIDTH:g} m/s or rad/s]")
    s.add_argument("--cutoff", type=float, metavar="HZ",
                   help="low-pass cutoff for computed rates (default: a tenth of the sampling rate; refused for a "
                        "file that gives its rates)")
    s.add_argument("--rotor", action="store_true", help="also identify the rotor inertias (needs [transmission])")
    s.add_argument("--torque-constant", type=values("torque-constant"), metavar="KT[,KT,...]",
                   help="motor torque constants [N m/A] for current data")
    s.add_argument("--gravity", type=values("gravity"), default=[0.0, 0.0, -9.81], metavar="GX,GY,GZ",
                   help="gravity [m/s^2, base axes; default 0,0,-9.81]")
    s.add_argument("--effort", choices=["f", "tau_m", "i"],
                   help="the effort columns to read (default: the file's one group; the forces f1.. when it has "
                        "several, as simulate's output)")
    s.add_argument("--ols", action="store_true", help="ordinary least squares (default: weighted)")
    s.add_argument("--standard", action="store_true",
                   help="physically consistent standard parameters (SDP; needs parakin[identify])")
    s.add_argument("--no-plots", action="store_true", help="skip the figure")
    ex = s.add_argument_group("designing the motion to record (--design, without DATA.csv)")
    ex.add_argument("--design", action="store_true",
                    help="write OUT/exciting_trajectory.csv, an exciting periodic trajectory (IPOPT) for simulate")
    ex.add_argument("--period", type=float, default=10.0, metavar="S", help="its period (default 10 s)")
    ex.add_argument("--harmonics", type=int, default=5, metavar="H", help="Fourier terms per coordinate (default 5)")
    ex.add_argument("--samples", type=int, default=60, metavar="N", help="samples per period optimised (default 60)")
    ex.add_argument("--starts", type=int, default=3, metavar="K", help="random starts (default 3)")
    ex.add_argument("--dt", type=float, default=0.01, metavar="S", help="sampling of the CSV (default 0.01 s)")
    ex.add_argument("--q-dot-max", type=tokens, metavar="V[,V,...]",
                    help="actuator rate limits (lengths in --length-unit per s; revolute actuators' with a unit, "
                         "30deg/s, 0.5rad/s, 5rpm; one or one per actuator; default none: the descriptions hold no "
                         "drive limits, the summary gives the peaks)")
    ex.add_argument("--q-ddot-max", type=tokens, metavar="A[,A,...]",
                    help="actuator acceleration limits (per s^2; revolute: 300deg/s2, 5rad/s2; default none)")




def run(args) -> int:
    """parakin identify: estimate, then write the inertia file, the table, the summary and the figure
    (with --design: the exciting trajectory instead)."""
    mech, length, geo = setup(args)
    if args.design:
        return _design(args, mech, geo, length)
    if args.data is None:
        raise UsageError("give the measured DATA.csv (or --design to design the motion to record)")
    friction = () if args.friction.strip() == "none" else tuple(t.strip() for t in args.friction.split(","))
    kinds = ["P" if lb.actuated_type == "P" else "R" for lb in mech.spec.limbs if lb.actuated]
    try:
        transmission = transmission_file(args.inertia, kinds) if args.inertia is not None else None
        ident = identify(args.data, mech, friction=friction, width=_width(args.width, kinds), transmission=transmission,
                                   torque_constant=args.torque_constant, rotor=args.rotor, weighted=not args.ols,
                                   standard=args.standard, gravity=_gravity(args), geometry=geo,
                                   inertia=args.inertia, cutoff=args.cutoff, length_scale=length.scale, effort=args.effort)
    except MissingDriveError as exc:  # its message names identify()'s keyword: the command names its option
        raise UsageError(f"{exc.what} need {exc.need}: give {_OPTION[exc.keyword]}") from None
    except (IdentificationError, InertiaError, TransmissionError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    for w in ident.warnings:
        print(f"parakin identify: warning: {w}", file=sys.stderr)
    units = ["N" if k == "P" else "N m" for k in kinds]
    out = {"parameters.csv": _table(ident).encode()}
    try:
        out["identified_inertia.toml"] = inertia_file_text(ident, str(args.data)).encode()
        not_written = None
    except IdentificationError as exc:  # the estimates stand; only the file would not load
        not_written = f"identified_inertia.toml not written: {exc}"
    if not args.no_plots:
        out.update(figures(lambda folder: [plots.fit(ident.t, ident.measured, ident.predicted, folder, units,
                                                     mech.spec.title)]))
    est = ident.estimate
    info = {"mechanism": mech.name, "data": str(args.data), "samples": int(len(ident.t)),
            "base_parameters": ident.base.count, "method": "WLS" if est.weighted else "OLS",
            "condition_number": est.condition, "residual_rms": dict(zip([f"f{i + 1}" for i in range(mech.f)],
                                                                        est.rms.tolist())),
            "consistent": ident.consistent, "filter": ident.filter, "warnings": list(ident.warnings),
            "parameters": _parameters(ident)}
    info["inertia_file"] = not_written or "identified_inertia.toml"
    summary = _summary(ident, units) + (f"{not_written}\n" if not_written else "")
    out["summary.txt"] = summary.encode()
    write_results(args.out, out, info, summary)
    return 0


def _width(text: str | None, kinds) -> float:
    """--width in SI: m/s for sliders, an angular rate with its unit for revolute actuators (not given: the
    library's default, in SI for either)."""
    if text is None:
        return DEFAULT_WIDTH
    try:
        if "R" in kinds:
            return angle_value(text, 1, "positive", legacy=True)
        return finite("positive")(text)  # [m/s]
    except (ValueError, argparse.ArgumentTypeError) as exc:
        raise UsageError(f"--width: {exc}") from None


def _design(args, mech, geo, length) -> int:
    """parakin identify --design: the exciting trajectory as a CSV, its condition number in the summary."""
    if args.data is not None:
        raise UsageError("--design makes the motion to record: give no DATA.csv with it")
    if not (args.dt > 0 and args.dt <= args.period):
        raise UsageError(f"--dt must be in (0, --period], got {args.dt!r}")
    gravity = _gravity(args)
    to_si = length.to_si(actuator_units(mech))  # the summary's figures in the run's units
    qd_max = per_actuator_si(mech, args.q_dot_max, "--q-dot-max", 1, length, positive=True)
    qdd_max = per_actuator_si(mech, args.q_ddot_max, "--q-ddot-max", 2, length, positive=True)
    try:
        ex = exciting_trajectory(mech, period=args.period, harmonics=args.harmonics, samples=args.samples,
                                 starts=args.starts, gravity=gravity, geometry=geo, q_dot_max=qd_max,
                                 q_ddot_max=qdd_max)
        csv = ex.csv_text(mech, args.dt)
    except (IdentificationError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    peaks = _actuator_peaks(mech, ex, geo, to_si)
    summary = (f"exciting trajectory: period {ex.period:g} s, {args.harmonics} harmonics, condition number "
               f"{ex.condition:.4g} of the equilibrated regressor (base parameters, friction) over {ex.samples} samples (best random "
               f"start {ex.start_condition:.4g}, {ex.start_condition / ex.condition:.3g} times worse)\n"
               + _limits_text(mech, length, qd_max, qdd_max, peaks))
    info = {"mechanism": mech.name, "design": {"period": ex.period, "harmonics": int(args.harmonics),
                                               "condition_number": ex.condition,
                                               "random_condition_number": ex.start_condition,
                                               "centre": ex.centre.tolist(), "a": ex.a.tolist(), "b": ex.b.tolist(),
                                               "q_dot_max": None if qd_max is None else (qd_max / to_si).tolist(),
                                               "q_ddot_max": None if qdd_max is None else (qdd_max / to_si).tolist(),
                                               "q_dot_peak": peaks[0].tolist(), "q_ddot_peak": peaks[1].tolist()}}
    write_results(args.out, {"exciting_trajectory.csv": csv.encode(), "summary.txt": summary.encode()}, info,
                  summary)
    return 0


def _actuator_peaks(mech, ex, geo, to_si):
    """The largest |q_dot| and |q_ddot| (f,) of the design on ten times its samples, in the run's units."""
    t = np.arange(10 * ex.samples) * (ex.period / (10 * ex.samples))
    m = mech.motion(*ex.sample(t), geometry=geo)
    return np.abs(m.q_a_dot).max(axis=0) / to_si, np.abs(m.q_a_ddot).max(axis=0) / to_si


def _limits_text(mech, length, qd_max, qdd_max, peaks) -> str:
    """The summary's limits: the pose's rate limits are the stated defaults, the actuators' only the given ones."""
    units = actuator_units(mech, length.name)
    per = [("rates", "/s", qd_max, peaks[0], "--q-dot-max"), ("accelerations", "/s^2", qdd_max, peaks[1], "--q-ddot-max")]
    lines = ["limits: the [workspace] box, the joint limits, the pose coordinates' rates and accelerations at the "
             "fastest harmonic's (a quarter of the box's width times 2 pi H / T and its square)"]
    to_si = length.to_si(actuator_units(mech))
    for what, per_s, given, peak, opt in per:
        shown = ", ".join(f"{p:.4g} {u}{per_s}" for p, u in zip(peak, units))
        limit = "none given (" + opt + ")" if given is None else \
            ", ".join(f"{v:.4g} {u}{per_s}" for v, u in zip(given / to_si, units))
        lines.append(f"  actuator {what}: limits {limit}; peaks {shown}")
    return "\n".join(lines) + "\n"


def _gravity(args) -> list[float]:
    if len(args.gravity) != 3:
        raise UsageError(f"--gravity needs 3 values, got {len(args.gravity)}")
    return list(args.gravity)


_OPTION = {"transmission": "--inertia FILE.toml with a [transmission] table (lead, ratio)",
           "torque_constant": "--torque-constant KT"}
"""The option that gives each of identify()'s drive arguments (MissingDriveError.keyword)."""


def _parameters(ident) -> dict:
    """summary.json's parameters: value, standard deviation, unit (and the rates' error, where computed)."""
    est, err = ident.estimate, ident.rate_error
    out = {n: {"value": float(v), "std": float(s), "unit": u}
           for n, v, s, u in zip(ident.names, est.theta, est.std, ident.units)}
    if err is not None:
        for n, e, s in zip(ident.names, err, ident.noise_std):
            out[n].update(rate_error=float(e), noise_std=float(s))
    return out


def _table(ident) -> str:
    rows = ["name,value,std,unit"] + [f'"{n}",{v:.17g},{s:.17g},{u}' for n, v, s, u in
                                      zip(ident.names, ident.estimate.theta + 0.0, ident.estimate.std, ident.units)]
    return "\n".join(rows) + "\n"


def _summary(ident, units) -> str:
    est = ident.estimate
    lines = [f"{ident.base.count} base parameters and {len(ident.names) - ident.base.count} friction/drive terms "
             f"from {len(ident.t)} samples ({'weighted' if est.weighted else 'ordinary'} least squares, "
             f"condition number {est.condition:.3g})"]
    if ident.filter:
        lines.append(f"rates: {ident.filter}")
        lines.append("  standard deviations: the force noise's and the rates' error (the estimates' change with a "
                     "reference differentiation), added in quadrature")
    lines += [f"  residual RMS f{i + 1}: {r:.4g} {u}" for i, (r, u) in enumerate(zip(est.rms, units))]
    width = max(len(n) for n in ident.names)
    lines += [f"  {n:<{width}}  {v:+.6g} +- {s:.2g} {u}"
              for n, v, s, u in zip(ident.names, est.theta, est.std, ident.units)]
    if ident.transmission is not None:
        lines.append("  the rotor inertias J_m are the [transmission] table's rotor_inertia in identified_inertia.toml")
    lines += [f"warning: {w}" for w in ident.warnings]
    return "\n".join(lines) + "\n"
