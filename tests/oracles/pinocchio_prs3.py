"""Sprint Z3 3-PRS inverse dynamics through Pinocchio: an independent oracle.

The mechanism (paper Section IV, conventions in shared/paper/NOTES.md) is built
as a Pinocchio kinematic tree from its geometry alone, without parakin's
Jacobians, Hessians or screws:

* the platform is a free-flyer joint whose frame is O' with the platform axes
  (position r, orientation R = Rz(psi) Rx(theta) Rz(phi));
* limb i is a prismatic joint along s1 = +z at B_i (the actuated slider; its
  coordinate is q_i, the carriage moves with it) followed by a revolute joint
  about s2_i at the slider point P_i = B_i + q_i s1, carrying the rod P_i A_i;
* each spherical joint A_i is a CONTACT_3D loop closure
  (``pinocchio.RigidConstraintModel``) between the platform point a_i0 (on
  platform axes) and the rod's far end: a point-on-point constraint is exactly
  a massless spherical joint.

Tree: 6 + 3 x 2 = 12 velocity coordinates, 3 x 3 = 9 constraint rows, so 3
degrees of freedom, and the square matrix K = [J_c; S] (S selects the three
slider rates) is regular away from singularities.

A consistent state (q, v, a) of all tree joints comes from a platform motion
(g, g_dot, g_ddot), g = (psi, theta, z):

* positions from the closed form (Eqs. 24-26 and the rod direction s3_i);
* slider rates q_a_dot, q_a_ddot by CasADi AD of the closed-form inverse
  kinematics q_a(g) (exact up to rounding; no Jacobian of the mechanism);
* all other rates from Pinocchio's own constraint Jacobian: K v = (0, q_a_dot),
  K a = (-drift, q_a_ddot), drift = the classical acceleration of the
  platform point minus that of the rod end at zero joint acceleration.

Inverse dynamics with the loops closed, for the actuator forces tau and the
constraint forces lambda (passive joint torques zero):

    RNEA(q, v, a, f_ext) = M a + h - J_ext^T f_ext = S^T tau + J_c^T lambda,

i.e. K^T (lambda, tau) = RNEA, one 12 x 12 solve.  ``tau_i`` is the force the
actuator exerts on carriage i along +s1 [N] (the prismatic joint transmits
everything else as a guide reaction, which does no work along s1);
``lambda_i`` (3,) is the force limb i's spherical joint A_i exerts on the
platform, on base axes [N] (J_c rows are point-velocity differences platform
minus rod, LOCAL_WORLD_ALIGNED, so J_c^T lambda applies +lambda_i to the
platform and -lambda_i to rod i).

Units SI throughout; the pose angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np
import pinocchio as pin

from parakin.errors import SingularConfigurationError, UnreachablePoseError

__all__ = [
    "GEOMETRY",
    "BETA",
    "Prs3Inertia",
    "SPRINT_Z3_INERTIA",
    "State",
    "InverseDynamics",
    "Prs3Pinocchio",
    "closed_form",
    "actuator_rates",
    "inverse_dynamics",
]

#: Sprint Z3 geometry (a, b, l3) [m], paper Section IV.
GEOMETRY = (0.25, 0.3125, 0.54)
#: beta_i = 330, 210, 90 deg [rad]: directions of B_i on the base and A_i on the platform.
BETA = np.radians([330.0, 210.0, 90.0])

#: Condition number of K = [J_c; S] above which a pose is reported singular.
#: Inside the Sprint Z3 workspace (theta <= 45 deg, z in [0.5, 0.75] m) cond(K)
#: stays below ~1e2; 1e8 leaves ~8 significant digits in the solved rates.
COND_LIMIT = 1e8


@dataclass(frozen=True)
class Prs3Inertia:
    """Inertial parameters of the moving bodies (issue 13's illustrative defaults).

    Attributes
    ----------
    platform_mass : float
        Platform with spindle [kg].
    platform_com : tuple of 3 floats
        Centre of mass from O' on platform axes [m].
    platform_inertia : tuple of 3 floats, or 3 x 3 nested sequence
        Inertia about the centre of mass on platform axes [kg m^2]: the diagonal, or
        the full symmetric tensor.
    carriage_mass : float
        Each slider carriage [kg]; it only translates along s1, so it has no
        rotational inertia.
    rod_mass, rod_radius : float
        Each rod, a uniform solid cylinder of length l3 from P_i to A_i [kg], [m].
    """

    platform_mass: float = 60.0
    platform_com: tuple[float, float, float] = (0.0, 0.0, 0.10)
    platform_inertia: tuple = (2.5, 2.5, 1.2)
    carriage_mass: float = 15.0
    rod_mass: float = 5.0
    rod_radius: float = 0.02

    def __post_init__(self):
        masses = (self.platform_mass, self.carriage_mass, self.rod_mass, self.rod_radius)
        if not all(math.isfinite(x) for x in masses) or self.platform_mass <= 0 or min(masses) < 0:
            raise ValueError(f"masses and rod radius must be finite, platform mass > 0, others >= 0: {masses}")
        if np.shape(self.platform_com) != (3,) or not np.all(np.isfinite(self.platform_com)):
            raise ValueError(f"platform_com must be 3 finite numbers, got {self.platform_com!r}")
        I = self.platform_inertia_matrix()
        if I.shape != (3, 3) or not np.all(np.isfinite(I)) or not np.allclose(I, I.T, rtol=0, atol=1e-12 * np.abs(I).max()):
            raise ValueError(f"platform_inertia must be 3 moments or a symmetric 3 x 3 tensor, got {I.tolist()}")
        p = np.linalg.eigvalsh(I)
        tol = 1e-12 * max(p.max(), 0.0)
        if p.min() < -tol or p[0] + p[1] < p[2] - tol:
            raise ValueError(f"platform inertia {p} [kg m^2] is not physical (moments >= 0, triangle inequality)")

    def platform_inertia_matrix(self) -> np.ndarray:
        """Platform inertia about its centre of mass (3, 3) on platform axes [kg m^2]."""
        I = np.array(self.platform_inertia, dtype=float)
        return np.diag(I) if I.shape == (3,) else I

    def total_mass(self) -> float:
        """Mass of all moving bodies [kg]."""
        return self.platform_mass + 3 * (self.carriage_mass + self.rod_mass)


SPRINT_Z3_INERTIA = Prs3Inertia()


class State(NamedTuple):
    """A consistent state of the Pinocchio tree for one platform motion sample.

    ``q`` (13,) tree configuration (free flyer r, quaternion xyzw; then slider,
    rod angle per limb), ``v`` (12,), ``a`` (12,) tree velocity and acceleration
    (free flyer in its LOCAL frame), ``q_a``, ``q_a_dot``, ``q_a_ddot`` (3,) the
    slider coordinates [m], rates [m/s] and accelerations [m/s^2].
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    q_a: np.ndarray
    q_a_dot: np.ndarray
    q_a_ddot: np.ndarray


class InverseDynamics(NamedTuple):
    """``force`` (3,) actuator force on carriage i along +s1 [N];
    ``constraint_force`` (3, 3) force of spherical joint A_i on the platform, row i,
    base axes [N]."""

    force: np.ndarray
    constraint_force: np.ndarray


# --- closed-form kinematics, generic over numpy (float, complex) and casadi SX -----------
def _matmul3(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _rz(c, s):
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def _rx(c, s):
    return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]


def closed_form(g, m=np, geometry=GEOMETRY):
    """Platform pose and limb positions of the 3-PRS from g (paper Eqs. 21, 24-26).

    Plain expressions, so that ``m`` may be ``numpy`` (floats, or complex for
    complex-step differentiation) or ``casadi`` (SX, for AD).

    Parameters
    ----------
    g : sequence of 3 scalars
        (psi, theta, z) [rad, rad, m].
    m : module
        Provides sin, cos, sqrt (``numpy`` or ``casadi``).
    geometry : (a, b, l3)
        [m].

    Returns
    -------
    r : list of 3
        O' on base axes [m] (x, y of Eqs. 25-26).
    R : 3 x 3 nested list
        Platform orientation Rz(psi) Rx(theta) Rz(-psi) (Eq. 21 with phi = -psi, Eq. 24).
    q : list of 3
        Slider coordinates q_i = A_iz - l3 s3_iz [m].
    s3 : list of 3 lists of 3
        Unit rod directions from P_i to A_i, s3z = +sqrt(1 - s3x^2 - s3y^2).
    """
    a, b, l3 = geometry
    psi, theta, z = g[0], g[1], g[2]
    cp, sp, ct, st = m.cos(psi), m.sin(psi), m.cos(theta), m.sin(theta)
    R = _matmul3(_matmul3(_rz(cp, sp), _rx(ct, st)), _rz(cp, -sp))
    r = [-(a / 2) * m.sin(2 * psi) * (1 - ct), -(a / 2) * m.cos(2 * psi) * (1 - ct), z]
    q, s3 = [], []
    for beta in BETA:
        cb, sb = math.cos(beta), math.sin(beta)
        A = [r[k] + a * (R[k][0] * cb + R[k][1] * sb) for k in range(3)]
        sx, sy = (A[0] - b * cb) / l3, (A[1] - b * sb) / l3
        sz = m.sqrt(1 - sx * sx - sy * sy)
        s3.append([sx, sy, sz])
        q.append(A[2] - l3 * sz)
    return r, R, q, s3


def _vee(S):
    return ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]) / 2


