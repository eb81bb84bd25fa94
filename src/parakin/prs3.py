"""The 3-PRS (Sprint Z3 head): kinematics, velocity and acceleration (paper Section IV).

:class:`Prs3` is the generic :class:`parakin.mechanism.Mechanism` of the
built-in description ``prs3`` (``parakin/mechanisms/prs3.toml`` in the package), with
its parameters as a :class:`Geometry` (default :data:`SPRINT_Z3`) and its
references -- the way a named robot of Robotics Toolbox (``Puma560``) is a
subclass of its generic class carrying its parameters.  The module-level
functions are the bound methods of one instance, :data:`SPRINT_Z3_HEAD`, so
``prs3.inverse_acceleration(g, g_dot, g_ddot)`` is
``SPRINT_Z3_HEAD.inverse_acceleration(...)``, with the same signature and
docstring.  Inputs carry any leading batch shape ``(...)`` and broadcast
against each other; SI units (m, rad, s); n_g = f = 3, N = 6.

Generalized coordinates ``g = (psi, theta, z)``: precession and nutation of
the platform [rad] and height of O' [m]; the constrained ones are
``phi = -psi``, ``x = -(a/2) sin 2psi (1 - cos theta)``,
``y = -(a/2) cos 2psi (1 - cos theta)`` (Eqs. 24-26, solved in derive/).
``J`` rows 0-2 are J_a (actuation wrenches / s1.s3), rows 3-5 J_c
(constraint wrenches / (l3 s1.s3)); ``H`` is layer first.

Keyword arguments (see :mod:`parakin.mechanism`): ``geometry`` (default
:data:`SPRINT_Z3`), ``backend`` ('auto', the default, or 'numpy', 'casadi', 'c'), ``errors``
('raise' or 'mask'), ``singularity_tol`` (default 1e-4, on the rod cosines
s1 . s3_i and on the QR pivot ratio of the unit-scaled J; near
s1 . s3 = 1e-4 the cosine itself, sqrt(1 - s3x^2 - s3y^2), is known to
~1e-8 only).  Returned values are within 1e-6 relative (+ 1e-12 absolute) of
the exact ones; closer to a singularity, or with rates whose products cancel,
an a-posteriori error estimate raises ``SingularConfigurationError`` instead
(see :mod:`parakin.core.accuracy`).
"""

from __future__ import annotations

from parakin.core.parameters import Parameters, check_parameters
from parakin.mechanism import DEFAULT_SINGULARITY_TOL, Masked, Mechanism, Motion
from parakin.mechanisms import load
from parakin.results import Dynamics, ForwardMotion

__all__ = [
    "Prs3",
    "Geometry",
    "SPRINT_Z3",
    "SPRINT_Z3_HEAD",
    "DEFAULT_SINGULARITY_TOL",
    "Masked",
    "Motion",
    "ForwardMotion",
    "inverse_kinematics",
    "pose",
    "constrained_coordinates",
    "coordinate_maps",
    "jacobian",
    "actuator_jacobian",
    "hessian",
    "twist",
    "accelerator",
    "inverse_velocity",
    "inverse_acceleration",
    "forward_velocity",
    "forward_accelerator",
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
    "stiffness",
    "deflection",
    "natural_frequencies",
    "stiffness_measures",
    "Dynamics",
    "mechanism",
]

_SPEC = load("prs3")


class Geometry(Parameters):
    """3-PRS link lengths [m], checked (positive, and ``|b - a| < l3``).

    The condition comes from the description (``[[conditions]]`` of
    prs3.toml), checked by :func:`parakin.core.parameters.check_parameters` like
    every mechanism's parameters.

    Parameters
    ----------
    a : float
        Platform radius: distance from O' to each spherical joint A_i [m].
    b : float
        Base radius: distance from O to each slider axis B_i [m].
    l3 : float
        Rod length |P_i A_i| [m].

    Raises
    ------
    ValueError
        A value that is not a positive finite number, or ``|b - a| >= l3``
        (no rod reaches the platform even at theta = 0).
    """

    __slots__ = ()

    def __init__(self, a: float = 0.250, b: float = 0.3125, l3: float = 0.540) -> None:
        super().__init__(_SPEC.parameter_names, check_parameters(_SPEC, {"a": a, "b": b, "l3": l3}, "Geometry"))


