"""Writers for generated/: NumPy module, batch-loop C kernels, CasADi functions.

All three are written from the same built :class:`derive.program.Evaluator`
programs (one CSE), so they compute the same thing in the same order.

Layouts
-------
* NumPy: inputs and outputs *component first*: a port of shape ``s`` with
  batch ``n`` is an array ``s + (n,)``; the shared inputs (``SHARED``:
  ``geometry``, and ``inertia``, ``gravity`` of the dynamics) are plain floats.
* C: *sample major*: a port of size ``k`` is ``n * k`` contiguous doubles,
  ``x[k * i + j]`` (a C-contiguous NumPy array ``(n,) + s``); the shared
  inputs are plain arrays of doubles, read once before the sample loop.
* CasADi: one ``Function`` per evaluator with named inputs (column vectors)
  and outputs (row-major flattening of the port shape).
"""

from __future__ import annotations

import math

import sympy as sp

from .literals import c_comment, py_docstring
from .printing import CPrinter, NumPyPrinter
from .program import Evaluator

# inputs shared by every sample of a batch (one vector per call): hoisted out
# of the C sample loop, plain floats in NumPy; the runtime (_evaluators.py)
# passes them unbatched
SHARED = ("geometry", "inertia", "gravity")


def _size(shape):
    return math.prod(shape)


# --- NumPy ------------------------------------------------------------------
def _numpy_doc(ev: Evaluator) -> list[str]:
    lines = [ev.summary, "", "Parameters", "----------"]
    for p in ev.inputs:
        if p.name == "geometry":
            lines += [f"{p.name} : sequence of 3 floats", f"    {p.doc}"]
        elif p.name in SHARED:
            lines += [f"{p.name} : sequence of {_size(p.shape)} floats (shared by the batch)", f"    {p.doc}"]
        else:
            lines += [f"{p.name} : ndarray, shape {p.shape + ('n',)}".replace("'", ""), f"    {p.doc}"]
    lines += ["", "Returns", "-------"]
    for p in ev.outputs:
        unit = f" [{p.unit}]" if p.unit else ""
        lines += [f"{p.name} : ndarray, shape {p.shape + ('n',)}{unit}".replace("'", "")]
        if p.doc:
            lines.append(f"    {p.doc}")
    lines += ["", f"Operation count after CSE: {ev.op_count}."]
    return lines


def numpy_function(ev: Evaluator) -> str:
    P = NumPyPrinter()
    args = ", ".join(p.name for p in ev.inputs)
    out = [f"def {ev.name}({args}):"]
    # the docstring holds description text (limb names): an escaped literal, never raw
    out.append("    " + py_docstring("\n".join(_numpy_doc(ev)) + "\n", indent="    ")[:-3] + '    """')
    batch_terms = []
    for p in ev.inputs:
        names = [s.name for s in p.entries]
        out.append(f"    {', '.join(names)} = " + ", ".join(f"{p.name}[{k}]" for k in range(len(names))))
        if p.name not in SHARED:
            batch_terms.append(f"np.shape({names[0]})")
    out.append(f"    batch = np.broadcast_shapes({', '.join(batch_terms)})")
    for sym, expr in ev.assignments:
        out.append(f"    {sym.name} = {P.doprint(expr)}")
    k = 0
    for p in ev.outputs:
        var = f"out_{p.name}"
        out.append(f"    {var} = np.empty({p.shape!r} + batch)")
        for idx in _indices(p.shape):
            out.append(f"    {var}[{', '.join(map(str, idx))}] = {P.doprint(ev.results[k])}")
            k += 1
    out.append("    return (" + ", ".join(f"out_{p.name}" for p in ev.outputs) + ",)")
    return "\n".join(out) + "\n"


def _indices(shape):
    if not shape:
        return [()]
    return [(i,) + rest for i in range(shape[0]) for rest in _indices(shape[1:])]


def signatures(evaluators) -> dict:
    return {
        ev.name: {
            "summary": ev.summary,
            "inputs": [(p.name, p.shape) for p in ev.inputs],
            "outputs": [(p.name, p.shape) for p in ev.outputs],
            "op_count": ev.op_count,
        }
        for ev in evaluators
    }


def numpy_module(evaluators, header: str, title: str) -> str:
    parts = [header, py_docstring(f"{title}: evaluators in plain NumPy (generated; component-first arrays)."), "",
             "import numpy as np", "",
             f"SIGNATURES = {_pretty(signatures(evaluators))}", ""]
    for ev in evaluators:
        parts.append("")
        parts.append(numpy_function(ev))
    return "\n".join(parts)


def _pretty(obj, indent=0) -> str:
    pad = " " * (indent + 4)
    if isinstance(obj, dict):
        items = [f"{pad}{k!r}: {_pretty(v, indent + 4)}," for k, v in obj.items()]
        return "{\n" + "\n".join(items) + "\n" + " " * indent + "}"
    return repr(obj)


