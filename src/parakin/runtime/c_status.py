"""Per-sample validity status in C, compiled next to each generated kernel.

For every generated evaluator the runtime appends these C functions to the
kernel's source before compiling it (:mod:`parakin.runtime.evaluators`)::

    int parakin_<mech>_<name>_status(n, <the kernel's arguments>, tol, screen, length,
                                     accuracy, unsigned char *status)
    int parakin_<mech>_<name>_status_limits(n, <the kernel's arguments>, tol, screen, length,
                                            accuracy, const double *check_limits, unsigned char *status)

It calls the kernel and then writes one status byte per sample (bits below)
and returns how many samples have a non-zero status.  The joint-limit bit
(64) of an evaluator that takes the pose ``g`` is decided in the same call
(the second form; the first is it with NULL): with ``check_limits`` (the
``limits`` input of the mechanism's ``limit_check`` evaluator, whose kernel
is compiled into the same library) the status runs that kernel on ``g`` in
blocks of up to 2048 samples into a stack buffer and sets bit 64 where its
``min_limit_margin`` is < 0 or NaN -- exactly the bit of a separate
``limit_check`` status, without a second call from Python (a ctypes call is
~0.5 us) or a second pass over the batch; NULL: no limit check
(``limits=False``, a mechanism without limits, the pose maps).  The bits are a
*conservative* screen of what :func:`parakin.core.validity.validity` and
:func:`parakin.core.accuracy.check_accuracy` decide: a status of 0 implies that
both would accept the sample (so the runtime skips them), any other status
sends the whole call through them, which then decide exactly and word the
errors.  So the validation semantics stay those of the ordinary API;
only the all-valid case, the control loop's, is decided in C.

A second function takes the same arguments packed in one struct, so that a
caller with prebuilt buffers (:mod:`parakin.runtime.c_call_slots`: the bound evaluators and
the ordinary API at small batches) passes one pointer instead of a dozen
arguments (a ctypes call costs about 0.2 us plus ~0.06 us per argument)::

    int parakin_<mech>_<name>_status_packed(const struct {long n; const double *in[NI];
                                                          double *out[NO]; double tol, screen, length;
                                                          long accuracy; unsigned char *status;
                                                          const double *check_limits;} *)

The functions are written from the evaluator's signature (its port names and
sizes), which MANIFEST.json records and its sha256 protects; it is a fixed
template with integers and port names that derive/ validated as C
identifiers, so no description text reaches it.
"""

from __future__ import annotations

import math

from parakin.runtime.tolerances import output_threshold_c, squared_threshold_c

__all__ = ["RECHECK", "RECHECK_BAND", "STATUS_BITS", "is_fused_margin", "limit_evaluator", "limits_symbol", "packed_symbol", "status_limits_symbol", "status_source",
           "status_symbol"]

# status bits (an unsigned char per sample)
STATUS_BITS = {
    "reach": 1,          # a reach measure < 0 (or NaN)
    "transmission": 2,   # min_transmission <= singularity_tol (or NaN)
    "pivot": 4,          # pivot_ratio <= singularity_tol (or NaN)
    "overflow": 8,       # a non-finite output
    "accuracy": 16,      # check_accuracy would estimate the error here (near a singularity, tiny output)
    "input": 32,         # a non-finite input (the bound evaluators' inputs are not checked before the call)
    "limit": 64,         # a joint-limit margin < 0 (or NaN): ``limit_check``'s ``min_limit_margin``, ``joint_limits``'s ``margin``
}
# the screens of parakin.core.accuracy (kept in step by tests/test_bound.py)
_RATES = ("g_dot", "q_a_dot")
_ACCELERATIONS = ("g_ddot", "q_a_ddot")
_DIAGNOSTICS = ("reach", "min_reach", "min_transmission", "pivot_ratio")
SHARED = ("geometry", "inertia", "gravity", "limits", "compliance")  # inputs given once per call (one vector for the batch)
_SHARED = SHARED


def is_limit_port(port: str, name: str) -> bool:
    """A joint-limit margin output of evaluator ``name`` (bit 64 where < 0 or NaN)."""
    return port == "min_limit_margin" or (port == "margin" and name == "joint_limits")


