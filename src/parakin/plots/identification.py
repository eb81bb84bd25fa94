"""Figure of ``parakin identify``: measured against predicted actuator forces (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from parakin.plots.fig4 import save_figure

__all__ = ["fit", "FIT_PNG"]

FIT_PNG = "identify_fit.png"
_MAX_POINTS = 4000  # samples drawn per curve (a long record is decimated evenly)


def fit(t, measured, predicted, out_dir, force_units=None, title="") -> Path:
    """Measured and predicted force of each actuator versus time, with the residual.

    Parameters
    ----------
    t : ndarray, shape (n,)
        [s].
    measured, predicted : ndarray, shape (n, f)
        [N or N m].
    force_units : sequence of str, optional
        Per actuator ('N' or 'N m').

    Returns
    -------
    Path
        ``identify_fit.png`` in ``out_dir``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, measured, predicted = np.asarray(t), np.asarray(measured), np.asarray(predicted)
    step = max(1, len(t) // _MAX_POINTS)
    t, measured, predicted = t[::step], measured[::step], predicted[::step]
    f = measured.shape[1]
    units = list(force_units or ["N"] * f)
    fig, axes = plt.subplots(f, 1, figsize=(8.5, 1.9 * f + 1.0), sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.1, right=0.86, top=0.93, bottom=0.08, hspace=0.12)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t, measured[:, j], lw=0.8, color="0.6", label="measured")
        ax.plot(t, predicted[:, j], lw=1.0, color="C0", label="predicted")
        ax.plot(t, measured[:, j] - predicted[:, j], lw=0.6, color="C3", label="residual")
        ax.set_ylabel(f"$f_{j + 1}$ [{units[j]}]")
        ax.grid(True, lw=0.3)
        if j == 0:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("time t [s]")
    fig.suptitle(f"Identified model against the data{' - ' + title if title else ''}", fontsize=10)
    path = Path(out_dir) / FIT_PNG
    save_figure(fig, path, 110)
    plt.close(fig)
    return path
