"""Writer of ``generated/<name>/<name>_forward.c``: forward kinematics (Newton) and
forward motion as C kernels built on the batch kernels of ``<name>_kernels.c``.

The C file is compiled in one translation unit after ``<name>_kernels.c`` (the
runtime concatenates the two; the standalone library of ``parakin export-c``
``#include``s the kernels).  The batch forward kinematics iterates blocks of
``BLOCK`` samples in lockstep and, once per step, calls static copies of the
kernels (``pk_ik``, ``pk_jq``, ...: structure of arrays, only the outputs used)
on the block's samples still iterating, packed densely and padded to a
multiple of ``LANES`` with copies of the first: every sample runs through the
vector body of the loop, so a sample's result is the same in any block,
batch or chunk, and the single-sample functions (``_1``) are the batch ones
with one sample.  (gcc 12 left the sample-major loops of the Tricept's and the
Exechon's ``actuator_jacobian`` scalar -- "no vectype for stmt" at the first
load; with fewer of the strided stores it vectorizes them -- and every loop
of the Delta, which calls ``acos`` and ``atan2``: see ``MVEC_PRELUDE``.)  Each sample takes exactly its own steps;
the iteration follows :meth:`parakin.Mechanism.forward_kinematics` (the NumPy
reference) step by step:

* residual ``q(g) - q_target`` from ``inverse_kinematics``; a limb out of
  reach (``reach < 0``) makes it ``+inf`` (the step is rejected);
* step ``-J_q^+ r`` with the minimum-norm (Moore-Penrose) solution: LU with
  partial pivoting when the ``f x f`` matrix is well conditioned (pivot ratio
  above 1e-8, where LU and the SVD agree to rounding; run across the lanes,
  ``pk_lu_lanes``, the rest left to ``pk_pinv_solve``), otherwise a one-sided
  Jacobi SVD with NumPy's cutoff ``1e-15 * s_max`` (``np.linalg.pinv``), so a
  coordinate the actuators do not determine (psi of the 3-PRS at theta = 0)
  gets no step, as in NumPy; a non-finite ``J_q`` gives no step;
* backtracking: alpha = 1, 1/2, ... (30 tries), the first that reduces
  ``max |r|``; a sample without decrease stops (stalls);
* converged when ``max |r| <= tol``; then the canonical chart
  (``pose.canonical``: the flip map for a negative ``nonnegative``
  coordinate, periodic angles to (-pi, pi] like ``pi - np.mod(pi - x, 2 pi)``).

``forward_kinematics_limited`` adds the joint limits at the poses found (the
runtime's status bit 64); ``forward_motion`` evaluates the twist and the
accelerator on the block's poses, and ``forward_motion_screened`` also the
checks of :meth:`parakin.Mechanism.forward_motion` as status bits
(``SCREEN_DOC``), the poses moved by Newton's next step in the same call.
"""

from __future__ import annotations

import sympy as sp

from .emit import SHARED
from .printing import CPrinter
from .program import Evaluator

# np.linalg.pinv's default relative cutoff of singular values (rcond)
PINV_RCOND = 1e-15
# LU is used when min |u_ii| / max |u_ii| exceeds this: cond(J_q) below ~1e8, where the
# LU solution and the SVD one differ by ~cond * eps ~ 1e-8 relative in one step, which
# the next Newton iteration removes (quadratic convergence)
LU_PIVOT_RATIO = 1e-8
BACKTRACK_TRIES = 30
# samples iterated in lockstep by the batch kernel: the residual and Jacobian kernels then run
# on up to this many samples per call (vectorized, e.g. 8 doubles per AVX-512 register) instead
# of one; the still active samples are packed densely before each call
BLOCK = 32
# the lockstep kernels' sample counts are padded to a multiple of this (the widest vector of
# doubles, AVX-512; a multiple of narrower ones): every sample takes the vector path
LANES = 8

STATUS_DOC = """Status codes (out_status, one per sample):
  0  PARAKIN_OK            converged: max_i |q_i(g) - q_i| <= tol
  1  PARAKIN_NO_CONVERGENCE no pose within tol after max_iterations Newton steps, or the
                           line search found no decrease (q unreachable, g0 in another
                           assembly mode or across a singularity); out_g holds the last iterate"""


def _size(shape):
    n = 1
    for k in shape:
        n *= k
    return n


def _canonical_lines(spec, coords) -> list[str]:
    from .mechanism import PLAIN

    pose = spec.pose
    lines = []
    if pose.nonnegative is not None:
        k = coords.index(pose.nonnegative)
        syms = {c: sp.Symbol(f"gc{i}", real=True) for i, c in enumerate(coords)}
        P = CPrinter()
        lines.append(f"if (g[{k}] < 0.0) {{  /* the flip map of pose.canonical: the same pose */")
        exprs = [(coords.index(name), sp.sympify(expr.evaluate(dict(syms), PLAIN))) for name, expr in pose.flip]
        used = set().union(*(e.free_symbols for _, e in exprs))
        lines += [f"    const double gc{i} = g[{i}];" for i, c in enumerate(coords) if syms[c] in used]
        lines += [f"    g[{i}] = {P.doprint(e)};" for i, e in exprs]
        lines.append("}")
    for name in pose.periodic:
        k = coords.index(name)
        lines.append(f"g[{k}] = M_PI - pk_mod_2pi(M_PI - g[{k}]);  /* (-pi, pi] */")
    return lines


