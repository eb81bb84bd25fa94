"""What a synthesis reports: before and after, active constraints, multipliers, KKT residual.

Sensitivities: at a local optimum of ``min f(x) s.t. lbg <= g(x) <= ubg`` IPOPT's
multipliers ``lam`` (CasADi's sign convention: > 0 where an upper bound is active, < 0
where a lower one is) give the derivative of the optimal objective with respect to the
active bound itself, ``d f* / d bound = -lam`` (the envelope theorem).  So the multiplier
of a parameter's upper bound, divided by the bound's width (the variables are scaled),
says what one more metre (printed: millimetre) of that parameter would buy; the sum of a
constraint family's multipliers says what moving its margin (``reach_margin``,
``condition_max``, a stroke end) would buy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from parakin import files

__all__ = ["ACTIVE", "DesignResult", "Evaluation", "elastic_measures", "evaluate", "kkt_residual",
           "optimal_description"]

ACTIVE = 1e-4
"""A bound or row counts as active when within this of its bound (scaled variables: 1e-4 of
the box width; rows in their own unit) and its multiplier exceeds :data:`ACTIVE_MULTIPLIER`:
IPOPT stops inside the box, about mu / lam from an active bound (1e-7 to 1e-6 here), while
an inactive bound's multiplier is about mu / distance (below 1e-9)."""
ACTIVE_MULTIPLIER = 1e-8


@dataclass(frozen=True)
class Evaluation:
    """A geometry judged on the task: objective, exact condition numbers, worst slack per family."""

    geometry: dict
    objective: float
    cond_worst: float
    cond_mean: float
    slack: dict  # family -> smallest distance to its bounds (< 0: violated)
    elastics: dict = field(default_factory=dict)  # measure -> {"unit", "worst", "mean"} (see elastic_measures)


# the exact elastic measures a stiffness or frequency objective is judged by (its value is a smooth bound):
# name -> (Mechanism.stiffness_measures key or "lowest_frequency", unit, what it is)
ELASTIC_MEASURES = {
    "min_translational": ("N/m", "smallest stiffness against a force at O'"),
    "min_rotational": ("N m/rad", "smallest stiffness against a couple"),
    "tool_axial": ("N/m", "along the tool axis"),
    "tool_lateral": ("N/m", "smallest across the tool axis"),
    "lowest_frequency": ("Hz", "lowest natural frequency (massless limbs)"),
}


def elastic_measures(mech, samples, geometry: dict, frequency: bool) -> dict:
    """The exact stiffness measures [N/m, N m/rad] (:meth:`Mechanism.stiffness_measures`, the description's
    compliance) and, with ``frequency``, the lowest natural frequency [Hz] over the task ``samples``: per
    measure ``{"unit", "worst", "mean"}`` (worst: the smallest over the samples; None where no sample is
    valid or the geometry is refused)."""
    values = {}
    try:
        res = mech.stiffness_measures(samples, geometry=geometry, errors="mask")
        values = {k: np.asarray(res.value[k], float)[res.valid] for k in ELASTIC_MEASURES if k in res.value}
        if frequency:
            fr = mech.natural_frequencies(samples, geometry=geometry, errors="mask")
            values["lowest_frequency"] = np.asarray(fr.value, float)[fr.valid][:, 0]
    except ValueError:  # a geometry the description refuses, or no platform inertia
        pass
    return {k: {"unit": unit, "worst": float(values[k].min()) if k in values and values[k].size else None,
                "mean": float(values[k].mean()) if k in values and values[k].size else None}
            for k, (unit, _) in ELASTIC_MEASURES.items() if k != "lowest_frequency" or frequency}


