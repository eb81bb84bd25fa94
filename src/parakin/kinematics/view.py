"""``mech.plot(g)``: a 3D view of any described mechanism at a pose (matplotlib: ``pip install parakin[plot]``).

What is drawn, all from the description evaluated at the pose (base axes, SI):

* each limb as the segments from joint to joint, starting at the base (a slider
  at the base without a point starts where its stroke does: the next joint's
  point minus the actuator displacement along the rail);
* each joint marked by its type (P square, R circle, U diamond, S large
  circle, C triangle) with a short line along each of its axes;
* the platform as the polygon of the limbs' last joints, its origin O' and the
  tool axis (the platform's z axis);
* the joint limits that bind in colour: a limb and its joint in red beyond a
  limit, in orange within 5 % of a limit's range (:meth:`Mechanism.joint_limits`).

:func:`drawing` computes the points (no matplotlib), :func:`draw` makes the
figure and returns its artists (the animation of :mod:`parakin.plots.animate`
moves them with :func:`update`), :class:`ViewMethods` gives :class:`~parakin.mechanism.Mechanism`
its ``plot``.  It sits below the mechanism in the import graph (matplotlib imported on
use, like every figure), so that ``mech.plot`` is a method without an import up a layer.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin import files, inputs
from parakin.kinematics.link_frames import frames

__all__ = ["MARKERS", "NEAR_LIMIT", "Drawing", "drawing", "draw", "update", "ViewMethods"]

MARKERS = {"P": ("s", 7), "R": ("o", 7), "U": ("D", 6), "S": ("o", 10), "C": ("^", 7), "H": ("h", 7)}
"""matplotlib marker and size of each joint type."""

NEAR_LIMIT = 0.05
"""A limit binds (orange) when the margin to it is below this fraction of its range."""

_COLOURS = {"ok": "0.25", "near": "tab:orange", "beyond": "tab:red"}


@dataclass
class Drawing:
    """The points of one view [m, base axes]: per limb its polyline (k, 3) and its joints
    ``(joint index, type, point (3,), axes [(3,), ...])``; the platform polygon (m, 3), O'
    and the tool axis' end (3,); the status of each limb and joint ('ok', 'near', 'beyond')."""

    limbs: list[np.ndarray]
    joints: list[list[tuple]]
    platform: np.ndarray
    origin: np.ndarray
    tool: np.ndarray
    limb_status: list[str]
    joint_status: dict = field(default_factory=dict)


def _status(mech, g, geometry, limits) -> tuple[list[str], dict]:
    """'ok', 'near' or 'beyond' per limb and per (limb index, joint label) from the joint limits."""
    limb_status = ["ok"] * len(mech.spec.limbs)
    joint_status: dict = {}
    if limits is False or not mech.has_joint_limits:
        return limb_status, joint_status
    res = mech.joint_limits(g[None], geometry=geometry, limits=limits, errors="mask")
    ranges = mech.limit_vector("plot", limits, strict=True).reshape(-1, 2)
    order = {"ok": 0, "near": 1, "beyond": 2}
    for name, margin, (lo, hi) in zip(res.names, res.margin[0], ranges, strict=True):
        limb = next(k for k, lb in enumerate(mech.spec.limbs) if name.startswith(lb.name + " "))
        s = "beyond" if margin < 0 else "near" if margin < NEAR_LIMIT * (hi - lo) else "ok"
        joint_status[(limb, name[len(mech.spec.limbs[limb].name) + 1:])] = s
        if order[s] > order[limb_status[limb]]:
            limb_status[limb] = s
    return limb_status, joint_status


