"""The equations of motion in actuator (or pose) coordinates, assembled from generated evaluators.

The generated ``inverse_dynamics`` (derive/dynamics.py) is affine in the pose
accelerations: ``force = M_id(g) g_ddot + h_id(g, g_dot)``, and the generated
``inverse_acceleration`` is affine in them too: ``q_a_ddot = J_q(g) g_ddot +
b(g, g_dot)`` with ``J_q = dq/dg`` and ``b = J_q_dot g_dot``.  One call of each
on the n_g + 1 samples ``(g, g_dot, e_k)`` and ``(g, g_dot, 0)`` gives, by
differences of an affine map (exact but for rounding: no step size),

* ``M_id[:, k] = force(e_k) - force(0)``, ``h_id = force(0)``,
* ``J_q[:, k] = q_a_ddot(e_k) - q_a_ddot(0)``, ``b = q_a_ddot(0)``,

and from them the equations of motion

* pose coordinates: ``J_q^T force = M_g g_ddot + h_g`` with ``M_g = J_q^T M_id``
  (symmetric: the Hessian of the kinetic energy in g_dot) and ``h_g = J_q^T h_id``;
* actuator coordinates: ``force = M_a q_a_ddot + h_a`` with ``M_a = M_id J_q^-1 =
  J_q^-T M_g J_q^-1`` and ``h_a = h_id - M_a b``.

The velocity terms, gravity and the external wrench are in h (its ``wrench``
is the wrench ON the platform, so it enters h with a minus sign).  Why not
generated ``mass_matrix``/``bias_force`` evaluators: these two calls reuse the
checked, accuracy-screened kernels (the validity and the joint-limit checks
of every sample come with them), agree with ``inverse_dynamics`` to rounding
(tests/test_equations_of_motion.py: 1e-13 relative) and cost two small C calls
on backend 'c'.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin import budget
from parakin.dynamics import evaluator_inputs as _dyn
from parakin.errors import SingularConfigurationError
from parakin.inputs import real_array
from parakin.results import Masked
from parakin.runtime.evaluators import DEFAULT_BACKEND

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["Terms", "terms", "actuator_form", "pose_form", "masked", "solve"]

# bytes per user sample of the assembly: n_g + 1 evaluator samples of inputs and outputs
# (g, g_dot, g_ddot, wrench, force, q_a_ddot, constraint, power) at most ~40 doubles each
_BYTES_PER_SAMPLE = 8 * 40


class Terms:
    """The affine maps' coefficients at a batch of states (see the module docstring).

    Attributes
    ----------
    M_id : ndarray, shape (..., f, n_g)
        ``d force / d g_ddot`` [N per m/s^2 or rad/s^2].
    h_id : ndarray, shape (..., f)
        ``force`` at ``g_ddot = 0`` [N or N m].
    J_q : ndarray, shape (..., f, n_g)
        ``dq/dg``.
    b : ndarray, shape (..., f)
        ``q_a_ddot`` at ``g_ddot = 0``, i.e. ``J_q_dot g_dot`` [m/s^2 or rad/s^2].
    valid : ndarray of bool, shape (...)
        Where every evaluation was valid (all True with ``errors='raise'``).
    """

    __slots__ = ("M_id", "h_id", "J_q", "b", "valid")

    def __init__(self, M_id, h_id, J_q, b, valid):
        self.M_id, self.h_id, self.J_q, self.b, self.valid = M_id, h_id, J_q, b, valid


def _value(res: Any, errors: str) -> tuple[np.ndarray, np.ndarray | None]:
    if errors == "mask":
        return res.value, res.valid
    return res, None


def terms(mech: MechanismLike, func: str, g: ArrayLike, g_dot: ArrayLike, *, inertia: Any = None,
          gravity: ArrayLike | None = None, wrench: ArrayLike | None = None, geometry: Any = None,
          backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = 0.0, limits: Any = None,
          threads: int | None = None, acceleration: bool = True, dynamics: bool = True) -> Terms:
    """Evaluate the coefficients of the affine maps at states (g, g_dot).

    Parameters
    ----------
    mech : MechanismLike
        A mechanism with bodies and ``f == n_g``.
    func : str
        The public function (for messages).
    g, g_dot : array_like, shape (..., n_g)
        Pose and pose rates [m or rad; per s].
    inertia, gravity, wrench, geometry, backend, errors, singularity_tol, limits, threads
        As :meth:`parakin.mechanism.Mechanism.inverse_dynamics`.
    acceleration, dynamics : bool
        Whether to evaluate J_q, b (``inverse_acceleration``) and M_id, h_id (``inverse_dynamics``).

    Returns
    -------
    Terms
        Unevaluated parts are None.

    Raises
    ------
    ValueError
        Bad shapes or values, no bodies, ``f != n_g``; the evaluators' errors.
    MemoryBudgetError
        A batch whose assembly would exceed the memory budget.
    """
    ng, f = len(mech.coordinates), mech.f
    if ng != f:
        raise ValueError(f"{func}: {mech.name} has {ng} pose coordinates and {f} actuators; the equations of "
                         "motion in actuator coordinates need as many of each")
    shared = _dyn.shared_inputs(mech, func, inertia, gravity, evaluator="inverse_dynamics") if dynamics else None
    gg = real_array(g, "g", func, (ng,))
    gd = real_array(g_dot, "g_dot", func, (ng,))
    w = None if wrench is None else real_array(wrench, "wrench", func, (6,))
    try:
        shapes = [gg.shape[:-1], gd.shape[:-1]] + ([] if w is None else [w.shape[:-1]])
        batch = np.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError(f"{func}: the batch shapes of g, g_dot{', wrench' if w is not None else ''} do not "
                         f"broadcast: {', '.join(str(s) for s in shapes)}") from None
    budget.check(math.prod(batch) * (ng + 1) * _BYTES_PER_SAMPLE, f"{func} on a batch of shape {batch}",
                 "evaluate a smaller batch at a time")
    # the n_g + 1 samples of each state: (g, g_dot, e_k) for k < n_g, then (g, g_dot, 0)
    G = np.broadcast_to(gg[..., None, :], batch + (ng + 1, ng))
    Gd = np.broadcast_to(gd[..., None, :], batch + (ng + 1, ng))
    Gdd = np.broadcast_to(np.eye(ng + 1, ng), batch + (ng + 1, ng))
    kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol, func=func,
              limits=limits, threads=threads)
    valid = np.ones(batch, dtype=bool)
    J_q = b = M_id = h_id = None
    if acceleration:
        qdd, v = _value(mech.evaluate("inverse_acceleration", {"g": G, "g_dot": Gd, "g_ddot": Gdd}, **kw), errors)
        b = qdd[..., ng, :]
        J_q = np.swapaxes(qdd[..., :ng, :] - b[..., None, :], -1, -2)
        valid = valid if v is None else valid & v.all(axis=-1)
    if dynamics:
        named = {"g": G, "g_dot": Gd, "g_ddot": Gdd}
        if w is not None:
            named.update(_dyn.wrench_inputs(func, np.broadcast_to(w[..., None, :], batch + (ng + 1, 6))))
        dyn, v = _value(mech.evaluate("inverse_dynamics", named, shared=shared, **kw), errors)
        h_id = dyn.force[..., ng, :]
        M_id = np.swapaxes(dyn.force[..., :ng, :] - h_id[..., None, :], -1, -2)
        valid = valid if v is None else valid & v.all(axis=-1)
    if errors == "mask" and not valid.all():  # (NaN in the invalid samples: keep the solves finite there)
        bad = ~valid[..., None, None]
        J_q = None if J_q is None else np.where(bad, np.eye(f, ng), J_q)
        M_id = None if M_id is None else np.where(bad, np.eye(f, ng), M_id)
    return Terms(M_id, h_id, J_q, b, valid)


def solve(A: np.ndarray, b: np.ndarray, func: str, what: str) -> np.ndarray:
    """``np.linalg.solve`` of stacks, with a one-line error where a matrix is singular."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(f"{func}: {what} is singular at a sample (a singular pose: move away "
                                         "from it, or use errors='mask')") from None


