"""The per-sample status of a large batch in cache-sized blocks, one chunk of the batch per call.

:mod:`parakin.runtime.c_status` runs a kernel over the whole batch and then reads
every input and output again for the status: at N = 1e6 (inverse_acceleration,
112 bytes per sample) that second pass streams the batch from memory again
and cost more than the kernel itself (27 against 20 ms, measured).  The
functions here do the same screen block by block, right after the kernel
wrote the block, while it is still in the core's L2 cache, and for one
*chunk* of the batch, so that threads can share a batch (see
:mod:`parakin.runtime.threads`).  Each block first gets a flat screen (one
vectorized pass per array: NaN/inf inputs and outputs, negative reach, a
small transmission or pivot ratio); only a block it flags gets the exact
per-sample status (the screen is conservative, the per-sample pass is the
status of :mod:`parakin.runtime.c_status`; at N = 1e6 the status now costs ~3 ms
beside a 20 ms kernel)::

    long parakin_<mech>_<name>_chunk(n, extra, block, <the kernel's arguments>, tol, screen, accuracy,
                                     status, minkey, rates, scratch, check_limits)
    long parakin_<mech>_<name>_finish(n, block, <the kernel's outputs>, v, a, length, accuracy,
                                      minkey, status)

Two things of one whole-batch call must not depend on how the batch is cut:

* The kernel's values.  gcc vectorizes the sample loop 8 wide and runs its
  last few iterations in an epilogue (4 wide, then scalar: libmvec's 4-wide
  and glibc's scalar cos round differently from the 8-wide one), so a sample
  near the end of a call can differ in its last bits from the same sample
  inside a longer call (measured: up to the last 4 samples of a call).  So
  every kernel call covers ``OVERLAP`` samples beyond its block where the
  batch has them: the block itself is computed by the loop body as in one
  call over the whole batch.  Inside a chunk the next block's call rewrites
  the overlap; for a chunk's last block the overlap goes into ``scratch``
  (``extra``: the samples readable beyond the chunk, 0 at the batch's end).
* The accuracy screen's threshold (:mod:`parakin.runtime.c_status`, bit 16), which
  depends on the *batch's* largest rate and acceleration.  A chunk returns
  its largest ones in ``rates`` (a maximum, exact in any order) and, per
  block, a lower bound of the smallest squared output norm in ``minkey``
  (exact after the per-sample pass, the squared smallest entry after the
  screen; -inf for a NaN); ``finish`` then sets bit 16 with the batch's
  threshold, sample by sample, in the blocks whose bound is below it
  (rare: a small output).

The status bytes are then those of :mod:`parakin.runtime.c_status` for the whole
batch, bit for bit, and ``chunk`` + ``finish`` return the same count.
Blocks are ``block`` samples from the chunk's start; a chunk's last block
takes the remainder (up to ``2 block - 1`` samples), so chunks that start at
multiples of ``block`` cut the batch into the same blocks as one chunk.
The joint-limit bit 64 is set block by block too, right after the kernel
and the screen, while the block's poses are in cache: ``check_limits`` not NULL runs
the mechanism's limit kernel on the block (:mod:`parakin.runtime.c_status`, the same
static function as the whole-batch status), so the status bytes equal those
of the whole-batch status with the same ``limits``.
Written from the evaluator's signature only, like :mod:`parakin.runtime.c_status`.
"""

from __future__ import annotations

import math

from parakin.runtime.c_status import _ACCELERATIONS, _RATES, RECHECK, RECHECK_BAND
from parakin.runtime.c_status import SHARED as _SHARED
from parakin.runtime.c_status import is_fused_margin as _is_fused
from parakin.runtime.c_status import is_limit_port as _is_limit
from parakin.runtime.c_status import limits_symbol as _limits_symbol
from parakin.runtime.tolerances import output_threshold_c, squared_threshold_c

__all__ = ["OVERLAP", "block_size", "chunk_symbol", "finish_symbol", "chunk_source"]

