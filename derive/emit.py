"""Writers for generated/: NumPy module, batch-loop C kernels, CasADi functions.

All three are written from the same built :class:`derive.program.Evaluator`
programs (one CSE), so they compute the same thing in the same order, and
every word about an evaluator -- NumPy docstring, C prototype comment, shapes,
units, op count, MANIFEST signature -- is written from its ports
(:class:`derive.program.Port`: name, shape, doc, unit), never by hand.

Layouts
-------
* NumPy: *batch first*: a port of shape ``s`` is an array ``batch + s``
  (inputs read as ``g[..., k]``, any batch shape, broadcast together);
  the shared inputs (``SHARED``: ``geometry``, and ``inertia``, ``gravity``
  of the dynamics) are plain sequences of floats.
* C: *sample major*: a port of size ``k`` is ``n * k`` contiguous doubles,
  ``x[k * i + j]`` (a C-contiguous NumPy array ``(n,) + s``); the shared
  inputs are plain arrays of doubles, read once before the sample loop.  The
  same memory layout as NumPy's batch-first arrays.
* CasADi: one ``Function`` per evaluator with named inputs (column vectors)
  and outputs (row-major flattening of the port shape).
"""

from __future__ import annotations

import math

import sympy as sp

from .literals import c_comment, py_docstring
from .printing import CPrinter, NumPyPrinter
from .program import Evaluator, Port

# inputs shared by every sample of a batch (one vector per call): hoisted out
# of the C sample loop, plain floats in NumPy; the runtime (parakin.runtime.evaluators)
# passes them unbatched
SHARED = ("geometry", "inertia", "gravity", "limits", "compliance")


def _size(shape):
    return math.prod(shape)


def port_text(p: Port) -> str:
    """What a port holds, with its unit(s) in brackets: the one description every writer uses."""
    return p.doc + (f" [{p.unit}]" if p.unit else "")


def numpy_type(p: Port) -> str:
    """The numpydoc type of a port in the generated NumPy module."""
    if p.name in SHARED:
        return f"sequence of {_size(p.shape)} floats"
    return "ndarray, shape " + "(" + ", ".join(["..."] + [str(k) for k in p.shape]) + ")"


def c_type(p: Port) -> str:
    """The C array type of a port in the kernels, sample major (``double[n][3][6]``)."""
    dims = "".join(f"[{k}]" for k in p.shape)
    return f"double{dims}" if p.name in SHARED else f"double[n]{dims}"


# --- NumPy ------------------------------------------------------------------
def _numpy_doc(ev: Evaluator) -> list[str]:
    lines = [ev.summary, "", "Parameters", "----------"]
    for p in ev.inputs:
        lines += [f"{p.name} : {numpy_type(p)}", f"    {port_text(p)}"]
    lines += ["", "Returns", "-------"]
    for p in ev.outputs:
        lines += [f"{p.name} : {numpy_type(p)}", f"    {port_text(p)}"]
    lines += ["", "Batch first: the batch shape ``...`` of the array inputs (broadcast together) is in",
              "front of every output's shape.", "", f"Operation count after CSE: {ev.op_count}."]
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
        index = (lambda k: f"{p.name}[{k}]") if p.name in SHARED else (lambda k: f"{p.name}[..., {k}]")
        out.append(f"    {', '.join(names)} = " + ", ".join(index(k) for k in range(len(names))))
        if p.name not in SHARED:
            batch_terms.append(f"np.shape({names[0]})")
    out.append(f"    batch = np.broadcast_shapes({', '.join(batch_terms)})")
    for sym, expr in ev.assignments:
        out.append(f"    {sym.name} = {P.doprint(expr)}")
    if ev.negative_unless_finite:
        # x - x is 0 exactly where x is finite (as in C: no overflow of a sum of large inputs)
        out.append(f"    parakin_finite = np.isfinite({_finite_sum(s.name for s in _guard_read(ev))})")
    k = 0
    for p in ev.outputs:
        var = f"out_{p.name}"
        out.append(f"    {var} = np.empty(batch + {p.shape!r})")
        for idx in _indices(p.shape):
            value = P.doprint(ev.results[k])
            if _guarded(ev, p):  # x where x >= 0 and the inputs are finite, x where x < 0, else -inf
                out.append(f"    parakin_r{k} = {value}")
                value = (f"np.where((parakin_r{k} >= 0) & parakin_finite, parakin_r{k}, "
                         f"np.where(parakin_r{k} < 0, parakin_r{k}, -np.inf))")
            out.append(f"    {var}[{', '.join(['...'] + [str(i) for i in idx])}] = {value}")
            k += 1
    out.append("    return (" + ", ".join(f"out_{p.name}" for p in ev.outputs) + ",)")
    return "\n".join(out) + "\n"


