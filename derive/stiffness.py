"""The ``stiffness`` evaluator: the platform's linear 6x6 stiffness K at O' (elastostatics).

The model is :mod:`parakin.stiffness.model`'s (each limb a serial chain of Euler-Bernoulli
beams, its drive spring and its bearings; its passive joints projected out:
``K = sum_i W_i (W_i^T C_i W_i)^-1 W_i^T``), written once on tuples in
:mod:`parakin.formulas.stiffness` and staged here on SymPy: per limb the m_i x m_i
matrix ``A_i = W_i^T C_i W_i`` from each compliance's strain coordinates of the wrench
columns (never a 6x6 C_i), then ``W_i A_i^-1 W_i^T`` by an LDL^T factorization.  W_i are the
limb's actuation and constraint wrenches (adjugate rows of its twist matrix moved to O', the
rows of J before their normalization, which K does not depend on).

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

from parakin.formulas import screw_formulas as sf
from parakin.formulas import stiffness as st
from parakin.mechanisms.compliance import compliance_layout, round_section
from parakin.mechanisms.spec import DescriptionError

from .program import Evaluator, from_table


def generated_for(spec) -> bool:
    """Whether the description gets the ``stiffness`` evaluator: every limb has a beam or a bearing."""
    return all(lb.compliance is not None and (lb.compliance.beams or lb.compliance.bearings) for lb in spec.limbs)


def _point(where, value):
    if not (isinstance(value, tuple) and len(value) == 3 and not isinstance(value[0], tuple)):
        raise DescriptionError(f"{where}: expected a 3-vector expression")
    return value


def _limb_A(d, lm, W, slots, origin, tag):
    """The terms of A_i = W_i^T C_i W_i: per beam, bearing and the drive, a callable (j, k) -> form."""
    B, spec, where = d.B, lm.spec, f"{d.spec.name}: {lm.spec.name}"
    lc = spec.compliance
    terms = []
    for k, beam in enumerate(lc.beams):
        w = f"{where}: beam {beam.name!r}"
        X = _point(f"{w}: from", beam.start.evaluate(lm.env, B))
        Y = _point(f"{w}: to", beam.end.evaluate(lm.env, B))
        axis = None if round_section(beam.kind) else _point(f"{w}: section axis", beam.axis.evaluate(lm.env, B))
        coords, L = st.beam_coordinates(B, W, X, Y, origin, axis, f"{tag}b{k}")
        coeffs = tuple(slots[("beam", k, q)] for q in (("1/(EA)", "1/(GJ)", "1/(EI)") if axis is None
                                                         else ("1/(EA)", "1/(GJ)", "1/(EIy)", "1/(EIz)")))
        terms.append(lambda j, i, c=coords, L=L, co=coeffs: st.beam_form(c, L, co, j, i))
    for k, bearing in enumerate(lc.bearings):
        p = _point(f"{where}: bearing of joint {bearing.joint + 1}",
                   spec.joints[bearing.joint].point.evaluate(lm.env, B))
        coords = st.bearing_coordinates(B, W, p, origin, f"{tag}r{k}")
        coeffs = (slots[("bearing", k, "c_t")], slots[("bearing", k, "c_r")])
        terms.append(lambda j, i, c=coords, co=coeffs: st.bearing_form(c, co, j, i))
    if lm.actuated is not None:
        t = sf.move_twist(lm.twists[lm.actuated], sf.scale(-1, lm.ref_offset))
        part = t[:3] if spec.actuated_type == "P" else t[3:]
        unit = B.define(f"{tag}_inv_t", 1 / B.sqrt(sf.dot(part, part)))
        p = st.actuator_coordinate(B, W, sf.scale(unit, t), f"{tag}a")
        ca = slots[("actuator", 0, "c_a")]
        terms.append(lambda j, i, p=p, ca=ca: ca * p[j] * p[i])
    return terms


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
    origin = d.r
    K = {(r, c): sp.Integer(0) for r in range(6) for c in range(r, 6)}
    for lm in d.limbs:
        tag = f"st{lm.index + 1}"
        rows = ([lm.actuated] if lm.actuated is not None else []) + list(range(lm.n, 6))
        back = sf.scale(-1, lm.ref_offset)
        W = tuple(tuple(B.define(f"{tag}W{j}_{c}", x) for c, x in enumerate(sf.move_wrench(lm.adj[j], back)))
                  for j in rows)
        terms = _limb_A(d, lm, W, by_limb.get(lm.index, {}), origin, tag)
        A = {jk: B.define(f"{tag}A{jk[0]}{jk[1]}", v) for jk, v in st.gram(len(W), terms).items()}
        for rc, v in st.ldl_stiffness(B, W, A, f"{tag}K").items():
            K[rc] = K[rc] + v
    full = [[K[(min(r, c), max(r, c))] for c in range(6)] for r in range(6)]
    unit = "N/m, N/rad; N, N m/rad"
    return [from_table("stiffness", ins, [port("K", (6, 6), full, "(dr; dphi) at O' -> (f; m about O'), base axes, "
                                                            "symmetric", unit)] + diag + [pivot])]
