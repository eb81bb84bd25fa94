"""``parakin simulate``: a mechanism along a trajectory (the paper's Sprint Z3 example and
user paths): trajectory.csv, Fig. 4 (and the dynamics' figures), summary.txt/json."""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from parakin._version import __version__
from parakin.analysis.default_paths import default_path
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, MotionLaw, Trajectory
from parakin.analysis.verification import RTOL as VERIFY_RTOL
from parakin.analysis.verification import ad_reference, compare, exceeded
from parakin.cli._common import (
    CSV_VALUE_COST_S,
    PLOTS_COST_S,
    LengthUnit,
    UsageError,
    actuator_units,
    backend_option,
    check_samples,
    csv_bytes,
    dynamics_columns,
    figures,
    finite,
    folder_option_type,
    length_unit_option,
    max_memory_option,
    mechanism_option,
    param_option,
    quiet_option,
    read_trajectory,
    setup,
    size_hint,
    values,
    write_results,
)
from parakin.cli._simulate_dynamics import simulate_dynamics
from parakin.cli._simulate_stiffness import simulate_deflection
from parakin.cli._units import angle
from parakin.core.declared_workspace import workspace_warnings
from parakin.core.joint_limits import limit_names
from parakin.core.parameters import format_parameter
from parakin.mechanism import Mechanism
from parakin.plots import dynamics as dynamics_plots
from parakin.plots import fig4 as plots
from parakin.progress import Stages
from parakin.runtime import evaluators as ev

PRINTED_TIMES = {"T": 0.3852, "t1": 0.1926, "t2": 4.2857, "t3": 4.4783}  # Eq. 44 as printed
COND_WARN = 100.0  # simulate warns when the path's condition number exceeds this
MARGIN_WARN = 0.05  # ... and when a joint comes within this fraction of its range of a limit