OVERLAP = 64  # samples computed beyond a block (16x the measured epilogue of 4; cheap at blocks >= 1024)
_DIAGNOSTIC_MEASURES = ("min_transmission", "pivot_ratio")
_REACH = ("reach", "min_reach")

_BLOCK_BYTES = 512 * 1024  # inputs and outputs of a block: well inside a 2 MiB L2 (measured optimum 256-1024 kB)


# Reductions over flat arrays for the screen, on the bit patterns (gcc vectorizes integer
# reductions; floating-point ones only with -ffinite-math-only) and with 32 accumulators, so that
# 4 vectors of 8 run as independent chains instead of one (measured: 2.9 -> ~1 ns per sample).
_HELPERS = r"""#define PK_INF 0x7ff0000000000000LL  /* the bits of +inf; |x| bits >= it: inf or NaN */
#define PK_LANES 32
/* the largest |x[j]| as bits, j in [lo, hi) (NaN: above PK_INF) */
static inline int64_t pk_absmax(const double *restrict x, const long lo, const long hi)
{
    int64_t m[PK_LANES] = {0};
    long j = lo;
    for (; j + PK_LANES <= hi; j += PK_LANES)
        for (int l = 0; l < PK_LANES; ++l) { int64_t u; memcpy(&u, x + j + l, 8); u &= INT64_MAX; m[l] = u > m[l] ? u : m[l]; }
    int64_t r = 0;
    for (; j < hi; ++j) { int64_t u; memcpy(&u, x + j, 8); u &= INT64_MAX; r = u > r ? u : r; }
    for (int l = 0; l < PK_LANES; ++l) r = m[l] > r ? m[l] : r;
    return r;
}
/* the smallest and the largest |x[j]| as bits, in one pass */
static inline void pk_absminmax(const double *restrict x, const long lo, const long hi, int64_t *lo_bits,
                                int64_t *hi_bits)
{
    int64_t m[PK_LANES], M[PK_LANES] = {0};
    for (int l = 0; l < PK_LANES; ++l) m[l] = INT64_MAX;
    long j = lo;
    for (; j + PK_LANES <= hi; j += PK_LANES)
        for (int l = 0; l < PK_LANES; ++l) {
            int64_t u; memcpy(&u, x + j + l, 8); u &= INT64_MAX; m[l] = u < m[l] ? u : m[l]; M[l] = u > M[l] ? u : M[l];
        }
    int64_t r = INT64_MAX, R = 0;
    for (; j < hi; ++j) { int64_t u; memcpy(&u, x + j, 8); u &= INT64_MAX; r = u < r ? u : r; R = u > R ? u : R; }
    for (int l = 0; l < PK_LANES; ++l) { r = m[l] < r ? m[l] : r; R = M[l] > R ? M[l] : R; }
    *lo_bits = r;
    *hi_bits = R;
}
/* whether some x[j] is negative (-0.0 too), NaN or -NaN */
static inline int64_t pk_negative_or_nan(const double *restrict x, const long lo, const long hi)
{
    int64_t m[PK_LANES] = {0};
    long j = lo;
    for (; j + PK_LANES <= hi; j += PK_LANES)
        for (int l = 0; l < PK_LANES; ++l) { int64_t u; memcpy(&u, x + j + l, 8); m[l] |= (u < 0) | (u > PK_INF); }
    int64_t r = 0;
    for (; j < hi; ++j) { int64_t u; memcpy(&u, x + j, 8); r |= (u < 0) | (u > PK_INF); }
    for (int l = 0; l < PK_LANES; ++l) r |= m[l];
    return r;
}
/* whether some x[j] is not above lim (NaN too), or with acc not at least it: !(x > lim) */
static inline int pk_at_most(const double *restrict x, const long lo, const long hi, const double lim, const int acc)
{
    (void)acc;
    int64_t m[PK_LANES] = {0};
    long j = lo;
    for (; j + PK_LANES <= hi; j += PK_LANES)
        for (int l = 0; l < PK_LANES; ++l) m[l] |= !(x[j + l] > lim);
    int64_t r = 0;
    for (; j < hi; ++j) r |= !(x[j] > lim);
    for (int l = 0; l < PK_LANES; ++l) r |= m[l];
    return r != 0;
}
"""


