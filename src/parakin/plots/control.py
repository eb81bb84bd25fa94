"""Figures of a controlled motion (needs matplotlib: ``pip install parakin[plot]``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from parakin.plots.fig4 import save_figure

__all__ = ["tracking_error", "forces"]

_STRIDE_MAX = 4000  # points drawn per curve at most (the curves are smooth at this width)


def _every(n: int) -> slice:
    return slice(None, None, max(1, n // _STRIDE_MAX))


def tracking_error(sim: Any, out_dir: str | os.PathLike, title: str = "", length_scale: float = 1.0,
                   length_unit: str = "m", actuator_units: tuple[str, ...] = ("m", "m", "m")) -> Path:
    """The actuators' tracking errors and the tool tip's, against time: ``control_tracking_error.png``.

    Parameters
    ----------
    sim : parakin.control.simulation.Simulation
        The simulated motion.
    out_dir : path-like
        The folder written to.
    title : str
        Figure title.
    length_scale, length_unit : float, str
        Lengths drawn as ``value * length_scale`` in ``length_unit`` (1000, 'mm').
    actuator_units : tuple of str
        Per actuator 'm' or 'rad' (a slider's error is a length, a revolute's an angle).

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = _every(len(sim.t))
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 5.4), sharex=True, constrained_layout=True)
    err = sim.q_ref - sim.q
    for j in range(err.shape[1]):
        k = length_scale if actuator_units[j] == "m" else 1.0
        unit = length_unit if actuator_units[j] == "m" else "rad"
        axes[0].plot(sim.t[s], err[s, j] * k, lw=1.0, label=f"actuator {j + 1} [{unit}]")
    axes[0].set_ylabel("q_ref - q")
    axes[0].legend(fontsize=8, loc="best")
    tip = np.linalg.norm(sim.tool - sim.tool_ref, axis=1) * length_scale
    axes[1].plot(sim.t[s], tip[s], lw=1.0, color="k")
    axes[1].set_ylabel(f"|tool tip error| [{length_unit}]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, lw=0.3)
    fig.suptitle(title or "tracking error")
    path = save_figure(fig, Path(out_dir) / "control_tracking_error.png", 110)
    plt.close(fig)
    return path


def forces(sim: Any, out_dir: str | os.PathLike, title: str = "", limit: np.ndarray | None = None) -> Path:
    """The commanded and applied actuator forces and the saturations: ``control_forces.png``.

    Parameters
    ----------
    sim : parakin.control.simulation.Simulation
        The simulated motion.
    out_dir : path-like
        The folder written to.
    title : str
        Figure title.
    limit : ndarray, shape (f,), optional
        The force limits drawn (finite ones) [N or N m].

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = _every(len(sim.t))
    fig, ax = plt.subplots(figsize=(8.5, 3.6), constrained_layout=True)
    for j in range(sim.force.shape[1]):
        (line,) = ax.plot(sim.t[s], sim.force[s, j], lw=1.1, label=f"actuator {j + 1}")
        sat = sim.saturated[:, j]
        if sat.any():
            ax.plot(sim.t[sat], sim.command[sat, j], ".", ms=2, color=line.get_color(), alpha=0.5)
        if limit is not None and np.isfinite(limit[j]):
            ax.axhline(limit[j], color=line.get_color(), lw=0.7, ls="--")
            ax.axhline(-limit[j], color=line.get_color(), lw=0.7, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N or N m]")
    ax.legend(fontsize=8, loc="best")
    ax.grid(True, lw=0.3)
    ax.set_title(title or "actuator forces (dots: saturated commands; dashed: limits)", fontsize=10)
    path = save_figure(fig, Path(out_dir) / "control_forces.png", 110)
    plt.close(fig)
    return path
