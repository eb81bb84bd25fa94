"""Symbolic derivation for any described mechanism (paper Sections II-III).

From a :class:`parakin.mechanisms.spec.MechanismSpec`, on SymPy:

1. the constrained coordinates, solved from the limbs' constraint equations
   (unknowns that appear linearly first, then the remaining one from the
   factored equation; the assembly mode is the one of the description's
   ``home``), or the description's closed forms, verified;
2. the coordinate maps J_v, H_v, J_w, H_w (Eqs. 36-40 for the 3-PRS) by
   differentiation of the pose;
3. per limb, the joint and restriction twists at the limb's reference point
   and the reciprocal wrench basis found automatically, adj(J_i) (Eq. 4);
   J = [J_a; J_c] (Eq. 6) from the rows of the actuated joints and of the
   restriction twists, moved to O';
4. J^+ from a QR factorization of the unit-scaled J (not a symbolic inverse,
   and not the coordinate basis, which can be singular where J is not);
5. the Hessian layers ``(J_i^LP)^T M_r J_i^LP`` with
   ``M_r[j, k] = w_r . [$_j, $_k]`` (Fig. 2), and the evaluators.

Intermediate quantities are named (StagingBackend) and each evaluator gets
one CSE (derive/program.py).
"""

from __future__ import annotations

import itertools
import random
import signal
import threading
import time
from dataclasses import dataclass

import sympy as sp

from parakin.formulas import linalg_formulas as la
from parakin.formulas import screw_formulas as sf
from parakin.formulas.backend import _SymPyBackend
from parakin.formulas.evaluators import EVALUATORS
from parakin.mechanisms.model import MechanismModel
from parakin.mechanisms.spec import DescriptionError, MechanismSpec

from .program import Evaluator, Port, StagingBackend, from_table

PLAIN = _SymPyBackend()

# --- bounded effort ---------------------------------------------------------------------
DERIVE_BUDGET_S = 60.0
"""CPU seconds a whole derivation may take (this process's time: the figure does not grow
when other jobs load the machine).  The built-ins take 10-30 s (README, derivation times)."""

SIMPLIFY_MAX_OPS = 120
"""``sympy.simplify`` is only tried on expressions of at most this many operations:
its running time grows without useful bound with size (an atan2 closed form's
derivatives took minutes).  The built-ins' expressions are far smaller (and are
simplified as before), a larger one is kept as it is: CSE shares its parts."""


def parameter_symbols(spec: MechanismSpec) -> tuple:
    """The parameters as SymPy symbols with their declared sign range (``[[parameters]] sign``):
    positive (the default; lets SymPy simplify sqrt(a**2) to a), nonnegative, or only real."""
    assume = {"positive": {"positive": True}, "nonnegative": {"nonnegative": True}, "any": {"real": True}}
    return tuple(sp.Symbol(p.name, **assume[p.sign]) for p in spec.parameters)


class _OutOfTime(BaseException):
    """Raised by the watchdog's timer signal inside SymPy; a BaseException so that SymPy's
    own ``except Exception`` clauses do not swallow it.  Turned into a DescriptionError."""


class Watchdog:
    """A derivation's CPU-time budget, with the stage it is in (for the error message).

    ``with Watchdog(name) as wd: wd.stage("solving ...", "give [pose.solution]")``.
    Enforced two ways: ``check()`` between steps (cooperative, any thread) and, in the main
    thread, a profiling timer (``signal.setitimer(ITIMER_PROF)``, process CPU time) whose
    handler raises inside a long SymPy call.  The signal is delivered between Python byte
    codes: a single long C-level operation delays it to its end (SymPy's big-integer
    arithmetic is the only such case the bounded expression language lets through,
    measured: an out-of-budget ``simplify`` stops within 0.1 s of the budget).  The
    derivation is abandoned on either, nothing is written."""

    def __init__(self, name: str, budget: float = DERIVE_BUDGET_S, progress=print, on_stage=None):
        self.name, self.budget, self.progress, self.on_stage = name, float(budget), progress, on_stage
        self.where, self.hint = "start", ""
        self._old = None

    def __enter__(self):
        self.t0 = time.process_time()
        self.stages = []
        if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
            def alarm(signum, frame):
                raise _OutOfTime
            self._old = signal.signal(signal.SIGPROF, alarm)
            signal.setitimer(signal.ITIMER_PROF, self.budget)
        return self

    def _message(self):
        return (f"{self.name}: derivation exceeded its budget of {self.budget:g} s CPU time while {self.where}"
                + (f"; {self.hint}" if self.hint else ""))

    def stage(self, where: str, hint: str = "") -> None:
        """Enter a stage (reported as progress with the time so far)."""
        self.check()
        now = time.process_time() - self.t0
        if self.stages:
            self.stages[-1] = (self.stages[-1][0], now - self.stages[-1][1])
        self.stages.append((where, now))
        self.where, self.hint = where, hint
        if self.on_stage is not None:  # a derivation in a child process tells its parent (derive/child.py)
            self.on_stage(where, hint)

    def check(self) -> None:
        if time.process_time() - self.t0 > self.budget:
            raise DescriptionError(self._message())

    def __exit__(self, et, ev, tb):
        if self._old is not None:
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGPROF, self._old)
            self._old = None
        if et is _OutOfTime:
            raise DescriptionError(self._message()) from None
        return False


class _NoWatchdog(Watchdog):
    def __init__(self):
        super().__init__("", float("inf"), lambda *a: None)
        self.t0, self.stages = time.process_time(), []

    def check(self):
        pass


def _simplify(e, how=None):
    """``how(e)`` (default ``sympy.simplify``) for small expressions, ``e`` itself otherwise
    (see :data:`SIMPLIFY_MAX_OPS`)."""
    e = sp.sympify(e)
    if sp.count_ops(e) > SIMPLIFY_MAX_OPS or _transcendental(e):
        return e
    return (how or sp.simplify)(e)