def block_size(signature: dict) -> int:
    """Samples per block for an evaluator: its batched inputs and outputs in ~512 kB.

    Parameters
    ----------
    signature : dict
        ``inputs`` and ``outputs`` as (name, shape) lists.

    Returns
    -------
    int
        A power of two in [1024, 8192] (a multiple of any vector width, and >= 16 ``OVERLAP``).
    """
    per_sample = 8 * (sum(math.prod(s) for p, s in signature["inputs"] if p not in _SHARED)
                      + sum(math.prod(s) for _, s in signature["outputs"]))
    b = 1024
    while b < 8192 and 2 * b * per_sample <= _BLOCK_BYTES:
        b *= 2
    return b


def chunk_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_chunk"


def finish_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_finish"


def chunk_source(prefix: str, name: str, signature: dict, limit: tuple[str, dict] | None = None) -> str:
    """C99 source of the chunk and finish functions of evaluator ``name`` (module docstring).

    Parameters
    ----------
    prefix : str
        The kernels' symbol prefix, ``parakin_<mech>_``.
    name : str
        The evaluator.
    signature : dict
        Its ``inputs`` and ``outputs`` as (name, shape) lists (MANIFEST.json).
    limit : (str, dict) or None
        :func:`parakin.runtime.c_status.limit_evaluator`'s answer: the limit kernel whose bit 64
        each block sets where ``check_limits`` is not NULL (its static function is in the
        whole-batch status, compiled before this source).

    Returns
    -------
    str
        The two functions and their static helpers (classify, screen; they use ``<math.h>`` and
        ``<string.h>``, included here).
    """
    ins = [(p, math.prod(s)) for p, s in signature["inputs"]]
    outs = [(p, math.prod(s)) for p, s in signature["outputs"]]
    batched = [(p, k) for p, k in ins if p not in _SHARED]
    ports = ([f"const double *restrict {p}" for p, _ in batched]
             + [f"const double *restrict out_{p}" for p, _ in outs])
    L = ["#include <stdint.h>", "#include <string.h>", "", _HELPERS]
    L += _classify(prefix, name, batched, outs, ports) + [""]
    L += _screen(prefix, name, batched, outs, ports) + [""]
    L += _chunk(prefix, name, ins, outs, [p for p, _ in batched] + [f"out_{p}" for p, _ in outs], limit) + [""]
    L += _finish(prefix, name, outs)
    return "\n".join(L) + "\n"


