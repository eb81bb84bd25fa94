"""``parakin retime``: the time-optimal motion along a path under actuator limits (TOPP-RA):
trajectory.csv, the limit and phase-plane figures, summary.txt/json."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from parakin._version import __version__
from parakin.analysis import retime as rt
from parakin.analysis.trajectory import SPRINT_Z3_MOTION, Trajectory
from parakin.cli._common import (
    CSV_VALUE_COST_S,
    PLOTS_COST_S,
    LengthUnit,
    UsageError,
    actuator_units,
    backend_option,
    check_samples,
    csv_bytes,
    figures,
    finite,
    folder_option_type,
    length_unit_option,
    max_memory_option,
    mechanism_option,
    param_option,
    per_actuator,
    quiet_option,
    read_trajectory,
    setup,
    size_hint,
    values,
    write_results,
)
from parakin.cli._simulate_dynamics import SPRINT_Z3_TOOL_POINT, _plausible, _vector3
from parakin.cli._units import per_actuator_si, tokens
from parakin.plots import retime as retime_plots
from parakin.progress import Stages

HELP = """\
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
lengths in --length-unit (sliders) per s, s^2, or angles with their unit
(revolute actuators: 30deg/s, 0.5rad/s, 5rpm; 300deg/s2; a bare number, rad
before 0.4, is refused).
--force-max needs the mechanism's inverse dynamics; with it, --tool-force
FX,FY,FZ [N] at --tool-point is the cutting load the forces carry, on base axes
or (--tool-force-axes tool) on the tool's, turning with the platform.

