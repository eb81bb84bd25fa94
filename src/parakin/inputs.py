"""Validation of the public API's array inputs: the one shape and dtype check.

Every public function of parakin that takes arrays (:mod:`parakin.screws.screw`,
:mod:`parakin.screws.limb`, :mod:`parakin.screws.parallel`, :class:`parakin.mechanism.Mechanism`)
checks them here, so that a bad input gives the same one-line ``ValueError``
everywhere, naming the function, the argument and the expected shape::

    inverse_kinematics: g must have shape (..., 3), got shape (2,)
    inverse_velocity: batch shapes do not broadcast: g (2,), g_dot (4,)

This module is run-time only: ``derive/`` never reads it, so editing a message
here leaves ``generated/`` as it is (the scalar backends that ``derive/`` shares
with the runtime are in :mod:`parakin.formulas.backend`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["as_real_array", "real_array", "row_array", "broadcast_batch", "checked_batch", "flatten", "flat_batch", "output_array"]

_F64 = np.dtype(np.float64)
_SMALL = 32  # arrays of at most this many values are checked for finiteness in plain Python
_MEDIUM = 4096  # up to this many by np.isfinite (above: the sum, which needs no temporary array)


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
        Whether NaN and infinity are refused here (default); False leaves that to the
        caller (the C kernels' status screens it, see :func:`checked_batch`).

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
    if finite:
        _check_finite(arr, name, func)
    return arr


def _check_finite(arr: np.ndarray, name: str, func: str) -> None:
    """``ValueError`` if a float64 array holds a NaN or an infinity."""
    # fast path: a finite sum means every entry is finite (an overflowing sum
    # of finite values only sends us to the exact check); a few values are
    # summed in Python (no ufunc dispatch, no errstate: Python floats do not warn)
    size = arr.size
    if size <= _SMALL:
        total = sum(arr.ravel().tolist())
    elif size <= _MEDIUM:  # (np.errstate costs more than this at these sizes)
        total = 0.0 if np.isfinite(arr).all() else math.inf
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            total = np.add.reduce(arr, axis=None)
    if not math.isfinite(total) and not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValueError(
            f"{func}: {name} contains {bad} NaN or infinite value(s); expected finite reals"
        )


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
        As :func:`as_real_array`.

    Returns
    -------
    ndarray of float64, shape (..., *shape)

    Raises
    ------
    ValueError
        ``{func}: {name} must have shape (..., 3), got shape (2,)``, or any
        refusal of :func:`as_real_array`.
    """
    if type(x) is np.ndarray and x.dtype is _F64:  # the common case: nothing to convert, the same checks
        arr = x
        if finite and (arr.size > _SMALL or not math.isfinite(sum(arr.ravel().tolist()))):  # (inlined: a few values)
            _check_finite(arr, name, func)
    else:
        arr = as_real_array(x, name, func, _expected(shape, batched), finite=finite)
    if batched and arr.shape[arr.ndim - len(shape):] == shape and arr.ndim >= len(shape):
        return arr  # (exact sizes equal: the check below would pass)
    fits = arr.ndim >= len(shape) if batched else arr.ndim == len(shape)
    tail = arr.shape[arr.ndim - len(shape):] if fits else None
    if tail is None or any((s != t) if isinstance(s, int) else (nonempty and t < 1)
                           for s, t in zip(shape, tail, strict=True)):
        raise ValueError(f"{func}: {name} must have shape {_expected(shape, batched)}{hint}, got shape {arr.shape}")
    return arr


def row_array(x: Any, name: str, func: str, width: int, *, hint: str = "",
              like: tuple[int, int] | None = None, like_name: str = "g") -> np.ndarray:
    """``x`` as (n, width) rows with n >= 1; one row (width,) is (1, width).

    Parameters
    ----------
    x : array_like
        The argument as the user passed it.
    name, func : str
        The argument's and the public function's names (for the message).
    width : int
        The size of a row.
    hint : str
        Said after the expected shape in the message (what a row holds).
    like : tuple of int, optional
        The (n, width) shape of ``like_name``: then ``x`` has 1 or n rows.
    like_name : str
        The argument ``like`` is the shape of.

    Returns
    -------
    ndarray of float64, shape (n, width)

    Raises
    ------
    ValueError
        ``{func}: {name} must have shape (n, W) with n >= 1 or (W,){hint}, got shape ...``, or any
        refusal of :func:`as_real_array`.
    """
    shape = f"(n, {width}) with n >= 1 or ({width},)" + ("" if like is None else f" like {like_name} {like}")
    arr = as_real_array(x, name, func, shape)
    rows = arr[None] if arr.ndim == 1 else arr
    if rows.ndim != 2 or rows.shape[1] != width or rows.shape[0] < 1 or (
            like is not None and rows.shape[0] not in (1, like[0])):
        raise ValueError(f"{func}: {name} must have shape {shape}{hint}, got shape {np.shape(x)}")
    return rows