def _transcendental(e) -> bool:
    """``e`` holds roots, atan2, asin, acos or Abs (a closed form of a constrained coordinate such
    as the 3-RRS's twist angle): simplify and trigsimp may take minutes on those and gain little."""
    return bool(e.atoms(sp.atan2, sp.asin, sp.acos, sp.Abs)) or any(
        not p.exp.is_Integer and p.free_symbols for p in e.atoms(sp.Pow))  # sqrt(3) is a number


def _finite_value(e, at: dict, perturb: float = 0.0):
    """``e`` at the point ``at`` (a dict symbol -> number), moved by ``perturb`` along a fixed
    direction, as a float; None where it is not a finite real number (nan, zoo, complex:
    a SymPy branch such as 2 atan(1/(tan(a/2) tan(b/2))) is infinite at a home pose of 0)."""
    point = {k: sp.Float(v, 30) + sp.Float(perturb * (1 + 0.37 * j), 30)
             for j, (k, v) in enumerate(sorted(at.items(), key=lambda kv: kv[0].name))}
    try:
        v = sp.N(e.xreplace(point), 30)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return None
    if v.has(sp.nan, sp.zoo, sp.oo, -sp.oo) or not v.is_number:
        return None
    re, im = v.as_real_imag()
    if abs(im) > 1e-20 or not re.is_finite:
        return None
    return float(re)


def _select_branch(branches, u, home_value, at_home):
    """The branches whose value at the home pose is the home's ``u``: evaluated at home, and
    where a branch is not finite there (0/0, an infinite tan) at home moved by a small
    perturbation (1e-7), which must agree to 1e-5 (a branch through the home value is
    continuous there; a distinct solution differs by O(1))."""
    chosen = []
    for b in branches:
        v = _finite_value(b, at_home)
        if v is not None:
            if abs(v - home_value) < 1e-9:
                chosen.append(b)
            continue
        near = [_finite_value(b, at_home, h) for h in (1e-7, -1e-7)]
        if all(x is not None and abs(x - home_value) < 1e-5 for x in near):
            chosen.append(b)
    return chosen


def _harmonic_branches(eq, u):
    """Solutions of ``P cos u + Q sin u + S = 0`` (P, Q, S free of u) as atan2 closed forms,
    or None when ``eq`` is not of that form.  SymPy's solve returns tan half-angle forms
    (2 atan(1/(tan(a/2) tan(b/2))) for the 3-RRS's twist angle), infinite at ordinary poses."""
    c, s = sp.Dummy("c"), sp.Dummy("s")
    e = sp.expand(sp.expand_trig(eq)).xreplace({sp.cos(u): c, sp.sin(u): s})
    if e.has(u):
        return None
    poly = sp.Poly(e, c, s)
    if poly.total_degree() != 1:
        return None
    P, Q, S = poly.coeff_monomial(c), poly.coeff_monomial(s), poly.coeff_monomial(1)
    if S == 0:  # (cos u, sin u) parallel to (Q, -P)
        return [sp.atan2(-P, Q), sp.atan2(P, -Q)]
    phase, amp = sp.atan2(Q, P), sp.sqrt(P**2 + Q**2)
    return [phase + sp.acos(-S / amp), phase - sp.acos(-S / amp)]


def _vanishes(eq, symbols: dict, spec, samples: int = 12, seed: int = 3) -> bool:
    """``eq`` is zero at random points of the workspace (30 digits; |eq| <= 1e-20 relative to
    the size of its terms), the parameters at their defaults: a bounded replacement for
    ``simplify(eq) == 0``, which may not finish for closed forms with atan2 or roots."""
    rng = random.Random(seed)
    ranges = {k: (lo, hi) for k, lo, hi in spec.workspace}
    params = spec.defaults()
    home = dict(spec.pose.home)
    for _ in range(samples):
        at = {}
        for name, sym in symbols.items():
            if name in params:
                at[sym] = sp.Float(params[name], 30)
            else:
                lo, hi = ranges.get(name, (home.get(name, 0.0) - 0.2, home.get(name, 0.0) + 0.2))
                at[sym] = sp.Float(rng.uniform(lo, hi), 30)
        v = sp.N(eq.xreplace(at), 30)
        if not v.is_number or v.has(sp.nan, sp.zoo):
            continue  # outside the domain of a root: not a counterexample
        scale = max([abs(sp.N(t.xreplace(at), 30)) for t in sp.Add.make_args(sp.expand(eq))] + [sp.Float(1e-30)])
        if abs(v) > 1e-20 * max(scale, 1):
            return False
    return True


@dataclass
class ConstraintSolution:
    """The constrained coordinates and how they were found."""

    equations: list  # constraint expressions in the coordinates and the unknowns
    residual: sp.Expr | None  # the remaining equation after eliminating the linear unknowns
    branches: list  # all solutions of the remaining unknown
    values: dict  # unknown symbol -> expression in the coordinates
    given: bool  # True when the description gave the closed forms (then verified)


def _tidy(e, coords):
    """Write ``e`` as f * sin(2c) or f * cos(2c) when it is one (readability only)."""
    for c in coords:
        for harmonic in (sp.sin(2 * c), sp.cos(2 * c)):
            def poly(x, c=c):
                return sp.expand(sp.expand_trig(x)).subs(sp.sin(c) ** 2, 1 - sp.cos(c) ** 2)

            try:
                ratio = sp.simplify(poly(e) / poly(harmonic))
            except ZeroDivisionError:  # pragma: no cover
                continue
            if ratio.is_finite is not False and not ratio.has(c) and ratio != 0:
                return sp.factor(ratio) * harmonic
    return sp.factor(sp.trigsimp(e))


def _is_linear(eq, u) -> bool:
    if any(f.has(u) for f in eq.atoms(sp.Function)) or any(p.has(u) for p in eq.atoms(sp.Pow) if p.base.has(u) and p.exp != 1):
        return False
    return sp.degree(sp.expand(eq), u) <= 1


