"""Command line: ``parakin simulate`` (the paper's Sprint Z3 example and user paths),
``parakin forward`` (forward position kinematics), ``parakin retime`` (time-optimal
retiming under actuator limits), ``parakin info``, ``parakin compile``.

Exit status: 0 success; 2 bad options or input (one-line message, nothing
written); 130 / 143 interrupted by SIGINT (Ctrl-C) / SIGTERM (one line;
nothing written, the cache left consistent); 1 an unexpected internal error.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import errno
import hashlib
import io
import json
import math
import os
import re
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from parakin import progress
from parakin._version import __version__
from parakin.analysis import retime as rt
from parakin.analysis import workspace as wsm
from parakin.analysis.default_paths import default_path
from parakin.analysis.trajectory import (
    SPRINT_Z3_MOTION,
    MotionLaw,
    Trajectory,
    TrajectoryFileError,
    read_trajectory_csv,
    with_unit,
)
from parakin.analysis.verification import RTOL as VERIFY_RTOL
from parakin.analysis.verification import ad_reference, compare, exceeded
from parakin.analysis.workspace import QUANTITIES
from parakin.core.declared_workspace import workspace_warnings
from parakin.core.joint_limits import limit_names
from parakin.dynamics import motor as mt
from parakin.dynamics.inertia import InertiaError
from parakin.errors import CompilerUnavailableError, GeneratedArtifactError
from parakin.export.c_library import export_c
from parakin.mechanism import get
from parakin.mechanisms import BUILTIN, DescriptionError
from parakin.plots import dynamics as dynamics_plots
from parakin.plots import fig4 as plots
from parakin.plots import retime as retime_plots
from parakin.plots import workspace as workspace_plots
from parakin.progress import Stages
from parakin.runtime import c_build
from parakin.runtime import evaluators as ev

PRINTED_TIMES = {"T": 0.3852, "t1": 0.1926, "t2": 4.2857, "t3": 4.4783}  # Eq. 44 as printed


def csv_columns(coordinates=("psi", "theta", "z"), f=3) -> list[str]:
    """Header of trajectory.csv: t, g, q, q_dot, q_ddot, v, w, v_dot, w_dot."""
    q = [f"q{i + 1}" for i in range(f)]
    return (["t", *coordinates] + q + [f"{x}_dot" for x in q] + [f"{x}_ddot" for x in q]
            + ["vx", "vy", "vz", "wx", "wy", "wz", "vx_dot", "vy_dot", "vz_dot", "wx_dot", "wy_dot", "wz_dot"])


CSV_COLUMNS = csv_columns()  # the Sprint Z3's


def csv_units(coordinate_units=("rad", "rad", "m"), actuator_units=("m", "m", "m"), length_unit="m") -> list[str]:
    """Units of the columns of :func:`csv_columns`, in its order ('m' coordinates in ``length_unit``)."""
    q = list(actuator_units)
    g = [length_unit if u == "m" else u for u in coordinate_units]
    lu = length_unit
    return (["s", *g] + q + [f"{u}/s" for u in q] + [f"{u}/s^2" for u in q]
            + [f"{lu}/s"] * 3 + ["rad/s"] * 3 + [f"{lu}/s^2"] * 3 + ["rad/s^2"] * 3)

SIMULATE_HELP = """\
Evaluate a parallel manipulator (by default the Sprint Z3 3-PRS of the paper)
along a trajectory with the screw-theory method (Eqs. 6, 18, 36-40) and write:

  - OUT/trajectory.csv: t, g, q, q_dot, q_ddot, v, w, v_dot, w_dot per sample
  - OUT/fig4a_actuated_joints.png, fig4b_reference_point_linear.png,
    fig4c_platform_angular.png: the paper's Fig. 4
  - OUT/summary.txt, OUT/summary.json: peaks with their times, verification

Units: time s, angles rad (rates rad/s, rad/s^2), lengths in --length-unit;
the CSV header names each column's unit (t[s],psi[rad],theta[rad],z[m],...).
v, w are the velocity of O' and the platform's angular velocity on base axes;
v_dot, w_dot their ordinary time derivatives.  The verification compares with
automatic differentiation of the closed-form inverse kinematics and pose
(independent of the Jacobian and Hessian: the paper's "CAD check").

Trajectory: --preset sprint-z3 (the default for mechanisms with coordinates
psi, theta, z, like the 3-PRS and 3-RPS) is the accelerate-cruise-decelerate
law of Eqs. 41-44 (with the paper's errata: see "Conventions and errata" in
the documentation), adjustable with the motion options; the Delta, the
Exechon-type head and the Tricept have a default path of their own (a pick
and place, two sweeps; --dt sets its sampling); or --trajectory FILE.csv with columns t
and the mechanism's coordinates (3-PRS: psi, theta, z; angles in rad, lengths
in --length-unit), optionally <name>_dot and <name>_ddot; missing derivatives
are computed with 5-point finite-difference weights on the file's time grid
(error O(h^4) for rates, O(h^3) for accelerations for smooth data; a
conservative error estimate is printed).

Mechanism: --mechanism prs3 (default), rps3, tricept, delta, exechon, or a
description file (.toml, see "Description format" in the documentation);
geometry with --param NAME=VALUE (or --a/--b/--l3), lengths in --length-unit.

DYNAMICS (mechanisms whose description declares bodies, like the 3 built-ins;
skipped with --no-dynamics): the CSV adds the actuator forces f1..fn [N, or
N m for revolute actuators; the force the actuator exerts on its moving
link, positive along q] and powers p1..pn = f q_dot [W]; with a transmission
(the Sprint Z3's illustrative ball screw for prs3: lead 20 mm, ratio 1,
efficiency 0.9, rotor 1.2e-3 kg m^2; or the --inertia file's [transmission])
also the motor torques tau_m1.. [N m] and speeds n_m1.. [rpm] (model in
parakin.dynamics.motor: rotor inertia torque + k f / eta when motoring, eta k f when
generating).  The summary gives per actuator peak absolute force, RMS force over the
cycle, peak absolute power, peak and RMS motor torque, peak speed; two more figures
(dynamics_forces_powers.png, motor_torque_speed.png).  The inertial values
of the built-in descriptions are ILLUSTRATIVE (no published values exist).
"""


class UsageError(Exception):
    """Bad options or input: exit status 2 with a one-line message."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM: exit status 128 + signal number, one line.

    A BaseException like KeyboardInterrupt, so that no ``except Exception``
    on the way swallows it.  ``written`` is the output folder when the signal
    arrived while the results were being renamed into place (deferred until
    they all were)."""

    def __init__(self, signum: int, written: Path | None = None):
        super().__init__(signum)
        self.signum = signum
        self.written = written


class _ArgumentError(Exception):
    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser
        self.message = message


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors through :func:`main` (one line, a close
    match for a misspelled option or command) instead of printing usage."""

    def error(self, message):
        raise _ArgumentError(self, message)


def _finite(kind):
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{text!r} is not finite")
        if kind == "positive" and v <= 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be positive")
        return v

    return conv


def _param(text):
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE")
    return name.strip(), _finite("positive")(value)


def _values(kind):
    def conv(text):
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers") from None
        if not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"{text!r} has non-finite values")
        return vals

    return conv


def _quiet_option(p):
    p.add_argument("--quiet", action="store_true",
                   help="nothing on stderr but errors: no progress bar (shown on a terminal for runs over about "
                        "a second; PARAKIN_PROGRESS=1 shows it always, 0 never) and no compilation notes")