SPRINT_Z3 = Geometry()
"""The Sprint Z3 of the paper: a = 250 mm, b = 312.5 mm, l3 = 540 mm."""


class Prs3(Mechanism):
    """The 3-PRS parallel manipulator (Sprint Z3 spindle head, paper Section IV).

    Three limbs P-R-S: an actuated slider along the base's z axis at B_i, a
    revolute joint tangent to the base circle, a spherical joint at A_i on the
    platform; beta_i = 330, 210, 90 deg.  Its :meth:`geometry` is a
    :class:`Geometry`; every method is that of :class:`parakin.mechanism.Mechanism`.

    Attributes
    ----------
    parameters_class : type
        :class:`Geometry`, what :meth:`geometry` returns.
    references : tuple of str
        The paper and the machine the description and its defaults come from.
    """

    parameters_class = Geometry
    parameters_kind = "parakin.prs3.Geometry (prs3.Geometry(a=..., b=..., l3=...))"
    references = (
        "M. Nigatu, A. Singh, S. Seid, Acceleration Analysis of 3DOF Parallel Manipulators (Section IV: "
        "the 3-PRS, Eqs. 21-44, Fig. 4)",
        "T. Huang et al., generalized Jacobian of lower-mobility parallel manipulators (Eqs. 2-8)",
        "Sprint Z3 head (DS Technologie): a = 250 mm, b = 312.5 mm, l3 = 540 mm",
    )

    def __init__(self) -> None:
        super().__init__("prs3")


SPRINT_Z3_HEAD = Prs3()
"""The 3-PRS with the Sprint Z3's geometry as default; the module's functions are its methods."""


def mechanism() -> Prs3:
    """The :class:`Prs3` instance whose methods this module's functions are.

    Returns
    -------
    Prs3
        :data:`SPRINT_Z3_HEAD`.
    """
    return SPRINT_Z3_HEAD


inverse_kinematics = SPRINT_Z3_HEAD.inverse_kinematics
pose = SPRINT_Z3_HEAD.pose
constrained_coordinates = SPRINT_Z3_HEAD.constrained_coordinates
coordinate_maps = SPRINT_Z3_HEAD.coordinate_maps
jacobian = SPRINT_Z3_HEAD.jacobian
actuator_jacobian = SPRINT_Z3_HEAD.actuator_jacobian
hessian = SPRINT_Z3_HEAD.hessian
twist = SPRINT_Z3_HEAD.twist
accelerator = SPRINT_Z3_HEAD.accelerator
inverse_velocity = SPRINT_Z3_HEAD.inverse_velocity
inverse_acceleration = SPRINT_Z3_HEAD.inverse_acceleration
forward_velocity = SPRINT_Z3_HEAD.forward_velocity
forward_accelerator = SPRINT_Z3_HEAD.forward_accelerator
forward_acceleration = SPRINT_Z3_HEAD.forward_acceleration
forward_kinematics = SPRINT_Z3_HEAD.forward_kinematics
forward_motion = SPRINT_Z3_HEAD.forward_motion
limb_joint_rates = SPRINT_Z3_HEAD.limb_joint_rates
limb_joint_accelerations = SPRINT_Z3_HEAD.limb_joint_accelerations
motion = SPRINT_Z3_HEAD.motion
conditioning = SPRINT_Z3_HEAD.conditioning
manipulator = SPRINT_Z3_HEAD.manipulator
inverse_dynamics = SPRINT_Z3_HEAD.inverse_dynamics
dynamics_regressor = SPRINT_Z3_HEAD.dynamics_regressor
inertial_parameters = SPRINT_Z3_HEAD.inertial_parameters
wrench_at_point = SPRINT_Z3_HEAD.wrench_at_point
stiffness = SPRINT_Z3_HEAD.stiffness
deflection = SPRINT_Z3_HEAD.deflection
natural_frequencies = SPRINT_Z3_HEAD.natural_frequencies
stiffness_measures = SPRINT_Z3_HEAD.stiffness_measures
bind = SPRINT_Z3_HEAD.bind
