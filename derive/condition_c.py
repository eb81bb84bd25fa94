"""Writer of ``generated/<name>/<name>_condition.c``: the condition number of the unit-scaled
generalized Jacobian, ``cond_2(D_r J D_c)``, as a batch C kernel (backend 'c' of
:meth:`parakin.Mechanism.conditioning` and of the workspace maps).

The file is compiled in one translation unit after the ``jacobian`` kernel of
``<name>_kernels.c`` (the runtime cuts that kernel out and appends this file), so it
calls the generated J code on blocks of ``PK_CB`` samples.  Per sample it does what
:mod:`parakin.kinematics.conditioning` (the NumPy reference) does:

* ``D_c`` divides the moment columns of J by the characteristic length L; ``D_r``
  keeps the actuation rows (times L for a revolute actuator) and divides each
  constraint row by its norm (a vanishing constraint row: ``cond = inf``);
* the 2-norm condition number ``sigma_max / sigma_min`` of the scaled M x 6 matrix by
  the one-sided Jacobi (Hestenes) method: plane rotations of pairs of columns until
  every pair is orthogonal to ``PK_CTOL`` relative; the singular values are then the
  column norms.  J^T J is never formed: its condition number is cond^2, so an
  eigenvalue method on it would lose twice the digits (at cond = 1e6 about 1e-4
  relative instead of 1e-10).  One-sided Jacobi is backward stable like LAPACK's
  SVD (each rotation is orthogonal to rounding), so cond errs by a few eps * cond
  at most; measured against a 40-digit SVD of the same J it errs less than LAPACK
  (tests/test_condition_c.py).

The ``PK_CB`` samples of a block run in lockstep (structure of arrays, the sample
index innermost, a compile-time trip count: gcc vectorizes these loops with 512-bit
vectors, 8 samples per instruction); a block sweeps until none of its samples needs
a rotation.  A partial last block is padded with copies of its last sample, so every
sample is computed the same way wherever it falls (results do not depend on n or on
the chunking of the batch).  Samples the kernel cannot decide to its accuracy get
status 4 and the runtime computes them with LAPACK (numpy.linalg.svd), as before:
no convergence within ``PK_CSWEEPS`` sweeps, entries above ``PK_CBIG`` (whose squares
could overflow in the rotation formulas), or a smallest squared column norm below
``PK_CSMALL`` (underflow; an exactly zero singular value also lands here, so what is
infinite and what is a huge finite number stays LAPACK's decision, as before).
"""

from __future__ import annotations

from .program import Evaluator

# samples per lockstep block: one AVX-512 vector of doubles (16, two vectors, measured no faster)
BLOCK = 8
# rotate a pair while |c| > PK_CTOL sqrt(a b) (c = u_p . u_q, a = |u_p|^2, b = |u_q|^2).  LAPACK's
# dgesvj uses sqrt(M) eps ~ 3e-16.  With every pair orthogonal to 1e-15 the column norms are the
# singular values to 5e-15 relative at worst (first order in the off-diagonal part of the
# normalized Gram matrix, (n - 1) tol) and to ~tol^2 where they are separated: below the
# eps * cond that the rounding of J costs anyway; a smaller tolerance only makes lanes
# rotate on rounding noise
CTOL = 1e-15
SWEEPS = 30  # a 6-column Jacobi converges in 5-8 sweeps; 30 leaves room, then LAPACK
CBIG = 1e75  # |entry| above this: the squares (and (b - a)^2 + 4 c^2) could overflow
CSMALL = 1e-140  # smallest squared column norm below this: sigma_min < 1e-70, underflow territory

STATUS_DOC = """Status codes (out_status, one byte per sample):
  0  regular: out_cond = sigma_max / sigma_min of the unit-scaled J, >= 1
  1  singular: a constraint row of J vanishes; out_cond = inf
  2  unreachable: a limb's reach measure < 0; out_cond = NaN
  3  overflow: J, a row norm or the scaled J is not finite; out_cond = NaN
  4  undecided here (no convergence in PK_CSWEEPS sweeps, an entry above PK_CBIG, or
     sigma_min^2 below PK_CSMALL): out_cond = NaN, compute it with an SVD (LAPACK)"""


def _size(shape):
    n = 1
    for k in shape:
        n *= k
    return n