def solve_constraints(spec: MechanismSpec, symbols: dict, watchdog=None) -> ConstraintSolution | None:
    """Solve the limbs' constraints for the constrained coordinates (see the module docstring).

    Raises
    ------
    DescriptionError
        Naming the coordinate, the step and what to give instead ([pose.solution]).
    """
    wd = watchdog or _NoWatchdog()
    if not spec.pose.constrained:
        return None
    unknowns = [sp.Symbol(n, real=True) for n in spec.pose.constrained]
    values = dict(symbols)
    values.update({u.name: u for u in unknowns})
    model = MechanismModel(spec, PLAIN, values, wrenches=False)
    eqs = [sp.expand(c) for lb in model.limbs for c in lb.constraints]
    if spec.pose.solution:
        sol = {sp.Symbol(k, real=True): e.evaluate(dict(symbols), PLAIN) for k, e in spec.pose.solution}
        for eq in eqs:
            wd.check()
            residual = eq.xreplace(sol)
            # symbolic zero for small residuals (exact), 30-digit samples otherwise (bounded)
            if not (_simplify(sp.expand_trig(residual)) == 0 or _vanishes(residual, symbols, spec)):
                raise DescriptionError(f"{spec.name}: the given solution does not satisfy the constraint {eq} = 0")
        return ConstraintSolution(eqs, None, [], sol, True)
    linear = [u for u in unknowns if all(_is_linear(eq, u) for eq in eqs)]
    rest = [u for u in unknowns if u not in linear]
    if len(rest) > 1:
        raise DescriptionError(
            f"{spec.name}: cannot solve for {', '.join(map(str, rest))} automatically (only one unknown may "
            "appear nonlinearly); give [pose.solution] closed forms"
        )
    lin_sol = None
    for subset in itertools.combinations(range(len(eqs)), len(linear)):
        cand = sp.solve([eqs[k] for k in subset], linear, dict=True)
        if len(cand) == 1 and set(cand[0]) == set(linear):
            lin_sol, used = cand[0], set(subset)
            break
    if lin_sol is None:
        raise DescriptionError(f"{spec.name}: the constraints are not solvable for {linear} (linear part)")
    remaining = [sp.factor(sp.trigsimp(eqs[k].subs(lin_sol))) for k in range(len(eqs)) if k not in used]
    branches, residual = [], None
    give = "give {rest} in closed form in [pose.solution]"
    if rest:
        u = rest[0]
        give = give.format(rest=u)
        wd.stage(f"solving the constraints for {u}", give)
        for eq in remaining:
            if eq.has(u):
                residual = eq
                for factor in sp.Mul.make_args(eq):
                    if factor.has(u):
                        wd.check()
                        try:
                            found = sp.solve(factor, u)
                        except NotImplementedError:
                            found = []
                        # SymPy's tan-half-angle forms (2 atan(1/(tan(a/2) tan(b/2)))) are infinite at
                        # ordinary poses: then the atan2 closed forms of a harmonic equation
                        harmonic = _harmonic_branches(factor, u) if not found or any(
                            b.has(sp.tan) for b in found) else None
                        branches.extend(harmonic if harmonic is not None else found)
                        if not branches:
                            raise DescriptionError(f"{spec.name}: no closed form found for {u} from {factor} = 0; "
                                                   f"{give}")
                break
        if not branches:
            raise DescriptionError(f"{spec.name}: no solution found for {u}; {give}")
        home = dict(spec.pose.home)
        if u.name not in home:
            raise DescriptionError(f"{spec.name}: pose.home must give {u} to select the assembly mode")
        at_home = {symbols[c.name]: home[c.name] for c in spec.pose.coordinates if c.name in home}
        at_home.update({symbols[p]: v for p, v in spec.defaults().items() if p in symbols})
        chosen = _select_branch(branches, u, home[u.name], at_home)
        if len(chosen) != 1:
            raise DescriptionError(f"{spec.name}: pose.home ({u} = {home[u.name]}) selects {len(chosen)} of the "
                                   f"solutions {branches} for {u}; {give}")
        sol = {u: chosen[0]}
        for lu in linear:
            sol[lu] = lin_sol[lu].subs(u, chosen[0])
    else:
        sol = dict(lin_sol)
    wd.stage("verifying the solution of the constraints", "give [pose.solution] closed forms")
    for eq in remaining:  # every equation must now hold identically
        wd.check()
        residual = eq.subs(sol)
        if not (_simplify(sp.expand_trig(residual)) == 0 or _vanishes(residual, symbols, spec)):
            raise DescriptionError(f"{spec.name}: constraint {eq} = 0 is not satisfied by the solution {sol}")
    coords = [symbols[c.name] for c in spec.pose.coordinates]
    sol = {k: (_tidy(v, coords) if sp.count_ops(v) <= SIMPLIFY_MAX_OPS and not _transcendental(v) else v)
           for k, v in sol.items()}
    return ConstraintSolution(eqs, residual, branches, sol, False)


def _check_inverse_trig_reach(spec: MechanismSpec) -> None:
    """A limb whose expressions call asin/acos must state a ``reach`` (their domain |x| <= 1 as
    a reach diagnostic: an unreachable pose is reported, not computed as NaN)."""
    from parakin.mechanisms.expr import inverse_trig_arguments

    for lb in spec.limbs:
        exprs = [e for _, e in lb.lets] + [e for e in (lb.actuator, lb.transmission) if e is not None]
        args = [a for e in exprs for a in inverse_trig_arguments(e)]
        if args and lb.reach is None:
            raise DescriptionError(
                f"{spec.name}: {lb.name}: asin/acos of {', '.join(map(repr, args))} needs a stated reach that is "
                f"negative where |argument| > 1 (e.g. reach = \"1 - ({args[0]})**2\")")