# A fused program's margin (an evaluator and limit_check in one kernel, derive/fused.py) is the
# same formula as limit_check's in another operation order: within rounding of 0 its sign may
# differ.  Where |margin| < RECHECK_BAND the status sets RECHECK (128) besides the margin's bit 64,
# and the runtime decides bit 64 there with the limit_check kernel itself
# (parakin.runtime.evaluators.evaluate_status), so bit 64 is limit_check's, bit for bit.
RECHECK = 128
RECHECK_BAND = 1e-9  # far above the rounding of either margin (strokes in m: 1e-16; angle terms O(1))


def is_fused_margin(port: str, name: str) -> bool:
    """The margin output of a fused program (bit 64 from its sign, RECHECK near 0)."""
    return port == "min_limit_margin" and name not in LIMIT_EVALUATORS


LIMIT_EVALUATORS = ("limit_check", "joint_limits")  # the limit kernels, preferred first (joint_limits: older folders)
_LIMIT_BLOCK_BYTES = 32768  # the limit kernel's outputs per block on the stack (up to 2048 samples)
_LIMIT_OVERLAP = 64  # samples computed beyond a block (as parakin.runtime.c_blocked_status.OVERLAP)


def limit_evaluator(name: str, signatures: dict) -> tuple[str, dict] | None:
    """The limit kernel whose bit 64 evaluator ``name``'s status computes, with its signature.

    Parameters
    ----------
    name : str
        The evaluator.
    signatures : dict
        MANIFEST.json's ``signatures`` (every evaluator of the mechanism).

    Returns
    -------
    (str, dict) or None
        ``limit_check`` (else ``joint_limits``) and its signature when ``name`` takes the pose
        ``g`` and the geometry, and the limit kernel takes exactly ``g``, ``limits`` and
        ``geometry`` (with ``g`` of the same size); None otherwise (the limit kernels themselves,
        evaluators without a pose).
    """
    if name in LIMIT_EVALUATORS:
        return None
    ins = {p: math.prod(sh) for p, sh in signatures[name]["inputs"]}
    if "g" not in ins or "geometry" not in ins:
        return None
    for cand in LIMIT_EVALUATORS:
        sig = signatures.get(cand)
        if sig is None:
            continue
        lins = {p: math.prod(sh) for p, sh in sig["inputs"]}
        if set(lins) == {"g", "limits", "geometry"} and lins["g"] == ins["g"] and lins["geometry"] == ins["geometry"]:
            return cand, {"inputs": [(p, tuple(sh)) for p, sh in sig["inputs"]],
                          "outputs": [(p, tuple(sh)) for p, sh in sig["outputs"]]}
        return None
    return None


def limits_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_limit_bits"


def _limit_source(prefix: str, name: str, limit: tuple[str, dict] | None, ng: int) -> list[str]:
    """The static function that sets bit 64 on samples [s, e) from the limit kernel (see the module
    docstring); none when the evaluator has no limit kernel."""
    if limit is None:
        return []
    head = (f"static long {limits_symbol(prefix, name)}(const long s, const long e, const long avail, "
            "const double *restrict g, const double *restrict geometry, const double *restrict limits, "
            "unsigned char *restrict status)")
    lname, lsig = limit
    outs = [(p, math.prod(sh)) for p, sh in lsig["outputs"]]
    per = sum(k for _, k in outs)
    block = 8
    while block < 2048 and (2 * block + _LIMIT_OVERLAP) * per * 8 <= _LIMIT_BLOCK_BYTES:
        block *= 2
    L = ["/* Bit 64 of samples [s, e) (a margin < 0 or NaN) from the limit kernel on g, in blocks of",
         f"   {block} samples into a stack buffer; returns the samples whose status was 0 before.  Each call",
         f"   covers up to {_LIMIT_OVERLAP} samples beyond its block where g has them (up to avail): gcc's vector",
         "   epilogue rounds the last samples of a call differently, so a block's samples are computed",
         "   as in one call over the whole batch (parakin/runtime/c_blocked_status.py, OVERLAP). */", head, "{"]
    L.append(f"    double buf[{(block + _LIMIT_OVERLAP) * per}];")
    L.append("    long more = 0;")
    L.append(f"    for (long t = s; t < e; t += {block}) {{")
    L.append(f"        const long m = e - t < {block} ? e - t : {block};")
    L.append(f"        const long over = avail - t - m < {_LIMIT_OVERLAP} ? avail - t - m : {_LIMIT_OVERLAP};")
    offsets, off = {}, 0
    for p, k in outs:
        offsets[p] = off
        off += k * (block + _LIMIT_OVERLAP)
    by = {"g": f"g + {ng} * t", "geometry": "geometry", "limits": "limits"}
    call = ", ".join(["m + over"] + [by[p] for p, _ in lsig["inputs"]] + [f"buf + {offsets[p]}" for p, _ in outs])
    L.append(f"        {prefix}{lname}({call});")
    L.append("        int any = 0;")
    for p, k in outs:
        if is_limit_port(p, lname):
            L.append(f"        for (long j = 0; j < {k} * m; ++j) any |= !(buf[{offsets[p]} + j] >= 0.0);")
    L.append("        if (!any) continue;")
    L.append("        for (long j = 0; j < m; ++j) {")
    L.append("            int f = 0;")
    for p, k in outs:
        if is_limit_port(p, lname):
            L.append(f"            for (int c = 0; c < {k}; ++c) f |= !(buf[{offsets[p]} + {k} * j + c] >= 0.0);")
    L.append("            if (f) { more += status[t + j] == 0; status[t + j] |= 64u; }")
    L.append("        }")
    L.append("    }")
    L.append("    return more;")
    L.append("}")
    return L


