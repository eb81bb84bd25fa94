"""Kinematics of a described mechanism: the methods from the pose (:mod:`~parakin.kinematics.inverse`),
from the actuators (:mod:`~parakin.kinematics.forward`), forward position kinematics by
Newton's method (:mod:`~parakin.kinematics.newton`) and the conditioning map
(:mod:`~parakin.kinematics.conditioning`).
"""
