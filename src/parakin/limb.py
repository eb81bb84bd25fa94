"""Deprecated path: :mod:`parakin.limb` is now :mod:`parakin.screws.limb` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.screws.limb"
alias(__name__, __moved_to__)
