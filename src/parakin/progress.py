"""Progress on stderr for long runs (tqdm): the one helper that ``parakin simulate``,
``parakin retime``, ``parakin workspace`` and :func:`parakin.analysis.workspace.workspace_map` use.

When a bar is shown
    ``show=None`` (the default): only when stderr is a terminal (tqdm's
    ``disable=None``) and only once the run has taken :data:`DELAY_S` seconds,
    so short runs and redirected output stay quiet.  ``show=True``: always,
    from the start (also into a file or a pipe).  ``show=False``: never (the
    commands' ``--quiet``).  The environment variable ``PARAKIN_PROGRESS``
    overrides the default: ``1`` like ``show=True``, ``0`` like ``show=False``.

Bars opened inside :func:`closing` are closed when it ends (cleared if the
command failed, so that the error line stands alone); :func:`note` prints a
line to stderr without breaking a bar that is being shown.
"""

from __future__ import annotations

import contextlib
import os
import sys

__all__ = ["DELAY_S", "ENV", "bar", "Stages", "note", "closing"]

DELAY_S = 1.0  # a bar appears only for runs longer than this (seconds), unless forced
ENV = "PARAKIN_PROGRESS"
MININTERVAL_S = 0.5  # at most two redraws a second
COUNT_FORMAT = "{desc}: {percentage:5.1f}% ({n}/{total} {unit}, {elapsed}<{remaining}) |{bar:20}|"
STAGE_FORMAT = "{desc}: {percentage:5.1f}% ({elapsed}<{remaining}) |{bar:20}|"

_open: list = []  # bars not closed yet (closed by `closing`)


class _Off:
    """The bar of a quiet run: every call does nothing (and tqdm is not imported)."""

    n = 0.0
    total = 0.0

    def update(self, n=1):
        pass

    def set_description_str(self, desc=None, refresh=True):
        pass

    def close(self):
        pass


def _mode(show):
    """'on', 'off' or 'auto' from ``show`` and the environment."""
    if show is False:
        return "off"
    if show is True:
        return "on"
    env = os.environ.get(ENV, "").strip()
    return {"1": "on", "0": "off"}.get(env, "auto")


def bar(total: float, desc: str, unit: str = "", show: bool | None = None, fmt: str | None = None):
    """A progress bar on stderr (a ``tqdm`` instance, or a no-op when quiet).

    Parameters
    ----------
    total : float
        The amount of work (samples, poses, or stage weights).
    desc : str
        The label in front of the bar (e.g. ``"workspace prs3"``).
    unit : str
        What is counted (``"poses"``); empty for a bar over weighted stages.
    show : bool or None
        None: on a terminal, after :data:`DELAY_S` s; True: always; False: never.
    fmt : str, optional
        A tqdm ``bar_format`` (default: counts with ``unit``, else percentages).

    Returns
    -------
    object
        ``update(n)``, ``set_description_str(text)``, ``close()``.
    """
    mode = _mode(show)
    if mode == "off" or (mode == "auto" and not _is_terminal(sys.stderr)):
        return _Off()
    from tqdm.std import tqdm  # here: a quiet run does not pay for the import

    _open[:] = [b for b in _open if not b.disable]  # tqdm's close() sets disable
    b = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=False,
             delay=0.0 if mode == "on" else DELAY_S, mininterval=MININTERVAL_S, leave=True,
             bar_format=fmt or (COUNT_FORMAT if unit else STAGE_FORMAT), dynamic_ncols=True)
    _open.append(b)
    return b


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class Stages:
    """One bar over the stages of a command, each weighted by its expected share
    of the run (the weights only make the percentage and the time left honest;
    they need not be exact).

    ``start(name)`` ends the stage before and shows ``name``; ``advance(fraction)``
    moves within the current stage (for stages done in chunks); ``finish()``
    completes and closes the bar.

    Parameters
    ----------
    desc : str
        The label in front of the bar (``"simulate prs3"``); the current
        stage is shown after it in brackets.
    weights : dict of str to float
        The stages in order, each with its expected cost (seconds, or any
        common unit; negative counts as 0).
    show : bool or None
        As for :func:`bar`.
    """

    def __init__(self, desc: str, weights: dict[str, float], show: bool | None = None):
        self.desc, self.weights = desc, {k: max(float(w), 0.0) for k, w in weights.items()}
        self._bar = bar(sum(self.weights.values()) or 1.0, desc, show=show)
        self._stage, self._start, self._done = None, 0.0, 0.0

    def _to(self, position):
        if position > self._done:
            self._bar.update(position - self._done)
            self._done = position

    def start(self, name: str) -> None:
        """End the current stage and begin ``name`` (a key of the weights; others weigh 0)."""
        if self._stage is not None:
            self._to(self._start + self.weights.get(self._stage, 0.0))
        self._stage, self._start = name, self._done
        self._bar.set_description_str(f"{self.desc} [{name}]")

    def weigh(self, name: str, weight: float) -> None:
        """Set the weight of a stage not started yet (once the size of its work is known)."""
        self.weights[name] = max(float(weight), 0.0)
        self._bar.total = sum(self.weights.values()) or 1.0

    def advance(self, fraction: float) -> None:
        """``fraction`` (0..1) of the current stage is done."""
        if self._stage is not None:
            self._to(self._start + self.weights.get(self._stage, 0.0) * min(max(fraction, 0.0), 1.0))

    def finish(self) -> None:
        """All stages done: the bar at 100 % (left on a shown line) and closed."""
        self._to(sum(self.weights.values()) or 1.0)
        self._bar.set_description_str(self.desc)
        self._bar.close()


def note(message: str) -> None:
    """Print ``message`` on stderr, above a bar that is being shown (else plainly).

    Parameters
    ----------
    message : str
        One line, without its newline.
    """
    shown = [b for b in _open if not b.disable]
    if shown:
        shown[0].write(message, file=sys.stderr)
    else:
        print(message, file=sys.stderr, flush=True)


@contextlib.contextmanager
def closing():
    """Close the bars opened inside the block when it ends: left as they are after
    success, cleared after an error (which is then printed on a line of its own)."""
    before = {id(b) for b in _open}
    ok = False
    try:
        yield
        ok = True
    finally:
        for b in reversed(_open):
            if id(b) not in before and not b.disable:
                if not ok:
                    b.leave = False
                b.close()
        _open[:] = [b for b in _open if not b.disable]
