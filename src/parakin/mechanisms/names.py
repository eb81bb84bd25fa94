"""Which names a description may give to things that become identifiers.

Parameter, coordinate, constrained-coordinate, ``let`` and ``foreach`` names
become variables of the generated Python and C code (``psi``, ``psi_dot``,
``s3x1``, ...), and the mechanism ``name`` becomes file names, a Python
module name and the C symbol prefix ``parakin_<name>_``.  A name is usable
when it is an ASCII identifier that is neither a Python or C keyword, a
Python builtin, a <math.h> macro, a C reserved identifier (``__x``, ``_X``),
nor one of the names the generated code uses itself (``np``, ``batch``,
``n``, ``i``, its ports ``g``, ``geometry``, ...).
"""

from __future__ import annotations

import builtins
import keyword
import re

__all__ = ["IDENTIFIER", "unusable_reason"]

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # used with fullmatch: ASCII only, no trailing newline

C_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int
long register restrict return short signed sizeof static struct switch typedef union unsigned void
volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert
_Thread_local asm typeof alignas alignof bool false true nullptr static_assert thread_local constexpr
""".split())

# object- and function-like macros of glibc's <math.h> and gcc's predefined ones (gcc -E -dM): a
# local variable of that name would be macro-expanded into broken code
C_MACROS = frozenset("""
FP_ILOGB0 FP_ILOGBNAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO HUGE_VAL HUGE_VALF HUGE_VALL
INFINITY MATH_ERREXCEPT MATH_ERRNO M_1_PI M_2_PI M_2_SQRTPI M_E M_LN10 M_LN2 M_LOG10E M_LOG2E M_PI
M_PI_2 M_PI_4 M_SQRT1_2 M_SQRT2 NAN NULL fpclassify isfinite isgreater isgreaterequal isinf isless
islessequal islessgreater isnan isnormal isunordered linux math_errhandling signbit unix i386
""".split())

# names of the generated code itself (derive/emit.py, derive/printing.py): module globals, locals,
# ports, the C functions it calls
GENERATED = frozenset("""
np batch n i g g_dot g_ddot q_a_dot q_a_ddot geometry SIGNATURES sin cos sqrt fabs fmin fmax
parakin_min parakin_max
""".split())
GENERATED_PREFIXES = ("out_", "parakin_", "casadi_")

PYTHON_NAMES = frozenset(keyword.kwlist) | frozenset(keyword.softkwlist) | frozenset(dir(builtins))


def unusable_reason(name) -> str | None:
    """Why ``name`` cannot become an identifier of generated code, or None if it can."""
    if not isinstance(name, str) or not IDENTIFIER.fullmatch(name):
        return "not an ASCII identifier ([A-Za-z_][A-Za-z0-9_]*)"
    if name in PYTHON_NAMES:
        return "a Python keyword or builtin"
    if name in C_KEYWORDS or name in C_MACROS:
        return "a C keyword or <math.h> macro"
    if name.startswith("__") or re.match(r"_[A-Z]", name):
        return "reserved in C (leading __ or _ and a capital)"
    if name in GENERATED or name.startswith(GENERATED_PREFIXES):
        return "used by the generated code itself"
    return None