HELPERS = r"""
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* np.mod(x, 2 pi) (Python's floor modulo, sign of the divisor), as NumPy computes it */
static inline double pk_mod_2pi(double x)
{
    const double b = 2.0 * M_PI;
    double m = fmod(x, b);
    if (m != 0.0) {
        if (m < 0.0) m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}


/* max_i |r_i| with NaN propagating (as np.max) */
static inline double pk_maxabs(const double *r, int m)
{
    double e = fabs(r[0]);
    for (int i = 1; i < m; ++i) {
        const double a = fabs(r[i]);
        if (a > e || a != a) e = a;
    }
    return e;
}

/* x = A^+ b for A (M x N, row major): LU with partial pivoting when M == N and the
   pivots are well conditioned, else the one-sided Jacobi SVD with pinv's cutoff. */
static void pk_pinv_solve(const double *A, const double *b, double *x)
{
    if (PK_M == PK_N) {
        double L[PK_M * PK_N], y[PK_M];
        int ok = 1;
        for (int i = 0; i < PK_M * PK_N; ++i) L[i] = A[i];
        for (int i = 0; i < PK_M; ++i) y[i] = b[i];
        double umax = 0.0, umin = HUGE_VAL;
        for (int k = 0; k < PK_N; ++k) {
            int p = k;
            for (int i = k + 1; i < PK_N; ++i)
                if (fabs(L[i * PK_N + k]) > fabs(L[p * PK_N + k])) p = i;
            if (p != k) {
                for (int j = 0; j < PK_N; ++j) {
                    const double t = L[k * PK_N + j]; L[k * PK_N + j] = L[p * PK_N + j]; L[p * PK_N + j] = t;
                }
                const double t = y[k]; y[k] = y[p]; y[p] = t;
            }
            const double piv = L[k * PK_N + k];
            if (fabs(piv) > umax) umax = fabs(piv);
            if (fabs(piv) < umin) umin = fabs(piv);
            if (!(fabs(piv) > 0.0)) { ok = 0; break; }
            for (int i = k + 1; i < PK_N; ++i) {
                const double l = L[i * PK_N + k] / piv;
                for (int j = k + 1; j < PK_N; ++j) L[i * PK_N + j] -= l * L[k * PK_N + j];
                y[i] -= l * y[k];
            }
        }
        if (ok && umin > PK_LU_PIVOT_RATIO * umax) {
            for (int k = PK_N - 1; k >= 0; --k) {
                double s = y[k];
                for (int j = k + 1; j < PK_N; ++j) s -= L[k * PK_N + j] * x[j];
                x[k] = s / L[k * PK_N + k];
            }
            return;
        }
    }
    /* one-sided Jacobi: rotate the columns of U = A V until orthogonal; then
       A = U' S V^T with column norms S, and A^+ b = sum_j V_j (U_j . b) / s_j^2 */
    double U[PK_M * PK_N], V[PK_N * PK_N];
    for (int i = 0; i < PK_M * PK_N; ++i) U[i] = A[i];
    for (int i = 0; i < PK_N * PK_N; ++i) V[i] = (i % (PK_N + 1)) == 0 ? 1.0 : 0.0;
    for (int sweep = 0; sweep < 60; ++sweep) {
        int rotated = 0;
        for (int p = 0; p < PK_N - 1; ++p) {
            for (int q = p + 1; q < PK_N; ++q) {
                double a = 0.0, bb = 0.0, c = 0.0;
                for (int i = 0; i < PK_M; ++i) {
                    a += U[i * PK_N + p] * U[i * PK_N + p];
                    bb += U[i * PK_N + q] * U[i * PK_N + q];
                    c += U[i * PK_N + p] * U[i * PK_N + q];
                }
                /* orthogonal to rounding (eps; a smaller bound, which rounding noise of the
                   rotations, FMA-contracted or not, may never meet, runs all 60 sweeps) */
                if (!(fabs(c) > 2.220446049250313e-16 * sqrt(a * bb))) continue;
                rotated = 1;
                const double zeta = (bb - a) / (2.0 * c);
                const double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                const double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (int i = 0; i < PK_M; ++i) {
                    const double up = U[i * PK_N + p], uq = U[i * PK_N + q];
                    U[i * PK_N + p] = cs * up - sn * uq;
                    U[i * PK_N + q] = sn * up + cs * uq;
                }
                for (int i = 0; i < PK_N; ++i) {
                    const double vp = V[i * PK_N + p], vq = V[i * PK_N + q];
                    V[i * PK_N + p] = cs * vp - sn * vq;
                    V[i * PK_N + q] = sn * vp + cs * vq;
                }
            }
        }
        if (!rotated) break;
    }
    double s2[PK_N], smax = 0.0;
    for (int j = 0; j < PK_N; ++j) {
        double s = 0.0;
        for (int i = 0; i < PK_M; ++i) s += U[i * PK_N + j] * U[i * PK_N + j];
        s2[j] = s;
        if (sqrt(s) > smax) smax = sqrt(s);
    }
    for (int j = 0; j < PK_N; ++j) x[j] = 0.0;
    for (int j = 0; j < PK_N; ++j) {
        if (!(sqrt(s2[j]) > PK_PINV_RCOND * smax)) continue;
        double d = 0.0;
        for (int i = 0; i < PK_M; ++i) d += U[i * PK_N + j] * b[i];
        d /= s2[j];
        for (int i = 0; i < PK_N; ++i) x[i] += V[i * PK_N + j] * d;
    }
}
"""


