"""Loading and calling the generated evaluators (generated/ = parakin._generated).

Three backends evaluate the same generated programs:

``numpy``
    the generated NumPy module (batch first), called on chunks of the batch
    small enough to keep its temporaries in cache;
``casadi``
    the serialized CasADi Functions, evaluated by CasADi's VM through
    ``Function.map`` over the batch;
``c``
    the generated batch-loop C kernels, compiled once per machine into a cache
    folder (``$PARAKIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/parakin``, else
    ``~/.cache/parakin``) and called through ctypes directly on NumPy buffers.
    Compilation happens at the first call, never at import.

What is loaded is what was verified (:mod:`parakin.runtime.artifacts`); the C
libraries are compiled and loaded by :mod:`parakin.runtime.c_build`.

All backends take sample-major arrays ``(n,) + port shape`` and return the
same; :mod:`parakin.prs3` does the validation and reshaping.
"""

from __future__ import annotations

import builtins
import math
import os
import threading
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from parakin.formulas.evaluators import FUSED
from parakin.progress import note
from parakin.runtime import c_blocked_status as _blocked_status
from parakin.runtime import c_chunked as _chunked_c
from parakin.runtime import c_status as _status
from parakin.runtime import threads as batch_threads
from parakin.runtime.artifacts import (
    casadi_map,
    check_files,
    manifest,
    numpy_module,
    signature,
)
from parakin.runtime.c_build import c_args, c_function, compile_c, compiler_works
from parakin.runtime.c_sources import has_limit_bit
from parakin.runtime.cache import cache_dir
from parakin.runtime.memo import clear_caches, loaded

# (check_files, compile_c, cache_dir, manifest and clear_caches are re-exported: the one
# front door of the runtime for the command line and the tests)
__all__ = ["BACKENDS", "BACKEND_CHOICES", "BACKEND_ENV", "DEFAULT_BACKEND", "FALLBACK_MESSAGE", "auto_backend",
           "cache_dir", "check_files", "clear_caches", "compile_c", "evaluate", "evaluate_status", "forget_backend", "fused_evaluator",
           "has_limit_bit", "manifest", "resolve_backend", "signature"]

BACKENDS = ("numpy", "casadi", "c")  # what evaluates (backend='auto' is resolved to one of them first)

# inputs shared by the whole batch (as in derive/emit.py): ``geometry`` is the
# ``geometry`` argument of evaluate(), the others come unbatched in ``inputs``
SHARED = _status.SHARED  # (one definition: the status writers and the callers must agree)

# --- backend='auto', the default of every method that takes a backend ------------------------
# 'c' when a C compiler works (c_build.compiler_works: found, and builds a probe with the kernels'
# flags), else 'numpy', decided once per process at the first call that asks (never at import)
# and said once on stderr when it falls back; $PARAKIN_BACKEND overrides the decision, an explicit
# backend= both.  The one place of the default: a method takes ``backend: str = DEFAULT_BACKEND``
# and resolves it (parakin.core.validity.check_options does, returning the answer) before it
# compares the backend with 'c'.
DEFAULT_BACKEND = "auto"
BACKEND_CHOICES = (DEFAULT_BACKEND, *BACKENDS)  # what a user may pass
BACKEND_ENV = "PARAKIN_BACKEND"
FALLBACK_MESSAGE = ("no C compiler found: using the NumPy backend (about 15x slower); install gcc or pass "
                    "backend='numpy' to silence this")

_choice_lock = threading.Lock()
_choice: list[str] = []  # the decision, once made (a list: emptied by forget_backend)


def forget_backend() -> None:
    """Decide again at the next ``'auto'`` (after changing ``$PARAKIN_BACKEND``, ``$CC`` or ``$PATH``).
    Not part of :func:`parakin.runtime.memo.clear_caches`: swapped generated files do not change
    whether the compiler works."""
    _choice.clear()