def condition_source(spec, evaluators, header: str, prefix: str) -> str:
    """C source of ``{prefix}condition`` (to be compiled after the ``jacobian`` kernel it calls).

    Parameters
    ----------
    spec : MechanismSpec
        The description (actuator types, number of rows of J).
    evaluators : list of Evaluator
        The mechanism's evaluators (``jacobian`` is used).
    header : str
        The provenance block.
    prefix : str
        Symbol prefix ``parakin_<name>_``.

    Returns
    -------
    str
        C99 source.
    """
    evs = {ev.name: ev for ev in evaluators}
    jac: Evaluator = evs["jacobian"]
    outs = [(p.name, _size(p.shape)) for p in jac.outputs]
    ins = [p.name for p in jac.inputs]
    M, ncol = jac.outputs[0].shape
    if jac.outputs[0].name != "J" or ncol != 6 or ins != ["g", "geometry"]:
        raise ValueError("condition_c: the jacobian evaluator must map (g, geometry) to J (M x 6) first")
    ng = _size(jac.inputs[0].shape)
    actuated = [lb for lb in spec.limbs if lb.actuated]
    f = len(actuated)
    has_reach = any(name == "min_reach" for name, _ in outs)
    B = BLOCK
    act_scale = ", ".join("1.0" if lb.actuated_type == "P" else "length" for lb in actuated)
    P = [header, "#include <math.h>", "",
         f"#define PK_CM {M}  /* rows of J: f actuation, then constraint rows */",
         f"#define PK_CF {f}  /* actuation rows */",
         f"#define PK_CB {B}  /* samples per lockstep block */",
         f"#define PK_CTOL {CTOL!r}", f"#define PK_CSWEEPS {SWEEPS}", f"#define PK_CBIG {CBIG!r}",
         f"#define PK_CSMALL {CSMALL!r}", "",
         _sweep_fn(M), _BLOCK_FN.replace("@ACT_SCALE@", act_scale), ""]
    scratch = [f"double jb_{name}[PK_CB * {size}];" for name, size in outs]
    call = ", ".join(["PK_CB", "gb", "geometry"] + [f"jb_{name}" for name, _ in outs])
    reach = "jb_min_reach" if has_reach else "(const double *)0"
    P.append(_comment(prefix, M, ng, has_reach))
    P.append(f"long {prefix}condition(const long n, const double *restrict g, const double *restrict geometry, "
             "const double length, double *restrict out_cond, unsigned char *restrict out_status)\n{")
    P += ["    long undecided = 0;",
          "    for (long i0 = 0; i0 < n; i0 += PK_CB) {",
          "        const long m = n - i0 < PK_CB ? n - i0 : PK_CB;",
          f"        double gb[PK_CB * {ng}], cb[PK_CB];",
          "        unsigned char sb[PK_CB];",
          *["        " + s for s in scratch],
          "        /* a partial block is padded with its last sample: every call of the J kernel has",
          "           n = PK_CB, so each sample is computed the same way wherever it falls */",
          "        for (long l = 0; l < PK_CB; ++l) {",
          "            const long src = i0 + (l < m ? l : m - 1);",
          f"            for (int k = 0; k < {ng}; ++k) gb[{ng} * l + k] = g[{ng} * src + k];",
          "        }",
          f"        {prefix}jacobian({call});",
          f"        pk_cond_block(jb_J, {reach}, length, cb, sb);",
          "        for (long l = 0; l < m; ++l) {",
          "            out_cond[i0 + l] = cb[l];",
          "            out_status[i0 + l] = sb[l];",
          "            undecided += sb[l] == 4;",
          "        }",
          "    }",
          "    return undecided;",
          "}", ""]
    return "\n".join(P)


