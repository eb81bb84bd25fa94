"""The objectives of a synthesis: one registry, one entry per quantity a designer minimizes.

Each entry states its quantity at one task sample (CasADi SX of the pose and the geometry,
from the generated Functions) and how the samples combine into one number,
so IPOPT gets its exact gradient and Hessian by automatic differentiation of the generated
Functions.  A new objective is one :class:`Objective` added to :data:`OBJECTIVES`: the
stiffness and natural-frequency objectives go here once their generated evaluators exist,
with a ``per_sample`` that calls them through ``ctx.evaluator(name, ...)`` (the smallest
eigenvalue of the stiffness in a smooth form, as :func:`kappa_function` does for the
condition number) and the ``combine`` of the condition entry (:func:`aggregate`).

The actuator forces
-------------------
``force``: the generated ``inverse_dynamics`` along the task trajectory, with the bodies'
inertial parameters built from the description's expressions of the geometry in CasADi (a
longer rod is heavier where the description says so), gravity from the description, no
external wrench; times ``lever`` [m] (a ball screw's lead / 2 pi) for motor torques
[N m]; combined by the power mean over samples and actuators, ``p = 2`` the RMS.

The condition number
--------------------
The per-sample measure is the Schatten-``2k`` condition number of the unit-scaled J of
:mod:`parakin.kinematics.conditioning` (``D_r J D_c``, the same scaling, built here in
CasADi from the generated ``jacobian`` Function)::

    kappa_k = (tr(M^k) tr(M^-k))^(1/(2k)),   M = (D_r J D_c)^T (D_r J D_c)

It is smooth also where singular values repeat (the symmetric poses of the 3-PRS, where
``cond_2`` itself has a kink) and bounds the 2-norm condition number on both sides,
``cond_2 <= kappa_k <= 6^(1/k) cond_2`` for a 6 x 6 J (each trace is at most 6 times its
largest term), so ``kappa_k <= bound`` implies ``cond_2 <= bound``.  The samples are
aggregated by a power mean ``((1/n) sum kappa_i^p)^(1/p)`` (p = 1: the mean; large p:
towards the worst) or a log-sum-exp ``log((1/n) sum exp(t kappa_i)) / t``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["OBJECTIVES", "Objective", "aggregate", "kappa_function", "power_mean"]


@dataclass(frozen=True)
class Objective:
    """One registered objective.

    Attributes
    ----------
    name : str
        The name a design file uses (``[objective] name = ...``).
    summary : str
        One line for reports and ``--help``.
    unit : str
        The unit of its value.
    options : dict
        Its options and their defaults (anything else in the design file is refused).
    per_sample : callable
        ``per_sample(ctx, options) -> casadi.SX`` column: the quantity at one task sample
        (``ctx`` a :class:`parakin.design.problem.Context`: the pose and geometry symbols and
        the generated evaluators at them).  It also checks the options.
    combine : callable
        ``combine(values, options) -> casadi.MX`` scalar from the per-sample values, (m, n).
    """

    name: str
    summary: str
    unit: str
    options: dict
    per_sample: Callable[[Any, dict], Any]
    combine: Callable[[Any, dict], Any]
    over: str = "task"
    """``"task"``: the task workspace's samples; ``"trajectory"``: the task trajectory's
    (``ctx.g_dot``, ``ctx.g_ddot`` are then its rates and accelerations)."""


def kappa_function(f: int, actuated_revolute: tuple[bool, ...], k: int):
    """The per-sample smooth condition number as a CasADi Function ``(J[36], L) -> kappa``.

    Parameters
    ----------
    f : int
        Rows of J that are actuation rows (the rest are constraint rows).
    actuated_revolute : tuple of bool
        Per actuation row: a revolute actuator (its row is multiplied by L).
    k : int
        The Schatten index is 2k; a power of two (M^k by repeated squaring).

    Returns
    -------
    casadi.Function
        ``J`` row-major 6 x 6 as the generated ``jacobian`` gives it, ``L`` [m] the
        characteristic length; ``kappa`` dimensionless, >= cond_2.
    """
    import casadi as ca

    J = ca.SX.sym("J", 36)
    L = ca.SX.sym("L")
    Jm = ca.reshape(J, 6, 6).T  # row-major -> the 6 x 6 matrix
    Jm = ca.horzcat(Jm[:, :3], Jm[:, 3:] / L)  # D_c: moment columns divided by L
    rows = []
    for r in range(6):
        row = Jm[r, :]
        if r >= f:  # constraint rows: only a normalization convention, scaled to unit length
            row = row / ca.norm_2(row)
        elif actuated_revolute[r]:
            row = row * L
        rows.append(row)
    Js = ca.vertcat(*rows)
    M = Js.T @ Js
    Minv = ca.solve(M, ca.SX.eye(6))
    Mk, Mik = M, Minv
    for _ in range(k.bit_length() - 1):
        Mk, Mik = Mk @ Mk, Mik @ Mik
    kappa = (ca.trace(Mk) * ca.trace(Mik)) ** (1.0 / (2 * k))
    return ca.Function("kappa", [J, L], [kappa], ["J", "L"], ["kappa"])


def aggregate(values, how: str, p: float, t: float):
    """The smooth worst or mean of per-sample values (a CasADi row vector): see the module."""
    import casadi as ca

    n = values.numel()
    if how == "pmean":
        return (ca.sum2(values ** p) / n) ** (1.0 / p)
    if how == "logsumexp":
        top = ca.mmax(values)  # shifted for range; exact: log(sum exp(t v)) = t m + log(sum exp(t (v - m)))
        return top + ca.log(ca.sum2(ca.exp(t * (values - top))) / n) / t
    raise ValueError(f"design: aggregate must be 'pmean' or 'logsumexp', got {how!r}")


def _check_condition(options: dict) -> None:
    k = options["k"]
    if isinstance(k, bool) or not isinstance(k, int) or k < 1 or k & (k - 1):
        raise ValueError(f"design: objective condition: k must be a power of two (1, 2, 4, 8, ...), got {k!r}")
    for name in ("p", "t"):
        v = options[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 1 <= v <= 1e3:
            raise ValueError(f"design: objective condition: {name} must be a number in [1, 1000], got {v!r}")


def _condition_sample(ctx, options: dict):
    _check_condition(options)
    return ctx.kappa(options["k"])


def _condition_combine(values, options: dict):
    return aggregate(values, options["aggregate"], options["p"], options["t"])


def power_mean(values, p: float):
    """``((1/N) sum |v|^p)^(1/p)`` over every entry of ``values`` (CasADi): p = 2 is the RMS,
    a large p tends to the peak (from below: ``peak / N^(1/p) <= mean <= peak``)."""
    import casadi as ca

    n = values.numel()
    return (ca.sum1(ca.sum2((values ** 2) ** (p / 2))) / n) ** (1.0 / p)


def _force_sample(ctx, options: dict):
    p, lever = options["p"], options["lever"]
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 2 <= p <= 64:
        raise ValueError(f"design: objective force: p must be a number in [2, 64] (2: RMS), got {p!r}")
    if isinstance(lever, bool) or not isinstance(lever, (int, float)) or not 0 < lever < 1e3:
        raise ValueError(f"design: objective force: lever must be a positive number [m], got {lever!r}")
    return ctx.inverse_dynamics()["force"] * lever


def _force_combine(values, options: dict):
    return power_mean(values, options["p"])


OBJECTIVES: dict[str, Objective] = {
    "condition": Objective(
        "condition", "smooth worst (power mean) condition number of the unit-scaled J over the task samples", "1",
        {"aggregate": "pmean", "p": 8.0, "t": 1.0, "k": 8}, _condition_sample, _condition_combine),
    "force": Objective(
        "force", "power mean of the actuator forces (times lever: motor torques) along the task trajectory, from "
        "the inverse dynamics (p = 2: RMS; large p: towards the peak)", "N or N m",
        {"p": 2.0, "lever": 1.0}, _force_sample, _force_combine, "trajectory"),
}