--jerk J[,J,...] adds actuator jerk limits (per s^3): the fastest motion whose
actuator jerk stays within them (an optimal control problem in s, IPOPT,
started from the TOPP-RA solution); trajectory.csv then has the columns s and
q1_dddot, ...; the summary gives the TOPP-RA time beside it (what smoothness
costs) and IPOPT's status and residuals.
"""


def add_parser(sub):
    r = sub.add_parser("retime", help="time-optimal retiming of a path under actuator limits (TOPP-RA)",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    mechanism_option(r)
    src = r.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="one turn of the paper's precession (default)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="the geometric path from a trajectory file")
    r.add_argument("--q-dot-max", type=tokens, required=True, metavar="V[,V,...]",
                   help="actuator rate limits: sliders' in --length-unit per s, revolute actuators' with a unit "
                        "(30deg/s, 0.5rad/s, 5rpm)")
    r.add_argument("--q-ddot-max", type=tokens, required=True, metavar="A[,A,...]",
                   help="actuator acceleration limits (per s^2; revolute: 300deg/s2, 5rad/s2)")
    r.add_argument("--force-max", type=values("force-max"), metavar="F[,F,...]",
                   help="actuator force limits [N or N m] (needs the inverse dynamics)")
    r.add_argument("--tool-force", type=values("tool-force"), metavar="FX,FY,FZ",
                   help="with --force-max: force [N] the workpiece exerts on the tool, at --tool-point, on "
                        "--tool-force-axes (default: none)")
    r.add_argument("--tool-force-axes", choices=["base", "tool"], default="base",
                   help="axes of --tool-force: the base's (default) or the tool's (the platform's; z along the "
                        "spindle for the Sprint Z3), turning with the platform at every grid point")
    r.add_argument("--tool-point", type=values("tool-point"), metavar="X,Y,Z",
                   help="where the tool force acts, platform axes from O', in --length-unit (default: the "
                        "Sprint Z3's tool tip on the spindle axis 200 mm from O'; O' for other mechanisms)")
    r.add_argument("--jerk", type=tokens, metavar="J[,J,...]",
                   help="actuator jerk limits (per s^3; revolute: deg/s3, rad/s3): the jerk-limited optimum "
                        "(IPOPT, from TOPP-RA's)")
    r.add_argument("--force-rate-max", type=values("force-rate-max"), metavar="R[,R,...]",
                   help="with --jerk: actuator force rate limits [N/s or N m/s] (needs the inverse dynamics)")
    r.add_argument("--jerk-start", choices=["toppra", "slow"], default="toppra",
                   help="IPOPT's initial guess with --jerk: TOPP-RA's timing (default) or a slow feasible one")
    r.add_argument("--gridpoints", type=int, default=1000, metavar="N", help="grid points in s (default 1000)")
    r.add_argument("--dt", type=finite("positive"), default=1e-3, metavar="S",
                   help="sampling period of the output (default 0.001 s)")
    r.add_argument("--out", type=folder_option_type, default=Path("results_retime"), metavar="DIR",
                   help="output folder (default: results_retime; never written through a symbolic link, the files renamed into place together)")
    length_unit_option(r)
    param_option(r)
    backend_option(r, "evaluator backend for the path coefficients")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    quiet_option(r)
    max_memory_option(r)


def run(args) -> int:
    """parakin retime."""
    mech, length, geo = setup(args)
    q_scale = length.to_si(actuator_units(mech))
    limits = (per_actuator_si(mech, args.q_dot_max, "--q-dot-max", 1, length),
              per_actuator_si(mech, args.q_ddot_max, "--q-ddot-max", 2, length),
              per_actuator(mech, args.force_max, "--force-max"))
    jerk = per_actuator_si(mech, args.jerk, "--jerk", 3, length)
    if args.force_rate_max is not None and jerk is None:
        raise UsageError("--force-rate-max applies with --jerk")
    load = _tool_load(mech, args, length)
    if load is not None and limits[2] is None:
        raise UsageError("--tool-force applies with --force-max (it changes the actuator forces, and only their "
                         "limits make it matter for the timing)")
    stages = _stages(mech, args)
    stages.start("path")
    path, input_time, source = _path(mech, args, length, geo)
    res, m = _retime(mech, path, limits, jerk, geo, args, stages, load)
    q_dddot = None if jerk is None else rt.actuator_jerk(mech, res.g, res.g_dot, res.g_ddot, res.g_dddot, geo)
    runs = _active_runs(res)
    exceeded = _exceeded_on_samples(res, m, limits, actuator_units(mech), jerk, q_dddot)
    summary = _summary(mech, args, res, m, limits, q_scale, runs, source, input_time)
    if load is not None:
        summary = summary.replace("\ngrid: ", f"\ntool force: ({', '.join(f'{v:g}' for v in load[0])}) N on "
                                  f"{args.tool_force_axes} axes at ({', '.join(f'{v * length.k:g}' for v in load[1])}) "
                                  f"{length.name} on platform axes\ngrid: ", 1)
    if jerk is not None:
        summary += _jerk_summary(res, jerk, q_dddot, q_scale, "/".join(sorted(set(actuator_units(mech, args.length_unit)))))
    summary += "".join(f"\nWARNING: {w}" for w in exceeded) + ("\n" if exceeded else "")
    if exceeded and not args.quiet:
        print(f"parakin retime: warning: {exceeded[0]}" + (f" (and {len(exceeded) - 1} more, see summary.txt)"
                                                          if len(exceeded) > 1 else ""), file=sys.stderr)
    stages.start("trajectory.csv")
    files = {"trajectory.csv": csv_bytes(mech, Trajectory(res.t, res.g, res.g_dot, res.g_ddot), m, length,
                                         extra=_jerk_columns(mech, res, q_dddot, length), advance=stages.advance),
             "summary.txt": summary.encode()}
    v_max, a_max, f_max = limits
    info = {
        "mechanism": mech.name, "backend": args.backend, "length_unit": length.name,
        "duration_s": res.duration, "input_duration_s": input_time, "gridpoints": len(res.s),
        "limits_SI": {"q_dot_max": v_max.tolist(), "q_ddot_max": a_max.tolist(),
                      "force_max": None if f_max is None else f_max.tolist()},
        "active": [{"limit": lab, "s": [float(res.s[i0]), float(res.s[i1])],
                    "t": [float(res.t_grid[i0]), float(res.t_grid[i1])]} for lab, i0, i1 in runs],
        "tool_force_N": None if load is None else load[0].tolist(), "tool_force_axes": args.tool_force_axes,
        "tool_point_platform_m": None if load is None else load[1].tolist(),
        "timings_s": res.timings,
        "exceeded_on_samples": exceeded,
    }
    if jerk is not None:
        info["limits_SI"]["jerk"] = jerk.tolist()
        info["toppra_duration_s"] = res.toppra_duration
        info["ipopt"] = res.ipopt
        info["limits_SI"]["force_rate_max"] = None if args.force_rate_max is None else res.limits["force_rate_max"].tolist()
    if not args.no_plots:
        stages.start("plots")
        files.update(figures(lambda folder: [retime_plots.limit_fractions(res, folder, mech.spec.title),
                                             retime_plots.phase_plane(res, folder, mech.spec.title)]))
    write_results(args.out, files, info, summary, stages)
    return 0


def _path(mech, args, length: LengthUnit, geo):
    """The geometric path: (path, the input's duration [s], where it comes from)."""
    if args.trajectory is not None:
        traj = read_trajectory(mech, args.trajectory, length)
        try:
            path = rt.path_from_samples(mech, traj.g, geometry=geo, backend=args.backend)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        return path, float(traj.t[-1] - traj.t[0]), f"{args.trajectory} ({len(traj.t)} samples)"
    if tuple(mech.coordinates) != ("psi", "theta", "z"):
        raise UsageError(f"--preset sprint-z3 moves (psi, theta, z), not {','.join(mech.coordinates)}, and retime "
                         f"has no other built-in path: give {mech.name} a --trajectory FILE.csv with columns "
                         f"t,{','.join(mech.coordinates)} (for its default path: the trajectory.csv that "
                         f"'parakin simulate --mechanism {mech.name}' writes)")
    law = SPRINT_Z3_MOTION
    source = (f"preset sprint-z3: psi 0 -> {math.degrees(law.psi_total):g} deg, theta = "
              f"{math.degrees(law.theta):g} deg, z = {law.z * length.k:g} {length.name} (paper's timing Eqs. "
              f"41-44: t3 = {law.t3:.6f} s)")
    return rt.sprint_z3_path(law.psi_total, law.theta, law.z, order=3), law.t3, source


def _tool_load(mech, args, length: LengthUnit):
    """``(force [N], point [m])`` of --tool-force at --tool-point (None without a tool force)."""
    force = _vector3(args.tool_force, "--tool-force", "force")
    if args.tool_point is not None and force is None:
        raise UsageError("--tool-point applies with --tool-force")
    if force is None:
        return None
    point = _vector3(args.tool_point, "--tool-point")
    if point is not None:
        point = point * length.scale
        _plausible("point", point, "--tool-point" + (f" (converted from {length.name} to m)" if length.scale != 1 else ""))
    else:
        point = np.array(SPRINT_Z3_TOOL_POINT) if mech.key == "prs3" else np.zeros(3)
    return force, point


def _retime(mech, path, limits, jerk, geo, args, stages, load=None):
    """The retimed path and its motion (``load``: the tool force and point, or None)."""
    v_max, a_max, f_max = limits
    wrench = {} if load is None else {"wrench": np.concatenate([load[0], np.zeros(3)]), "wrench_point": load[1],
                                      "wrench_axes": args.tool_force_axes}
    try:
        stages.start("retiming")
        res = rt.retime(mech, path, q_dot_max=v_max, q_ddot_max=a_max, force_max=f_max, **wrench,
                        gridpoints=args.gridpoints, dt=args.dt, geometry=geo, backend=args.backend, jerk=jerk,
                        jerk_start=args.jerk_start, force_rate_max=per_actuator(mech, args.force_rate_max,
                                                                                "--force-rate-max"))
        n_out = len(res.t)
        # the motion and trajectory.csv of the samples (retime itself checked its own, smaller share)
        check_samples(mech, n_out, f"--dt {args.dt:g} s over the retimed motion's {res.duration:.6g} s",
                      "raise --dt or the limits (a slow motion is long)")
        for name, cost in RETIME_SAMPLE_COST_S.items():
            stages.weigh(name, cost * n_out)
        stages.start("motion")
        m = mech.motion(res.g, res.g_dot, res.g_ddot, geometry=geo, backend=args.backend)
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return res, m


# How far the output samples may exceed a limit before retime warns: the limits hold at the grid
# points, between them (where s_ddot is constant and s_dot^2 linear in s) by O(1/N) (a few 1e-5
# on the Sprint Z3 at N = 1000); much more means the grid does not resolve the path there (a
# reversal, a corner: the path turns between two grid points).
SAMPLE_TOL = 0.01


def _exceeded_on_samples(res, m, limits, units, jerk=None, q_dddot=None) -> list[str]:
    """The limits the output samples exceed by more than SAMPLE_TOL: one sentence each, naming
    the limit, the actuator and where (SI units)."""
    v_max, a_max, _ = limits
    out = []
    checks = [("q_dot_max", m.q_a_dot, v_max, "/s"), ("q_ddot_max", m.q_a_ddot, a_max, "/s^2")]
    if jerk is not None:
        checks.append(("jerk", q_dddot, jerk, "/s^3"))
    for name, rates, lim, per in checks:
        ratio = np.abs(rates) / lim
        for j in np.flatnonzero(ratio.max(axis=0) > 1 + SAMPLE_TOL):
            k, unit = int(np.argmax(ratio[:, j])), units[j] + per
            out.append(f"actuator {j + 1} exceeds {name} = {lim[j]:g} {unit} on the output samples: "
                       f"{abs(rates[k, j]):.4g} {unit} ({ratio[k, j]:.3g} times the limit) at t = {res.t[k]:.6g} s "
                       f"(s = {res.s_t[k]:.6g}); the grid does not resolve the path there (a reversal or a sharp "
                       "turn): raise --gridpoints, or smooth the path")
    return out


def _active_runs(result):
    """Runs of grid points with the same active limit: (label, i0, i1)."""
    runs, start = [], 0
    act = result.active
    for i in range(1, len(act) + 1):
        if i == len(act) or act[i] != act[start]:
            runs.append((act[start] or "none", start, i - 1))
            start = i
    return runs


def _summary(mech, args, res, m, limits, q_scale, runs, source, input_time) -> str:
    """summary.txt (printed too): the limits, the duration, the active limits, the largest fractions."""
    v_max, a_max, f_max = limits
    units = "/".join(sorted(set(actuator_units(mech, args.length_unit))))

    def show(arr, per_length=True):
        return ", ".join(f"{v / (q_scale[i] if per_length else 1.0):g}" for i, v in enumerate(arr))

    how = "jerk-limited (IPOPT from TOPP-RA's)" if args.jerk is not None else "(TOPP-RA)"
    lines = [f"parakin {__version__}: {mech.spec.title}, time-optimal retiming {how}, backend {args.backend}",
             f"path: {source}",
             f"limits: |q_dot| <= ({show(v_max)}) {units}/s, "
             f"|q_ddot| <= ({show(a_max)}) {units}/s^2" + (f", |force| <= ({show(f_max, False)}) N" if f_max is not None else ""),
             f"grid: {len(res.s)} points in s" + (f" ({args.gridpoints} refined where the path turns)"
                                                  if len(res.s) != args.gridpoints else "")
             + f", output every {args.dt:g} s ({len(res.t)} samples)",
             "",
             f"duration     {res.duration:.6f} s   (input timing {input_time:.6f} s: "
             f"{100 * (res.duration / input_time - 1):+.2f} %)",
             f"computed in {sum(res.timings.values()) * 1e3:.1f} ms (toppra {res.timings['toppra'] * 1e3:.1f} ms)",
             "",
             "active limit along the path (grid points; 'none': at rest at the ends, or where the end at rest "
             "forces the switch to deceleration)",
             f"{'limit':9s} {'s from':>8s} {'s to':>8s} {'t from [s]':>10s} {'t to [s]':>10s}"]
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
    return "\n".join(lines) + "\n"


def _jerk_columns(mech, res, q_dddot, length: LengthUnit) -> list:
    """trajectory.csv's extra columns of a jerk-limited motion: s and the actuator jerks (their AD along
    the samples), in the file's units; none without jerk limits."""
    if q_dddot is None:
        return []
    names = ["s[1]"] + [f"q{i + 1}_dddot[{u}/s^3]" for i, u in enumerate(actuator_units(mech, length.name))]
    return [(names, np.column_stack([res.s_t, q_dddot * length.from_si(actuator_units(mech))]))]


def _jerk_summary(res, jerk, q_dddot, q_scale, units) -> str:
    """summary.txt's lines of a jerk-limited motion: the cost of smoothness against TOPP-RA, IPOPT's
    report, the jerks' largest fractions."""
    ip = res.ipopt
    return "\n".join([
        "",
        f"jerk-limited: |q_dddot| <= ({', '.join(f'{v / q_scale[i]:g}' for i, v in enumerate(jerk))}) {units}/s^3; "
        f"without the jerk limits (TOPP-RA) {res.toppra_duration:.6f} s: smoothness costs "
        f"{100 * (res.duration / res.toppra_duration - 1):+.3f} %"
        + (" (below zero: the two discretizations of the path differ by more than the jerk limit costs; "
           "refine --gridpoints)" if res.duration < res.toppra_duration else ""),
        f"IPOPT: {ip['status']} after {ip['iterations']} iterations from the {ip['start']} start; optimality "
        f"residual {ip['dual_infeasibility']:.3g}, constraint violation {ip['primal_infeasibility']:.3g} (scaled); "
        f"{res.timings['ipopt'] * 1e3:.0f} ms",
        "  q_dddot " + ", ".join(f"{v:.6f}" for v in res.q_dddot_ratio.max(axis=0)) + " / "
        + ", ".join(f"{v:.6f}" for v in (np.abs(q_dddot).max(axis=0) / jerk)),
    ] + ([] if res.force_rate_ratio is None else [
        "  d force/dt " + ", ".join(f"{v:.6f}" for v in res.force_rate_ratio.max(axis=0)) + " (on the grid)"])) + "\n"


# retime's stages (seconds, as simulate's SIMULATE_STAGE_COST): per grid point, per input sample, per
# output sample (set once the duration is known)
RETIME_GRID_COST_S = 5e-5
RETIME_SAMPLE_COST_S = {"motion": 5e-7, "trajectory.csv": 25 * CSV_VALUE_COST_S, "writing": 1e-6}


def _stages(mech, args):
    weights = {"path": 0.0, "retiming": RETIME_GRID_COST_S * args.gridpoints, "motion": 0.0, "trajectory.csv": 0.0,
               "writing": 0.0}
    if args.trajectory is not None:
        weights["path"] = 2e-7 * size_hint(args.trajectory)  # reading: ~2e-5 s per line of about 100 bytes
    if not args.no_plots:
        weights["plots"] = PLOTS_COST_S / 2
    return Stages(f"retime {mech.name}", weights, show=False if args.quiet else None)
