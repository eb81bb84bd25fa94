"""The ``stiffness`` evaluator: the platform's linear 6x6 stiffness K at O' (elastostatics).

The model is :mod:`parakin.stiffness.model`'s (each limb a serial chain of Euler-Bernoulli
beams, its drive spring and its bearings; its passive joints projected out:
``K = sum_i W_i (W_i^T C_i W_i)^-1 W_i^T``), written once on tuples
(:func:`parakin.mechanisms.compliance.limb_stiffness` on :mod:`parakin.formulas.stiffness`,
which :mod:`parakin.design.stiffness` runs on CasADi) and staged here on SymPy: per limb the
m_i x m_i matrix ``A_i = W_i^T C_i W_i`` from each compliance's strain coordinates of the
wrench columns (never a 6x6 C_i), then ``W_i A_i^-1 W_i^T`` by an LDL^T factorization.  W_i
are the limb's actuation and constraint wrenches (adjugate rows of its twist matrix moved to
O', the rows of J before their normalization, which K does not depend on).

The compliance values (drive compliances, the beams' 1/(EA), 1/(GJ), 1/(EI), the bearings'
compliances) are the run-time input ``compliance``, shared by the batch like ``inertia``
(:func:`parakin.mechanisms.compliance.compliance_layout` orders it); the beams' ends and
section axes are the description's expressions of the pose.  Generated for descriptions
whose every limb declares a beam or a bearing (else a limb's A_i may be singular for any
values: the NumPy model reports that).  The load term (``stiffness(g, wrench=...)``) is not
generated: it stays in NumPy (:mod:`parakin.stiffness.load_term`).
"""

from __future__ import annotations

import sympy as sp

from parakin.mechanisms.compliance import compliance_layout, limb_stiffness

from .program import Evaluator, from_table


def generated_for(spec) -> bool:
    """Whether the description gets the ``stiffness`` evaluator: every limb has a beam or a bearing."""
    return all(lb.compliance is not None and (lb.compliance.beams or lb.compliance.bearings) for lb in spec.limbs)


def evaluators(d, ins, port, diag, pivot) -> list[Evaluator]:
    """``stiffness`` (descriptions with compliance in every limb, :func:`generated_for`), else nothing."""
    spec, B = d.spec, d.B
    if not generated_for(spec):
        return []
    layout = compliance_layout(spec.limbs)
    syms = [sp.Symbol(f"compliance{k}", real=True) for k in range(len(layout))]
    B.reserve(s.name for s in syms)
    by_limb: dict = {}
    for (what, i, k, q), s in zip(layout, syms, strict=True):
        by_limb.setdefault(i, {})[(what, k, q)] = s
    names = "; ".join(f"{spec.limbs[i].name}: {what} {k + 1} {q}" if what != "actuator" else
                      f"{spec.limbs[i].name}: drive c_a" for what, i, k, q in layout)
    ins = dict(ins)
    ins["compliance"] = port("compliance", (len(syms),), syms,
                             "compliances [m/N, rad/(N m), 1/N, 1/(N m^2)] in the order of "
                             f"parakin.mechanisms.compliance.compliance_layout ({names})")
    K = {(r, c): sp.Integer(0) for r in range(6) for c in range(r, 6)}
    for lm in d.limbs:
        slots = by_limb.get(lm.index, {})
        Ki = limb_stiffness(B, lm, lambda what, k, q, slots=slots: slots[(what, k, q)], d.r, f"st{lm.index + 1}")
        for rc, v in Ki.items():
            K[rc] = K[rc] + v
    full = [[K[(min(r, c), max(r, c))] for c in range(6)] for r in range(6)]
    unit = "N/m, N/rad; N, N m/rad"
    return [from_table("stiffness", ins, [port("K", (6, 6), full, "(dr; dphi) at O' -> (f; m about O'), base axes, "
                                                            "symmetric", unit)] + diag + [pivot])]
