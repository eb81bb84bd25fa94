"""``parakin stiffness``: the platform's stiffness at a pose, its principal values, the tool-tip
deflection under a cutting force, the natural frequencies and modes."""

from __future__ import annotations

import argparse
import json

import numpy as np

from parakin.cli._common import (
    UsageError,
    coordinate_units,
    length_unit_option,
    mechanism_option,
    param_option,
    setup,
    values,
)
from parakin.cli._units import has_unit, pose_si, tokens
from parakin.stiffness.methods import check_load

HELP = """\
The elastostatic model (parakin.stiffness): each limb a serial chain of
Euler-Bernoulli beams and its drive spring, the passive joints free; K at O'
on base axes maps the platform's small displacement (dr [m]; dphi [rad]) to the
wrench (f [N]; m [N m]) that holds it.  The compliance values of the built-ins
are ILLUSTRATIVE (Sprint Z3: solid steel rods of radius 20 mm, drives of
1e8 N/m); give yours with --compliance FILE.toml (see parakin.stiffness.compliance).

Printed: K (SI); the principal stiffnesses at the tool point against a force
(N/m) and a couple (N m/rad) with their directions (base axes); the stiffness
along and across the tool axis; with --tool-force the tool point's deflection;
the natural frequencies (Hz) of the platform on the elastic limbs and, with
--modes, the mode shapes.  --json: the same as one JSON object on stdout.
"""

SPRINT_Z3_TOOL_POINT = (0.0, 0.0, 0.200)  # m, platform axes: on the spindle axis, 200 mm from O'


