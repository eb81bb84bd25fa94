"""Large batches on all cores: how many threads, where to cut the batch, and the thread pool.

The generated C kernels are loops over independent samples, and ctypes
releases the GIL while one runs, so a batch cut into chunks runs on as many
cores as there are threads.  The loops stay vectorized (each chunk is an
ordinary kernel call; no ``#pragma omp parallel for``, which de-vectorizes
them).

Results are bit-identical to one thread: every sample is computed by the same
code whatever the cut (see :mod:`parakin.runtime.c_blocked_status` for the kernels'
vector epilogue, the one place where the cut could show), and nothing
batch-wide is reduced per chunk (the accuracy screen's threshold comes from
the whole batch's maxima; validity and the accuracy estimate run on the whole
batch after the threads are done, so errors name the first bad sample in
batch order and masks are the same).

How many threads: the ``threads`` argument of a method; None (default) reads
``PARAKIN_NUM_THREADS`` (when a batch is large enough to be cut), and without
it all cores this process may run on (``os.sched_getaffinity``, read once).  That is a maximum: a batch gets at most one
thread per ``MIN_CHUNK`` samples, since below that a thread costs more than it
gains (the measured crossover, see benchmarks/run.py), so small batches (and
the control loop's single poses) run in the calling thread as before.  Calls
made from inside a pool thread run in that thread (no nesting).
"""

from __future__ import annotations

import numbers
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from typing import Any

__all__ = ["ENV", "MIN_CHUNK", "available_cores", "requested", "for_batch", "chunk_bounds", "run",
           "check_environment"]

ENV = "PARAKIN_NUM_THREADS"
# samples per thread below which splitting does not pay: a chunk's wake-up and hand-off
# cost ~50-100 us, inverse_acceleration does 50 k samples in ~1 ms on one core (measured
# crossover ~30 k samples for 2 threads on this 2-core machine, benchmarks/run.py)
MIN_CHUNK = 32768
SPLITS_FROM = 2048  # no batch below two of the smallest blocks (_blocked_status) is cut
_CHUNKS_PER_THREAD = 4  # more chunks than threads: a thread slowed by other load takes fewer


@cache
def available_cores() -> int:
    """The cores this process may run on (its CPU affinity when first asked), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no sched_getaffinity (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def _positive(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 1


def _from_environment(text: str, func: str) -> int:
    text = text.strip()
    if not text:
        return available_cores()
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ValueError(f"{func}: {ENV} must be a positive integer (threads), got {text!r}; unset it to use "
                         "every available core")
    return value


def check_environment() -> None:
    """Raise ValueError (one line, without a function's name) unless ``PARAKIN_NUM_THREADS`` is
    unset, empty or a positive integer: the command line checks it once before any work, so
    that every command says the same whichever evaluation would read it first."""
    text = os.environ.get(ENV)
    if text is not None:
        try:
            _from_environment(text, "")
        except ValueError as exc:
            raise ValueError(str(exc).removeprefix(": ")) from None


def requested(threads: Any, func: str) -> int:
    """The most threads a call may use.

    Parameters
    ----------
    threads : None or int
        The method's ``threads`` argument: None reads ``PARAKIN_NUM_THREADS``
        (default: all available cores); an int >= 1 is used as given.
    func : str
        The public function (for the message).

    Returns
    -------
    int
        >= 1; 1 inside a pool thread (a nested call runs where it is).

    Raises
    ------
    ValueError
        ``threads`` not None or a positive integer, or ``PARAKIN_NUM_THREADS``
        not a positive integer.
    """
    if threads is None:  # (every call of the API comes here: the common cases first)
        text = os.environ.get(ENV)
        threads = available_cores() if text is None else _from_environment(text, func)
    elif type(threads) is not int or threads < 1:
        if not _positive(threads):
            raise ValueError(f"{func}: threads must be None or a positive integer, got {threads!r}")
    return 1 if _local.inside else int(threads)


def for_batch(threads: Any, func: str, n: int) -> int:
    """:func:`requested` for a batch of ``n`` samples; a batch too small to be cut (< ``SPLITS_FROM``)
    gets 1 without reading the environment (the control loop's single poses: ~0.1 us, not ~1)."""
    if n >= SPLITS_FROM:
        return requested(threads, func)
    if threads is not None and (type(threads) is not int or threads < 1) and not _positive(threads):
        raise ValueError(f"{func}: threads must be None or a positive integer, got {threads!r}")
    return 1


def chunk_bounds(n: int, threads: int, align: int, min_chunk: int | None = None) -> list[int]:
    """Where to cut a batch of ``n`` samples for ``threads`` threads.

    Parameters
    ----------
    n : int
        Samples.
    threads : int
        The most threads (:func:`requested`).
    align : int
        Every cut is a multiple of it (the kernels' block size).
    min_chunk : int, optional
        Samples per chunk at least (default :data:`MIN_CHUNK`; a batch smaller than
        that is one chunk).

    Returns
    -------
    list of int
        ``[0, b_1, ..., n]``, increasing; one chunk (``[0, n]``) when threads do not pay.
    """
    min_chunk = MIN_CHUNK if min_chunk is None else min_chunk
    chunks = min(threads * _CHUNKS_PER_THREAD if threads > 1 else 1, n // max(min_chunk, align))
    if chunks <= 1:
        return [0, n]
    step = -(-n // chunks)  # ceil(n / chunks) ...
    step = -(-step // align) * align  # ... up to a multiple of align (>= min_chunk: n / chunks is)
    cuts = range(step, n - min_chunk + 1, step)  # the last chunk keeps >= min_chunk samples
    return [0, *cuts, n]


class _Local(threading.local):
    inside = False  # True in a pool thread (and in the calling thread while it takes part)


_local = _Local()
_pool_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0


def _executor(workers: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _pool_lock:
        if _pool is None or _pool_size < workers:
            old = _pool
            _pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="parakin")
            _pool_size = workers
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def _forget_pool() -> None:
    """In a forked child the pool's threads do not exist: start a new pool when needed."""
    global _pool, _pool_size, _pool_lock
    _pool, _pool_size, _pool_lock = None, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def run(tasks: Sequence[Callable[[], Any]], threads: int) -> list[Any]:
    """Run ``tasks`` on at most ``threads`` threads (the calling one included).

    Parameters
    ----------
    tasks : sequence of callables
        Independent pieces of work; each thread takes the next one not yet taken.
    threads : int
        Threads at most.

    Returns
    -------
    list
        The tasks' results, in task order.

    Raises
    ------
    Exception
        The exception of the first failing task in task order (after every task has run).
    """
    if threads <= 1 or len(tasks) <= 1:
        return [task() for task in tasks]
    results: list[Any] = [None] * len(tasks)
    failures: dict[int, BaseException] = {}
    order = iter(range(len(tasks)))
    take = threading.Lock()

    def worker() -> None:
        outer = _local.inside
        _local.inside = True
        try:
            while True:
                with take:
                    i = next(order, None)
                if i is None:
                    return
                try:
                    results[i] = tasks[i]()
                except BaseException as exc:  # noqa: BLE001 (re-raised below, in task order)
                    failures[i] = exc
        finally:
            _local.inside = outer

    helpers = min(threads, len(tasks)) - 1
    pool = _executor(helpers)
    futures = [pool.submit(worker) for _ in range(helpers)]
    worker()
    for f in futures:
        f.result()
    if failures:
        raise failures[min(failures)]
    return results