def evaluate(problem, mech, samples, x, objectives=()) -> Evaluation:
    """The objective and constraints at scaled ``x``, and the exact ``cond_2`` (LAPACK SVD); with a
    ``stiffness`` or ``frequency`` among the ``objectives`` (their names) the exact elastic measures
    (:func:`elastic_measures`)."""
    geometry = problem.geometry(x)
    f = float(problem.functions["f"](x))
    g = np.array(problem.functions["g"](x)).reshape(-1)
    slack = {}
    for family, rows in problem.families:
        lo, hi, v = problem.lbg[rows], problem.ubg[rows], g[rows]
        slack[family] = float(np.min(np.minimum(v - lo, hi - v)))
    try:
        cond = mech.conditioning(samples, geometry=geometry, errors="mask")
        values = np.asarray(cond.value, float)
        worst, mean = (float(np.nanmax(values)), float(np.nanmean(values))) if cond.valid.any() else (math.inf,) * 2
        if not cond.valid.all():
            worst = math.inf  # an unreachable sample or one beyond a limit
    except ValueError:  # a geometry the description refuses ([[conditions]])
        worst = mean = math.inf
    elastics = {}
    if {"stiffness", "frequency"} & set(objectives):
        elastics = elastic_measures(mech, samples, geometry, "frequency" in objectives)
    return Evaluation(geometry, f, worst, mean, slack, elastics)


def kkt_residual(problem, x, lam_x, lam_g) -> tuple[float, float]:
    """Stationarity ``max |grad f + J_g^T lam_g + lam_x|`` and complementarity
    ``max |lam_i| * (distance of row i to the bound its multiplier's sign names)`` (``|lam_i|``
    where that bound is infinite), scaled variables; the derivatives by CasADi AD.

    Returns
    -------
    (float, float)
    """
    import casadi as ca

    xs = problem.nlp["x"]
    grad = ca.Function("grad", [xs], [ca.gradient(problem.nlp["f"], xs), ca.jacobian(problem.nlp["g"], xs)])
    gf, jg = (np.array(v) for v in grad(x))
    stationarity = float(np.max(np.abs(gf.reshape(-1) + jg.T @ lam_g + lam_x)))
    g = np.array(problem.functions["g"](x)).reshape(-1)

    def comp(lam, value, lo, hi):
        bound = np.where(lam > 0, hi, lo)
        with np.errstate(invalid="ignore"):
            d = np.where(lam > 0, hi - value, value - lo)
        # a multiplier on an infinite bound must vanish itself: its residual is |lam|
        d = np.where(lam == 0, 0.0, np.where(np.isfinite(bound), d, 1.0))
        return float(np.max(np.abs(lam * d), initial=0.0))

    return stationarity, max(comp(lam_g, g, problem.lbg, problem.ubg), comp(lam_x, np.asarray(x), 0.0, 1.0))


