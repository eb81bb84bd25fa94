"""Printing SymPy expressions as NumPy/Python and C source, deterministically.

A small printer for exactly the node types the derivation produces (sums,
products, integer and half-integer powers, sin, cos, sqrt, atan2, asin, acos, abs, min,
max, numbers): integer
powers become products, negative powers divisions, ``x**(1/2)`` a ``sqrt``
call; constant numbers (``sqrt(3)/2``) are folded to their correctly rounded
double and printed with ``repr`` (round-trip exact).  Anything else raises, so
an unexpected node never slips into generated code.
"""

from __future__ import annotations

import sympy as sp

# precedences: a sub-expression is parenthesized when its precedence is lower
# than its context requires
ADD, NEG, MUL, ATOM = 1, 2, 3, 4


class CodePrinter:
    sqrt_name = "sqrt"
    min_name, max_name = "fmin", "fmax"
    abs_name = "fabs"
    func_names = {sp.sin: "sin", sp.cos: "cos", sp.asin: "asin", sp.acos: "acos"}
    atan2_name = "atan2"

    def literal(self, value: float) -> str:
        return repr(float(value))

    def sign(self, x: str) -> str:
        return f"(({x}) > 0.0 ? 1.0 : (({x}) < 0.0 ? -1.0 : 0.0))"

    def doprint(self, e) -> str:
        return self._p(sp.sympify(e))[0]

    def _paren(self, e, prec: int) -> str:
        text, p = self._p(e)
        return f"({text})" if p < prec else text

    def _p(self, e) -> tuple[str, int]:
        if e.is_Symbol:
            return e.name, ATOM
        if e.is_number:
            v = float(e.evalf(30))
            if v < 0:
                return "-" + self.literal(-v), NEG
            return self.literal(v), ATOM
        if e.is_Add:
            return self._add(e)
        if e.is_Mul:
            return self._mul(e)
        if e.is_Pow:
            return self._pow(e)
        if e.func in self.func_names:
            return f"{self.func_names[e.func]}({self._p(e.args[0])[0]})", ATOM
        if e.func == sp.atan2:  # atan2(y, x): SymPy's argument order is C's and NumPy's
            y, x = (self._p(a)[0] for a in e.args)
            return f"{self.atan2_name}({y}, {x})", ATOM
        if e.func == sp.Abs:
            return f"{self.abs_name}({self._p(e.args[0])[0]})", ATOM
        if e.func == sp.sign:  # the derivative of Abs
            return self.sign(self._p(e.args[0])[0]), ATOM
        if e.func in (sp.Min, sp.Max):
            name = self.min_name if e.func == sp.Min else self.max_name
            args = [self._p(a)[0] for a in sorted(e.args, key=sp.default_sort_key)]
            text = args[0]
            for a in args[1:]:
                text = f"{name}({text}, {a})"
            return text, ATOM
        raise TypeError(f"cannot print {type(e).__name__}: {e}")

    def _add(self, e):
        parts = []
        for k, term in enumerate(e.args):
            coeff = term.as_coeff_Mul()[0]
            if coeff.is_Number and coeff < 0:
                parts.append(("-" if k == 0 else " - ") + self._paren(-term, MUL))
            else:
                parts.append(("" if k == 0 else " + ") + self._p(term)[0])
        return "".join(parts), ADD

    def _mul(self, e):
        coeff = e.as_coeff_Mul()[0]
        if coeff.is_Number and coeff < 0:
            return "-" + self._paren(-e, MUL), NEG
        num, den, const = [], [], sp.Integer(1)
        for f in e.as_ordered_factors():
            if f.is_number:
                const = const * f  # sqrt(3)/2 and the like: one folded literal
            elif f.is_Pow and f.exp.is_Number and f.exp < 0:
                den.append(f.base ** (-f.exp))
            else:
                num.append(f)
        if const != 1:
            num.insert(0, const)
        return self._product(num, den)

    def _product(self, num, den):
        top = "*".join(self._paren(f, MUL) for f in num) if num else self.literal(1)
        if not den:
            return top, MUL
        if len(den) == 1:
            bottom = self._paren(den[0], ATOM)
        else:
            bottom = "(" + "*".join(self._paren(f, MUL) for f in den) + ")"
        return f"{top}/{bottom}", MUL

    def _pow(self, e):
        base, exp = e.base, e.exp
        if exp == sp.Rational(1, 2):
            return f"{self.sqrt_name}({self._p(base)[0]})", ATOM
        if exp == sp.Rational(-1, 2):
            return f"{self.literal(1)}/{self.sqrt_name}({self._p(base)[0]})", MUL
        if exp.is_Integer and exp > 0:
            b = self._paren(base, ATOM)
            return "*".join([b] * int(exp)), MUL
        if exp.is_Integer and exp < 0:
            return self._product([], [base ** (-exp)])
        if exp.is_Rational and exp.q == 2:  # x**(3/2) = x*sqrt(x) (derivatives of roots of roots)
            if exp < 0:
                return self._product([], [base ** (-exp)])
            b = self._paren(base, ATOM)
            return "*".join([b] * int(exp.p // 2) + [f"{self.sqrt_name}({self._p(base)[0]})"]), MUL
        raise TypeError(f"cannot print power {e}")


class NumPyPrinter(CodePrinter):
    sqrt_name = "np.sqrt"
    min_name, max_name = "np.minimum", "np.maximum"
    abs_name = "np.abs"
    func_names = {sp.sin: "np.sin", sp.cos: "np.cos", sp.asin: "np.arcsin", sp.acos: "np.arccos"}
    atan2_name = "np.arctan2"

    def sign(self, x):
        return f"np.sign({x})"


class CPrinter(CodePrinter):
    """C99.  ``cos(x)`` is printed as ``cos(x + 0.0)``: gcc fuses ``sin(x)`` and
    ``cos(x)`` of the same operand into one ``sincos`` call, which has no vector
    variant and stops the sample loop from vectorizing; ``x + 0.0`` is another
    operand to gcc (it may not fold it without ``-fno-signed-zeros``) but the
    same value (``-0.0 + 0.0 = +0.0`` and cos is even), so the result is libm's
    / libmvec's cos of x itself, correctly reduced for any finite x.  (The
    former ``sin(x + pi/2)`` lost the argument's low bits: 8e-8 m in q at
    |psi| = 1e10.)"""

    min_name, max_name = "parakin_min", "parakin_max"  # ternaries: vectorize, unlike fmin/fmax

    def _p(self, e):
        if e.func == sp.cos:
            return f"cos({self._paren(e.args[0], ADD)} + 0.0)", ATOM
        return super()._p(e)

    def literal(self, value):
        text = repr(float(value))
        return text if any(ch in text for ch in ".en") else text + ".0"
