"""The evaluators every described mechanism gets: the one table derive/ builds from and the
runtime's method table (:mod:`parakin.core.evaluator_table`) refers to.

Each entry gives an evaluator's one-line summary (the first line of every generated
docstring and prototype comment, with the paper's equation), its input ports in order,
and the output ports every mechanism's evaluator has, first and in this order; then the
outputs only some mechanisms have (``optional``: a reach measure where a limb can fail
to reach, constrained coordinates where the description has some), and last the
diagnostic ports the validity policy reads (:data:`DIAGNOSTICS`).  derive/ checks each
evaluator it builds against this table (:func:`check_ports`), so the two cannot drift;
``tests/test_evaluator_table.py`` checks the runtime's table and every MANIFEST.json.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["DIAGNOSTICS", "EVALUATORS", "FUSED", "EvaluatorSpec", "check_ports"]


class EvaluatorSpec(NamedTuple):
    """One generated evaluator.

    Attributes
    ----------
    summary : str
        One line: what it returns, with the paper's equation.
    inputs : tuple of str
        Input ports, in the generated functions' argument order.
    outputs : tuple of str
        Output ports every mechanism's evaluator has, first, in this order.
    optional : tuple of str
        Output ports that follow where the description calls for them, in this order.
    """

    summary: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    optional: tuple[str, ...] = ()


# what the validity policy reads (parakin.core.validity): trailing ports of many evaluators
DIAGNOSTICS = ("min_reach", "min_transmission", "pivot_ratio")

_G = ("g", "geometry")
_RATES = ("g", "g_dot", "geometry")
_ACCELERATIONS = ("g", "g_dot", "g_ddot", "geometry")

EVALUATORS: dict[str, EvaluatorSpec] = {
    "inverse_kinematics": EvaluatorSpec(
        "Actuated joint displacements q (closed-form inverse kinematics).", _G, ("q",), ("reach",)),
    "diagnostics": EvaluatorSpec(
        "Per-limb reach, shortfall and transmission (for error messages).", _G, (), ("reach", "shortfall",
                                                                                    "transmission")),
    "pose": EvaluatorSpec(
        "Platform pose: position r of O' and orientation R (and the constrained coordinates).", _G, ("r", "R"),
        ("constrained",)),
    "coordinate_maps": EvaluatorSpec(
        "J_v, H_v, J_w, H_w: v = J_v g_dot, v_dot = J_v g_ddot + g_dot^T H_v g_dot.", _G,
        ("J_v", "H_v", "J_w", "H_w")),
    "twist": EvaluatorSpec("Platform twist (v; w) at O' on base axes.", _RATES, ("twist",)),
    "accelerator": EvaluatorSpec(
        "Platform accelerator A = (v_dot - w x v; w_dot) at O' (Eq. 13).", _ACCELERATIONS, ("accelerator",)),
    "jacobian": EvaluatorSpec(
        "Generalized Jacobian J = [J_a; J_c] (Eq. 6): normalized wrenches at O'.", _G, ("J",)),
    "actuator_jacobian": EvaluatorSpec(
        "dq/dg = J_a [J_v; J_w], for forward position kinematics.", _G, ("J_q",)),
    "hessian": EvaluatorSpec(
        "Manipulator Hessian H = [H_a; H_c] (Eq. 17, Fig. 2), layer first.", _G, ("H",)),
    "inverse_velocity": EvaluatorSpec("Actuator rates q_a_dot = J_a $_t (Eq. 6).", _RATES, ("q_a_dot",)),
    "inverse_acceleration": EvaluatorSpec(
        "Actuator accelerations q_a_ddot = J_a A - $_t^T J_a^T H_a J_a $_t (Eq. 18).", _ACCELERATIONS,
        ("q_a_ddot",)),
    "motion": EvaluatorSpec(
        "Everything along a path at once: q, q_a_dot, q_a_ddot, twist, acceleration.", _ACCELERATIONS,
        ("q", "q_a_dot", "q_a_ddot", "twist", "acceleration")),
    "forward_velocity": EvaluatorSpec(
        "Platform twist $_t = J^+ q_dot = J_a^P q_a_dot (Eq. 7).", ("g", "q_a_dot", "geometry"), ("twist",)),
    "forward_accelerator": EvaluatorSpec(
        "Platform accelerator A = J^+ (q_ddot + q_dot^T H q_dot) (Eq. 19).", ("g", "q_a_dot", "q_a_ddot", "geometry"),
        ("accelerator",)),
    # derive/ appends the limbs' joint labels to this summary: "... (Eq. 8) [leg1: ...]."
    "limb_joint_rates": EvaluatorSpec(
        "Joint rates of every limb theta_dot_i = J_i^LP q_dot (Eq. 8).", ("g", "q_a_dot", "geometry"),
        ("theta_dot",)),
    "limb_joint_accelerations": EvaluatorSpec(
        "Joint accelerations of every limb (Eq. 20).", ("g", "q_a_dot", "q_a_ddot", "geometry"), ("theta_ddot",)),
    # descriptions with bodies (rigid-body dynamics)
    "inverse_dynamics": EvaluatorSpec(
        "Actuator forces and constraint wrench intensities (Newton-Euler and virtual work through J^+, J_i^LP).",
        ("g", "g_dot", "g_ddot", "wrench_force", "wrench_moment", "inertia", "gravity", "geometry"),
        ("force", "constraint", "power")),
    "dynamics_regressor": EvaluatorSpec(
        "Regressor Y of the actuator forces: force = Y @ inertia (no external wrench).",
        ("g", "g_dot", "g_ddot", "gravity", "geometry"), ("Y",)),
    "mass_matrix": EvaluatorSpec(
        "Mass matrices: force = M q_a_ddot + h, J_q^T force = M_g g_ddot + h_g (virtual work of I_b V_b, J^+).",
        ("g", "inertia", "geometry"), ("M", "M_g")),
    "equations_of_motion": EvaluatorSpec(
        "M and the bias force h (velocity terms, gravity, external wrench): force = M q_a_ddot + h.",
        ("g", "g_dot", "wrench_force", "wrench_moment", "inertia", "gravity", "geometry"), ("M", "h", "M_g", "h_g")),
    # descriptions with joint limits
    "joint_limits": EvaluatorSpec(
        "Margins to the declared joint limits (stroke, passive joint ranges).", ("g", "limits", "geometry"),
        ("margin",), ("angle_cos", "angle_sin")),
    "limit_check": EvaluatorSpec(
        "Whether a pose is inside every declared joint limit: the smallest margin.", ("g", "limits", "geometry"),
        ("min_limit_margin",)),
    # descriptions with compliance in every limb (elastostatics; derive/stiffness.py)
    "stiffness": EvaluatorSpec(
        "Platform stiffness K = sum_i W_i (W_i^T C_i W_i)^-1 W_i^T at O' (limbs' beams, drives, bearings).",
        ("g", "compliance", "geometry"), ("K",)),
    # an evaluator and limit_check in one program, for the descriptions that declare limits: the
    # evaluator's own program unchanged, then the margin's operations it lacks (derive/fused.py), so
    # the same bits with or without the check; what backend 'c' runs when it checks the limits
    "inverse_acceleration_limited": EvaluatorSpec(
        "Actuator accelerations (Eq. 18) and the smallest joint-limit margin, in one pass.",
        ("g", "g_dot", "g_ddot", "limits", "geometry"), ("q_a_ddot", "min_limit_margin")),
    "inverse_dynamics_limited": EvaluatorSpec(
        "Actuator forces and constraint wrench intensities and the smallest joint-limit margin, in one pass.",
        ("g", "g_dot", "g_ddot", "wrench_force", "wrench_moment", "inertia", "gravity", "limits", "geometry"),
        ("force", "constraint", "power", "min_limit_margin")),
}

# fused evaluator -> the evaluator whose program it extends by limit_check's margin
FUSED = {"inverse_acceleration_limited": "inverse_acceleration", "inverse_dynamics_limited": "inverse_dynamics"}


def check_ports(name: str, inputs: list[str], outputs: list[str]) -> None:
    """Raise ValueError unless evaluator ``name`` has the table's inputs, then its outputs, then
    optional ones in the table's order, then diagnostics in :data:`DIAGNOSTICS`' order."""
    spec = EVALUATORS.get(name)
    if spec is None:
        raise ValueError(f"evaluator {name!r} is not in parakin.formulas.evaluators.EVALUATORS")
    if tuple(inputs) != spec.inputs:
        raise ValueError(f"evaluator {name!r}: inputs {tuple(inputs)} differ from the table's {spec.inputs}")
    head, rest = tuple(outputs[:len(spec.outputs)]), list(outputs[len(spec.outputs):])
    tail = [o for o in spec.optional + DIAGNOSTICS if o in rest]
    if head != spec.outputs or rest != tail:
        raise ValueError(f"evaluator {name!r}: outputs {tuple(outputs)} are not {spec.outputs} followed by some "
                         f"of {spec.optional + DIAGNOSTICS} in that order")
