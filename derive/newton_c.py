"""Writer of ``generated/<name>/<name>_forward.c``: forward kinematics (Newton) and
forward motion as C kernels built on the batch kernels of ``<name>_kernels.c``.

The C file is compiled in one translation unit after ``<name>_kernels.c`` (the
runtime concatenates the two; the standalone library of ``parakin export-c``
``#include``s the kernels): the single-sample functions (``_1``) call the
kernels with ``n = 1``, which gcc can inline; the batch forward kinematics
iterates blocks of ``BLOCK`` samples in lockstep and calls the kernels once per
step on the block's samples still iterating, packed densely, so that the
kernels' sample loops run vectorized (each sample takes exactly its own steps).
It follows :meth:`parakin.Mechanism.forward_kinematics` (the NumPy reference)
step by step, per sample:

* residual ``q(g) - q_target`` from ``inverse_kinematics``; a limb out of
  reach (``reach < 0``) makes it ``+inf`` (the step is rejected);
* step ``-J_q^+ r`` with the minimum-norm (Moore-Penrose) solution: LU with
  partial pivoting when the ``f x f`` matrix is well conditioned (pivot ratio
  above 1e-8, where LU and the SVD agree to rounding), otherwise a one-sided
  Jacobi SVD with NumPy's cutoff ``1e-15 * s_max`` (``np.linalg.pinv``), so a
  coordinate the actuators do not determine (psi of the 3-PRS at theta = 0)
  gets no step, as in NumPy; a non-finite ``J_q`` gives no step;
* backtracking: alpha = 1, 1/2, ... (30 tries), the first that reduces
  ``max |r|``; a sample without decrease stops (stalls);
* converged when ``max |r| <= tol``; then the canonical chart
  (``pose.canonical``: the flip map for a negative ``nonnegative``
  coordinate, periodic angles to (-pi, pi] like ``pi - np.mod(pi - x, 2 pi)``).
"""

from __future__ import annotations

import sympy as sp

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

STATUS_DOC = """Status codes (out_status, one per sample):
  0  PARAKIN_OK            converged: max_i |q_i(g) - q_i| <= tol
  1  PARAKIN_NO_CONVERGENCE no pose within tol after max_iterations Newton steps, or the
                           line search found no decrease (q unreachable, g0 in another
                           assembly mode or across a singularity); out_g holds the last iterate"""


def _ports(ev: Evaluator):
    return [p.name for p in ev.inputs], [(p.name, _size(p.shape)) for p in ev.outputs]


def _size(shape):
    n = 1
    for k in shape:
        n *= k
    return n


def _call(prefix, ev: Evaluator, args: dict, scratch: str) -> tuple[list[str], dict]:
    """Lines declaring scratch outputs and calling kernel ``ev`` on one sample."""
    ins, outs = _ports(ev)
    lines, names = [], {}
    for name, size in outs:
        names[name] = f"{scratch}_{name}"
        lines.append(f"double {scratch}_{name}[{size}];")
    call = ", ".join(["1"] + [args[i] for i in ins] + [names[o] for o, _ in outs])
    lines.append(f"{prefix}{ev.name}({call});")
    return lines, names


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


