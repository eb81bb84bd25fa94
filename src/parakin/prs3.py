"""The 3-PRS (Sprint Z3 head): kinematics, velocity and acceleration (paper Section IV).

The functions of :class:`parakin.mechanism.Mechanism` for the built-in
description ``prs3`` (``src/parakin/mechanisms/prs3.toml``), with the
geometry as a :class:`Geometry`.  Inputs carry any leading batch shape
``(...)`` and broadcast against each other; SI units (m, rad, s).

Generalized coordinates ``g = (psi, theta, z)``: precession and nutation of
the platform [rad] and height of O' [m]; the constrained ones are
``phi = -psi``, ``x = -(a/2) sin 2psi (1 - cos theta)``,
``y = -(a/2) cos 2psi (1 - cos theta)`` (Eqs. 24-26, solved in derive/).
``J`` rows 0-2 are J_a (actuation wrenches / s1.s3), rows 3-5 J_c
(constraint wrenches / (l3 s1.s3)); ``H`` is layer first.

Keyword arguments (see :mod:`parakin.mechanism`): ``geometry`` (default
:data:`SPRINT_Z3`), ``backend`` ('numpy', 'casadi', 'c'), ``errors``
('raise' or 'mask'), ``singularity_tol`` (default 1e-4, on the rod cosines
s1 . s3_i and on the QR pivot ratio of the unit-scaled J; near
s1 . s3 = 1e-4 the cosine itself, sqrt(1 - s3x^2 - s3y^2), is known to
~1e-8 only).  Returned values are within 1e-6 relative (+ 1e-12 absolute) of
the exact ones; closer to a singularity, or with rates whose products cancel,
an a-posteriori error estimate raises ``SingularConfigurationError`` instead
(see :mod:`parakin.mechanism`, "Accuracy").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _evaluators as ev
from .mechanism import DEFAULT_SINGULARITY_TOL, Masked, Motion, get

__all__ = [
    "Geometry",
    "SPRINT_Z3",
    "Masked",
    "Motion",
    "inverse_kinematics",
    "pose",
    "coordinate_maps",
    "jacobian",
    "hessian",
    "twist",
    "accelerator",
    "inverse_velocity",
    "inverse_acceleration",
    "forward_velocity",
    "forward_acceleration",
    "forward_kinematics",
    "forward_motion",
    "limb_joint_rates",
    "limb_joint_accelerations",
    "motion",
    "conditioning",
    "manipulator",
    "inverse_dynamics",
    "dynamics_regressor",
    "inertial_parameters",
    "wrench_at_point",
    "mechanism",
]


@dataclass(frozen=True)
class Geometry:
    """3-PRS link lengths [m].

    Attributes
    ----------
    a : float
        Platform radius: distance from O' to each spherical joint A_i.
    b : float
        Base radius: distance from O to each slider axis B_i.
    l3 : float
        Rod length |P_i A_i|.
    """

    a: float = 0.250
    b: float = 0.3125
    l3: float = 0.540

    def __post_init__(self):
        for name in ("a", "b", "l3"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ValueError(f"Geometry: {name} must be a number [m], got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"Geometry: {name} must be a positive finite length [m], got {value!r}")
            object.__setattr__(self, name, float(value))
        if abs(self.b - self.a) >= self.l3:
            raise ValueError(
                f"Geometry: |b - a| = {abs(self.b - self.a):g} m must be smaller than l3 = {self.l3:g} m, "
                "otherwise no rod reaches the platform even at theta = 0"
            )

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.a, self.b, self.l3)


SPRINT_Z3 = Geometry()
"""The Sprint Z3 of the paper: a = 250 mm, b = 312.5 mm, l3 = 540 mm."""


def mechanism():
    """The underlying :class:`parakin.mechanism.Mechanism` ('prs3')."""
    return get("prs3")


def _geo(geometry, func):
    if not isinstance(geometry, Geometry):
        raise ValueError(f"{func}: geometry must be a parakin.prs3.Geometry, got {type(geometry).__name__}")
    return geometry


def _wrap(name, doc):
    def f(*args, geometry=SPRINT_Z3, **kw):
        return getattr(mechanism(), name)(*args, geometry=_geo(geometry, name), **kw)

    f.__name__ = f.__qualname__ = name
    f.__doc__ = doc + "\n\n    See :meth:`parakin.mechanism.Mechanism." + name + "` (shapes with n_g = f = 3, N = 6)."
    return f


inverse_kinematics = _wrap("inverse_kinematics", """Slider displacements ``q_i = A_iz - l3 s3z_i`` (Eq. 27), (..., 3) [m].""")
pose = _wrap("pose", """Platform pose (Eqs. 21, 24-26): ``r`` (..., 3) [m], ``R`` (..., 3, 3).""")
coordinate_maps = _wrap("coordinate_maps", """J_v, H_v, J_w, H_w (Eqs. 36-40).""")
jacobian = _wrap("jacobian", """J = [J_a; J_c] (Eq. 29), (..., 6, 6).""")
hessian = _wrap("hessian", """H = [H_a; H_c] (Eqs. 32-33, Fig. 2), (..., 6, 6, 6), layer first.""")
twist = _wrap("twist", """Platform twist (v; w) (..., 6) from (g, g_dot) (Eqs. 36, 39).""")
accelerator = _wrap("accelerator", """Platform accelerator (..., 6) from (g, g_dot, g_ddot) (Eqs. 37, 40).""")
inverse_velocity = _wrap("inverse_velocity", """Actuator rates q_a_dot = J_a $_t (Eq. 6), (..., 3) [m/s].""")
inverse_acceleration = _wrap("inverse_acceleration", """Actuator accelerations (Eq. 18), (..., 3) [m/s^2].""")
forward_velocity = _wrap("forward_velocity", """Platform twist from actuator rates (Eq. 7), (..., 6).""")
forward_acceleration = _wrap("forward_acceleration", """Platform accelerator from actuator rates and accelerations (Eq. 19).""")
forward_kinematics = _wrap("forward_kinematics", """Pose g from slider positions q (Newton's method), (..., 3).""")
limb_joint_rates = _wrap("limb_joint_rates", """Joint rates per limb (Eq. 8), (..., 3, 6): slider, revolute, S (s3, s2, s3 x s2), restriction.""")
limb_joint_accelerations = _wrap("limb_joint_accelerations", """Joint accelerations per limb (Eq. 20), (..., 3, 6).""")
forward_motion = _wrap("forward_motion", """Pose g, twist, accelerator and acceleration from slider positions, rates and accelerations alone.""")
motion = _wrap("motion", """q, q_a_dot, q_a_ddot, twist and ordinary acceleration along a path, in one evaluation.""")
conditioning = _wrap("conditioning", """Condition number of the unit-scaled J, (...): unit-independent.""")
manipulator = _wrap("manipulator", """The 3-PRS in the generic engine (ParallelManipulator).""")
inverse_dynamics = _wrap("inverse_dynamics", """Actuator forces [N], constraint intensities [N m] and powers [W] (rigid-body dynamics; illustrative Sprint Z3 inertia by default).""")
dynamics_regressor = _wrap("dynamics_regressor", """Regressor Y (..., 3, 70) with force = Y @ pi (platform, then carriage i and rod i per limb).""")
inertial_parameters = _wrap("inertial_parameters", """The 70 inertial parameters (10 per body) of the platform, carriages and rods.""")
wrench_at_point = _wrap("wrench_at_point", """Wrench at O' of a force at a platform point (e.g. the tool tip), (..., 6).""")

__all__ += ["DEFAULT_SINGULARITY_TOL", "ev"]