def _lu_lanes(f: int, ng: int) -> str:
    """``pk_lu_lanes``: x = J_q^-1 r on m lanes at once, unrolled (square J_q only).

    LU with partial pivoting, as the first branch of ``pk_pinv_solve``, written straight-line
    with selects (a row is swapped into the pivot position as soon as it is larger, which
    yields the same pivot as the search) so that the lanes run as one vector loop.  A lane is
    taken (``take[j] = 1``) when its entries are finite and its pivots pass
    ``pk_pinv_solve``'s ratio; the others are left to ``pk_pinv_solve`` (the SVD, zero steps)."""
    head = ["/* x = J_q^-1 b on m lanes (structure of arrays, PK_BLOCK apart; m a multiple of PK_LANES); see",
            "   derive/newton_c.py::_lu_lanes.  take[j] = 1 where the lane's LU is taken. */",
            "static void pk_lu_lanes(const int m, const double *restrict A, const double *restrict b, "
            "double *restrict x, double *restrict take)\n{"]
    if f != ng:
        return "\n".join(head + ["    (void)A; (void)b; (void)x;",
                                  "    for (int j = 0; j < m; ++j) take[j] = 0.0;", "}", ""])
    n = ng
    L = ["    for (int j = 0; j < m; ++j) {"]
    for r in range(n):
        L.append(f"        double y{r} = b[{r} * PK_BLOCK + j];")
        L += [f"        double L{r}_{c} = A[{r * n + c} * PK_BLOCK + j];" for c in range(n)]
    terms = [f"y{r} - y{r}" for r in range(n)] + [f"L{r}_{c} - L{r}_{c}" for r in range(n) for c in range(n)]
    L.append(f"        const double finite = {' + '.join(terms)};  /* NaN unless every entry is finite */")
    L.append("        double umax = 0.0, umin = HUGE_VAL;")
    for k in range(n):
        for i in range(k + 1, n):
            L.append("        {")
            L.append(f"            const int s = fabs(L{i}_{k}) > fabs(L{k}_{k});")
            for c in [*range(n), None]:
                u, w = (f"L{k}_{c}", f"L{i}_{c}") if c is not None else (f"y{k}", f"y{i}")
                L.append(f"            {{ const double u = {u}, w = {w}; {u} = s ? w : u; {w} = s ? u : w; }}")
            L.append("        }")
        L.append(f"        {{ const double a = fabs(L{k}_{k}); umax = a > umax ? a : umax; umin = a < umin ? a : umin; }}")
        for i in range(k + 1, n):
            L.append(f"        {{ const double l = L{i}_{k} / L{k}_{k};")
            L += [f"          L{i}_{c} -= l * L{k}_{c};" for c in range(k + 1, n)]
            L.append(f"          y{i} -= l * y{k}; }}")
    for k in reversed(range(n)):
        expr = f"y{k}" + "".join(f" - L{k}_{c} * x{c}" for c in range(k + 1, n))
        L.append(f"        const double x{k} = ({expr}) / L{k}_{k};")
    L += [f"        x[{k} * PK_BLOCK + j] = x{k};" for k in range(n)]
    L.append("        take[j] = (finite == 0.0 && umin > 0.0 && umin > PK_LU_PIVOT_RATIO * umax) ? 1.0 : 0.0;")
    L += ["    }", "}", ""]
    return "\n".join(head + L)


def _soa_kernel(ev: Evaluator, fname: str, keep: list[str], lanes_doc: str, stride: str = "PK_BLOCK") -> str:
    """A static copy of kernel ``ev`` for the lockstep blocks: structure of arrays (entry k of
    sample j at ``x[k * PK_BLOCK + j]``, unit stride, so that every load and store is a vector
    one) and only the outputs ``keep`` (the others' statements are left out).

    The callers pad the count ``m`` to a multiple of ``PK_LANES`` (copies of a real sample), so
    that every sample goes through the vector body, whatever its place in the block: a sample's
    result does not depend on the other samples of its block, its batch or its chunk."""
    P = CPrinter()
    outs = [p for p in ev.outputs if p.name in keep]
    results, k = [], 0
    for p in ev.outputs:
        size = _size(p.shape)
        if p.name in keep:
            results.append((p, ev.results[k:k + size]))
        k += size
    # the statements the kept results need (the assignments are in dependency order)
    need = set().union(*(sp.sympify(e).free_symbols for _, rs in results for e in rs))
    body = []
    for sym, expr in reversed(ev.assignments):
        if sym in need:
            body.append((sym, expr))
            need |= expr.free_symbols
    body.reverse()
    params = ["const int m"] + [f"const double *restrict {p.name}" for p in ev.inputs] + [
        f"double *restrict out_{p.name}" for p in outs]
    L = [f"/* {ev.name} ({', '.join(p.name for p in outs)}) on m samples, {lanes_doc} */",
         f"static void {fname}({', '.join(params)})", "{"]
    for p in ev.inputs:
        if not need.intersection(p.entries):
            L.append(f"    (void){p.name};")
    for p in ev.inputs:
        if p.name in SHARED:
            L += [f"    const double {s.name} = {p.name}[{k}];" for k, s in enumerate(p.entries) if s in need]
    L.append("    for (int j = 0; j < m; ++j) {")
    for p in ev.inputs:
        if p.name not in SHARED:
            L += [f"        const double {s.name} = {p.name}[{k} * {stride} + j];"
                  for k, s in enumerate(p.entries) if s in need]
    L += [f"        const double {sym.name} = {P.doprint(expr)};" for sym, expr in body]
    for p, rs in results:
        L += [f"        out_{p.name}[{k} * {stride} + j] = {P.doprint(e)};" for k, e in enumerate(rs)]
    L += ["    }", "}", ""]
    return "\n".join(L)


# Vector variants of libm functions the kernels call beyond sin and cos (the kernels' prelude):
# glibc's libmvec has them from 2.35.  Without them gcc leaves a loop calling acos or atan2
# (the Delta's inverse kinematics) scalar.  Declared in the forward file only: they apply to the
# lockstep blocks' copies of the kernels (and, gcc merging the declarations, to the kernels in
# the same translation unit), whose results Newton's convergence test checks anyway.
MVEC_PRELUDE = """\
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__) && !defined(__FAST_MATH__)
#if __GLIBC_PREREQ(2, 35)
__attribute__((__simd__("notinbranch"))) double acos(double);
__attribute__((__simd__("notinbranch"))) double asin(double);
__attribute__((__simd__("notinbranch"))) double atan(double);
__attribute__((__simd__("notinbranch"))) double atan2(double, double);
__attribute__((__simd__("notinbranch"))) double hypot(double, double);
#endif
#endif
"""

SCREEN_DOC = """Screen bits of forward_motion_screened (out_status; 0: every check below passed):
  1    no convergence (as PARAKIN_NO_CONVERGENCE)
  2    twist or accelerator at a singularity: a reach measure < 0, or min_transmission or
       pivot_ratio <= singularity_tol (params[0])
  8    a non-finite twist, accelerator or diagnostic
  16   min_transmission or pivot_ratio below the accuracy screen (params[1]), or |twist|^2
       below params[2] / |accelerator|^2 below params[3]: the runtime's accuracy estimate
       would look at the sample
  64   beyond a joint limit (limit_check's margin < 0 or NaN; limits != NULL)
  128  the pose is determined by q too loosely: Newton's next step dg = -J_q^+ r (r widened
       by 64 eps |q| per entry) moves g, twist or accelerator by more than
       (params[4] |y| + params[5]) / 3 (the runtime's factor 2, and 1.5 for the rounding of r),
       or bit 2, 8 or 16 at g + dg"""


