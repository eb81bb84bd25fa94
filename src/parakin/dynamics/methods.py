"""The public methods of :class:`~parakin.mechanism.Mechanism` for rigid-body dynamics.

Inverse dynamics (actuator forces, constraint intensities, powers), its
regressor (linear in the inertial parameters), the inertial parameters
themselves and the wrench of a force at a platform point.  The evaluators are
two rows of :data:`parakin.core.evaluator_table.EVALUATORS`; their shared inputs
and the external wrench come from :mod:`parakin.dynamics.evaluator_inputs`, the inertial
parameters from :mod:`parakin.dynamics.inertia`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.validity import DEFAULT_SINGULARITY_TOL as _TOL
from parakin.docstrings import numpydoc
from parakin.dynamics import evaluator_inputs as _dyn
from parakin.dynamics.inertia import inertial_parameters as _inertial_parameters
from parakin.results import Result
from parakin.runtime.evaluators import DEFAULT_BACKEND

__all__ = ["DynamicsMethods"]

_RAISES_INERTIA = "InertiaError\n    Non-physical inertia (a ValueError naming the body; :mod:`parakin.dynamics.inertia`)."
_RAISES_BODIES = "ValueError\n    Also if the description declares no bodies ([platform], [[limbs.bodies]])."
_RAISES_RANGES = ("ValueError\n    Also for gravity or a wrench outside its plausible range (a gravity component beyond "
                  "1e3 m/s^2, a force component beyond 1e7 N, a moment beyond 1e9 N m: "
                  ":data:`parakin.dynamics.inertia.PLAUSIBLE`, with the reasons).")


class DynamicsMethods:
    """Rigid-body dynamics (a part of :class:`~parakin.mechanism.Mechanism`).

    Attributes
    ----------
    spec : MechanismSpec
        The description (set by :class:`~parakin.mechanism.Mechanism`).
    """

    spec: Any
    parameters: tuple[str, ...]
    evaluate: Callable[..., Any]
    geometry_values: Callable[..., tuple[float, ...]]

    @property
    def body_names(self) -> tuple[str, ...]:
        """Moving bodies, in the order of the inertial parameters: the platform, then each limb's links."""
        return tuple(b.name for b in self.spec.bodies)

    def inertial_parameters(self, inertia: Any = None, *, geometry: Any = None) -> np.ndarray:
        """The 10 standard inertial parameters per body, stacked.

        Parameters
        ----------
        inertia : None, dict, str, Path or array_like, optional
            None: the description's values (evaluated with ``geometry``); a dict
            ``{body name: {"mass", "com", "inertia"}}`` of overrides (com and inertia
            about the com, body axes); an inertia file (TOML, see :mod:`parakin.dynamics.inertia`);
            or the pi vector itself.
        geometry : None, Parameters, dict or object with the parameter attributes, optional
            The parameters the description's inertia expressions use.

        Returns
        -------
        pi : ndarray, shape (10 n_bodies,)
            Per body ``(m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)`` [kg, kg m,
            kg m^2]: first moment and inertia about the body origin on body axes, in the
            order of :attr:`body_names`.

        Raises
        ------
        InertiaError
            Non-physical values, or values outside their plausible ranges (mass 1e-6..1e5 kg,
            com within 100 m, inertia up to 1e6 kg m^2: :data:`parakin.dynamics.inertia.PLAUSIBLE`;
            a ValueError naming the body).
        """
        geo = self.geometry_values("inertial_parameters", geometry)
        return _inertial_parameters(self.spec, dict(zip(self.parameters, geo, strict=True)), inertia)

    @numpydoc("""
        dynamics : Dynamics
            ``force`` (..., f): the force [N] (torque [N m] for a revolute actuator) each
            actuator exerts on its moving link, positive along the actuated joint's
            positive direction (the direction q grows); ``constraint`` (..., N - f): for
            each constraint row k of J (row f + k), the intensity with which the
            constraint wrench ``J_c[k]`` appears in the wrench its limb exerts on the
            platform, written in the limb's normalized reciprocal basis (rows of
            J_i^-T); equivalently that wrench's power on the limb's restriction twist
            (normalized to ``J_c[k] . $_c = 1``).  Units: N times the inverse unit of
            J_c's force part (N m for the 3-PRS, whose J_c rows are
            ``(s2; a_i x s2) / (l3 s1.s3)``).  With massless limb links,
            ``J_a^T force + J_c^T constraint`` is the platform's Newton-Euler wrench minus
            ``wrench``.  ``power`` (..., f): ``force * q_a_dot`` [W].
            With ``errors='mask'``: ``Masked(Dynamics, valid)``.""", raises=(_RAISES_INERTIA, _RAISES_BODIES, _RAISES_RANGES))
    def inverse_dynamics(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *, inertia: Any = None,
                         gravity: ArrayLike | None = None, wrench: ArrayLike | None = None, geometry: Any = None,
                         backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None) -> Result:
        """Rigid-body inverse dynamics: actuator forces, constraint loads, actuator powers.

        Newton-Euler wrenches of every body from its twist and accelerator (partial
        sums of the limb's joint twists and of Eq. 13, with the limb joint rates and
        accelerations of Eqs. 8 and 20), projected by virtual work on the columns of
        J^+ through J_i^LP (see derive/dynamics.py)."""
        func = "inverse_dynamics"
        shared = _dyn.shared_inputs(self, func, inertia, gravity)
        named = {"g": g, "g_dot": g_dot, "g_ddot": g_ddot, **_dyn.wrench_inputs(func, wrench)}
        return self.evaluate(func, named, geometry, backend, errors, singularity_tol, shared=shared, limits=limits, threads=threads)

    @numpydoc("""
        Y : ndarray, shape (..., f, 10 n_bodies)
            ``force = Y @ pi`` (no external wrench), pi from :meth:`inertial_parameters`
            [N per unit of each inertial parameter].

        With ``errors='mask'``: ``Masked(Y, valid)``.""", raises=(_RAISES_BODIES, _RAISES_RANGES))
    def dynamics_regressor(self, g: ArrayLike, g_dot: ArrayLike, g_ddot: ArrayLike, *,
                           gravity: ArrayLike | None = None, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                           errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None, threads: int | None = None) -> Result:
        """Regressor of the actuator forces: the dynamics is linear in the inertial parameters,
        which is what identifies them from measured actuator forces."""
        func = "dynamics_regressor"
        shared = _dyn.shared_inputs(self, func, gravity=gravity, with_inertia=False)
        return self.evaluate(func, {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors,
                              singularity_tol, shared=shared, limits=limits, threads=threads)

    def wrench_at_point(self, force: ArrayLike, point: ArrayLike, *, g: ArrayLike | None = None,
                        axes: str = "platform", geometry: Any = None) -> np.ndarray:
        """The wrench at O' of a force applied at a point of the platform.

        Parameters
        ----------
        force : array_like, shape (..., 3)
            Force on the platform [N], base axes (e.g. the cutting force on the tool).
        point : array_like, shape (..., 3)
            Point of application measured from O' [m]: on platform axes
            (``axes='platform'``, the default: the tool tip is a fixed point of the
            platform; needs the pose ``g``) or on base axes (``axes='base'``).
        g : array_like, shape (..., n_g), optional
            The pose, for a point on platform axes.
        axes : {'platform', 'base'}
            The axes ``point`` is given on.
        geometry : None, Parameters, dict or object with the parameter attributes, optional
            The parameters (for the pose).

        Returns
        -------
        wrench : ndarray, shape (..., 6)
            ``(f; p x f)`` with ``p`` the point on base axes: the ``wrench`` argument
            of :meth:`inverse_dynamics`.

        Raises
        ------
        ValueError
            Bad shapes or values, an unknown ``axes``, or platform axes without ``g``; a force
            component beyond 1e7 N or a point farther than 10 m from O' in a component
            (:data:`parakin.dynamics.inertia.PLAUSIBLE`).
        """
        return _dyn.wrench_at_point(self, force, point, g=g, axes=axes, geometry=geometry)
