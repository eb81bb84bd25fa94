"""Old import paths that keep working for one release: each warns once and is its new module.

``parakin.trajectory`` and the other paths documented in 0.3 moved into subpackages
(0.4).  A thin module at the old path calls :func:`alias` with the new path: the old
name then *is* the new module in ``sys.modules`` (so ``monkeypatch`` and ``is`` see one
object), and one :class:`DeprecationWarning` says where the name went.  A module runs
once per process, so the warning comes once per path.
"""

from __future__ import annotations

import importlib
import sys
import warnings

__all__ = ["alias", "warn_moved"]


def _caller_stacklevel() -> int:
    """The stack level of the first frame outside the import machinery, this module and the
    alias modules, so that the warning names the user's ``import`` line.  (``warnings.warn``
    does not count importlib's own frames in ``stacklevel``, so neither does this.)"""
    level, frame = 2, sys._getframe(2)
    while frame is not None:
        name = frame.f_code.co_filename
        internal = name.startswith("<frozen importlib")
        if not internal and name != __file__ and "__moved_to__" not in frame.f_globals:
            return level
        level += 0 if internal else 1
        frame = frame.f_back
    return level


def warn_moved(old: str, new: str) -> None:
    """One DeprecationWarning: ``old`` is now ``new`` (removed in the release after 0.4)."""
    warnings.warn(f"{old} moved to {new}; import it from there ({old} is removed after 0.4)",
                  DeprecationWarning, stacklevel=_caller_stacklevel())


def alias(old: str, new: str) -> None:
    """Make the module ``old`` (being imported now) the module ``new``, with one warning."""
    warn_moved(old, new)
    sys.modules[old] = importlib.import_module(new)