def forward_source(spec, evaluators, header: str, prefix: str) -> str:
    """C source of ``{prefix}forward_kinematics`` and ``{prefix}forward_motion`` (to be compiled
    in one translation unit after the kernels it calls)."""
    evs = {ev.name: ev for ev in evaluators}
    ik, jq = evs["inverse_kinematics"], evs["actuator_jacobian"]
    fv, fa = evs["forward_velocity"], evs["forward_accelerator"]
    lim = evs.get("limit_check")
    coords = [s for s in spec.pose.coordinates]
    coords = [c if isinstance(c, str) else c.name for c in coords]
    ng = len(coords)
    f = dict((p.name, _size(p.shape)) for p in ik.outputs)["q"]
    has_reach = any(p.name == "reach" for p in ik.outputs)
    soa = "structure of arrays (PK_BLOCK apart), m a multiple of PK_LANES"
    P = [header, "#include <math.h>", "", MVEC_PRELUDE,
         f"#define PK_M {f}  /* actuators f: rows of J_q */", f"#define PK_N {ng}  /* pose coordinates n_g */",
         f"#define PK_PINV_RCOND {PINV_RCOND!r}", f"#define PK_LU_PIVOT_RATIO {LU_PIVOT_RATIO!r}",
         f"#define PK_BLOCK {BLOCK}", "#define PK_MBLOCK (2 * PK_BLOCK)  /* lanes of the motion kernels */",
         f"#define PK_LANES {LANES}", HELPERS,
         _lu_lanes(f, ng),
         _soa_kernel(ik, "pk_ik", ["q"] + (["reach"] if has_reach else []), soa),
         _soa_kernel(jq, "pk_jq", ["J_q"], soa),
         _soa_kernel(fv, "pk_fv", [p.name for p in fv.outputs], soa.replace("PK_BLOCK", "PK_MBLOCK"), "PK_MBLOCK"),
         _soa_kernel(fa, "pk_fa", [p.name for p in fa.outputs], soa.replace("PK_BLOCK", "PK_MBLOCK"), "PK_MBLOCK")]
    if lim is not None:
        P.append(_soa_kernel(lim, "pk_lim", ["min_limit_margin"], soa))
    canon = _canonical_lines(spec, coords)
    P.append(_block(f, ng, has_reach, canon))
    P.append(_fk_comment(prefix, f, ng, coords))
    P.append(f"int {prefix}forward_kinematics_1(const double *restrict q, const double *restrict g0, "
             "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
             "double *restrict out_residual)\n{")
    P += ["    int status;",
          "    pk_fk_block(1, q, g0, geometry, tol, max_iterations, out_g, out_residual, &status);",
          "    return status;", "}", ""]
    P.append(f"/* The batch form of {prefix}forward_kinematics_1: n samples, sample major\n"
             f"   (q[n][{f}], g0[n][{ng}], out_g[n][{ng}], out_residual[n], out_status[n]); returns the\n"
             "   number of samples that did not converge.  Blocks of PK_BLOCK samples iterate in lockstep\n"
             "   (pk_fk_block); a sample's result is that of forward_kinematics_1, bit for bit. */")
    P.append(f"long {prefix}forward_kinematics(const long n, const double *restrict q, const double *restrict g0, "
             "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
             "double *restrict out_residual, int *restrict out_status)\n{")
    P += ["    long failed = 0;",
          "    for (long i = 0; i < n; i += PK_BLOCK) {",
          "        const int m = n - i < PK_BLOCK ? (int)(n - i) : PK_BLOCK;",
          f"        failed += pk_fk_block(m, q + {f} * i, g0 + {ng} * i, geometry, tol, max_iterations, "
          f"out_g + {ng} * i, out_residual + i, out_status + i);",
          "    }",
          "    return failed;",
          "}\n"]
    P.append(_limited(prefix, lim, f, ng))
    P.append(_motion(prefix, fv, fa, lim, f, ng, has_reach))
    return "\n".join(P)


def _limited(prefix, lim, f, ng) -> str:
    """``forward_kinematics_limited``: the batch forward kinematics, and the joint limits at the
    poses found (status bit 64, as the runtime's status), in the same blocks."""
    L = [f"/* {prefix}forward_kinematics, and where a sample converged the joint limits at its pose:",
         "   out_status 64 where a limit is crossed (limit_check's margin < 0 or NaN; limits: its",
         "   vector, or NULL for none).  Returns the number of samples with a status (the runtime's",
         "   batch entry point: parakin.runtime.c_forward). */",
         f"long {prefix}forward_kinematics_limited(const long n, const double *restrict q, const double *restrict g0, "
         "const double *restrict geometry, const double *restrict limits, double tol, long max_iterations, "
         "double *restrict out_g, double *restrict out_residual, int *restrict out_status)\n{",
         "    long bad = 0;",
         "    for (long i = 0; i < n; i += PK_BLOCK) {",
         "        const int m = n - i < PK_BLOCK ? (int)(n - i) : PK_BLOCK;",
         f"        bad += pk_fk_block(m, q + {f} * i, g0 + {ng} * i, geometry, tol, max_iterations, out_g + {ng} * i, "
         "out_residual + i, out_status + i);"]
    if lim is not None:
        L += ["        if (limits) {",
              f"            double pg[PK_BLOCK * {ng}], mlm[PK_BLOCK];",
              "            for (int j = 0; j < m; ++j)",
              f"                for (int k = 0; k < {ng}; ++k) pg[k * PK_BLOCK + j] = out_g[{ng} * (i + j) + k];",
              f"            pk_lim(pk_pad(m, pg, {ng}, PK_BLOCK), pg, limits, geometry, mlm);",
              "            for (int j = 0; j < m; ++j)",
              "                if (out_status[i + j] == 0 && !(mlm[j] >= 0.0)) { out_status[i + j] = 64; ++bad; }",
              "        }"]
    else:
        L.append("        (void)limits;")
    L += ["    }", "    return bad;", "}", ""]
    return "\n".join(L)


