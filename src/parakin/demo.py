"""A small demo of the generic engine: the 3-PRS assembled from generic limbs.

``python -m parakin.demo`` prints J, and the actuator rates and accelerations
of the Sprint Z3 for one platform motion, from Eqs. 6 and 18.
"""

from __future__ import annotations

import numpy as np

from ._backend import NUMPY
from .parallel import Limb, ParallelManipulator
from .prs3_screws import limb_screws, rotation_zxz


def sprint_z3_manipulator(psi: float, theta: float, z: float) -> ParallelManipulator:
    """Generic-engine model of the Sprint Z3 (a = 0.25, b = 0.3125, l3 = 0.54 m)
    at (psi, theta, z), using the constrained coordinates of Eqs. 24-26."""
    a, b, l3 = 0.250, 0.3125, 0.540
    R = rotation_zxz(NUMPY, np.float64(psi), np.float64(theta), np.float64(-psi))
    r = (-0.5 * a * np.sin(2 * psi) * (1 - np.cos(theta)),
         -0.5 * a * np.cos(2 * psi) * (1 - np.cos(theta)), z)
    limbs = []
    for i in range(3):
        s = limb_screws(NUMPY, i, R, r, a, b, l3)
        limbs.append(Limb(np.array(s.twists, float), np.array([s.constraint_wrench], float),
                          np.array([s.restriction_twist], float), actuated=0,
                          actuation_wrench=np.array(s.actuation_wrench, float),
                          wrench_basis=np.array(s.wrench_basis, float), name=f"limb {i + 1}"))
    return ParallelManipulator(limbs)


def main() -> None:
    np.set_printoptions(precision=5, suppress=True)
    pm = sprint_z3_manipulator(0.3, np.radians(40), 0.645)
    twist = np.array([0.01, -0.02, 0.0, 0.1, 0.05, 0.2])
    acc = np.array([0.1, 0.0, -0.05, 0.3, -0.2, 0.1])
    print("J = [J_a; J_c] at psi = 0.3 rad, theta = 40 deg, z = 645 mm:\n", pm.J)
    print("q_dot  (Eq. 6)  [m/s]  :", pm.inverse_velocity(twist))
    print("q_ddot (Eq. 18) [m/s^2]:", pm.inverse_acceleration(twist, acc))


if __name__ == "__main__":
    main()
