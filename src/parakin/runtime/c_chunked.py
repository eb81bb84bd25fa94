"""A generated C kernel over a large batch: in chunks across threads, with the per-sample status.

Calls the chunk and finish functions of :mod:`parakin.runtime.c_blocked_status`
(compiled into each evaluator's library next to its kernel): the batch is cut
by :func:`parakin.runtime.threads.chunk_bounds` at multiples of the evaluator's
block size, each chunk is one C call (ctypes releases the GIL, so chunks run
in parallel), and the batch's accuracy threshold is applied once all chunks
are done.  Outputs and status are bit-identical to one call over the whole
batch, whatever the number of threads.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from parakin.runtime import artifacts, c_build, c_status
from parakin.runtime import c_blocked_status as bs
from parakin.runtime import threads as batch_threads
from parakin.runtime.memo import loaded

__all__ = ["evaluate"]

_P = ctypes.c_void_p


@loaded
def _functions(mechanism: str, name: str):
    """The chunk and finish functions of evaluator ``name`` (argument types set)."""
    lib = c_build.c_library(mechanism, name).lib
    prefix = f"parakin_{artifacts.stem(mechanism)}_"
    sig = artifacts.signature(name, mechanism)
    ins, outs = len(sig["inputs"]), len(sig["outputs"])
    chunk = getattr(lib, bs.chunk_symbol(prefix, name))
    chunk.restype = ctypes.c_long
    chunk.argtypes = ([ctypes.c_long] * 3 + [_P] * (ins + outs)
                      + [ctypes.c_double, ctypes.c_double, ctypes.c_int] + [_P] * 5)  # ..., scratch, check_limits
    finish = getattr(lib, bs.finish_symbol(prefix, name))
    finish.restype = ctypes.c_long
    finish.argtypes = ([ctypes.c_long] * 2 + [_P] * outs + [ctypes.c_double] * 3 + [ctypes.c_int] + [_P] * 2)
    return chunk, finish


def evaluate(name: str, inputs: dict, geometry, n: int, mechanism: str, threads: int, tol: float = 0.0,
             screen: float = 0.0, length: float = 1.0, accuracy: bool = False,
             limits: np.ndarray | None = None, preset: dict | None = None) -> tuple[dict, int, np.ndarray]:
    """Evaluator ``name`` on ``n >= 1`` samples on backend 'c', chunks on up to ``threads`` threads.

    Parameters
    ----------
    name, inputs, geometry, n, mechanism
        As :func:`parakin.runtime.evaluators.evaluate`.
    threads : int
        Threads at most (:func:`parakin.runtime.threads.requested`).
    tol, screen, length, accuracy
        The status's options (:func:`parakin.runtime.evaluators.evaluate_status`).
    limits : ndarray or None
        The limit kernel's ``limits`` vector: bit 64 decided block by block in the chunks' calls
        (None: no limit check).
    preset : dict, optional
        Output arrays to write in place (:func:`parakin.runtime.c_build.c_args`).

    Returns
    -------
    outputs : dict
        Output name -> ``(n,) + shape`` array.
    bad : int
        Samples with a non-zero status.
    status : ndarray of uint8, shape (n,)
        The per-sample status bits of :mod:`parakin.runtime.c_status`.
    """
    sig = artifacts.signature(name, mechanism)
    block = bs.block_size(sig)
    chunk_fn, finish_fn = _functions(mechanism, name)
    args, _keep, outs = c_build.c_args(mechanism, name, inputs, geometry, n, preset)
    sizes = [(p in c_status.SHARED or p == "geometry", math.prod(s)) for p, s in sig["inputs"]]
    sizes += [(False, math.prod(s)) for _, s in sig["outputs"]]
    per_out = sum(math.prod(s) for _, s in sig["outputs"])
    status = np.empty(n, dtype=np.uint8)
    minkey = np.empty(max(1, n // block))
    bounds = batch_threads.chunk_bounds(n, threads, block)
    rates = np.empty((len(bounds) - 1, 2))
    lim = None if limits is None else limits.ctypes.data

    def task(c: int) -> int:
        s, e = bounds[c], bounds[c + 1]
        ptrs = [a if shared else a + 8 * k * s for a, (shared, k) in zip(args, sizes, strict=True)]
        scratch = np.empty((2 * block + bs.OVERLAP) * per_out) if e < n else np.empty(1)
        return chunk_fn(e - s, n - e, block, *ptrs, tol, screen, int(accuracy), status.ctypes.data + s,
                        minkey.ctypes.data + 8 * (s // block), rates.ctypes.data + 16 * c, scratch.ctypes.data, lim)

    bad = sum(batch_threads.run([lambda c=c: task(c) for c in range(len(bounds) - 1)], threads))
    v, a = (float(x) for x in rates.max(axis=0))  # the batch's largest |rate|, |acceleration| (exact maxima)
    bad += finish_fn(n, block, *args[len(sig["inputs"]):], v, a, length, int(accuracy), minkey.ctypes.data,
                     status.ctypes.data)
    return outs, bad, status