def drawing(mech, g, *, geometry: Any = None, limits: Any = None) -> Drawing:
    """The points of a view of ``mech`` at the pose ``g`` (see the module's docstring).

    Parameters
    ----------
    mech : Mechanism
    g : array_like, shape (n_g,)
        The pose [m or rad].
    geometry : None, Parameters or dict, optional
    limits : None, dict, array_like or False, optional
        As :meth:`Mechanism.joint_limits` (False: no colours).

    Returns
    -------
    Drawing

    Raises
    ------
    ValueError
        ``g`` not one pose of n_g finite numbers, or unreachable (one line).
    """
    g = inputs.real_array(g, "g", "plot", (len(mech.coordinates),), batched=False,
                          hint=f" (one pose: {', '.join(mech.coordinates)})").reshape(1, -1)
    q = mech.inverse_kinematics(g, geometry=geometry, limits=False)[0]  # reachable (one-line error otherwise)
    fr = frames(mech, g, geometry)
    R, r = fr["platform"][0][0], fr["platform"][1][0]
    L = mech.characteristic_length(mech.geometry_values("plot", geometry))
    limbs, joints, ends = [], [], []
    act = 0
    for lb, lf in zip(mech.spec.limbs, fr["limbs"], strict=True):
        pts, marks = [], []
        for j, (jspec, (point, axes)) in enumerate(zip(lb.joints, lf["joints"], strict=True)):
            p = point[0] if point is not None else None
            if p is None and j == 0 and jspec.actuated and jspec.type == "P":
                nxt = next((pt for pt, _ in lf["joints"][1:] if pt is not None), None)
                p = nxt[0] - q[act] * axes[0][0] if nxt is not None else None
            if p is not None:
                pts.append(p)
            if p is None and pts:
                p = pts[-1]
            if p is not None:
                marks.append((j, jspec.type, p, [a[0] for a in axes[:2 if jspec.type == "U" else 3]]))
        act += lb.actuated
        if pts and lb.joints[-1].point is not None:
            ends.append(pts[-1])
        limbs.append(np.array(pts).reshape(-1, 3))
        joints.append(marks)
    platform = _polygon(np.array(ends).reshape(-1, 3), r, R)
    limb_status, joint_status = _status(mech, g[0], geometry, limits)
    return Drawing(limbs, joints, platform, r, r + 0.6 * L * R[:, 2], limb_status, joint_status)


def _polygon(points, r, R) -> np.ndarray:
    """The points ordered by their angle about O' in the platform's xy plane (a convex outline)."""
    if len(points) < 3:
        return points
    local = (points - r) @ R
    return points[np.argsort(np.arctan2(local[:, 1], local[:, 0]))]


def _closed(points: np.ndarray) -> np.ndarray:
    return np.vstack([points, points[:1]]) if len(points) else points


def _joint_label(mech, limb, j) -> str:
    jspec = mech.spec.limbs[limb].joints[j]
    return "stroke" if jspec.actuated else jspec.type


def draw(mech, d: Drawing, ax=None, *, title: str = "", axes: bool = True) -> tuple[Any, dict]:
    """Draw ``d`` on a 3D axes (a new figure when ``ax`` is None); ``axes=False`` leaves out
    the panes, ticks and labels (an animation's frames draw in half the time).

    Returns
    -------
    fig : matplotlib.figure.Figure
    artists : dict
        ``'limbs'`` (one Line3D per limb), ``'joints'`` ({(limb, joint index): Line3D}, one
        marker each), ``'axes'`` ({(limb, joint index): [Line3D per axis]}), ``'platform'``
        (Poly3DCollection) and its outline ``'platform_edge'`` (Line3D, closed), ``'origin'``,
        ``'tool'`` (Line3D).
    """
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if ax is None:
        fig = plt.figure(figsize=(5, 5))
        ax = fig.add_subplot(projection="3d")
    fig = ax.figure
    L = float(np.linalg.norm(d.tool - d.origin)) / 0.6
    art: dict = {"limbs": [], "joints": {}, "axes": {}}
    for k, (pts, marks) in enumerate(zip(d.limbs, d.joints, strict=True)):
        colour = _COLOURS[d.limb_status[k]]
        art["limbs"].append(ax.plot(*pts.T, color=colour, lw=2)[0])
        for j, typ, p, dirs in marks:
            status = d.joint_status.get((k, _joint_label(mech, k, j)), "ok")
            marker, size = MARKERS[typ]
            art["joints"][(k, j)] = ax.plot(*np.asarray(p)[:, None], marker=marker, ms=size, ls="",
                                            mfc="white" if typ == "S" else _COLOURS[status],
                                            mec=_COLOURS[status])[0]
            art["axes"][(k, j)] = [ax.plot(*np.stack([p - 0.08 * L * a, p + 0.08 * L * a]).T, color="tab:blue",
                                           lw=0.8)[0] for a in dirs]
    art["platform"] = ax.add_collection3d(Poly3DCollection([d.platform], facecolor="tab:blue", alpha=0.3))
    art["platform_edge"] = ax.plot(*_closed(d.platform).T, color="tab:blue", lw=1)[0]
    art["origin"] = ax.plot(*d.origin[:, None], marker="+", ms=8, color="k", ls="")[0]
    art["tool"] = ax.plot(*np.stack([d.origin, d.tool]).T, color="tab:green", lw=2)[0]
    _frame_axes(ax, d)
    if axes:
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
    else:
        ax.set_axis_off()
        ax.set_box_aspect((1, 1, 1), zoom=1.4)  # no ticks and labels to leave room for
    ax.set_title(title or mech.spec.title, fontsize=9)
    return fig, art