def resolve_backend(backend: str, func: str, announce: bool = True) -> str:
    """The backend that evaluates: ``backend`` itself, or for ``'auto'`` :func:`auto_backend`.

    Parameters
    ----------
    backend : str
        One of :data:`BACKEND_CHOICES`.
    func : str
        The public function asking (named in the error message).
    announce : bool, optional
        Say the fallback to NumPy on stderr if this call decides it (False: ``--quiet``).

    Returns
    -------
    str
        One of :data:`BACKENDS`.

    Raises
    ------
    ValueError
        ``backend`` not one of :data:`BACKEND_CHOICES`, or ``$PARAKIN_BACKEND`` not one of :data:`BACKENDS`.
    """
    if backend == DEFAULT_BACKEND:
        return _choice[0] if _choice else auto_backend(announce)
    if backend not in BACKENDS:
        raise ValueError(f"{func}: backend must be one of {BACKEND_CHOICES}, got {backend!r}")
    return backend


def auto_backend(announce: bool = True) -> str:
    """What ``'auto'`` means in this process: ``$PARAKIN_BACKEND`` if set, else ``'c'`` when the C
    compiler works, else ``'numpy'`` (said once on stderr).  Decided at the first call (until
    :func:`forget_backend`).

    Parameters
    ----------
    announce : bool, optional
        Say the fallback on stderr (:data:`FALLBACK_MESSAGE`) if this call decides it.

    Returns
    -------
    str
        One of :data:`BACKENDS`.

    Raises
    ------
    ValueError
        ``$PARAKIN_BACKEND`` is set to something else than one of :data:`BACKENDS`.
    """
    with _choice_lock:
        if not _choice:
            env = os.environ.get(BACKEND_ENV, "").strip()
            if env and env not in BACKENDS:
                raise ValueError(f"{BACKEND_ENV} must be one of {', '.join(BACKENDS)} (or unset for the fastest one found), "
                                 f"got {env!r}")
            choice = env or ("c" if compiler_works() else "numpy")
            if announce and not env and choice == "numpy":
                note(FALLBACK_MESSAGE)
            _choice.append(choice)
        return _choice[0]


NUMPY_CHUNK = 8192  # samples per NumPy chunk: 64 kB temporaries stay in L2 (measured optimum)

CASADI_CHUNK = 65536


def _call_numpy(mechanism, name, inputs, geometry, n):
    """The generated NumPy function on chunks of the batch.  It is batch first, like
    ``inputs`` (``(n, k)``), so a chunk is a slice (no copy) and its outputs go straight
    into place; the chunks bound the temporaries of the straight-line program.  One sample is
    evaluated without its batch axis, in Python floats (:func:`one_sample`),
    else NumPy scalars, whose operations cost about a fifth of those on one-element arrays (the
    same IEEE operations, so the same bits; tests/test_small_calls.py compares every evaluator)."""
    if n == 1:
        return one_sample(mechanism, name, inputs, geometry)
    fn = getattr(numpy_module(mechanism), name)
    sig = signature(name, mechanism)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for start in range(0, n, NUMPY_CHUNK):
            stop = min(n, start + NUMPY_CHUNK)
            res = fn(*(geometry if i == "geometry" else inputs[i] if i in SHARED else inputs[i][start:stop]
                       for i, _ in sig["inputs"]))
            for (o, _), val in zip(sig["outputs"], res, strict=True):
                outs[o][start:stop] = val
    return outs


def _call_casadi(mechanism, name, inputs, geometry, n):
    import casadi as ca

    sig = signature(name, mechanism)
    outs = {o: np.empty((n,) + shape) for o, shape in sig["outputs"]}
    for start in range(0, n, CASADI_CHUNK):
        stop = min(n, start + CASADI_CHUNK)
        m = stop - start
        F = casadi_map(mechanism, name, m)
        args = []
        for i, _ in sig["inputs"]:
            if i in SHARED:
                args.append(ca.DM(np.asarray(geometry if i == "geometry" else inputs[i], dtype=float)))
            else:
                args.append(ca.DM(inputs[i][start:stop].reshape(m, -1).T))
        res = F(*args)
        if not isinstance(res, (list, tuple)):
            res = [res]
        for (o, shape), val in zip(sig["outputs"], res, strict=True):
            outs[o][start:stop] = np.asarray(val.full()).T.reshape((m,) + shape)
    return outs


def _call_c(mechanism, name, inputs, geometry, n):
    args, _keep, outs = c_args(mechanism, name, inputs, geometry, n)
    c_function(mechanism, name).kernel(n, *args)
    return outs