def _kinematics_function(geometry):
    """CasADi function (g, g_dot, g_ddot) -> positions and their AD time derivatives.

    Outputs: q_a, q_a_dot, q_a_ddot (3), s3 (3 x 3, rows per limb), r, r_dot,
    r_ddot (3), R (3 x 3), w, w_dot (3) with hat(w) = R_dot R^T on base axes.
    Time derivatives by forward AD (``jtimes``) of the closed form along the
    motion: d/dt f(g) = f_g g_dot, d/dt f(g, g_dot) = f_g g_dot + f_gdot g_ddot.
    """
    g, gd, gdd = ca.SX.sym("g", 3), ca.SX.sym("g_dot", 3), ca.SX.sym("g_ddot", 3)
    r, R, q, s3 = closed_form([g[0], g[1], g[2]], ca, geometry)
    r, q = ca.vertcat(*r), ca.vertcat(*q)
    R = ca.vertcat(*[ca.horzcat(*row) for row in R])
    S3 = ca.vertcat(*[ca.horzcat(*row) for row in s3])

    def ddt(f, *, rate_dependent=False):
        d = ca.jtimes(f, g, gd)
        return d + ca.jtimes(f, gd, gdd) if rate_dependent else d

    qd, rd = ddt(q), ddt(r)
    qdd, rdd = ddt(qd, rate_dependent=True), ddt(rd, rate_dependent=True)
    Rd = ca.reshape(ddt(ca.reshape(R, 9, 1)), 3, 3)
    w = _vee(Rd @ R.T)
    wd = ddt(w, rate_dependent=True)
    return ca.Function(
        "prs3_closed_form_motion",
        [g, gd, gdd],
        [q, qd, qdd, S3, r, rd, rdd, R, w, wd],
        ["g", "g_dot", "g_ddot"],
        ["q_a", "q_a_dot", "q_a_ddot", "s3", "r", "r_dot", "r_ddot", "R", "w", "w_dot"],
    )


