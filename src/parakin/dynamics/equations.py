"""The equations of motion in actuator (or pose) coordinates from the generated evaluators.

``mass_matrix`` and ``equations_of_motion`` are generated (derive/motion_equations.py):
``force = M q_a_ddot + h`` in actuator coordinates, M by the virtual work of the bodies'
momenta ``I_b V_b`` through J^+ (symmetric in every rounding), h the inverse dynamics'
force at ``q_a_ddot = 0`` (velocity terms, gravity, minus the external wrench's share:
its ``wrench`` is the wrench ON the platform), and their pose coordinates' form
``J_q^T force = M_g g_ddot + h_g`` (``M_g = J_q^T M J_q``, ``h_g = J_q^T (h + M b)``,
``q_a_ddot = J_q g_ddot + b``).  Only J^+ is inverted, so M and h exist where the pose
coordinates are singular but J is not (theta = 0 of the 3-PRS).

Every call goes through ``Mechanism.evaluate`` (validity, accuracy and joint-limit checks
of every sample come with it).  tests/test_equations_of_motion.py checks them against the
affine maps of ``inverse_dynamics`` and ``inverse_acceleration`` (tests/_affine_eom.py)
to 1e-12 relative.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.dynamics import evaluator_inputs as _dyn
from parakin.errors import SingularConfigurationError
from parakin.inputs import real_array
from parakin.results import Masked

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["check_square", "mass", "motion_terms", "masked", "solve", "acceleration_bias", "identity_where_invalid",
           "both_valid"]


def check_square(mech: MechanismLike, func: str) -> None:
    """A one-line error unless the mechanism has as many pose coordinates as actuators."""
    ng, f = len(mech.coordinates), mech.f
    if ng != f:
        raise ValueError(f"{func}: {mech.name} has {ng} pose coordinates and {f} actuators; the equations of "
                         "motion in actuator coordinates need as many of each")


def _split(res: Any, errors: str) -> tuple[Any, np.ndarray | None]:
    return (res.value, res.valid) if errors == "mask" else (res, None)


def both_valid(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """Where both masks are valid (None: no mask, errors='raise')."""
    return b if a is None else a if b is None else a & b


def identity_where_invalid(A: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    """Identity matrices at the invalid samples (NaN there): the solves stay finite, masked later."""
    return A if valid is None or valid.all() else np.where(valid[..., None, None], A, np.eye(A.shape[-1]))


def mass(mech: MechanismLike, func: str, g: ArrayLike, *, inertia: Any = None, **kw: Any) -> tuple:
    """``(M (..., f, f), M_g (..., n_g, n_g), valid or None)`` from the generated ``mass_matrix``.

    ``kw``: geometry, backend, errors, singularity_tol, limits, threads (as
    :meth:`parakin.mechanism.Mechanism.inverse_dynamics`)."""
    check_square(mech, func)
    both = _dyn.shared_inputs(mech, func, inertia, evaluator="mass_matrix")

    def shared(geo: dict) -> dict:  # (the evaluator takes no gravity)
        return {"inertia": both(geo)["inertia"]}

    res = mech.evaluate("mass_matrix", {"g": g}, func=func, shared=shared, **_policy(kw))
    (M, M_g), valid = _split(res, kw["errors"])
    return M, M_g, valid


def motion_terms(mech: MechanismLike, func: str, g: ArrayLike, g_dot: ArrayLike, *, inertia: Any = None,
                 gravity: ArrayLike | None = None, wrench: ArrayLike | None = None, **kw: Any) -> tuple:
    """``(M, h, M_g, h_g, valid or None)`` from the generated ``equations_of_motion`` (M (..., f, f),
    h (..., f); M_g (..., n_g, n_g), h_g (..., n_g) the pose coordinates' form)."""
    check_square(mech, func)
    shared = _dyn.shared_inputs(mech, func, inertia, gravity, evaluator="equations_of_motion")
    named = {"g": g, "g_dot": g_dot, **_dyn.wrench_inputs(func, wrench)}
    res = mech.evaluate("equations_of_motion", named, func=func, shared=shared, **_policy(kw))
    (M, h, M_g, h_g), valid = _split(res, kw["errors"])
    return M, h, M_g, h_g, valid


def acceleration_bias(mech: MechanismLike, func: str, g: ArrayLike, g_dot: ArrayLike, **kw: Any) -> tuple:
    """``(b (..., f), valid or None)``: ``b = J_q_dot g_dot``, the actuator accelerations at ``g_ddot = 0``
    (``q_a_ddot = J_q g_ddot + b``), from the generated ``inverse_acceleration``."""
    gg = real_array(g, "g", func, (len(mech.coordinates),))
    res = mech.evaluate("inverse_acceleration", {"g": gg, "g_dot": g_dot, "g_ddot": np.zeros_like(gg)}, func=func,
                        **_policy(kw))
    return _split(res, kw["errors"])


def _policy(kw: dict) -> dict:
    keys = ("geometry", "backend", "errors", "singularity_tol", "limits", "threads")
    return {k: kw[k] for k in keys if k in kw}


def solve(A: np.ndarray, b: np.ndarray, func: str, what: str) -> np.ndarray:
    """``np.linalg.solve`` of stacks, with a one-line error where a matrix is singular."""
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(f"{func}: {what} is singular at a sample (a singular pose: move away "
                                         "from it, or use errors='mask')") from None


def masked(value: Any, valid: np.ndarray, errors: str) -> Any:
    """The result as the ordinary methods return it (NaN where invalid with ``errors='mask'``)."""
    if errors != "mask":
        return value
    v = valid

    def nan(x):
        return np.where(v.reshape(v.shape + (1,) * (x.ndim - v.ndim)), x, np.nan)

    if isinstance(value, tuple):
        return Masked(type(value)(*(nan(x) for x in value)), v)
    return Masked(nan(value), v)

