"""Figures (need matplotlib: ``pip install parakin[plot]``): the paper's Fig. 4
(:mod:`~parakin.plots.fig4`), dynamics, retiming and workspace maps, and animations of a
mechanism along a motion (:mod:`~parakin.plots.animate`).
"""
