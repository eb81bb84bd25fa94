"""The generic numeric screw engine: twists and Lie brackets (:mod:`~parakin.screws.screw`),
one limb (:mod:`~parakin.screws.limb`, paper Eqs. 2-5, 10-16), the parallel
manipulator (:mod:`~parakin.screws.parallel`, Eqs. 6-9, 17-20) and a described
mechanism in that engine (:mod:`~parakin.screws.generic_manipulator`).

It is the independent NumPy cross-check of the generated evaluators.
"""