def _read(ev: Evaluator) -> list:
    """The input entries ``ev``'s program reads, in port order."""
    used = set().union(*(e.free_symbols for _, e in ev.assignments), *(e.free_symbols for e in ev.results))
    return [s for p in ev.inputs for s in p.entries if s in used]


def _guarded(ev: Evaluator, p: Port) -> bool:
    """Whether output port ``p`` gets the guard of ``negative_unless_finite`` (-inf unless finite)."""
    return ev.negative_unless_finite and (not ev.guard_outputs or p.name in ev.guard_outputs)


def _guard_read(ev: Evaluator) -> list:
    """The input entries whose finiteness the guarded outputs need: those the program reads, of the
    ports ``guard_inputs`` (all ports where it is empty)."""
    ports = [p for p in ev.inputs if not ev.guard_inputs or p.name in ev.guard_inputs]
    read = set(_read(ev))
    return [s for p in ports for s in p.entries if s in read]


def _indices(shape):
    if not shape:
        return [()]
    return [(i,) + rest for i in range(shape[0]) for rest in _indices(shape[1:])]


def signatures(evaluators) -> dict:
    """Evaluator name -> summary, ports with shapes, their docs and units, op count
    (``SIGNATURES`` of the NumPy module and ``signatures`` of MANIFEST.json)."""
    return {
        ev.name: {
            "summary": ev.summary,
            "inputs": [(p.name, p.shape) for p in ev.inputs],
            "outputs": [(p.name, p.shape) for p in ev.outputs],
            "docs": {p.name: p.doc for p in ev.inputs + ev.outputs},
            "units": {p.name: p.unit for p in ev.inputs + ev.outputs},
            "op_count": ev.op_count,
        }
        for ev in evaluators
    }