def _classify(prefix: str, name: str, batched: list, outs: list, ports: list[str]) -> list[str]:
    """The lines of the static ``<prefix><name>_classify``: the exact status of samples [s, e)."""
    # Maxima and minima are taken on the bit patterns: gcc vectorizes integer reductions, but
    # floating-point ones only with -ffinite-math-only.  |x| as int64 orders like the numbers;
    # a squared norm as int64 too, a NaN as -1 (below everything).
    L = [f"/* {name}: exact status bytes of samples [s, e) (parakin/runtime/c_status.py, without the rate-dependent",
         "   half of bit 16); the block's largest |rate| and |acceleration| bits into v, a (NaN skipped),",
         "   its smallest squared output norm into *key (-inf for NaN); returns the samples with a status. */"]
    params = ["const long s", "const long e"] + ports + [
        "const double tol", "const double screen", "const int acc", "unsigned char *restrict status",
        "int64_t *restrict v", "int64_t *restrict a", "double *restrict key"]
    L.append(f"static long {prefix}{name}_classify({', '.join(params)})")
    L.append("{")
    L.append("    int64_t mk = INT64_MAX, vl = 0, al = 0;")
    L.append("    long nbad = 0;")
    L.append("    for (long i = s; i < e; ++i) {")
    L.append("        unsigned st = 0;")
    for p, k in batched:
        L.append(f"        for (int j = 0; j < {k}; ++j) {{ const double x = {p}[{k} * i + j]; "
                 "st |= (x - x == 0.0) ? 0u : 32u; }")
        if p in _RATES or p in _ACCELERATIONS:
            var = "vl" if p in _RATES else "al"
            L.append(f"        for (int j = 0; j < {k}; ++j) {{ int64_t u; memcpy(&u, {p} + {k} * i + j, 8); "
                     "u &= INT64_MAX; u = u <= 0x7ff0000000000000LL ? u : 0; "
                     f"{var} = u > {var} ? u : {var}; }}")
    for p, k in outs:
        if p in _REACH:
            L.append(f"        for (int j = 0; j < {k}; ++j) st |= (out_{p}[{k} * i + j] >= 0.0) ? 0u : 1u;")
        elif _is_fused(p, name):  # (near 0: RECHECK, bit 64 decided by limit_check: parakin/runtime/c_status.py)
            L.append(f"        {{ const double mg = out_{p}[i]; st |= (mg >= 0.0) ? 0u : 64u; "
                     f"st |= (mg > -{RECHECK_BAND!r} && mg < {RECHECK_BAND!r}) ? {RECHECK}u : 0u; }}")
        elif _is_limit(p, name):
            L.append(f"        for (int j = 0; j < {k}; ++j) st |= (out_{p}[{k} * i + j] >= 0.0) ? 0u : 64u;")
        elif p in _DIAGNOSTIC_MEASURES:
            bit = 2 if p == "min_transmission" else 4
            L.append(f"        {{ const double c = out_{p}[i]; st |= (c > tol) ? 0u : {bit}u; "
                     "st |= (c == c) ? 0u : 8u; st |= (acc & !(c >= screen)) ? 16u : 0u; }")
        else:
            L.append(f"        {{ double ss = 0.0; for (int j = 0; j < {k}; ++j) {{ const double y = "
                     f"out_{p}[{k} * i + j]; st |= (y - y == 0.0) ? 0u : 8u; ss += y * y; }}")
            L.append("          int64_t u; memcpy(&u, &ss, 8); u = ss == ss ? u : -1; mk = u < mk ? u : mk; }")
    L.append("        status[i] = (unsigned char)st;")
    L.append("        nbad += st != 0;")
    L.append("    }")
    L.append("    *v = vl > *v ? vl : *v;")
    L.append("    *a = al > *a ? al : *a;")
    L.append("    double m; memcpy(&m, &mk, 8);")
    L.append("    *key = mk < 0 ? -INFINITY : mk == INT64_MAX ? INFINITY : m;")
    L.append("    return nbad;")
    L.append("}")
    return L