def _chunked(name: str, mechanism: str, n: int, threads: int) -> bool:
    """Whether a batch goes through :mod:`parakin.runtime.c_chunked` (blocks in cache, chunks on threads):
    beyond two blocks (where a second pass for the status would read the batch from memory again),
    or on more than one thread."""
    if n < batch_threads.SPLITS_FROM:  # (the control loop's case, decided at once)
        return False
    block = _blocked_status.block_size(signature(name, mechanism))
    return n >= 2 * block and (threads > 1 or _STATUS_IN_BLOCKS)


_STATUS_IN_BLOCKS = True  # False: large batches on one thread take the whole-batch status (benchmarks compare)


def evaluate_status(name: str, inputs: dict, geometry, n: int, mechanism: str, tol: float, screen: float,
                    length: float, accuracy: bool, threads: int = 1, limits: np.ndarray | None = None,
                    with_status: bool = False, preset: dict | None = None) -> tuple:
    """Evaluate on backend 'c' with the per-sample status of :mod:`parakin.runtime.c_status`.

    ``threads``: at most that many threads (:func:`parakin.runtime.threads.requested`); large
    batches are evaluated by :mod:`parakin.runtime.c_chunked`, with the same outputs and status.
    ``limits``: the limit kernel's ``limits`` vector (C-contiguous float64): the status sets the
    joint-limit bit 64 in the same call (an evaluator with a pose, :func:`has_limit_bit`), from the
    fused program's margin where the mechanism has one (:func:`fused_evaluator`: one kernel, whose
    outputs are those of ``name``'s kernel, bit for bit), else from the ``limit_check`` kernel run
    block by block; None: no limit check.  ``with_status``: also return the status bytes.  ``preset``: output name -> a
    C-contiguous float64 ``(n,) + shape`` array to write in place (the API's ``out=``).

    Returns
    -------
    outputs : dict
        As :func:`evaluate`.
    bad : int
        Samples whose status is not 0 (0: :func:`parakin.core.validity.validity` and
        :func:`parakin.core.accuracy.check_accuracy` would accept every sample, and with ``limits``
        every sample is inside the limits).
    status : ndarray of uint8, shape (n,)
        With ``with_status`` only: the bits of :data:`parakin.runtime.c_status.STATUS_BITS`."""
    if n == 0:
        out = evaluate(name, inputs, geometry, n, "c", mechanism), 0
        return (*out, np.zeros(0, dtype=np.uint8)) if with_status else out
    if limits is not None and not has_limit_bit(mechanism, name):
        raise ValueError(f"evaluator {name!r} of {mechanism!r} has no joint-limit bit")
    # below FUSED_MIN samples the tail the fused path evaluates again with the evaluator's own kernel
    # (_base_outputs) is the whole batch: the evaluator plus the separate check costs less
    base, fused = name, None if limits is None or n < FUSED_MIN else fused_evaluator(name, mechanism)
    if fused is not None:  # the evaluator's program and the limit check in one kernel (its margin: bit 64)
        name, inputs, limits = fused, {**inputs, "limits": limits}, None
    lim_ptr = None if limits is None else limits.ctypes.data
    if _chunked(name, mechanism, n, threads):
        outs, bad, status = _chunked_c.evaluate(name, inputs, geometry, n, mechanism, threads, tol, screen, length,
                                                accuracy, limits, preset)
        return _base_outputs(outs, fused and base, inputs, geometry, n, mechanism, bad, status, with_status)
    args, _keep, outs = c_args(mechanism, name, inputs, geometry, n, preset)
    status = np.empty(n, dtype=np.uint8)
    bad = c_function(mechanism, name).status_limits(n, *args, tol, screen, length, int(accuracy), lim_ptr,
                                                     status.ctypes.data)
    return _base_outputs(outs, fused and base, inputs, geometry, n, mechanism, bad, status, with_status)


FUSED_MIN = 128
"""The smallest batch :func:`evaluate_status` runs a fused program for (its last 64 to 127 samples
are evaluated again by the evaluator's own kernel, see :func:`_base_outputs`)."""


