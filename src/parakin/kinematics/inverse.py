"""The public methods of :class:`~parakin.mechanism.Mechanism` that start from the pose g.

Inverse problems and the pose's own maps: inverse kinematics, pose,
coordinate maps, J, J_q, H, twist and accelerator from coordinate rates,
actuator rates and accelerations (Eqs. 6, 18), the whole motion at once, and
the unit-scaled condition number.  Each is one row of
:data:`parakin.core.evaluator_table.EVALUATORS` evaluated by ``Mechanism.evaluate``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.validity import DEFAULT_SINGULARITY_TOL as _TOL
from parakin.docstrings import array_returns, numpydoc
from parakin.kinematics.conditioning import conditioning as _conditioning
from parakin.results import Result
from parakin.runtime.evaluators import DEFAULT_BACKEND

__all__ = ["InverseMethods"]


class InverseMethods:
    """Methods from the pose g (a part of :class:`~parakin.mechanism.Mechanism`).

    Attributes
    ----------
    spec : MechanismSpec
        The description (set by :class:`~parakin.mechanism.Mechanism`).
    """

    spec: Any
    evaluate: Callable[..., Any]

    @numpydoc(array_returns("q", "(..., f)", "Actuated joint displacements [m for sliders, rad for revolutes]."))
    def inverse_kinematics(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                           errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                           out: np.ndarray | None = None) -> Result:
        """Actuated joint displacements from the closed-form inverse kinematics (3-PRS: Eq. 27)."""
        return self.evaluate("inverse_kinematics", {"g": g}, geometry, backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc("r : ndarray, shape (..., 3)\n    Position of O' [m].\nR : ndarray, shape (..., 3, 3)\n    Orientation "
              "of the platform (base axes).\n\nWith ``errors='mask'``: ``Masked((r, R), valid)``.", reach=False)
    def pose(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
             threads: int | None = None) -> Result:
        """Platform pose (3-PRS: Eqs. 21, 24-26)."""
        return self.evaluate("pose", {"g": g}, geometry, backend, errors, threads=threads)

    @numpydoc("constrained : ndarray, shape (..., n_c)\n    The constrained coordinates, e.g. (phi, x, y) of the "
              "3-PRS; n_c = 0 for none.", reach=False)
    def constrained_coordinates(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND) -> np.ndarray:
        """Values of the constrained coordinates (solved from the limbs' constraints; 3-PRS: Eqs. 24-26)."""
        if not self.spec.pose.constrained:
            return np.zeros(np.shape(g)[:-1] + (0,))
        return self.evaluate("constrained_coordinates", {"g": g}, geometry, backend, "raise")

    @numpydoc("J_v, J_w : ndarray, shape (..., 3, n_g)\n    ``v = J_v g_dot``, ``w = J_w g_dot``.\nH_v, H_w : "
              "ndarray, shape (..., 3, n_g, n_g)\n    ``H[..., i, j, k] = d J[..., i, k] / d g_j``, so that\n    "
              "``v_dot = J_v g_ddot + g_dot^T H_v g_dot`` (H_w is not symmetric).\n\nReturned as the tuple "
              "``(J_v, H_v, J_w, H_w)``; with ``errors='mask'``: ``Masked(tuple, valid)``.", reach=False)
    def coordinate_maps(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                        errors: str = "raise", threads: int | None = None) -> Result:
        """Maps of coordinate rates to the platform's twist and acceleration (3-PRS: Eqs. 36-40)."""
        return self.evaluate("coordinate_maps", {"g": g}, geometry, backend, errors, threads=threads)

    @numpydoc(array_returns("J", "(..., N, 6)", "J = [J_a; J_c], moment columns [m] (J_a) and force columns [1/m] (J_c)\n"
                       "    per unit; ``J $_t = (q_a_dot; 0)``."))
    def jacobian(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                 singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                 out: np.ndarray | None = None) -> Result:
        """Generalized Jacobian J = [J_a; J_c] (Eq. 6; 3-PRS: Eq. 29): actuation then constraint wrenches."""
        return self.evaluate("jacobian", {"g": g}, geometry, backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("J_q", "(..., f, n_g)", "``dq/dg = J_a [J_v; J_w]``."))
    def actuator_jacobian(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                          errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                          out: np.ndarray | None = None) -> Result:
        """Actuator Jacobian ``dq/dg = J_a [J_v; J_w]`` (Eq. 6 with Eqs. 36, 39)."""
        return self.evaluate("actuator_jacobian", {"g": g}, geometry, backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("H", "(..., N, N, N)", "Layer first: ``J A = q_ddot + q_dot^T H[K] q_dot`` row K by row."))
    def hessian(self, g: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                out: np.ndarray | None = None) -> Result:
        """Manipulator Hessian H = [H_a; H_c] (Eq. 17, Fig. 2; 3-PRS: Eqs. 32-33)."""
        return self.evaluate("hessian", {"g": g}, geometry, backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("twist", "(..., 6)", "``(v; w)`` of the platform at O' [m/s; rad/s]."), reach=False)
    def twist(self, g: ArrayLike, g_dot: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
              errors: str = "raise", threads: int | None = None,
              out: np.ndarray | None = None) -> Result:
        """Platform twist from coordinate rates, ``v = J_v g_dot``, ``w = J_w g_dot`` (3-PRS: Eqs. 36, 39)."""
        return self.evaluate("twist", {"g": g, "g_dot": g_dot}, geometry, backend, errors, threads=threads, out=out)

    @numpydoc(array_returns("accelerator", "(..., 6)", "``A = (v_dot - w x v; w_dot)`` at O' [m/s^2; rad/s^2]."),
              reach=False)
    def accelerator(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
                    backend: str = DEFAULT_BACKEND, errors: str = "raise", threads: int | None = None,
                    out: np.ndarray | None = None) -> Result:
        """Platform accelerator from coordinate rates and accelerations (Eq. 13; 3-PRS: Eqs. 37, 40)."""
        return self.evaluate("accelerator", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors,
                              threads=threads, out=out)

    @numpydoc(array_returns("q_a_dot", "(..., f)", "Actuator rates ``J_a $_t`` [m/s or rad/s]."))
    def inverse_velocity(self, g: ArrayLike, g_dot: ArrayLike, *, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                         errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                         out: np.ndarray | None = None) -> Result:
        """Actuator rates ``q_a_dot = J_a $_t`` (Eq. 6)."""
        return self.evaluate("inverse_velocity", {"g": g, "g_dot": g_dot}, geometry, backend, errors,
                              singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc(array_returns("q_a_ddot", "(..., f)", "Actuator accelerations [m/s^2 or rad/s^2]."))
    def inverse_acceleration(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
                             backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None,
                             out: np.ndarray | None = None) -> Result:
        """Actuator accelerations ``q_a_ddot = J_a A - $_t^T J_a^T H_a J_a $_t`` (Eq. 18).

        Evaluated as ``(w_i . A - sum_{j<k} th_j th_k w_i . [$_j, $_k]) / (w_i . $_i)``
        with the limb joint rates ``th = J_i^-1 $_t`` (the same sum: ``J $_t = q_dot``
        and ``J_i^LP q_dot = th``), at each limb's reference point."""
        return self.evaluate("inverse_acceleration", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry,
                              backend, errors, singularity_tol, limits=limits, threads=threads, out=out)

    @numpydoc("motion : Motion\n    ``q``, ``q_a_dot``, ``q_a_ddot`` (..., f); ``twist`` and the ordinary "
              "``acceleration``\n    (v_dot; w_dot) (..., 6).  With ``errors='mask'``: ``Masked(Motion, valid)``.")
    def motion(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, geometry: Any = None,
               backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None) -> Result:
        """Everything along a path in one evaluation (Eqs. 6, 18, 36-40)."""
        return self.evaluate("motion", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors,
                              singularity_tol, limits=limits, threads=threads)

    @numpydoc(array_returns("cond", "(...)", "``cond_2(D_r J D_c)`` >= 1, ``inf`` at a singularity (dimensionless)."))
    def conditioning(self, g: ArrayLike, *, geometry: Any = None, length: float | None = None,
                     backend: str = DEFAULT_BACKEND, errors: str = "raise", limits: Any = None, threads: int | None = None) -> Result:
        """Condition number of the unit-scaled generalized Jacobian (see :mod:`parakin.kinematics.conditioning`).

        ``D_c`` divides the moment columns by the characteristic length L;
        ``D_r`` keeps the actuation rows (times L for a revolute actuator) and
        scales the constraint rows to unit length: large near actuation (limb)
        singularities, where actuation rows grow, and near constraint
        singularities, where the rows become dependent."""
        return _conditioning(self, g, geometry=geometry, length=length, backend=backend, errors=errors,
                             limits=limits, threads=threads)
