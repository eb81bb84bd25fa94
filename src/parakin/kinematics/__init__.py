"""Kinematics of a described mechanism: the methods from the pose (:mod:`~parakin.kinematics.inverse`),
from the actuators (:mod:`~parakin.kinematics.forward`), forward position kinematics by
Newton's method (:mod:`~parakin.kinematics.newton`), the conditioning map
(:mod:`~parakin.kinematics.conditioning`), every link's frame at a pose
(:mod:`~parakin.kinematics.link_frames`) and the 3D view ``mech.plot``
(:mod:`~parakin.kinematics.view`).
"""
