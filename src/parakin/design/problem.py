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
from parakin.design.stiffness import compliance_parameters, stiffness_sx
from parakin.design.task import trajectory_samples
from parakin.formulas.backend import backend_of
from parakin.mechanisms.spec import SIGNS, in_range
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
    g_dot, g_ddot : casadi.SX, (n_g, 1) or None
        The rates and accelerations at a trajectory sample (None for the task workspace's).
    start : dict or None
        The parameter values the compliance values are evaluated at (None: the description's).
    variables : tuple of str
        The decision variables (a stiffness objective refuses one a compliance expression uses).
    """

    mech: Any
    g: Any
    geometry: Any
    g_dot: Any = None
    g_ddot: Any = None
    start: dict | None = None
    variables: tuple = ()
    _kappa: dict = field(default_factory=dict)
    _memo: dict = field(default_factory=dict)

    def evaluator(self, name: str, **inputs):
        """The generated CasADi Function ``name`` at this sample: its outputs by name (SX)."""
        key = (name, tuple(sorted(inputs)))
        if key not in self._memo:
            f = artifacts.casadi_function(self.mech.key, name)
            args = {"g": self.g, "geometry": self.geometry, **inputs}
            if "g_dot" in f.name_in() and "g_dot" not in inputs:
                raise ValueError(f"design: {name} needs a trajectory sample")
            self._memo[key] = f.call({k: v for k, v in args.items() if k in f.name_in()})
        return self._memo[key]

    @property
    def length(self):
        """The characteristic length L [m] (the description's ``length`` parameter), symbolic."""
        return self.geometry[self.mech.parameters.index(self.mech.spec.length)]

    def inertia(self):
        """The bodies' inertial parameters (10 per body, :func:`parakin.dynamics.inertia.body_parameters`'s
        layout) from the description's expressions of the geometry, in CasADi."""
        import casadi as ca

        be = backend_of(self.geometry)
        env = {k: self.geometry[i] for i, k in enumerate(self.mech.parameters)}
        out = []
        for body in self.mech.spec.bodies:
            m = body.mass.evaluate(env, be)
            c = ca.vertcat(*[e.evaluate(env, be) for e in body.com])
            Ic = ca.vertcat(*[ca.horzcat(*[e.evaluate(env, be) for e in row]) for row in body.inertia])
            Io = Ic + m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)  # parallel axes, to the body origin
            out += [m, m * c[0], m * c[1], m * c[2], Io[0, 0], Io[0, 1], Io[0, 2], Io[1, 1], Io[1, 2], Io[2, 2]]
        return ca.vertcat(*out)

    def inverse_dynamics(self):
        """The generated ``inverse_dynamics`` at this trajectory sample (description's gravity, no wrench)."""
        import casadi as ca

        if self.g_dot is None:
            raise ValueError("design: the inverse dynamics need a trajectory sample (an objective with over = "
                             "'trajectory')")
        return self.evaluator("inverse_dynamics", g_dot=self.g_dot, g_ddot=self.g_ddot,
                              wrench_force=ca.DM.zeros(3), wrench_moment=ca.DM.zeros(3), inertia=self.inertia(),
                              gravity=ca.DM(self.mech.spec.gravity))

    def stiffness(self):
        """The platform's stiffness K (6 x 6 SX) at O' on base axes (:mod:`parakin.design.stiffness`)."""
        if "K" not in self._memo:
            start = self.start if self.start is not None else self.mech.default_geometry.as_dict()
            used = sorted(set(self.variables) & compliance_parameters(self.mech.spec))
            if used:
                raise ValueError(f"design: the stiffness objectives take the compliance values as numbers: "
                                 f"{', '.join(used)} appears in [limbs.compliance] (fix it, or leave the "
                                 "stiffness objectives out)")
            self._memo["K"] = stiffness_sx(self.mech, self.g, self.geometry, self.evaluator("pose")["constrained"],
                                           start)
        return self._memo["K"]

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
    terms : list of casadi.MX
        Each objective's weighted term, in the design's order (``f`` is their sum).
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
    terms: list = field(default_factory=list)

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


def _trajectory_terms(mech, spec, on_path, geometry, start: dict) -> dict:
    """The weighted trajectory objectives: their per-sample Function mapped over the trajectory."""
    import casadi as ca

    g, g_dot, g_ddot = trajectory_samples(mech, spec.trajectory)
    n_g, n_p = len(mech.coordinates), len(mech.parameters)
    ctx = Context(mech, ca.SX.sym("g", n_g), ca.SX.sym("geometry", n_p), ca.SX.sym("g_dot", n_g),
                  ca.SX.sym("g_ddot", n_g), start, tuple(spec.variables))
    per_sample = [OBJECTIVES[name].per_sample(ctx, options) for _, (name, _, options) in on_path]
    F = ca.Function("per_trajectory_sample", [ctx.g, ctx.g_dot, ctx.g_ddot, ctx.geometry], [ca.vertcat(*per_sample)])
    m = g.shape[0]
    out = F.map(m, "serial")(ca.DM(g.T), ca.DM(g_dot.T), ca.DM(g_ddot.T), ca.repmat(geometry, 1, m))
    terms, at = {}, 0
    for (i, (name, weight, options)), e in zip(on_path, per_sample, strict=True):
        terms[i] = weight * OBJECTIVES[name].combine(out[at:at + e.numel(), :], options)
        at += e.numel()
    return terms


def _check_signs(spec, mech) -> None:
    """Each bound and fixed value in its parameter's declared sign range (a negative radius is a typo that
    IPOPT would otherwise explore: the geometry's checks fail inside the solve, far from the cause)."""
    declared = {p.name: p for p in mech.spec.parameters}
    values = [(n, "variable {}'s bound", v) for n, bounds in spec.variables.items() for v in bounds]
    values += [(n, "fixed parameter {}'s value", v) for n, v in spec.fixed.items()]
    for name, what, value in values:
        p = declared[name]
        if not in_range(float(value), p.sign):
            raise ValueError(f"design: {what.format(name)} {value:g} is outside its range: {name} must be "
                             f"{SIGNS[p.sign]} {p.kind} [{p.unit}] (the description's sign = {p.sign!r})")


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
    _check_signs(spec, mech)
    lower = np.array([spec.variables[n][0] for n in names], float)
    upper = np.array([spec.variables[n][1] for n in names], float)
    fixed = {n: v for n, v in mech.default_geometry.as_dict().items() if n not in names}
    fixed.update({n: v for n, v in spec.fixed.items() if n not in names})
    n = samples.shape[0]
    n_g, n_p = len(mech.coordinates), len(mech.parameters)
    start = {**mech.default_geometry.as_dict(), **fixed}  # the compliance values' geometry
    ctx = Context(mech, ca.SX.sym("g", n_g), ca.SX.sym("geometry", n_p), start=start, variables=names)
    on_task = [(i, o) for i, o in enumerate(spec.objectives) if OBJECTIVES[o[0]].over == "task"]
    on_path = [(i, o) for i, o in enumerate(spec.objectives) if OBJECTIVES[o[0]].over == "trajectory"]
    per_sample = [OBJECTIVES[name].per_sample(ctx, options) for _, (name, _, options) in on_task]
    rows = _rows(ctx, spec, mech)
    F = ca.Function("per_sample", [ctx.g, ctx.geometry], [ca.vertcat(*per_sample, *(r[1] for r in rows))])
    x = ca.MX.sym("x", len(names))
    phys = {k: lower[i] + (upper[i] - lower[i]) * x[i] for i, k in enumerate(names)}
    geometry = ca.vertcat(*[phys[k] if k in phys else fixed[k] for k in mech.parameters])
    out = F.map(n, "serial")(ca.DM(samples.T), ca.repmat(geometry, 1, n))  # (rows, n)
    terms = {}
    at = 0
    for (i, (name, weight, options)), e in zip(on_task, per_sample, strict=True):
        terms[i] = weight * OBJECTIVES[name].combine(out[at:at + e.numel(), :], options)
        at += e.numel()
    if on_path:
        terms.update(_trajectory_terms(mech, spec, on_path, geometry, start))
    f = sum((terms[i] for i in sorted(terms)), ca.MX(0))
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
                   families, functions, [terms[i] for i in sorted(terms)])