@dataclass
class CoordinateMaps:
    """J_v, H_v, J_w, H_w (plain SymPy in the coordinates and parameters).

    ``H[i][j, k] = d J[i, k] / d g_j`` so that ``v_dot_i = J_v[i, :] g_ddot +
    g_dot^T H_v[i] g_dot`` (and the same for w)."""

    r: sp.Matrix
    R: sp.Matrix
    J_v: sp.Matrix
    H_v: list
    J_w: sp.Matrix
    H_w: list


def coordinate_maps(spec, symbols, solution, watchdog=None) -> CoordinateMaps:
    wd = watchdog or _NoWatchdog()
    values = dict(symbols)
    if solution is not None:
        values.update({k.name: v for k, v in solution.values.items()})
    env = dict(values)
    R = sp.Matrix(spec.pose.R.evaluate(env, PLAIN))
    env["R"] = tuple(tuple(R[i, j] for j in range(3)) for i in range(3))
    r = sp.Matrix(spec.pose.r.evaluate(env, PLAIN))
    def tsimp(e):
        wd.check()
        return _simplify(e, lambda x: sp.trigsimp(sp.expand(x)))

    def simp(e):
        wd.check()
        return _simplify(e)

    R = R.applyfunc(tsimp)
    g = [symbols[c.name] for c in spec.pose.coordinates]
    J_v = r.jacobian(sp.Matrix(g)).applyfunc(simp)
    cols = []
    for gk in g:
        Omega = (R.diff(gk) * R.T).applyfunc(tsimp)
        sym = Omega + Omega.T
        if any(not (_simplify(sp.expand_trig(e)) == 0 or _vanishes(e, symbols, spec)) for e in sym):
            raise DescriptionError(f"{spec.name}: dR/d{gk} R^T is not skew-symmetric: is R a rotation?")
        cols.append([Omega[2, 1], Omega[0, 2], Omega[1, 0]])
    J_w = sp.Matrix(3, len(g), lambda i, k: simp(cols[k][i]))

    def layers(Jm):
        return [sp.Matrix(len(g), len(g), lambda j, k: simp(Jm[i, k].diff(g[j]))) for i in range(3)]

    return CoordinateMaps(r, R, J_v, layers(J_v), J_w, layers(J_w))


def check_given_wrenches(spec: MechanismSpec, solution, samples: int = 64, seed: int = 7) -> float:
    """Closed-form wrench bases of a description must be reciprocal bases:
    ``|w_j . $_k| <= 1e-9 |w_j| |$_k|`` for j != k and ``w_j . $_j != 0`` at
    random reachable poses of the workspace.  Returns the worst relative
    off-diagonal product."""
    import numpy as np

    from parakin.formulas.backend import NUMPY

    if not any(lb.wrenches for lb in spec.limbs):
        return 0.0
    coords = [c.name for c in spec.pose.coordinates]
    syms = [sp.Symbol(n, real=True) for n in coords] + list(parameter_symbols(spec))
    funcs = {k.name: sp.lambdify(syms, v, "numpy") for k, v in (solution.values.items() if solution else [])}
    ranges = dict((k, (lo, hi)) for k, lo, hi in spec.workspace)
    rng = np.random.default_rng(seed)
    params = spec.defaults()
    worst, used = 0.0, 0
    for _ in range(20 * samples):
        g = {c: rng.uniform(*ranges.get(c, (-0.3, 0.3))) for c in coords}
        values = dict(params, **{k: np.float64(v) for k, v in g.items()})
        args = [g[c] for c in coords] + [params[p] for p in spec.parameter_names]
        values.update({k: np.float64(f(*args)) for k, f in funcs.items()})
        with np.errstate(invalid="ignore"):
            model = MechanismModel(spec, NUMPY, values)
        if any(lb.reach is not None and not float(lb.reach) > 1e-3 for lb in model.limbs):
            continue
        for lb in model.limbs:
            if not lb.spec.wrenches:
                continue
            W, T = np.array(lb.adj, float), np.array(lb.generalized, float)
            P = W @ T.T
            scale = np.linalg.norm(W, axis=1)[:, None] * np.linalg.norm(T, axis=1)[None, :]
            off = np.abs(P - np.diag(np.diag(P))) / scale
            worst = max(worst, float(off.max()))
            if off.max() > 1e-9 or np.min(np.abs(np.diag(P)) / np.diag(scale)) < 1e-6:
                raise DescriptionError(
                    f"{spec.name}: {lb.spec.name}: the given wrenches are not a reciprocal basis at "
                    f"{g} (relative product {off.max():.2g}); fix them or leave them out")
        used += 1
        if used == samples:
            return worst
    raise DescriptionError(f"{spec.name}: no reachable pose found in the workspace to check the wrenches")


