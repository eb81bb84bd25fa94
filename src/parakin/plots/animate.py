"""Animations of a mechanism along a motion (matplotlib's writers: Pillow for GIF, ffmpeg for MP4).

:func:`frame_poses` samples a motion (a trajectory, a retimed motion, a simulation: times
and poses) at a stated frame rate; :func:`animate` draws the view of
:mod:`parakin.kinematics.view` once and moves its artists frame by frame, with a progress
bar, and writes the file atomically through :mod:`parakin.files`.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from parakin import budget, files, inputs, progress
from parakin.kinematics.view import draw, drawing, update

__all__ = ["MAX_FRAMES", "frame_poses", "animate"]

MAX_FRAMES = 10_000
"""The most frames :func:`animate` draws (about 8 minutes at 20 frames/s)."""

_FILE_LIMIT = 2**31  # bytes of an animation read back from matplotlib's temporary file


def frame_poses(t, g, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The poses at the frame times ``t[0], t[0] + 1/fps, ...`` (linear interpolation).

    Parameters
    ----------
    t : array_like, shape (n,)
        Increasing times of the motion [s].
    g : array_like, shape (n, n_g)
        Its poses [m or rad].
    fps : float
        Frames per second (positive).

    Returns
    -------
    t_frames : ndarray, shape (k,)
    g_frames : ndarray, shape (k, n_g)

    Raises
    ------
    ValueError
        Times that are not one increasing axis of finite numbers, poses that are not one row per
        time of finite numbers, a frame rate that is not positive, or more than :data:`MAX_FRAMES`
        frames (each in one line naming the argument).
    """
    func = "frame_poses"
    t = inputs.real_array(t, "t", func, ("n",), batched=False, nonempty=True, hint=" (the times [s], at least one)")
    g = inputs.real_array(g, "g", func, ("n", "n_g"), batched=False, nonempty=True, hint=" (one pose per time)")
    if len(g) != len(t):
        raise ValueError(f"{func}: g must have one pose per time: {len(t)} times, {len(g)} poses")
    if len(t) > 1 and not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ValueError(f"{func}: t must increase, but t[{k + 1}] = {t[k + 1]:g} s follows t[{k}] = {t[k]:g} s")
    _check_fps(fps, func)
    n = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
    if n > MAX_FRAMES:
        raise ValueError(f"{n} frames ({t[-1] - t[0]:.3g} s at {fps:g} frames/s) exceed {MAX_FRAMES}; "
                         "lower the frame rate")
    tf = t[0] + np.arange(n) / fps
    return tf, np.column_stack([np.interp(tf, t, g[:, k]) for k in range(g.shape[1])])


def _check_fps(fps: Any, func: str) -> None:
    if isinstance(fps, bool) or not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ValueError(f"{func}: the frame rate must be a positive number of frames per second, got {fps!r}")


def _writer(path: Path, fps: float):
    from matplotlib import animation

    suffix = path.suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    if suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg") or shutil.which("ffmpeg") is None:
            raise ValueError(f"{path}: an MP4 needs ffmpeg, which is not installed (on PATH); write a .gif instead")
        return animation.FFMpegWriter(fps=fps)
    raise ValueError(f"{path}: an animation is a .gif or an .mp4 file, not {suffix or 'a file without suffix'}")


def animate(mech, g_frames, out: str | Path, *, fps: float = 20.0, geometry: Any = None, limits: Any = None,
            title: str = "", dpi: int = 80, show: bool | None = None) -> Path:
    """Write an animation of ``mech`` through the poses ``g_frames`` at ``fps`` frames per second.

    Parameters
    ----------
    mech : Mechanism
    g_frames : array_like, shape (k, n_g)
        One pose per frame (:func:`frame_poses`).
    out : str or Path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg); replaced atomically.
    fps : float
        Frames per second of the file.
    geometry, limits
        As :meth:`Mechanism.plot` (the limits that bind in colour, frame by frame).
    title : str
        The figure's title (default the mechanism's).
    dpi : int
        Pixels per inch of the 5 x 5 inch frames.
    show : bool or None
        The progress bar (:func:`parakin.progress.bar`).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValueError
        Poses that are not (k, n_g) finite numbers with k >= 1, another suffix, MP4 without
        ffmpeg, a frame rate that is not positive.
    MemoryBudgetError
        The frames (held in memory by the GIF writer) would exceed the memory budget.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g_frames = inputs.real_array(g_frames, "g_frames", "animate", ("n", len(mech.coordinates)), batched=False,
                                 nonempty=True, hint=f" (one pose of {', '.join(mech.coordinates)} per frame, at least one)")
    _check_fps(fps, "animate")
    out = files.output_path(out, "animation")
    writer = _writer(out, fps)
    k = g_frames.shape[0]
    # Pillow's writer keeps every frame: RGBA of 5 x 5 inches at dpi, twice (its copy and the quantized one)
    budget.check(k * (5 * dpi) ** 2 * 4 * 2, f"the animation's {k} frames at {dpi} dpi", "lower the frame rate or dpi")
    fig, art = draw(mech, drawing(mech, g_frames[0], geometry=geometry, limits=limits), title=title, axes=False)
    bar = progress.bar(k, f"animate {mech.name}", unit="frames", show=show)
    try:
        with tempfile.TemporaryDirectory(prefix="parakin-animate-") as tmp:
            part = Path(tmp) / f"animation{out.suffix.lower()}"
            with writer.saving(fig, str(part), dpi):
                for gk in g_frames:
                    update(mech, art, drawing(mech, gk, geometry=geometry, limits=limits))
                    writer.grab_frame()
                    bar.update(1)
            files.write_bytes(out, files.read_bytes(part, limit=_FILE_LIMIT, what="animation"), what="animation")
    finally:
        bar.close()
        plt.close(fig)
    return out