# --- C --------------------------------------------------------------------
def c_function(ev: Evaluator, prefix: str) -> str:
    P = CPrinter()
    params = ["const long n"]
    for p in ev.inputs:
        params.append(f"const double *restrict {p.name}")
    for p in ev.outputs:
        params.append(f"double *restrict out_{p.name}")
    lines = [f"/* {c_comment(ev.summary)}", f"   Operation count after CSE: {ev.op_count}. */"]
    lines.append(f"void {prefix}{ev.name}({', '.join(params)})")
    lines.append("{")
    geometry = [p for p in ev.inputs if p.name in SHARED]
    for p in geometry:
        for k, s in enumerate(p.entries):
            lines.append(f"    const double {s.name} = {p.name}[{k}];")
    lines.append("    for (long i = 0; i < n; ++i) {")
    for p in ev.inputs:
        if p.name in SHARED:
            continue
        size = _size(p.shape)
        for k, s in enumerate(p.entries):
            lines.append(f"        const double {s.name} = {p.name}[{size} * i + {k}];")
    for sym, expr in ev.assignments:
        lines.append(f"        const double {sym.name} = {P.doprint(expr)};")
    k = 0
    for p in ev.outputs:
        size = _size(p.shape)
        for j in range(size):
            lines.append(f"        out_{p.name}[{size} * i + {j}] = {P.doprint(ev.results[k])};")
            k += 1
    lines.append("    }")
    lines.append("}")
    return "\n".join(lines) + "\n"


C_PRELUDE = """\
#include <math.h>

/* Vector variants of sin and cos from glibc's libmvec (>= 2.22), declared the way
   <bits/math-vector.h> does under -ffast-math: with them gcc vectorizes the
   sample loops while keeping IEEE semantics (no -ffast-math, whose
   crtfastmath.o would set flush-to-zero for the whole Python process). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__) && !defined(__FAST_MATH__)
#if __GLIBC_PREREQ(2, 22)
__attribute__((__simd__("notinbranch"))) double sin(double);
__attribute__((__simd__("notinbranch"))) double cos(double);
#endif
#endif

/* min/max as ternaries (vminpd/vmaxpd): fmin/fmax's NaN rules keep gcc from
   vectorizing without -ffinite-math-only.  Used for the diagnostics only. */
static inline double parakin_min(double a, double b) { return a < b ? a : b; }
static inline double parakin_max(double a, double b) { return a > b ? a : b; }
"""


def c_source(evaluators, header: str, prefix: str) -> str:
    parts = [header, C_PRELUDE]
    for ev in evaluators:
        parts.append(c_function(ev, prefix))
    return "\n".join(parts)


def c_header(evaluators, header: str, prefix: str) -> str:
    guard = prefix.upper() + "KERNELS_H"
    parts = [header, f"#ifndef {guard}", f"#define {guard}", ""]
    for ev in evaluators:
        params = ["const long n"] + [f"const double *restrict {p.name}" for p in ev.inputs]
        params += [f"double *restrict out_{p.name}" for p in ev.outputs]
        parts.append(f"void {prefix}{ev.name}({', '.join(params)});")
    parts += ["", "#endif", ""]
    return "\n".join(parts)


# --- CasADi ---------------------------------------------------------------
class CasadiTranslator:
    """SymPy expression -> CasADi SX, with memoization of shared subtrees."""

    def __init__(self, env):
        import casadi as ca

        self.ca = ca
        self.env = dict(env)
        self.memo = {}

    def __call__(self, e):
        e = sp.sympify(e)
        if e in self.memo:
            return self.memo[e]
        out = self._tr(e)
        self.memo[e] = out
        return out

    def _tr(self, e):
        ca = self.ca
        if e.is_Symbol:
            return self.env[e]
        if e.is_number:
            return ca.SX(float(e.evalf(30)))
        if e.is_Add:
            terms = [self(t) for t in e.args]
            total = terms[0]
            for t in terms[1:]:
                total = total + t
            return total
        if e.is_Mul:
            factors = [self(f) for f in e.args]
            total = factors[0]
            for f in factors[1:]:
                total = total * f
            return total
        if e.is_Pow:
            base, exp = self(e.base), e.exp
            if exp == sp.Rational(1, 2):
                return ca.sqrt(base)
            if exp == sp.Rational(-1, 2):
                return 1 / ca.sqrt(base)
            if exp.is_Integer:
                k = int(exp)
                p = base
                for _ in range(abs(k) - 1):
                    p = p * base
                return p if k > 0 else 1 / p
            raise TypeError(f"power {e}")
        if e.func == sp.sin:
            return ca.sin(self(e.args[0]))
        if e.func == sp.cos:
            return ca.cos(self(e.args[0]))
        if e.func == sp.Abs:
            return ca.fabs(self(e.args[0]))
        if e.func in (sp.Min, sp.Max):
            op = ca.fmin if e.func == sp.Min else ca.fmax
            args = [self(a) for a in sorted(e.args, key=sp.default_sort_key)]
            out = args[0]
            for a in args[1:]:
                out = op(out, a)
            return out
        raise TypeError(f"cannot translate {e}")


def casadi_function(ev: Evaluator, mechanism: str):
    import casadi as ca

    ins, env = [], {}
    for p in ev.inputs:
        sym = ca.SX.sym(p.name, _size(p.shape))
        ins.append(sym)
        for k, s in enumerate(p.entries):
            env[s] = sym[k]
    tr = CasadiTranslator(env)
    for sym, expr in ev.assignments:
        tr.env[sym] = tr(expr)
    outs, k = [], 0
    for p in ev.outputs:
        size = _size(p.shape)
        outs.append(ca.vertcat(*[tr(ev.results[k + j]) for j in range(size)]))
        k += size
    return ca.Function(
        f"{mechanism}_{ev.name}", ins, outs, [p.name for p in ev.inputs], [p.name for p in ev.outputs]
    )
