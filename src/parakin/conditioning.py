"""Deprecated path: :mod:`parakin.conditioning` is now :mod:`parakin.kinematics.conditioning` (this alias goes after 0.4)."""

from parakin._moved import alias

__moved_to__ = "parakin.kinematics.conditioning"
alias(__name__, __moved_to__)