def _base_outputs(outs: dict, base: str | None, inputs: dict, geometry, n: int, mechanism: str, bad: int,
                  status: np.ndarray, with_status: bool) -> tuple:
    """What :func:`evaluate_status` returns: with a fused program (``base``: the evaluator it extends)
    its outputs without the margin (that is in the status, bit 64), and the batch's last samples
    evaluated again by ``base``'s own kernel.

    The fused kernel's sample loop computes ``base``'s outputs with ``base``'s operations (the same
    bits, derive/fused.py), but gcc compiles the two loops' scalar remainders differently: the
    last sample of a batch of odd length could differ in its last bit (measured on the 3-RPS).
    ``base``'s kernel on the batch's last ``m`` samples, ``m`` in [64, 128) and ``m = n`` modulo
    64 (``n`` if smaller), runs them through the same vector loop and remainder as ``base`` over the
    whole batch (any vector width divides 64), so the outputs are those of ``limits=False``."""
    if base is None:
        return (outs, bad, status) if with_status else (outs, bad)
    outs.pop("min_limit_margin")
    if bad:  # (no sample near a limit has a status of 0)
        bad = _recheck_limits(mechanism, inputs, geometry, n, status, bad)
    start = max(0, n - 64 - n % 64)
    sig = signature(base, mechanism)
    tail = {k: (v if k in SHARED else v[start:]) for k, v in inputs.items() if k != "limits"}
    again = _call_c(mechanism, base, tail, geometry, n - start)
    for port, _ in sig["outputs"]:
        outs[port][start:] = again[port]
    return (outs, bad, status) if with_status else (outs, bad)


def _recheck_limits(mechanism: str, inputs: dict, geometry, n: int, status: np.ndarray, bad: int) -> int:
    """Bit 64 of the samples a fused program's status marked RECHECK (its margin within
    :data:`parakin.runtime.c_status.RECHECK_BAND` of 0), from ``limit_check``'s kernel: the bit of a
    separate ``limit_check`` over the whole batch, exactly (each sample in a window of 64 to 127
    samples from a multiple of 64, so it runs in the same part of the kernel's loop as in the whole
    batch: the vector loop, or at the batch's end the same remainder).  Returns the new count."""
    near = np.flatnonzero(status & _status.RECHECK)
    if len(near) == 0:
        return bad
    last = max(0, n - 64 - n % 64)  # the window of the batch's end (as in _base_outputs)
    windows: dict[int, list[int]] = {}
    for i in near.tolist():
        a = i - i % 64
        windows.setdefault(a if a + 128 <= n else last, []).append(i)
    keep = np.uint8(0xFF & ~(_status.RECHECK | _status.STATUS_BITS["limit"]))
    for a, members in windows.items():
        b = n if a == last else a + 128
        margin = _call_c(mechanism, "limit_check", {"g": inputs["g"][a:b], "limits": inputs["limits"]}, geometry,
                         b - a)["min_limit_margin"][:, 0]
        for i in members:
            status[i] = (status[i] & keep) | (0 if margin[i - a] >= 0 else _status.STATUS_BITS["limit"])
    return int(np.count_nonzero(status))


_FUSED_OF = {base: fused for fused, base in FUSED.items()}


def fused_evaluator(name: str, mechanism: str) -> str | None:
    """The generated evaluator that runs ``name``'s own program and then ``limit_check``'s margin in
    one kernel (:data:`parakin.formulas.evaluators.FUSED`, derive/fused.py: the same operations for
    ``name``'s outputs, so the same bits), when the mechanism was generated with it; else None.

    Parameters
    ----------
    name : str
        A generated evaluator (``inverse_acceleration``).
    mechanism : str
        The mechanism's key.

    Returns
    -------
    str or None
        Its name (``inverse_acceleration_limited``): ``name``'s outputs, ``min_limit_margin`` before
        the diagnostics, the ``limits`` input before ``geometry``.
    """
    fused = _FUSED_OF.get(name)
    return fused if fused is not None and fused in manifest(mechanism)["signatures"] else None


_CALLS = {"numpy": _call_numpy, "casadi": _call_casadi, "c": _call_c}