def add_parser(sub):
    p = sub.add_parser("stiffness", help="stiffness, tool-tip deflection and natural frequencies at a pose",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    mechanism_option(p)
    p.add_argument("--preset", choices=["sprint-z3"], help="the Sprint Z3 (the 3-PRS, --mechanism prs3)")
    p.add_argument("--pose", type=tokens, required=True, metavar="G1,G2,...",
                   help="the pose coordinates (3-PRS: PSI,THETA,Z): angles in deg unless a unit is written "
                        "(-30,40deg,645 or -0.52rad,0.7rad,645), lengths in --length-unit")
    p.add_argument("--angle-unit", choices=["deg", "rad"], default="deg",
                   help="unit of the angles of --pose written without one (default deg, the rule of every command)")
    length_unit_option(p, "unit of lengths in options and output (default: m)")
    param_option(p)
    p.add_argument("--compliance", metavar="FILE.toml", help="compliance overrides (actuator, actuators, beams, bearings)")
    p.add_argument("--inertia", metavar="FILE.toml", help="inertia overrides ([bodies.<name>] tables)")
    p.add_argument("--tool-force", type=values("tool-force"), metavar="FX,FY,FZ",
                   help="force [N] on the tool at --tool-point (the negative of the cutting force on the part)")
    p.add_argument("--force-axes", "--tool-force-axes", choices=["tool", "base"], default="tool",
                   help="axes of --tool-force and of the deflection: the tool's (the platform's; z along the "
                        "spindle, default) or the base's")
    p.add_argument("--tool-point", type=values("tool-point"), metavar="X,Y,Z",
                   help="platform point, platform axes from O', in --length-unit (default: the Sprint Z3's tool "
                        "tip 200 mm from O' on the spindle axis; O' for other mechanisms)")
    p.add_argument("--limbs", action="store_true",
                   help="frequencies with the limbs' bodies reflected to the platform (default: massless limbs)")
    p.add_argument("--modes", action="store_true", help="also print the mode shapes")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout instead of the text")


LIST_OPTIONS = ("--pose", "--tool-force", "--tool-point")


def _pose(mech, args, length) -> np.ndarray:
    vals = args.pose
    if args.angle_unit == "rad":  # (the angles written without a unit, and only those: the lengths stay bare)
        units = coordinate_units(mech)
        vals = [v + "rad" if k < len(units) and units[k] == "rad" and not has_unit(v) else v
                for k, v in enumerate(vals)]
    return pose_si(mech, vals, "--pose", length)


def _vector3(vals, opt):
    if vals is None:
        return None
    if len(vals) != 3:
        raise UsageError(f"{opt} needs 3 values, got {len(vals)}")
    return np.array(vals, dtype=float)


def _results(mech, g, geo, args, length) -> dict:
    """Every number the command prints, SI, as plain lists (for --json and the text)."""
    if mech.spec.platform is None and (args.limbs or args.modes or args.inertia is not None):
        raise UsageError(f"{mech.name} declares no [platform] inertia: no natural frequencies or modes "
                         "(leave out --limbs, --modes and --inertia, or declare the bodies)")
    point = _vector3(args.tool_point, "--tool-point")
    point = point * length.scale if point is not None else (
        np.array(SPRINT_Z3_TOOL_POINT) if mech.key == "prs3" else np.zeros(3))
    check_load("parakin stiffness: --tool-point", None, point)
    opts = {"compliance": args.compliance, "geometry": geo}
    K = mech.stiffness(g, **opts)
    _, R = mech.pose(g, geometry=geo)
    d = R @ point
    A = np.eye(6)
    A[:3, 3:] = -np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
    C = A @ np.linalg.inv(K) @ A.T  # the compliance at the tool point (twists moved there)
    out = {"mechanism": mech.name, "pose": g.tolist(), "tool_point_m": point.tolist(), "K": K.tolist()}
    for key, block in (("translational", C[:3, :3]), ("rotational", C[3:, 3:])):
        lam, vec = np.linalg.eigh(block)
        out[f"principal_{key}"] = {"stiffness": (1.0 / lam[::-1]).tolist(), "directions": vec[:, ::-1].T.tolist()}
    out.update({k: float(v) for k, v in mech.stiffness_measures(g, point=point, **opts).items()})
    if args.tool_force is not None:
        f = _vector3(args.tool_force, "--tool-force")
        check_load("parakin stiffness: --tool-force", np.r_[f, 0, 0, 0])
        dx = mech.deflection(g, np.r_[f, 0, 0, 0], point=point, axes=args.force_axes, **opts)
        out["deflection"] = {"axes": args.force_axes, "force_N": f.tolist(), "dr_m": dx[:3].tolist(),
                             "dphi_rad": dx[3:].tolist()}
    if mech.spec.platform is not None:
        freq, modes = mech.natural_frequencies(g, inertia=args.inertia, limbs=args.limbs, modes=True, **opts)
        out["frequencies_Hz"] = freq.tolist()
        out["limbs"] = bool(args.limbs)
        if args.modes:
            out["modes"] = modes.T.tolist()
    return out


def run(args) -> int:
    """parakin stiffness: the numbers at one pose on stdout."""
    if args.preset == "sprint-z3":
        if args.mechanism not in ("prs3", "sprint-z3"):
            raise UsageError("--preset sprint-z3 is the 3-PRS: leave out --mechanism")
        args.mechanism = "prs3"
    mech, length, geo = setup(args)
    g = _pose(mech, args, length)
    try:
        out = _results(mech, g, geo, args, length)
    except ValueError as exc:
        raise UsageError(" ".join(str(exc).split())) from None
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    _print(out, length)
    return 0


def _fmt(v) -> str:
    return ", ".join(f"{x:.6g}" for x in v)


def _print(out: dict, length) -> None:
    lu, k = length.name, length.k
    print(f"{out['mechanism']}: stiffness at O' on base axes, (dr [m]; dphi [rad]) -> (f [N]; m [N m])")
    for row in out["K"]:
        print("  [" + " ".join(f"{x:12.5g}" for x in row) + "]")
    tp = np.array(out["tool_point_m"]) * k
    print(f"at the tool point ({_fmt(tp)}) {lu}, platform axes from O':")
    for key, unit in (("translational", "N/m"), ("rotational", "N m/rad")):
        p = out[f"principal_{key}"]
        print(f"  principal {key} stiffnesses [{unit}] and directions (base axes):")
        for s, d in zip(p["stiffness"], p["directions"], strict=True):
            print(f"    {s:12.5g}  along ({_fmt(d)})")
    print(f"  along the tool axis {out['tool_axial']:.5g} N/m; across it at least {out['tool_lateral']:.5g} N/m")
    if "deflection" in out:
        dfl = out["deflection"]
        print(f"deflection under the tool force ({_fmt(dfl['force_N'])}) N on {dfl['axes']} axes:")
        print(f"  dr = ({_fmt(np.array(dfl['dr_m']) * k)}) {lu}; dphi = ({_fmt(dfl['dphi_rad'])}) rad")
    if "frequencies_Hz" in out:
        what = "with the limbs' inertia" if out["limbs"] else "massless limbs"
        print(f"natural frequencies (platform on the elastic limbs, {what}) [Hz]: {_fmt(out['frequencies_Hz'])}")
    for i, mode in enumerate(out.get("modes", [])):
        print(f"  mode {i + 1} (dr [m/sqrt(kg)]; dphi): ({_fmt(mode)})")