def _vector(x, n, name):
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} real numbers, got {x!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


# --- the Pinocchio model ------------------------------------------------------------------
class Prs3Pinocchio:
    """The 3-PRS as a Pinocchio tree with three CONTACT_3D loop closures.

    Model and data are built once and reused by every call (not thread-safe).

    Parameters
    ----------
    geometry : (a, b, l3)
        Platform radius, base radius, rod length [m].
    inertia : Prs3Inertia
        Masses and inertias of the moving bodies.
    """

    def __init__(self, geometry=GEOMETRY, inertia: Prs3Inertia = SPRINT_Z3_INERTIA):
        a, b, l3 = (float(x) for x in geometry)
        if not all(math.isfinite(x) and x > 0 for x in (a, b, l3)):
            raise ValueError(f"geometry (a, b, l3) must be positive lengths in m, got {geometry!r}")
        self.geometry, self.inertia = (a, b, l3), inertia
        model = pin.Model()
        self.platform = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        model.appendBodyToJoint(
            self.platform,
            pin.Inertia(
                inertia.platform_mass,
                np.array(inertia.platform_com, float),
                inertia.platform_inertia_matrix(),
            ),
            pin.SE3.Identity(),
        )
        m, rad = inertia.rod_mass, inertia.rod_radius
        rod_inertia = np.diag([m * (3 * rad**2 + l3**2) / 12] * 2 + [m * rad**2 / 2])
        self.sliders, self.rods, self.u = [], [], []
        self.a0 = []  # a_i0: A_i on platform axes from O'
        for i, beta in enumerate(BETA, start=1):
            cb, sb = math.cos(beta), math.sin(beta)
            # Slider frame at B_i, x along s2_i = Rz(beta - 90 deg) e_x, z = s1: the
            # prismatic joint moves along z, the revolute turns about x at P_i.
            place = pin.SE3(pin.utils.rotate("z", beta - math.pi / 2), np.array([b * cb, b * sb, 0.0]))
            slider = model.addJoint(0, pin.JointModelPZ(), place, f"slider{i}")
            model.appendBodyToJoint(
                slider, pin.Inertia(inertia.carriage_mass, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity()
            )
            rod = model.addJoint(slider, pin.JointModelRX(), pin.SE3.Identity(), f"rod{i}")
            # Rod along the revolute frame's z; the frame's y axis is u_i = (cos beta,
            # sin beta, 0) (outwards), so Rx(alpha) e_z = cos(alpha) s1 - sin(alpha) u_i.
            model.appendBodyToJoint(rod, pin.Inertia(m, np.array([0.0, 0.0, l3 / 2]), rod_inertia), pin.SE3.Identity())
            self.sliders.append(slider)
            self.rods.append(rod)
            self.u.append(np.array([cb, sb, 0.0]))
            self.a0.append(np.array([a * cb, a * sb, 0.0]))
        self.model = model
        self.data = model.createData()
        self.rod_end = pin.SE3(np.eye(3), np.array([0.0, 0.0, l3]))
        self.platform_points = [pin.SE3(np.eye(3), a0) for a0 in self.a0]
        self.constraints = pin.StdVec_RigidConstraintModel()
        for i in range(3):
            self.constraints.append(
                pin.RigidConstraintModel(
                    pin.ContactType.CONTACT_3D,
                    model,
                    self.platform,
                    self.platform_points[i],
                    self.rods[i],
                    self.rod_end,
                    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
                )
            )
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraints:
            self.constraint_datas.append(cm.createData())
        self.idx_q = np.array([[model.joints[s].idx_q, model.joints[r].idx_q] for s, r in zip(self.sliders, self.rods)])
        self.act = np.array([model.joints[s].idx_v for s in self.sliders])
        self.S = np.zeros((3, model.nv))
        self.S[np.arange(3), self.act] = 1.0
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        self.kinematics = _kinematics_function(self.geometry)
        self._zero_nv = np.zeros(model.nv)

    # -- states -----------------------------------------------------------------------------
    def closed_form_motion(self, g, g_dot, g_ddot) -> dict:
        """Closed-form positions and their AD time derivatives (see ``_kinematics_function``).

        Returns a dict of NumPy arrays keyed by the CasADi output names.

        Raises
        ------
        UnreachablePoseError
            A rod cannot reach its platform point (s3z not positive).
        """
        g = _vector(g, 3, "g")
        g_dot = _vector(g_dot, 3, "g_dot")
        g_ddot = _vector(g_ddot, 3, "g_ddot")
        out = self.kinematics(g, g_dot, g_ddot)
        res = {name: np.array(val) for name, val in zip(self.kinematics.name_out(), out)}
        for k in ("q_a", "q_a_dot", "q_a_ddot", "r", "r_dot", "r_ddot", "w", "w_dot"):
            res[k] = res[k].reshape(3)
        s3z = res["s3"][:, 2]
        if not np.all(s3z > 1e-9) or not all(np.all(np.isfinite(v)) for v in res.values()):
            limbs = [i + 1 for i in range(3) if not s3z[i] > 1e-9]
            raise UnreachablePoseError(f"3-PRS pose g = {g} is out of reach of limb(s) {limbs}", limbs=limbs)
        return res

    def configuration(self, r, R, q_a, s3) -> np.ndarray:
        """Tree configuration (13,) from the closed-form positions (rod angles from s3_i)."""
        q = np.empty(self.model.nq)
        q[0:3] = r
        q[3:7] = pin.Quaternion(np.asarray(R)).coeffs()  # x, y, z, w
        for i in range(3):
            alpha = math.atan2(-float(np.dot(s3[i], self.u[i])), float(s3[i][2]))
            q[self.idx_q[i, 0]] = q_a[i]
            q[self.idx_q[i, 1]] = alpha
        return q

    def constraint_jacobian(self, q) -> np.ndarray:
        """J_c (9, 12) of the three CONTACT_3D closures (Pinocchio, LOCAL_WORLD_ALIGNED)."""
        pin.computeJointJacobians(self.model, self.data, q)
        # getConstraintsJacobian reads the contact frames oMc1, oMc2 that calc() updates.
        for cm, cd in zip(self.constraints, self.constraint_datas):
            cm.calc(self.model, self.data, cd)
        return pin.getConstraintsJacobian(self.model, self.data, self.constraints, self.constraint_datas)

    def drift(self, q, v) -> np.ndarray:
        """Constraint drift (9,): classical acceleration of platform point minus rod end at a = 0."""
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_nv)
        out = np.empty(9)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i in range(3):
            a1 = pin.getFrameClassicalAcceleration(self.model, self.data, self.platform, self.platform_points[i], lwa)
            a2 = pin.getFrameClassicalAcceleration(self.model, self.data, self.rods[i], self.rod_end, lwa)
            out[3 * i : 3 * i + 3] = a1.linear - a2.linear
        return out

    def _K(self, q):
        K = np.vstack([self.constraint_jacobian(q), self.S])
        c = np.linalg.cond(K)
        if not c < COND_LIMIT:
            raise SingularConfigurationError(f"3-PRS tree constraint matrix [J_c; S] is singular (cond = {c:.3g})")
        return K

    def state(self, g, g_dot, g_ddot) -> State:
        """Consistent tree state (q, v, a) for the platform motion (g, g_dot, g_ddot).

        Parameters
        ----------
        g, g_dot, g_ddot : array_like, shape (3,)
            (psi, theta, z) [rad, rad, m] and its first and second time derivatives.

        Returns
        -------
        State

        Raises
        ------
        ValueError
            Malformed input; ``UnreachablePoseError`` / ``SingularConfigurationError``
            (both ValueError) for poses out of reach or singular.
        """
        cf = self.closed_form_motion(g, g_dot, g_ddot)
        return self._state(cf)

    def _state(self, cf) -> State:
        q = self.configuration(cf["r"], cf["R"], cf["q_a"], cf["s3"])
        K = self._K(q)
        v = np.linalg.solve(K, np.concatenate([np.zeros(9), cf["q_a_dot"]]))
        v[self.act] = cf["q_a_dot"]  # the prescribed rates exactly, not up to the solve's rounding
        a = np.linalg.solve(K, np.concatenate([-self.drift(q, v), cf["q_a_ddot"]]))
        a[self.act] = cf["q_a_ddot"]
        self._last_K = K
        return State(q, v, a, cf["q_a"], cf["q_a_dot"], cf["q_a_ddot"])

    # -- dynamics ---------------------------------------------------------------------------
    def set_gravity(self, gravity) -> None:
        """Gravity (3,) on base axes [m/s^2], used by RNEA and the potential energy."""
        self.model.gravity = pin.Motion(np.concatenate([_vector(gravity, 3, "gravity"), np.zeros(3)]))

    def set_wrench(self, q, wrench) -> None:
        """External wrench on the platform, (f; m about O') on base axes [N, N m], or None."""
        if wrench is None:
            self.fext[self.platform] = pin.Force.Zero()
            return
        w = _vector(wrench, 6, "wrench")
        Rt = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix().T
        # The free-flyer frame is O' on platform axes: same reference point, rotate the axes.
        self.fext[self.platform] = pin.Force(Rt @ w[:3], Rt @ w[3:])

    def solve_forces(self, st: State, K=None) -> InverseDynamics:
        """Actuator and constraint forces from RNEA: K^T (lambda, tau) = RNEA(q, v, a, f_ext)."""
        K = self._K(st.q) if K is None else K
        tau = pin.rnea(self.model, self.data, st.q, st.v, st.a, self.fext)
        x = np.linalg.solve(K.T, tau)
        return InverseDynamics(x[9:].copy(), x[:9].reshape(3, 3))

    def inverse_dynamics(self, g, g_dot, g_ddot, gravity=(0.0, 0.0, -9.81), wrench=None) -> InverseDynamics:
        """Actuator forces and spherical-joint loads of the 3-PRS for one motion sample.

        Parameters
        ----------
        g, g_dot, g_ddot : array_like, shape (3,)
            Platform motion (psi, theta, z) [rad, rad, m], its rates and accelerations.
        gravity : array_like, shape (3,)
            On base axes [m/s^2].
        wrench : array_like, shape (6,), optional
            External wrench on the platform: force f [N] and moment m about O' [N m],
            base axes.

        Returns
        -------
        InverseDynamics
            ``force`` (3,) [N] on carriage i along +s1; ``constraint_force`` (3, 3) [N]
            of A_i on the platform, base axes.

        Raises
        ------
        ValueError
            Malformed input; ``UnreachablePoseError`` / ``SingularConfigurationError``.
        """
        self.set_gravity(gravity)
        st = self.state(g, g_dot, g_ddot)
        self.set_wrench(st.q, wrench)
        return self.solve_forces(st, self._last_K)

    # -- diagnostics used by the tests ------------------------------------------------------
    def loop_residual(self, q) -> np.ndarray:
        """Platform point minus rod end (3, 3) for each spherical joint [m] (Pinocchio FK)."""
        pin.forwardKinematics(self.model, self.data, q)
        return np.array(
            [
                (self.data.oMi[self.platform] * self.platform_points[i]).translation
                - (self.data.oMi[self.rods[i]] * self.rod_end).translation
                for i in range(3)
            ]
        )

    def energy(self, q, v) -> tuple[float, float]:
        """Kinetic and potential energy (Pinocchio; potential with the current gravity) [J]."""
        return (
            pin.computeKineticEnergy(self.model, self.data, q, v),
            pin.computePotentialEnergy(self.model, self.data, q),
        )


_DEFAULT: Prs3Pinocchio | None = None


def _default() -> Prs3Pinocchio:
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = Prs3Pinocchio()
    return _DEFAULT


def actuator_rates(g, g_dot, g_ddot):
    """Slider positions, rates and accelerations from the closed-form IK by CasADi AD.

    Parameters
    ----------
    g, g_dot, g_ddot : array_like, shape (3,)
        (psi, theta, z) [rad, rad, m] and its time derivatives.

    Returns
    -------
    q, q_dot, q_ddot : ndarray, shape (3,)
        [m], [m/s], [m/s^2].
    """
    cf = _default().closed_form_motion(g, g_dot, g_ddot)
    return cf["q_a"], cf["q_a_dot"], cf["q_a_ddot"]


def inverse_dynamics(g, g_dot, g_ddot, gravity=(0.0, 0.0, -9.81), wrench=None) -> InverseDynamics:
    """Sprint Z3 inverse dynamics for one sample with the default inertia
    (see :meth:`Prs3Pinocchio.inverse_dynamics`); loop over samples for batches."""
    return _default().inverse_dynamics(g, g_dot, g_ddot, gravity, wrench)
