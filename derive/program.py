"""Straight-line programs: named intermediate quantities, CSE, operation counts.

The model code of parakin calls ``backend.define(name, expr)`` at the
quantities worth naming (s3_i, a_i, Q of the QR, ...).  :class:`StagingBackend`
turns each into a fresh SymPy symbol and records its definition, so
expressions stay small (no flattening of shared sums) and the generated code
reads like the model.  An :class:`Evaluator` then keeps only the definitions
its outputs need, runs one ``sympy.cse`` over all of them (PyDy-style: outputs
share subexpressions) and orders the assignments deterministically.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import sympy as sp

from parakin.formulas.backend import _SymPyBackend
from parakin.formulas.evaluators import EVALUATORS, check_ports


class StagingBackend(_SymPyBackend):
    """SymPy backend whose ``define`` introduces named intermediate symbols."""

    name = "sympy-staging"

    def __init__(self):
        super().__init__()
        # the parent sets sin/cos as instance attributes; these must win
        self.sin = lambda x: self._fn(sp.sin, x)
        self.cos = lambda x: self._fn(sp.cos, x)
        self.definitions: dict[sp.Symbol, sp.Expr] = {}
        self._by_expr: dict[sp.Expr, sp.Expr] = {}
        self._names: set[str] = set()

    def reserve(self, names) -> None:
        """Names ``define`` must not give out (the evaluators' input symbols: a description may
        call a parameter ``v_x`` or ``J0_0``, and a second SymPy symbol of that name would be it)."""
        self._names.update(names)

    def define(self, name: str, value):
        """A symbol for ``value``, named after exactly what it holds.

        ``c * rest`` (a number c != 1 times a product or sum) gets a symbol for ``rest``
        and is returned as ``c * symbol``, so that x and -x share one symbol (the
        programs stay as small as without names); that symbol's name says how it relates
        to ``name``: ``minus_R12`` holds -R12, ``twice_y`` holds 2 y, ``half_J3_0``
        holds J3_0 / 2 (never ``R12`` for -R12).  A name taken already gets ``_2``, ...
        Constants (``sqrt(3)/2``) and multiples of a single symbol (``-psi``) are returned
        as they are: naming them saves nothing."""
        value = sp.sympify(value)
        if value.is_Atom or value.is_number:
            return value
        coeff, rest = value.as_coeff_Mul()
        if coeff.is_Number and rest.is_Atom:
            return value
        if coeff.is_Number and coeff != 1:
            return coeff * self.define(_scaled_name(name, 1 / coeff), rest)
        if value in self._by_expr:
            return self._by_expr[value]
        base, k = name, 1
        while name in self._names:
            k += 1
            name = f"{base}_{k}"
        self._names.add(name)
        sym = sp.Symbol(name, real=True)
        self.definitions[sym] = value
        self._by_expr[value] = sym
        return sym

    def _fn(self, f, x):
        e = f(x)
        if e.is_number:  # cos(11 pi / 6) = sqrt(3)/2: a constant
            return e
        # cos(-psi) = cos(psi), sin(-psi) = -sin(psi), cos(x + pi/2) = -sin(x): the symbol is
        # named after the function SymPy made of it, and holds that function
        coeff, rest = e.as_coeff_Mul()
        arg = str(rest.args[0]) if rest.args else str(rest)
        return coeff * self.define(f"{type(rest).__name__}_{_ident(arg)}", rest)

    # sqrt is left to the model, which names what it takes the root for


def _scaled_name(name: str, factor) -> str:
    """Name of ``factor * name``: ``minus_x``, ``twice_x``, ``half_x``, ``x_times_3_over_4``."""
    factor = sp.sympify(factor)
    sign = "minus_" if factor < 0 else ""
    m = abs(factor)
    words = {sp.Integer(1): "", sp.Integer(2): "twice_", sp.Rational(1, 2): "half_"}
    if m in words:
        return f"{sign}{words[m]}{name}"
    if m.is_Rational:
        return f"{sign}{name}_times_{m.p}" + (f"_over_{m.q}" if m.q != 1 else "")
    return f"{sign}{name}_times_{_ident(str(m))}"  # a float coefficient from a description


def _ident(text: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in text).strip("_") or "x"


@dataclass
class Port:
    """A named input or output: ``shape`` and SymPy entries (nested lists)."""

    name: str
    shape: tuple[int, ...]
    entries: list  # flat, row-major
    doc: str = ""
    unit: str = ""


@dataclass
class Evaluator:
    """One generated function: inputs, outputs and its straight-line program."""

    name: str
    summary: str
    inputs: list[Port]
    outputs: list[Port]
    doc: str = ""
    assignments: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    results: list[sp.Expr] = field(default_factory=list)  # flat, ports concatenated
    op_count: int = 0
    # every output is < 0 (-inf) where an input it reads is not finite, or where it is NaN: a
    # sign check (limit_check) must not pass a NaN pose as inside
    negative_unless_finite: bool = False
    # with negative_unless_finite: the output ports guarded and the input ports whose finiteness they
    # need (empty: all of them); a fused program guards its limit check only (derive/fused.py)
    guard_outputs: tuple[str, ...] = ()
    guard_inputs: tuple[str, ...] = ()
    # symbols assigned a copy of another symbol that C must not merge with it: printed there as
    # ``x + 0.0`` (a fused program's limit check reads the evaluator's values so: derive/fused.py)
    opaque: frozenset = frozenset()

    def input_symbols(self) -> list[sp.Symbol]:
        return [s for p in self.inputs for s in p.entries]


def from_table(name: str, ports: dict[str, Port], outputs: list[Port], summary: str | None = None) -> Evaluator:
    """Evaluator ``name`` of :data:`parakin.formulas.evaluators.EVALUATORS`: its summary and its
    inputs (taken from ``ports`` by name) come from the table, and its outputs are checked
    against it (ValueError: derive/ and the table disagree)."""
    spec = EVALUATORS[name]
    evaluator = Evaluator(name, summary or spec.summary, [ports[k] for k in spec.inputs], outputs)
    check_ports(name, [p.name for p in evaluator.inputs], [p.name for p in outputs])
    return evaluator


def build(evaluator: Evaluator, definitions: dict) -> Evaluator:
    """Prune, CSE and order the program of ``evaluator`` (in place; returned)."""
    outputs = [sp.sympify(e) for p in evaluator.outputs for e in p.entries]
    inputs = set(evaluator.input_symbols())
    # definitions reachable from the outputs
    needed: dict[sp.Symbol, sp.Expr] = {}
    stack = [s for e in outputs for s in e.free_symbols]
    while stack:
        s = stack.pop()
        if s in needed or s in inputs:
            continue
        if s not in definitions:
            raise ValueError(f"{evaluator.name}: free symbol {s} is neither an input nor defined")
        needed[s] = definitions[s]
        stack.extend(needed[s].free_symbols)
    order = sorted(needed, key=lambda s: s.name)
    exprs = [needed[s] for s in order] + outputs
    taken = {s.name for s in needed} | {s.name for s in inputs}
    names = (sp.Symbol(f"t{k}", real=True) for k in itertools.count() if f"t{k}" not in taken)
    replacements, reduced = sp.cse(exprs, symbols=names, order="canonical")
    defs = dict(replacements)
    defs.update(zip(order, reduced[: len(order)], strict=True))
    results = reduced[len(order):]
    evaluator.assignments = _topological(defs, results)
    evaluator.results = results
    evaluator.op_count = sum(sp.count_ops(e) for _, e in evaluator.assignments) + sum(
        sp.count_ops(e) for e in results
    )
    return evaluator


def _topological(defs: dict, roots: list) -> list[tuple[sp.Symbol, sp.Expr]]:
    """Assignments in dependency order: depth-first from the outputs, in output
    order, dependencies by name, so the order does not depend on hashing."""
    out: list[tuple[sp.Symbol, sp.Expr]] = []
    done: set = set()

    def visit(sym):
        # iterative DFS (deep programs would exceed the recursion limit)
        stack = [(sym, False)]
        while stack:
            s, expanded = stack.pop()
            if s in done:
                continue
            if expanded:
                done.add(s)
                out.append((s, defs[s]))
                continue
            stack.append((s, True))
            deps = sorted((d for d in defs[s].free_symbols if d in defs and d not in done),
                          key=_sym_key, reverse=True)
            stack.extend((d, False) for d in deps)

    for e in roots:
        for s in sorted((d for d in sp.sympify(e).free_symbols if d in defs), key=_sym_key):
            visit(s)
    return out


def _sym_key(s: sp.Symbol):
    name = s.name
    if name.startswith("t") and name[1:].isdigit():
        return (1, int(name[1:]), "")
    return (0, 0, name)