def _screen(prefix: str, name: str, batched: list, outs: list, ports: list[str]) -> list[str]:
    """The lines of the static ``<prefix><name>_screen``: the flat, conservative screen of a block."""
    L = [f"/* {name}: whether any sample of [s, e) would have a status: one flat pass per array, no",
         "   per-sample grouping, reductions over 32 lanes (independent chains: ~1 cycle per 8 values);",
         "   conservative (a -0.0 reach counts).  If none, the block's largest |rate| and |acceleration| bits",
         "   into v, a and into *key a lower bound of its smallest squared output norm (the square of its",
         "   smallest |entry|). */"]
    params = ["const long s", "const long e"] + ports + [
        "const double tol", "const double screen", "const int acc",
        "int64_t *restrict v", "int64_t *restrict a", "double *restrict key"]
    L.append(f"static int {prefix}{name}_screen({', '.join(params)})")
    L.append("{")
    L.append("    int64_t nonfinite = 0, vl = 0, al = 0, small = INT64_MAX, neg = 0;")
    L.append("    int flag = 0;")
    for p, k in batched:
        L.append(f"    {{ const int64_t m = pk_absmax({p}, {k} * s, {k} * e); nonfinite |= m >= PK_INF;")
        if p in _RATES or p in _ACCELERATIONS:
            var = "vl" if p in _RATES else "al"
            L.append(f"      {var} = m > {var} ? m : {var};")
        L.append("    }")
    for p, k in outs:
        if p in _REACH or _is_limit(p, name):  # (a negative or NaN margin: the exact pass sets bit 64)
            L.append(f"    neg |= pk_negative_or_nan(out_{p}, {k} * s, {k} * e);")
            if _is_fused(p, name):  # (and one near 0: the exact pass sets RECHECK)
                L.append(f"    for (long j = s; j < e; ++j) neg |= out_{p}[j] < {RECHECK_BAND!r};")
        elif p in _DIAGNOSTIC_MEASURES:
            L.append(f"    flag |= pk_at_most(out_{p}, s, e, acc ? (tol > screen ? tol : screen) : tol, acc);")
        else:
            L.append(f"    {{ int64_t m, M; pk_absminmax(out_{p}, {k} * s, {k} * e, &m, &M); nonfinite |= M >= PK_INF; "
                     "small = m < small ? m : small; }")
    L.append("    if (nonfinite | neg | flag) return 1;")
    L.append("    *v = vl > *v ? vl : *v;")
    L.append("    *a = al > *a ? al : *a;")
    L.append("    double m; memcpy(&m, &small, 8);")
    L.append("    *key = small == INT64_MAX ? INFINITY : m * m;")
    L.append("    return 0;")
    L.append("}")
    return L


def _chunk(prefix: str, name: str, ins: list, outs: list, port_args: list[str],
           limit: tuple[str, dict] | None) -> list[str]:
    """The lines of ``<prefix><name>_chunk``: the kernel block by block, each block screened, and
    classified where the screen flags it."""
    kernel = f"{prefix}{name}"
    L = [f"/* {name} on samples [0, n) of a chunk in blocks, with the status of parakin/runtime/c_status.py except",
         "   the rate-dependent half of bit 16 (see parakin/runtime/c_blocked_status.py); returns the number of",
         "   samples with a status; rates[0], rates[1]: the chunk's largest |rate| and |acceleration| input;",
         "   minkey[b]: a lower bound of block b's smallest squared output norm (-inf for NaN); scratch:",
         "   (2 block + 64) samples of every output; check_limits: as for the whole-batch status (NULL: none). */"]
    params = (["const long n", "const long extra", "const long block"]
              + [f"const double *restrict {p}" for p, _ in ins]
              + [f"double *restrict out_{p}" for p, _ in outs]
              + ["const double tol", "const double screen", "const int accuracy", "unsigned char *restrict status",
                 "double *restrict minkey", "double *restrict rates", "double *restrict scratch",
                 "const double *restrict check_limits"])
    L.append(f"long {chunk_symbol(prefix, name)}({', '.join(params)})")
    L.append("{")
    L.append("    long bad = 0;")
    L.append("    const int acc = accuracy != 0;")
    L.append("    int64_t v = 0, a = 0;  /* bits of the largest |rate|, |acceleration| (0.0: none) */")
    L.append("    const long nb = n / block > 0 ? n / block : 1;")
    L.append("    for (long b = 0; b < nb; ++b) {")
    L.append("        const long s = b * block, e = b == nb - 1 ? n : s + block, m = e - s;")
    L.append(f"        if (b < nb - 1 || extra == 0) {{  /* into place; the next block's call rewrites [e, e + {OVERLAP}) */")
    L.append(f"            const long over = b < nb - 1 ? {OVERLAP} : 0;")
    call = ", ".join(["m + over"] + [p if p in _SHARED else f"{p} + {k} * s" for p, k in ins]
                     + [f"out_{p} + {k} * s" for p, k in outs])
    L.append(f"            {kernel}({call});")
    L.append("        } else {  /* the chunk's last block: its overlap into scratch */")
    L.append(f"            const long over = extra < {OVERLAP} ? extra : {OVERLAP};")
    offsets, off = [], "0"
    for _, k in outs:
        offsets.append(off)
        off = f"{off} + {k} * (m + over)"
    call = ", ".join(["m + over"] + [p if p in _SHARED else f"{p} + {k} * s" for p, k in ins]
                     + [f"scratch + {o}" for o in offsets])
    L.append(f"            {kernel}({call});")
    for (p, k), o in zip(outs, offsets, strict=True):
        L.append(f"            memcpy(out_{p} + {k} * s, scratch + {o}, sizeof(double) * {k} * m);")
    L.append("        }")
    args = ", ".join(["s", "e"] + port_args + ["tol", "screen", "acc"])
    L.append(f"        if ({kernel}_screen({args}, &v, &a, minkey + b)) {{")
    L.append(f"            bad += {kernel}_classify({args}, status, &v, &a, minkey + b);")
    L.append("        } else {")
    L.append("            memset(status + s, 0, (size_t)m);")
    L.append("        }")
    if limit is not None:  # bit 64 while the block's poses are in cache
        L.append(f"        if (check_limits) bad += {_limits_symbol(prefix, name)}(s, e, n + extra, g, geometry, check_limits, "
                 "status);")
    L.append("    }")
    if limit is None:
        L.append("    (void)check_limits;")
    L.append("    memcpy(rates, &v, 8);")
    L.append("    memcpy(rates + 1, &a, 8);")
    L.append("    return bad;")
    L.append("}")
    return L