def forward_source(spec, evaluators, header: str, prefix: str) -> str:
    """C source of ``{prefix}forward_kinematics`` and ``{prefix}forward_motion`` (to be compiled
    in one translation unit after the kernels it calls)."""
    evs = {ev.name: ev for ev in evaluators}
    ik, jq = evs["inverse_kinematics"], evs["actuator_jacobian"]
    coords = [s for s in spec.pose.coordinates]
    coords = [c if isinstance(c, str) else c.name for c in coords]
    ng = len(coords)
    f = dict((p.name, _size(p.shape)) for p in ik.outputs)["q"]
    has_reach = any(p.name == "reach" for p in ik.outputs)
    P = [header, "#include <math.h>", "",
         f"#define PK_M {f}  /* actuators f: rows of J_q */", f"#define PK_N {ng}  /* pose coordinates n_g */",
         f"#define PK_PINV_RCOND {PINV_RCOND!r}", f"#define PK_LU_PIVOT_RATIO {LU_PIVOT_RATIO!r}", HELPERS]

    # residual of one sample
    res_lines, res_out = _call(prefix, ik, {"g": "g", "geometry": "geometry"}, "ik")
    P.append("/* r = q(g) - target (f), +inf for every entry if a limb is out of reach */")
    P.append("static inline void pk_residual(const double *g, const double *geometry, const double *target, "
             "double *r)\n{")
    P += ["    " + ln for ln in res_lines]
    P.append(f"    for (int i = 0; i < {f}; ++i) r[i] = {res_out['q']}[i] - target[i];")
    if has_reach:
        P.append(f"    for (int i = 0; i < {_size(dict((p.name, p.shape) for p in ik.outputs)['reach'])}; ++i)")
        P.append(f"        if ({res_out['reach']}[i] < 0.0) {{ for (int k = 0; k < {f}; ++k) r[k] = HUGE_VAL; break; }}")
    P.append("}\n")

    jac_lines, jac_out = _call(prefix, jq, {"g": "g", "geometry": "geometry"}, "jq")
    canon = _canonical_lines(spec, coords)
    P.append(_fk_comment(prefix, f, ng, coords))
    P.append(f"int {prefix}forward_kinematics_1(const double *restrict q, const double *restrict g0, "
             "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
             "double *restrict out_residual)\n{")
    body = [f"double g[{ng}], r[{f}], trial[{ng}], r_new[{f}], step[{ng}], rr[{f}];",
            f"for (int k = 0; k < {ng}; ++k) g[k] = g0[k];",
            "pk_residual(g, geometry, q, r);",
            f"double err = pk_maxabs(r, {f});",
            "int active = err > tol;",
            "for (long it = 0; it < max_iterations && active; ++it) {",
            *["    " + ln for ln in jac_lines],
            "    int finite = 1;",
            f"    for (int k = 0; k < {f * ng}; ++k) if (!isfinite({jac_out['J_q']}[k])) finite = 0;",
            f"    if (!finite) for (int k = 0; k < {f * ng}; ++k) {jac_out['J_q']}[k] = 0.0;",
            f"    for (int k = 0; k < {f}; ++k) rr[k] = isfinite(r[k]) ? r[k] : 0.0;",
            f"    pk_pinv_solve({jac_out['J_q']}, rr, step);",
            "    int nonzero = 0;",
            f"    for (int k = 0; k < {ng}; ++k) {{ step[k] = -step[k]; if (step[k] != 0.0) nonzero = 1; }}",
            "    const double r0 = err;",
            "    double alpha = 1.0, e_new = r0;",
            "    int ok = 0;",
            f"    /* a zero step reproduces r0 exactly: no decrease, as NumPy finds after {BACKTRACK_TRIES} tries */",
            f"    for (int t = 0; t < {BACKTRACK_TRIES} && nonzero; ++t) {{",
            f"        for (int k = 0; k < {ng}; ++k) trial[k] = g[k] + alpha * step[k];",
            "        pk_residual(trial, geometry, q, r_new);",
            f"        e_new = pk_maxabs(r_new, {f});",
            "        if (e_new < r0) { ok = 1; break; }",
            "        alpha = alpha / 2;",
            "    }",
            "    if (ok) {",
            f"        for (int k = 0; k < {ng}; ++k) g[k] = trial[k];",
            f"        for (int k = 0; k < {f}; ++k) r[k] = r_new[k];",
            "        err = e_new;",
            "    }",
            "    active = ok && err > tol;",
            "}",
            "const int status = err <= tol ? 0 : 1;",
            "if (status == 0) {",
            *["    " + ln for ln in canon],
            "}",
            f"for (int k = 0; k < {ng}; ++k) out_g[k] = g[k];",
            "*out_residual = err;",
            "return status;"]
    P += ["    " + ln for ln in body]
    P.append("}\n")
    P.append(_block(prefix, ik, jq, f, ng, has_reach, canon))
    P.append(f"/* The batch form of {prefix}forward_kinematics_1: n samples, sample major\n"
             f"   (q[n][{f}], g0[n][{ng}], out_g[n][{ng}], out_residual[n], out_status[n]); returns the\n"
             "   number of samples that did not converge.  Blocks of PK_BLOCK samples iterate in lockstep\n"
             "   (pk_fk_block), each sample taking the steps forward_kinematics_1 takes. */")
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
    P.append(_motion(prefix, evs, f, ng))
    return "\n".join(P)