def _frame_axes(ax, d: Drawing, pad: float = 0.1) -> None:
    """Equal scales on the three axes around every drawn point."""
    pts = np.vstack([*d.limbs, d.platform.reshape(-1, 3), d.origin[None], d.tool[None]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, half = (lo + hi) / 2, (hi - lo).max() / 2 * (1 + pad)
    ax.set_xlim(c[0] - half, c[0] + half)
    ax.set_ylim(c[1] - half, c[1] + half)
    ax.set_zlim(c[2] - half, c[2] + half)
    ax.set_box_aspect((1, 1, 1))


def update(mech, art: dict, d: Drawing) -> None:
    """Move the artists of :func:`draw` to the drawing ``d`` of another pose (same mechanism)."""
    for k, (pts, marks) in enumerate(zip(d.limbs, d.joints, strict=True)):
        art["limbs"][k].set_data_3d(*pts.T)
        art["limbs"][k].set_color(_COLOURS[d.limb_status[k]])
        L = float(np.linalg.norm(d.tool - d.origin)) / 0.6
        for j, _typ, p, axes in marks:
            art["joints"][(k, j)].set_data_3d(*np.asarray(p)[:, None])
            for line, a in zip(art["axes"][(k, j)], axes, strict=True):
                line.set_data_3d(*np.stack([p - 0.08 * L * a, p + 0.08 * L * a]).T)
    art["platform"].set_verts([d.platform])
    art["platform_edge"].set_data_3d(*_closed(d.platform).T)
    art["origin"].set_data_3d(*d.origin[:, None])
    art["tool"].set_data_3d(*np.stack([d.origin, d.tool]).T)


def _save(fig, path, dpi: int) -> Path:
    """The figure drawn into memory, then written with :func:`parakin.files.write_bytes` (atomic,
    never through a link; the format by the suffix, PNG without one), as every figure of parakin."""
    path = files.output_path(path, "figure")
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix[1:].lower() or "png", dpi=dpi)
    return files.write_bytes(path, buf.getbuffer(), what="figure")


class ViewMethods:
    """The picture of the mechanism (a part of :class:`~parakin.mechanism.Mechanism`)."""

    def plot(self, g: ArrayLike, *, geometry: Any = None, limits: Any = None, ax: Any = None,
             out: str | Path | None = None, dpi: int = 120) -> tuple[Any, dict]:
        """A 3D view of the mechanism at the pose ``g`` (matplotlib: ``pip install parakin[plot]``).

        The base, each limb as its joint-to-joint segments, the joints marked by type (P
        square, R circle, U diamond, S large circle, C triangle) with their axes, the
        platform, O' and the tool axis; a limb and joint beyond a joint limit in red, within
        5 % of one in orange (:mod:`parakin.kinematics.view`).

        Parameters
        ----------
        g : array_like, shape (n_g,)
            The pose [m or rad].
        geometry : None, Parameters or dict, optional
            The parameters (default the description's).
        limits : None, dict, array_like or False, optional
            As :meth:`joint_limits` (False: no colours).
        ax : mpl_toolkits.mplot3d.Axes3D, optional
            Draw into these axes (default a new figure).
        out : str or Path, optional
            Also write the figure there (format by the suffix; atomically).
        dpi : int
            Pixels per inch of the file.

        Returns
        -------
        fig : matplotlib.figure.Figure
        artists : dict
            ``'limbs'``, ``'joints'``, ``'axes'``, ``'platform'``, ``'origin'``, ``'tool'``
            (:func:`draw`).

        Raises
        ------
        UnreachablePoseError
            The pose is out of reach.
        """
        fig, art = draw(self, drawing(self, g, geometry=geometry, limits=limits), ax)
        if out is not None:
            _save(fig, out, dpi)
        return fig, art