def _finish(prefix: str, name: str, outs: list) -> list[str]:
    """The lines of ``<prefix><name>_finish``: bit 16 with the whole batch's threshold."""
    values = [(p, k) for p, k in outs if p not in _REACH and p not in _DIAGNOSTIC_MEASURES and not _is_limit(p, name)]
    L = ["/* Bit 16 of parakin/runtime/c_status.py with the batch's threshold, from its largest rate v and",
         "   acceleration a (the chunks' maxima), in the blocks whose smallest squared norm is below it;",
         "   returns the number of samples whose status was 0 before. */"]
    params = (["const long n", "const long block"] + [f"const double *restrict out_{p}" for p, _ in outs]
              + ["double v", "double a", "const double length", "const int accuracy",
                 "const double *restrict minkey", "unsigned char *restrict status"])
    L.append(f"long {finish_symbol(prefix, name)}({', '.join(params)})")
    L.append("{")
    # the same statements as parakin/runtime/c_status.py, so the same threshold to the bit
    L.append("    const double scale = length > 1.0 ? length : 1.0;")
    L.append("    v *= scale; a *= scale;")
    L.append(f"    const double thr = {output_threshold_c('v', 'a', 'length')};")
    L.append(f"    const double thr2 = {squared_threshold_c('thr', 'accuracy')};")
    L.append("    long more = 0;")
    L.append("    const long nb = n / block > 0 ? n / block : 1;")
    L.append("    for (long b = 0; b < nb; ++b) {")
    L.append("        if (!(minkey[b] < thr2)) continue;")
    L.append("        const long s = b * block, e = b == nb - 1 ? n : s + block;")
    L.append("        for (long i = s; i < e; ++i) {")
    L.append("            unsigned st = 0;")
    for p, k in values:
        L.append(f"            {{ double ss = 0.0; for (int j = 0; j < {k}; ++j) {{ const double y = "
                 f"out_{p}[{k} * i + j]; ss += y * y; }} if (!(ss >= thr2)) st = 16u; }}")
    L.append("            more += st != 0 && status[i] == 0;")
    L.append("            status[i] |= (unsigned char)st;")
    L.append("        }")
    L.append("    }")
    L.append("    return more;")
    L.append("}")
    return L