def status_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_status"


def status_limits_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_status_limits"


def packed_symbol(prefix: str, name: str) -> str:
    return f"{prefix}{name}_status_packed"


def status_source(prefix: str, name: str, signature: dict, limit: tuple[str, dict] | None = None) -> str:
    """The C status function of evaluator ``name`` (see the module docstring).

    Parameters
    ----------
    prefix : str
        The kernels' symbol prefix, ``parakin_<mech>_``.
    name : str
        The evaluator.
    signature : dict
        Its ``inputs`` and ``outputs`` as (name, shape) lists (MANIFEST.json).
    limit : (str, dict) or None
        :func:`limit_evaluator`'s answer: the limit kernel (compiled into the same library,
        before this source) whose bit 64 the status sets where ``check_limits`` is not NULL.

    Returns
    -------
    str
        C99 source of the functions (uses ``<math.h>`` from the kernels' prelude).
    """
    ins = [(p, math.prod(s)) for p, s in signature["inputs"]]
    outs = [(p, math.prod(s)) for p, s in signature["outputs"]]
    params = (["const long n"] + [f"const double *restrict {p}" for p, _ in ins]
              + [f"double *restrict out_{p}" for p, _ in outs]
              + ["const double tol", "const double screen", "const double length", "const int accuracy",
                 "const double *restrict check_limits", "unsigned char *restrict status"])
    call = ", ".join(["n"] + [p for p, _ in ins] + [f"out_{p}" for p, _ in outs])
    L = (_limit_source(prefix, name, limit, dict(ins).get("g", 0)) + [""]
         + _status_limits_function(prefix, name, ins, outs, params, call, limit)
         + _other_forms(prefix, name, len(ins), len(outs), params, call))
    return "\n".join(L) + "\n"


def _status_limits_function(prefix: str, name: str, ins: list, outs: list, params: list[str], call: str,
                            limit: tuple[str, dict] | None) -> list[str]:
    """The lines of ``<prefix><name>_status_limits``: the kernel, then the status bytes."""
    L = ["/* Runs the kernel, then one status byte per sample (bits: 1 reach, 2 transmission, 4 pivot,",
         "   8 overflow, 16 accuracy screen, 32 non-finite input, 64 beyond a joint limit); returns the",
         "   number of bad samples.  check_limits NULL: no joint-limit check here.",
         "   A conservative screen of parakin.core.validity and parakin.core.accuracy (see parakin/runtime/c_status.py). */",
         f"int {status_limits_symbol(prefix, name)}({', '.join(params)})", "{", f"    {prefix}{name}({call});"]
    # the batch's largest rate and acceleration input, as parakin.core.accuracy.check_accuracy takes them
    L.append("    double v = 0.0, a = 0.0;")
    for p, k in ins:
        if p in _RATES or p in _ACCELERATIONS:
            var = "v" if p in _RATES else "a"
            L.append(f"    for (long j = 0; j < n * {k}; ++j) {{ const double x = fabs({p}[j]); "
                     f"{var} = x > {var} ? x : {var}; }}")
    L.append("    const double scale = length > 1.0 ? length : 1.0;")
    L.append("    v *= scale; a *= scale;")
    L.append(f"    const double thr = {output_threshold_c('v', 'a', 'length')};")
    # widened (tolerances.WIDENING): a sample near the threshold goes to the exact check
    L.append(f"    const double thr2 = {squared_threshold_c('thr', 'accuracy')};")
    L.append("    int bad = 0;")
    L.append("    for (long i = 0; i < n; ++i) {")
    L.append("        unsigned s = 0;")
    L += _sample_bits(name, ins, outs)
    L.append("        status[i] = (unsigned char)s;")
    L.append("        bad += s != 0;")
    L.append("    }")
    if limit is not None:  # (g and geometry: the status function's parameters of those inputs)
        L.append(f"    if (check_limits) bad += {limits_symbol(prefix, name)}(0, n, n, g, geometry, check_limits, status);")
    else:
        L.append("    (void)check_limits;")
    L.append("    return bad;")
    L.append("}")
    return L


