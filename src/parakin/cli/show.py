"""``parakin show``: a 3D view of a mechanism at a pose, or an animation along a motion.

``parakin show --mechanism prs3 --pose 30deg,40deg,0.645 --out view.png`` draws the view of
:mod:`parakin.kinematics.view`; ``parakin show --animate head.gif`` animates the
mechanism along the paper's Sprint Z3 motion (a mechanism whose coordinates it does not
move: its default path), or along ``--trajectory FILE.csv``, at ``--fps`` frames per
second (:mod:`parakin.plots.animate`: GIF with Pillow, MP4 with ffmpeg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from parakin.analysis.default_paths import default_path
from parakin.analysis.trajectory import SPRINT_Z3_MOTION
from parakin.cli._common import (
    LengthUnit,
    UsageError,
    finite,
    length_unit_option,
    mechanism_option,
    param_option,
    quiet_option,
    read_trajectory,
    setup,
)
from parakin.cli._units import pose_si, tokens
from parakin.plots.animate import animate, frame_poses

DESCRIPTION = ("--out writes the view at --pose (default the home pose); --animate writes an animation "
               "along --trajectory, or without it along the paper's Sprint Z3 motion (psi, theta, z "
               "mechanisms) or the mechanism's default path, at --fps frames per second (GIF with Pillow, "
               "MP4 with ffmpeg).")


def add_parser(sub):
    p = sub.add_parser("show", help="a 3D view of a mechanism at a pose (--out FILE.png), or an animation along a "
                                    "motion (--animate FILE.gif|.mp4)", description=DESCRIPTION)
    mechanism_option(p)
    p.add_argument("--pose", type=tokens, metavar="G1,G2,...",
                   help="the pose: the mechanism's coordinates, angles with their unit (40deg or 0.7rad; a bare "
                        "angle, rad before 0.4, is refused; 0 needs none), lengths in --length-unit; default its home pose")
    p.add_argument("--out", type=Path, metavar="FILE", help="write the view there (.png, .svg, .pdf)")
    p.add_argument("--animate", type=Path, metavar="FILE.gif|FILE.mp4",
                   help="write an animation along --trajectory (default: the Sprint Z3 motion or the mechanism's "
                        "default path)")
    p.add_argument("--trajectory", type=Path, metavar="FILE.csv", help="the motion to animate (columns t and the "
                                                                        "coordinates, as simulate --trajectory)")
    p.add_argument("--fps", type=finite("positive"), default=20.0, help="frames per second of the animation "
                                                                         "(default 20; one frame per 1/fps s of motion)")
    p.add_argument("--dpi", type=int, default=80, help="pixels per inch of the 5 x 5 inch frames (default 80)")
    param_option(p)
    length_unit_option(p, help="unit of the lengths in --pose, --param and --trajectory")
    quiet_option(p)


def _pose(mech, args, length: LengthUnit) -> np.ndarray:
    if args.pose is None:
        return np.asarray(mech.home_pose)
    return pose_si(mech, args.pose, "--pose", length, legacy=True)


def _frames(mech, args, length: LengthUnit) -> np.ndarray:
    """The poses at the frame times of the motion to animate."""
    try:
        if args.trajectory is not None:
            traj = read_trajectory(mech, args.trajectory, length)
            return frame_poses(traj.t, traj.g, args.fps)[1]
        path = default_path(mech.key)
        if path is not None:
            t = frame_poses(np.array([0.0, path.duration]), np.zeros((2, 1)), args.fps)[0]
            return path.evaluate(t)[0]
        if tuple(mech.coordinates) != ("psi", "theta", "z"):
            raise UsageError(f"{mech.name} has no default motion: give --trajectory FILE.csv with columns "
                             f"t,{','.join(mech.coordinates)}")
        t = frame_poses(np.array([0.0, SPRINT_Z3_MOTION.t3]), np.zeros((2, 1)), args.fps)[0]
        return SPRINT_Z3_MOTION.sample(t=t).g
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def run(args) -> int:
    """parakin show: the view at a pose and/or the animation along a motion."""
    if args.out is None and args.animate is None:
        raise UsageError("nothing to write: give --out FILE.png (the view at --pose) and/or --animate FILE.gif")
    if args.trajectory is not None and args.animate is None:  # (it would be ignored: the view is at --pose)
        raise UsageError("--trajectory is the motion of --animate: give --animate FILE.gif too (--out draws the "
                         "view at --pose)")
    if args.dpi <= 0 or args.dpi > 600:
        raise UsageError(f"--dpi must be in 1..600, got {args.dpi}")
    mech, length, geo = setup(args)
    try:
        if args.out is not None:
            mech.plot(_pose(mech, args, length), geometry=geo, out=args.out, dpi=args.dpi)
            print(f"wrote {args.out}")
        if args.animate is not None:
            g = _frames(mech, args, length)
            animate(mech, g, args.animate, fps=args.fps, geometry=geo, dpi=args.dpi,
                    show=False if args.quiet else None)
            print(f"wrote {args.animate}: {len(g)} frames at {args.fps:g} frames/s ({len(g) / args.fps:.3g} s)")
    except ValueError as exc:
        raise UsageError(" ".join(str(exc).split())) from None
    return 0
