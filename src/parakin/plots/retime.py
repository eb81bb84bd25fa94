"""Figures of a time-optimal retiming (needs matplotlib: ``pip install parakin[plot]``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from parakin.plots.fig4 import save_figure

__all__ = ["limit_fractions", "phase_plane"]


def limit_fractions(result: Any, out_dir: str | os.PathLike, title: str = "") -> Path:
    """Each actuator's rate, acceleration (jerk, force) as a fraction of its limit along s.

    Parameters
    ----------
    result : parakin.analysis.retime.RetimeResult
        What :func:`parakin.analysis.retime.retime` returned.
    out_dir : path-like
        Folder to write ``retime_limits.png`` to.
    title : str
        Figure title.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [(result.q_dot_ratio, r"$|\dot q_i|$ / $\dot q_{i,max}$", "rate"),
            (result.q_ddot_ratio, r"$|\ddot q_i|$ / $\ddot q_{i,max}$", "acceleration")]
    if getattr(result, "q_dddot_ratio", None) is not None:  # a jerk-limited result
        rows.append((result.q_dddot_ratio, r"$|\dddot q_i|$ / $\dddot q_{i,max}$", "jerk"))
    if getattr(result, "force_rate_ratio", None) is not None:
        rows.append((result.force_rate_ratio, r"$|\dot f_i|$ / $\dot f_{i,max}$", "force rate"))
    if getattr(result, "motor_torque_rate_ratio", None) is not None:
        rows.append((result.motor_torque_rate_ratio, r"$|\dot \tau_i|$ / $\dot \tau_{i,max}$", "torque rate"))
    if result.force_ratio is not None:
        rows.append((result.force_ratio, r"$|f_i|$ / $f_{i,max}$", "force"))
    fig, axes = plt.subplots(len(rows), 1, figsize=(8.5, 2.4 * len(rows) + 0.6), sharex=True,
                             constrained_layout=True)
    for ax, (data, ylabel, _) in zip(np.atleast_1d(axes), rows, strict=True):
        for j in range(data.shape[1]):
            ax.plot(result.s, data[:, j], lw=1.1, label=f"actuator {j + 1}")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_ylim(0, 1.08)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    np.atleast_1d(axes)[-1].set_xlabel("path parameter s")
    fig.suptitle(f"Fraction of each limit along the path (duration {result.duration:.6g} s)"
                 f"{' - ' + title if title else ''}", fontsize=10)
    path = Path(out_dir) / "retime_limits.png"
    save_figure(fig, path, 120)
    plt.close(fig)
    return path


def phase_plane(result: Any, out_dir: str | os.PathLike, title: str = "") -> Path:
    """The phase plane (s, s_dot): maximum-velocity curve, controllable limit and the solution.

    Parameters
    ----------
    result : RetimeResult
        What :func:`parakin.analysis.retime.retime` returned.
    out_dir : path-like
        Folder to write ``retime_phase_plane.png`` into.
    title : str
        Figure title.

    Returns
    -------
    Path
        The written file.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4.2), constrained_layout=True)
    ax.plot(result.s, result.s_dot_max, color="0.45", lw=1.2, label="maximum-velocity curve (every limit)")
    ax.plot(result.s, result.s_dot_controllable, color="tab:orange", lw=0.9, ls="--",
            label="controllable (can still stop at s = 1)", zorder=3)
    ax.plot(result.s, result.s_dot, color="tab:blue", lw=1.6, label="time-optimal solution")
    finite = result.s_dot_max[np.isfinite(result.s_dot_max)]
    top = max(result.s_dot.max() * 1.6, 1e-12)
    ax.set_ylim(0, min(top, finite.max() * 1.05) if finite.size else top)
    ax.set_xlabel("path parameter s")
    ax.set_ylabel(r"$\dot s$ [1/s]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="lower center", fontsize=8, frameon=False)
    fig.suptitle(f"Phase plane{' - ' + title if title else ''}", fontsize=10)
    path = Path(out_dir) / "retime_phase_plane.png"
    save_figure(fig, path, 120)
    plt.close(fig)
    return path
