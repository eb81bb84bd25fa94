"""``parakin workspace``: a mechanism's workspace and capability map over its declared box:
workspace.npz, heat maps at slices, summary.txt/json."""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

import numpy as np

from parakin import budget
from parakin.analysis import workspace as wsm
from parakin.analysis.workspace import DEFAULT_CHUNK, QUANTITIES
from parakin.analysis.workspace.run import map_bytes
from parakin.cli._common import (
    LengthUnit,
    UsageError,
    backend_option,
    coordinate_units,
    figures,
    folder_option_type,
    length_unit_option,
    max_memory_option,
    mechanism_option,
    param_option,
    per_actuator,
    quiet_option,
    setup,
    values,
    write_results,
)
from parakin.cli._units import coordinates_si, per_actuator_si, tokens
from parakin.core.declared_workspace import workspace_warnings
from parakin.core.joint_limits import limit_names
from parakin.plots import workspace as workspace_plots
from parakin.runtime import threads as ev_threads

HELP = """\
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


def _counts(text):
    try:
        vals = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of integers") from None
    if not all(v >= 1 for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r}: every count must be at least 1")
    return vals


def _coordinate_range(text):
    """Option type of ``--range NAME=LO,HI``: (name, [LO, HI] as typed, their units converted in :func:`_box`)."""
    name, sep, value = text.partition("=")
    vals = [v.strip() for v in value.split(",")] if sep else []
    if not name.strip() or len(vals) != 2 or not all(vals):
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=LO,HI with LO <= HI")
    return name.strip(), vals, text


def add_parser(sub):
    w = sub.add_parser("workspace", help="workspace and capability map: NPZ, heat maps, summary",
                       description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    mechanism_option(w)
    w.add_argument("--out", type=folder_option_type, default=Path("workspace"), metavar="DIR",
                   help="output folder (default: workspace; never written through a symbolic link, the files renamed into place together)")
    w.add_argument("--resolution", type=_counts, default=[24], metavar="N|N1,N2,...",
                   help="grid cells per coordinate, one for all or one each (default 24)")
    w.add_argument("--quantity", action="append", choices=list(QUANTITIES), metavar="NAME",
                   help=f"a quantity to map (repeatable; default all: {', '.join(QUANTITIES)})")
    w.add_argument("--range", type=_coordinate_range, action="append", default=[], metavar="NAME=LO,HI",
                   help="replace the box's range of a coordinate (in --length-unit; angles in deg unless a unit "
                        "is written, theta=0,0.8rad; repeatable)")
    w.add_argument("--slice", type=tokens, metavar="V1,V2,...",
                   help="values of the third coordinate for the heat maps (in --length-unit; angles in deg unless "
                        "a unit is written; default: 3 in the box)")
    length_unit_option(w, "unit of lengths in options and the summary (default: m; the NPZ is SI)")
    param_option(w)
    w.add_argument("--rate-limit", type=tokens, metavar="C|C1,C2,...",
                   help="actuator rate limits, one for all or one each (sliders' in --length-unit per s, revolute "
                        "actuators' with a unit: 60deg/s, 1rad/s, 10rpm; default 1 m/s or rad/s)")
    w.add_argument("--acceleration-limit", type=tokens, metavar="C|C1,C2,...",
                   help="actuator acceleration limits (per s^2; revolute: 600deg/s2, 10rad/s2; default 1 m/s^2 or "
                        "rad/s^2)")
    w.add_argument("--force-limit", type=values("force-limit"), metavar="F|F1,F2,...",
                   help="actuator force limits [N] (one for all or one each): adds the force-limited "
                        "accelerations with the platform's weight held")
    backend_option(w)
    w.add_argument("--no-joint-limits", action="store_true",
                   help="do not check the description's joint limits (no status 5, no margins)")
    w.add_argument("--no-plots", action="store_true", help="skip the PNG heat maps")
    quiet_option(w)
    max_memory_option(w)


def run(args) -> int:
    """parakin workspace."""
    mech, length, geo = setup(args)
    names = mech.coordinates
    res = args.resolution
    if len(res) not in (1, len(names)):
        raise UsageError(f"--resolution needs one count or {len(names)} ({', '.join(names)}), got {len(res)}")
    quantities = _quantities(mech, args)
    _check_size(mech, args, res, quantities)
    force_limits = per_actuator(mech, args.force_limit, "--force-limit", positive=True)
    kw = dict(quantities=quantities, geometry=geo, backend=args.backend,
              rate_limits=per_actuator_si(mech, args.rate_limit, "--rate-limit", 1, length, positive=True, default=1.0),
              acceleration_limits=per_actuator_si(mech, args.acceleration_limit, "--acceleration-limit", 2, length,
                                                  positive=True, default=1.0),
              force_limits=force_limits, limits=False if args.no_joint_limits else None,
              progress=False if args.quiet else None)  # a bar on a terminal for maps over a second
    box = _box(mech, args, length)
    if args.slice is not None and len(names) >= 3:
        _slice_values(mech, args.slice, length)  # (its units checked now, before the map)
    try:
        axes = wsm.workspace_grid(mech, res[0] if len(res) == 1 else res, box=box)
        wmap = wsm.workspace_map(mech, axes, **kw)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    summary = wsm.summarize(wmap)
    text = wsm.format_summary(wmap, summary, length_unit=length.name)
    hints = _unit_hints(mech, axes, length)
    text += "".join(f"WARNING: {h}\n" for h in hints)
    buf = io.BytesIO()
    wmap.save(buf)
    files = {"workspace.npz": buf.getvalue(), "summary.txt": text.encode()}
    if not args.no_plots and len(names) >= 2:
        try:
            files.update(figures(lambda folder: [_heat_maps(mech, args, length, axes, kw, folder)]))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    write_results(args.out, files, {"mechanism": mech.name, "attrs": wmap.attrs, "summary": summary,
                                    "unit_warnings": hints}, text)
    return 0


def _unit_hints(mech, axes, length: LengthUnit) -> list[str]:
    """simulate's hint for lengths in the wrong unit (:func:`parakin.core.declared_workspace.workspace_warnings`),
    for the grid's extent against the declared box: metres typed with --length-unit mm put every
    pose beyond a joint limit, and say so only here."""
    corners = np.array([[float(np.min(axes[c])) for c in mech.coordinates],
                        [float(np.max(axes[c])) for c in mech.coordinates]])
    notes = workspace_warnings(mech.spec, corners, length.name, length.scale)
    return [n for n in notes if "--length-unit" in n]


# Rows of fields per pose at the command's peak: the map's (see parakin.analysis.workspace.run's
# ROW_COPIES) and the NPZ written into memory; measured: the peak RSS grows by 3.8 rows per pose
# between 0.2 and 0.5 million poses of the 3-PRS with its 10 default quantities.
ROW_COPIES = 5


def _check_size(mech, args, res, quantities) -> None:
    """Refuse, before the grid is made, a map or heat maps that would not fit: the memory budget
    (parakin.budget) for the poses, MAX_SLICES for the heat maps (about 0.4 s of drawing each)."""
    n = math.prod(res) if len(res) > 1 else res[0] ** len(mech.coordinates)
    workers = ev_threads.requested(None, "workspace") if args.backend == "c" else 1
    budget.check(map_bytes(n, quantities, DEFAULT_CHUNK, workers, ROW_COPIES),
                 f"--resolution {','.join(map(str, res))} ({n:.4g} poses, {len(quantities)} quantities)",
                 "lower --resolution, narrow a --range or map fewer --quantity")
    if args.slice is not None and len(args.slice) > workspace_plots.MAX_SLICES and not args.no_plots:
        raise UsageError(f"--slice: {len(args.slice)} values, more than the {workspace_plots.MAX_SLICES} heat maps "
                         "one figure shows; give fewer (or --no-plots)")


def _quantities(mech, args) -> tuple[str, ...]:
    """--quantity, or everything this mechanism and these options allow."""
    if args.quantity:
        return tuple(args.quantity)
    quantities = wsm.KINEMATIC + wsm.CAPABILITY + (("force_hold",) if mech.spec.bodies else ())
    if args.force_limit is not None and mech.spec.bodies:
        quantities += wsm.FORCE[1:]
    if mech.limits and not args.no_joint_limits:
        kinds = {kind == "stroke" for _, _, kind in limit_names(mech.spec)}
        quantities += tuple(q for q in wsm.LIMITS if (q == "stroke_margin") in kinds)
    return quantities


def _slice_values(mech, vals, length: LengthUnit) -> np.ndarray:
    """--slice's values of the third coordinate in SI (lengths in --length-unit, angles in deg unless written)."""
    c, u = mech.coordinates[2], coordinate_units(mech)[2]
    try:
        return coordinates_si([c] * len(vals), [u] * len(vals), vals, length.scale, length.name)
    except ValueError as exc:
        raise UsageError(f"--slice: {exc}") from None


