"""The synthesis as one nonlinear program in CasADi: variables, objective, constraints.

The decision variables are the chosen description parameters, scaled to
``x_phys = lower + (upper - lower) * x`` (x in [0, 1]: IPOPT sees unit-sized steps
whatever the lengths).  Every quantity comes from the generated CasADi Functions
(``generated/<mech>/casadi/*.casadi``), whose ``geometry`` input is here a symbolic
expression of x, mapped over the task samples; so the gradient, the constraint Jacobian
and the Hessian of the Lagrangian are exact (automatic differentiation).

Constraints (rows of ``g``, each family named in the report):

* ``reach``: every limb's reach measure at every sample at least ``reach_margin``
  (the description's ``reach`` expressions, dimensionless: 1 - s3x^2 - s3y^2 for the 3-PRS),
* ``joint limits``: every declared limit's margin from the generated ``joint_limits``
  >= 0 at every sample.  The limits are the description's (or the design file's) values
  in absolute units: they do not scale with the geometry (a longer rod keeps the same
  stroke range),
* ``condition``: the smooth condition number (:mod:`parakin.design.objectives`) at every
  sample at most ``condition_max`` (which bounds ``cond_2`` too),
* one row per ``[[conditions]]`` of the description: ``than - smaller >= 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from parakin.core.joint_limits import limit_names
from parakin.design.objectives import OBJECTIVES, kappa_function
from parakin.formulas.backend import backend_of
from parakin.runtime import artifacts

__all__ = ["Context", "Problem", "build_problem"]


@dataclass
class Context:
    """What an objective or constraint sees at one task sample: CasADi SX symbols.

    Everything per sample is one SX Function of the pose ``g`` and the ``geometry``,
    mapped over the samples in one call (its derivatives are mapped SX Functions too,
    which is what keeps an IPOPT iteration over 1000 samples in milliseconds).

    Attributes
    ----------
    mech : Mechanism
        The mechanism.
    g : casadi.SX, (n_g, 1)
        The pose of one sample (generalized coordinates, SI).
    geometry : casadi.SX, (n_params, 1)
        Every parameter of the description [m or rad], in its order.
    """

    mech: Any
    g: Any
    geometry: Any
    _kappa: dict = field(default_factory=dict)
    _memo: dict = field(default_factory=dict)

    def evaluator(self, name: str, **inputs):
        """The generated CasADi Function ``name`` at this sample: its outputs by name (SX)."""
        key = (name, tuple(sorted(inputs)))
        if key not in self._memo:
            f = artifacts.casadi_function(self.mech.key, name)
            args = {"g": self.g, "geometry": self.geometry, **inputs}
            self._memo[key] = f.call({k: v for k, v in args.items() if k in f.name_in()})
        return self._memo[key]

    @property
    def length(self):
        """The characteristic length L [m] (the description's ``length`` parameter), symbolic."""
        return self.geometry[self.mech.parameters.index(self.mech.spec.length)]

    def kappa(self, k: int):
        """The smooth condition number at this sample (shared by objective and constraint)."""
        if k not in self._kappa:
            revolute = tuple(lb.actuated_type != "P" for lb in self.mech.spec.limbs if lb.actuated)
            self._kappa[k] = kappa_function(self.mech.f, revolute, k)(self.evaluator("jacobian")["J"], self.length)
        return self._kappa[k]


@dataclass
class Problem:
    """The NLP of a synthesis and how to read its rows.

    Attributes
    ----------
    nlp : dict
        ``{'x', 'f', 'g'}`` CasADi MX expressions (x scaled, see the module).
    names : tuple of str
        The decision variables (description parameters).
    lower, upper : ndarray, (n_vars,)
        Their bounds [m or rad].
    fixed : dict of str to float
        The other parameters' values.
    lbg, ubg : ndarray, (n_g,)
        The constraint rows' bounds.
    families : list of (str, slice)
        Which rows belong to which constraint family.
    functions : dict
        ``f(x)``, ``g(x)`` as CasADi Functions of the scaled variables.
    """

    nlp: dict
    names: tuple
    lower: np.ndarray
    upper: np.ndarray
    fixed: dict
    lbg: np.ndarray
    ubg: np.ndarray
    families: list
    functions: dict

    def physical(self, x) -> np.ndarray:
        """Scaled variables -> parameter values [m or rad]."""
        return self.lower + (self.upper - self.lower) * np.asarray(x, float).reshape(-1)

    def scaled(self, values) -> np.ndarray:
        """Parameter values [m or rad] -> scaled variables."""
        return (np.asarray(values, float).reshape(-1) - self.lower) / (self.upper - self.lower)

    def geometry(self, x) -> dict:
        """All parameter values for the scaled variables ``x`` (the fixed ones included)."""
        out = dict(self.fixed)
        out.update(zip(self.names, (float(v) for v in self.physical(x)), strict=True))
        return out


def _joint_limits(ctx: Context, lim: np.ndarray, names: tuple, add) -> None:
    """The stroke rows ``min <= q <= max`` (from the inverse kinematics: the generated stroke margin
    ``min(q - min, max - q)`` has a kink mid-range that stalls IPOPT's barrier) and the angle
    margins of the generated ``joint_limits`` (smooth: ``cos(phi - centre) - cos(half width)``)."""
    import casadi as ca

    stroke = [k for k, (_, _, kind) in enumerate(names) if kind == "stroke"]
    if stroke:
        q = ctx.evaluator("inverse_kinematics")["q"]
        if len(stroke) != q.size1():
            raise ValueError(f"design: {len(stroke)} stroke limits for {q.size1()} actuators: cannot pair them")
        for r, k in enumerate(stroke):
            add(f"stroke {names[k][0]}", q[r], lim[k, 0], lim[k, 1])
    margin = ctx.evaluator("joint_limits", limits=ca.DM(lim.reshape(-1)))["margin"]
    for k, (limb, joint, kind) in enumerate(names):
        if kind != "stroke":
            add(f"joint limit {limb} {joint}", margin[k], 0.0, math.inf)


def _rows(ctx: Context, spec, mech) -> list:
    """Every per-sample constraint row: (family, SX scalar, lower, upper)."""
    rows = []

    def add(family, expr, lo, hi):
        rows.append((family, expr, lo, hi))

    c = spec.constraints
    reach = ctx.evaluator("inverse_kinematics")["reach"]
    for r, limb in enumerate(lb.name for lb in mech.spec.limbs if lb.actuated):
        add(f"reach {limb}", reach[r], c.reach_margin, math.inf)
    if c.joint_limits and mech.has_joint_limits:
        _joint_limits(ctx, mech.limit_vector("design", c.limits).reshape(-1, 2), limit_names(mech.spec), add)
    if c.condition_max is not None:
        add("condition", ctx.kappa(c.condition_k), -math.inf, c.condition_max)
    return rows


def build_problem(spec, mech, samples: np.ndarray) -> Problem:
    """The NLP of a :class:`parakin.design.spec.DesignSpec` on the task ``samples`` (n, n_g).

    Returns
    -------
    Problem
    """
    import casadi as ca

    names = tuple(spec.variables)
    unknown = (set(names) | set(spec.fixed)) - set(mech.parameters)
    if unknown:
        raise ValueError(f"design: {', '.join(sorted(unknown))} is not a parameter of {mech.name} "
                         f"(parameters: {', '.join(mech.parameters)})")
    lower = np.array([spec.variables[n][0] for n in names], float)
    upper = np.array([spec.variables[n][1] for n in names], float)
    fixed = {n: v for n, v in mech.default_geometry.as_dict().items() if n not in names}
    fixed.update({n: v for n, v in spec.fixed.items() if n not in names})
    n = samples.shape[0]
    ctx = Context(mech, ca.SX.sym("g", len(mech.coordinates)), ca.SX.sym("geometry", len(mech.parameters)))
    per_sample = [OBJECTIVES[name].per_sample(ctx, options) for name, _, options in spec.objectives]
    rows = _rows(ctx, spec, mech)
    sizes = [e.numel() for e in per_sample]
    F = ca.Function("per_sample", [ctx.g, ctx.geometry], [ca.vertcat(*per_sample, *(r[1] for r in rows))])
    x = ca.MX.sym("x", len(names))
    phys = {k: lower[i] + (upper[i] - lower[i]) * x[i] for i, k in enumerate(names)}
    geometry = ca.vertcat(*[phys[k] if k in phys else fixed[k] for k in mech.parameters])
    out = F.map(n, "serial")(ca.DM(samples.T), ca.repmat(geometry, 1, n))  # (rows, n)
    f, at = 0, 0
    for (name, weight, options), size in zip(spec.objectives, sizes, strict=True):
        f = f + weight * OBJECTIVES[name].combine(out[at:at + size, :], options)
        at += size
    env = {k: geometry[i] for i, k in enumerate(mech.parameters)}
    be = backend_of(x)
    conds = [cond.than.evaluate(env, be) - cond.smaller.evaluate(env, be) for cond in mech.spec.conditions]
    g = ca.vertcat(ca.vec(out[at:, :].T), *conds)  # family by family, each its n samples
    families, lbg, ubg = [], [], []
    for i, (family, _, lo, hi) in enumerate(rows):
        families.append((family, slice(i * n, (i + 1) * n)))
        lbg.append(np.full(n, lo))
        ubg.append(np.full(n, hi))
    for i, cond in enumerate(mech.spec.conditions):
        families.append((f"{cond.label or cond.smaller.text} < {cond.than.text}",
                         slice(len(rows) * n + i, len(rows) * n + i + 1)))
        lbg.append(np.zeros(1))
        ubg.append(np.full(1, math.inf))
    functions = {"f": ca.Function("f", [x], [f]), "g": ca.Function("g", [x], [g])}
    return Problem({"x": x, "f": f, "g": g}, names, lower, upper, fixed, np.concatenate(lbg), np.concatenate(ubg),
                   families, functions)