@dataclass
class DesignResult:
    """The outcome of :func:`parakin.design.synthesize`.

    Attributes
    ----------
    mechanism : Mechanism
    problem : Problem
    samples : ndarray, (n, n_g)
        The task poses.
    runs : list of LocalOptimum
        Every start's run, in the starts' order.
    optima : list of LocalOptimum
        The distinct successful local optima, best first.
    before, after : Evaluation
        The description's own geometry and the best optimum.
    kkt : (float, float)
        Stationarity and complementarity at the best optimum (:func:`kkt_residual`).
    seconds : float
        Wall time of the synthesis.
    """

    mechanism: object
    problem: object
    samples: np.ndarray
    runs: list
    optima: list
    before: Evaluation
    after: Evaluation
    kkt: tuple
    seconds: float
    spec: object = field(default=None, repr=False)

    @property
    def best(self):
        """The best local optimum (a LocalOptimum)."""
        return self.optima[0]

    @property
    def geometry(self) -> dict:
        """The optimal parameter values [m or rad], every parameter."""
        return self.after.geometry

    def sensitivities(self) -> list:
        """``(what, bound, d f*/d bound [per m or rad])`` for every active bound and constraint family."""
        p, o = self.problem, self.best
        out = []
        for i, name in enumerate(p.names):
            lam = o.lam_x[i]
            if abs(lam) > ACTIVE_MULTIPLIER and min(o.x[i], 1 - o.x[i]) < ACTIVE:
                side, bound = ("upper", p.upper[i]) if lam > 0 else ("lower", p.lower[i])
                out.append((f"{name} ({side} bound)", float(bound), float(-lam / (p.upper[i] - p.lower[i]))))
        g = np.array(p.functions["g"](o.x)).reshape(-1)
        for family, rows in p.families:
            lam, v = o.lam_g[rows], g[rows]
            active = (((lam > ACTIVE_MULTIPLIER) & (p.ubg[rows] - v < ACTIVE))
                      | ((lam < -ACTIVE_MULTIPLIER) & (v - p.lbg[rows] < ACTIVE)))
            if active.any():
                lo_side = bool((lam[active] < 0).any())
                bound = float(p.lbg[rows][0] if lo_side else p.ubg[rows][0])
                out.append((f"{family} ({int(active.sum())} active sample(s))", bound, float(-lam[active].sum())))
        return out

    def text(self) -> str:
        """The report as text (lengths in mm)."""
        lines = [f"design {self.mechanism.name}: {len(self.samples)} task samples, {len(self.runs)} starts, "
                 f"{sum(o.success for o in self.runs)} converged, {len(self.optima)} distinct local optima, "
                 f"{self.seconds:.2f} s"]
        names = self.problem.names
        lines.append("parameters [mm]: " + "  ".join(f"{n} {self.before.geometry[n] * 1e3:.3f} -> "
                                                     f"{self.after.geometry[n] * 1e3:.4f}" for n in names))
        for label, e in (("before", self.before), ("after", self.after)):
            lines.append(f"{label:6}: objective {e.objective:.8g}, cond_2 worst {e.cond_worst:.6g}, "
                         f"mean {e.cond_mean:.6g}")
        lines.append("local optima (objective; " + ", ".join(f"{n} [mm]" for n in names) + "; iterations):")
        for o in self.optima:
            phys = self.problem.physical(o.x) * 1e3
            lines.append(f"  {o.objective:.10g}; " + ", ".join(f"{v:.4f}" for v in phys) + f"; {o.iterations}")
        lines += self._elastic_lines()
        lines.append(f"KKT residual: stationarity {self.kkt[0]:.2e}, complementarity {self.kkt[1]:.2e}")
        lines.append("active constraints and sensitivities (d objective / d bound, per mm where a length):")
        for what, bound, d in self.sensitivities():
            lines.append(f"  {what} at {bound:.6g}: {d:+.6g} per unit, {d * 1e-3:+.6g} per mm")
        for label, e in (("before", self.before), ("after", self.after)):
            lines.append(f"worst slack per constraint family {label} (< 0: violated): " + ", ".join(
                f"{k} {v:.3g}" for k, v in e.slack.items()))
        return "\n".join(lines)

    def _elastic_lines(self) -> list[str]:
        """The exact stiffness (and frequency) at the task samples before -> after, with units."""
        if not self.after.elastics:
            return []

        def show(v):
            return "n/a" if v is None else f"{v:.4g}"

        lines = [f"stiffness at the task samples (exact model, the description's compliance; worst / mean "
                 f"over {len(self.samples)} samples), before -> after:"]
        for k, e in self.after.elastics.items():
            b = self.before.elastics.get(k, {})
            lines.append(f"  {k} [{e['unit']}] ({ELASTIC_MEASURES[k][1]}): {show(b.get('worst'))} / "
                         f"{show(b.get('mean'))} -> {show(e['worst'])} / {show(e['mean'])}")
        return lines

    def write_description(self, path) -> None:
        """Write the description with the optimal parameters as its defaults (through parakin.files)."""
        files.write_text(path, optimal_description(self.mechanism, self.geometry), what="description")


def optimal_description(mech, geometry: dict) -> str:
    """The mechanism's description text with each ``[[parameters]]`` default set to ``geometry``.

    The parameter blocks are rewritten in place (``default = ...`` after ``name = "..."``), so
    the comments and every other table stay as the designer wrote them.
    """
    text = mech.spec.text
    for name, value in geometry.items():
        pattern = re.compile(r'(\[\[parameters\]\]\s*\n(?:[^\[]*?\n)??\s*name\s*=\s*"' + re.escape(name)
                             + r'"[^\[]*?default\s*=\s*)([^\n#]+)')
        text, count = pattern.subn(lambda m: m.group(1) + repr(float(value)), text, count=1)
        if count != 1:
            raise ValueError(f"design: cannot find parameter {name}'s default in the description of {mech.name}")
    return text