def _block(f, ng, has_reach, canon) -> str:
    """``pk_fk_block``: Newton's iteration for up to PK_BLOCK samples at once.

    Per sample exactly the steps of the NumPy reference (same step, the same backtracking
    sequence, the same stopping rules); the samples still iterating (or still backtracking)
    are packed densely (``idx``, structure of arrays ``pg``, padded to whole vectors) and the
    kernels called once on all of them."""
    ir_decl = f", ir[PK_BLOCK * {f}]" if has_reach else ""
    L = ["/* pad the packed poses pg (cnt of them) to whole vectors with copies of the first: the",
         "   vector body then computes every sample (see pk_ik) */",
         "static int pk_pad(const int cnt, double *pg, const int rows, const int stride)\n{",
         "    const int m = (cnt + PK_LANES - 1) / PK_LANES * PK_LANES;",
         "    for (int k = 0; k < rows; ++k)",
         "        for (int a = cnt; a < m; ++a) pg[k * stride + a] = pg[k * stride];",
         "    return m;", "}", "",
         "/* residuals of the cnt packed poses pg against the targets of samples idx: r (cnt x PK_M) */",
         "static void pk_residual_packed(const int cnt, double *pg, const int *idx, const double *geometry, "
         "const double *q, double *r)\n{",
         f"    double iq[PK_BLOCK * {f}]{ir_decl};",
         f"    pk_ik(pk_pad(cnt, pg, {ng}, PK_BLOCK), pg, geometry, iq{', ir' if has_reach else ''});",
         "    for (int j = 0; j < cnt; ++j) {",
         f"        for (int i = 0; i < {f}; ++i) r[{f} * j + i] = iq[i * PK_BLOCK + j] - q[{f} * idx[j] + i];"]
    if has_reach:
        L += [f"        for (int i = 0; i < {f}; ++i)",
              f"            if (ir[i * PK_BLOCK + j] < 0.0) {{ for (int k = 0; k < {f}; ++k) "
              f"r[{f} * j + k] = HUGE_VAL; break; }}"]
    L += ["    }", "}", ""]
    L += ["static long pk_fk_block(const int m, const double *restrict q, const double *restrict g0, "
          "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
          "double *restrict out_residual, int *restrict out_status)\n{"]
    body = [f"double gb[PK_BLOCK * {ng}], r[PK_BLOCK * {f}], err[PK_BLOCK];",
            f"double pg[PK_BLOCK * {ng}], pr[PK_BLOCK * {f}], step[PK_BLOCK * {ng}], alpha[PK_BLOCK];",
            f"double J[PK_BLOCK * {f * ng}], px[PK_BLOCK * {ng}], take[PK_BLOCK];",
            "/* (initialized: gcc cannot tell that only the first m entries are read) */",
            "int active[PK_BLOCK], idx[PK_BLOCK] = {0}, pidx[PK_BLOCK] = {0}, pending[PK_BLOCK], ok[PK_BLOCK];",
            f"for (int k = 0; k < m * {ng}; ++k) gb[k] = g0[k];",
            "for (int j = 0; j < m; ++j) {",
            "    idx[j] = j;",
            f"    for (int k = 0; k < {ng}; ++k) pg[k * PK_BLOCK + j] = g0[{ng} * j + k];",
            "}",
            "pk_residual_packed(m, pg, idx, geometry, q, r);",
            "int na = 0;",
            f"for (int j = 0; j < m; ++j) {{ err[j] = pk_maxabs(r + {f} * j, {f}); active[j] = err[j] > tol; "
            "na += active[j]; }",
            "for (long it = 0; it < max_iterations && na; ++it) {",
            "    /* the Jacobian at the active samples, packed */",
            "    na = 0;",
            "    for (int j = 0; j < m; ++j)",
            "        if (active[j]) {",
            f"            for (int k = 0; k < {ng}; ++k) pg[k * PK_BLOCK + na] = gb[{ng} * j + k];",
            "            idx[na++] = j;",
            "        }",
            f"    const int mp = pk_pad(na, pg, {ng}, PK_BLOCK);",
            "    pk_jq(mp, pg, geometry, J);",
            "    /* the steps: LU on all lanes at once, pk_pinv_solve where a lane's LU is not taken */",
            "    for (int a = 0; a < mp; ++a) {",
            "        const int j = idx[a < na ? a : 0];",
            f"        for (int k = 0; k < {f}; ++k) pr[k * PK_BLOCK + a] = isfinite(r[{f} * j + k]) ? r[{f} * j + k] : 0.0;",
            "    }",
            "    pk_lu_lanes(mp, J, pr, px, take);",
            "    for (int a = 0; a < na; ++a) {",
            "        const int j = idx[a];",
            "        if (take[a] != 0.0) {",
            f"            for (int k = 0; k < {ng}; ++k) step[{ng} * j + k] = px[k * PK_BLOCK + a];",
            "        } else {",
            f"            double Jq[{f * ng}], rr[{f}];",
            "            int finite = 1;",
            f"            for (int k = 0; k < {f * ng}; ++k) {{ Jq[k] = J[k * PK_BLOCK + a]; if (!isfinite(Jq[k])) finite = 0; }}",
            f"            if (!finite) for (int k = 0; k < {f * ng}; ++k) Jq[k] = 0.0;",
            f"            for (int k = 0; k < {f}; ++k) rr[k] = pr[k * PK_BLOCK + a];",
            f"            pk_pinv_solve(Jq, rr, step + {ng} * j);",
            "        }",
            "        int nonzero = 0;",
            f"        for (int k = 0; k < {ng}; ++k) {{ step[{ng} * j + k] = -step[{ng} * j + k]; "
            f"if (step[{ng} * j + k] != 0.0) nonzero = 1; }}",
            "        alpha[j] = 1.0;",
            "        ok[j] = 0;",
            f"        /* a zero step reproduces r0 exactly: no decrease, as NumPy finds after {BACKTRACK_TRIES} tries */",
            "        pending[j] = nonzero;",
            "    }",
            f"    for (int t = 0; t < {BACKTRACK_TRIES}; ++t) {{",
            "        int np_ = 0;",
            "        for (int a = 0; a < na; ++a) {",
            "            const int j = idx[a];",
            "            if (!pending[j]) continue;",
            f"            for (int k = 0; k < {ng}; ++k) pg[k * PK_BLOCK + np_] = gb[{ng} * j + k] + alpha[j] * step[{ng} * j + k];",
            "            pidx[np_++] = j;",
            "        }",
            "        if (!np_) break;",
            "        pk_residual_packed(np_, pg, pidx, geometry, q, pr);",
            "        for (int b = 0; b < np_; ++b) {",
            "            const int j = pidx[b];",
            f"            const double e_new = pk_maxabs(pr + {f} * b, {f});",
            "            if (e_new < err[j]) {  /* the first alpha that reduces max |r| */",
            "                ok[j] = 1;",
            "                pending[j] = 0;",
            f"                for (int k = 0; k < {ng}; ++k) gb[{ng} * j + k] = pg[k * PK_BLOCK + b];",
            f"                for (int k = 0; k < {f}; ++k) r[{f} * j + k] = pr[{f} * b + k];",
            "                err[j] = e_new;",
            "            } else {",
            "                alpha[j] = alpha[j] / 2;",
            "            }",
            "        }",
            "    }",
            "    na = 0;",
            "    for (int j = 0; j < m; ++j) {",
            "        if (!active[j]) continue;",
            "        active[j] = ok[j] && err[j] > tol;",
            "        na += active[j];",
            "    }",
            "}",
            "long failed = 0;",
            "for (int j = 0; j < m; ++j) {",
            f"    double *g = gb + {ng} * j;",
            "    const int status = err[j] <= tol ? 0 : 1;",
            "    if (status == 0) {  /* the canonical chart (pose.canonical) */",
            *["        " + ln for ln in canon],
            "    }",
            f"    for (int k = 0; k < {ng}; ++k) out_g[{ng} * j + k] = g[k];",
            "    out_residual[j] = err[j];",
            "    out_status[j] = status;",
            "    failed += status != 0;",
            "}",
            "return failed;"]
    L += ["    " + ln for ln in body]
    L += ["}", ""]
    return "\n".join(L)