def _solve_right(A: np.ndarray, B: np.ndarray, func: str) -> np.ndarray:
    """``A B^-1`` for stacks of square matrices (``(B^-T A^T)^T``)."""
    return np.swapaxes(solve(np.swapaxes(B, -1, -2), np.swapaxes(A, -1, -2), func, "J_q = dq/dg"), -1, -2)


def actuator_form(t: Terms, func: str) -> tuple[np.ndarray, np.ndarray]:
    """``(M_a, h_a)``: ``force = M_a q_a_ddot + h_a`` (M_a (..., f, f), h_a (..., f))."""
    M_a = _solve_right(t.M_id, t.J_q, func)
    h_a = t.h_id - np.einsum("...ij,...j->...i", M_a, t.b)
    return M_a, h_a


def pose_form(t: Terms) -> tuple[np.ndarray, np.ndarray]:
    """``(M_g, h_g)``: ``J_q^T force = M_g g_ddot + h_g`` (M_g (..., n_g, n_g), h_g (..., n_g))."""
    Jt = np.swapaxes(t.J_q, -1, -2)
    return Jt @ t.M_id, np.einsum("...ij,...j->...i", Jt, t.h_id)


def masked(value: Any, t: Terms, errors: str) -> Any:
    """The result as the ordinary methods return it (NaN where invalid with ``errors='mask'``)."""
    if errors != "mask":
        return value
    v = t.valid
    if isinstance(value, tuple):
        return Masked(type(value)(*(np.where(v.reshape(v.shape + (1,) * (x.ndim - v.ndim)), x, np.nan)
                                   for x in value)), v)
    return Masked(np.where(v.reshape(v.shape + (1,) * (value.ndim - v.ndim)), value, np.nan), v)