def _mechanism_option(p):
    p.add_argument("--mechanism", default="prs3", metavar="NAME|FILE",
                   help=f"built-in ({', '.join(BUILTIN)}; default prs3, the Sprint Z3) or a description .toml")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="parakin",
        description="Velocity and acceleration analysis of lower-mobility parallel manipulators "
                    "(screw theory, generalized Jacobian).")
    parser.add_argument("--version", action="version", version=f"parakin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    s = sub.add_parser("simulate", help="evaluate a mechanism along a trajectory; CSV, plots, summary",
                       description=SIMULATE_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    _mechanism_option(s)
    src = s.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="the paper's motion law (default for psi, theta, z mechanisms)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="your own trajectory (see above)")
    s.add_argument("--out", type=Path, default=Path("results"), metavar="DIR",
                   help="output folder (default: results)")
    s.add_argument("--length-unit", choices=["m", "mm"], default="m",
                   help="unit of lengths in options, input CSV and output (default: m)")
    pos = _finite("positive")
    geo = s.add_argument_group("geometry (default: the description's, Sprint Z3: a = 250, b = 312.5, l3 = 540 mm)")
    geo.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                     help="a geometry parameter of the mechanism (repeatable)")
    geo.add_argument("--a", type=pos, help="platform radius O'A_i (m) (= --param a=...)")
    geo.add_argument("--b", type=pos, help="base radius OB_i (m) (= --param b=...)")
    geo.add_argument("--l3", type=pos, help="rod length P_iA_i (m) (= --param l3=...)")
    mot = s.add_argument_group("motion law (--preset only; default: the paper's values)")
    mot.add_argument("--psi-dot-max", type=pos, metavar="RAD/S",
                     help="cruise precession rate (default 7 pi/15 = 1.466 rad/s, 14 rpm; printed 1.47)")
    mot.add_argument("--psi-ddot-max", type=pos, metavar="RAD/S2", help="peak acceleration (default 11.96)")
    mot.add_argument("--psi-total", type=pos, metavar="DEG", help="total precession (default 360 deg)")
    mot.add_argument("--theta", type=_finite("any"), metavar="DEG", help="constant nutation (default 40 deg)")
    mot.add_argument("--z", type=_finite("any"), help="constant height of O' (default 645 mm)")
    mot.add_argument("--dt", type=pos, metavar="S", help="sampling period (default 0.001 s)")
    s.add_argument("--backend", choices=list(ev.BACKENDS), default="numpy",
                   help="evaluator backend: generated NumPy (default), CasADi VM, compiled C")
    dyn = s.add_argument_group("dynamics and motor sizing (mechanisms that declare bodies; see DYNAMICS above)")
    dyn.add_argument("--inertia", type=Path, metavar="FILE.toml",
                     help="inertial parameters overriding the description's ([bodies.<name>] tables) and an "
                          "optional [transmission] table (lead [m/rev], ratio, efficiency, rotor_inertia [kg m^2])")
    dyn.add_argument("--tool-force", type=_values("tool-force"), metavar="FX,FY,FZ",
                     help="force [N, base axes] the workpiece exerts on the tool, at --tool-point "
                          "(default: none)")
    dyn.add_argument("--tool-point", type=_values("tool-point"), metavar="X,Y,Z",
                     help="where the tool force acts, platform axes from O', in --length-unit (default: the "
                          "Sprint Z3's tool tip on the spindle axis 200 mm from O', away from the base; O' "
                          "for other mechanisms)")
    dyn.add_argument("--gravity", type=_values("gravity"), metavar="GX,GY,GZ",
                     help="gravity [m/s^2, base axes] (default: the description's, Sprint Z3 (0, 0, -9.81): "
                          "base below the platform)")
    dyn.add_argument("--no-dynamics", action="store_true", help="skip the actuator forces and motor sizing")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    _quiet_option(s)
    s.add_argument("--allow-invalid", action="store_true",
                   help="write results even if some samples are unreachable or singular (NaN there), or if the "
                        "verification against automatic differentiation fails (otherwise exit status 1)")
    fw = sub.add_parser("forward", help="forward kinematics: the pose (and motion) from the actuators alone")
    _mechanism_option(fw)
    fw.add_argument("--q", type=_values("q"), required=True, metavar="Q1,Q2,...",
                    help="actuator displacements (lengths in --length-unit, angles in rad)")
    fw.add_argument("--q-dot", type=_values("q-dot"), metavar="QD1,QD2,...",
                    help="actuator rates (per s): also print the platform's twist (Eq. 7)")
    fw.add_argument("--q-ddot", type=_values("q-ddot"), metavar="QDD1,QDD2,...",
                    help="actuator accelerations (per s^2; needs --q-dot): also print its ordinary acceleration "
                         "(v_dot; w_dot), from the accelerator of Eq. 19")
    fw.add_argument("--g0", type=_values("g0"), metavar="G1,G2,...", help="initial guess (default: home pose)")
    fw.add_argument("--length-unit", choices=["m", "mm"], default="m")
    fw.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE")
    info_p = sub.add_parser("info", help="list a mechanism's evaluators, their op counts and backends")
    _mechanism_option(info_p)
    _workspace_parser(sub)
    comp = sub.add_parser("compile", help="build the C kernels of backend 'c' into the cache now (else: at first use)")
    comp.add_argument("--mechanism", metavar="NAME|FILE",
                      help=f"built-in ({', '.join(BUILTIN)}) or a description .toml (default: every built-in)")
    _retime_parser(sub)
    exp = sub.add_parser("export-c", help="write a standalone C99 library of a mechanism (header, sources, "
                                          "example, Makefile) for controllers")
    _mechanism_option(exp)
    exp.add_argument("dir", type=Path, metavar="DIR", help="output folder (created if missing)")
    return parser


def export_c_command(args) -> int:
    """parakin export-c: the standalone C library of one mechanism."""
    mech = _mechanism(args)
    files = export_c(mech, args.dir)
    print(f"wrote {len(files)} files to {args.dir}/ ({', '.join(p.name for p in files)}); "
          f"build with: make -C {args.dir}")
    return 0


WORKSPACE_HELP = """\
Map a mechanism over its description's [workspace] box (by default; the
Sprint Z3: psi -180..180 deg, theta 0..45 deg, z 500..750 mm) on a grid of
cell centres and write:

  - OUT/workspace.npz: per pose, status code, deciding limb, the quantities
    (SI units; parakin.analysis.workspace.load reads it)
  - OUT/slices_<quantity>.png: the quantity over the first two coordinates at
    slices of the third, invalid poses coloured by reason
  - OUT/summary.txt, OUT/summary.json: fractions of the box by status and by
    condition number (< 10, < 100), worst-case capability

Status: 0 reachable, 1 unreachable (a limb cannot reach), 2 actuation
singularity (a limb's transmission <= 1e-4), 3 constraint singularity (J
rank-deficient, every limb transmitting), 4 overflow, 5 joint at limit
(every limb reaches, a joint is beyond the description's joint limits;
--no-joint-limits maps the geometry alone).  Capability: the
largest platform speed (and acceleration from rest) in every direction that
the actuator limits allow, for translation at zero rotation and for rotation
(see parakin.analysis.workspace); with --force-limit also the accelerations the
actuator forces allow while they hold the platform's weight (force_hold: the
largest holding force).
"""
WORKSPACE_OUTPUTS = ("workspace.npz", "slices_condition.png", "slices_transmission.png", "slices_pivot_ratio.png",
                     "slices_speed_translation.png", "slices_speed_rotation.png",
                     "slices_acceleration_translation.png", "slices_acceleration_rotation.png",
                     "slices_force_hold.png", "slices_force_acceleration_translation.png",
                     "slices_force_acceleration_rotation.png", "slices_stroke_margin.png",
                     "slices_joint_margin.png")
COND_WARN = 100.0  # simulate warns when the path's condition number exceeds this
MARGIN_WARN = 0.05  # ... and when a joint comes within this fraction of its range of a limit


def _counts(text):
    try:
        vals = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of integers") from None
    if not all(v >= 1 for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r}: every count must be at least 1")
    return vals


