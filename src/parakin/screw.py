"""Deprecated path: :mod:`parakin.screw` is now :mod:`parakin.screws.screw` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.screws.screw"
alias(__name__, __moved_to__)