def numpy_module(evaluators, header: str, title: str) -> str:
    parts = [header, py_docstring(f"{title}: evaluators in plain NumPy (generated; batch-first arrays)."), "",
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
def _c_params(ev: Evaluator) -> list[str]:
    return (["const long n"] + [f"const double *restrict {p.name}" for p in ev.inputs]
            + [f"double *restrict out_{p.name}" for p in ev.outputs])


def c_comment_block(ev: Evaluator) -> str:
    """The comment above a kernel's prototype and definition: summary, op count, and per
    argument its direction, C array type (shape, sample major) and what it holds."""
    rows = [("n", "", "long", "samples in the batch")]
    rows += [(p.name, "in", c_type(p), port_text(p) + ("; shared by the batch" if p.name in SHARED else ""))
             for p in ev.inputs]
    rows += [(f"out_{p.name}", "out", c_type(p), port_text(p)) for p in ev.outputs]
    w0, w2 = max(len(r[0]) for r in rows), max(len(r[2]) for r in rows)
    lines = [ev.summary, f"Operation count after CSE: {ev.op_count}.",
             "Arrays are sample major, then row major: element [i][j][k] of double[n][3][6] is x[18 * i + 6 * j + k].",
             *(f"  {a:{w0}s}  {d:3s}  {t:{w2}s}  {text}" for a, d, t, text in rows)]
    return "/* " + "\n   ".join(c_comment(ln).rstrip() for ln in lines) + " */"


def c_function(ev: Evaluator, prefix: str) -> str:
    P = CPrinter()
    lines = [c_comment_block(ev)]
    lines.append(f"void {prefix}{ev.name}({', '.join(_c_params(ev))})")
    lines.append("{")
    # only the entries the kernel reads: an unused local fails -Wall -Werror (parakin export-c)
    used = set().union(*(e.free_symbols for _, e in ev.assignments), *(e.free_symbols for e in ev.results))
    for p in ev.inputs:  # an input the kernel does not read at all (tricept's pose: no geometry)
        if not used.intersection(p.entries):
            lines.append(f"    (void){p.name};")
    geometry = [p for p in ev.inputs if p.name in SHARED]
    for p in geometry:
        for k, s in enumerate(p.entries):
            if s in used:
                lines.append(f"    const double {s.name} = {p.name}[{k}];")
    guard = ev.negative_unless_finite
    read = _guard_read(ev)
    shared = [s.name for p in geometry for s in p.entries if s in read]
    if guard:  # x - x is 0 exactly when x is finite (IEEE, no -ffast-math); the sum vectorizes
        lines.append("    const double parakin_shared_finite = " + _finite_sum(shared) + ";")
    lines.append("    for (long i = 0; i < n; ++i) {")
    for p in ev.inputs:
        if p.name in SHARED:
            continue
        size = _size(p.shape)
        for k, s in enumerate(p.entries):
            if s in used:
                lines.append(f"        const double {s.name} = {p.name}[{size} * i + {k}];")
    for sym, expr in ev.assignments:  # (an opaque copy: x + 0.0, which gcc neither folds nor merges with x)
        text = f"{P.doprint(expr)} + 0.0" if sym in ev.opaque else P.doprint(expr)
        lines.append(f"        const double {sym.name} = {text};")
    if guard:
        sample = [s.name for s in read if s.name not in shared]
        lines.append("        const int parakin_finite = parakin_shared_finite + " + _finite_sum(sample) + " == 0.0;")
    k = 0
    for p in ev.outputs:
        size = _size(p.shape)
        for j in range(size):
            value = P.doprint(ev.results[k])
            if _guarded(ev, p):  # NaN (parakin_min may drop a NaN term) or a non-finite input: -inf
                lines.append(f"        const double parakin_r{k} = {value};")
                value = (f"(parakin_r{k} >= 0.0 && parakin_finite) ? parakin_r{k} : "
                         f"(parakin_r{k} < 0.0 ? parakin_r{k} : -INFINITY)")
            lines.append(f"        out_{p.name}[{size} * i + {j}] = {value};")
            k += 1
    lines.append("    }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _finite_sum(names) -> str:
    return " + ".join(f"({x} - {x})" for x in names) or "0.0"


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
        parts.append(c_comment_block(ev))
        parts.append(f"void {prefix}{ev.name}({', '.join(_c_params(ev))});")
        parts.append("")
    parts += ["#endif", ""]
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
            if exp.is_Rational and exp.q == 2:  # x**(3/2) = x*sqrt(x)
                p = ca.sqrt(base)
                for _ in range(abs(int(exp.p)) // 2):
                    p = p * base
                return p if exp > 0 else 1 / p
            raise TypeError(f"power {e}")
        if e.func == sp.sin:
            return ca.sin(self(e.args[0]))
        if e.func == sp.cos:
            return ca.cos(self(e.args[0]))
        if e.func == sp.asin:
            return ca.asin(self(e.args[0]))
        if e.func == sp.acos:
            return ca.acos(self(e.args[0]))
        if e.func == sp.atan2:
            return ca.atan2(self(e.args[0]), self(e.args[1]))
        if e.func == sp.Abs:
            return ca.fabs(self(e.args[0]))
        if e.func == sp.sign:
            return ca.sign(self(e.args[0]))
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