def evaluate(name: str, inputs: dict, geometry, n: int, backend: str = "numpy",
             mechanism: str = "prs3", threads: int = 1) -> dict:
    """Evaluate generated evaluator ``name`` on ``n`` samples.

    ``inputs`` maps input names to C-contiguous float64 arrays ``(n, k)``;
    returns output name -> ``(n,) + shape`` arrays.  ``threads``: on backend 'c',
    a large batch is cut into chunks on at most that many threads (the same outputs)."""
    if backend not in _CALLS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if n == 0:
        return {o: np.empty((0,) + shape) for o, shape in signature(name, mechanism)["outputs"]}
    if backend == "c" and threads > 1 and _chunked(name, mechanism, n, threads):
        return _chunked_c.evaluate(name, inputs, geometry, n, mechanism, threads)[0]
    return _CALLS[backend](mechanism, name, inputs, geometry, n)


# One sample of a generated NumPy evaluator in Python floats (issue 29: the NumPy backend at N = 1).
#
# The generated NumPy programs (``generated/<name>/numpy_<name>.py``) are straight-line code:
# arithmetic, a few functions of ``np`` and indexing of their inputs.  On one sample without its
# batch axis their intermediates are NumPy scalars, whose every operation goes through NumPy's
# dispatch (~0.1 us); on Python floats the same operation costs ~0.02 us.  :func:`program` runs a
# generated function's own code object with ``np`` bound to :class:`_Floats` instead, which keeps
# every result bit for bit:
#
# * ``+ - * /`` and comparisons are the same IEEE double operations on floats and on NumPy scalars;
# * ``sqrt`` is correctly rounded in both (``math.sqrt``), ``abs`` is exact;
# * ``minimum``/``maximum``/``where``/``isfinite`` are written with NumPy's own rules (NaN
#   propagates, of two equal zeros the second is returned);
# * the transcendental functions (``sin``, ``cos``, ``arccos``, ``arctan2``) are NumPy's ufuncs
#   themselves (their results may differ from libm's in the last bit on some CPUs), converted to
#   float and remembered by argument.
#
# Where Python would raise and NumPy returns inf or NaN (a division by zero at a singularity, the
# square root of a negative reach), :func:`one_sample` evaluates the sample with NumPy scalars
# instead (the reference).  A function that uses anything else of ``np`` (a user's
# description generated with other functions) has no float program (:func:`program` is None).


def _minimum(a: float, b: float) -> float:
    # NumPy's scalar rule: a where a < b or a is NaN, else b (so NaN in either propagates, and
    # of 0.0 and -0.0 the second is returned, as np.minimum does)
    return a if (a < b or a != a) else b


def _maximum(a: float, b: float) -> float:
    return a if (a > b or a != a) else b


_MEMO_SIZE = 4096  # remembered arguments per function (the joint limits' angles recur at every call)


def _remembered(f: np.ufunc, quiet: Callable[[float], bool]):
    """``f`` of one float: NumPy's own loop (the same bits as on a NumPy scalar), remembered by argument.

    The limit checks take the sine and cosine of the limits themselves, the same numbers at every
    call (a dictionary look-up costs about half the ufunc's call).  A float equal to another has
    the same bits except 0.0 and -0.0 (sin keeps the sign): zeros are never remembered.  Outside
    ``quiet`` (where NumPy would warn: sin(inf), arccos(2)) the call is under the evaluators'
    ``np.errstate``, as on NumPy scalars."""
    memo: dict = {}

    def call(x: float) -> float:
        y = memo.get(x)
        if y is None:
            if quiet(x):
                y = float(f(x))
            else:
                with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    y = float(f(x))
            if x != 0.0:
                if len(memo) >= _MEMO_SIZE:
                    memo.clear()
                memo[x] = y
        return y

    call.__name__ = f.__name__
    return call


def _arctan2(y: float, x: float) -> float:
    return float(np.arctan2(y, x))  # (no warning for any pair: no errstate needed)


def _no_batch(*_: Any) -> tuple:
    return ()  # (every input is one sample: the batch shape is empty)