def _coordinate_range(text):
    name, sep, value = text.partition("=")
    vals = _values("range")(value) if sep else []
    if not name.strip() or len(vals) != 2 or vals[0] > vals[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=LO,HI with LO <= HI")
    return name.strip(), vals


def _workspace_parser(sub):
    w = sub.add_parser("workspace", help="workspace and capability map: NPZ, heat maps, summary",
                       description=WORKSPACE_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    _mechanism_option(w)
    w.add_argument("--out", type=Path, default=Path("workspace"), metavar="DIR",
                   help="output folder (default: workspace)")
    w.add_argument("--resolution", type=_counts, default=[24], metavar="N|N1,N2,...",
                   help="grid cells per coordinate, one for all or one each (default 24)")
    w.add_argument("--quantity", action="append", choices=list(QUANTITIES), metavar="NAME",
                   help=f"a quantity to map (repeatable; default all: {', '.join(QUANTITIES)})")
    w.add_argument("--range", type=_coordinate_range, action="append", default=[], metavar="NAME=LO,HI",
                   help="replace the box's range of a coordinate (in --length-unit, or deg for angles; repeatable)")
    w.add_argument("--slice", type=_values("slice"), metavar="V1,V2,...",
                   help="values of the third coordinate for the heat maps (in --length-unit, or deg for "
                        "angles; default: 3 in the box)")
    w.add_argument("--length-unit", choices=["m", "mm"], default="m",
                   help="unit of lengths in options and the summary (default: m; the NPZ is SI)")
    w.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="a geometry parameter of the mechanism (repeatable)")
    w.add_argument("--rate-limit", type=_values("rate-limit"), metavar="C|C1,C2,...",
                   help="actuator rate limits, one for all or one each (per s; default 1)")
    w.add_argument("--acceleration-limit", type=_values("acceleration-limit"), metavar="C|C1,C2,...",
                   help="actuator acceleration limits (per s^2; default 1)")
    w.add_argument("--force-limit", type=_values("force-limit"), metavar="F|F1,F2,...",
                   help="actuator force limits [N] (one for all or one each): adds the force-limited "
                        "accelerations with the platform's weight held")
    w.add_argument("--backend", choices=list(ev.BACKENDS), default="c", help="evaluator backend (default c)")
    w.add_argument("--no-joint-limits", action="store_true",
                   help="do not check the description's joint limits (no status 5, no margins)")
    w.add_argument("--no-plots", action="store_true", help="skip the PNG heat maps")
    _quiet_option(w)


def _mechanism(args):
    try:
        return get(args.mechanism)
    except DescriptionError as exc:
        raise UsageError(str(exc)) from None


def _geometry(mech, args, scale):
    values = dict(getattr(args, "param", []) or [])
    for legacy in ("a", "b", "l3"):
        v = getattr(args, legacy, None)
        if v is not None:
            values[legacy] = v
    units = {p.name: p.unit for p in mech.spec.parameters}
    for name in values:
        if name not in units:
            raise UsageError(f"{mech.name} has no parameter {name!r} (parameters: {', '.join(mech.parameters)})")
    values = {k: v * scale if units[k] == "m" else v for k, v in values.items()}
    try:
        return mech.geometry(**values)  # positive, and the description's [[conditions]] (3-PRS: |b - a| < l3)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _trajectory(mech, args, scale):
    motion_opts = ("psi_dot_max", "psi_ddot_max", "psi_total", "theta", "z", "dt")
    given = [f"--{o.replace('_', '-')}" for o in motion_opts if getattr(args, o) is not None]
    if args.trajectory is not None:
        if given:
            raise UsageError(f"{', '.join(given)} apply to --preset only, not to --trajectory")
        units = [c.unit for c in mech.spec.pose.coordinates]
        try:
            return read_trajectory_csv(args.trajectory, length_scale=scale, coordinates=mech.coordinates,
                                       units=units), None
        except TrajectoryFileError as exc:
            raise UsageError(str(exc)) from None
    if tuple(mech.coordinates) != ("psi", "theta", "z"):
        path = None if args.preset is not None else default_path(mech.key)
        if path is None:
            raise UsageError(f"the motion law of --preset sprint-z3 moves (psi, theta, z); give {mech.name} a "
                             f"--trajectory FILE.csv with columns t,{','.join(mech.coordinates)}")
        if [o for o in given if o != "--dt"]:
            raise UsageError(f"{', '.join(o for o in given if o != '--dt')} apply to --preset sprint-z3 only, not to "
                             f"{mech.name}'s default path")
        try:
            return path.sample(dt=args.dt or 1e-3), None
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    law = SPRINT_Z3_MOTION
    kw = {
        "psi_dot_max": args.psi_dot_max or law.psi_dot_max,
        "psi_ddot_max": args.psi_ddot_max or law.psi_ddot_max,
        "psi_total": math.radians(args.psi_total) if args.psi_total else law.psi_total,
        "theta": math.radians(args.theta) if args.theta is not None else law.theta,
        "z": args.z * scale if args.z is not None else law.z,
    }
    try:
        law = MotionLaw(**kw)
        return law.sample(dt=args.dt or 1e-3), law
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _actuator_units(mech, lu):
    return [lu if lb.actuated_type == "P" else "rad" for lb in mech.spec.limbs if lb.actuated]


def _peaks(t, m, k, lu, actuator_units=None):
    actuator_units = actuator_units or [lu] * m.q_a_dot.shape[1]
    rows = []
    for i, u in enumerate(actuator_units):
        rows.append((f"|q{i + 1}_dot|", f"{u}/s", m.q_a_dot[:, i] * (k if u == lu else 1)))
    for i, u in enumerate(actuator_units):
        rows.append((f"|q{i + 1}_ddot|", f"{u}/s^2", m.q_a_ddot[:, i] * (k if u == lu else 1)))
    rows += [
        ("|v|", f"{lu}/s", np.linalg.norm(m.twist[:, :3], axis=1) * k),
        ("|w|", "rad/s", np.linalg.norm(m.twist[:, 3:], axis=1)),
        ("|v_dot|", f"{lu}/s^2", np.linalg.norm(m.acceleration[:, :3], axis=1) * k),
        ("|w_dot|", "rad/s^2", np.linalg.norm(m.acceleration[:, 3:], axis=1)),
    ]
    out = []
    for name, unit, x in rows:
        ax = np.abs(x)
        j = int(np.nanargmax(ax))
        out.append({"quantity": name, "peak": float(ax[j]), "unit": unit, "t": float(t[j])})
    return out


OUTPUTS = ("trajectory.csv", "summary.txt", "summary.json", "fig4a_actuated_joints.png",
           "fig4b_reference_point_linear.png", "fig4c_platform_angular.png",
           "dynamics_forces_powers.png", "motor_torque_speed.png")  # every file simulate writes


def _write_bytes(fh, data: bytes) -> None:
    """The one place result bytes are written (tests make it fail: disk full)."""
    fh.write(data)


@contextlib.contextmanager
def _signals_deferred(out: Path):
    """SIGINT/SIGTERM wait until the block is done, then raise :class:`Interrupted`.

    Python runs signal handlers in the main thread between bytecodes, so a
    handler that only records the signal defers it reliably."""
    pending: list[int] = []
    try:
        old = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: signals are not ours to handle
        yield
        return
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if pending:
        raise Interrupted(pending[0], written=out)


def _earlier_outputs(out: Path) -> dict[str, str]:
    """Files an earlier run wrote into ``out``, name -> sha256, from its summary.json.

    Only names parakin writes count, and only files still holding what that
    run wrote: a user's own or edited file is never treated as stale."""
    try:
        recorded = json.loads((out / "summary.json").read_text(encoding="utf-8")).get("files", {})
    except (OSError, ValueError, AttributeError):
        return {}
    if not isinstance(recorded, dict):
        return {}
    stale = {}
    for name, digest in recorded.items():
        if name in OUTPUTS + WORKSPACE_OUTPUTS and name != "summary.json" and isinstance(digest, str):
            try:
                if hashlib.sha256((out / name).read_bytes()).hexdigest() == digest:
                    stale[name] = digest
            except OSError:
                pass
    return stale


def _write_atomically(out: Path, files: dict[str, bytes]) -> None:
    """Write the result set: every file to a temporary ``.part`` name first,
    then rename them all and remove the files of an earlier run that this
    run does not write (its figures after ``--no-plots``, say).

    The renames run with SIGINT/SIGTERM deferred, so an interrupted run
    leaves either the earlier result set or the whole new one; a failed
    write (disk full) leaves the earlier one and no ``.part`` file."""
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create the output folder {out}: {exc.strerror or exc}; nothing written") from None
    umask = os.umask(0)
    os.umask(umask)
    stale = {n: d for n, d in _earlier_outputs(out).items() if n not in files}
    staged = []
    try:
        try:
            for name, data in files.items():
                fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".part")
                staged.append((tmp, out / name))  # before writing: removed below whatever happens
                with os.fdopen(fd, "wb") as fh:
                    _write_bytes(fh, data)
                os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        except OSError as exc:
            hint = "; free disk space or choose another --out" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
            raise UsageError(f"cannot write the results to {out}/: {exc.strerror or exc}{hint}; "
                             "nothing written") from None
        with _signals_deferred(out):
            for tmp, final in staged:
                os.replace(tmp, final)
            for name in stale:
                with contextlib.suppress(OSError):
                    (out / name).unlink()
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.remove(tmp)
        with contextlib.suppress(OSError):
            if created and not any(out.iterdir()):
                out.rmdir()  # a folder this run created for nothing


def dynamics_columns(f=3, motor=False) -> list[str]:
    """CSV columns the dynamics adds: forces f1.. [N or N m], powers p1.. [W], and with a
    transmission motor torques tau_m1.. [N m] and speeds n_m1.. [rpm]."""
    names = ["f", "p"] + (["tau_m", "n_m"] if motor else [])
    return [f"{x}{i + 1}" for x in names for i in range(f)]


def _csv_bytes(mech, traj, m, k, lu, extra=(), advance=None) -> bytes:
    """trajectory.csv: the kinematic columns, then ``extra`` (header cells with their units,
    (n, c) array) in SI units; every header cell is ``name[unit]``.  ``advance(fraction)``
    is told the progress (formatting 1e6 values takes about half a second)."""
    g_scale = np.array([k if c.unit == "m" else 1.0 for c in mech.spec.pose.coordinates])
    q_units = _actuator_units(mech, lu)
    q_scale = np.array([k if u == lu else 1.0 for u in q_units])
    cols = [traj.t[:, None], traj.g * g_scale, m.q * q_scale, m.q_a_dot * q_scale, m.q_a_ddot * q_scale,
            m.twist[:, :3] * k, m.twist[:, 3:], m.acceleration[:, :3] * k, m.acceleration[:, 3:]]
    cols += [arr for _, arr in extra]
    data = np.hstack(cols) + 0.0  # + 0.0 turns -0.0 into 0.0
    units = csv_units([c.unit for c in mech.spec.pose.coordinates], q_units, lu)
    header = [with_unit(n, u) for n, u in zip(csv_columns(mech.coordinates, mech.f), units, strict=True)]
    parts = [",".join(header + [n for names, _ in extra for n in names]) + "\n"]
    row = ",".join(["%.17g"] * data.shape[1])  # round-trips every float64 exactly
    step = 20000
    for s in range(0, len(data), step):
        parts.append("".join(row % tuple(r) + "\n" for r in data[s:s + step].tolist()))
        if advance is not None:
            advance(min(s + step, len(data)) / len(data))
    return "".join(parts).encode()


