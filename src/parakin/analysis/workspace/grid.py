"""The grid of a map: a regular box over the description's ``[workspace]`` ranges, or the
axes, samples or dask array given, as the samples ``(n, n_g)`` that the blocks evaluate."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from parakin import budget
from parakin.inputs import as_real_array
from parakin.mechanism import Mechanism, get


def _mechanism(mechanism) -> Mechanism:
    return mechanism if isinstance(mechanism, Mechanism) else get(mechanism)


def workspace_grid(mechanism, resolution=21, *, box=None, centers=True) -> dict[str, np.ndarray]:
    """Axes of a regular grid over the description's ``[workspace]`` box.

    Parameters
    ----------
    mechanism : Mechanism or str
    resolution : int or sequence of int
        Points per coordinate (one for all, or one each).
    box : mapping of name -> (low, high), optional
        Overrides (some of) the description's box [m, rad].
    centers : bool
        True (default): the centres of ``resolution`` equal cells, so that
        every sample stands for the same volume (fractions of the box are
        volume fractions); False: ``resolution`` points from low to high.

    Returns
    -------
    dict of name -> ndarray, shape (resolution_i,)
    """
    mech = _mechanism(mechanism)
    names = mech.coordinates
    ranges = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    if box is not None:
        unknown = set(box) - set(names)
        if unknown:
            raise ValueError(f"workspace_grid: {mech.name} has no coordinate(s) {sorted(unknown)} "
                             f"(coordinates: {', '.join(names)})")
        ranges.update({k: tuple(v) for k, v in box.items()})
    missing = [c for c in names if c not in ranges]
    if missing:
        raise ValueError(f"workspace_grid: {mech.name}'s description has no [workspace] range for "
                         f"{', '.join(missing)}: give box={{name: (low, high)}} or explicit axes")
    res = [resolution] * len(names) if np.ndim(resolution) == 0 else list(resolution)
    if len(res) != len(names) or not all(isinstance(r, (int, np.integer)) and not isinstance(r, bool) and r >= 1
                                         for r in res):
        raise ValueError(f"workspace_grid: resolution must be a positive integer or {len(names)} of them, "
                         f"got {resolution!r}")
    # the axes and their temporaries (np.arange, the scaled copy): 3 values of 8 bytes per point
    budget.check(24.0 * sum(float(r) for r in res), f"workspace_grid: resolution {tuple(int(r) for r in res)} "
                 f"({sum(float(r) for r in res):.3g} axis points)", "lower the resolution")
    axes = {}
    for c, r in zip(names, res):
        lo, hi = (float(x) for x in ranges[c])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"workspace_grid: range of {c} must be finite with low <= high, got {ranges[c]}")
        if centers:
            axes[c] = lo + (np.arange(r) + 0.5) * (hi - lo) / r
        else:
            axes[c] = np.linspace(lo, hi, r)
    return axes


def _parse_grid(mech, grid, resolution):
    """(axes or None, samples (n, n_g) array or dask array, shape)."""
    names = mech.coordinates
    ng = len(names)
    if grid is None:
        grid = workspace_grid(mech, resolution)
    if _is_dask(grid):
        if grid.ndim != 2 or grid.shape[1] != ng:
            raise ValueError(f"workspace_map: a dask grid needs the shape (n, {ng}), got {grid.shape}")
        return None, grid.astype(float).rechunk({1: -1}), (grid.shape[0],)
    if isinstance(grid, Mapping):
        unknown = set(grid) - set(names)
        if unknown or len(grid) != ng:
            raise ValueError(f"workspace_map: grid axes must be given for exactly {', '.join(names)}, "
                             f"got {', '.join(map(str, grid))}")
        axes = {}
        for c in names:
            ax = as_real_array(grid[c], f"grid[{c!r}]", "workspace_map", "(m,)")
            if ax.ndim != 1 or ax.size == 0:
                raise ValueError(f"workspace_map: grid[{c!r}] must be a non-empty 1-D array, got shape {ax.shape}")
            axes[c] = ax
        return axes, _TensorGrid(list(axes.values())), tuple(len(a) for a in axes.values())
    g = as_real_array(grid, "grid", "workspace_map", f"(n, {ng})")
    if g.ndim != 2 or g.shape[1] != ng:
        raise ValueError(f"workspace_map: grid samples need the shape (n, {ng}) ({', '.join(names)}), "
                         f"got shape {g.shape}")
    return None, np.ascontiguousarray(g), (g.shape[0],)


class _TensorGrid:
    """The samples (n, n_g) of a tensor grid, made chunk by chunk when sliced: the same values as
    ``np.stack([m.ravel() for m in np.meshgrid(*axes, indexing='ij')], -1)[start:stop]`` without
    storing that array (8 n_g bytes per pose, and its first touch, for a map of 1e7 poses)."""

    def __init__(self, axes):
        self.axes = axes
        self.shape = tuple(len(a) for a in axes)

    def __len__(self) -> int:
        return math.prod(self.shape)

    def __getitem__(self, key):
        start, stop, step = key.indices(len(self))
        if step != 1:
            raise ValueError("a tensor grid is sliced in order")
        index = np.unravel_index(np.arange(start, stop), self.shape)
        return np.stack([ax[i] for ax, i in zip(self.axes, index, strict=True)], axis=-1)


def _is_dask(x) -> bool:
    return type(x).__module__.startswith("dask.") and hasattr(x, "map_blocks")