def _expected(shape: tuple[int | str, ...], batched: bool) -> str:
    """The expected shape as messages state it: ``(..., 3)``, ``(3,)``."""
    dims = ", ".join(str(s) for s in shape)
    return f"(..., {dims})" if batched else f"({dims},)" if len(shape) == 1 else f"({dims})"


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
    values = tuple(shapes.values())
    if len(set(values)) == 1:  # the common case: equal batch shapes (np.broadcast_shapes costs ~1.5 us)
        return values[0]
    try:
        return np.broadcast_shapes(*values)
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
        As :func:`checked_batch` (False: NaN and infinity are left to the C kernels' status
        and the caller checks again with True when a status is not 0).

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
    batch, arrays = checked_batch(func, named, finite=finite)
    return batch, flatten(arrays, batch)


def checked_batch(func: str, named: Mapping[str, tuple[Any, int]], *,
                  finite: bool = True) -> tuple[tuple[int, ...], dict[str, np.ndarray]]:
    """The checks of :func:`flat_batch` without the flattening: its first half.

    Parameters
    ----------
    func, named
        As :func:`flat_batch`.
    finite : bool
        Whether to refuse NaN and infinity here (default).  ``Mechanism.evaluate`` on
        backend 'c' passes False for a small batch, whose kernel status screens every input
        value (:mod:`parakin.runtime.c_status`, bit 32: a non-finite input is never returned), and
        calls this again with the default when a status is not 0: the same checks in the
        same order, with the same message, only later.

    Returns
    -------
    batch : tuple of int
        The common batch shape ``(...)``.
    arrays : dict of str to ndarray
        Each argument as a float64 array of shape ``(..., n)`` (its own batch shape,
        which broadcasts to ``batch``; the argument itself when it was one).

    Raises
    ------
    ValueError
        As :func:`flat_batch`."""
    if not finite:
        try:
            return _checked_batch(func, named, False)
        except ValueError:
            _checked_batch(func, named, True)  # the first defect in the usual order (an earlier NaN, say)
            raise
    return _checked_batch(func, named, True)


def _checked_batch(func, named, finite):
    arrays = {}
    batch = None
    same = True
    for name, (value, n) in named.items():
        arr = arrays[name] = real_array(value, name, func, (n,), finite=finite)
        if batch is None:
            batch = arr.shape[:-1]
        elif arr.shape[:-1] != batch:
            same = False
    if same and batch is not None:  # the common case (broadcast_batch costs ~1 us more)
        return batch, arrays
    return broadcast_batch(func, **{k: v.shape[:-1] for k, v in arrays.items()}), arrays


def flatten(arrays: Mapping[str, np.ndarray], batch: tuple[int, ...]) -> dict[str, np.ndarray]:
    """The second half of :func:`flat_batch`: arrays of :func:`checked_batch`, broadcast and flattened.

    Parameters
    ----------
    arrays : mapping of str to ndarray
        The checked arguments, shape ``(..., n)`` each (batch shapes broadcasting to ``batch``).
    batch : tuple of int
        The common batch shape.

    Returns
    -------
    dict of str to ndarray
        Each argument as a C-contiguous float64 array of shape ``(prod(batch), n)``."""
    size = math.prod(batch)
    flat = {}
    for k, v in arrays.items():
        if v.shape[:-1] != batch:
            v = np.broadcast_to(v, batch + (v.shape[-1],))
        flat[k] = np.ascontiguousarray(v.reshape(size, v.shape[-1]))
    return flat


def output_array(func: str, out: Any, shape: tuple[int, ...], inputs: Mapping[str, np.ndarray]) -> np.ndarray:
    """The ``out=`` argument checked: the array the method writes its result into.

    Parameters
    ----------
    func : str
        The public function (for the message).
    out : Any
        What was passed.
    shape : tuple of int
        The result's shape (the batch, then the output's own).
    inputs : mapping of str to ndarray
        The checked inputs: ``out`` must not overlap them (the checks after the kernel read them).

    Returns
    -------
    ndarray
        ``out`` itself.

    Raises
    ------
    ValueError
        ``out`` is not a writeable, C-contiguous float64 ndarray of exactly ``shape``, or it may
        share memory with an input.
    """
    want = f"a writeable C-contiguous float64 ndarray of shape {shape}"
    if not isinstance(out, np.ndarray):
        raise ValueError(f"{func}: out must be {want}, got {type(out).__name__}")
    problem = ("dtype " + str(out.dtype) if out.dtype != _F64 else f"shape {out.shape}" if out.shape != shape
               else "a read-only array" if not out.flags.writeable
               else "a non-contiguous array" if not out.flags.c_contiguous else None)
    if problem is not None:
        raise ValueError(f"{func}: out must be {want}, got {problem}")
    for name, arr in inputs.items():
        if np.may_share_memory(out, arr):
            raise ValueError(f"{func}: out must not share memory with the input {name}; pass a separate array")
    return out