def _block_call(prefix, ev: Evaluator, args: dict, scratch: str, count: str) -> tuple[list[str], dict]:
    """Lines declaring block-sized scratch outputs and calling kernel ``ev`` on ``count`` samples."""
    ins, outs = _ports(ev)
    lines, names = [], {}
    for name, size in outs:
        names[name] = f"{scratch}_{name}"
        lines.append(f"double {scratch}_{name}[PK_BLOCK * {size}];")
    call = ", ".join([count] + [args[i] for i in ins] + [names[o] for o, _ in outs])
    lines.append(f"{prefix}{ev.name}({call});")
    return lines, names


def _block(prefix, ik, jq, f, ng, has_reach, canon) -> str:
    """``pk_fk_block``: forward_kinematics_1's iteration for up to PK_BLOCK samples at once.

    Per sample exactly the steps of forward_kinematics_1 (same step, the same backtracking
    sequence, the same stopping rules); the samples still iterating (or still backtracking)
    are packed densely (``idx``) and the kernels called once on all of them."""
    ik_sizes = dict((p.name, _size(p.shape)) for p in ik.outputs)
    res_lines, res_out = _block_call(prefix, ik, {"g": "pg", "geometry": "geometry"}, "ik", "np_")
    jac_lines, jac_out = _block_call(prefix, jq, {"g": "pg", "geometry": "geometry"}, "jq", "na")
    J = jac_out["J_q"]
    L = [f"#define PK_BLOCK {BLOCK}", "",
         "/* residuals of the np_ packed poses pg (np_ x PK_N) against the targets of samples idx */",
         "static void pk_residual_packed(int np_, const double *pg, const int *idx, const double *geometry, "
         "const double *q, double *r)\n{"]
    L += ["    " + ln for ln in res_lines]
    L += ["    for (int j = 0; j < np_; ++j) {",
          f"        for (int i = 0; i < {f}; ++i) r[{f} * j + i] = {res_out['q']}[{f} * j + i] - q[{f} * idx[j] + i];"]
    if has_reach:
        nr = ik_sizes["reach"]
        L += [f"        for (int i = 0; i < {nr}; ++i)",
              f"            if ({res_out['reach']}[{nr} * j + i] < 0.0) {{ for (int k = 0; k < {f}; ++k) "
              f"r[{f} * j + k] = HUGE_VAL; break; }}"]
    L += ["    }", "}", ""]
    L += ["static long pk_fk_block(const int m, const double *restrict q, const double *restrict g0, "
          "const double *restrict geometry, double tol, long max_iterations, double *restrict out_g, "
          "double *restrict out_residual, int *restrict out_status)\n{"]
    body = [f"double gb[PK_BLOCK * {ng}], r[PK_BLOCK * {f}], err[PK_BLOCK];",
            f"double pg[PK_BLOCK * {ng}] = {{0}}, pr[PK_BLOCK * {f}], step[PK_BLOCK * {ng}], alpha[PK_BLOCK];",
            "/* (initialized: gcc cannot tell that only the first m entries are read) */",
            "int active[PK_BLOCK], idx[PK_BLOCK] = {0}, pidx[PK_BLOCK] = {0}, pending[PK_BLOCK], ok[PK_BLOCK];",
            f"for (int k = 0; k < m * {ng}; ++k) gb[k] = pg[k] = g0[k];",
            "for (int j = 0; j < m; ++j) idx[j] = j;",
            "pk_residual_packed(m, pg, idx, geometry, q, r);",
            "int na = 0;",
            f"for (int j = 0; j < m; ++j) {{ err[j] = pk_maxabs(r + {f} * j, {f}); active[j] = err[j] > tol; "
            "na += active[j]; }",
            "for (long it = 0; it < max_iterations && na; ++it) {",
            "    /* the Jacobian at the active samples, packed */",
            "    na = 0;",
            "    for (int j = 0; j < m; ++j)",
            "        if (active[j]) {",
            f"            for (int k = 0; k < {ng}; ++k) pg[{ng} * na + k] = gb[{ng} * j + k];",
            "            idx[na++] = j;",
            "        }",
            *["    " + ln for ln in jac_lines],
            "    for (int a = 0; a < na; ++a) {",
            "        const int j = idx[a];",
            f"        double *Jq = {J} + {f * ng} * a;",
            f"        double rr[{f}];",
            "        int finite = 1;",
            f"        for (int k = 0; k < {f * ng}; ++k) if (!isfinite(Jq[k])) finite = 0;",
            f"        if (!finite) for (int k = 0; k < {f * ng}; ++k) Jq[k] = 0.0;",
            f"        for (int k = 0; k < {f}; ++k) rr[k] = isfinite(r[{f} * j + k]) ? r[{f} * j + k] : 0.0;",
            f"        pk_pinv_solve(Jq, rr, step + {ng} * j);",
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
            f"            for (int k = 0; k < {ng}; ++k) pg[{ng} * np_ + k] = gb[{ng} * j + k] + alpha[j] * step[{ng} * j + k];",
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
            f"                for (int k = 0; k < {ng}; ++k) gb[{ng} * j + k] = pg[{ng} * b + k];",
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
            "    if (status == 0) {  /* the canonical chart (as forward_kinematics_1) */",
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


def _motion(prefix, evs, f, ng) -> str:
    """forward_motion: Newton, then forward_velocity and forward_accelerator at the pose."""
    fv, fa = evs["forward_velocity"], evs["forward_accelerator"]
    args = {"g": "out_g", "q_a_dot": "q_a_dot", "q_a_ddot": "q_a_ddot", "geometry": "geometry"}
    v_lines, v_out = _call(prefix, fv, args, "fv")
    a_lines, a_out = _call(prefix, fa, args, "fa")
    tw = [p for p in fv.outputs][0].name
    ac = [p for p in fa.outputs][0].name
    lines = ["/* Forward motion of one sample: pose, twist and acceleration of the platform from the",
             "   actuator positions, rates and accelerations (forward kinematics, then forward_velocity and",
             f"   forward_accelerator at the pose found): out_g[{ng}], out_twist[6] = (v, w) of the",
             "   platform point [m/s, rad/s], out_accel[6] = its accelerator [m/s^2, rad/s^2].  Returns the",
             "   status code of forward kinematics (twist and acceleration are computed at out_g anyway). */",
             f"int {prefix}forward_motion_1(const double *restrict q, const double *restrict q_a_dot, "
             "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
             "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
             "double *restrict out_accel, double *restrict out_residual)\n{",
             f"    const int status = {prefix}forward_kinematics_1(q, g0, geometry, tol, max_iterations, out_g, "
             "out_residual);",
             *["    " + ln for ln in v_lines + a_lines],
             f"    for (int k = 0; k < 6; ++k) {{ out_twist[k] = {v_out[tw]}[k]; out_accel[k] = {a_out[ac]}[k]; }}",
             "    return status;", "}", "",
             f"/* The batch form of {prefix}forward_motion_1 (sample major); returns the number of samples that",
             "   did not converge. */",
             f"long {prefix}forward_motion(const long n, const double *restrict q, const double *restrict q_a_dot, "
             "const double *restrict q_a_ddot, const double *restrict g0, const double *restrict geometry, "
             "double tol, long max_iterations, double *restrict out_g, double *restrict out_twist, "
             "double *restrict out_accel, double *restrict out_residual, int *restrict out_status)\n{",
             "    long failed = 0;",
             "    for (long i = 0; i < n; ++i) {",
             f"        out_status[i] = {prefix}forward_motion_1(q + {f} * i, q_a_dot + {f} * i, q_a_ddot + {f} * i, "
             f"g0 + {ng} * i, geometry, tol, max_iterations, out_g + {ng} * i, out_twist + 6 * i, "
             "out_accel + 6 * i, out_residual + i);",
             "        failed += out_status[i] != 0;",
             "    }",
             "    return failed;",
             "}", ""]
    return "\n".join(lines)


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
