"""The parsed description's types: what :func:`parakin.mechanisms.spec.parse_description` returns.

Frozen dataclasses, one per table of a description (:mod:`parakin.mechanisms.spec` reads
and checks the TOML into them; "Description format" in the documentation is the
reference): :class:`MechanismSpec` holds the parameters, the pose (:class:`PoseSpec`,
:class:`Coordinate`), the limbs (:class:`LimbSpec` with its :class:`JointSpec`), the
parameters' conditions (:class:`ConditionSpec`), the bodies and gravity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from parakin.mechanisms import bodies as _bodies
from parakin.mechanisms import limit_table as _joint_limits
from parakin.mechanisms.expr import Expr

__all__ = ["JOINT_DOF", "Coordinate", "Parameter", "ConditionSpec", "JointSpec", "LimbSpec", "PoseSpec",
           "MechanismSpec"]

JOINT_DOF = {"P": 1, "R": 1, "H": 1, "C": 2, "U": 2, "S": 3}


@dataclass(frozen=True)
class Coordinate:
    name: str
    unit: str  # 'rad' or 'm'
    doc: str = ""


@dataclass(frozen=True)
class Parameter:
    """A geometry parameter: a length (``unit`` 'm') or an angle ('rad'), with its sign range
    (``sign``: 'positive', the default, 'nonnegative' or 'any')."""

    name: str
    default: float
    unit: str = "m"
    doc: str = ""
    sign: str = "positive"

    @property
    def kind(self) -> str:
        """'length' or 'angle'."""
        return "angle" if self.unit == "rad" else "length"


@dataclass(frozen=True)
class ConditionSpec:
    """A condition on the parameters: ``smaller < than`` (both expressions of the
    parameters), e.g. ``abs(b - a) < l3``.  Checked whenever parameter values are
    given (:meth:`parakin.mechanism.Mechanism.geometry`); ``label`` is how messages
    write ``smaller`` (default its expression), ``doc`` why it must hold."""

    smaller: Expr
    than: Expr
    label: str = ""
    unit: str = "m"
    doc: str = ""


@dataclass(frozen=True)
class JointSpec:
    """One joint: ``type`` P, R, H (1 DOF), C (R + P on one axis), U (2 R
    through a point), S (3 R through a point; axes default to the base axes)."""

    type: str
    axes: tuple[Expr, ...]
    point: Expr | None = None
    pitch: Expr | None = None
    actuated: bool = False

    @property
    def dof(self) -> int:
        return JOINT_DOF[self.type]


@dataclass(frozen=True)
class LimbSpec:
    name: str
    lets: tuple[tuple[str, Expr], ...]
    joints: tuple[JointSpec, ...]
    actuator: Expr | None = None  # displacement of the actuated joint (inverse kinematics)
    reach: Expr | None = None  # must be >= 0 where the limb can reach
    reach_doc: str = ""
    shortfall: Expr | None = None  # how much too short [m] when reach < 0 (for messages)
    transmission: Expr | None = None  # dimensionless actuation measure (default: automatic)
    transmission_doc: str = ""
    constraints: tuple[Expr, ...] = ()  # = 0, determine the constrained coordinates
    restriction: tuple[Expr, ...] = ()  # twists of restriction (ScrewTerm expressions)
    reference: Expr | None = None  # point the limb's screws are referred to (default: last joint's)
    wrenches: tuple[Expr, ...] = ()  # optional closed-form reciprocal basis (checked), else automatic
    bodies: tuple = ()  # moving links (bodies.BodySpec), for the dynamics
    limits: _joint_limits.JointLimitSpec = _joint_limits.JointLimitSpec()  # stroke and passive ranges
    path: str = ""  # its [[limbs]] table in the file ("limbs[0]"), for the line of an error (locate.py)
    compliance: object = None  # actuator springs and beams (compliance.LimbCompliance), for the elastostatics

    @property
    def n(self) -> int:
        """Connectivity: number of 1-DOF joints."""
        return sum(j.dof for j in self.joints)

    @property
    def actuated(self) -> bool:
        return any(j.actuated for j in self.joints)

    @property
    def actuated_type(self) -> str | None:
        """'P', 'R' or 'H' for the actuated joint (its displacement is m or rad), None if passive."""
        return next((j.type for j in self.joints if j.actuated), None)


@dataclass(frozen=True)
class PoseSpec:
    coordinates: tuple[Coordinate, ...]
    R: Expr
    r: Expr
    constrained: tuple[str, ...] = ()
    solution: tuple[tuple[str, Expr], ...] = ()  # closed forms of the constrained coordinates (optional)
    home: tuple[tuple[str, float], ...] = ()  # selects the assembly mode among constraint solutions
    # how forward kinematics reports a pose that several g describe (pose.canonical):
    periodic: tuple[str, ...] = ()  # angles reported in (-pi, pi]
    nonnegative: str | None = None  # a coordinate reported >= 0, by the map `flip` to the same pose
    flip: tuple[tuple[str, Expr], ...] = ()


@dataclass(frozen=True)
class MechanismSpec:
    """A parsed, checked description (see :mod:`parakin.mechanisms.spec` and "Description format" in the
    documentation).

    Attributes
    ----------
    name, title : str
        Identifier (names generated files and C symbols) and title.
    family : int
        1: f constrained actuated limbs; 2: f unconstrained ones plus one constrained passive limb.
    parameters : tuple of Parameter
        Geometry parameters with defaults and units.
    length : str
        The parameter that is the characteristic length.
    pose : PoseSpec
        Coordinates, R and r of the platform, constrained coordinates, canonical chart.
    limbs : tuple of LimbSpec
        The limbs, from the base.
    workspace : tuple of (str, float, float)
        Coordinate ranges for samples and maps.
    conditions : tuple of ConditionSpec
        Conditions every set of parameter values must meet.
    description, source, text : str
        Free text, where it was read from, the file's text.
    platform : BodySpec or None
        The platform body, for the dynamics (None: no bodies declared).
    gravity : tuple of float
        Gravitational acceleration [m/s^2] on base axes.
    """

    name: str
    title: str
    family: int
    parameters: tuple[Parameter, ...]
    length: str
    pose: PoseSpec
    limbs: tuple[LimbSpec, ...]
    workspace: tuple[tuple[str, float, float], ...] = ()
    conditions: tuple[ConditionSpec, ...] = ()
    description: str = ""
    source: str = ""
    text: str = field(default="", repr=False)  # the description file's text (hashed into generated/)
    platform: object = None  # the platform body (bodies.BodySpec), for the dynamics
    gravity: tuple = _bodies.DEFAULT_GRAVITY  # m/s^2 on base axes

    @property
    def bodies(self) -> tuple:
        """Every moving body: the platform first, then each limb's links from the base."""
        if self.platform is None:
            return ()
        return (self.platform,) + tuple(b for lb in self.limbs for b in lb.bodies)

    @property
    def f(self) -> int:
        return sum(1 for lb in self.limbs if lb.actuated)

    @property
    def N(self) -> int:
        """Rows of J: f + sum(6 - n_i)."""
        return self.f + sum(6 - lb.n for lb in self.limbs)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.pose.coordinates)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def defaults(self) -> dict[str, float]:
        """The parameters' default values.

        Returns
        -------
        dict of str to float
            By parameter name [m or rad].
        """
        return {p.name: p.default for p in self.parameters}
