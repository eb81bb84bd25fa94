"""Deprecated path: :mod:`parakin.trajectory` is now :mod:`parakin.analysis.trajectory` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.analysis.trajectory"
alias(__name__, __moved_to__)
