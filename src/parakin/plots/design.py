"""Figures of a dimensional synthesis (needs matplotlib: ``pip install parakin[plot]``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from parakin.plots.fig4 import save_figure

__all__ = ["condition_before_after", "objective_history", "pareto"]


def objective_history(result: Any, out_dir: str | os.PathLike) -> Path:
    """The objective at every IPOPT iteration of every start (the best one thick).

    Parameters
    ----------
    result : parakin.design.DesignResult
        What :func:`parakin.design.synthesize` returned.
    out_dir : path-like
        Folder to write ``design_objective.png`` to.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for run in result.runs:
        ax.plot(run.history, lw=2.5 if run is result.best else 0.8, alpha=1.0 if run is result.best else 0.6)
    ax.set_xlabel("IPOPT iteration")
    ax.set_ylabel("objective")
    ax.set_title(f"design {result.mechanism.name}: {len(result.runs)} starts")
    try:
        return save_figure(fig, Path(out_dir) / "design_objective.png", dpi=120)
    finally:
        plt.close(fig)


def condition_before_after(result: Any, out_dir: str | os.PathLike) -> Path:
    """cond_2 at every task sample for the description's geometry and the optimum, over the
    first two coordinates (colour: cond_2, one scale for both panels).

    Parameters
    ----------
    result : parakin.design.DesignResult
    out_dir : path-like
        Folder to write ``design_condition.png`` to.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mech, g = result.mechanism, result.samples
    values = []
    for e in (result.before, result.after):
        try:
            values.append(np.asarray(mech.conditioning(g, geometry=e.geometry, errors="mask").value, float))
        except ValueError:  # a geometry the description refuses: nothing to draw
            values.append(np.full(len(g), np.nan))
    finite = np.concatenate([v[np.isfinite(v)] for v in values]) if any(np.isfinite(v).any() for v in values) \
        else np.array([1.0, 2.0])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, v, label in zip(axes, values, ("before", "after"), strict=True):
        sc = ax.scatter(g[:, 0], g[:, 1], c=v, s=12, vmin=finite.min(), vmax=finite.max(), cmap="viridis")
        ax.set_xlabel(mech.coordinates[0])
        ax.set_title(f"{label}: worst cond_2 {np.nanmax(v) if np.isfinite(v).any() else np.nan:.4g}")
    axes[0].set_ylabel(mech.coordinates[1])
    fig.colorbar(sc, ax=axes, label="cond_2 (unit-scaled J)")
    try:
        return save_figure(fig, Path(out_dir) / "design_condition.png", dpi=120)
    finally:
        plt.close(fig)


def pareto(front: Any, out_dir: str | os.PathLike) -> Path:
    """The Pareto front of two objectives (:func:`parakin.design.pareto.pareto_front`).

    Parameters
    ----------
    front : parakin.design.pareto.ParetoFront
    out_dir : path-like
        Folder to write ``design_pareto.png`` to.

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(front.f1, front.f2, "o-")
    ax.set_xlabel(front.names[0])
    ax.set_ylabel(front.names[1])
    ax.set_title("Pareto front (epsilon-constraint)")
    try:
        return save_figure(fig, Path(out_dir) / "design_pareto.png", dpi=120)
    finally:
        plt.close(fig)