def _fk_comment(prefix, f, ng, coords) -> str:
    lines = [f"Forward kinematics of one sample: the pose g ({', '.join(coords)}) with inverse_kinematics(g) = q,",
             "by Newton's method from g0 (see the file's head comment; the same steps as the NumPy",
             "path Mechanism.forward_kinematics).",
             f"  q             in   double[{f}]   actuator displacements [m or rad]",
             f"  g0            in   double[{ng}]   initial guess, in the wanted assembly mode",
             "  geometry      in   the geometry vector (as the kernels)",
             "  tol           in   convergence bound on max_i |q_i(g) - q_i| [actuator units]",
             "  max_iterations in  Newton iterations at most",
             f"  out_g         out  double[{ng}]   the pose, canonical chart if converged",
             "  out_residual  out  double[1]    max_i |q_i(g) - q_i| at out_g",
             "Returns the status code.", *STATUS_DOC.splitlines()]
    return "/* " + "\n   ".join(lines) + " */"


def _ports_of(ev: Evaluator):
    return [(p.name, _size(p.shape)) for p in ev.outputs]


def _screen_lines(ev: Evaluator, buf: str, lane: str, thr: str, bits: str) -> list[str]:
    """C lines OR-ing the screen bits of one sample's outputs of ``ev`` (in the SoA buffers
    ``{buf}_<port>``) into ``{bits}``: what the runtime's per-sample status (parakin.runtime.c_status)
    tests for that evaluator, with ``{thr}`` the squared output threshold."""
    L = []
    for name, size in _ports_of(ev):
        x = f"{buf}_{name}"
        if name in ("reach", "min_reach"):
            L.append(f"for (int k = 0; k < {size}; ++k) {bits} |= ({x}[k * PK_MBLOCK + {lane}] >= 0.0) ? 0u : 2u;")
        elif name in ("min_transmission", "pivot_ratio"):
            L.append(f"{{ const double mm = {x}[{lane}]; {bits} |= (mm > params[0]) ? 0u : 2u; "
                     f"{bits} |= (mm == mm) ? 0u : 8u; if (!(mm >= params[1])) {bits} |= 16u; }}")
        else:
            L.append(f"{{ double ss = 0.0; for (int k = 0; k < {size}; ++k) {{ const double y = {x}[k * PK_MBLOCK + {lane}]; "
                     f"{bits} |= (y - y == 0.0) ? 0u : 8u; ss += y * y; }} if (!(ss >= {thr})) {bits} |= 16u; }}")
    return L