class Derivation:
    """All symbolic quantities of a mechanism and the evaluators built from them."""

    def __init__(self, spec: MechanismSpec, progress=print, watchdog=None):
        self.spec = spec
        self.progress = progress
        self.watchdog = wd = watchdog or _NoWatchdog()
        _check_inverse_trig_reach(spec)
        names = spec.coordinate_names
        self.g = tuple(sp.Symbol(n, real=True) for n in names)
        self.g_dot = tuple(sp.Symbol(f"{n}_dot", real=True) for n in names)
        self.g_ddot = tuple(sp.Symbol(f"{n}_ddot", real=True) for n in names)
        self.params = parameter_symbols(spec)
        self.f = spec.f
        self.q_a_dot = tuple(sp.Symbol(f"q{k + 1}_dot", real=True) for k in range(self.f))
        self.q_a_ddot = tuple(sp.Symbol(f"q{k + 1}_ddot", real=True) for k in range(self.f))
        symbols = {s.name: s for s in self.g + self.params}
        if spec.pose.constrained:
            progress(f"  solving the constraints for {', '.join(spec.pose.constrained)}")
            wd.stage(f"solving the constraints for {', '.join(spec.pose.constrained)}",
                     "give their closed forms in [pose.solution]")
        self.solution = solve_constraints(spec, symbols, wd)
        if self.solution is not None:
            for k, v in self.solution.values.items():
                progress(f"    {k} = {v}")
        progress("  coordinate maps J_v, H_v, J_w, H_w")
        wd.stage("differentiating the pose (coordinate maps J_v, H_v, J_w, H_w)",
                 "write R and r (and [pose.solution]) in fewer operations")
        self.maps = coordinate_maps(spec, symbols, self.solution, wd)
        if any(lb.wrenches for lb in spec.limbs):
            wd.stage("checking the given wrenches", "leave [limbs] wrenches out to have them found")
            worst = check_given_wrenches(spec, self.solution)
            progress(f"  closed-form wrench bases are reciprocal (worst relative product {worst:.1e})")
        self.B = StagingBackend()
        self.B.reserve(s.name for s in self.g + self.g_dot + self.g_ddot + self.params + self.q_a_dot + self.q_a_ddot)
        progress("  limb screws, reciprocal wrench bases (adjugates), J, QR of J")
        wd.stage("staging the limb screws, wrench bases and J", "give closed-form [limbs] wrenches")
        self._stage_platform()
        self._stage_limbs()
        self._stage_jacobian()

    # -- staging -------------------------------------------------------------
    def _trig(self, e):
        """``e`` with sin/cos of the coordinates (and of their doubles) staged."""
        B = self.B
        e = sp.sympify(e)
        if e.has(sp.tan):  # simplify() writes sin/cos as tan (the printers have no tan of coordinates)
            e = e.replace(sp.tan, lambda x: sp.sin(x) / sp.cos(x))
        sub2, sub = {}, {}
        for c, coord in zip(self.g, self.spec.pose.coordinates, strict=True):
            if coord.unit != "rad" or not (e.has(sp.sin(c)) or e.has(sp.cos(c)) or e.has(sp.sin(2 * c))
                                           or e.has(sp.cos(2 * c))):
                continue
            s, co = B.sin(c), B.cos(c)
            if e.has(sp.sin(2 * c)) or e.has(sp.cos(2 * c)):
                sub2[sp.sin(2 * c)] = 2 * B.define(f"sin_{c.name}_cos_{c.name}", s * co)  # sin 2c / 2
                sub2[sp.cos(2 * c)] = B.define(f"cos_2{c.name}", co * co - s * s)
            sub.update({sp.sin(c): s, sp.cos(c): co})
        out = sp.expand_trig(e.xreplace(sub2))
        for c, coord in zip(self.g, self.spec.pose.coordinates, strict=True):
            # sin/cos of c that appear only after expansion (cos(alpha - 2 beta) gives sin(beta))
            if coord.unit == "rad" and sp.sin(c) not in sub and (out.has(sp.sin(c)) or out.has(sp.cos(c))):
                sub.update({sp.sin(c): B.sin(c), sp.cos(c): B.cos(c)})
        out = out.xreplace(sub)
        left = [a for a in out.atoms(sp.sin, sp.cos) if a.free_symbols & set(self.g)]
        if left:
            raise DescriptionError(f"{self.spec.name}: cannot stage {left} (use sin/cos of the coordinates)")
        return out

    def _stage_platform(self):
        B, M = self.B, self.maps
        values = {s.name: s for s in self.g + self.params}
        if self.solution is not None:
            for k, v in self.solution.values.items():
                values[k.name] = B.define(k.name, self._trig(v))
        self.values = values
        self.J_v = M.J_v.applyfunc(self._trig)
        self.J_w = M.J_w.applyfunc(self._trig)
        self.H_v = [h.applyfunc(self._trig) for h in M.H_v]
        self.H_w = [h.applyfunc(self._trig) for h in M.H_w]
        gd, gdd = sp.Matrix(self.g_dot), sp.Matrix(self.g_ddot)
        v = tuple(B.define(f"v_{ax}", e) for ax, e in zip("xyz", self.J_v * gd, strict=True))
        w = tuple(B.define(f"w_{ax}", e) for ax, e in zip("xyz", self.J_w * gd, strict=True))
        v_dot = [(self.J_v[i, :] * gdd)[0] + (gd.T * self.H_v[i] * gd)[0] for i in range(3)]
        w_dot = [(self.J_w[i, :] * gdd)[0] + (gd.T * self.H_w[i] * gd)[0] for i in range(3)]
        v_dot = tuple(B.define(f"vdot_{ax}", e) for ax, e in zip("xyz", v_dot, strict=True))
        w_dot = tuple(B.define(f"wdot_{ax}", e) for ax, e in zip("xyz", w_dot, strict=True))
        self.twist = v + w  # (v; w) at O' (Eq. 3)
        self.acceleration = v_dot + w_dot  # ordinary (v_dot; w_dot)
        A_lin = sf.sub(v_dot, sf.cross(w, v))
        self.accelerator = tuple(B.define(f"A_{ax}", e) for ax, e in zip("xyz", A_lin, strict=True)) + w_dot

    def _stage_limbs(self):
        B = self.B
        self.model = MechanismModel(self.spec, B, self.values)
        self.limbs = self.model.limbs
        self.R = self.model.R
        self.r = self.model.r
        self.q = [lb.actuator for lb in self.limbs if lb.actuated is not None]
        self.reach = [lb.reach for lb in self.limbs if lb.reach is not None]
        self.shortfall = [lb.shortfall for lb in self.limbs if lb.reach is not None]
        if any(s is None for s in self.shortfall):
            self.shortfall = None
        L = self.params[self.spec.parameter_names.index(self.spec.length)]
        self.length = L
        # per-limb transmission: the description's measure, else the Hadamard
        # ratio |det J_i| / prod_j |$_j|_L of the unit-scaled J_i (0 iff singular)
        self.transmission = []
        for lb in self.limbs:
            if lb.transmission is not None:
                self.transmission.append(lb.transmission)
            elif lb.det is not None:
                norms = sp.Integer(1)
                for t in lb.generalized:
                    norms *= B.sqrt(sum(t[K] ** 2 for K in range(3)) + L**2 * sum(t[K] ** 2 for K in range(3, 6)))
                self.transmission.append(B.define(f"hadamard{lb.index + 1}", sp.Abs(lb.det) / norms))
            else:  # given wrenches: smallest cosine between a reciprocal wrench and its twist
                cos = []
                for w, t, nrm in zip(lb.adj, lb.generalized, lb.norms, strict=True):
                    wn = B.sqrt(sum(w[K] ** 2 for K in range(3)) + sum(w[K] ** 2 for K in range(3, 6)) / L**2)
                    tn = B.sqrt(sum(t[K] ** 2 for K in range(3)) + L**2 * sum(t[K] ** 2 for K in range(3, 6)))
                    cos.append(sp.Abs(nrm) / (wn * tn))
                self.transmission.append(B.define(f"wcos{lb.index + 1}", sp.Min(*cos)))
        # bracket coefficients w_r . [$_j, $_k] over the generalized twists at the
        # reference point; expanded so identically-zero ones vanish
        self.brackets = []
        for lb in self.limbs:
            gen = lb.generalized
            self.brackets.append({(j, k): tuple(sp.expand(c) for c in sf.bracket(gen[j], gen[k]))
                                  for j in range(6) for k in range(j + 1, 6)})
        # rows of J: (limb, adjugate row) for actuations, then restrictions
        self.rows = [(lb, lb.actuated) for lb in self.limbs if lb.actuated is not None]
        self.rows += [(lb, lb.n + m) for lb in self.limbs for m in range(len(lb.restriction))]
        self.N = len(self.rows)
        self.M = []
        for lb, j in self.rows:
            w = lb.adj[j]
            self.M.append({jk: sp.expand(sf.reciprocal(w, br)) for jk, br in self.brackets[lb.index].items()})

    def _stage_jacobian(self):
        B = self.B
        rows = []
        for lb, j in self.rows:
            w = sf.move_wrench(lb.adj[j], sf.scale(-1, lb.ref_offset))  # to O'
            rows.append(sf.scale(1 / lb.norms[j], w))
        self.J = tuple(tuple(B.define(f"J{r}_{c}", e) for c, e in enumerate(row)) for r, row in enumerate(rows))
        # unit-consistent scaling: moment columns / L; actuation rows keep their
        # size (q_dot per unit twist: where it blows up is the limb singularity),
        # times L for a revolute actuator (rad -> m); constraint rows, whose
        # size is a normalization convention, to unit length.  QR of the scaled
        # J gives J^+ (Eq. 7) and the pivot ratio.
        L = self.length
        dc = (1, 1, 1, 1 / L, 1 / L, 1 / L)
        scaled = [[self.J[r][c] * dc[c] for c in range(6)] for r in range(self.N)]
        dr = []
        for r, (lb, _) in enumerate(self.rows):
            if r < self.f:
                dr.append(1 if lb.spec.actuated_type == "P" else L)
            else:
                dr.append(B.define(f"rownorm_inv{r}", 1 / B.sqrt(sum(x * x for x in scaled[r]))))
        Js = [[dr[r] * scaled[r][c] for c in range(6)] for r in range(self.N)]
        columns = tuple(tuple(Js[r][c] for r in range(self.N)) for c in range(6))
        Q, Rq = la.qr_mgs(B, columns, name="qr")
        self.qr = (Q, Rq, tuple(dr), dc)  # D_r J D_c = Q R, for solves with J^+ (derive/dynamics.py)
        self.r_diag = tuple(Rq[j][j] for j in range(6))
        Ps = la.pinv_from_qr(B, Q, Rq, name="Jsp")
        self.J_pinv = tuple(tuple(dc[c] * Ps[c][r] * dr[r] for r in range(self.N)) for c in range(6))

    # -- building blocks -----------------------------------------------------------
    def joint_rates_from_twist(self, twist, tag):
        """theta_dot of every limb (6 each: joints then restrictions) by J_i^-1 (Eq. 4)."""
        B = self.B
        out = []
        for lb in self.limbs:
            k = lb.index + 1
            tA = tuple(B.define(f"{tag}tA{k}_{c}", e) for c, e in enumerate(sf.move_twist(twist, lb.ref_offset)))
            out.append(tuple(B.define(f"{tag}thd{k}_{j + 1}", sf.reciprocal(w, tA) / lb.norms[j])
                             for j, w in enumerate(lb.adj)))
        return out

    def bias(self, rates):
        """Per row r of J: ``sum_{j<k} th_j th_k M_r[j, k] / (w_r . $_r)`` over the limb's
        joints (restriction intensities vanish along feasible motion)."""
        out = []
        for (lb, jr), M in zip(self.rows, self.M, strict=True):
            th = rates[lb.index]
            total = sp.Integer(0)
            for (j, k), coeff in M.items():
                if k < lb.n and coeff != 0:
                    total += th[j] * th[k] * coeff
            out.append(total / lb.norms[jr])
        return out

    def forward_twist(self, qd):
        return tuple(sum(self.J_pinv[K][r] * qd[r] for r in range(self.f)) for K in range(6))

    def forward_accelerator(self, qd, qdd, tag):
        twist = tuple(self.B.define(f"{tag}twist_{k}", e) for k, e in enumerate(self.forward_twist(qd)))
        rates = self.joint_rates_from_twist(twist, tag)
        bias = self.bias(rates)
        rhs = [(qdd[r] if r < self.f else 0) + bias[r] for r in range(self.N)]
        rhs = [self.B.define(f"{tag}rhs_{k}", e) for k, e in enumerate(rhs)]
        A = tuple(sum(self.J_pinv[K][r] * rhs[r] for r in range(self.N)) for K in range(6))
        return twist, rates, tuple(self.B.define(f"{tag}Acc_{k}", e) for k, e in enumerate(A))

    def inverse_rates(self, tag="i"):
        rates = self.joint_rates_from_twist(self.twist, tag)
        return rates, [rates[lb.index][j] for lb, j in self.rows[: self.f]]

    def inverse_accelerations(self, rates):
        bias = self.bias(rates)
        out = []
        for r, (lb, j) in enumerate(self.rows[: self.f]):
            AA = sf.move_twist(self.accelerator, lb.ref_offset)
            out.append(sf.reciprocal(lb.adj[j], AA) / lb.norms[j] - bias[r])
        return out

    def limb_accelerations(self, rates, A, tag):
        """theta_ddot_i = J_i^-1 (A - th^T H_i th) at the reference point (Eqs. 16, 20)."""
        B = self.B
        out = []
        for lb in self.limbs:
            th = rates[lb.index]
            AA = sf.move_twist(A, lb.ref_offset)
            quad = [sp.Integer(0)] * 6
            for (j, k), br in self.brackets[lb.index].items():
                if k < lb.n:
                    for K in range(6):
                        if br[K] != 0:
                            quad[K] += th[j] * th[k] * br[K]
            res = tuple(B.define(f"{tag}res{lb.index + 1}_{K}", AA[K] - quad[K]) for K in range(6))
            out.append(tuple(sf.reciprocal(w, res) / nrm for w, nrm in zip(lb.adj, lb.norms, strict=True)))
        return out

    def actuator_jacobian(self):
        """dq/dg = J_a [J_v; J_w] (f x n_g), for forward position kinematics."""
        G = sp.Matrix.vstack(self.J_v, self.J_w)
        return [[sum(self.J[r][K] * G[K, c] for K in range(6)) for c in range(len(self.g))] for r in range(self.f)]

    def hessian(self):
        """Layers ``H[r] = (J_i^LP)^T M_r J_i^LP / (w_r . $_r)`` (Fig. 2), (N, N, N)."""
        B = self.B
        LP = {}
        for lb in self.limbs:
            k = lb.index + 1
            cols = []
            for col in range(self.N):
                tA = sf.move_twist(tuple(self.J_pinv[K][col] for K in range(6)), lb.ref_offset)
                cols.append(tuple(B.define(f"LP{k}_{j}_{col}", sf.reciprocal(w, tA) / lb.norms[j])
                                  for j, w in enumerate(lb.adj)))
            LP[lb.index] = [[cols[col][j] for col in range(self.N)] for j in range(6)]
        layers = []
        for r, ((lb, jr), M) in enumerate(zip(self.rows, self.M, strict=True)):
            P = LP[lb.index]
            T = [[B.define(f"HT{r}_{j}_{q}", sum((M[(j, k)] * P[k][q] for k in range(j + 1, 6) if M[(j, k)] != 0),
                                                  sp.Integer(0)) / lb.norms[jr])
                  for q in range(self.N)] for j in range(6)]
            layers.append([[sum(P[j][p] * T[j][q] for j in range(6)) for q in range(self.N)] for p in range(self.N)])
        return layers


