"""Deprecated path: :mod:`parakin.workspace` is now :mod:`parakin.analysis.workspace` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.analysis.workspace"
alias(__name__, __moved_to__)
