"""Heat maps of workspace maps (needs matplotlib: ``pip install parakin[plot]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from parakin.analysis.workspace import QUANTITIES, STATUS
from parakin.plots.fig4 import save_figure

__all__ = ["slice_heat_maps", "MAX_SLICES"]

MAX_SLICES = 24
"""Most heat maps (slices) in one figure: a readable figure, and drawing takes about 0.4 s each."""

# invalid reasons in fixed colours (the legend), apart from the quantity's colour map
_REASON_COLOURS = {1: "0.82", 2: "#d62728", 3: "#9467bd", 4: "black", 5: "#ff7f0e"}


def _display(values, unit, length_unit):
    """Axis values and label unit for display: angles in degrees, lengths in length_unit."""
    if unit == "rad":
        return np.degrees(values), "deg"
    if unit == "m":
        return values * (1e3 if length_unit == "mm" else 1.0), length_unit
    return values, unit


def _colour_range(shown):
    """``(vmin, vmax)`` of the colour scale: the finite values' range, never empty."""
    finite = shown[np.isfinite(shown)]
    vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if vmax <= vmin:
        vmax = vmin + 1e-9
    return vmin, vmax


def _slices(field):
    """``field`` as (n1, n2, slices), at most :data:`MAX_SLICES` of them."""
    if any(n != 1 for n in field.shape[3:]):
        raise ValueError("slice_heat_maps: coordinates beyond the third must have one value each")
    field = field.reshape(field.shape[:2] + (-1,))
    if field.shape[2] > MAX_SLICES:
        raise ValueError(f"slice_heat_maps: {field.shape[2]} slices, more than the {MAX_SLICES} heat maps one "
                         "figure shows; map fewer values of the third coordinate")
    return field


def slice_heat_maps(wmap, path, *, quantity="condition", title="", length_unit="m", log=True) -> Path:
    """One PNG: ``quantity`` over the first two coordinates at each value of the third.

    Parameters
    ----------
    wmap : WorkspaceMap
        A grid map (``axes``) with at least two coordinates; the third axis
        (if any) holds the slices, further axes must have length 1.
    path : path
        The PNG to write.
    quantity : str
        A quantity of the map, drawn where the status is 0 (log10 colour
        scale if ``log``); every other pose is drawn in the colour of its
        status (legend: the reasons of :data:`parakin.analysis.workspace.STATUS`).

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    if wmap.axes is None or len(wmap.axes) < 2:
        raise ValueError("slice_heat_maps: needs a grid map with at least two coordinates")
    if quantity not in wmap:
        raise ValueError(f"slice_heat_maps: the map has no {quantity!r} (it has {', '.join(wmap)})")
    names = list(wmap.axes)
    units = wmap.attrs["coordinate_units"]
    status, values = _slices(wmap["status"]), _slices(wmap[quantity])
    n_slices = status.shape[2]
    x, xu = _display(wmap.axes[names[0]], units[0], length_unit)
    y, yu = _display(wmap.axes[names[1]], units[1], length_unit)
    ok = status == 0
    shown = np.where(ok, values, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        shown = np.log10(shown) if log else shown
    vmin, vmax = _colour_range(shown)
    cols = min(n_slices, 3)
    rows = -(-n_slices // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(4.6 * cols + 1.2, 3.8 * rows + 0.8), squeeze=False,
                            constrained_layout=True)
    reasons = ListedColormap([_REASON_COLOURS[k] for k in sorted(_REASON_COLOURS)])
    mesh = None
    for k in range(n_slices):
        ax = axs[k // cols][k % cols]
        bad = np.where(ok[:, :, k], np.nan, status[:, :, k].astype(float))
        ax.pcolormesh(x, y, bad.T, cmap=reasons, vmin=0.5, vmax=len(_REASON_COLOURS) + 0.5, shading="nearest")
        mesh = ax.pcolormesh(x, y, shown[:, :, k].T, cmap="viridis", vmin=vmin, vmax=vmax, shading="nearest")
        ax.set_xlabel(f"{names[0]} [{xu}]")
        ax.set_ylabel(f"{names[1]} [{yu}]")
        if len(names) > 2:
            s, su = _display(wmap.axes[names[2]][k:k + 1], units[2], length_unit)
            ax.set_title(f"{names[2]} = {s[0]:.4g} {su}", fontsize=10)
    for k in range(n_slices, rows * cols):
        axs[k // cols][k % cols].axis("off")
    unit = QUANTITIES.get(quantity, ("", ""))[0]
    label = (f"log10 {quantity}" if log else quantity) + (f" [{unit}]" if unit not in ("", "1") else "")
    fig.colorbar(mesh, ax=axs, label=label, shrink=0.9)
    present = sorted(set(np.unique(status)) - {0})
    handles = [Patch(facecolor=_REASON_COLOURS[c], edgecolor="0.4", label=f"{c}: {STATUS[c][0]}"
                     + ("" if c in present else " (none)")) for c in sorted(_REASON_COLOURS)]
    fig.legend(handles=handles, loc="outside lower center", ncol=4 if cols > 1 else 2, fontsize=8,
               title="invalid poses", frameon=False)
    fig.suptitle(title or f"{wmap.attrs['title']}: {quantity}", fontsize=11)
    path = Path(path)
    save_figure(fig, path, 110)
    plt.close(fig)
    return path
