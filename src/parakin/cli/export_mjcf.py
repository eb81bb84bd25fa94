"""``parakin export-mjcf``: a MuJoCo model (MJCF) of a mechanism (:mod:`parakin.export.mjcf`)."""

from __future__ import annotations

from pathlib import Path

from parakin.cli._common import (
    UsageError,
    length_unit_option,
    mechanism_option,
    param_option,
    setup,
)
from parakin.cli._units import pose_si, tokens
from parakin.export.mjcf import write_mjcf


def _xml_path(text: str) -> Path:
    if not text.strip():
        raise UsageError("--out is empty; give the .xml file to write")
    return Path(text)


def add_parser(sub):
    p = sub.add_parser("export-mjcf", help="write a MuJoCo model (MJCF) of a mechanism: limbs as chains of bodies "
                                           "with the description's inertia, loops closed by equality constraints")
    mechanism_option(p)
    p.add_argument("--out", required=True, metavar="FILE.xml",
                   help="the MJCF file (replaced atomically; a symbolic link there is refused)")
    p.add_argument("--pose", type=tokens, metavar="G1,G2,...",
                   help="the reference pose the model is written at (MuJoCo's qpos0): the mechanism's coordinates "
                        "(angles with their unit, 40deg or 0.7rad: bare, rad before 0.4, is refused; lengths in "
                        "--length-unit); default its home pose")
    p.add_argument("--inertia", type=Path, metavar="FILE.toml", help="inertia overrides (as simulate --inertia)")
    param_option(p)
    length_unit_option(p, help="unit of the lengths in --param and --pose (the file is in SI: m, kg, s)")


def run(args) -> int:
    """parakin export-mjcf: the MuJoCo model of one mechanism at its home pose (or --pose)."""
    mech, length, geo = setup(args)
    g_ref = None
    if args.pose is not None:
        g_ref = pose_si(mech, args.pose, "--pose", length, legacy=True)
    try:
        model = write_mjcf(mech, _xml_path(args.out), geometry=geo, inertia=args.inertia, g_ref=g_ref)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    n_joints = len(model.joints) - 1
    print(f"wrote {args.out}: {mech.spec.title}, a free platform, {n_joints} limb joints, "
          f"{len(model.actuators)} motors; load it with mujoco.MjModel.from_xml_path")
    return 0
