"""An evaluator and the joint-limit check in one program whose evaluator part is unchanged.

For each entry of :data:`parakin.formulas.evaluators.FUSED` (``inverse_acceleration_limited``
extends ``inverse_acceleration``) the fused program is

1. the base evaluator's built program, assignment for assignment (its CSE is the one of the
   separate evaluator, run first and never redone), then
2. the assignments of ``limit_check``'s margin that the base program does not compute already:
   its definitions are pruned at every named intermediate the base program assigns (the limbs'
   inverse kinematics, mostly), the base's CSE replacements are substituted into what remains
   (``xreplace`` of each replacement expression by its symbol, repeated until nothing changes,
   so a replacement built on another one is found too), and only then is that remainder CSE'd
   on its own, with fresh names;
3. in C the check reads every value of the base program (and every input) through a copy of its
   own, ``x + 0.0`` (:attr:`derive.program.Evaluator.opaque`): gcc contracts ``a * b + c`` into
   one fused multiply-add (-ffp-contract=fast, the GNU C default) only where *every* use of the
   product is a sum, and its value numbering merges equal subexpressions, so a check that read a
   product ``p`` of the base program, or recomputed one, would turn the base's ``fma(a, b, c)``
   into ``p + c`` (measured on the Delta: q_a_ddot up to 5e-13 apart on a third of the samples).
   ``x + 0.0`` is a sum (``p + 0.0`` becomes ``fma(a, b, 0.0)``, the same value, and the base's
   contractions stay) that gcc never folds (it differs from ``x`` at ``x = -0.0``), so no
   operation of the check shares a value with the base's operations.

So the base outputs are computed by the same operations in the same order as in the separate
evaluator: the same bits in the NumPy module, and in C in the vectorized sample loop
(``tests/test_fused_program.py`` compares them on every built-in).  gcc compiles the two loops'
scalar remainders differently (a batch's last sample of an odd batch differed in its last bit on
the 3-RPS), so the runtime evaluates a batch's last samples again with the evaluator's own kernel
(:func:`parakin.runtime.evaluators.evaluate_status`): a value never depends on whether the limits
are checked.  A first fused program with one CSE over both (769 operations for the 3-PRS against
565 + 299) was reverted for exactly that: its ``q_a_ddot`` differed from the evaluator's in the
last bit on the Tricept.  The check costs the operations the base program lacks (the sign tests
and what the limits read beyond the base's intermediates, 239 for the 3-PRS's
``inverse_acceleration`` against 299 for the separate ``limit_check``), not a second inverse
kinematics.

The limit outputs keep ``limit_check``'s guard (``-inf`` where the inputs it reads are not finite
or the margin is NaN: :attr:`derive.program.Evaluator.negative_unless_finite`), the base outputs
have none, as in their own evaluators.
"""

from __future__ import annotations

import itertools

import sympy as sp

from parakin.formulas.evaluators import DIAGNOSTICS, FUSED

from .program import Evaluator, _topological, from_table

__all__ = ["fused"]


def fused(built: list[Evaluator], definitions: dict) -> list[Evaluator]:
    """The built fused evaluators of :data:`parakin.formulas.evaluators.FUSED` (none without
    ``limit_check``: a description without joint limits).

    Parameters
    ----------
    built : list of Evaluator
        Every evaluator of the mechanism, built (:func:`derive.program.build`).
    definitions : dict
        The staging backend's named intermediates (symbol -> expression).
    """
    by_name = {e.name: e for e in built}
    check = by_name.get("limit_check")
    if check is None:
        return []
    return [_extend(name, by_name[base], check, definitions) for name, base in FUSED.items() if base in by_name]


def _extend(name: str, base: Evaluator, check: Evaluator, definitions: dict) -> Evaluator:
    ports = {p.name: p for p in base.inputs + check.inputs}
    head = [p for p in base.outputs if p.name not in DIAGNOSTICS]
    diag = [p for p in base.outputs if p.name in DIAGNOSTICS]
    ev = from_table(name, ports, head + check.outputs + diag)
    ev.negative_unless_finite = True
    ev.guard_outputs = tuple(p.name for p in check.outputs)
    ev.guard_inputs = tuple(p.name for p in check.inputs)
    assigned = [s for s, _ in base.assignments]
    limit_defs, limit_results, ops, ev.opaque = _limit_program(base, check, definitions, assigned)
    n_head = sum(len(p.entries) for p in head)
    ev.assignments = list(base.assignments) + limit_defs
    ev.results = base.results[:n_head] + limit_results + base.results[n_head:]
    ev.op_count = base.op_count + ops
    if [str(s) for s, _ in ev.assignments[: len(assigned)]] != [str(s) for s in assigned]:
        raise AssertionError(f"{name}: the base program of {base.name} must come first, unchanged")
    return ev


def _limit_program(base: Evaluator, check: Evaluator, definitions: dict, assigned: list) -> tuple:
    """The assignments and results of ``check``'s outputs on top of ``base``'s program, their
    operation count, and the copies of the base's values they read (see the module docstring)."""
    outputs = [sp.sympify(e) for p in check.outputs for e in p.entries]
    stop = set(assigned) | set(base.input_symbols()) | set(check.input_symbols())
    needed: dict = {}
    stack = [s for e in outputs for s in e.free_symbols]
    while stack:
        s = stack.pop()
        if s in needed or s in stop:
            continue
        if s not in definitions:
            raise ValueError(f"{check.name}: free symbol {s} is neither an input nor defined")
        needed[s] = definitions[s]
        stack.extend(needed[s].free_symbols)
    order = sorted(needed, key=lambda s: s.name)
    exprs = _substituted([needed[s] for s in order] + outputs, base)
    taken = {str(s) for s in stop} | {s.name for s in needed}
    # every value of the base program (or input) the check reads, through a copy of its own
    leaves = sorted(set().union(*(e.free_symbols for e in exprs)) & stop, key=lambda s: s.name)
    copies = {leaf: _fresh(f"{leaf.name}_for_limits", taken) for leaf in leaves}
    exprs = [e.xreplace(copies) for e in exprs]
    names = (sp.Symbol(f"t{k}", real=True) for k in itertools.count() if f"t{k}" not in taken)
    replacements, reduced = sp.cse(exprs, symbols=names, order="canonical")
    defs = {copy: leaf for leaf, copy in copies.items()}
    defs.update(replacements)
    defs.update(zip(order, reduced[: len(order)], strict=True))
    results = reduced[len(order):]
    assignments = _topological(defs, results)
    ops = sum(sp.count_ops(e) for _, e in assignments) + sum(sp.count_ops(e) for e in results)
    return assignments, results, ops + len(copies), frozenset(copies.values())


def _fresh(name: str, taken: set) -> sp.Symbol:
    base, k = name, 1
    while name in taken:
        k += 1
        name = f"{base}_{k}"
    taken.add(name)
    return sp.Symbol(name, real=True)


def _substituted(exprs: list, base: Evaluator) -> list:
    """``exprs`` with every CSE replacement of ``base`` (the ``t<k>`` assignments, whose values are
    written in earlier replacements and named intermediates) put back as its symbol."""
    table = {e: s for s, e in base.assignments if s.name.startswith("t") and s.name[1:].isdigit()}
    for _ in range(len(table) + 1):  # each pass can only lift a match one level up
        new = [e.xreplace(table) for e in exprs]
        if new == exprs:
            return new
        exprs = new
    return exprs