# --- evaluator specifications ------------------------------------------------------
def _flat(x):
    if isinstance(x, (list, tuple)):
        return [e for item in x for e in _flat(item)]
    if isinstance(x, sp.MatrixBase):
        return list(x)
    return [x]


def _port(name, shape, value, doc="", unit=""):
    entries = [sp.sympify(e) for e in _flat(value)]
    n = 1
    for s in shape:
        n *= s
    if len(entries) != n:
        raise ValueError(f"port {name}: {len(entries)} entries for shape {shape}")
    return Port(name, shape, entries, doc, unit)


def _units(units, suffix=""):
    """Per-component units for a port's doc: ``'rad, rad, m'``; one unit when all agree."""
    units = [u + suffix for u in units]
    return units[0] if len(set(units)) == 1 else ", ".join(units)


def evaluators(d: Derivation) -> list[Evaluator]:
    """The evaluator specifications (unbuilt): ports with shapes, docs and units, from which
    every generated docstring, prototype comment and signature is written (derive/emit.py)."""
    spec, B = d.spec, d.B
    ng, f, N, L = len(d.g), d.f, d.N, len(d.limbs)
    coords = ", ".join(spec.coordinate_names)
    cu = [c.unit for c in spec.pose.coordinates]
    # actuated joint displacements: a slider's in m, a revolute or helical joint's in rad
    au = ["m" if lb.spec.actuated_type == "P" else "rad" for lb in d.limbs if lb.actuated is not None]
    ins = {
        "g": _port("g", (ng,), d.g, f"generalized coordinates ({coords})", _units(cu)),
        "g_dot": _port("g_dot", (ng,), d.g_dot, f"their rates ({', '.join(c + '_dot' for c in spec.coordinate_names)})",
                       _units(cu, "/s")),
        "g_ddot": _port("g_ddot", (ng,), d.g_ddot,
                        f"their accelerations ({', '.join(c + '_ddot' for c in spec.coordinate_names)})",
                        _units(cu, "/s^2")),
        "q_a_dot": _port("q_a_dot", (f,), d.q_a_dot, "actuator rates", _units(au, "/s")),
        "q_a_ddot": _port("q_a_ddot", (f,), d.q_a_ddot, "actuator accelerations", _units(au, "/s^2")),
        "geometry": _port("geometry", (len(d.params),), d.params,
                          "(" + ", ".join(spec.parameter_names) + "): the description's parameters",
                          _units([p.unit for p in spec.parameters])),
    }

    twist_unit = _units(["m/s"] * 3 + ["rad/s"] * 3)
    acc_unit = _units(["m/s^2"] * 3 + ["rad/s^2"] * 3)
    diag = []
    if d.reach:
        diag.append(_port("min_reach", (1,), [sp.Min(*d.reach)] if len(d.reach) > 1 else d.reach,
                          "min over limbs of the reach measures: < 0 unreachable"))
    trans = _port("min_transmission", (1,), [sp.Min(*d.transmission)] if L > 1 else d.transmission,
                  "min over limbs of the transmission measures: 0 at a limb singularity", "1")
    diag.append(trans)
    pivot = _port("pivot_ratio", (1,), [sp.Min(*d.r_diag) / sp.Max(*d.r_diag)],
                  "min/max of the diagonal of R in the QR of the unit-scaled J (upper bound of 1/cond)", "1")
    reach_doc = "reach measure per limb (< 0: unreachable): " + "; ".join(
        f"{lb.spec.name}: {lb.spec.reach_doc or lb.spec.reach.text}" for lb in d.limbs if lb.reach is not None)
    ik_out = [_port("q", (f,), d.q, "actuated joint displacements", _units(au))]
    if d.reach:
        ik_out.append(_port("reach", (len(d.reach),), d.reach, reach_doc))
    trans_doc = "transmission measure per limb (0 at a limb singularity): " + "; ".join(
        f"{lb.spec.name}: {lb.spec.transmission_doc or 'automatic'}" for lb in d.limbs)
    ev = [
        from_table("inverse_kinematics", ins, ik_out),
        from_table("diagnostics", ins, ([_port("reach", (len(d.reach),), d.reach, reach_doc)] if d.reach else [])
                  + ([_port("shortfall", (len(d.shortfall),), d.shortfall,
                            "how much too short each limb is where it cannot reach", "m")] if d.shortfall else [])
                  + [_port("transmission", (L,), d.transmission, trans_doc, "1")]),
        from_table("pose", ins, [_port("r", (3,), d.r, "position of O'", "m"), _port("R", (3, 3), d.R, "rotation matrix", "1")]
                  + ([_port("constrained", (len(spec.pose.constrained),),
                            [d.values[n] for n in spec.pose.constrained],
                            f"constrained coordinates ({', '.join(spec.pose.constrained)})")]
                     if spec.pose.constrained else [])),
        from_table("coordinate_maps", ins, [_port("J_v", (3, ng), d.J_v, "dv/dg_dot (velocity of O' per coordinate rate)"),
                   _port("H_v", (3, ng, ng), d.H_v, "layer first: v_dot = J_v g_ddot + g_dot^T H_v[i] g_dot"),
                   _port("J_w", (3, ng), d.J_w, "dw/dg_dot (angular velocity per coordinate rate)"),
                   _port("H_w", (3, ng, ng), d.H_w, "layer first: H_w[i][j, k] = dJ_w[i, k]/dg_j")]),
        from_table("twist", ins, [_port("twist", (6,), d.twist, "(v; w)", twist_unit)]),
        from_table("accelerator", ins, [_port("accelerator", (6,), d.accelerator, "(v_dot - w x v; w_dot)", acc_unit)]),
        from_table("jacobian", ins, [_port("J", (N, 6), d.J, f"rows: {f} actuation wrenches, then {N - f} constraint wrenches (f; m)")]
                  + diag),
        from_table("actuator_jacobian", ins, [_port("J_q", (f, ng), d.actuator_jacobian(), "J_q[r, c] = dq_r/dg_c")] + diag),
        from_table("hessian", ins, [_port("H", (N, N, N), d.hessian(), "layer first: H[r] is the Hessian of row r of J")]
                  + diag + [pivot]),
    ]
    rates_i, qd_i = d.inverse_rates("i")
    qdd_i = d.inverse_accelerations(rates_i)
    ev.append(from_table("inverse_velocity", ins, [_port("q_a_dot", (f,), qd_i, "actuator rates", _units(au, "/s"))] + diag))
    ev.append(from_table("inverse_acceleration", ins, [_port("q_a_ddot", (f,), qdd_i, "actuator accelerations", _units(au, "/s^2"))]
                        + diag))
    ev.append(from_table("motion", ins, [_port("q", (f,), d.q, "actuated joint displacements", _units(au)),
                         _port("q_a_dot", (f,), qd_i, "actuator rates", _units(au, "/s")),
                         _port("q_a_ddot", (f,), qdd_i, "actuator accelerations", _units(au, "/s^2")),
                         _port("twist", (6,), d.twist, "(v; w)", twist_unit),
                         _port("acceleration", (6,), d.acceleration, "(v_dot; w_dot), ordinary", acc_unit)] + diag))
    ft = d.forward_twist(d.q_a_dot)
    ev.append(from_table("forward_velocity", ins, [_port("twist", (6,), ft, "(v; w)", twist_unit)] + diag + [pivot]))
    _, rates_f, A_f = d.forward_accelerator(d.q_a_dot, d.q_a_ddot, "f")
    ev.append(from_table("forward_accelerator", ins, [_port("accelerator", (6,), A_f, "(v_dot - w x v; w_dot)", acc_unit)]
                        + diag + [pivot]))
    rates_l = d.joint_rates_from_twist(tuple(B.define(f"ltwist_{k}", e) for k, e in enumerate(ft)), "l")
    labels = "; ".join(f"{lb.spec.name}: {', '.join(lb.labels)}" for lb in d.limbs)
    # the table's summary with the limbs' joint labels: "... (Eq. 8) [leg1: ...]."
    rates_summary = EVALUATORS["limb_joint_rates"].summary.removesuffix(".") + f" [{labels}]."
    ev.append(from_table("limb_joint_rates", ins, [_port("theta_dot", (L, 6), rates_l, "per limb: joint rates, then restriction intensities (m/s or rad/s)")]
                        + diag + [pivot], summary=rates_summary))
    ev.append(from_table("limb_joint_accelerations", ins, [_port("theta_ddot", (L, 6), d.limb_accelerations(rates_f, A_f, "fl"),
                               "per limb: joint accelerations, then restriction terms (m/s^2 or rad/s^2)")]
                        + diag + [pivot]))
    # rigid-body dynamics (descriptions that declare bodies), margins to joint limits (that declare limits)
    from . import dynamics, joint_limits, stiffness

    ev += dynamics.evaluators(d, ins, _port, diag, pivot)
    ev += joint_limits.evaluators(d, ins, _port)
    ev += stiffness.evaluators(d, ins, _port, diag, pivot)
    return ev
