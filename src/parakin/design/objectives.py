"""The objectives of a synthesis: one registry, one entry per quantity a designer minimizes.

Each entry states its quantity at one task sample (CasADi SX of the pose and the geometry,
from the generated Functions) and how the samples combine into one number,
so IPOPT gets its exact gradient and Hessian by automatic differentiation of the generated
Functions.  A new objective is one :class:`Objective` added to :data:`OBJECTIVES`.

The stiffness, the natural frequency
------------------------------------
``stiffness``: K from :mod:`parakin.design.stiffness` (the elastostatic model of
:mod:`parakin.stiffness.model` restated in CasADi SX; the compliance values are numbers,
the geometry symbolic); per sample ``reference * tr(C_b^k)^(1/k)``, C_b the translational
(force, [m/N]) or rotational (couple, [rad/(N m)]) 3 x 3 block of C = K^-1 at O'.  With
c_max the block's largest eigenvalue, ``c_max <= tr(C_b^k)^(1/k) <= 3^(1/k) c_max``: its
reciprocal is a smooth lower bound of the smallest stiffness (``min_translational`` or
``min_rotational`` of :meth:`Mechanism.stiffness_measures`), within ``3^(1/k)`` (1.15 at
k = 8).  ``reference`` (default 1e7 N/m or 1e5 N m/rad) makes the value dimensionless and
of order one.  Samples combine by the power mean (p large: towards the least stiff sample).
Minimizing it maximizes the stiffness.

``frequency``: per sample ``(2 pi reference)^2 tr((K^-1 M)^k)^(1/k)``, M the platform's
spatial inertia at O' (the limbs massless, as ``natural_frequencies(limbs=False)``); the
eigenvalues of K^-1 M are 1/omega_j^2, so ``reference / sqrt(value)`` is a lower bound of
the lowest natural frequency within ``6^(1/(2k))``.

The moving mass, the stroke
---------------------------
``mass``: the sum of every body's mass from the description's expressions [kg].
``stroke``: :func:`stroke_bound` of the inverse kinematics' q over the task samples, a
smooth upper bound of the largest actuator stroke [m or rad], divided by ``reference``
(default 0.01: an objective of order one, which IPOPT's L-BFGS needs to converge).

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

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from parakin.design.stiffness import platform_mass_sx, smooth_compliance, smooth_period

__all__ = ["OBJECTIVES", "Objective", "aggregate", "kappa_function", "power_mean", "stroke_bound"]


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


def _check_number(name: str, key: str, v, lo: float, hi: float, what: str) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
        raise ValueError(f"design: objective {name}: {key} must be {what} in [{lo:g}, {hi:g}], got {v!r}")


def _check_k(name: str, k) -> None:
    if isinstance(k, bool) or not isinstance(k, int) or k < 1 or k & (k - 1):
        raise ValueError(f"design: objective {name}: k must be a power of two (1, 2, 4, 8, ...), got {k!r}")


_STIFFNESS_REFERENCE = {"translational": 1e7, "rotational": 1e5}  # N/m, N m/rad: a machine tool's order


def _stiffness_sample(ctx, options: dict):
    block = options["block"]
    if block not in _STIFFNESS_REFERENCE:
        raise ValueError(f"design: objective stiffness: block must be 'translational' or 'rotational', got {block!r}")
    _check_k("stiffness", options["k"])
    _check_number("stiffness", "p", options["p"], 1, 1e3, "a number")
    _check_number("stiffness", "reference", options["reference"], 0, 1e13, "a stiffness (0: automatic)")
    ref = options["reference"] or _STIFFNESS_REFERENCE[block]
    return ref * smooth_compliance(ctx.stiffness(), block, options["k"])


def _frequency_sample(ctx, options: dict):
    import casadi as ca

    _check_k("frequency", options["k"])
    _check_number("frequency", "p", options["p"], 1, 1e3, "a number")
    _check_number("frequency", "reference", options["reference"], 1e-3, 1e6, "a frequency [Hz]")
    if ctx.mech.spec.platform is None:
        raise ValueError("design: objective frequency needs the platform's inertia ([platform] in the description)")
    R = ca.reshape(ctx.evaluator("pose")["R"], 3, 3).T  # row-major -> the 3 x 3 matrix
    M = platform_mass_sx(ctx.inertia()[:10], R)
    return (2 * math.pi * options["reference"]) ** 2 * smooth_period(ctx.stiffness(), M, options["k"])


def _pmean_combine(values, options: dict):
    return power_mean(values, options["p"])


def _mass_sample(ctx, options: dict):
    import casadi as ca

    inertia = ctx.inertia()
    return ca.sum1(inertia[0::10])  # every body's mass (platform and the limbs' moving links)


def _mass_combine(values, options: dict):
    return values[0, 0]  # the same at every sample: it does not depend on the pose


def stroke_bound(values, t: float):
    """The smooth largest actuator stroke over the samples, an upper bound (CasADi, ``values`` (m, n)).

    Per actuator ``LSE_t(q) + LSE_t(-q)`` with ``LSE_t(v) = log(sum_i exp(t v_i)) / t`` (a sum, not a
    mean: ``max v <= LSE_t(v) <= max v + log(n) / t``), so it lies in ``[range, range + 2 log(n)/t]``;
    over the actuators the same LSE (``+ log(m) / t`` at most): ``stroke <= value <= stroke +
    (2 log(n) + log(m)) / t``.
    """
    import casadi as ca

    def lse(v, axis_sum):
        top = ca.mmax(v)  # shifted for range (exact, as :func:`aggregate`)
        return top + ca.log(axis_sum(ca.exp(t * (v - top)))) / t

    strokes = ca.vertcat(*[lse(values[r, :], ca.sum2) + lse(-values[r, :], ca.sum2) for r in range(values.size1())])
    return lse(strokes, ca.sum1)


def _stroke_sample(ctx, options: dict):
    _check_number("stroke", "t", options["t"], 1, 1e8, "a sharpness [1/m or 1/rad]")
    _check_number("stroke", "reference", options["reference"], 1e-9, 1e3, "a stroke [m or rad]")
    return ctx.evaluator("inverse_kinematics")["q"]


def _stroke_combine(values, options: dict):
    # divided by the reference: an objective of order one (IPOPT's L-BFGS stalls on one of 0.1)
    return stroke_bound(values, options["t"]) / options["reference"]


OBJECTIVES: dict[str, Objective] = {
    "condition": Objective(
        "condition", "smooth worst (power mean) condition number of the unit-scaled J over the task samples", "1",
        {"aggregate": "pmean", "p": 8.0, "t": 1.0, "k": 8}, _condition_sample, _condition_combine),
    "force": Objective(
        "force", "power mean of the actuator forces (times lever: motor torques) along the task trajectory, from "
        "the inverse dynamics (p = 2: RMS; large p: towards the peak)", "N or N m",
        {"p": 2.0, "lever": 1.0}, _force_sample, _force_combine, "trajectory"),
    "stiffness": Objective(
        "stiffness", "reference / (smooth smallest stiffness) over the task samples: the power mean of tr(C_b^k)^(1/k), "
        "C_b the translational or rotational block of K^-1 (>= 1/the block's smallest stiffness)", "1",
        {"block": "translational", "k": 8, "p": 8.0, "reference": 0.0}, _stiffness_sample, _pmean_combine),
    "frequency": Objective(
        "frequency", "(reference / smooth lowest natural frequency)^2 over the task samples (the platform on the "
        "elastic limbs, limbs massless): the power mean of (2 pi reference)^2 tr((K^-1 M)^k)^(1/k)", "1",
        {"k": 8, "p": 8.0, "reference": 100.0}, _frequency_sample, _pmean_combine),
    "mass": Objective(
        "mass", "the moving mass: every body's mass from the description's expressions of the geometry", "kg",
        {}, _mass_sample, _mass_combine),
    "stroke": Objective(
        "stroke", "the smooth largest actuator stroke the task samples need / reference (an upper bound: "
        "log-sum-exp of the inverse kinematics' q, sharpness t)", "1",
        {"t": 1e4, "reference": 0.01}, _stroke_sample, _stroke_combine),
}