HELP = """\
Evaluate a parallel manipulator (by default the Sprint Z3 3-PRS of the paper)
along a trajectory with the screw-theory method (Eqs. 6, 18, 36-40) and write:

  - OUT/trajectory.csv: t, g, q, q_dot, q_ddot, v, w, v_dot, w_dot per sample
  - OUT/fig4a_actuated_joints.png, fig4b_reference_point_linear.png,
    fig4c_platform_angular.png: the paper's Fig. 4
  - OUT/summary.txt, OUT/summary.json: peaks with their times, verification

Units: in the files time s, angles rad (rates rad/s, rad/s^2), lengths in
--length-unit; the CSV header names each column's unit (t[s],psi[rad],...).
On the command line every angle is in deg unless a unit is written (40deg,
0.7rad), rates in deg/s (rad/s, rpm), accelerations in deg/s^2 (rad/s2).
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
conservative error estimate is printed).  The file must be a regular file
(a device, a FIFO or a folder is refused) of at most 2 GiB and 2e7 lines; the
memory it needs is checked against the memory budget (PARAKIN_MAX_MEMORY)
before it is parsed.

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


def add_parser(sub):
    s = sub.add_parser("simulate", help="evaluate a mechanism along a trajectory; CSV, plots, summary",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    mechanism_option(s)
    src = s.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="the paper's motion law (default for psi, theta, z mechanisms)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="your own trajectory (see above)")
    s.add_argument("--out", type=folder_option_type, default=Path("results"), metavar="DIR",
                   help="output folder (default: results; never written through a symbolic link, the files renamed into place together)")
    length_unit_option(s, "unit of lengths in options, input CSV and output (default: m)")
    pos = finite("positive")
    geo = s.add_argument_group("geometry (default: the description's, Sprint Z3: a = 250, b = 312.5, l3 = 540 mm)")
    param_option(geo)
    geo.add_argument("--a", type=pos, help="platform radius O'A_i (m) (= --param a=...)")
    geo.add_argument("--b", type=pos, help="base radius OB_i (m) (= --param b=...)")
    geo.add_argument("--l3", type=pos, help="rod length P_iA_i (m) (= --param l3=...)")
    mot = s.add_argument_group("motion law (--preset only; default: the paper's values)")
    mot.add_argument("--psi-dot-max", type=angle(1, "positive", legacy=True), metavar="RATE",
                     help="cruise precession rate with its unit: 14rpm, 84deg/s, 1.466rad/s (default 7 pi/15 = "
                          "1.466 rad/s, 14 rpm; a bare number, rad/s before 0.4, is refused)")
    mot.add_argument("--psi-ddot-max", type=angle(2, "positive", legacy=True), metavar="ACC",
                     help="peak acceleration with its unit: 685deg/s2, 11.96rad/s2 (default 11.96 rad/s^2; a "
                          "bare number, rad/s^2 before 0.4, is refused)")
    mot.add_argument("--psi-total", type=angle(0, "positive"), metavar="ANGLE",
                     help="total precession: deg, or with a unit 6.283rad (default 360 deg)")
    mot.add_argument("--theta", type=angle(), metavar="ANGLE",
                     help="constant nutation: deg, or with a unit 0.698rad (default 40 deg)")
    mot.add_argument("--z", type=finite("any"), help="constant height of O' (default 645 mm)")
    mot.add_argument("--dt", type=pos, metavar="S", help="sampling period (default 0.001 s)")
    backend_option(s)
    dyn = s.add_argument_group("dynamics and motor sizing (mechanisms that declare bodies; see DYNAMICS above)")
    dyn.add_argument("--inertia", type=Path, metavar="FILE.toml",
                     help="inertial parameters overriding the description's ([bodies.<name>] tables) and an "
                          "optional [transmission] table (lead [m/rev], ratio, efficiency, rotor_inertia [kg m^2])")
    dyn.add_argument("--tool-force", type=values("tool-force"), metavar="FX,FY,FZ",
                     help="force [N, base axes] the workpiece exerts on the tool, at --tool-point "
                          "(default: none)")
    dyn.add_argument("--compliance", metavar="FILE.toml",
                     help="compliance overrides for the tool deflection under --tool-force (see parakin stiffness)")
    dyn.add_argument("--tool-force-axes", choices=["base", "tool"], default="base",
                     help="axes of --tool-force: the base's (default) or the tool's (the platform's; z along the "
                          "spindle for the Sprint Z3), turning with the platform")
    dyn.add_argument("--tool-point", type=values("tool-point"), metavar="X,Y,Z",
                     help="where the tool force acts, platform axes from O', in --length-unit (default: the "
                          "Sprint Z3's tool tip on the spindle axis 200 mm from O', away from the base; O' "
                          "for other mechanisms)")
    dyn.add_argument("--gravity", type=values("gravity"), metavar="GX,GY,GZ",
                     help="gravity [m/s^2, base axes] (default: the description's, Sprint Z3 (0, 0, -9.81): "
                          "base below the platform)")
    dyn.add_argument("--no-dynamics", action="store_true", help="skip the actuator forces and motor sizing")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    quiet_option(s)
    max_memory_option(s)
    s.add_argument("--allow-invalid", action="store_true",
                   help="write results even if some samples are unreachable or singular (NaN there), or if the "
                        "verification against automatic differentiation fails (otherwise exit status 1)")


@dataclass
class _Run:
    """One simulate run: its inputs, then what each stage found (read by the summary, the
    JSON and the figures)."""

    args: argparse.Namespace
    mech: Mechanism
    length: LengthUnit
    geometry: Any
    traj: Trajectory
    law: MotionLaw | None
    workspace_notes: list[str]
    m: Any = None  # the motion, NaN at invalid samples and (--allow-invalid) beyond a joint limit
    valid: np.ndarray | None = None
    elapsed: float = 0.0
    invalid_note: str | None = None
    limit_rows: list[dict] = field(default_factory=list)
    limit_note: str | None = None
    crossed: np.ndarray | None = None
    devs: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    peaks: list[dict] = field(default_factory=list)
    condition: tuple[float, float] | None = None  # the largest condition number along the path, at t
    dyn: dict | None = None
    stiff: dict | None = None  # the tool-point deflection (parakin.cli._simulate_stiffness)


def run(args) -> int:
    """parakin simulate; 1 when the verification fails (without --allow-invalid).  NumPy's
    floating-point warnings are off: what overflows is an invalid sample (NaN, reported) or a
    non-finite result, an error naming it (:func:`~parakin.cli._common.finite_summary`, the dynamics' check)."""
    with np.errstate(all="ignore"):
        return _run(args)


def _run(args) -> int:
    """:func:`run` under ``np.errstate``."""
    mech, length, geo = setup(args)
    stages = _stages(mech, args)
    stages.start("reading")
    traj, law = _trajectory(mech, args, length)
    for name, weight in _weights(mech, len(traj.t), args).items():  # now that n is known
        stages.weigh(name, weight)
    r = _Run(args, mech, length, geo, traj, law, workspace_warnings(mech.spec, traj.g, length.name, length.scale))
    _evaluate(r, stages)
    if not _verify(r, stages):
        return 1
    stages.start("dynamics")
    r.dyn = simulate_dynamics(mech, traj, r.m, geo, args, length.scale)
    r.stiff = simulate_deflection(mech, traj, r.valid, geo, args, length)
    stages.start("conditioning")
    cond = mech.conditioning(traj.g, geometry=geo, backend=args.backend, errors="mask", limits=False)
    if cond.valid.any():
        c_path = np.where(cond.valid, cond.value, -np.inf)
        k_c = int(np.argmax(c_path))
        r.condition = float(c_path[k_c]), float(traj.t[k_c])
    summary = _summary(r)
    stages.start("trajectory.csv")
    extra = [*(r.dyn["csv"] if r.dyn else ()), *(r.stiff["csv"] if r.stiff else ())]
    files = {"trajectory.csv": csv_bytes(mech, traj, r.m, length, extra, stages.advance),
             "summary.txt": summary.encode()}
    info = _info(r)  # checked for NaN and inf by write_results, before anything is written
    if not args.no_plots:
        stages.start("plots")
        files.update(figures(lambda folder: _figures(r, folder)))
    write_results(args.out, files, info, summary, stages)
    return 0


def _trajectory(mech, args, length: LengthUnit):
    motion_opts = ("psi_dot_max", "psi_ddot_max", "psi_total", "theta", "z", "dt")
    given = [f"--{o.replace('_', '-')}" for o in motion_opts if getattr(args, o) is not None]
    if args.trajectory is not None:
        if given:
            raise UsageError(f"{', '.join(given)} apply to --preset only, not to --trajectory")
        traj = read_trajectory(mech, args.trajectory, length)
        _check_samples(mech, args, len(traj.t), f"--trajectory {args.trajectory}", "give a shorter trajectory")
        return traj, None
    if tuple(mech.coordinates) != ("psi", "theta", "z"):
        path = None if args.preset is not None else default_path(mech.key)
        if path is None:
            own = default_path(mech.key) is not None  # then only --preset asked for the motion law
            raise UsageError(f"the motion law of --preset sprint-z3 moves (psi, theta, z), not "
                             f"{','.join(mech.coordinates)}: "
                             + (f"leave out --preset for {mech.name}'s default path, or " if own else "")
                             + f"give {mech.name} a --trajectory FILE.csv with columns t,{','.join(mech.coordinates)}")
        if [o for o in given if o != "--dt"]:
            raise UsageError(f"{', '.join(o for o in given if o != '--dt')} apply to --preset sprint-z3 only, not to "
                             f"{mech.name}'s default path")
        dt = args.dt or 1e-3
        _check_samples(mech, args, path.duration / dt + 1, f"--dt {dt:g} s over {mech.name}'s default path of "
                       f"{path.duration:g} s", "raise --dt")
        try:
            return path.sample(dt=dt), None
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    law = SPRINT_Z3_MOTION
    kw = {
        "psi_dot_max": args.psi_dot_max or law.psi_dot_max,
        "psi_ddot_max": args.psi_ddot_max or law.psi_ddot_max,
        "psi_total": args.psi_total or law.psi_total,  # (the option types return rad)
        "theta": args.theta if args.theta is not None else law.theta,
        "z": args.z * length.scale if args.z is not None else law.z,
    }
    try:
        law = MotionLaw(**kw)
        dt = args.dt or 1e-3
        _check_samples(mech, args, law.t3 / dt + 2, f"--dt {dt:g} s over the motion law's {law.t3:.6g} s",
                       "raise --dt, --psi-dot-max or --psi-ddot-max (a slow motion is long), or lower --psi-total")
        return law.sample(dt=dt), law
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _check_samples(mech, args, n, request, change) -> None:
    """Refuse a run of ``n`` samples that would not fit in the memory budget (with the dynamics'
    columns unless --no-dynamics), before they are made."""
    extra = 0 if args.no_dynamics else len(dynamics_columns(mech.f, motor=True))
    check_samples(mech, n, request, change, extra)


def _evaluate(r: _Run, stages) -> None:
    """The motion and the joint limits along the trajectory (invalid samples are an error
    without --allow-invalid)."""
    mech, traj, args = r.mech, r.traj, r.args
    unit_hint = "".join(f"; {w}" for w in r.workspace_notes if "--length-unit" in w)  # the likely cause of a failure
    if args.backend == "c":  # a first use compiles (seconds, said on stderr): not part of "evaluated in"
        ev.compile_c(mech.key, "motion")
    stages.start("motion")
    t0 = time.perf_counter()
    try:
        # joint limits apart (limits=False): reported below with their margins, masked with --allow-invalid
        res = mech.motion(traj.g, traj.g_dot, traj.g_ddot, geometry=r.geometry, backend=args.backend, errors="mask",
                          limits=False)
    except ValueError as exc:  # e.g. overflowing inputs
        raise UsageError(str(exc)) from None
    r.elapsed = time.perf_counter() - t0
    r.m, r.valid = res.value, res.valid
    if not r.valid.all():
        r.invalid_note = _describe_invalid(mech, traj, r.valid, r.geometry, args.backend)
        if not args.allow_invalid:
            raise UsageError(r.invalid_note + " (nothing written; --allow-invalid writes NaN there)" + unit_hint)
    stages.start("joint limits")
    r.limit_rows, r.limit_note, r.crossed = _joint_limit_report(mech, traj, r.valid, r.geometry, args.backend,
                                                                r.length.k, r.length.name)
    if r.limit_note and not args.allow_invalid:
        raise UsageError(r.limit_note + " (nothing written; --allow-invalid masks those samples with NaN)" + unit_hint)


def _verify(r: _Run, stages) -> bool:
    """The check against automatic differentiation (False: failed, said on stderr, nothing
    to write), then the masking of the samples beyond a joint limit and the peaks."""
    stages.start("verification")
    traj, lu = r.traj, r.length.name
    ref = ad_reference(traj.g, traj.g_dot, traj.g_ddot, r.geometry, mechanism=r.mech.key)
    units = actuator_units(r.mech, lu)
    kinds = set(units)
    r.devs = compare(r.m, ref, "m" if kinds == {lu} else "rad" if kinds == {"rad"} else "SI")
    r.failed = exceeded(r.devs)
    if r.failed and not r.args.allow_invalid:  # exit status 1: the numbers are wrong, not the options
        d = r.failed[0]
        print(f"parakin simulate: error: verification failed: {d.name} deviates from automatic differentiation of "
              f"the closed-form inverse kinematics by {d.relative:.3g} relative (tolerance {VERIFY_RTOL:g}); nothing "
              "written (--allow-invalid writes the results anyway)", file=sys.stderr)
        return False
    if r.crossed.any():  # --allow-invalid: samples beyond a joint limit are masked like unreachable ones
        m = r.m
        r.m = type(m)(*(np.where(r.crossed.reshape((-1,) + (1,) * (np.ndim(a) - 1)), np.nan, a) for a in m))
        r.valid = r.valid & ~r.crossed
        if not r.valid.any():
            raise UsageError(f"every sample is beyond a joint limit ({r.limit_note}); nothing written")
    if not r.valid.any():  # (--allow-invalid: no peak to report)
        raise UsageError(f"every sample is invalid ({r.invalid_note}); nothing written")
    r.peaks = _peaks(traj.t, r.m, r.length.k, lu, units)
    return True


def _peaks(t, m, k, lu, actuator_units=None):
    actuator_units = actuator_units or [lu] * m.q_a_dot.shape[1]
    rows = []
    for i, u in enumerate(actuator_units):
        rows.append((f"|q{i + 1}_dot|", f"{u}/s", m.q_a_dot[:, i] * (k if u == lu else 1)))
    for i, u in enumerate(actuator_units):
        rows.append((f"|q{i + 1}_ddot|", f"{u}/s^2", m.q_a_ddot[:, i] * (k if u == lu else 1)))
    rows += [
        ("|v|", f"{lu}/s", _norm(m.twist[:, :3]) * k),
        ("|w|", "rad/s", _norm(m.twist[:, 3:])),
        ("|v_dot|", f"{lu}/s^2", _norm(m.acceleration[:, :3]) * k),
        ("|w_dot|", "rad/s^2", _norm(m.acceleration[:, 3:])),
    ]
    out = []
    for name, unit, x in rows:
        ax = np.abs(x)
        j = int(np.nanargmax(ax))
        out.append({"quantity": name, "peak": float(ax[j]), "unit": unit, "t": float(t[j])})
    return out


def _norm(x):
    """Row norms of (n, 3) without squaring (np.linalg.norm overflows from 1.3e154)."""
    return np.hypot(np.hypot(x[:, 0], x[:, 1]), x[:, 2])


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
    for j, (name, (limb, _, kind)) in enumerate(zip(names, limit_names(mech.spec), strict=True)):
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


# --- what simulate writes ------------------------------------------------------------
def _summary(r: _Run) -> str:
    """summary.txt (printed too)."""
    return "\n".join(_head(r) + _warnings(r) + _tables(r)) + "\n"


def _head(r: _Run) -> list[str]:
    """The run: version, geometry, motion law or trajectory, samples, time taken."""
    mech, law, k, lu = r.mech, r.law, r.length.k, r.length.name
    geo_text = ", ".join(format_parameter(p, v, lu, k) for p, v in zip(mech.spec.parameters, r.geometry.as_tuple(),
                                                                           strict=True))
    lines = [f"parakin {__version__}: {mech.spec.title} simulation, backend {r.args.backend}",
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
        traj = r.traj
        label = r.args.trajectory if r.args.trajectory is not None else f"default path, {default_path(mech.key).title}"
        lines.append(f"trajectory: {label} ({len(traj.t)} samples)")
        if traj.derivative_error is not None:
            e1, e2 = traj.derivative_error
            lines.append(f"derivatives computed from the samples (5-point weights); conservative error estimate: "
                         f"g_dot {e1:.2g}, g_ddot {e2:.2g} (units of g per s, s^2)")
    lines.append(f"samples: {len(r.traj.t)}, evaluated in {r.elapsed * 1e3:.1f} ms")
    return lines


def _warnings(r: _Run) -> list[str]:
    """The largest condition number, then every warning of the run."""
    lines = []
    if r.condition is not None:
        c_max, t_max = r.condition
        lines.append(f"largest condition number of the unit-scaled J along the path: {c_max:.4g} at t = "
                     f"{t_max:.6g} s")
        if c_max > COND_WARN:
            lines.append(f"WARNING: the condition number exceeds {COND_WARN:g}: the path comes near a singularity "
                         "(actuator rates and forces grow with it); see parakin workspace")
    if r.invalid_note:
        lines.append("WARNING: " + r.invalid_note)
    if r.limit_note:
        lines.append("WARNING: " + r.limit_note + "; masked (NaN) because of --allow-invalid")
    for row in r.limit_rows:
        if 0 <= row["fraction_of_range"] < MARGIN_WARN:
            lines.append(f"WARNING: {row['joint']} comes within {100 * row['fraction_of_range']:.3g}% of its range "
                         f"of a limit ({row['margin']:.4g} {row['unit']} at t = {row['t']:.6g} s; warned below "
                         f"{100 * MARGIN_WARN:g}%)")
    lines += ["WARNING: " + w for w in r.workspace_notes]
    dt, law = r.args.dt or 1e-3, r.law
    if law is not None and dt > law.t1 / 20:
        lines.append(f"WARNING: dt = {dt:g} s gives fewer than 20 samples per ramp (t1 = {law.t1:.6g} s): "
                     "the peaks below are those of the samples and may miss the true ones")
    return lines


def _tables(r: _Run) -> list[str]:
    """The peaks, the dynamics' tables, the joint limits' margins, the verification."""
    k, lu = r.length.k, r.length.name
    lines = ["", f"{'peak':10s} {'value':>12s}  {'unit':8s} {'at t [s]':>9s}"]
    for p in r.peaks:
        lines.append(f"{p['quantity']:10s} {p['peak']:12.6g}  {p['unit']:8s} {p['t']:9.4f}")
    if r.dyn is not None:
        lines += r.dyn["lines"]
    lines += r.stiff["lines"] if r.stiff is not None else []
    if r.limit_rows:
        lines += ["", "joint limits: smallest margin over the run (< 0: beyond the limit)",
                  f"{'joint':24s} {'margin':>12s}  {'unit':8s} {'at t [s]':>9s}"]
        for row in r.limit_rows:
            lines.append(f"{row['joint']:24s} {row['margin']:12.6g}  {row['unit']:8s} {row['t']:9.4f}")
    lines += ["", "verification against automatic differentiation of the closed-form IK and pose",
              f"{'quantity':10s} {'max |dev|':>12s}  {'unit':8s} {'relative':>9s}"]
    for d in r.devs:
        s_ = k if d.unit == "m" or d.unit.startswith("m/") else 1.0
        unit = lu + d.unit[1:] if s_ != 1.0 else d.unit
        lines.append(f"{d.name:10s} {d.max_abs * s_:12.3g}  {unit:8s} {d.relative:9.2g}")
    if r.failed:
        lines.append(f"WARNING: verification failed (tolerance {VERIFY_RTOL:g} relative): "
                     + ", ".join(f"{d.name} {d.relative:.3g}" for d in r.failed) + "; written because of --allow-invalid")
    return lines


def _info(r: _Run) -> dict:
    """summary.json (without its list of files)."""
    mech, law = r.mech, r.law
    return {
        "mechanism": mech.name, "geometry_SI": dict(zip(mech.parameters, r.geometry.as_tuple(), strict=True)),
        "length_unit": r.length.name, "backend": r.args.backend,
        "samples": len(r.traj.t), "invalid_samples": int((~r.valid).sum()),
        "phases_s": {n: getattr(law, n) for n in ("T", "t1", "t2", "t3")} if law else None,
        "peaks": r.peaks,
        "joint_limit_margins": r.limit_rows, "margin_warn_below": MARGIN_WARN,
        "samples_beyond_joint_limits": int(r.crossed.sum()),
        "workspace_warnings": r.workspace_notes,
        "max_condition": ({"value": r.condition[0], "t": r.condition[1], "warn_above": COND_WARN}
                          if r.condition is not None else None),
        "verification": [{"quantity": d.name, "max_abs_SI": d.max_abs, "relative": d.relative} for d in r.devs],
        "dynamics": r.dyn["json"] if r.dyn else None,
        "tool_deflection": r.stiff["json"] if r.stiff else None,
    }


def _figures(r: _Run, folder: Path) -> list[Path]:
    """Fig. 4 and, with the dynamics, the forces/powers and torque-speed figures, into ``folder``."""
    mech, law, dyn, lu = r.mech, r.law, r.dyn, r.length.name
    phases = (law.t1, law.t2, law.t3) if law else None
    if law is not None:
        title = mech.spec.title
    elif r.args.trajectory is not None:
        title = f"{mech.spec.title}, {r.args.trajectory.name}"
    else:  # the mechanism's default path
        title = f"{mech.spec.title}, {default_path(mech.key).title}"
    paths = plots.fig4(r.traj.t, r.m, folder, phases=phases, length_unit=lu, title=title,
                       actuator_units=actuator_units(mech, lu))
    if dyn is not None:
        paths.append(dynamics_plots.forces_powers(r.traj.t, dyn["force"], dyn["power"], folder, phases,
                                                  mech.spec.title, dyn["force_unit"]))
        if dyn["motor"] is not None:
            paths.append(dynamics_plots.torque_speed(dyn["motor"].torque, dyn["motor"].rpm, folder,
                                                     dyn["rms_torque"], mech.spec.title))
    return paths


# --- progress ----------------------------------------------------------------------
# Seconds per sample of each stage of simulate (CPU; 3-PRS, backend numpy, 4.5e4 and 4.5e5
# samples on the development machine) and the plots' fixed cost: only their shares matter,
# for the progress bar's percentage and time left.
SIMULATE_STAGE_COST = {"motion": 1.1e-6, "joint limits": 1.9e-6, "verification": 8e-6, "dynamics": 3.4e-6,
                       "conditioning": 9e-6, "plots": 3e-6, "writing": 2e-6}
READ_BYTE_COST_S = 3.5e-8  # reading a trajectory file, per byte (1e6 rows of 37 columns: 25 s)


def _stages(mech, args):
    """The progress bar of one simulate run (quiet with --quiet; see parakin.progress): reading
    the trajectory first, the other stages weighed for a guess of the samples until it is read."""
    size = 0
    if args.trajectory is not None:
        size = size_hint(args.trajectory)
    weights = {"reading": READ_BYTE_COST_S * size, **_weights(mech, size // 300, args)}
    return Stages(f"simulate {mech.name}", weights, show=False if args.quiet else None)


def _weights(mech, n, args):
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
