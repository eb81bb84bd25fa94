"""``parakin forward``: forward position kinematics, the pose (and motion) from the actuators alone."""

from __future__ import annotations

import numpy as np

from parakin.cli._common import (
    UsageError,
    coordinate_units,
    length_unit_option,
    mechanism_option,
    param_option,
    setup,
)
from parakin.cli._units import per_actuator_si, pose_si, tokens


def add_parser(sub):
    fw = sub.add_parser("forward", help="forward kinematics: the pose (and motion) from the actuators alone")
    mechanism_option(fw)
    fw.add_argument("--q", type=tokens, required=True, metavar="Q1,Q2,...",
                    help="actuator displacements (lengths in --length-unit; angles with their unit, 30deg or "
                         "0.5rad: a bare angle, rad before 0.4, is refused)")
    fw.add_argument("--q-dot", type=tokens, metavar="QD1,QD2,...",
                    help="actuator rates (per s; revolute: 30deg/s, 0.5rad/s, 5rpm): also print the platform's "
                         "twist (Eq. 7)")
    fw.add_argument("--q-ddot", type=tokens, metavar="QDD1,QDD2,...",
                    help="actuator accelerations (per s^2, revolute: deg/s2, rad/s2; needs --q-dot): also print its "
                         "ordinary acceleration (v_dot; w_dot), from the accelerator of Eq. 19")
    fw.add_argument("--g0", type=tokens, metavar="G1,G2,...",
                    help="initial guess (default: home pose; angles with their unit, lengths in --length-unit)")
    length_unit_option(fw)
    param_option(fw, help=None)


# the options of lists that may start with a minus sign ("--q -0.1,0.2,0.3"; see parakin.cli.app)
LIST_OPTIONS = ("--q", "--q-dot", "--q-ddot", "--g0")


def run(args) -> int:
    """parakin forward: the pose, with --q-dot the twist, with --q-ddot the acceleration, on stdout."""
    mech, length, geo = setup(args)
    if len(args.q) != mech.f:
        raise UsageError(f"--q needs {mech.f} values for {mech.name}, got {len(args.q)}")
    if args.q_ddot is not None and args.q_dot is None:
        raise UsageError("--q-ddot needs --q-dot")
    for opt, vals in (("--q-dot", args.q_dot), ("--q-ddot", args.q_ddot)):
        if vals is not None and len(vals) != mech.f:
            raise UsageError(f"{opt} needs {mech.f} values for {mech.name}, got {len(vals)}")
    q, q_dot, q_ddot = (per_actuator_si(mech, vals, opt, per, length) for per, (opt, vals) in enumerate(
        (("--q", args.q), ("--q-dot", args.q_dot), ("--q-ddot", args.q_ddot))))
    g_scale = length.to_si(coordinate_units(mech))
    g0 = None if args.g0 is None else list(pose_si(mech, args.g0, "--g0", length, legacy=True))
    try:
        if args.q_dot is None:
            g, fm = mech.forward_kinematics(q, g0=g0, geometry=geo), None
        else:
            fm = mech.forward_motion(q, q_dot, np.zeros(mech.f) if q_ddot is None else q_ddot, g0=g0, geometry=geo)
            g = fm.g
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    lu = length.name
    for c, v, s in zip(mech.spec.pose.coordinates, g, g_scale, strict=True):
        print(f"{c.name} = {v / s:.12g} {lu if c.unit == 'm' else 'rad'}")
    if fm is not None:
        rows = [("v", fm.twist[:3] / length.scale, f"{lu}/s"), ("w", fm.twist[3:], "rad/s")]
        if args.q_ddot is not None:
            rows += [("v_dot", fm.acceleration[:3] / length.scale, f"{lu}/s^2"),
                     ("w_dot", fm.acceleration[3:], "rad/s^2")]
        for name, vec, unit in rows:
            print(f"{name} = ({', '.join(f'{x:.12g}' for x in vec + 0.0)}) {unit}")
    return 0
