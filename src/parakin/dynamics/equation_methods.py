"""The public methods of :class:`~parakin.mechanism.Mechanism` for the equations of motion.

``mass_matrix`` and ``bias_force`` (``force = M q_a_ddot + h``, in actuator or
pose coordinates) and ``forward_dynamics`` (the accelerations the actuator
forces cause), from the generated ``mass_matrix`` and ``equations_of_motion``
(:mod:`parakin.dynamics.equations`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.validity import DEFAULT_SINGULARITY_TOL as _TOL
from parakin.docstrings import numpydoc
from parakin.dynamics import equations as _eq
from parakin.inputs import real_array
from parakin.kinematics.continuity import continuous_with
from parakin.results import ForwardDynamics, Result
from parakin.runtime.evaluators import DEFAULT_BACKEND, resolve_backend
from parakin.runtime.tolerances import FORWARD_TOL

__all__ = ["EquationMethods"]

_RAISES = ("InertiaError\n    Non-physical inertia (a ValueError naming the body).",
           "ValueError\n    Also if the description declares no bodies, or has f != n_g.")
_COORDS = ("actuator", "pose")


def _coordinates(func: str, coordinates: str) -> str:
    if coordinates not in _COORDS:
        raise ValueError(f"{func}: coordinates must be 'actuator' or 'pose', got {coordinates!r}")
    return coordinates


class EquationMethods:
    """The equations of motion (a part of :class:`~parakin.mechanism.Mechanism`)."""

    spec: Any
    coordinates: tuple[str, ...]
    home_pose: tuple[float, ...]
    f: int
    forward_kinematics: Callable[..., Any]
    actuator_jacobian: Callable[..., Any]

    @numpydoc("""
        M : ndarray, shape (..., f, f)
            Actuator coordinates: ``force = M q_a_ddot + h`` [kg for sliders; kg m^2, kg m
            mixed for revolutes], symmetric positive definite at regular poses.  Pose
            coordinates: ``J_q^T force = M g_ddot + h`` (..., n_g, n_g), the Hessian of
            the kinetic energy in g_dot.  With ``errors='mask'``: ``Masked(M, valid)``.""", raises=_RAISES)
    def mass_matrix(self, g: ArrayLike, *, inertia: Any = None, coordinates: str = "actuator", geometry: Any = None,
                    backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None,
                    threads: int | None = None) -> Result:
        """Joint-space mass matrix of the closed chain, the derivative of :meth:`inverse_dynamics`'s
        force by the actuator accelerations (generated: the virtual work of the bodies' momenta)."""
        func = "mass_matrix"
        coords = _coordinates(func, coordinates)
        kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol, limits=limits,
                  threads=threads)
        M, M_g, valid = _eq.mass(self, func, g, inertia=inertia, **kw)
        return _eq.masked(M if coords == "actuator" else M_g, valid, errors)

    @numpydoc("""
        h : ndarray, shape (..., f)
            Actuator coordinates: ``force = M q_a_ddot + h`` [N or N m]: the velocity terms,
            gravity and minus the external wrench's share; pose coordinates: ``J_q^T force
            = M g_ddot + h`` (..., n_g).  With ``errors='mask'``: ``Masked(h, valid)``.""", raises=_RAISES)
    def bias_force(self, g: ArrayLike, g_dot: ArrayLike, *, inertia: Any = None, gravity: ArrayLike | None = None,
                   wrench: ArrayLike | None = None, coordinates: str = "actuator", geometry: Any = None,
                   backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = _TOL, limits: Any = None,
                   threads: int | None = None) -> Result:
        """Bias force of the equations of motion: :meth:`inverse_dynamics`'s force at zero actuator
        accelerations (``coordinates='pose'``: at zero pose accelerations, times J_q^T)."""
        func = "bias_force"
        coords = _coordinates(func, coordinates)
        kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol, limits=limits,
                  threads=threads)
        _, h, _, h_g, valid = _eq.motion_terms(self, func, g, g_dot, inertia=inertia, gravity=gravity, wrench=wrench,
                                               **kw)
        return _eq.masked(h if coords == "actuator" else h_g, valid, errors)

    @numpydoc("""
        motion : ForwardDynamics
            ``q_a_ddot`` (..., f) [m/s^2 or rad/s^2], ``g``, ``g_dot``, ``g_ddot`` (..., n_g):
            the pose (forward kinematics from ``g0``, in the chart continuous with ``g0``:
            psi near 2 pi stays near 2 pi) and its rates and accelerations.  With
            ``errors='mask'``: ``Masked(ForwardDynamics, valid)``.""", raises=_RAISES)
    def forward_dynamics(self, q: ArrayLike, q_a_dot: ArrayLike, force: ArrayLike, *, g0: ArrayLike | None = None,
                         inertia: Any = None, gravity: ArrayLike | None = None, wrench: ArrayLike | None = None,
                         geometry: Any = None, backend: str = DEFAULT_BACKEND, errors: str = "raise",
                         singularity_tol: float = _TOL, tol: float = FORWARD_TOL, limits: Any = None,
                         threads: int | None = None) -> Result:
        """Forward dynamics: the accelerations that actuator forces cause,
        ``q_a_ddot = M^-1 (force - h)`` at the pose that forward kinematics finds from ``g0``
        (:meth:`mass_matrix`, :meth:`bias_force`)."""
        func = "forward_dynamics"
        backend = resolve_backend(backend, func)
        ng, f = len(self.coordinates), self.f
        qa = real_array(q, "q", func, (f,))
        qd = real_array(q_a_dot, "q_a_dot", func, (f,))
        tau = real_array(force, "force", func, (f,))
        start = np.asarray(self.home_pose, dtype=float) if g0 is None else real_array(g0, "g0", func, (ng,))
        kw = dict(geometry=geometry, backend=backend, errors=errors)
        fk = self.forward_kinematics(qa, g0=start, tol=tol, limits=limits, threads=threads,
                                     **{**kw, "backend": "c" if backend == "c" else "numpy"})
        g, valid = (fk.value, fk.valid) if errors == "mask" else (fk, None)
        if valid is not None:  # (evaluate the invalid samples at the start: masked below)
            g = np.where(valid[..., None], g, np.broadcast_to(start, g.shape))
        g = continuous_with(self, g, start)
        J = self.actuator_jacobian(g, singularity_tol=singularity_tol, limits=False, threads=threads, **kw)
        if errors == "mask":
            valid, J = valid & J.valid, _eq.identity_where_invalid(J.value, J.valid)
        g_dot = _eq.solve(J, qd[..., None], func, "J_q = dq/dg")[..., 0]
        kw.update(singularity_tol=singularity_tol, limits=False, threads=threads)
        M, h, _, _, v = _eq.motion_terms(self, func, g, g_dot, inertia=inertia, gravity=gravity, wrench=wrench, **kw)
        valid = _eq.both_valid(valid, v)
        q_ddot = _eq.solve(_eq.identity_where_invalid(M, valid), (tau - h)[..., None], func, "the mass matrix")[..., 0]
        b, v = _eq.acceleration_bias(self, func, g, g_dot, **kw)
        valid = _eq.both_valid(valid, v)
        g_ddot = _eq.solve(J, (q_ddot - b)[..., None], func, "J_q = dq/dg")[..., 0]
        out = ForwardDynamics(*np.broadcast_arrays(q_ddot, g, g_dot, g_ddot))
        return _eq.masked(out, valid, errors)
