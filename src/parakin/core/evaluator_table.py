"""Which generated evaluator each public method of :class:`~parakin.mechanism.Mechanism` calls.

One entry per method: the evaluator's name (a key of the one table of generated
evaluators, :data:`parakin.formulas.evaluators.EVALUATORS`, which derive/ builds from),
the output ports it returns and how they are combined.  Everything else is
read from the evaluator's signature when a mechanism first uses it
(:func:`resolve`): its inputs and their sizes, and the guards its diagnostic
output ports call for (:func:`parakin.core.validity.guards_of`; an evaluator with a
transmission measure also gets the accuracy check of :mod:`parakin.core.accuracy`).
A new evaluator needs an entry in :mod:`parakin.formulas.evaluators`, its formulas in
derive/, one entry here and a thin method calling ``Mechanism.evaluate``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from parakin.core.validity import guards_of
from parakin.errors import GeneratedArtifactError
from parakin.results import Dynamics, Motion
from parakin.runtime import evaluators as ev

__all__ = ["Entry", "EVALUATORS", "Resolved", "resolve"]


class Entry(NamedTuple):
    """A public method's evaluator.

    Attributes
    ----------
    evaluator : str
        The generated evaluator (MANIFEST.json ``signatures``).
    outputs : tuple of str
        Its output ports that the method returns, in this order.
    combine : callable or None
        Makes the result of several outputs (a tuple, a named tuple); None: the one output itself.
    optional : tuple of str
        Batched inputs the method may leave out: the evaluator gets zeros.
    accuracy_estimate : bool
        Whether the a-posteriori accuracy check of :mod:`parakin.core.accuracy` runs where the
        evaluator divides by a transmission (every evaluator of the table: the kinematics and,
        checked against 100-digit evaluations in tests/test_singular_accuracy.py, the dynamics).
    limits : bool
        Whether the joint limits are checked (:func:`parakin.core.joint_limits.enforce`): every
        evaluator that looks at the limbs' joints; not the pose maps, which describe the
        platform alone (pose, coordinate maps, twist, accelerator from coordinate rates).
    """

    evaluator: str
    outputs: tuple[str, ...]
    combine: Callable[..., Any] | None = None
    optional: tuple[str, ...] = ()
    accuracy_estimate: bool = True
    limits: bool = True


def _tuple(*values):
    return tuple(values)


EVALUATORS: dict[str, Entry] = {
    "inverse_kinematics": Entry("inverse_kinematics", ("q",)),
    "pose": Entry("pose", ("r", "R"), _tuple, limits=False),
    "constrained_coordinates": Entry("pose", ("constrained",), limits=False),
    "coordinate_maps": Entry("coordinate_maps", ("J_v", "H_v", "J_w", "H_w"), _tuple, limits=False),
    "jacobian": Entry("jacobian", ("J",)),
    "actuator_jacobian": Entry("actuator_jacobian", ("J_q",)),
    "hessian": Entry("hessian", ("H",)),
    "twist": Entry("twist", ("twist",), limits=False),
    "accelerator": Entry("accelerator", ("accelerator",), limits=False),
    "inverse_velocity": Entry("inverse_velocity", ("q_a_dot",)),
    "inverse_acceleration": Entry("inverse_acceleration", ("q_a_ddot",)),
    "forward_velocity": Entry("forward_velocity", ("twist",)),
    "forward_accelerator": Entry("forward_accelerator", ("accelerator",)),
    "limb_joint_rates": Entry("limb_joint_rates", ("theta_dot",)),
    "limb_joint_accelerations": Entry("limb_joint_accelerations", ("theta_ddot",)),
    "motion": Entry("motion", Motion._fields, Motion),
    "inverse_dynamics": Entry("inverse_dynamics", Dynamics._fields, Dynamics,
                              optional=("wrench_force", "wrench_moment")),
    "dynamics_regressor": Entry("dynamics_regressor", ("Y",)),
    # K divides by no transmission (LDL^T pivots of the limbs' A_i; the pivot ratio screens J's rank)
    "stiffness": Entry("stiffness", ("K",), accuracy_estimate=False),
    "mass_matrix": Entry("mass_matrix", ("M", "M_g"), _tuple),
    "equations_of_motion": Entry("equations_of_motion", ("M", "h", "M_g", "h_g"), _tuple,
                                 optional=("wrench_force", "wrench_moment")),
}


class Resolved(NamedTuple):
    """An entry with what its evaluator's signature says, for one mechanism.

    Attributes
    ----------
    entry : Entry
        The table's entry.
    inputs : tuple of (str, int)
        Batched inputs (name, number of components), in the evaluator's order.
    guards : frozenset of str
        Guards its diagnostic outputs call for ('reach', 'transmission', 'pivot').
    accuracy : bool
        Whether its outputs get the a-posteriori accuracy check (it divides by a transmission).
    """

    entry: Entry
    inputs: tuple[tuple[str, int], ...]
    guards: frozenset[str]
    accuracy: bool


def resolve(method: str, key: str, shared: tuple[str, ...] = ev.SHARED) -> Resolved:
    """The entry of ``method`` resolved against mechanism ``key``'s MANIFEST.json.

    Parameters
    ----------
    method : str
        A key of :data:`EVALUATORS`.
    key : str
        The mechanism's generated folder (built-in name or path).
    shared : tuple of str
        Inputs that are not batched (given once for all samples: geometry, inertia, gravity).

    Returns
    -------
    Resolved

    Raises
    ------
    GeneratedArtifactError
        The evaluator or one of the entry's outputs is missing (generated files
        older than this parakin: regenerate them)."""
    entry = EVALUATORS[method]
    sig = ev.signature(entry.evaluator, key)
    memo = _RESOLVED.get((method, key, shared))
    if memo is not None and memo[0] is sig:  # (a new signature after ev.clear_caches(): resolved again)
        return memo[1]
    outputs = [o for o, _ in sig["outputs"]]
    missing = [o for o in entry.outputs if o not in outputs]
    if missing:
        raise GeneratedArtifactError(f"{key}: generated evaluator {entry.evaluator!r} has no output(s) "
                                     f"{', '.join(missing)}; regenerate the generated files")
    inputs = tuple((name, int(shape[0]) if shape else 1) for name, shape in sig["inputs"] if name not in shared)
    guards = guards_of(outputs)
    res = Resolved(entry, inputs, guards, "transmission" in guards and entry.accuracy_estimate)
    _RESOLVED[(method, key, shared)] = (sig, res)
    return res


_RESOLVED: dict[tuple, tuple[dict, Resolved]] = {}  # (method, key, shared) -> (the signature used, result)
