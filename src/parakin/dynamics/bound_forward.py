"""Forward dynamics of one state, bound once: ``mech.bind('forward_dynamics')``.

A control loop or a simulation evaluates the forward dynamics at one state
about 10^5 times: :class:`BoundForwardDynamics` binds the generated evaluators it
needs once (:meth:`~parakin.mechanism.Mechanism.bind`: forward kinematics,
``actuator_jacobian``, ``equations_of_motion``, ``inverse_acceleration``) and
evaluates, at a state (q, q_dot) and forces tau,

1. ``g``: Newton's forward kinematics warm-started from the last pose, in the chart
   continuous with it (:func:`parakin.kinematics.continuity.continuous_with`), so the pose
   is on the constraint manifold at every call to Newton's tolerance (no drift to
   stabilize, unlike a simulation in redundant coordinates);
2. ``g_dot = J_q^-1 q_dot``;
3. ``q_ddot = M^-1 (tau - h)`` with the generated M and h (derive/motion_equations.py);
4. ``g_ddot = J_q^-1 (q_ddot - b)``, ``b = J_q_dot g_dot`` (``inverse_acceleration`` at
   ``g_ddot = 0``).

On backend 'c' the four steps are one C call (:mod:`parakin.runtime.c_simulation`), made
through the compiled extension of :mod:`parakin.runtime.c_call_slots` (no ctypes
conversions: about 0.1 us of call overhead); the bound kernels above are its fallback and
word its errors.  This is :meth:`~parakin.mechanism.Mechanism.forward_dynamics` (the same
equations, in batches) for one state with preallocated buffers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parakin.core.validity import DEFAULT_SINGULARITY_TOL
from parakin.dynamics import evaluator_inputs as _dyn
from parakin.results import ForwardDynamics
from parakin.runtime import c_dynamics
from parakin.runtime.evaluators import DEFAULT_BACKEND, resolve_backend

__all__ = ["BoundForwardDynamics"]


class BoundForwardDynamics:
    """Forward dynamics of one state with bound evaluators (``mech.bind('forward_dynamics')``).

    Parameters
    ----------
    mech : Mechanism
        A mechanism with bodies and f == n_g.
    inertia, gravity, geometry
        As :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (the plant's true values).
    backend : {'c', 'numpy'}
        'c' (default): the bound C kernels; 'numpy' the generated NumPy (the reference, slow).
    g0 : array_like, shape (n_g,), optional
        The first warm start (default the home pose).
    limits
        The joint limits, as for the ordinary methods (checked by the bound kernels).

    Attributes
    ----------
    g : ndarray, shape (n_g,)
        The last pose found: the next call's warm start.

    Notes
    -----
    Not thread safe (bind one per thread).  A state where a bound evaluator's status is not 0
    (no convergence, a singular pose, a joint limit) raises the ordinary method's error.
    """

    method = "forward_dynamics"
    inputs = ("q", "q_a_dot", "force")

    def __init__(self, mech: Any, *, inertia: Any = None, gravity: Any = None, geometry: Any = None,
                 backend: str = DEFAULT_BACKEND, g0: Any = None, limits: Any = None) -> None:
        backend = resolve_backend(backend, "bind")
        ng, f = len(mech.coordinates), mech.f
        if ng != f:
            raise ValueError(f"forward_dynamics: {mech.name} has {ng} pose coordinates and {f} actuators; the "
                             "equations of motion in actuator coordinates need as many of each")
        self.mech, self.ng = mech, ng
        kw = dict(geometry=geometry, backend=backend, limits=limits)
        self._fk = mech.bind("forward_kinematics", chart="start", **kw)
        self._aj = mech.bind("actuator_jacobian", **kw)
        self._eom = mech.bind("equations_of_motion", inertia=inertia, gravity=gravity, **kw)
        self._ia = mech.bind("inverse_acceleration", **kw)
        self._id1 = mech.bind("inverse_dynamics", inertia=inertia, gravity=gravity, **kw)
        self._zero = np.zeros(ng)
        self.g = np.array(mech.home_pose if g0 is None else g0, dtype=float)
        self._c = None
        if backend == "c":  # the whole evaluation in one C call (parakin.runtime.c_simulation)
            geo = mech.geometry_values("bind", geometry)
            shared = _dyn.shared_inputs(mech, "forward_dynamics", inertia, gravity, evaluator="inverse_dynamics")(
                dict(zip(mech.parameters, geo, strict=True)))
            self._c = c_dynamics.OneState(mech, geo, mech.limit_vector("bind", limits, strict=True), shared["inertia"],
                                          shared["gravity"], DEFAULT_SINGULARITY_TOL)
            self._g_in = self._c.buffers["g"]

    def __repr__(self) -> str:
        return f"BoundForwardDynamics({self.mech.name}, g={self.g.tolist()})"

    def __call__(self, q: np.ndarray, q_a_dot: np.ndarray, force: np.ndarray) -> ForwardDynamics:
        """:meth:`~parakin.mechanism.Mechanism.forward_dynamics` at one state, warm-started from the
        last pose: ``ForwardDynamics(q_a_ddot, g, g_dot, g_ddot)`` (shapes (f,), (n_g,); new arrays)."""
        return ForwardDynamics(*self.accelerations(q, q_a_dot, force))

    def pose(self, q: np.ndarray) -> np.ndarray:
        """The pose of q by Newton from the last pose, continuous with it (updates the warm start)."""
        g0 = self.g
        g = self._fk(q, g0).copy()  # (in the chart of g0)
        self.g = g
        return g

    def accelerations(self, q: np.ndarray, q_dot: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(q_ddot, g, g_dot, g_ddot)`` at the state (q [m or rad], q_dot) under actuator forces ``force``.

        Raises
        ------
        ValueError, SingularConfigurationError, JointLimitError
            The bound evaluators' errors (a state Newton cannot reach, a singular pose, a limit).
        """
        c = self._c
        if c is not None:  # one C call; where it stops (or NaN), the bound kernels below raise the error
            self._g_in[...] = self.g
            fast = c.fast  # (the compiled extension: ~0.1 us; -1 where an input is not a float64 (f,) array)
            code = -1 if fast is None else fast[0](fast[1], q, q_dot, force)
            if code == -1:
                bq, bqd, bf = c.views[:3]
                bq[...], bqd[...], bf[...] = q, q_dot, force
                code = c()
            if code == 0:
                out = c.out.copy()  # (rows q_ddot, g, g_dot, g_ddot: one copy)
                self.g = out[1]
                return out[0], out[1], out[2], out[3]
        g = self.pose(q)
        J = self._aj(g)
        g_dot = np.linalg.solve(J, q_dot)
        M, h = self._eom(g, g_dot)[:2]  # (the bound buffers: used before the next call)
        q_ddot = np.linalg.solve(M, force - h)
        b = self._ia(g, g_dot, self._zero)  # J_q_dot g_dot: q_ddot = J_q g_ddot + b
        g_ddot = np.linalg.solve(J, q_ddot - b)
        return q_ddot, g, g_dot, g_ddot

    def pose_rates(self, g: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """``g_dot = J_q^-1 q_dot`` at the pose g (a new array, shape (n_g,))."""
        return np.linalg.solve(self._aj(g), q_dot)

    def forces(self, q: np.ndarray, q_dot: np.ndarray, q_ddot: np.ndarray) -> np.ndarray:
        """Inverse dynamics in actuator coordinates: the forces [N or N m] that give the actuator
        accelerations ``q_ddot`` at the state (q, q_dot) (a new array, shape (f,))."""
        g = self.pose(q)
        J = self._aj(g)
        g_dot = np.linalg.solve(J, q_dot)
        b = self._ia(g, g_dot, self._zero)  # J_q_dot g_dot: q_ddot = J_q g_ddot + b
        g_ddot = np.linalg.solve(J, q_ddot - b)
        return self._id1(g, g_dot, g_ddot).force.copy()
