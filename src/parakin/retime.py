"""Deprecated path: :mod:`parakin.retime` is now :mod:`parakin.analysis.retime` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.analysis.retime"
alias(__name__, __moved_to__)
