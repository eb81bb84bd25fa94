"""Deprecated path: :mod:`parakin.parallel` is now :mod:`parakin.screws.parallel` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.screws.parallel"
alias(__name__, __moved_to__)
