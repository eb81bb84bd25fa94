"""The memory budget: every size a user types is estimated against it before allocating.

A count that follows from user input (samples = duration / dt, grid points, cells,
slices, rows of a file) is turned into bytes by the code that will allocate them, and
:func:`check` refuses the request in one line when it exceeds the budget, saying what it
would need and what to change.  The budget is, in order of precedence,

1. :func:`limit` (a context manager; the CLI's ``--max-memory`` uses it),
2. the environment variable ``PARAKIN_MAX_MEMORY`` (``"8G"``, ``"500M"``, ``"2.5GiB"``,
   or bytes),
3. :data:`DEFAULT_MAX_MEMORY`, 4 GiB: room for a few such requests side by side on a
   workstation, and far above what the built-in commands need by default (at most tens of
   MiB).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import os
import re

from parakin.errors import MemoryBudgetError

__all__ = ["DEFAULT_MAX_MEMORY", "ENV", "max_memory", "limit", "check", "parse_size", "format_size"]

DEFAULT_MAX_MEMORY = 4 << 30
"""Bytes a single request may need when neither ``--max-memory`` nor ``PARAKIN_MAX_MEMORY`` says otherwise."""

ENV = "PARAKIN_MAX_MEMORY"

_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 1 << 10, "m": 1e6, "mb": 1e6, "mib": 1 << 20,
          "g": 1e9, "gb": 1e9, "gib": 1 << 30, "t": 1e12, "tb": 1e12, "tib": 1 << 40}
# "8G" is read as 8 GiB (what people mean when typing a memory size), "8GB" as 8e9
_UNITS.update({"k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40})

_override: contextvars.ContextVar[int | None] = contextvars.ContextVar("parakin_max_memory", default=None)


def parse_size(text: str, what: str = "--max-memory") -> int:
    """Bytes from ``"8G"`` (GiB), ``"8GB"`` (1e9), ``"500M"``, ``"2.5GiB"`` or ``"1000000"``.

    Raises
    ------
    MemoryBudgetError
        Not a positive size (one line naming ``what``)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*", str(text))
    unit = m.group(2).lower() if m else None
    if not m or unit not in _UNITS:
        raise MemoryBudgetError(f"{what}: expected a size such as 8G, 500M or 2.5GiB, got {text!r}")
    value = float(m.group(1)) * _UNITS[unit]
    if not math.isfinite(value) or value < 1 << 20 or value > 1 << 60:
        raise MemoryBudgetError(f"{what}: {text!r} is outside 1 MiB .. 1 EiB")
    return int(value)


def format_size(nbytes: float) -> str:
    """``nbytes`` in words: "6.2 GiB", "36 TiB", "512 KiB"."""
    if not math.isfinite(nbytes):
        return "an unbounded amount"
    for unit, scale in (("EiB", 1 << 60), ("PiB", 1 << 50), ("TiB", 1 << 40), ("GiB", 1 << 30),
                        ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} bytes"


def max_memory() -> int:
    """The budget in bytes now (see the module docstring for its sources)."""
    value = _override.get()
    if value is not None:
        return value
    text = os.environ.get(ENV)
    if text:
        return parse_size(text, ENV)
    return DEFAULT_MAX_MEMORY


@contextlib.contextmanager
def limit(nbytes: int | str | None):
    """Within the block the budget is ``nbytes`` (an int or a size string); None keeps it."""
    if nbytes is None:
        yield
        return
    token = _override.set(parse_size(nbytes) if isinstance(nbytes, str) else int(nbytes))
    try:
        yield
    finally:
        _override.reset(token)


def check(nbytes: float, request: str, change: str) -> None:
    """Refuse a request that would need more than the budget.

    Parameters
    ----------
    nbytes : float
        The estimate, bytes (may be huge or infinite: it is never allocated).
    request : str
        What was asked, e.g. ``"--dt 1e-12 over 2.0 s (2e12 samples)"``.
    change : str
        What to change, e.g. ``"raise --dt"``.

    Raises
    ------
    MemoryBudgetError
        ``"<request> would need <size>, more than the memory budget of <size>; <change>
        (or raise --max-memory / PARAKIN_MAX_MEMORY)"``."""
    budget = max_memory()
    if not (nbytes <= budget):  # also refuses NaN
        raise MemoryBudgetError(f"{request} would need {format_size(nbytes)}, more than the memory budget of "
                                f"{format_size(budget)}; {change} (or raise --max-memory / {ENV})")
