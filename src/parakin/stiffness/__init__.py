"""Elastostatic stiffness, deflection and natural frequencies of a described parallel manipulator.

:mod:`~parakin.stiffness.compliance` (the run-time compliance values),
:mod:`~parakin.stiffness.model` (each limb as a serial chain of beams and springs,
its passive joints projected out), :mod:`~parakin.stiffness.evaluate` (a batch of
poses, validity), :mod:`~parakin.stiffness.vibration` (deflections, measures,
frequencies) and :mod:`~parakin.stiffness.methods` (the mixin of
:class:`~parakin.mechanism.Mechanism`).  See the documentation page "Stiffness".
"""
