"""Command line: ``parakin simulate`` (the paper's Sprint Z3 example and user paths).

Exit status: 0 success; 2 bad options or input (one-line message, nothing
written); 1 an unexpected internal error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import __version__, prs3
from .errors import CompilerUnavailableError, GeneratedArtifactError
from .trajectory import SPRINT_Z3_MOTION, MotionLaw, TrajectoryFileError, read_trajectory_csv

CSV_COLUMNS = ("t,psi,theta,z,q1,q2,q3,q1_dot,q2_dot,q3_dot,q1_ddot,q2_ddot,q3_ddot,"
               "vx,vy,vz,wx,wy,wz,vx_dot,vy_dot,vz_dot,wx_dot,wy_dot,wz_dot").split(",")

PRINTED_TIMES = {"T": 0.3852, "t1": 0.1926, "t2": 4.2857, "t3": 4.4783}  # Eq. 44 as printed

SIMULATE_HELP = """\
Evaluate the Sprint Z3 (3-PRS) along a trajectory with the screw-theory method
of the paper (Eqs. 6, 18, 36-40) and write:

  OUT/trajectory.csv   t, g, q, q_dot, q_ddot, v, w, v_dot, w_dot per sample
  OUT/fig4a_actuated_joints.png, fig4b_reference_point_linear.png,
  OUT/fig4c_platform_angular.png   (the paper's Fig. 4)
  OUT/summary.txt, OUT/summary.json   peaks with their times, verification

Units: time s, angles rad (rates rad/s, rad/s^2), lengths in --length-unit.
v, w are the velocity of O' and the platform's angular velocity on base axes;
v_dot, w_dot their ordinary time derivatives.  The verification compares with
automatic differentiation of the closed-form inverse kinematics and pose
(independent of the Jacobian and Hessian: the paper's "CAD check").

Trajectory: --preset sprint-z3 (default) is the accelerate-cruise-decelerate
law of Eqs. 41-44 (with the errata of NOTES.md), adjustable with the motion
options; or --trajectory FILE.csv with columns t, psi, theta, z (theta, psi in
rad, z in --length-unit) and optionally psi_dot, theta_dot, z_dot and
psi_ddot, theta_ddot, z_ddot; missing derivatives are computed with 5-point
finite-difference weights on the file's time grid (error O(h^4) for rates,
O(h^3) for accelerations for smooth data; a conservative error estimate is
printed).
"""


class UsageError(Exception):
    """Bad options or input: exit status 2 with a one-line message."""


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="parakin",
        description="Velocity and acceleration analysis of lower-mobility parallel manipulators "
                    "(screw theory, generalized Jacobian).")
    parser.add_argument("--version", action="version", version=f"parakin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    s = sub.add_parser("simulate", help="evaluate the Sprint Z3 along a trajectory; CSV, plots, summary",
                       description=SIMULATE_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = s.add_mutually_exclusive_group()
    src.add_argument("--preset", choices=["sprint-z3"], help="the paper's example (default)")
    src.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="your own trajectory (see above)")
    s.add_argument("--out", type=Path, default=Path("results"), metavar="DIR",
                   help="output folder (default: results)")
    s.add_argument("--length-unit", choices=["m", "mm"], default="m",
                   help="unit of lengths in options, input CSV and output (default: m)")
    pos = _finite("positive")
    geo = s.add_argument_group("geometry (default: Sprint Z3, a = 250, b = 312.5, l3 = 540 mm)")
    geo.add_argument("--a", type=pos, help="platform radius |O'A_i|")
    geo.add_argument("--b", type=pos, help="base radius |OB_i|")
    geo.add_argument("--l3", type=pos, help="rod length |P_iA_i|")
    mot = s.add_argument_group("motion law (--preset only; default: the paper's values)")
    mot.add_argument("--psi-dot-max", type=pos, metavar="RAD/S",
                     help="cruise precession rate (default 7 pi/15 = 1.466 rad/s, 14 rpm; printed 1.47)")
    mot.add_argument("--psi-ddot-max", type=pos, metavar="RAD/S2", help="peak acceleration (default 11.96)")
    mot.add_argument("--psi-total", type=pos, metavar="DEG", help="total precession (default 360 deg)")
    mot.add_argument("--theta", type=_finite("any"), metavar="DEG", help="constant nutation (default 40 deg)")
    mot.add_argument("--z", type=_finite("any"), help="constant height of O' (default 645 mm)")
    mot.add_argument("--dt", type=pos, metavar="S", help="sampling period (default 0.001 s)")
    s.add_argument("--backend", choices=list(prs3.ev.BACKENDS), default="numpy",
                   help="evaluator backend: generated NumPy (default), CasADi VM, compiled C")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    s.add_argument("--allow-invalid", action="store_true",
                   help="write results even if some samples are unreachable or singular (NaN there)")
    sub.add_parser("info", help="list the generated evaluators, their op counts and backends")
    sub.add_parser("compile", help="build the C kernels of backend 'c' into the cache now (else: at first use)")
    return parser


def _geometry(args, scale) -> prs3.Geometry:
    base = prs3.SPRINT_Z3
    vals = {k: (getattr(args, k) * scale if getattr(args, k) is not None else getattr(base, k))
            for k in ("a", "b", "l3")}
    try:
        return prs3.Geometry(**vals)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _trajectory(args, scale):
    motion_opts = ("psi_dot_max", "psi_ddot_max", "psi_total", "theta", "z", "dt")
    if args.trajectory is not None:
        given = [f"--{o.replace('_', '-')}" for o in motion_opts if getattr(args, o) is not None]
        if given:
            raise UsageError(f"{', '.join(given)} apply to --preset only, not to --trajectory")
        try:
            return read_trajectory_csv(args.trajectory, length_scale=scale), None
        except TrajectoryFileError as exc:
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


def _peaks(t, m, k, lu):
    rows = []
    for i in range(3):
        rows.append((f"|q{i + 1}_dot|", f"{lu}/s", m.q_a_dot[:, i] * k))
    for i in range(3):
        rows.append((f"|q{i + 1}_ddot|", f"{lu}/s^2", m.q_a_ddot[:, i] * k))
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


def _write_atomically(out: Path, files: dict[str, bytes]) -> None:
    """Write every file to a temporary name first, then rename them all:
    an interrupted run never leaves a half-written result under the final name."""
    out.mkdir(parents=True, exist_ok=True)
    umask = os.umask(0)
    os.umask(umask)
    staged = []
    try:
        for name, data in files.items():
            fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".part")
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
            staged.append((tmp, out / name))
        for tmp, final in staged:
            os.replace(tmp, final)
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.remove(tmp)


def _csv_bytes(traj, m, k) -> bytes:
    g = traj.g * np.array([1.0, 1.0, k])
    cols = [traj.t[:, None], g, m.q * k, m.q_a_dot * k, m.q_a_ddot * k,
            m.twist[:, :3] * k, m.twist[:, 3:], m.acceleration[:, :3] * k, m.acceleration[:, 3:]]
    data = np.hstack(cols) + 0.0  # + 0.0 turns -0.0 into 0.0
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join(f"{v:.17g}" for v in row) for row in data]
    return ("\n".join(lines) + "\n").encode()


def _describe_invalid(traj, valid, geometry, backend) -> str:
    bad = np.flatnonzero(~valid)
    first = int(bad[0])
    try:
        prs3.motion(traj.g[first], traj.g_dot[first], traj.g_ddot[first], geometry=geometry, backend=backend)
        reason = "non-finite result"
    except ValueError as exc:
        reason = str(exc).split(": ", 1)[-1]
    times = ", ".join(f"{traj.t[j]:.6g}" for j in bad[:5]) + (", ..." if len(bad) > 5 else "")
    return (f"{len(bad)} of {len(valid)} samples are invalid (t = {times} s); first at t = "
            f"{traj.t[first]:.6g} s: {reason}")


def simulate(args) -> int:
    scale = 1e-3 if args.length_unit == "mm" else 1.0
    k = 1.0 / scale
    lu = args.length_unit
    geometry = _geometry(args, scale)
    traj, law = _trajectory(args, scale)
    t0 = time.perf_counter()
    res = prs3.motion(traj.g, traj.g_dot, traj.g_ddot, geometry=geometry, backend=args.backend, errors="mask")
    elapsed = time.perf_counter() - t0
    m, valid = res.value, res.valid
    invalid_note = None
    if not valid.all():
        invalid_note = _describe_invalid(traj, valid, geometry, args.backend)
        if not args.allow_invalid:
            raise UsageError(invalid_note + " (nothing written; --allow-invalid writes NaN there)")
    from .verification import ad_reference, compare

    ref = ad_reference(traj.g, traj.g_dot, traj.g_ddot, geometry)
    q_dev = float(np.nanmax(np.abs(m.q - ref["q"]))) if valid.any() else float("nan")
    devs = compare(m, ref)
    peaks = _peaks(traj.t, m, k, lu)

    lines = [f"parakin {__version__}: Sprint Z3 (3-PRS) simulation, backend {args.backend}",
             f"geometry: a = {geometry.a * k:g} {lu}, b = {geometry.b * k:g} {lu}, l3 = {geometry.l3 * k:g} {lu}"]
    if law is not None:
        lines.append(f"motion law (Eqs. 41-44): psi_dot_max = {law.psi_dot_max:.6g} rad/s, psi_ddot_max = "
                     f"{law.psi_ddot_max:.6g} rad/s^2, psi_total = {math.degrees(law.psi_total):g} deg, "
                     f"theta = {math.degrees(law.theta):g} deg, z = {law.z * k:g} {lu}")
        lines.append("phases [s]:   computed   printed in the paper")
        for name in ("T", "t1", "t2", "t3"):
            lines.append(f"  {name:3s}       {getattr(law, name):9.6f}   {PRINTED_TIMES[name]:.4f}")
    else:
        lines.append(f"trajectory: {args.trajectory} ({len(traj.t)} samples)")
        if traj.derivative_error is not None:
            e1, e2 = traj.derivative_error
            lines.append(f"derivatives computed from the samples (5-point weights); conservative error estimate: "
                         f"g_dot {e1:.2g}, g_ddot {e2:.2g} (units of g per s, s^2)")
    lines.append(f"samples: {len(traj.t)}, evaluated in {elapsed * 1e3:.1f} ms")
    if invalid_note:
        lines.append("WARNING: " + invalid_note)
    lines.append("")
    lines.append(f"{'peak':10s} {'value':>12s}  {'unit':8s} {'at t [s]':>9s}")
    for p in peaks:
        lines.append(f"{p['quantity']:10s} {p['peak']:12.6g}  {p['unit']:8s} {p['t']:9.4f}")
    lines.append("")
    lines.append("verification against automatic differentiation of the closed-form IK and pose")
    lines.append(f"{'quantity':10s} {'max |dev|':>12s}  {'unit':8s} {'relative':>9s}")
    unit_scale = {"m/s": k, "m/s^2": k}
    lines.append(f"{'q':10s} {q_dev * k:12.3g}  {lu:8s}")
    for d in devs:
        s_ = unit_scale.get(d.unit, 1.0)
        unit = d.unit.replace("m/", f"{lu}/") if d.unit.startswith("m/") else d.unit
        lines.append(f"{d.name:10s} {d.max_abs * s_:12.3g}  {unit:8s} {d.relative:9.2g}")
    summary = "\n".join(lines) + "\n"

    files = {"trajectory.csv": _csv_bytes(traj, m, k), "summary.txt": summary.encode()}
    info = {
        "geometry_m": geometry.as_tuple(), "length_unit": lu, "backend": args.backend,
        "samples": len(traj.t), "invalid_samples": int((~valid).sum()),
        "phases_s": {n: getattr(law, n) for n in ("T", "t1", "t2", "t3")} if law else None,
        "peaks": peaks,
        "verification": [{"quantity": d.name, "max_abs_SI": d.max_abs, "relative": d.relative} for d in devs],
    }
    files["summary.json"] = (json.dumps(info, indent=1) + "\n").encode()
    if not args.no_plots:
        try:
            from . import plots
        except ImportError:  # pragma: no cover
            raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None
        with tempfile.TemporaryDirectory() as tmp:
            try:
                paths = plots.fig4(traj.t, m, tmp, phases=(law.t1, law.t2, law.t3) if law else None,
                                   length_unit=lu, title="Sprint Z3" if law else str(args.trajectory))
            except ImportError:
                raise UsageError("plots need matplotlib: pip install 'parakin[plot]' (or use --no-plots)") from None
            for p in paths:
                files[p.name] = p.read_bytes()
    _write_atomically(args.out, files)
    sys.stdout.write(summary)
    sys.stdout.write(f"\nwrote {', '.join(sorted(files))} to {args.out}/\n")
    return 0


def info(_args) -> int:
    man = prs3.ev.manifest("prs3")
    print(f"parakin {__version__}; generated with {', '.join(f'{k} {v}' for k, v in man['tools'].items())}")
    print(f"inputs digest sha256:{man['inputs_digest'][:16]}...; C cache: {prs3.ev.cache_dir()}")
    print(f"{'evaluator':28s} {'ops':>6s}  inputs -> outputs")
    for name, sig in man["signatures"].items():
        ins = ", ".join(n for n, _ in sig["inputs"])
        outs = ", ".join(n for n, _ in sig["outputs"])
        print(f"{name:28s} {sig['op_count']:6d}  ({ins}) -> ({outs})")
    return 0


def compile_kernels(_args) -> int:
    t0 = time.perf_counter()
    path = prs3.ev.compile_c()
    print(f"C kernels ready in {time.perf_counter() - t0:.1f} s: {path}")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 with a one-line message on bad options
    try:
        return {"simulate": simulate, "info": info, "compile": compile_kernels}[args.command](args)
    except UsageError as exc:
        print(f"parakin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (CompilerUnavailableError, GeneratedArtifactError) as exc:
        print(f"parakin {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"parakin {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
