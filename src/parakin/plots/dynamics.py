"""Figures of ``parakin simulate``'s dynamics: actuator forces and powers along the
trajectory, and each motor's torque-speed operating points (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from parakin.plots.fig4 import _decimation, _mark_phases, save_figure

__all__ = ["forces_powers", "torque_speed", "FORCES_PNG", "TORQUE_SPEED_PNG"]

FORCES_PNG = "dynamics_forces_powers.png"
TORQUE_SPEED_PNG = "motor_torque_speed.png"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def forces_powers(t, force, power, out_dir, phases=None, title="", force_unit="N") -> Path:
    """Actuator forces (above) and powers (below) versus time.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    force, power : ndarray, shape (n, f)
        Actuator forces [N, or N m for revolute actuators] and powers [W].
    phases : (t1, t2, t3), optional
        Ends of acceleration, cruise, deceleration, marked on the plots.

    Returns
    -------
    Path
        The file written (``dynamics_forces_powers.png`` in ``out_dir``).
    """
    plt = _plt()
    # the layout of fig4 (fixed, room on the right for the legends; constrained layout
    # re-draws the figure to measure it: 0.7 s of CPU for this figure alone)
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 6.0), sharex=True)
    fig.subplots_adjust(left=0.1, right=0.86, top=0.93, bottom=0.09, hspace=0.08)
    keep = _decimation(np.asarray(t), phases)
    t, force, power = np.asarray(t)[keep], np.asarray(force)[keep], np.asarray(power)[keep]
    f = force.shape[1]
    for ax, data, sym, ylabel in ((axes[0], force, "f", f"actuator force [{force_unit}]"),
                                  (axes[1], power, "p", "actuator power [W]")):
        for j in range(f):
            ax.plot(t, data[:, j], lw=1.1, label=f"${sym}_{j + 1}$")
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
        _mark_phases(ax, phases)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(f"Actuator forces and powers{' - ' + title if title else ''}", fontsize=10)
    path = Path(out_dir) / FORCES_PNG
    save_figure(fig, path, 120)
    plt.close(fig)
    return path


def torque_speed(torque, rpm, out_dir, rms=None, title="") -> Path:
    """Each motor's operating points in the torque-speed plane (the picture a motor
    catalogue's characteristic is read against), with every point of the trajectory.

    Parameters
    ----------
    torque : ndarray, shape (n, f)
        Motor torques [N m].
    rpm : ndarray, shape (n, f)
        Motor speeds [rev/min].
    rms : ndarray, shape (f,), optional
        RMS torque of each motor over the cycle [N m], drawn as a dotted line.

    Returns
    -------
    Path
        The file written (``motor_torque_speed.png`` in ``out_dir``).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.0, 5.5))
    fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.1)  # fixed: see forces_powers
    for j in range(torque.shape[1]):
        ax.plot(rpm[:, j], torque[:, j], ".", ms=1.5, label=f"motor {j + 1}")
        if rms is not None and np.isfinite(rms[j]):
            ax.axhline(rms[j], color=f"C{j}", lw=0.6, ls=":")
    ax.axhline(0, color="0.4", lw=0.6)
    ax.axvline(0, color="0.4", lw=0.6)
    ax.set_xlabel("motor speed n [rpm]")
    ax.set_ylabel("motor torque [N m]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, markerscale=6, frameon=False, title="dotted: RMS torque" if rms is not None else None,
              title_fontsize=7)
    fig.suptitle(f"Motor operating points{' - ' + title if title else ''}", fontsize=10)
    path = Path(out_dir) / TORQUE_SPEED_PNG
    save_figure(fig, path, 120)
    plt.close(fig)
    return path
