"""``parakin control``: a computed-torque controller tracking a path in closed-loop simulation:
control.csv, the tracking-error and force figures, summary.txt/json."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from parakin.analysis.default_paths import default_path
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.cli._common import (
    UsageError,
    actuator_units,
    backend_option,
    figures,
    finite,
    folder_option_type,
    length_unit_option,
    max_memory_option,
    mechanism_option,
    param,
    param_option,
    per_actuator,
    quiet_option,
    read_trajectory,
    setup,
    values,
    write_results,
)
from parakin.cli._simulate_dynamics import SPRINT_Z3_TOOL_POINT
from parakin.cli._units import per_actuator_si, tokens
from parakin.control.simulation import simulate
from parakin.dynamics import motor as mt
from parakin.errors import SimulationError
from parakin.plots import control as control_plots

HELP = """\
Simulate a computed-torque controller tracking a path: the plant's equations
of motion in actuator coordinates integrated by RK4 (--integration-rate, the
pose found by forward kinematics warm-started at every stage, so it stays on
the closed chain's constraints), the controller sampled at --control-rate
with zero-order hold:

  force = M^(q) (q_r_ddot + K_d e_dot + K_p e) + h^(q, q_dot),  e = q_r - q

K_p = w^2, K_d = 2 zeta w, w = 2 pi --bandwidth; M^, h^ the model's mass
matrix and bias force, whose inertia is --mismatch times the plant's.  The
forces saturate at --force-limit, and where the motor would need more than
--motor-torque-limit through the transmission (the Sprint Z3's illustrative
ball screw for prs3): the motor torque J_rotor q_ddot / k + k F / eta
(motoring; eta k F generating), the rotor's inertia torque included, is what
is limited, and the force is then what the motor gives at its limit.  The
saturation flag is set exactly where the CSV's motor torque is at the limit.
Measured q and q_dot carry Gaussian noise (--noise-q, --noise-q-dot).  Writes

  - OUT/control.csv: t, reference and actual actuator positions and errors,
    tool-tip reference, actual and error, commanded and applied forces,
    saturation flags (1/0), motor torques (with a transmission)
  - OUT/control_tracking_error.png, OUT/control_forces.png
  - OUT/summary.txt, OUT/summary.json: peak and RMS tracking errors, forces,
    saturations, the run time

Path: --preset sprint-z3 (default for psi, theta, z mechanisms: the paper's
one turn, Eqs. 41-44), the mechanism's default path, or --trajectory FILE.csv
(as for simulate; interpolated linearly between its samples).
"""


def _mismatch(text):
    """``--mismatch 1.1`` (every body) or ``--mismatch 'platform=1.2'`` (one body; repeatable)."""
    if "=" in text:
        name, value = param(text)
        return name.replace("_", " "), value
    return None, finite("positive")(text)


def add_parser(sub):
    c = sub.add_parser("control", help="closed-loop simulation of a computed-torque controller along a path",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    mechanism_option(c)
    src = c.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="the paper's trajectory (default for psi, theta, z)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="the reference from a trajectory file")
    c.add_argument("--duration", type=finite("positive"), metavar="S", help="simulated time (default: the path's)")
    c.add_argument("--bandwidth", type=finite("positive"), default=10.0, metavar="HZ",
                   help="natural frequency of the error dynamics (default 10 Hz)")
    c.add_argument("--damping", type=finite("positive"), default=1.0, metavar="ZETA", help="damping ratio (default 1)")
    c.add_argument("--control-rate", type=finite("positive"), default=1000.0, metavar="HZ",
                   help="controller sampling rate, zero-order hold (default 1000 Hz)")
    c.add_argument("--integration-rate", type=finite("positive"), default=10000.0, metavar="HZ",
                   help="RK4 rate, a multiple of the control rate (default 10000 Hz)")
    c.add_argument("--force-limit", type=values("force-limit"), metavar="F[,F,...]",
                   help="actuator force saturation [N or N m], one or one per actuator")
    c.add_argument("--motor-torque-limit", type=values("motor-torque-limit"), metavar="T[,T,...]",
                   help="motor torque limit [N m], the rotor's inertia torque included (saturates the force "
                        "through the transmission)")
    c.add_argument("--mismatch", type=_mismatch, action="append", default=[], metavar="S|BODY=S",
                   help="the controller's model inertia: S times the plant's, for every body or one "
                        "body (repeatable; body names as in 'parakin info', spaces as _)")
    c.add_argument("--noise-q", type=tokens, default=["0"], metavar="SIGMA",
                   help="standard deviation of the measured q (--length-unit; revolute actuators with a unit, "
                        "0.01deg or 2e-4rad), one or one per actuator (default 0)")
    c.add_argument("--noise-q-dot", type=tokens, default=["0"], metavar="SIGMA",
                   help="standard deviation of the measured q_dot (per s; revolute: deg/s, rad/s; default 0)")
    c.add_argument("--seed", type=int, default=0, help="of the noise (default 0)")
    c.add_argument("--out", type=folder_option_type, default=Path("results_control"), metavar="DIR",
                   help="output folder (default: results_control)")
    length_unit_option(c)
    param_option(c)
    backend_option(c, "evaluators of plant and model (the simulation loop runs in C on c)")
    c.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    quiet_option(c)
    max_memory_option(c)


def _reference(mech, args, length, geo):
    """(reference, duration [s], where it comes from)."""
    if args.trajectory is not None:
        traj = read_trajectory(mech, args.trajectory, length)
        return traj, float(traj.t[-1] - traj.t[0]), f"{args.trajectory} ({len(traj.t)} samples)"
    if tuple(mech.coordinates) == ("psi", "theta", "z"):
        return SPRINT_Z3_MOTION, SPRINT_Z3_MOTION.t3, "preset sprint-z3 (Eqs. 41-44)"
    path = default_path(mech.key) if args.preset is None else None
    if path is None:
        raise UsageError(f"{mech.name} has no built-in path for --preset sprint-z3: give a --trajectory FILE.csv")
    return path, path.duration, f"default path: {path.title}"


def _limits(mech, args, q_scale):
    """(force limits (f,) or None, transmissions or None, the motor limit for simulate or None)."""
    force = per_actuator(mech, args.force_limit, "--force-limit", positive=True) if args.force_limit else None
    trans = None
    if mech.key == "prs3":
        trans = (mt.SPRINT_Z3_TRANSMISSION,) * mech.f
    if args.motor_torque_limit is not None:
        if trans is None:
            raise UsageError(f"--motor-torque-limit needs a transmission, which {mech.name} has no preset of: give "
                             "--force-limit instead")
        tau = per_actuator(mech, args.motor_torque_limit, "--motor-torque-limit", positive=True)
        return force, trans, (trans, np.asarray(tau, dtype=float))
    return force, trans, None


def run(args) -> int:
    """parakin control."""
    mech, length, geo = setup(args)
    if not mech.body_names:
        raise UsageError(f"{mech.name} declares no bodies ([platform] and [[limbs.bodies]] in its description): "
                         "a simulation of its motion needs their inertia")
    q_units = actuator_units(mech)
    q_scale = length.to_si(q_units)
    reference, duration, source = _reference(mech, args, length, geo)
    duration = args.duration if args.duration is not None else duration
    force_limit, trans, motor_limit = _limits(mech, args, q_scale)
    mismatch = _mismatch_of(mech, args.mismatch)
    tool = np.array(SPRINT_Z3_TOOL_POINT) if mech.key == "prs3" else np.zeros(3)
    noise = (per_actuator_si(mech, args.noise_q, "--noise-q", 0, length),
             per_actuator_si(mech, args.noise_q_dot, "--noise-q-dot", 1, length))
    cpu, wall = time.process_time(), time.perf_counter()
    try:
        sim = simulate(mech, reference, duration, bandwidth=args.bandwidth, damping=args.damping,
                       control_rate=args.control_rate, integration_rate=args.integration_rate, mismatch=mismatch,
                       force_limit=force_limit, motor_limit=motor_limit, noise=noise,
                       seed=args.seed, tool_point=tool, geometry=geo, backend=args.backend,
                       show_progress=False if args.quiet else None)
    except (SimulationError, ValueError) as exc:
        borrowed = args.trajectory is None and source.startswith("preset") and mech.key != "prs3"
        raise UsageError(str(exc) + (f"; the preset is the Sprint Z3's motion (z = 0.645 m), not made for {mech.name}: "
                                     "give --trajectory FILE.csv" if borrowed else "")) from None
    times = {"cpu_s": time.process_time() - cpu, "wall_s": time.perf_counter() - wall}
    torque = None if trans is None else mt.motor_load(sim.force, sim.q_dot, sim.q_ddot, trans).torque
    info, summary = _summary(mech, sim, args, source, length, q_units, (force_limit, motor_limit), times)
    files = {"control.csv": _csv(mech, sim, length, q_units, torque), "summary.txt": summary.encode()}
    if not args.no_plots:
        title = f"{mech.spec.title}: computed torque, {args.bandwidth:g} Hz"
        files.update(figures(lambda folder: [
            control_plots.tracking_error(sim, folder, title, length.k, length.name, tuple(q_units)),
            control_plots.forces(sim, folder, title, force_limit)]))
    write_results(args.out, files, info, summary)
    return 0


def _mismatch_of(mech, items):
    if not items:
        return None
    if len(items) == 1 and items[0][0] is None:
        return items[0][1]
    if any(name is None for name, _ in items):
        raise UsageError("--mismatch: give one factor for every body, or BODY=S entries, not both")
    out = {}
    for name, value in items:
        if name not in mech.body_names:
            raise UsageError(f"--mismatch: unknown body {name!r}; the bodies are {', '.join(mech.body_names)}")
        out[name] = value
    return out


def _csv(mech, sim, length, q_units, torque) -> bytes:
    k = np.array([length.k if u == "m" else 1.0 for u in q_units])
    lu = length.name
    f = mech.f
    cols = [("t [s]", sim.t[:, None])]
    for label, arr in (("q_ref", sim.q_ref), ("q", sim.q), ("e_q", sim.q_ref - sim.q)):
        cols += [(f"{label}{j + 1} [{lu if q_units[j] == 'm' else 'rad'}]", (arr[:, j] * k[j])[:, None]) for j in range(f)]
    for label, arr in (("tool_ref", sim.tool_ref), ("tool", sim.tool), ("e_tool", sim.tool - sim.tool_ref)):
        cols += [(f"{label}_{a} [{lu}]", arr[:, i:i + 1] * length.k) for i, a in enumerate("xyz")]
    for label, arr in (("command", sim.command), ("force", sim.force), ("saturated", sim.saturated.astype(float))):
        cols += [(f"{label}{j + 1}" + ("" if label == "saturated" else " [N]" if q_units[j] == "m" else " [N m]"),
                  arr[:, j:j + 1]) for j in range(f)]
    if torque is not None:
        cols += [(f"motor_torque{j + 1} [N m]", torque[:, j:j + 1]) for j in range(f)]
    data = np.hstack([a for _, a in cols]) + 0.0
    row = ",".join(["%.17g"] * data.shape[1])
    return (",".join(n for n, _ in cols) + "\n" + "".join(row % tuple(r) + "\n" for r in data.tolist())).encode()


def _summary(mech, sim, args, source, length, q_units, limits, times):
    force_limit, motor_limit = limits
    e = sim.q_ref - sim.q
    tip = np.linalg.norm(sim.tool - sim.tool_ref, axis=1)
    k = np.array([length.k if u == "m" else 1.0 for u in q_units])
    units = [length.name if u == "m" else "rad" for u in q_units]
    peak, rms = np.abs(e).max(axis=0) * k, np.sqrt((e ** 2).mean(axis=0)) * k
    sat = sim.saturated.mean(axis=0)
    lines = [f"parakin control: {mech.spec.title}", f"reference: {source}",
             f"controller: computed torque, bandwidth {args.bandwidth:g} Hz, damping {args.damping:g}, "
             f"{args.control_rate:g} Hz (zero-order hold); RK4 at {args.integration_rate:g} Hz; "
             f"{sim.t[-1]:g} s simulated in {times['cpu_s']:.3g} CPU s",
             "tracking error (q_ref - q):"]
    lines += [f"  actuator {j + 1}: peak {peak[j]:.4g} {units[j]}, RMS {rms[j]:.4g} {units[j]}" for j in range(mech.f)]
    lines += [f"  tool tip: peak {tip.max() * length.k:.4g} {length.name}, RMS "
              f"{math.sqrt((tip ** 2).mean()) * length.k:.4g} {length.name}",
              "forces: peak " + ", ".join(f"{x:.4g}" for x in np.abs(sim.force).max(axis=0)) + " [N or N m]"
              + ("" if force_limit is None and motor_limit is None else "; saturated " + ", ".join(f"{100 * s:.3g}%" for s in sat)
                 + " of the ticks")]
    info = {"mechanism": mech.name, "reference": source, "duration_s": float(sim.t[-1]),
            "bandwidth_hz": args.bandwidth, "damping": args.damping, "control_rate_hz": args.control_rate,
            "integration_rate_hz": args.integration_rate, "length_unit": length.name,
            "peak_error": peak.tolist(), "rms_error": rms.tolist(), "tool_peak_error": float(tip.max() * length.k),
            "tool_rms_error": float(math.sqrt((tip ** 2).mean()) * length.k),
            "peak_force": np.abs(sim.force).max(axis=0).tolist(), "saturated_fraction": sat.tolist(),
            "force_limit": None if force_limit is None else [float(x) for x in force_limit],
            "motor_torque_limit": None if motor_limit is None else [float(x) for x in motor_limit[1]],
            "timings_s": times}
    return info, "\n".join(lines) + "\n"