def _box(mech, args, length: LengthUnit) -> dict:
    """--range's coordinate ranges in SI: lengths in --length-unit, angles in deg unless a unit is written."""
    names, box = mech.coordinates, {}
    for name, vals, text in args.range:
        if name not in names:
            raise UsageError(f"--range: {mech.name} has no coordinate {name!r} (coordinates: {', '.join(names)})")
        unit = coordinate_units(mech)[names.index(name)]
        try:
            lo, hi = coordinates_si([name] * 2, [unit] * 2, vals, length.scale, length.name)
        except ValueError as exc:
            raise UsageError(f"--range: {exc}") from None
        if lo > hi:
            raise UsageError(f"--range: {text!r} is not NAME=LO,HI with LO <= HI")
        box[name] = (lo, hi)
    return box


def _heat_maps(mech, args, length: LengthUnit, axes, kw, folder: Path) -> Path:
    """The heat maps of the condition number (or the first quantity) over the first two coordinates,
    at --slice values of the third (default: its ends and middle) and the middle of the others."""
    names = mech.coordinates
    quantities = kw["quantities"]
    shown = "condition" if "condition" in quantities else quantities[0]
    slice_axes = {c: axes[c] for c in names[:2]}
    for k, c in enumerate(names[2:]):
        lo, hi = float(axes[c].min()), float(axes[c].max())
        if k == 0 and args.slice is not None:
            vals = _slice_values(mech, args.slice, length)
        else:
            vals = np.array([lo + (hi - lo) * t for t in ((0.0, 0.5, 1.0) if k == 0 else (0.5,))])
        slice_axes[c] = vals
    smap = wsm.workspace_map(mech, slice_axes, **{**kw, "quantities": (shown,)})
    return workspace_plots.slice_heat_maps(smap, folder / f"slices_{shown}.png", quantity=shown,
                                           length_unit=length.name, log=shown in ("condition",),
                                           title=f"{mech.spec.title}: {shown}")