def _describe_invalid(mech, traj, valid, geometry, backend) -> str:
    bad = np.flatnonzero(~valid)
    first = int(bad[0])
    try:
        mech.motion(traj.g[first], traj.g_dot[first], traj.g_ddot[first], geometry=geometry, backend=backend)
        reason = "non-finite result"
    except ValueError as exc:
        reason = str(exc).split(": ", 1)[-1]
    times = ", ".join(f"{traj.t[j]:.6g}" for j in bad[:5]) + (", ..." if len(bad) > 5 else "")
    return (f"{len(bad)} of {len(valid)} samples are invalid (t = {times} s); first at t = "
            f"{traj.t[first]:.6g} s: {reason}")


SPRINT_Z3_TOOL_POINT = (0.0, 0.0, 0.200)  # m, platform axes: on the spindle axis, 200 mm from O' away from the base


def _vector3(vals, opt):
    if vals is not None and len(vals) != 3:
        raise UsageError(f"{opt} needs 3 comma-separated values, got {len(vals)}")
    return None if vals is None else np.array(vals, dtype=float)


def _simulate_dynamics(mech, traj, m, geometry, args, scale):
    """Actuator forces, powers and motor operating points along the trajectory for simulate.

    Returns None when skipped, else a dict: ``lines`` (summary text), ``json``,
    ``csv`` (CSV column blocks), ``force``, ``power``, ``motor`` (MotorLoad or None),
    ``rms_torque``."""
    wanted = [o for o, v in (("--inertia", args.inertia), ("--tool-force", args.tool_force),
                             ("--tool-point", args.tool_point), ("--gravity", args.gravity)) if v is not None]
    if args.no_dynamics:
        if wanted:
            raise UsageError(f"{', '.join(wanted)} cannot be combined with --no-dynamics")
        return None
    if not mech.spec.bodies:
        if wanted:
            raise UsageError(f"{', '.join(wanted)} need the dynamics, but {mech.name} declares no bodies")
        return None
    gravity = _vector3(args.gravity, "--gravity")
    tool_force = _vector3(args.tool_force, "--tool-force")
    tool_point = _vector3(args.tool_point, "--tool-point")
    if tool_point is not None:
        tool_point = tool_point * scale
    elif mech.key == "prs3":
        tool_point = np.array(SPRINT_Z3_TOOL_POINT)
    else:
        tool_point = np.zeros(3)
    types = [lb.actuated_type for lb in mech.spec.limbs if lb.actuated]
    try:
        wrench = None
        if tool_force is not None:
            wrench = mech.wrench_at_point(tool_force, tool_point, g=traj.g, axes="platform", geometry=geometry)
        trans = mt.transmission_file(args.inertia, types) if args.inertia is not None else None
        trans_src = f"{args.inertia} [transmission]"
        if trans is None and mech.key == "prs3":
            trans = (mt.SPRINT_Z3_TRANSMISSION,) * mech.f
            trans_src = "Sprint Z3 preset, ILLUSTRATIVE"
        res = mech.inverse_dynamics(traj.g, traj.g_dot, traj.g_ddot, inertia=args.inertia, gravity=gravity,
                                    wrench=wrench, geometry=geometry, backend=args.backend, errors="mask")
        d = res.value
        load = mt.motor_load(np.nan_to_num(d.force), np.nan_to_num(m.q_a_dot), np.nan_to_num(m.q_a_ddot),
                             trans) if trans is not None else None
    except (InertiaError, mt.TransmissionError) as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if load is not None and not res.valid.all():  # NaN where the kinematics are invalid (--allow-invalid)
        load = mt.MotorLoad(*(np.where(res.valid[:, None], x, np.nan) for x in load))
    t = traj.t
    fu = ["N" if ty == "P" else "N m" for ty in types]
    grav = mech.spec.gravity if gravity is None else gravity
    src = f"{args.inertia}" if args.inertia is not None else "the description's values (illustrative for the built-ins)"
    lines = ["", f"actuator forces (rigid-body inverse dynamics; inertia: {src}; gravity "
             f"({', '.join(f'{v:g}' for v in grav)}) m/s^2 on base axes"
             + (f"; tool force ({', '.join(f'{v:g}' for v in tool_force)}) N on base axes at "
                f"({', '.join(f'{v / scale:g}' for v in tool_point)}) {args.length_unit} on platform axes"
                if tool_force is not None else "; no tool force") + ")",
             "RMS over the cycle: sqrt(integral of x^2 dt / duration) (trapezoidal rule)",
             f"{'actuator':8s} {'peak |f|':>12s} {'at t [s]':>9s} {'RMS f':>12s} {'peak |p| [W]':>13s} {'at t [s]':>9s}"]

    def peak(x):
        ax = np.abs(x)
        j = int(np.nanargmax(ax))
        return float(ax[j]), float(t[j])

    rms_f = mt.cycle_rms(t, d.force)
    rows = []
    for i in range(mech.f):
        (fp, ft), (pp, pt) = peak(d.force[:, i]), peak(d.power[:, i])
        rows.append({"actuator": i + 1, "unit": fu[i], "peak_abs_force": fp, "t_peak_force": ft,
                     "rms_force": float(rms_f[i]), "peak_abs_power_W": pp, "t_peak_power": pt})
        lines.append(f"f{i + 1:<7d} {fp:10.6g} {fu[i]:>1s} {ft:9.4f} {rms_f[i]:10.6g} {fu[i]:>1s} {pp:13.6g} {pt:9.4f}")
    info = {"inertia": str(args.inertia) if args.inertia is not None else None, "gravity": list(map(float, grav)),
            "tool_force_N": None if tool_force is None else tool_force.tolist(),
            "tool_point_platform_m": tool_point.tolist(), "actuators": rows, "motor": None}
    csv_blocks = [([with_unit(n, u) for n, u in zip(dynamics_columns(mech.f)[:2 * mech.f], fu + ["W"] * mech.f)],
                   np.hstack([d.force, d.power]))]
    rms_tau = None
    if load is not None:
        rms_tau = mt.cycle_rms(t, load.torque)
        tr_text = "; ".join(sorted({(f"lead {x.lead * 1e3:g} mm, " if x.lead is not None else "")
                                    + f"ratio {x.ratio:g}, efficiency {x.efficiency:g}, rotor "
                                    f"{x.rotor_inertia:g} kg m^2" for x in trans}))
        lines += ["", f"motor operating points (transmission: {tr_text}; {trans_src}; torque = rotor inertia "
                  "torque + k f / eta motoring, eta k f generating)",
                  f"{'motor':8s} {'peak |tau| [N m]':>16s} {'at t [s]':>9s} {'RMS tau [N m]':>14s} "
                  f"{'peak |n| [rpm]':>14s} {'at t [s]':>9s}"]
        mrows = []
        for i in range(mech.f):
            (tp, tt), (npk, nt) = peak(load.torque[:, i]), peak(load.rpm[:, i])
            mrows.append({"motor": i + 1, "peak_abs_torque_Nm": tp, "t_peak_torque": tt,
                          "rms_torque_Nm": float(rms_tau[i]), "peak_abs_speed_rpm": npk, "t_peak_speed": nt})
            lines.append(f"m{i + 1:<7d} {tp:16.6g} {tt:9.4f} {rms_tau[i]:14.6g} {npk:14.6g} {nt:9.4f}")
        info["motor"] = {"transmission": [x.__dict__ for x in trans], "source": trans_src, "motors": mrows}
        csv_blocks.append(([with_unit(n, u) for n, u in zip(dynamics_columns(mech.f, motor=True)[2 * mech.f:],
                                                              ["N m"] * mech.f + ["rpm"] * mech.f)],
                           np.hstack([load.torque, load.rpm])))
    return {"lines": lines, "json": info, "csv": csv_blocks, "force": d.force, "power": d.power, "motor": load,
            "rms_torque": rms_tau, "force_unit": fu[0] if len(set(fu)) == 1 else "N or N m"}


def _joint_limit_report(mech, traj, valid, geometry, backend, k, lu):
    """Smallest margin per limit over the run (rows for the summary), a note on the first crossing
    (None if none) and the samples beyond a limit (among the otherwise valid ones)."""
    names = list(mech.limits)
    crossed = np.zeros(len(traj.t), dtype=bool)
    if not names or not valid.any():
        return [], None, crossed
    res = mech.joint_limits(traj.g, geometry=geometry, backend=backend, errors="mask")
    crossed = ~res.valid & valid
    slider = {lb.name for lb in mech.spec.limbs if lb.actuated_type == "P"}
    rows = []
    for j, (name, (limb, _, kind)) in enumerate(zip(names, _limit_kinds(mech), strict=True)):
        col = np.where(valid, res.margin[:, j], np.nan)
        if np.isnan(col).all():
            continue
        i = int(np.nanargmin(col))
        is_len = kind == "stroke" and limb in slider
        lo, hi = mech.limits[name]
        rows.append({"joint": name, "margin": float(col[i]) * (k if is_len else 1.0),
                     "unit": lu if is_len else "rad", "t": float(traj.t[i]),
                     "fraction_of_range": float(col[i] / (hi - lo))})
    note = None
    if crossed.any():
        first = int(np.flatnonzero(crossed)[0])
        try:
            mech.joint_limits(traj.g[first], geometry=geometry, backend=backend)
            reason = "beyond a joint limit"
        except ValueError as exc:
            # "<method>: joint limit crossed at sample 0: limb ...": the one-pose call's index says nothing here
            reason = re.sub(r"^.*?sample \d+: ", "", str(exc), count=1)
        note = (f"{int(crossed.sum())} of {len(crossed)} samples are beyond a joint limit; first at t = "
                f"{traj.t[first]:.6g} s: {reason}")
    return rows, note, crossed