def _sample_bits(name: str, ins: list, outs: list) -> list[str]:
    """The statements that set sample i's status bits ``s`` from its inputs and outputs."""
    L = []
    for p, k in ins:
        if p in _SHARED:
            continue
        L.append(f"        for (int j = 0; j < {k}; ++j) {{ const double x = {p}[{k} * i + j]; "
                 "s |= (x - x == 0.0) ? 0u : 32u; }")
    for p, k in outs:
        if p in ("reach", "min_reach"):
            L.append(f"        for (int j = 0; j < {k}; ++j) s |= (out_{p}[{k} * i + j] >= 0.0) ? 0u : 1u;")
        elif is_fused_margin(p, name):
            L.append(f"        {{ const double mg = out_{p}[i]; s |= (mg >= 0.0) ? 0u : 64u; "
                     f"s |= (mg > -{RECHECK_BAND!r} && mg < {RECHECK_BAND!r}) ? {RECHECK}u : 0u; }}")
        elif is_limit_port(p, name):
            L.append(f"        for (int j = 0; j < {k}; ++j) s |= (out_{p}[{k} * i + j] >= 0.0) ? 0u : 64u;")
        elif p in ("min_transmission", "pivot_ratio"):
            bit = 2 if p == "min_transmission" else 4
            L.append(f"        {{ const double m = out_{p}[i]; s |= (m > tol) ? 0u : {bit}u; "
                     "s |= (m == m) ? 0u : 8u; if (accuracy && !(m >= screen)) s |= 16u; }")
        else:
            L.append(f"        {{ double ss = 0.0; for (int j = 0; j < {k}; ++j) {{ const double y = out_{p}[{k} * i + j]; "
                     "s |= (y - y == 0.0) ? 0u : 8u; ss += y * y; } if (!(ss >= thr2)) s |= 16u; }")
    return L


def _other_forms(prefix: str, name: str, ni: int, no: int, params: list[str], call: str) -> list[str]:
    """The lines of the status without the limits and of the packed form, both calling
    ``<prefix><name>_status_limits``."""
    # without the limits (the form of the status before they were fused into it)
    L = ["", f"int {status_symbol(prefix, name)}({', '.join(p for p in params if 'check_limits' not in p)})", "{",
         f"    return {status_limits_symbol(prefix, name)}({call}, tol, screen, length, accuracy, (const double *)0, status);",
         "}"]
    # the packed form: every member 8 bytes (no padding), the layout of parakin.runtime.c_call_slots' ctypes Structure
    L.append("")
    L.append(f"struct {prefix}{name}_packed {{ long n; const double *in[{ni}]; double *out[{no}]; "
             "double tol, screen, length; long accuracy; unsigned char *status; const double *check_limits; };")
    L.append(f"int {packed_symbol(prefix, name)}(const struct {prefix}{name}_packed *a)")
    L.append("{")
    unpack = ", ".join(["a->n"] + [f"a->in[{j}]" for j in range(ni)] + [f"a->out[{j}]" for j in range(no)]
                       + ["a->tol", "a->screen", "a->length", "(int)a->accuracy", "a->check_limits", "a->status"])
    L.append(f"    return {status_limits_symbol(prefix, name)}({unpack});")
    L.append("}")
    return L
