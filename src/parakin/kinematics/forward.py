"""The public methods of :class:`~parakin.mechanism.Mechanism` that start from the actuators.

Forward problems: the platform twist and accelerator from actuator rates and
accelerations (Eqs. 7, 19) and the ordinary acceleration, every limb's joint
rates and accelerations (Eqs. 8, 20), and forward position kinematics and
motion by Newton's method (:mod:`parakin.kinematics.newton`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.validity import DEFAULT_SINGULARITY_TOL as _TOL
from parakin.docstrings import array_returns, numpydoc
from parakin.kinematics import newton as _fk
from parakin.results import Masked, Result, ordinary_acceleration
from parakin.runtime.evaluators import DEFAULT_BACKEND
from parakin.runtime.tolerances import FORWARD_MAX_ITERATIONS, FORWARD_TOL

__all__ = ["ForwardMethods"]


class ForwardMethods:
    """Methods from the actuators (a part of :class:`~parakin.mechanism.Mechanism`).

    Attributes
    ----------
    spec : MechanismSpec
        The description (set by :class:`~parakin.mechanism.Mechanism`).
    """

    spec: Any
    evaluate: Callable[..., Any]

    @numpydoc(array_returns("twist", "(..., 6)", "``(v; w)`` of the platform at O' [m/s; rad/s]."))
    def forward_velocity(self, g: ArrayLike, q_a_dot: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                         errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                         out: np.ndarray | None = None) -> Result:
        """Platform twist from actuator rates, ``$_t = J^+ (q_a_dot; 0)`` (Eq. 7)."""
        return self.evaluate("forward_velocity", {"g": g, "q_a_dot": q_a_dot}, geometry, backend, errors,
                              singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("accelerator", "(..., 6)", "``A = (v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2]."))
    def forward_accelerator(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, geometry: Any = None,
                            backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                            out: np.ndarray | None = None) -> Result:
        """Platform accelerator from actuator rates and accelerations, ``A = J^+ (q_ddot + q_dot^T H q_dot)``
        (Eq. 19); :meth:`forward_acceleration` is the ordinary acceleration."""
        return self.evaluate("forward_accelerator", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, geometry,
                              backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("acceleration", "(..., 6)", "``(v_dot; w_dot)`` of the platform at O' [m/s^2; rad/s^2]."))
    def forward_acceleration(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, geometry: Any = None,
                             backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None) -> Result:
        """Ordinary platform acceleration from actuator rates and accelerations: the accelerator A
        of Eq. 19 (:meth:`forward_accelerator`) plus ``w x v`` (Eq. 13), ``v_dot = A_v + w x v``.

        Changed: ``forward_acceleration`` used to return the accelerator; that is now
        :meth:`forward_accelerator`, and this name returns what it says."""
        kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol,
                  func="forward_acceleration", limits=limits, threads=threads)
        twist = self.evaluate("forward_velocity", {"g": g, "q_a_dot": q_a_dot}, **kw)
        A = self.evaluate("forward_accelerator", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, **kw)
        if errors == "raise":
            return ordinary_acceleration(twist, A)
        valid = twist.valid & A.valid
        return Masked(np.where(valid[..., None], ordinary_acceleration(twist.value, A.value), np.nan), valid)

    @numpydoc(array_returns("theta_dot", "(..., L, 6)", "Per limb (L limbs): joint components from the base, then the\n"
                       "    restriction intensities (zero) [m/s or rad/s]."))
    def limb_joint_rates(self, g: ArrayLike, q_a_dot: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                         errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                         out: np.ndarray | None = None) -> Result:
        """Joint rates of every limb, ``theta_dot_i = J_i^LP q_dot`` (Eq. 8)."""
        return self.evaluate("limb_joint_rates", {"g": g, "q_a_dot": q_a_dot}, geometry, backend, errors,
                              singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("theta_ddot", "(..., L, 6)", "Per limb, as :meth:`limb_joint_rates` [m/s^2 or rad/s^2]."))
    def limb_joint_accelerations(self, g: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *,
                                 geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                                 singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                                 out: np.ndarray | None = None) -> Result:
        """Joint accelerations of every limb (Eq. 20)."""
        return self.evaluate("limb_joint_accelerations", {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot},
                              geometry, backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("g", "(..., n_g)", "The pose in the description's canonical chart [m or rad]."),
              raises=("ValueError\n    Also where a sample does not converge (no pose reaches q near g0).",))
    def forward_kinematics(self, q: ArrayLike, *, g0: ArrayLike | None = None, geometry: Any = None,
                           tol: float = FORWARD_TOL, max_iterations: int = FORWARD_MAX_ITERATIONS, errors: str = "raise",
                           backend: str = DEFAULT_BACKEND, limits: Any = None, threads: int | None = None) -> Result:
        """Forward position kinematics: the pose g with ``inverse_kinematics(g) = q``.

        Newton's method on ``q(g) - q = 0`` with ``dq/dg = J_a [J_v; J_w]``
        (minimum-norm steps, so a coordinate the actuators do not determine,
        like psi of the 3-PRS at theta = 0, stays where it is) and a
        backtracking line search.  Assembly mode: the inverse kinematics fixes
        each limb's branch, and Newton from ``g0`` converges to the pose
        connected to ``g0``.  Several g may describe one pose (3-PRS, 3-RPS:
        (psi, theta) and (psi + pi, -theta)); the result is in the description's
        canonical chart (``pose.canonical``: theta >= 0, psi in (-pi, pi]),
        each change checked to leave the pose as it was.  ``backend='c'``: the
        same iteration as a generated C kernel (``<name>_forward.c``; 'numpy'
        and 'casadi' run the NumPy reference)."""
        return _fk.forward_kinematics(self, q, g0=g0, geometry=geometry, tol=tol, max_iterations=max_iterations,
                                      errors=errors, backend=backend, limits=limits, threads=threads)

    @numpydoc("motion : ForwardMotion\n    ``g`` (..., n_g); ``twist``, ``accelerator`` and the ordinary "
              "``acceleration``\n    (..., 6) of the platform at O'.  With ``errors='mask'``: "
              "``Masked(ForwardMotion, valid)``,\n    invalid where Newton did not converge or the pose is singular.")
    def forward_motion(self, q: ArrayLike, q_a_dot: ArrayLike, q_a_ddot: ArrayLike, *, g0: ArrayLike | None = None,
                       geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                       singularity_tol: float = _TOL, tol: float = FORWARD_TOL, limits: Any = None, threads: int | None = None) -> Result:
        """Platform pose and motion from the actuators alone: :meth:`forward_kinematics`, then the
        twist ``J^+ (q_a_dot; 0)`` (Eq. 7) and the accelerator (Eq. 19) at that pose.

        Also raises SingularConfigurationError where q determines the pose too
        loosely for the accuracy contract: Newton's next step (rounding-level
        residual times cond(J_q)) would move g, twist or accelerator by more
        than 1e-6 relative."""
        return _fk.forward_motion(self, q, q_a_dot, q_a_ddot, g0=g0, geometry=geometry, backend=backend,
                                  errors=errors, singularity_tol=singularity_tol, tol=tol, limits=limits, threads=threads)