def _limit_kinds(mech):
    return limit_names(mech.spec)


def simulate(args) -> int:
    scale = 1e-3 if args.length_unit == "mm" else 1.0
    k = 1.0 / scale
    lu = args.length_unit
    mech = _mechanism(args)
    geometry = _geometry(mech, args, scale)
    stages = _simulate_stages(mech, args)
    stages.start("reading")
    traj, law = _trajectory(mech, args, scale)
    for name, weight in _simulate_weights(mech, len(traj.t), args).items():  # now that n is known
        stages.weigh(name, weight)
    ws_notes = workspace_warnings(mech.spec, traj.g, lu, scale)
    unit_hint = "".join(f"; {w}" for w in ws_notes if "--length-unit" in w)  # the likely cause of a failure
    if args.backend == "c":  # a first use compiles (seconds, said on stderr): not part of "evaluated in"
        ev.compile_c(mech.key, "motion")
    stages.start("motion")
    t0 = time.perf_counter()
    try:
        # joint limits apart (limits=False): reported below with their margins, masked with --allow-invalid
        res = mech.motion(traj.g, traj.g_dot, traj.g_ddot, geometry=geometry, backend=args.backend, errors="mask",
                          limits=False)
    except ValueError as exc:  # e.g. overflowing inputs
        raise UsageError(str(exc)) from None
    elapsed = time.perf_counter() - t0
    m, valid = res.value, res.valid
    invalid_note = None
    if not valid.all():
        invalid_note = _describe_invalid(mech, traj, valid, geometry, args.backend)
        if not args.allow_invalid:
            raise UsageError(invalid_note + " (nothing written; --allow-invalid writes NaN there)" + unit_hint)
    stages.start("joint limits")
    limit_rows, limit_note, crossed = _joint_limit_report(mech, traj, valid, geometry, args.backend, k, lu)
    if limit_note and not args.allow_invalid:
        raise UsageError(limit_note + " (nothing written; --allow-invalid masks those samples with NaN)" + unit_hint)
    stages.start("verification")
    ref = ad_reference(traj.g, traj.g_dot, traj.g_ddot, geometry, mechanism=mech.key)
    actuator_units = _actuator_units(mech, lu)
    kinds = set(actuator_units)
    devs = compare(m, ref, "m" if kinds == {lu} else "rad" if kinds == {"rad"} else "SI")
    failed = exceeded(devs)
    if failed and not args.allow_invalid:  # exit status 1: the numbers are wrong, not the options
        d = failed[0]
        print(f"parakin simulate: error: verification failed: {d.name} deviates from automatic differentiation of "
              f"the closed-form inverse kinematics by {d.relative:.3g} relative (tolerance {VERIFY_RTOL:g}); nothing "
              "written (--allow-invalid writes the results anyway)", file=sys.stderr)
        return 1
    if crossed.any():  # --allow-invalid: samples beyond a joint limit are masked like unreachable ones
        m = type(m)(*(np.where(crossed.reshape((-1,) + (1,) * (np.ndim(a) - 1)), np.nan, a) for a in m))
        valid = valid & ~crossed
        if not valid.any():
            raise UsageError(f"every sample is beyond a joint limit ({limit_note}); nothing written")
    peaks = _peaks(traj.t, m, k, lu, actuator_units)
    stages.start("dynamics")
    dyn = _simulate_dynamics(mech, traj, m, geometry, args, scale)
    geo_t = geometry.as_tuple()
    units = {p.name: p.unit for p in mech.spec.parameters}
    geo_text = ", ".join(f"{n} = {v * (k if units[n] == 'm' else 1):g} {lu if units[n] == 'm' else units[n]}"
                         for n, v in zip(mech.parameters, geo_t, strict=True))
    lines = [f"parakin {__version__}: {mech.spec.title} simulation, backend {args.backend}",
             f"geometry: {geo_text}"]
    if law is not None:
        lines.append(f"motion law (Eqs. 41-44): psi_dot_max = {law.psi_dot_max:.6g} rad/s, psi_ddot_max = "
                     f"{law.psi_ddot_max:.6g} rad/s^2, psi_total = {math.degrees(law.psi_total):g} deg, "
                     f"theta = {math.degrees(law.theta):g} deg, z = {law.z * k:g} {lu}")
        # the paper's printed phases belong to its motion law only: no column for a modified one
        printed = law == SPRINT_Z3_MOTION
        lines.append("phases [s]:   computed" + ("   printed in the paper" if printed else ""))
        for name in ("T", "t1", "t2", "t3"):
            lines.append(f"  {name:3s}       {getattr(law, name):9.6f}"
                         + (f"   {PRINTED_TIMES[name]:.4f}" if printed else ""))
    else:
        label = args.trajectory if args.trajectory is not None else f"default path, {default_path(mech.key).title}"
        lines.append(f"trajectory: {label} ({len(traj.t)} samples)")
        if traj.derivative_error is not None:
            e1, e2 = traj.derivative_error
            lines.append(f"derivatives computed from the samples (5-point weights); conservative error estimate: "
                         f"g_dot {e1:.2g}, g_ddot {e2:.2g} (units of g per s, s^2)")
    lines.append(f"samples: {len(traj.t)}, evaluated in {elapsed * 1e3:.1f} ms")
    stages.start("conditioning")
    cond = mech.conditioning(traj.g, geometry=geometry, backend=args.backend, errors="mask", limits=False)
    c_path = np.where(cond.valid, cond.value, -np.inf)
    k_c = int(np.argmax(c_path))
    if cond.valid.any():
        lines.append(f"largest condition number of the unit-scaled J along the path: {c_path[k_c]:.4g} at t = "
                     f"{traj.t[k_c]:.6g} s")
        if c_path[k_c] > COND_WARN:
            lines.append(f"WARNING: the condition number exceeds {COND_WARN:g}: the path comes near a singularity "
                         "(actuator rates and forces grow with it); see parakin workspace")
    if invalid_note:
        lines.append("WARNING: " + invalid_note)
    if limit_note:
        lines.append("WARNING: " + limit_note + "; masked (NaN) because of --allow-invalid")
    for r in limit_rows:
        if 0 <= r["fraction_of_range"] < MARGIN_WARN:
            lines.append(f"WARNING: {r['joint']} comes within {100 * r['fraction_of_range']:.3g}% of its range of a "
                         f"limit ({r['margin']:.4g} {r['unit']} at t = {r['t']:.6g} s; warned below "
                         f"{100 * MARGIN_WARN:g}%)")
    lines += ["WARNING: " + w for w in ws_notes]
    dt = args.dt or 1e-3
    if law is not None and dt > law.t1 / 20:
        lines.append(f"WARNING: dt = {dt:g} s gives fewer than 20 samples per ramp (t1 = {law.t1:.6g} s): "
                     "the peaks below are those of the samples and may miss the true ones")
    lines.append("")
    lines.append(f"{'peak':10s} {'value':>12s}  {'unit':8s} {'at t [s]':>9s}")
    for p in peaks:
        lines.append(f"{p['quantity']:10s} {p['peak']:12.6g}  {p['unit']:8s} {p['t']:9.4f}")
    if dyn is not None:
        lines += dyn["lines"]
    if limit_rows:
        lines.append("")
        lines.append("joint limits: smallest margin over the run (< 0: beyond the limit)")
        lines.append(f"{'joint':24s} {'margin':>12s}  {'unit':8s} {'at t [s]':>9s}")
        for r in limit_rows:
            lines.append(f"{r['joint']:24s} {r['margin']:12.6g}  {r['unit']:8s} {r['t']:9.4f}")
    lines.append("")
    lines.append("verification against automatic differentiation of the closed-form IK and pose")
    lines.append(f"{'quantity':10s} {'max |dev|':>12s}  {'unit':8s} {'relative':>9s}")
    for d in devs:
        s_ = k if d.unit == "m" or d.unit.startswith("m/") else 1.0
        unit = lu + d.unit[1:] if s_ != 1.0 else d.unit
        lines.append(f"{d.name:10s} {d.max_abs * s_:12.3g}  {unit:8s} {d.relative:9.2g}")
    if failed:
        lines.append(f"WARNING: verification failed (tolerance {VERIFY_RTOL:g} relative): "
                     + ", ".join(f"{d.name} {d.relative:.3g}" for d in failed) + "; written because of --allow-invalid")
    summary = "\n".join(lines) + "\n"

    stages.start("trajectory.csv")
    files = {"trajectory.csv": _csv_bytes(mech, traj, m, k, lu, dyn["csv"] if dyn else (), stages.advance),
             "summary.txt": summary.encode()}
    info = {
        "mechanism": mech.name, "geometry_SI": dict(zip(mech.parameters, geo_t, strict=True)),
        "length_unit": lu, "backend": args.backend,
        "samples": len(traj.t), "invalid_samples": int((~valid).sum()),
        "phases_s": {n: getattr(law, n) for n in ("T", "t1", "t2", "t3")} if law else None,
        "peaks": peaks,
        "joint_limit_margins": limit_rows, "margin_warn_below": MARGIN_WARN,
        "samples_beyond_joint_limits": int(crossed.sum()),
        "workspace_warnings": ws_notes,
        "max_condition": ({"value": float(c_path[k_c]), "t": float(traj.t[k_c]), "warn_above": COND_WARN}
                          if cond.valid.any() else None),
        "verification": [{"quantity": d.name, "max_abs_SI": d.max_abs, "relative": d.relative} for d in devs],
        "dynamics": dyn["json"] if dyn else None,
    }
    if not args.no_plots:
        stages.start("plots")
        try:
            with tempfile.TemporaryDirectory() as tmp:
                paths = plots.fig4(traj.t, m, tmp, phases=(law.t1, law.t2, law.t3) if law else None,
                                   length_unit=lu, title=mech.spec.title if law else f"{mech.spec.title}, {args.trajectory.name}",
                                   actuator_units=_actuator_units(mech, lu))
                if dyn is not None:
                    phases = (law.t1, law.t2, law.t3) if law else None
                    paths.append(dynamics_plots.forces_powers(traj.t, dyn["force"], dyn["power"], tmp, phases,
                                                              mech.spec.title, dyn["force_unit"]))
                    if dyn["motor"] is not None:
                        paths.append(dynamics_plots.torque_speed(dyn["motor"].torque, dyn["motor"].rpm, tmp,
                                                                 dyn["rms_torque"], mech.spec.title))
                for p in paths:
                    files[p.name] = p.read_bytes()
        except ImportError:
            raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None
    # what this run writes, so that a later run into the same folder removes only these
    info["files"] = {name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.items())}
    files["summary.json"] = (json.dumps(info, indent=1) + "\n").encode()
    stages.start("writing")
    _write_atomically(args.out, files)
    stages.finish()
    sys.stdout.write(summary)
    sys.stdout.write(f"\nwrote {', '.join(sorted(files))} to {args.out}/\n")
    return 0


