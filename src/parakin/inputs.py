"""Validation of the public API's array inputs: the one shape and dtype check.

Every public function of parakin that takes arrays (:mod:`parakin.screw`,
:mod:`parakin.limb`, :mod:`parakin.parallel`, :class:`parakin.mechanism.Mechanism`)
checks them here, so that a bad input gives the same one-line ``ValueError``
everywhere, naming the function, the argument and the expected shape::

    inverse_kinematics: g must have shape (..., 3), got shape (2,)
    inverse_velocity: batch shapes do not broadcast: g (2,), g_dot (4,)

This module is run-time only: ``derive/`` never reads it, so editing a message
here leaves ``generated/`` as it is (the scalar backends that ``derive/`` shares
with the runtime are in :mod:`parakin._backend`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["as_real_array", "real_array", "broadcast_batch", "flat_batch"]


def as_real_array(x: Any, name: str, func: str, expected: str, *, finite: bool = True) -> np.ndarray:
    """``x`` as a float64 array (any shape), or a ``ValueError`` naming ``name``.

    Integers are converted; booleans, complex numbers, strings, objects, NaN
    and infinity are refused (a NaN that propagates silently is worse than an
    error), and so are NumPy masked arrays (their mask would be lost) and
    extended-precision values beyond the float64 range (refused before the
    cast, which would warn and give infinity).

    Parameters
    ----------
    x : array_like
        The argument as the user passed it.
    name, func : str
        The argument's and the public function's names (for the message).
    expected : str
        The expected shape as the message states it, e.g. ``"(..., 3)"``.
    finite : bool
        Whether to refuse NaN and infinity here (default).  False: the caller
        checks them later (backend 'c' screens every input in its kernel's
        status and then calls this again with ``finite=True`` for the message).

    Returns
    -------
    ndarray of float64
        ``x`` itself when it already is one (no copy).

    Raises
    ------
    ValueError
        Not an array of finite real numbers."""
    if isinstance(x, np.ma.MaskedArray):  # np.asarray would drop the mask and use the hidden values
        raise ValueError(
            f"{func}: {name} is a numpy masked array, whose mask parakin would ignore: pass a plain array "
            f"of shape {expected} (np.ma.filled(x, value), or without the masked samples)"
        )
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged nested lists and the like
        raise ValueError(f"{func}: {name} must be an array of shape {expected}: {exc}") from None
    if arr.dtype.kind in "iu":
        arr = arr.astype(float)
    elif arr.dtype.kind == "f":
        if arr.dtype.itemsize > 8:  # longdouble: finite values beyond the float64 range
            with np.errstate(over="ignore", invalid="ignore"):
                big = np.isfinite(arr) & (np.abs(arr) > np.finfo(np.float64).max)
            if big.any():
                raise ValueError(
                    f"{func}: {name} has {int(big.sum())} value(s) beyond the float64 range "
                    f"(|x| > 1.8e308, e.g. {np.format_float_scientific(arr[big].flat[0], precision=2, unique=False)}); "
                    "parakin computes in float64"
                )
        arr = arr.astype(float, copy=False)
    else:
        raise ValueError(
            f"{func}: {name} must hold real numbers (shape {expected}), got dtype {arr.dtype}"
        )
    if not finite:
        return arr
    # fast path: a finite sum means every entry is finite (an overflowing sum
    # of finite values only sends us to the exact check)
    with np.errstate(over="ignore", invalid="ignore"):
        total = np.sum(arr)
    if not math.isfinite(total) and not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValueError(
            f"{func}: {name} contains {bad} NaN or infinite value(s); expected finite reals"
        )
    return arr


def real_array(x: Any, name: str, func: str, shape: tuple[int | str, ...], *, nonempty: bool = False,
               hint: str = "", batched: bool = True, finite: bool = True) -> np.ndarray:
    """``x`` as a float64 array with any batch shape in front of ``shape``.

    Parameters
    ----------
    x : array_like
        The argument as the user passed it.
    name, func : str
        The argument's and the public function's names (for the message).
    shape : tuple of int or str
        The trailing axes: an int is an exact size, a str (``"n"``) any size.
    nonempty : bool
        Axes given by a str must have at least one entry.
    hint : str
        Said after the expected shape in the message (what the axes hold).
    batched : bool
        Whether batch axes may come first (default); False: exactly ``shape``.
    finite : bool
        As for :func:`as_real_array`.

    Returns
    -------
    ndarray of float64, shape (..., *shape)

    Raises
    ------
    ValueError
        ``{func}: {name} must have shape (..., 3), got shape (2,)``, or any
        refusal of :func:`as_real_array`.
    """
    dims = ", ".join(str(s) for s in shape)
    expected = f"(..., {dims})" if batched else f"({dims},)" if len(shape) == 1 else f"({dims})"
    arr = as_real_array(x, name, func, expected, finite=finite)
    fits = arr.ndim >= len(shape) if batched else arr.ndim == len(shape)
    tail = arr.shape[arr.ndim - len(shape):] if fits else None
    if tail is None or any((s != t) if isinstance(s, int) else (nonempty and t < 1)
                           for s, t in zip(shape, tail, strict=True)):
        raise ValueError(f"{func}: {name} must have shape {expected}{hint}, got shape {arr.shape}")
    return arr


def broadcast_batch(func: str, **shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The common batch shape of named arguments, or a ``ValueError`` naming them.

    Parameters
    ----------
    func : str
        The public function's name (for the message).
    **shapes : tuple of int
        Each argument's batch shape (its shape without the trailing axes).

    Returns
    -------
    tuple of int
        The broadcast batch shape.

    Raises
    ------
    ValueError
        ``{func}: batch shapes do not broadcast: g (2,), g_dot (4,)``."""
    try:
        return np.broadcast_shapes(*shapes.values())
    except ValueError:
        desc = ", ".join(f"{k} {v}" for k, v in shapes.items())
        raise ValueError(f"{func}: batch shapes do not broadcast: {desc}") from None


def flat_batch(func: str, named: Mapping[str, tuple[Any, int]], *,
               finite: bool = True) -> tuple[tuple[int, ...], dict[str, np.ndarray]]:
    """Checked vector arguments, broadcast to their common batch and flattened.

    Parameters
    ----------
    func : str
        The public function's name (for messages).
    named : mapping of str to (array_like, int)
        Each argument's value and its number of components n.
    finite : bool
        As for :func:`as_real_array`.

    Returns
    -------
    batch : tuple of int
        The common batch shape ``(...)``.
    flat : dict of str to ndarray
        Each argument as a C-contiguous float64 array of shape ``(prod(batch), n)``,
        the layout the generated evaluators take.

    Raises
    ------
    ValueError
        A bad value or shape (:func:`real_array`), or batch shapes that do not broadcast."""
    arrays = {name: real_array(value, name, func, (n,), finite=finite) for name, (value, n) in named.items()}
    batch = broadcast_batch(func, **{k: v.shape[:-1] for k, v in arrays.items()})
    size = math.prod(batch)
    flat = {k: np.ascontiguousarray(np.broadcast_to(v, batch + (v.shape[-1],)).reshape(size, v.shape[-1]))
            for k, v in arrays.items()}
    return batch, flat