class _Floats:
    """What the generated programs use of ``np``, on Python floats (see the module's docstring)."""

    sin, cos = _remembered(np.sin, math.isfinite), _remembered(np.cos, math.isfinite)
    arccos = _remembered(np.arccos, lambda x: -1.0 <= x <= 1.0)
    arctan2 = staticmethod(_arctan2)
    sqrt = staticmethod(math.sqrt)
    abs = staticmethod(builtins.abs)
    minimum, maximum = staticmethod(_minimum), staticmethod(_maximum)
    isfinite = staticmethod(math.isfinite)
    where = staticmethod(lambda c, a, b: a if c else b)
    inf = math.inf
    empty = staticmethod(np.empty)  # (the outputs are arrays of the port shape, filled by float)
    shape = staticmethod(_no_batch)
    broadcast_shapes = staticmethod(_no_batch)


_ATTRIBUTES = frozenset(k for k in vars(_Floats) if not k.startswith("_"))
_NAMES = _ATTRIBUTES | {"np"}  # every global and attribute name a program may use


@loaded
def program(fn: types.FunctionType) -> types.FunctionType | None:
    """``fn``'s code with ``np`` bound to :class:`_Floats`, or None where ``fn`` uses a name
    outside :data:`_NAMES` (another global or another function of ``np``).

    Parameters
    ----------
    fn : function
        A function of a generated NumPy module.

    Returns
    -------
    function or None
        Called with the arguments of :func:`call` (floats for one sample)."""
    code = fn.__code__
    if not set(code.co_names) <= _NAMES or fn.__closure__ or code.co_consts and any(
            isinstance(c, types.CodeType) for c in code.co_consts):  # (nested code would see np itself)
        return None
    return types.FunctionType(code, {"np": _Floats, "__builtins__": builtins}, fn.__name__, fn.__defaults__)


_KEYS = tuple((Ellipsis, k) for k in range(64))


@loaded
def _plan(mechanism: str, name: str) -> tuple:
    """The generated function, its float program, its inputs (name, batched) and its outputs
    (name, shape with the batch axis of one sample), looked up once."""
    fn = getattr(numpy_module(mechanism), name)
    sig = signature(name, mechanism)
    ins = tuple((p, p not in SHARED) for p, _ in sig["inputs"])
    return fn, program(fn), ins, tuple((o, (1,) + tuple(shape)) for o, shape in sig["outputs"])


def _floats(inputs: dict, geometry: Any, ins: tuple) -> list | None:
    """The float program's arguments: a batched input (one row) indexed as ``g[..., 0]``, a shared
    one as ``inertia[0]``; None for an input the generator does not write (NumPy's path takes it)."""
    args = []
    for p, batched in ins:
        a = geometry if p == "geometry" else inputs[p]
        if isinstance(a, np.ndarray):
            if batched:
                a = a[0]
            if a.ndim != 1 or (batched and len(a) > len(_KEYS)):
                return None
            a = dict(zip(_KEYS, a.tolist())) if batched else a.tolist()
        args.append(a)
    return args


def one_sample(mechanism: str, name: str, inputs: dict, geometry: Any) -> dict:
    """Generated evaluator ``name`` on one sample: in Python floats where the float program exists
    and Python raises nothing (1/0 and sqrt(-x) do where NumPy returns inf and NaN), else the
    generated function on NumPy scalars (the reference); the same bits either way.

    Parameters
    ----------
    mechanism, name : str
        The mechanism's key and the generated evaluator.
    inputs : dict of str to ndarray
        The batched inputs, shape (1, k); the shared ones as they are.
    geometry : sequence of float

    Returns
    -------
    dict of str to ndarray
        Output name -> array of shape ``(1,) + port shape`` (as :func:`parakin.runtime.evaluators.evaluate`).
    """
    fn, prog, ins, outs = _plan(mechanism, name)
    res = None
    if prog is not None:
        args = _floats(inputs, geometry, ins)
        if args is not None:
            try:
                res = prog(*args)
            except (ArithmeticError, ValueError):  # (1/0 or sqrt(-x): NumPy's inf and NaN decide)
                res = None
    if res is None:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            res = fn(*(geometry if p == "geometry" else inputs[p][0] if batched else inputs[p] for p, batched in ins))
    values = {}
    for (o, shape), val in zip(outs, res, strict=True):
        if type(val) is np.ndarray and val.shape == shape[1:]:
            values[o] = val.reshape(shape)  # (a fresh array of the program's: no copy)
        else:
            values[o] = arr = np.empty(shape)
            arr[0] = val
    return values
