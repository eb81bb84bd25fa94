"""Figures reproducing the paper's Fig. 4 (needs matplotlib: ``pip install parakin[plot]``)."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from parakin import files

__all__ = ["fig4"]


def save_figure(fig, path, dpi: int) -> Path:
    """The one way a figure reaches a file: drawn into memory, then written with
    :func:`parakin.files.write_bytes` (atomic, never through a symbolic link, no empty path);
    the format from ``path``'s suffix (PNG without one).  Returns ``path``."""
    path = files.output_path(path, "figure")
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix[1:].lower() or "png", dpi=dpi)
    return files.write_bytes(path, buf.getbuffer(), what="figure")


def _mark_phases(ax, phases):
    if not phases:
        return
    t1, t2, t3 = phases
    for t in (t1, t2):
        ax.axvline(t, color="0.5", lw=0.8, ls="--")
    ymin, ymax = ax.get_ylim()
    for x, label in ((t1 / 2, "accelerate"), ((t1 + t2) / 2, "cruise"), ((t2 + t3) / 2, "decelerate")):
        ax.text(x, ymax, label, ha="center", va="bottom", fontsize=7, color="0.35")


def _decimation(t: np.ndarray, phases) -> np.ndarray:
    """Samples to draw: at most ~2 per pixel column of a 1020 px wide figure (the
    curves are smooth at this resolution), and the samples next to each phase end,
    so that the kinks stay sharp.  Returns a boolean mask, shape (n,)."""
    n = t.shape[0]
    stride = max(1, n // 2000)
    keep = np.zeros(n, dtype=bool)
    keep[::stride] = True
    keep[-1] = True
    for tp in (phases or ()):
        i = int(np.searchsorted(t, tp))
        keep[max(i - 1, 0):i + 2] = True
    return keep


def fig4(t: np.ndarray, motion: Any, out_dir: str | os.PathLike, phases: tuple[float, float, float] | None = None,
         length_unit: str = "m", title: str = "", actuator_units: Sequence[str] | None = None) -> list[Path]:
    """Write three PNGs like Fig. 4 of the paper: actuated joints, O' linear,
    platform angular (velocity above, acceleration below), versus time.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    motion : parakin.prs3.Motion
        SI values; lengths are shown in ``length_unit``.
    out_dir : path-like
        Folder to write the PNG files into.
    phases : (t1, t2, t3), optional
        Ends of acceleration, cruise, deceleration, marked on the plots.
    length_unit : {'m', 'mm'}
        Unit the lengths are shown in.
    title : str
        Figure title.
    actuator_units : sequence of str, optional
        Unit of each actuator ('m' or 'rad'; default all 'm').

    Returns
    -------
    list of Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = 1e3 if length_unit == "mm" else 1.0
    out_dir = Path(out_dir)
    f = motion.q_a_dot.shape[1]
    actuator_units = actuator_units or [length_unit] * f
    qk = np.array([k if u == length_unit else 1.0 for u in actuator_units])
    qu = actuator_units[0] if len(set(actuator_units)) == 1 else f"{length_unit} or rad"
    panels = [
        ("fig4a_actuated_joints.png", "Actuated joints",
         [(motion.q_a_dot * qk, [rf"$\dot q_{i + 1}$" for i in range(f)], f"velocity [{qu}/s]"),
          (motion.q_a_ddot * qk, [rf"$\ddot q_{i + 1}$" for i in range(f)], f"acceleration [{qu}/s$^2$]")]),
        ("fig4b_reference_point_linear.png", "Reference point O' (linear)",
         [(motion.twist[:, :3] * k, ["$v_x$", "$v_y$", "$v_z$"], f"velocity [{length_unit}/s]"),
          (motion.acceleration[:, :3] * k, [r"$\dot v_x$", r"$\dot v_y$", r"$\dot v_z$"], f"acceleration [{length_unit}/s$^2$]")]),
        ("fig4c_platform_angular.png", "Platform (angular)",
         [(motion.twist[:, 3:], [r"$\omega_x$", r"$\omega_y$", r"$\omega_z$"], "angular velocity [rad/s]"),
          (motion.acceleration[:, 3:], [r"$\dot\omega_x$", r"$\dot\omega_y$", r"$\dot\omega_z$"], "angular acceleration [rad/s$^2$]")]),
    ]
    keep = _decimation(t, phases)
    t = t[keep]
    panels = [(fname, heading, [(data[keep], labels, ylabel) for data, labels, ylabel in rows])
              for fname, heading, rows in panels]
    written = []
    for fname, heading, rows in panels:
        # a fixed layout (room on the right for the legends): constrained layout re-draws
        # the figure to measure it and took most of the time of `make run`
        fig, axes = plt.subplots(2, 1, figsize=(8.5, 6.0), sharex=True)
        fig.subplots_adjust(left=0.1, right=0.86, top=0.93, bottom=0.09, hspace=0.08)
        for ax, (data, labels, ylabel) in zip(axes, rows, strict=True):
            for j in range(data.shape[1]):
                ax.plot(t, data[:, j], lw=1.1, label=labels[j])
            ax.set_ylabel(ylabel)
            ax.grid(True, lw=0.3)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
            finite = data[np.isfinite(data)]
            if finite.size:
                pad = 0.08 * max(np.ptp(finite), 1e-12)
                ax.set_ylim(finite.min() - pad, finite.max() + 2.5 * pad)
            _mark_phases(ax, phases)
        axes[-1].set_xlabel("time t [s]")
        fig.suptitle(f"{heading}{' - ' + title if title else ''}", fontsize=10)
        path = out_dir / fname
        save_figure(fig, path, 120)
        plt.close(fig)
        written.append(path)
    return written
