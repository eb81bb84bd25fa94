"""The condition number of the unit-scaled J on backend 'c': one call of the generated
kernel ``generated/<name>/<name>_condition.c`` (compiled with the ``jacobian`` kernel).

The kernel scales J as :mod:`parakin.kinematics.conditioning` does and computes its 2-norm
condition number by one-sided Jacobi, 8 samples in lockstep; it returns one status
byte per sample (codes below).  This module only passes arrays; validation and the
LAPACK fallback for status 4 are :func:`parakin.kinematics.conditioning.conditioning`'s.
"""

from __future__ import annotations

import ctypes

import numpy as np

from parakin.errors import GeneratedArtifactError
from parakin.runtime import artifacts, c_build, c_sources
from parakin.runtime import threads as batch_threads
from parakin.runtime.memo import loaded

# the kernel's status codes (derive/condition_c.py STATUS_DOC)
REGULAR, SINGULAR, UNREACHABLE, OVERFLOW, UNDECIDED = 0, 1, 2, 3, 4

_D = ctypes.c_void_p
_LOCKSTEP = 8  # samples per lockstep block of the kernel (derive/condition_c.py)


@loaded
def _kernel(mechanism: str):
    lib = c_build.c_library(mechanism, c_sources.CONDITION).lib
    try:
        fn = getattr(lib, f"parakin_{artifacts.stem(mechanism)}_condition")
    except AttributeError:  # pragma: no cover - the library is built from the verified file
        raise GeneratedArtifactError(f"the C condition kernel of {mechanism!r} is missing; run `make regenerate`") \
            from None
    fn.restype = ctypes.c_long
    fn.argtypes = [ctypes.c_long, _D, _D, ctypes.c_double, _D, _D]
    return fn


def condition(mechanism: str, g, geometry, length: float, threads: int = 1):
    """``cond_2(D_r J D_c)`` of ``n`` samples in C.

    Parameters
    ----------
    mechanism : str
        Built-in name or generated folder.
    g : ndarray, shape (n, n_g)
        Generalized coordinates (finite; checked by the caller).
    geometry : sequence of float
        The parameter values [m, rad].
    length : float
        Characteristic length L [m].
    threads : int
        Threads at most (:func:`parakin.runtime.threads.requested`); the batch is cut at
        multiples of the kernel's 8-sample lockstep block, so the result is the same for any
        number.

    Returns
    -------
    cond : ndarray, shape (n,)
        >= 1 where status is 0, ``inf`` where 1, NaN elsewhere.
    status : ndarray of uint8, shape (n,)
        0 regular, 1 singular (a vanishing constraint row), 2 unreachable, 3 overflow,
        4 undecided by the kernel (compute with an SVD).
    """
    g = np.ascontiguousarray(g, dtype=np.float64)
    geo = np.ascontiguousarray(geometry, dtype=np.float64)
    n = len(g)
    cond = np.empty(n)
    status = np.empty(n, dtype=np.uint8)
    if n:
        fn = _kernel(mechanism)
        cuts = batch_threads.chunk_bounds(n, threads, _LOCKSTEP)
        row = g.strides[0]

        def piece(a: int, b: int) -> None:
            fn(b - a, g.ctypes.data + a * row, geo.ctypes.data, float(length), cond.ctypes.data + 8 * a,
               status.ctypes.data + a)

        batch_threads.run([lambda a=a, b=b: piece(a, b) for a, b in zip(cuts[:-1], cuts[1:])], threads)
    return cond, status
