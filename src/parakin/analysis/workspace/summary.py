"""A text summary of a map: volume fractions by status and condition number, and the
worst-case capability with the pose where it occurs."""

from __future__ import annotations

import math

import numpy as np

from parakin.analysis.workspace.fields import (
    CAPABILITY,
    FORCE,
    JOINT_LIMIT,
    LIMITS,
    OVERFLOW,
    QUANTITIES,
    REACHABLE,
    STATUS,
    STIFFNESS,
    UNREACHABLE,
)
from parakin.analysis.workspace.map import WorkspaceMap


def _weights(wmap) -> np.ndarray:
    """Volume of the box each sample stands for (cells between midpoints), normalized to 1."""
    if wmap.axes is None:
        w = np.ones(wmap.shape)
    else:
        w = np.ones(())
        for ax in wmap.axes.values():
            if len(ax) == 1:
                width = np.ones(1)
            else:
                mid = (ax[1:] + ax[:-1]) / 2
                edges = np.concatenate([[ax[0] - (mid[0] - ax[0])], mid, [ax[-1] + (ax[-1] - mid[-1])]])
                width = np.abs(np.diff(edges))
            w = np.multiply.outer(w, width)
    return w / w.sum() if w.sum() > 0 else w


def summarize(wmap: WorkspaceMap, thresholds=(10.0, 100.0)) -> dict:
    """Fractions of the box by status, by condition number and the worst-case capability.

    Returns
    -------
    dict
        ``samples``; ``status`` (name -> {count, fraction}); ``reachable_fraction``
        (every limb reaches within the joint limits, singular or not) and
        ``regular_fraction`` (status 0); ``limits`` (limit name -> {count,
        fraction} of the poses whose status 5 it decides);
        ``condition_below`` (threshold -> volume fraction of the box with status 0
        and a smaller condition number) and ``condition_percentiles`` (over
        status 0); per capability figure and limit margin its ``worst`` value
        over status 0 and the pose there.  Fractions are volume fractions of a grid's box (samples
        weighted by their cells), else of the samples.
    """
    if "geometries" in wmap.attrs:
        raise ValueError("summarize: a geometry sweep; summarize wmap.geometry(i)")
    st = wmap["status"]
    w = _weights(wmap)
    out = {"samples": int(st.size), "status": {}}
    for code, (name, _) in STATUS.items():
        sel = st == code
        out["status"][name] = {"code": code, "count": int(sel.sum()), "fraction": float(w[sel].sum())}
    ok = st == REACHABLE
    out["reachable_fraction"] = float(w[(st != UNREACHABLE) & (st != OVERFLOW) & (st != JOINT_LIMIT)].sum())
    names_lim = wmap.attrs.get("limit_names") or []
    if names_lim and "joint" in wmap:
        at_limit = st == JOINT_LIMIT
        out["limits"] = {name: {"count": int((at_limit & (wmap["joint"] == k + 1)).sum()),
                                "fraction": float(w[at_limit & (wmap["joint"] == k + 1)].sum())}
                         for k, name in enumerate(names_lim)}
    out["regular_fraction"] = float(w[ok].sum())
    if "condition" in wmap:
        c = wmap["condition"]
        out["condition_below"] = {str(t): float(w[ok & (c < t)].sum()) for t in thresholds}
        if ok.any():
            out["condition_percentiles"] = {str(p): float(np.percentile(c[ok], p)) for p in (0, 50, 90, 99, 100)}
    names = wmap.attrs["coordinates"]
    for q in CAPABILITY + FORCE + LIMITS + STIFFNESS:
        if q in wmap and ok.any() and np.isfinite(wmap[q][ok]).any():
            # the worst pose; force_hold's worst is its largest value
            v = np.where(ok & np.isfinite(wmap[q]), -wmap[q] if q == "force_hold" else wmap[q], np.inf)
            k = np.unravel_index(int(np.argmin(v)), v.shape)
            pose = ([float(wmap.axes[c][i]) for c, i in zip(names, k)] if wmap.axes is not None
                    else wmap.g[k[0]].tolist() if wmap.g is not None else None)
            out[q] = {"worst": float(wmap[q][k]), "unit": wmap.attrs.get("units", {}).get(q, QUANTITIES[q][0]),
                      "at": dict(zip(names, pose)) if pose is not None else None}
    return out


def _shown(value, unit, length_unit):
    """A value in SI as displayed: lengths (and their rates) in length_unit."""
    if length_unit == "mm" and (unit == "m" or unit.startswith("m/")):
        return value * 1e3, "mm" + unit[1:]
    return value, unit


def _coord_shown(value, unit, length_unit):
    """A coordinate value as displayed: angles in deg, lengths in length_unit."""
    if abs(value) < 1e-12:  # a cell centre at 0 up to the grid's rounding (-2.5e-14 deg reads as noise)
        value = 0.0
    if unit == "rad":
        return math.degrees(value), "deg"
    return _shown(value, unit, length_unit)


