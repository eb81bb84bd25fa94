"""What the runtime has loaded from generated/ and the cache, and forgetting all of it at once.

Every cached loader of the runtime (manifests, signatures, NumPy modules, CasADi
Functions, compiled C libraries and the ctypes functions taken from them, call slots)
is declared with :func:`loaded` or registers its own reset with :func:`on_clear`, so
:func:`clear_caches` reaches each of them without importing the modules that hold them
(they sit above this one).  After regenerated or swapped generated files no kernel
keeps a pointer into the old library.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

__all__ = ["clear_caches", "loaded", "on_clear"]

F = TypeVar("F", bound=Callable)

_RESETS: list[Callable[[], None]] = []


def loaded(fn: F) -> F:
    """``functools.cache``, forgotten by :func:`clear_caches`."""
    cached = functools.cache(fn)
    _RESETS.append(cached.cache_clear)
    return cached  # type: ignore[return-value]


def on_clear(reset: Callable[[], None]) -> Callable[[], None]:
    """Register ``reset`` to run at every :func:`clear_caches` (returns it: usable as a decorator)."""
    _RESETS.append(reset)
    return reset


def clear_caches() -> None:
    """Forget every loaded evaluator, library and call slot (after regenerating or swapping
    generated files); the next call verifies and loads again."""
    for reset in _RESETS:
        reset()