def round_robin(n: int = 6) -> list[list[tuple[int, int]]]:
    """The n - 1 rounds of n / 2 disjoint column pairs that cover every pair once (circle method)."""
    players, rounds = list(range(n)), []
    for _ in range(n - 1):
        rounds.append([tuple(sorted((players[i], players[n - 1 - i]))) for i in range(n // 2)])
        players = [players[0], players[-1], *players[1:-1]]
    return rounds


def _sweep_fn(M: int) -> str:
    """``pk_cond_sweep``: one cyclic sweep over every column pair, straight-line code per sample.

    The loop over the samples of the block is the only loop, so gcc vectorizes it whole
    (every statement below becomes one vector instruction over PK_CB samples); the
    pairs of a round are disjoint, so their square roots and divisions overlap."""
    L = ["/* One Jacobi sweep over the 15 column pairs, in 5 rounds of 3 disjoint pairs (round-robin",
         "   order).  For a pair with a = |u_p|^2, b = |u_q|^2, c = u_p . u_q, d = b - a and",
         "   h = sqrt(d^2 + 4 c^2), the rotation by the angle phi with tan(phi) = t = sign(d) 2 c / (|d| + h)",
         "   (the smaller root of t^2 + 2 zeta t - 1 = 0, zeta = d / (2 c): it makes u_p . u_q = 0) has,",
         "   since 1 + t^2 = 2 h / (|d| + h),",
         "       cos(phi) = (|d| + h) / sqrt(2 h (|d| + h)),   sin(phi) = sign(d) 2 c / sqrt(2 h (|d| + h)):",
         "   two square roots and one division per pair (the textbook form takes four).  A pair",
         "   orthogonal to PK_CTOL (c^2 <= PK_CTOL^2 a b) keeps its columns (the identity).",
         "   rotated[l] is set to 1 if sample l needed a rotation. */",
         "static inline void pk_cond_sweep(double U[6][PK_CM][PK_CB], double rotated[PK_CB])",
         "{",
         "    for (int l = 0; l < PK_CB; ++l) {"]
    for c in range(6):
        L.append("        " + " ".join(f"double u{c}_{r} = U[{c}][{r}][l];" for r in range(M)))
    L.append("        double any = 0.0;")
    for rnd in round_robin():
        L.append(f"        /* round {', '.join(f'({p}, {q})' for p, q in rnd)} */")
        for p, q in rnd:
            L.append(f"        const double a{p}{q} = " + " + ".join(f"u{p}_{r} * u{p}_{r}" for r in range(M)) + ";")
            L.append(f"        const double b{p}{q} = " + " + ".join(f"u{q}_{r} * u{q}_{r}" for r in range(M)) + ";")
            L.append(f"        const double c{p}{q} = " + " + ".join(f"u{p}_{r} * u{q}_{r}" for r in range(M)) + ";")
        for p, q in rnd:
            k = f"{p}{q}"
            L += [f"        const int rot{k} = c{k} * c{k} > (PK_CTOL * PK_CTOL) * (a{k} * b{k});",
                  f"        const double d{k} = b{k} - a{k}, ad{k} = fabs(d{k});",
                  f"        const double h{k} = sqrt(d{k} * d{k} + 4.0 * (c{k} * c{k}));",
                  f"        const double inv{k} = 1.0 / (rot{k} ? sqrt(2.0 * h{k} * (ad{k} + h{k})) : 1.0);",
                  f"        const double cs{k} = rot{k} ? (ad{k} + h{k}) * inv{k} : 1.0;",
                  f"        const double sn{k} = rot{k} ? copysign(1.0, d{k}) * (2.0 * c{k}) * inv{k} : 0.0;",
                  f"        any = rot{k} ? 1.0 : any;"]
        for p, q in rnd:
            k = f"{p}{q}"
            for r in range(M):
                L.append(f"        {{ const double up = u{p}_{r}, uq = u{q}_{r}; u{p}_{r} = cs{k} * up - sn{k} * uq; "
                         f"u{q}_{r} = sn{k} * up + cs{k} * uq; }}")
    for c in range(6):
        L.append("        " + " ".join(f"U[{c}][{r}][l] = u{c}_{r};" for r in range(M)))
    L += ["        rotated[l] = any;", "    }", "}", ""]
    return "\n".join(L)


def _comment(prefix, M, ng, has_reach) -> str:
    lines = ["Condition number of the unit-scaled generalized Jacobian, cond_2(D_r J D_c), n samples",
             "(sample major; see the file's head comment and parakin/kinematics/conditioning.py, the NumPy reference).",
             "  n           long",
             f"  g           in   double[n][{ng}]  generalized coordinates (as the jacobian kernel)",
             "  geometry    in   the geometry vector (as the kernels)",
             "  length      in   the characteristic length L [m] of D_c (and of D_r's revolute-actuator rows)",
             "  out_cond    out  double[n]     the condition number (dimensionless)",
             "  out_status  out  unsigned char[n]",
             f"J has {M} rows; {'unreachable poses come from its min_reach' if has_reach else 'the J kernel has no reach measure'}.",
             "Returns the number of samples with status 4.", *STATUS_DOC.splitlines()]
    return "/* " + "\n   ".join(lines) + " */"


# One block of PK_CB samples: the loops over the samples of the block (index l) have the
# compile-time trip count PK_CB, so gcc vectorizes them across samples.
_BLOCK_FN = r"""/* cond and status of PK_CB samples: J (PK_CB x PK_CM x 6, sample major) from the jacobian
   kernel, reach (PK_CB, min over limbs) or NULL.  U holds the scaled columns, structure of
   arrays: U[c][r][l] is row r of column c of sample l. */
static void pk_cond_block(const double *restrict J, const double *restrict reach, const double length,
                          double *restrict cond, unsigned char *restrict status)
{
    double U[6][PK_CM][PK_CB];
    const double dc[6] = {1.0, 1.0, 1.0, 1.0 / length, 1.0 / length, 1.0 / length};
    const double act[PK_CF > 0 ? PK_CF : 1] = {@ACT_SCALE@};
    double flag_singular[PK_CB], flag_overflow[PK_CB], flag_big[PK_CB];
    for (int l = 0; l < PK_CB; ++l) { flag_singular[l] = 0.0; flag_overflow[l] = 0.0; flag_big[l] = 0.0; }
    for (int r = 0; r < PK_CM; ++r) {
        for (int l = 0; l < PK_CB; ++l) {
            /* D_c first, then D_r: the actuation rows times 1 (or L), the constraint rows over
               their norm (as the reference: sqrt of the sum of squares, then its reciprocal) */
            double x[6], s = 0.0;
            for (int c = 0; c < 6; ++c) {
                x[c] = J[(PK_CM * 6) * l + 6 * r + c] * dc[c];
                s += x[c] * x[c];
            }
            const double nr = sqrt(s);
            const int constraint = r >= PK_CF;
            const double d = !constraint ? act[r < PK_CF ? r : 0] : nr > 0.0 ? 1.0 / nr : 1.0;
            flag_singular[l] = (constraint && nr == 0.0) ? 1.0 : flag_singular[l];  /* a vanishing wrench */
            flag_overflow[l] = (constraint && !(nr <= 1.0e308)) ? 1.0 : flag_overflow[l];  /* inf or NaN */
            for (int c = 0; c < 6; ++c) {
                const double y = x[c] * d;
                flag_overflow[l] = !(fabs(y) <= 1.0e308 && fabs(x[c]) <= 1.0e308) ? 1.0 : flag_overflow[l];
                flag_big[l] = fabs(y) > PK_CBIG ? 1.0 : flag_big[l];
                U[c][r][l] = y;
            }
        }
    }
    int st[PK_CB];
    for (int l = 0; l < PK_CB; ++l) {
        st[l] = (reach != 0 && reach[l] < 0.0) ? 2 : flag_overflow[l] != 0.0 ? 3 : flag_singular[l] != 0.0 ? 1
              : flag_big[l] != 0.0 ? 4 : 0;
    }
    /* samples already decided take part as the identity (no rotations, no NaN) */
    for (int c = 0; c < 6; ++c)
        for (int r = 0; r < PK_CM; ++r)
            for (int l = 0; l < PK_CB; ++l)
                if (st[l] != 0) U[c][r][l] = (r == c) ? 1.0 : 0.0;
    int active = 1;
    double rotated[PK_CB];
    for (int l = 0; l < PK_CB; ++l) rotated[l] = 0.0;
    for (int sweep = 0; sweep < PK_CSWEEPS && active; ++sweep) {
        pk_cond_sweep(U, rotated);
        active = 0;
        for (int l = 0; l < PK_CB; ++l) active |= rotated[l] != 0.0;
    }
    for (int l = 0; l < PK_CB; ++l) {
        /* the singular values are the column norms; cond = sigma_max / sigma_min */
        double amax = 0.0, amin = HUGE_VAL;
        int finite = 1;
        for (int c = 0; c < 6; ++c) {
            double s = 0.0;
            for (int r = 0; r < PK_CM; ++r) s += U[c][r][l] * U[c][r][l];
            amax = s > amax ? s : amax;
            amin = s < amin ? s : amin;
            finite &= s <= 1.0e300;  /* (false for NaN) */
        }
        if (st[l] == 0 && active && rotated[l] != 0.0) st[l] = 4;  /* no convergence in PK_CSWEEPS sweeps */
        if (st[l] == 0 && !(finite && amin >= PK_CSMALL)) st[l] = 4;
        status[l] = (unsigned char)st[l];
        cond[l] = st[l] == 0 ? sqrt(amax) / sqrt(amin) : st[l] == 1 ? HUGE_VAL : NAN;
    }
}"""