def geometry_line(attrs: dict, length_unit: str = "m") -> str:
    """``geometry: a = 250 mm, alpha = 0.261799 rad (15 deg)``: a map's parameters, lengths in
    ``length_unit``, angles in rad and deg (``attrs["geometry_units"]``; absent in maps of
    parakin 0.3, whose parameters are lengths)."""
    units = attrs.get("geometry_units", {})
    return "geometry: " + ", ".join(
        f"{k} = {v:g} rad ({math.degrees(v):g} deg)" if units.get(k) == "rad"
        else f"{k} = {_shown(v, 'm', length_unit)[0]:g} {length_unit}" for k, v in attrs["geometry"].items())


def format_summary(wmap: WorkspaceMap, summary: dict, *, length_unit: str = "m") -> str:
    """The text of :func:`summarize` for people (``parakin workspace``'s summary.txt)."""
    at = wmap.attrs
    names, units = at["coordinates"], at["coordinate_units"]
    lines = [f"workspace map: {at['title']}, backend {at['backend']}, singularity_tol {at['singularity_tol']:g}"]
    lines.append(geometry_line(at, length_unit))
    if wmap.axes is not None:
        parts = []
        for c, u in zip(names, units):
            ax = wmap.axes[c]
            lo, u_ = _coord_shown(float(ax.min()), u, length_unit)
            hi, _ = _coord_shown(float(ax.max()), u, length_unit)
            parts.append(f"{c} {lo:.6g}..{hi:.6g} {u_} ({len(ax)})")
        lines.append(f"grid: {' x '.join(parts)} = {summary['samples']} poses")
    else:
        lines.append(f"samples: {summary['samples']} poses")
    lu = at["limit_units"]
    lines.append("actuator limits: rates " + ", ".join(
        f"{_shown(v, u[0], length_unit)[0]:g} {_shown(v, u[0], length_unit)[1]}" for v, u in zip(at["rate_limits"], lu))
        + "; accelerations " + ", ".join(
        f"{_shown(v, u[1], length_unit)[0]:g} {_shown(v, u[1], length_unit)[1]}"
        for v, u in zip(at["acceleration_limits"], lu)))
    if at.get("force_limits"):
        lines.append("force limits: " + ", ".join(f"{v:g} N" for v in at["force_limits"])
                     + f"; gravity {at['gravity']} m/s^2" + (f"; tool wrench {at['wrench']} (N; N m at O')"
                                                            if at.get("wrench") else ""))
    lines.append("")
    lines.append(f"{'status':32s} {'poses':>9s}  {'fraction':>8s}   reason")
    for code, (name, reason) in STATUS.items():
        s = summary["status"][name]
        lines.append(f"{code} {name:30s} {s['count']:9d}  {s['fraction']:8.4f}   {reason}")
    crossed = [(name, s) for name, s in (summary.get("limits") or {}).items() if s["count"]]
    if crossed:
        lines.append("")
        lines.append("status 5 by the limit crossed by the most")
        lines += [f"  {name:30s} {s['count']:9d}  {s['fraction']:8.4f}" for name, s in crossed]
    lines.append("")
    lines.append(f"reachable fraction of the box (every limb reaches within its limits): "
                 f"{summary['reachable_fraction']:.4f}")
    lines.append(f"regular fraction (status 0): {summary['regular_fraction']:.4f}")
    if "condition_below" in summary:
        for t, frac in summary["condition_below"].items():
            lines.append(f"fraction with condition number < {float(t):g}: {frac:.4f}")
    if "condition_percentiles" in summary:
        p = summary["condition_percentiles"]
        lines.append(f"condition number over the regular poses: min {p['0']:.4g}, median {p['50']:.4g}, "
                     f"90% {p['90']:.4g}, 99% {p['99']:.4g}, max {p['100']:.4g}")
    margins = [q for q in LIMITS if q in summary]
    if margins:
        lines.append("")
        lines.append("smallest joint-limit margins over the regular poses")
        for q in margins:
            s = summary[q]
            v, u = _shown(s["worst"], s["unit"], length_unit)
            lines.append(f"  {q:31s} {v:12.6g} {u:9s}")
    for title, group in (("worst-case capability over the regular poses (worst direction, per the limits above)",
                          CAPABILITY + FORCE),
                         ("smallest stiffness over the regular poses (weakest direction at O', the description's "
                          "compliance)", STIFFNESS)):
        cap = [q for q in group if q in summary]
        if not cap:
            continue
        lines.append("")
        lines.append(title)
        for q in cap:
            s = summary[q]
            v, u = _shown(s["worst"], s["unit"], length_unit)
            where = ""
            if s["at"]:
                where = "  at " + ", ".join(
                    "{} = {:.4g} {}".format(c, *_coord_shown(s["at"][c], cu, length_unit))
                    for c, cu in zip(names, units))
            lines.append(f"  {q:31s} {v:12.6g} {u:9s}{where}")
    return "\n".join(lines) + "\n"
