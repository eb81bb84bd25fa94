"""The numeric table of a trajectory CSV file, read in a bounded, streaming way.

The file is read once through :func:`parakin.files.read_bytes` (a regular file of at most
:data:`MAX_TRAJECTORY_BYTES`; a device, a FIFO or a folder is refused), its lines are
counted (an upper bound of its rows, :data:`MAX_TRAJECTORY_ROWS` at most) and the memory
the table and the arrays computed from it need is checked against the budget
(:func:`parakin.budget.check`) before anything is allocated; then the rows are parsed in
chunks of :data:`CHUNK_ROWS` into one preallocated float array.  Peak memory is the file's
bytes plus the arrays, not the lists of Python strings of every cell (about 20 times the
file's size).
"""

from __future__ import annotations

import csv
import io
import math
import operator
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from parakin import budget, files
from parakin.errors import FileAccessError

__all__ = ["TableError", "MAX_TRAJECTORY_BYTES", "MAX_TRAJECTORY_ROWS", "CHUNK_ROWS", "read_lines", "rows", "read_table"]

MAX_TRAJECTORY_BYTES = 2 << 30
"""Largest trajectory CSV read, 2 GiB: a day at 100 Hz of the 37 columns ``parakin simulate`` writes
(about 200 bytes a row) is 1.7 GiB; anything larger is a mistake (or ``/dev/zero`` behind a link)."""

MAX_TRAJECTORY_ROWS = 20_000_000
"""Most lines read, 2e7: 5.5 hours at 1 kHz; the arrays of so many samples already take gigabytes."""

CHUNK_ROWS = 1 << 13  # rows parsed into Python lists at a time (about 20 MB of strings for 37 columns)


class TableError(ValueError):
    """Raised by this module; the caller turns it into its own error class."""


def read_lines(path: Path, what: str = "trajectory CSV") -> tuple[bytes, int]:
    """The file's bytes and an upper bound of its rows (its line count), both bounded.

    Raises
    ------
    ValueError
        Not a regular file, over :data:`MAX_TRAJECTORY_BYTES` or :data:`MAX_TRAJECTORY_ROWS`, one line."""
    try:
        data = files.read_bytes(path, limit=MAX_TRAJECTORY_BYTES, what=what)
    except FileAccessError as exc:
        raise TableError(str(exc)) from None
    # a line ends at \n, \r\n or a lone \r (the csv module's newline=""): the larger count bounds the rows
    lines = max(data.count(b"\n"), data.count(b"\r")) + (not data.endswith((b"\n", b"\r")))
    if lines > MAX_TRAJECTORY_ROWS:
        raise TableError(f"{path}: {lines} lines, more than the {MAX_TRAJECTORY_ROWS} samples a {what} may have; "
                     "resample it more coarsely or split it")
    return data, lines


def rows(path: Path, data: bytes) -> Iterator[tuple[int, list]]:
    """``(line number, fields)`` of every non-blank line of the CSV ``data``, lazily."""
    # utf-8-sig: spreadsheet programs often start a UTF-8 CSV with a byte-order mark;
    # BytesIO shares the bytes, so the text is decoded as it is parsed, not all at once
    stream = io.TextIOWrapper(io.BytesIO(data), encoding="utf-8-sig", newline="")
    reader = csv.reader(stream)
    try:
        for r in reader:
            # (the first cell decides for almost every line: no generator per line)
            if r and (r[0].strip() or any(cell.strip() for cell in r)):
                yield reader.line_num, r
    except (UnicodeDecodeError, csv.Error) as exc:
        raise TableError(f"{path}: cannot read ({exc})") from None


def _numeric_columns(block, width, indices):
    """The cells ``indices`` of every row as a float array (n, len(indices)), converted by
    NumPy in one call (it parses as ``float()`` does), or None when a row is shorter than
    ``width`` or a cell is not a finite number: the caller's cell-by-cell loop then names
    the first such cell.  (The loop alone takes about 50 s for 1e6 rows of 10 columns.)"""
    if min(map(len, block)) < width:
        return None
    try:
        data = np.array(list(map(operator.itemgetter(*indices), block)), dtype=float)
    except (ValueError, TypeError):
        return None
    if data.shape != (len(block), len(indices)) or not np.isfinite(data).all():
        return None
    return data


def _first_bad_cell(path, block, lines, width, indices, names) -> None:
    """Raise naming the first short line or non-finite cell of ``block``."""
    for i, row in zip(lines, block):
        if len(row) < width:
            raise TableError(f"{path}: line {i} has {len(row)} fields, the header has {width}")
        for k, name in zip(indices, names):
            cell = row[k].strip()
            try:
                v = float(cell)
            except ValueError:
                raise TableError(f"{path}: line {i}, column {name}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise TableError(f"{path}: line {i}, column {name}: {cell!r} is not finite")
    raise AssertionError("no bad cell found")  # pragma: no cover (the fast conversion failed for a reason)


def read_table(path: Path, numbered: Iterator[tuple[int, list]], upper: int, width: int, indices: list[int],
               names: list[str], bytes_per_row: int, change: Callable[[int], str] | None = None):
    """The columns ``indices`` of the remaining rows of ``numbered`` as floats, and their line numbers.

    Parameters
    ----------
    path : Path
        For messages.
    numbered : iterator of (int, list)
        The data rows (after the header), from :func:`rows`.
    upper : int
        An upper bound of their number (allocated once, after the budget check).
    width : int
        Fields a row must have (the header's).
    indices, names : lists
        The columns wanted and their names (for messages).
    bytes_per_row : int
        Memory a sample takes in the caller's arrays, beyond this table (for the budget).

    Returns
    -------
    (ndarray (n, len(indices)), ndarray (n,) of int)
    """
    need = upper * (8 * (len(indices) + 1) + bytes_per_row)
    budget.check(need, f"reading {path} ({upper} data lines)", "use a shorter or coarser trajectory")
    table = np.empty((upper, len(indices)))
    lines = np.empty(upper, dtype=np.int64)
    n = 0
    while True:
        block, at = [], []
        for i, row in numbered:
            block.append(row)
            at.append(i)
            if len(block) == CHUNK_ROWS:
                break
        if not block:
            break
        if n + len(block) > upper:  # (cannot happen: every row ends a line) pragma: no cover
            raise TableError(f"{path}: more rows than lines")
        values = _numeric_columns(block, width, indices)
        if values is None:
            _first_bad_cell(path, block, at, width, indices, names)
        table[n:n + len(block)] = values
        lines[n:n + len(block)] = at
        n += len(block)
        if len(block) < CHUNK_ROWS:
            break
    return table[:n], lines[:n]
