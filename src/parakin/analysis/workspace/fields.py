"""The fields of a workspace map: the status codes and their reasons, the quantities with
their units, and the groups of quantities that need the same evaluation."""

from __future__ import annotations

import numpy as np

REACHABLE, UNREACHABLE, ACTUATION_SINGULARITY, CONSTRAINT_SINGULARITY, OVERFLOW, JOINT_LIMIT = 0, 1, 2, 3, 4, 5
# code -> (name, reason)
STATUS = {
    REACHABLE: ("reachable", "every limb reaches, no singularity"),
    UNREACHABLE: ("unreachable", "a limb cannot reach the pose"),
    ACTUATION_SINGULARITY: ("actuation singularity", "a limb's transmission measure <= singularity_tol"),
    CONSTRAINT_SINGULARITY: ("constraint singularity",
                             "J rank-deficient (QR pivot ratio <= singularity_tol), every limb transmitting"),
    OVERFLOW: ("overflow", "not finite in double precision"),
    JOINT_LIMIT: ("joint at limit", "every limb reaches, a joint is beyond its declared limit"),
}

# quantity -> (unit, description)
QUANTITIES = {
    "condition": ("1", "condition number of the unit-scaled J (Mechanism.conditioning)"),
    "transmission": ("1", "smallest transmission measure of the limbs (actuation singularity at 0)"),
    "pivot_ratio": ("1", "QR pivot ratio of the unit-scaled J (an upper bound of 1/cond; singular at 0)"),
    "speed_translation": ("m/s", "largest speed of O' in every direction at zero rotation (rate limits)"),
    "speed_rotation": ("rad/s", "largest angular speed in every direction (rate limits)"),
    "acceleration_translation": ("m/s^2", "largest acceleration of O' in every direction from rest, at zero "
                                           "rotation (acceleration limits)"),
    "acceleration_rotation": ("rad/s^2", "largest angular acceleration in every direction from rest "
                                         "(acceleration limits)"),
    "force_hold": ("N", "largest actuator force holding the pose at rest against gravity and the tool wrench"),
    "force_acceleration_translation": ("m/s^2", "largest acceleration of O' in every direction from rest, at "
                                                "zero rotation, that the force limits allow with the load held"),
    "force_acceleration_rotation": ("rad/s^2", "largest angular acceleration in every direction from rest that "
                                               "the force limits allow with the load held"),
    "stroke_margin": ("m", "smallest distance of an actuator to an end of its stroke (< 0 beyond it; rad for a "
                           "revolute actuator)"),
    "joint_margin": ("rad", "smallest distance of a passive joint angle to an end of its range (< 0 beyond it)"),
    "stiffness_translation": ("N/m", "smallest stiffness of O' against a force in any direction (Mechanism."
                                     "stiffness_measures, the description's compliance)"),
    "stiffness_rotation": ("N m/rad", "smallest stiffness of the platform against a couple about any axis"),
    "stiffness_tool_axial": ("N/m", "stiffness of O' against a force along the platform's z axis (the tool's)"),
    "stiffness_tool_lateral": ("N/m", "smallest stiffness of O' against a force across the platform's z axis"),
    "lowest_frequency": ("Hz", "lowest natural frequency of the platform on the elastic limbs (Mechanism."
                               "natural_frequencies, massless limbs)"),
}
KINEMATIC = ("condition", "transmission", "pivot_ratio")
CAPABILITY = ("speed_translation", "speed_rotation", "acceleration_translation", "acceleration_rotation")
FORCE = ("force_hold", "force_acceleration_translation", "force_acceleration_rotation")  # need the dynamics
LIMITS = ("stroke_margin", "joint_margin")  # need declared joint limits
STIFFNESS = ("stiffness_translation", "stiffness_rotation", "stiffness_tool_axial", "stiffness_tool_lateral",
             "lowest_frequency")
# the integer fields of every map, before the quantities (float64)
_INT_FIELDS = {"status": np.int8, "limb": np.int8, "limbs": np.uint32, "joint": np.int16}