def _motion(prefix, fv, fa, lim, f, ng, has_reach) -> str:
    """forward_motion: Newton in lockstep blocks, then forward_velocity and forward_accelerator
    on the block's poses; and the screened form the runtime calls (the checks of
    Mechanism.forward_motion's separate calls, as status bits)."""
    tw = fv.outputs[0].name
    ac = fa.outputs[0].name
    fv_outs = ", ".join(f"fv_{n}" for n, _ in _ports_of(fv))
    fa_outs = ", ".join(f"fa_{n}" for n, _ in _ports_of(fa))
    decl = [f"double fv_{n}[PK_MBLOCK * {s}];" for n, s in _ports_of(fv)] + [
        f"double fa_{n}[PK_MBLOCK * {s}];" for n, s in _ports_of(fa)]
    reach = ", ir" if has_reach else ""
    ir_decl = f", ir[PK_BLOCK * {f}]" if has_reach else ""
    L = ["/* The motion of a block: Newton (pk_fk_block), then twist and accelerator at the poses found;",
         "   with params != NULL also the screen bits (SCREEN_DOC, at forward_motion_screened) and the",
         "   ordinary acceleration (out_acc).  The motion kernels' lanes: [0, m) the poses found, and",
         "   with params [m, 2m) the same poses moved by Newton's next step dg (one call for both). */",
         "static long pk_fm_block(const int m, const double *restrict q, const double *restrict q_a_dot, "
         "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
         "const double *restrict limits, const double *restrict params, double tol, long max_iterations, "
         "double *restrict out_g, double *restrict out_twist, double *restrict out_accel, double *restrict out_acc, "
         "double *restrict out_residual, int *restrict out_status)\n{",
         "    long failed = pk_fk_block(m, q, g0, geometry, tol, max_iterations, out_g, out_residual, out_status);",
         f"    double pg[PK_MBLOCK * {ng}], pqd[PK_MBLOCK * {f}], pqdd[PK_MBLOCK * {f}], dg[PK_BLOCK * {ng}];",
         *["    " + d for d in decl],
         "    unsigned bits[PK_BLOCK];",
         "    for (int j = 0; j < m; ++j) {",
         f"        for (int k = 0; k < {ng}; ++k) pg[k * PK_MBLOCK + j] = out_g[{ng} * j + k];",
         f"        for (int k = 0; k < {f}; ++k) {{ pqd[k * PK_MBLOCK + j] = q_a_dot[{f} * j + k]; "
         f"pqdd[k * PK_MBLOCK + j] = q_a_ddot[{f} * j + k]; }}",
         "        bits[j] = out_status[j] ? 1u : 0u;",
         "    }",
         "    int lanes = m;",
         "    if (params) {",
         "        /* Newton's next step at the pose (forward_kinematics._pose_error), and the limits there */",
         f"        double pk[PK_BLOCK * {ng}], iq[PK_BLOCK * {f}]{ir_decl}, "
         f"J[PK_BLOCK * {f * ng}];",
         "        for (int j = 0; j < m; ++j)",
         f"            for (int k = 0; k < {ng}; ++k) pk[k * PK_BLOCK + j] = out_g[{ng} * j + k];",
         f"        const int mp = pk_pad(m, pk, {ng}, PK_BLOCK);",
         f"        pk_ik(mp, pk, geometry, iq{reach});",
         "        pk_jq(mp, pk, geometry, J);",
         "        for (int j = 0; j < m; ++j) {",
         f"            double Jq[{f * ng}], rr[{f}], x[{ng}];",
         "            int finite = 1;",
         f"            for (int k = 0; k < {f * ng}; ++k) {{ Jq[k] = J[k * PK_BLOCK + j]; if (!isfinite(Jq[k])) finite = 0; }}",
         f"            for (int k = 0; k < {f}; ++k) {{",
         f"                const double qk = iq[k * PK_BLOCK + j], rk = qk - q[{f} * j + k];",
         "                /* widened by rounding: another evaluation of q(g) differs by a few eps |q| */",
         "                rr[k] = rk + copysign(64.0 * 2.220446049250313e-16 * (fabs(qk) > 1.0 ? fabs(qk) : 1.0), rk);",
         "            }",
         "            if (finite) pk_pinv_solve(Jq, rr, x);",
         f"            for (int k = 0; k < {ng}; ++k) {{",
         "                dg[k * PK_BLOCK + j] = finite ? -x[k] : HUGE_VAL;",
         "                pg[k * PK_MBLOCK + m + j] = pk[k * PK_BLOCK + j] + (finite ? -x[k] : 0.0);",
         "            }",
         f"            for (int k = 0; k < {f}; ++k) {{ pqd[k * PK_MBLOCK + m + j] = pqd[k * PK_MBLOCK + j]; "
         "pqdd[k * PK_MBLOCK + m + j] = pqdd[k * PK_MBLOCK + j]; }",
         "        }",
         "        lanes = 2 * m;"]
    if lim is not None:
        L += ["        if (limits) {",
              "            double mlm[PK_BLOCK];",
              "            pk_lim(mp, pk, limits, geometry, mlm);",
              "            for (int j = 0; j < m; ++j) bits[j] |= (mlm[j] >= 0.0) ? 0u : 64u;",
              "        }"]
    else:
        L.append("        (void)limits;")
    L += ["    }",
          f"    const int lp = pk_pad(lanes, pg, {ng}, PK_MBLOCK);",
          f"    pk_pad(lanes, pqd, {f}, PK_MBLOCK);",
          f"    pk_pad(lanes, pqdd, {f}, PK_MBLOCK);",
          f"    pk_fv(lp, pg, pqd, geometry, {fv_outs});",
          f"    pk_fa(lp, pg, pqd, pqdd, geometry, {fa_outs});",
          "    for (int j = 0; j < m; ++j)",
          f"        for (int k = 0; k < 6; ++k) {{ out_twist[6 * j + k] = fv_{tw}[k * PK_MBLOCK + j]; "
          f"out_accel[6 * j + k] = fa_{ac}[k * PK_MBLOCK + j]; }}",
          "    if (!params) return failed;",
          "    /* the ordinary acceleration (A_v + w x v; A_w), as parakin.results.ordinary_acceleration */",
          "    for (int j = 0; j < m; ++j) {",
          "        const double *t = out_twist + 6 * j, *A = out_accel + 6 * j;",
          "        double *o = out_acc + 6 * j;",
          "        o[0] = A[0] + (t[4] * t[2] - t[5] * t[1]);",
          "        o[1] = A[1] + (t[5] * t[0] - t[3] * t[2]);",
          "        o[2] = A[2] + (t[3] * t[1] - t[4] * t[0]);",
          "        o[3] = A[3]; o[4] = A[4]; o[5] = A[5];",
          "    }",
          "    long bad = 0;",
          "    for (int j = 0; j < m; ++j) {",
          "        unsigned s = bits[j], s2 = 0;",
          "        const int j2 = m + j;",
          *["        " + ln for ln in _screen_lines(fv, "fv", "j", "params[2]", "s")],
          *["        " + ln for ln in _screen_lines(fa, "fa", "j", "params[3]", "s")],
          *["        " + ln for ln in _screen_lines(fv, "fv", "j2", "params[2]", "s2")],
          *["        " + ln for ln in _screen_lines(fa, "fa", "j2", "params[3]", "s2")],
          "        /* the changes, with the runtime's factor 2 and a margin of 1.5 for the rounding of r: 3 */",
          "        double eg = 0.0, ng_ = 0.0, et = 0.0, nt = 0.0, ea = 0.0, na_ = 0.0;",
          f"        for (int k = 0; k < {ng}; ++k) {{ const double d = dg[k * PK_BLOCK + j], y = pg[k * PK_MBLOCK + j]; "
          "eg += d * d; ng_ += y * y; }",
          "        for (int k = 0; k < 6; ++k) {",
          f"            const double t = fv_{tw}[k * PK_MBLOCK + j], t2 = fv_{tw}[k * PK_MBLOCK + j2];",
          f"            const double a = fa_{ac}[k * PK_MBLOCK + j], a2 = fa_{ac}[k * PK_MBLOCK + j2];",
          "            et += (t2 - t) * (t2 - t); nt += t * t; ea += (a2 - a) * (a2 - a); na_ += a * a;",
          "        }",
          "        if (!(3.0 * sqrt(eg) <= params[4] * sqrt(ng_) + params[5])) s2 |= 1u;",
          "        if (!(3.0 * sqrt(et) <= params[4] * sqrt(nt) + params[5])) s2 |= 1u;",
          "        if (!(3.0 * sqrt(ea) <= params[4] * sqrt(na_) + params[5])) s2 |= 1u;",
          "        if (s2) s |= 128u;",
          "        out_status[j] = (int)s;",
          "        bad += s != 0;",
          "    }",
          "    return bad;",
          "}", ""]
    L += ["/* Forward motion of one sample: pose, twist and acceleration of the platform from the",
          "   actuator positions, rates and accelerations (forward kinematics, then forward_velocity and",
          f"   forward_accelerator at the pose found): out_g[{ng}], out_twist[6] = (v, w) of the",
          "   platform point [m/s, rad/s], out_accel[6] = its accelerator [m/s^2, rad/s^2].  Returns the",
          "   status code of forward kinematics (twist and acceleration are computed at out_g anyway). */",
          f"int {prefix}forward_motion_1(const double *restrict q, const double *restrict q_a_dot, "
          "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
          "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
          "double *restrict out_accel, double *restrict out_residual)\n{",
          "    int status;",
          "    pk_fm_block(1, q, q_a_dot, q_a_ddot, g0, geometry, 0, 0, tol, max_iterations, out_g, out_twist, "
          "out_accel, 0, out_residual, &status);",
          "    return status;", "}", "",
          f"/* The batch form of {prefix}forward_motion_1 (sample major; lockstep blocks, each sample's",
          "   result that of forward_motion_1 bit for bit); returns the number of samples that did not",
          "   converge. */",
          f"long {prefix}forward_motion(const long n, const double *restrict q, const double *restrict q_a_dot, "
          "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
          "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
          "double *restrict out_accel, double *restrict out_residual, int *restrict out_status)\n{",
          "    long failed = 0;",
          "    for (long i = 0; i < n; i += PK_BLOCK) {",
          "        const int m = n - i < PK_BLOCK ? (int)(n - i) : PK_BLOCK;",
          f"        failed += pk_fm_block(m, q + {f} * i, q_a_dot + {f} * i, q_a_ddot + {f} * i, g0 + {ng} * i, "
          "geometry, 0, 0, tol, max_iterations, out_g + " + str(ng) + " * i, out_twist + 6 * i, out_accel + 6 * i, 0, "
          "out_residual + i, out_status + i);",
          "    }",
          "    return failed;",
          "}", "",
          "/* forward_motion with the checks of the runtime's Mechanism.forward_motion as status bits (0:",
          "   the runtime's separate calls would accept the sample; else they decide) and the ordinary",
          "   acceleration out_acc[n][6]; limits: limit_check's vector, or NULL (no limit checked);",
          "   params[6]: singularity_tol, the accuracy screen, the squared twist and accelerator",
          "   thresholds, ACCURACY_RTOL, ACCURACY_ATOL.  Returns the number of samples with a status.",
          "   " + SCREEN_DOC.replace("\n", "\n   ") + " */",
          f"long {prefix}forward_motion_screened(const long n, const double *restrict q, "
          "const double *restrict q_a_dot, const double *restrict q_a_ddot, const double *restrict g0, "
          "const double *restrict geometry, const double *restrict limits, const double *restrict params, "
          "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
          "double *restrict out_accel, double *restrict out_acc, double *restrict out_residual, "
          "int *restrict out_status)\n{",
          "    long bad = 0;",
          "    for (long i = 0; i < n; i += PK_BLOCK) {",
          "        const int m = n - i < PK_BLOCK ? (int)(n - i) : PK_BLOCK;",
          f"        bad += pk_fm_block(m, q + {f} * i, q_a_dot + {f} * i, q_a_ddot + {f} * i, g0 + {ng} * i, "
          "geometry, limits, params, tol, max_iterations, out_g + " + str(ng) + " * i, out_twist + 6 * i, "
          "out_accel + 6 * i, out_acc + 6 * i, out_residual + i, out_status + i);",
          "    }",
          "    return bad;",
          "}", ""]
    return "\n".join(L)


def forward_prototypes(prefix: str, f: int, ng: int) -> str:
    """Prototypes of the forward kernels (for the standalone library's header)."""
    return "\n".join([
        f"int {prefix}forward_kinematics_1(const double *restrict q, const double *restrict g0, "
        "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
        "double *restrict out_residual);",
        f"long {prefix}forward_kinematics(const long n, const double *restrict q, const double *restrict g0, "
        "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
        "double *restrict out_residual, int *restrict out_status);",
        f"int {prefix}forward_motion_1(const double *restrict q, const double *restrict q_a_dot, "
        "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
        "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
        "double *restrict out_accel, double *restrict out_residual);",
        f"long {prefix}forward_motion(const long n, const double *restrict q, const double *restrict q_a_dot, "
        "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
        "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
        "double *restrict out_accel, double *restrict out_residual, int *restrict out_status);", ""])