# Seconds per sample of each stage of simulate (CPU; 3-PRS, backend numpy, 4.5e4 and 4.5e5
# samples on the development machine) and the plots' fixed cost: only their shares matter,
# for the progress bar's percentage and time left.
SIMULATE_STAGE_COST = {"motion": 1.1e-6, "joint limits": 1.9e-6, "verification": 8e-6, "dynamics": 3.4e-6,
                       "conditioning": 9e-6, "plots": 3e-6, "writing": 2e-6}
CSV_VALUE_COST_S = 5.5e-7  # formatting one value of trajectory.csv
PLOTS_COST_S = 1.0


READ_BYTE_COST_S = 3.5e-8  # reading a trajectory file, per byte (1e6 rows of 37 columns: 25 s)


def _simulate_stages(mech, args):
    """The progress bar of one simulate run (quiet with --quiet; see parakin.progress): reading
    the trajectory first, the other stages weighed for a guess of the samples until it is read."""
    size = 0
    if args.trajectory is not None:
        with contextlib.suppress(OSError):  # a missing file is reported by the reader
            size = args.trajectory.stat().st_size
    weights = {"reading": READ_BYTE_COST_S * size, **_simulate_weights(mech, size // 300, args)}
    return Stages(f"simulate {mech.name}", weights, show=False if args.quiet else None)


def _simulate_weights(mech, n, args):
    """Expected cost [s] of each stage after reading, for n samples."""
    dynamics = not args.no_dynamics and bool(mech.spec.bodies)
    ncol = 1 + len(mech.coordinates) + 3 * mech.f + 12 + (4 * mech.f if dynamics else 0)
    weights = {k: c * n for k, c in SIMULATE_STAGE_COST.items()}
    weights["trajectory.csv"] = CSV_VALUE_COST_S * ncol * n
    if args.no_plots:
        del weights["plots"]
    else:
        weights["plots"] += PLOTS_COST_S
    if not dynamics:
        del weights["dynamics"]
    return weights


def forward(args) -> int:
    scale = 1e-3 if args.length_unit == "mm" else 1.0
    mech = _mechanism(args)
    geometry = _geometry(mech, args, scale)
    q_units = _actuator_units(mech, "m")
    if len(args.q) != mech.f:
        raise UsageError(f"--q needs {mech.f} values for {mech.name}, got {len(args.q)}")
    q_scale = np.array([scale if u == "m" else 1.0 for u in q_units])
    q = np.array(args.q) * q_scale
    if args.q_ddot is not None and args.q_dot is None:
        raise UsageError("--q-ddot needs --q-dot")
    for opt, vals in (("--q-dot", args.q_dot), ("--q-ddot", args.q_ddot)):
        if vals is not None and len(vals) != mech.f:
            raise UsageError(f"{opt} needs {mech.f} values for {mech.name}, got {len(vals)}")
    g0 = None
    if args.g0 is not None:
        if len(args.g0) != len(mech.coordinates):
            raise UsageError(f"--g0 needs {len(mech.coordinates)} values ({', '.join(mech.coordinates)})")
        g0 = [v * scale if c.unit == "m" else v for v, c in zip(args.g0, mech.spec.pose.coordinates, strict=True)]
    try:
        if args.q_dot is None:
            g, fm = mech.forward_kinematics(q, g0=g0, geometry=geometry), None
        else:
            q_ddot = np.zeros(mech.f) if args.q_ddot is None else np.array(args.q_ddot) * q_scale
            fm = mech.forward_motion(q, np.array(args.q_dot) * q_scale, q_ddot, g0=g0, geometry=geometry)
            g = fm.g
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    lu = args.length_unit
    for c, v in zip(mech.spec.pose.coordinates, g, strict=True):
        unit = lu if c.unit == "m" else "rad"
        print(f"{c.name} = {v / scale if c.unit == 'm' else v:.12g} {unit}")
    if fm is not None:
        rows = [("v", fm.twist[:3] / scale, f"{lu}/s"), ("w", fm.twist[3:], "rad/s")]
        if args.q_ddot is not None:
            rows += [("v_dot", fm.acceleration[:3] / scale, f"{lu}/s^2"), ("w_dot", fm.acceleration[3:], "rad/s^2")]
        for name, vec, unit in rows:
            print(f"{name} = ({', '.join(f'{x:.12g}' for x in vec + 0.0)}) {unit}")
    return 0


def workspace(args) -> int:
    scale = 1e-3 if args.length_unit == "mm" else 1.0
    lu = args.length_unit
    mech = _mechanism(args)
    geometry = _geometry(mech, args, scale)
    names = mech.coordinates
    coord_units = [c.unit for c in mech.spec.pose.coordinates]
    act_scale = np.array([scale if u == "m" else 1.0 for u in _actuator_units(mech, "m")])

    def limits(vals, opt):
        if vals is None:
            return 1.0
        if len(vals) not in (1, mech.f) or min(vals) <= 0:
            raise UsageError(f"--{opt} needs one positive value or {mech.f} (one per actuator), got {vals}")
        return np.broadcast_to(np.array(vals, dtype=float), (mech.f,)) * act_scale

    res = args.resolution
    if len(res) not in (1, len(names)):
        raise UsageError(f"--resolution needs one count or {len(names)} ({', '.join(names)}), got {len(res)}")
    if args.quantity:
        quantities = tuple(args.quantity)
    else:  # everything this mechanism and these options allow
        quantities = wsm.KINEMATIC + wsm.CAPABILITY + (("force_hold",) if mech.spec.bodies else ())
        if args.force_limit is not None and mech.spec.bodies:
            quantities += wsm.FORCE[1:]
        if mech.limits and not args.no_joint_limits:
            kinds = {kind == "stroke" for _, _, kind in _limit_kinds(mech)}
            quantities += tuple(q for q in wsm.LIMITS if (q == "stroke_margin") in kinds)
    if args.force_limit is not None and (len(args.force_limit) not in (1, mech.f) or min(args.force_limit) <= 0):
        raise UsageError(f"--force-limit needs one positive value or {mech.f} (one per actuator), got "
                         f"{args.force_limit}")
    kw = dict(quantities=quantities, geometry=geometry, rate_limits=limits(args.rate_limit, "rate-limit"),
              acceleration_limits=limits(args.acceleration_limit, "acceleration-limit"), backend=args.backend,
              force_limits=None if args.force_limit is None else np.broadcast_to(args.force_limit, (mech.f,)),
              limits=False if args.no_joint_limits else None,
              progress=False if args.quiet else None)  # a bar on a terminal for maps over a second
    box = {}
    for name, (lo, hi) in args.range:
        if name not in names:
            raise UsageError(f"--range: {mech.name} has no coordinate {name!r} (coordinates: {', '.join(names)})")
        unit = coord_units[names.index(name)]
        k = scale if unit == "m" else math.pi / 180 if unit == "rad" else 1.0
        box[name] = (lo * k, hi * k)
    try:
        axes = wsm.workspace_grid(mech, res[0] if len(res) == 1 else res, box=box)
        wmap = wsm.workspace_map(mech, axes, **kw)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    summary = wsm.summarize(wmap)
    text = wsm.format_summary(wmap, summary, length_unit=lu)
    buf = io.BytesIO()
    wmap.save(buf)
    files = {"workspace.npz": buf.getvalue(), "summary.txt": text.encode()}
    if not args.no_plots and len(names) >= 2:
        shown = "condition" if "condition" in quantities else quantities[0]
        slice_axes = {c: axes[c] for c in names[:2]}
        for k, (c, u) in enumerate(zip(names[2:], coord_units[2:])):
            lo, hi = float(axes[c].min()), float(axes[c].max())
            if k == 0 and args.slice is not None:
                vals = np.array(args.slice) * (scale if u == "m" else math.pi / 180 if u == "rad" else 1.0)
            else:
                vals = np.array([lo + (hi - lo) * t for t in ((0.0, 0.5, 1.0) if k == 0 else (0.5,))])
            slice_axes[c] = vals
        try:
            smap = wsm.workspace_map(mech, slice_axes, **{**kw, "quantities": (shown,)})
            with tempfile.TemporaryDirectory() as tmp:
                p = workspace_plots.slice_heat_maps(
                    smap, Path(tmp) / f"slices_{shown}.png", quantity=shown, length_unit=lu,
                    log=shown in ("condition",), title=f"{mech.spec.title}: {shown}")
                files[p.name] = p.read_bytes()
        except ImportError:
            raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    info = {"mechanism": mech.name, "attrs": wmap.attrs, "summary": summary,
            "files": {name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.items())}}
    files["summary.json"] = (json.dumps(info, indent=1) + "\n").encode()
    _write_atomically(args.out, files)
    sys.stdout.write(text)
    sys.stdout.write(f"\nwrote {', '.join(sorted(files))} to {args.out}/\n")
    return 0


def info(args) -> int:
    mech = _mechanism(args)
    man = ev.manifest(mech.key)
    print(f"parakin {__version__}: {mech.spec.title}; generated with "
          f"{', '.join(f'{k} {v}' for k, v in man['tools'].items())}")
    print(f"coordinates: {', '.join(mech.coordinates)}; parameters: {', '.join(mech.parameters)}; "
          f"limbs: {', '.join(mech.limb_names)}; f = {mech.f}, N = {mech.N}")
    print(f"inputs digest sha256:{man['inputs_digest'][:16]}...; C cache: {ev.cache_dir()}")
    problems = ev.check_files(mech.key)
    print(f"generated files: {len(man['files'])} listed in MANIFEST.json, "
          + ("all match their sha256" if not problems else f"{len(problems)} do not: " + "; ".join(problems)))
    print(f"{'evaluator':28s} {'ops':>6s}  inputs -> outputs")
    for name, sig in man["signatures"].items():
        ins = ", ".join(n for n, _ in sig["inputs"])
        outs = ", ".join(n for n, _ in sig["outputs"])
        print(f"{name:28s} {sig['op_count']:6d}  ({ins}) -> ({outs})")
    return 0


def compile_kernels(args) -> int:
    t0 = time.perf_counter()
    keys = [_mechanism(args).key] if args.mechanism else list(BUILTIN)
    c_build.ANNOUNCE = False  # this command reports by itself
    # every evaluator, one at a time (in this thread, so that SIGINT/SIGTERM stop the running compiler)
    folders = sorted({str(ev.compile_c(key, threads=1).parent) for key in keys})
    names = ", ".join(Path(k).name for k in keys)
    print(f"C kernels of {names} ready in {time.perf_counter() - t0:.1f} s: {', '.join(folders)}")
    return 0


RETIME_HELP = """\
Time-optimal retiming (TOPP-RA, package toppra) of a geometric path: the
fastest motion along it, from rest to rest, within every actuator's rate,
acceleration (and force) limits.  Writes

  - OUT/trajectory.csv: the re-timed motion, same columns as parakin simulate
  - OUT/retime_limits.png: each actuator's rate / acceleration as a fraction
    of its limit along s
  - OUT/retime_phase_plane.png: (s, s_dot), maximum-velocity curve and the
    solution
  - OUT/summary.txt, OUT/summary.json: duration against the input timing,
    active limits where

Path: --preset sprint-z3 (default for psi, theta, z mechanisms): one turn of
the paper's precession, g(s) = (2 pi s, 40 deg, 645 mm); or --trajectory
FILE.csv (columns t and the coordinates, as for simulate): its samples,
parametrized by their chord length in actuator space and interpolated by a C2
cubic spline; its own timing is used only for the comparison.

Limits: one value for every actuator or one per actuator (comma-separated),
lengths in --length-unit (sliders) or rad (revolute actuators), per s, s^2.
--force-max needs the mechanism's inverse dynamics.
"""


def _retime_parser(sub):
    r = sub.add_parser("retime", help="time-optimal retiming of a path under actuator limits (TOPP-RA)",
                       description=RETIME_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    _mechanism_option(r)
    src = r.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="one turn of the paper's precession (default)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="the geometric path from a trajectory file")
    r.add_argument("--q-dot-max", type=_values("q-dot-max"), required=True, metavar="V[,V,...]",
                   help="actuator rate limits (length unit or rad per s)")
    r.add_argument("--q-ddot-max", type=_values("q-ddot-max"), required=True, metavar="A[,A,...]",
                   help="actuator acceleration limits (per s^2)")
    r.add_argument("--force-max", type=_values("force-max"), metavar="F[,F,...]",
                   help="actuator force limits [N or N m] (needs the inverse dynamics)")
    r.add_argument("--gridpoints", type=int, default=1000, metavar="N", help="grid points in s (default 1000)")
    r.add_argument("--dt", type=_finite("positive"), default=1e-3, metavar="S",
                   help="sampling period of the output (default 0.001 s)")
    r.add_argument("--out", type=Path, default=Path("results_retime"), metavar="DIR",
                   help="output folder (default: results_retime)")
    r.add_argument("--length-unit", choices=["m", "mm"], default="m")
    r.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="a geometry parameter of the mechanism (repeatable)")
    r.add_argument("--backend", choices=list(ev.BACKENDS), default="c",
                   help="evaluator backend for the path coefficients (default: compiled C)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    _quiet_option(r)


def _active_runs(result):
    """Runs of grid points with the same active limit: (label, i0, i1)."""
    runs, start = [], 0
    act = result.active
    for i in range(1, len(act) + 1):
        if i == len(act) or act[i] != act[start]:
            runs.append((act[start] or "none", start, i - 1))
            start = i
    return runs


def retime_command(args) -> int:
    scale = 1e-3 if args.length_unit == "mm" else 1.0
    k, lu = 1.0 / scale, args.length_unit
    mech = _mechanism(args)
    geometry = _geometry(mech, args, scale)
    units = _actuator_units(mech, lu)
    q_scale = np.array([scale if u == lu else 1.0 for u in units])

    def limit(vals, opt, per_length=True):
        if vals is None:
            return None
        if len(vals) not in (1, mech.f):
            raise UsageError(f"{opt} needs 1 or {mech.f} values for {mech.name}, got {len(vals)}")
        return np.broadcast_to(np.array(vals, dtype=float), (mech.f,)) * (q_scale if per_length else 1.0)

    v_max = limit(args.q_dot_max, "--q-dot-max")
    a_max = limit(args.q_ddot_max, "--q-ddot-max")
    f_max = limit(args.force_max, "--force-max", per_length=False)
    stages = _retime_stages(mech, args)
    stages.start("path")
    if args.trajectory is not None:
        coord_units = [c.unit for c in mech.spec.pose.coordinates]
        try:
            traj = read_trajectory_csv(args.trajectory, length_scale=scale, coordinates=mech.coordinates,
                                       units=coord_units)
            path = rt.path_from_samples(mech, traj.g, geometry=geometry, backend=args.backend)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        input_time, source = float(traj.t[-1] - traj.t[0]), f"{args.trajectory} ({len(traj.t)} samples)"
    else:
        if tuple(mech.coordinates) != ("psi", "theta", "z"):
            raise UsageError(f"--preset sprint-z3 moves (psi, theta, z); give {mech.name} a --trajectory FILE.csv")
        law = SPRINT_Z3_MOTION
        path = rt.sprint_z3_path(law.psi_total, law.theta, law.z)
        input_time = law.t3
        source = (f"preset sprint-z3: psi 0 -> {math.degrees(law.psi_total):g} deg, theta = "
                  f"{math.degrees(law.theta):g} deg, z = {law.z * k:g} {lu} (paper's timing Eqs. 41-44: t3 = "
                  f"{law.t3:.6f} s)")
    try:
        stages.start("retiming")
        res = rt.retime(mech, path, q_dot_max=v_max, q_ddot_max=a_max, force_max=f_max,
                        gridpoints=args.gridpoints, dt=args.dt, geometry=geometry, backend=args.backend)
        n_out = len(res.t)
        for name, cost in RETIME_SAMPLE_COST_S.items():
            stages.weigh(name, cost * n_out)
        stages.start("motion")
        m = mech.motion(res.g, res.g_dot, res.g_ddot, geometry=geometry, backend=args.backend)
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    traj_out = Trajectory(res.t, res.g, res.g_dot, res.g_ddot)

    def show(arr, per_length=True):
        return ", ".join(f"{v / (q_scale[i] if per_length else 1.0):g}" for i, v in enumerate(arr))

    lines = [f"parakin {__version__}: {mech.spec.title}, time-optimal retiming (TOPP-RA), backend {args.backend}",
             f"path: {source}",
             f"limits: |q_dot| <= ({show(v_max)}) {'/'.join(sorted(set(units)))}/s, "
             f"|q_ddot| <= ({show(a_max)}) {'/'.join(sorted(set(units)))}/s^2" + (f", |force| <= ({show(f_max, False)}) N" if f_max is not None else ""),
             f"grid: {len(res.s)} points in s, output every {args.dt:g} s ({len(res.t)} samples)",
             "",
             f"duration     {res.duration:.6f} s   (input timing {input_time:.6f} s: "
             f"{100 * (res.duration / input_time - 1):+.2f} %)",
             f"computed in {sum(res.timings.values()) * 1e3:.1f} ms (toppra {res.timings['toppra'] * 1e3:.1f} ms)",
             "",
             "active limit along the path (grid points; 'none': at rest at the ends, or where the end at rest "
             "forces the switch to deceleration)",
             f"{'limit':9s} {'s from':>8s} {'s to':>8s} {'t from [s]':>10s} {'t to [s]':>10s}"]
    runs = _active_runs(res)
    for label, i0, i1 in runs:
        lines.append(f"{label:9s} {res.s[i0]:8.4f} {res.s[i1]:8.4f} {res.t_grid[i0]:10.4f} {res.t_grid[i1]:10.4f}")
    peaks = []
    for name, ratio in (("q_dot", res.q_dot_ratio), ("q_ddot", res.q_ddot_ratio), ("force", res.force_ratio)):
        if ratio is not None:
            peaks.append((name, ratio.max(axis=0)))
    sampled = [("q_dot", np.abs(m.q_a_dot).max(axis=0) / v_max), ("q_ddot", np.abs(m.q_a_ddot).max(axis=0) / a_max)]
    lines += ["", "largest fraction of each limit, actuators 1..f: on the grid / on the output samples "
              "(between grid points the limits can be exceeded by O(1/N))"]
    for (name, on_grid), (_, on_samples) in zip(peaks, sampled + [("force", None)]):
        tail = "" if on_samples is None else " / " + ", ".join(f"{v:.6f}" for v in on_samples)
        lines.append(f"  {name:7s} " + ", ".join(f"{v:.6f}" for v in on_grid) + tail)
    summary = "\n".join(lines) + "\n"
    stages.start("trajectory.csv")
    files = {"trajectory.csv": _csv_bytes(mech, traj_out, m, k, lu, advance=stages.advance),
             "summary.txt": summary.encode()}
    info_json = {
        "mechanism": mech.name, "backend": args.backend, "length_unit": lu,
        "duration_s": res.duration, "input_duration_s": input_time, "gridpoints": len(res.s),
        "limits_SI": {"q_dot_max": v_max.tolist(), "q_ddot_max": a_max.tolist(),
                      "force_max": None if f_max is None else f_max.tolist()},
        "active": [{"limit": lab, "s": [float(res.s[i0]), float(res.s[i1])],
                    "t": [float(res.t_grid[i0]), float(res.t_grid[i1])]} for lab, i0, i1 in runs],
        "timings_s": res.timings,
    }
    files["summary.json"] = (json.dumps(info_json, indent=1) + "\n").encode()
    if not args.no_plots:
        stages.start("plots")
        try:
            with tempfile.TemporaryDirectory() as tmp:
                for p in (retime_plots.limit_fractions(res, tmp, mech.spec.title),
                          retime_plots.phase_plane(res, tmp, mech.spec.title)):
                    files[p.name] = p.read_bytes()
        except ImportError:
            raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None
    stages.start("writing")
    _write_atomically(args.out, files)
    stages.finish()
    sys.stdout.write(summary)
    sys.stdout.write(f"\nwrote {', '.join(sorted(files))} to {args.out}/\n")
    return 0


# retime's stages (seconds, as SIMULATE_STAGE_COST): per grid point, per input sample, per output
# sample (set once the duration is known)
RETIME_GRID_COST_S = 5e-5
RETIME_SAMPLE_COST_S = {"motion": 5e-7, "trajectory.csv": 25 * CSV_VALUE_COST_S, "writing": 1e-6}


def _retime_stages(mech, args):
    weights = {"path": 0.0, "retiming": RETIME_GRID_COST_S * args.gridpoints, "motion": 0.0, "trajectory.csv": 0.0,
               "writing": 0.0}
    if args.trajectory is not None:
        with contextlib.suppress(OSError):  # reading: ~2e-5 s per line of about 100 bytes
            weights["path"] = 2e-7 * args.trajectory.stat().st_size
    if not args.no_plots:
        weights["plots"] = PLOTS_COST_S / 2
    return Stages(f"retime {mech.name}", weights, show=False if args.quiet else None)


LIST_OPTIONS = ("--q", "--q-dot", "--q-ddot", "--g0")


def _attach_negative_lists(argv: list[str]) -> list[str]:
    """``--q -0.1,0.2,0.3`` as ``--q=-0.1,0.2,0.3``: argparse takes a value that
    starts with '-' and is not a plain number for an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in LIST_OPTIONS and i + 1 < len(argv) and re.match(r"-[0-9.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def _close_match(word: str, candidates) -> str:
    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def _argument_error(exc: _ArgumentError, parser: argparse.ArgumentParser, argv: list[str]) -> str:
    """argparse's message in one line, with a close match for a misspelled
    option, subcommand or choice, and where to read more."""
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = next((a for a in argv if a in subparsers.choices), None)
    where = exc.parser if exc.parser is not parser else subparsers.choices.get(command, parser)
    message = " ".join(exc.message.split())
    hint = ""
    if message.startswith("unrecognized arguments:"):
        options = [o for a in where._actions for o in a.option_strings]
        for word in message.split(":", 1)[1].split():
            if word.startswith("-"):
                hint = _close_match(word.split("=", 1)[0], options)
                if hint:
                    break
            elif where is parser and command is None:
                hint = _close_match(word, subparsers.choices)
    elif "invalid choice:" in message:
        bad = re.search(r"invalid choice: '([^']*)'", message)
        choices = re.findall(r"'([^']*)'", message.split("choose from", 1)[-1])
        if bad and choices:
            hint = _close_match(bad.group(1), choices)
    return f"{where.prog}: error: {message}{hint}; see '{where.prog} --help'"


@contextlib.contextmanager
def _notes(shown: bool):
    """The compilation notes on stderr (parakin.runtime.evaluators) off for --quiet, for one command."""
    before = c_build.ANNOUNCE
    c_build.ANNOUNCE = before and shown
    try:
        yield
    finally:
        c_build.ANNOUNCE = before


def _terminate(signum, frame):
    raise Interrupted(signum)


def main(argv=None) -> int:
    """The ``parakin`` command; returns the exit status."""
    try:  # SIGTERM like Ctrl-C: unwind (temporary files are removed on the way), then one line
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        previous = None
    command = "parakin"
    try:
        parser = build_parser()
        argv = _attach_negative_lists(list(sys.argv[1:] if argv is None else argv))
        try:
            args = parser.parse_args(argv)
        except _ArgumentError as exc:
            print(_argument_error(exc, parser, argv), file=sys.stderr)
            return 2
        command = f"parakin {args.command}"
        commands = {"simulate": simulate, "forward": forward, "info": info, "compile": compile_kernels,
                    "workspace": workspace, "retime": retime_command,
                    "export-c": export_c_command}
        try:
            with progress.closing(), _notes(not getattr(args, "quiet", False)):
                return commands[args.command](args)
        except (UsageError, CompilerUnavailableError, GeneratedArtifactError, DescriptionError, OSError) as exc:
            print(f"{command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
    except (KeyboardInterrupt, Interrupted) as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        written = exc.written if isinstance(exc, Interrupted) else None
        what = (f"interrupted after the results were written completely to {written}/" if written
                else "interrupted; nothing written")
        print(f"{command}: {what}", file=sys.stderr)
        return 128 + signum
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
