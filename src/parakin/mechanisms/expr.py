"""A small, safe expression language for mechanism descriptions.

Description files give joint axes, points and closure formulas as strings
such as ``"r + R @ [a*cos(beta), a*sin(beta), 0]"``.  They are parsed with
:mod:`ast` (no ``eval``), checked against a whitelist, and evaluated on any
backend of :mod:`parakin.formulas.backend`: the same description gives SymPy
expressions to ``derive/``, CasADi graphs, or NumPy arrays.

Values: a scalar is a backend scalar; a vector is a tuple of scalars
(``[x, y, z]``); a matrix is a tuple of row tuples.  Supported:

* numbers, ``pi``, names bound in the environment;
* ``+ - * / **`` (scalar with scalar; vector +/- vector; scalar * vector,
  vector * scalar, vector / scalar; ``-`` of either), ``@`` (matrix @ vector,
  matrix @ matrix);
* indexing ``v[0]``, ``M[1][2]`` with integer literals;
* functions ``sin cos tan sqrt atan2 asin acos hypot abs``, ``dot cross norm unit``,
  ``rot_x rot_y rot_z transpose``, and the screws ``revolute(axis, point)``,
  ``prismatic(axis)``, ``helical(axis, point, pitch)``, ``force(direction,
  point)`` and ``wrench(force, moment, point)`` (moment about point); points
  are absolute and the model refers the screws to the limb's reference point.

``asin`` and ``acos`` are real only on [-1, 1]; the expression language does
not clamp (a clamp would turn an unreachable pose into a wrong one).  Their
domain condition is the limb's stated ``reach``: a limb whose expressions call
``asin(x)`` or ``acos(x)`` must state a reach that is negative when |x| > 1
(e.g. ``reach = "1 - x**2"``), and derive refuses the description otherwise
(see :func:`inverse_trig_arguments`).  ``hypot(x, y)`` is ``sqrt(x**2 + y**2)``.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

from parakin.formulas import screw_formulas as sf
from parakin.mechanisms.resource_limits import (
    MAX_EXPONENT,
    MAX_EXPR_CHARS,
    MAX_EXPR_DEPTH,
    MAX_LITERAL,
)

__all__ = ["Expr", "ExprError", "ScrewTerm", "compile_expr", "inverse_trig_arguments"]


class ExprError(ValueError):
    """An expression in a description is invalid (message says which and why)."""


_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**", ast.MatMult: "@"}
FUNCTIONS = ("sin", "cos", "tan", "sqrt", "atan2", "asin", "acos", "hypot", "abs", "dot", "cross", "norm", "unit",
             "rot_x", "rot_y", "rot_z", "transpose", "revolute", "prismatic", "helical", "force", "wrench")


@dataclass(frozen=True)
class ScrewTerm:
    """A screw written in a description, points absolute (base frame):
    twists 'revolute', 'prismatic', 'helical'; wrenches 'force' (unit force
    along axis through point) and 'wrench' (force ``axis``, moment ``moment``
    about ``point``)."""

    kind: str
    axis: tuple
    point: tuple | None = None
    pitch: object = None
    moment: tuple | None = None


def _is_mat(x) -> bool:
    return isinstance(x, tuple) and all(isinstance(e, tuple) for e in x) and len(x) > 0


def _kind(x) -> str:
    if isinstance(x, ScrewTerm):
        return "screw"
    return "matrix" if _is_mat(x) else "vector" if isinstance(x, tuple) else "scalar"


@dataclass(frozen=True)
class Expr:
    """A parsed expression; ``evaluate(env, backend)``."""

    text: str
    tree: ast.AST
    names: frozenset  # free names (for dependency checks)

    def evaluate(self, env: dict, backend):
        try:
            return _Evaluator(env, backend, self.text).visit(self.tree.body)
        except ExprError:
            raise
        except (TypeError, ValueError, ZeroDivisionError, IndexError) as exc:
            raise ExprError(f"{self.text!r}: {exc}") from None
        except (OverflowError, MemoryError, RecursionError) as exc:  # bounded by compile_expr; never a crash
            raise ExprError(f"{self.text!r}: too large to evaluate ({type(exc).__name__}; limits: "
                            f"|exponent| <= {MAX_EXPONENT}, |constant| <= {MAX_LITERAL:g})") from None


def _depth(tree) -> int:
    """Nesting depth of a syntax tree (iterative: a deep tree must not overflow the stack)."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((child, d + 1) for child in ast.iter_child_nodes(node))
    return deepest


def _constant(node, where, src):
    """Value of a constant sub-expression (numbers, + - * /, unary -) or None if it is not one."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _constant(node.operand, where, src)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp) and type(node.op) in (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow):
        b = _constant(node.right, where, src)
        if isinstance(node.op, ast.Pow) and b is not None:
            _exponent(b, where, src)  # before the base: 10**10**10 stops here
        a = _constant(node.left, where, src)
        if a is None or b is None:
            return None
        try:
            op = type(node.op)
            v = a + b if op is ast.Add else a - b if op is ast.Sub else a * b if op is ast.Mult else (
                a / b if op is ast.Div else a**b)
        except (ZeroDivisionError, OverflowError) as exc:
            raise ExprError(f"{where}: {exc} in {src[:80]!r}") from None
        if isinstance(v, complex):
            raise ExprError(f"{where}: a negative number to a fractional power in {src[:80]!r}")
        return _bounded(v, where, src)
    return None


def _exponent(e, where, src):
    if not abs(e) <= MAX_EXPONENT:
        raise ExprError(f"{where}: exponent {e:g} in {src[:80]!r} exceeds the limit |exponent| <= {MAX_EXPONENT}")


def _bounded(v, where, src):
    if not abs(v) <= MAX_LITERAL:
        shown = f"{v:.3g}" if isinstance(v, float) else f"of {len(str(abs(v)))} digits"
        raise ExprError(f"{where}: constant {shown} in {src[:80]!r} exceeds the limit |constant| <= {MAX_LITERAL:g}")
    return v


def compile_expr(text, where: str = "") -> Expr:
    """Parse ``text`` (a string or a number) into an :class:`Expr`."""
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExprError(f"{where}: expected an expression string or a number, got {text!r}")
    src = repr(text) if not isinstance(text, str) else text
    if len(src) > MAX_EXPR_CHARS:
        raise ExprError(f"{where}: expression of {len(src)} characters exceeds the limit of {MAX_EXPR_CHARS}")
    try:
        tree = ast.parse(src.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"{where}: {src[:80]!r} is not a valid expression ({exc.msg})") from None
    except (ValueError, MemoryError, RecursionError) as exc:  # null bytes; parser stack limits
        raise ExprError(f"{where}: {src[:80]!r} is not a valid expression ({type(exc).__name__})") from None
    if _depth(tree) > MAX_EXPR_DEPTH + 1:  # + 1: the Expression root
        raise ExprError(f"{where}: expression nested deeper than the limit of {MAX_EXPR_DEPTH} in {src[:80]!r}")
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Expression):
            continue
        if isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                raise ExprError(f"{where}: operator {type(node.op).__name__} is not allowed in {src!r}")
            _constant(node, where, src)  # constant arithmetic stays bounded (1000*1000*... must not grow)
            if isinstance(node.op, ast.Pow):
                # exponents are constant and small: x**16 is the most a formula needs, and
                # 10**10**10 (or x**n for a symbol n) must not hang SymPy or the evaluator
                e = _constant(node.right, where, src)
                if e is None:
                    raise ExprError(f"{where}: the exponent {ast.unparse(node.right)!r} in {src[:80]!r} must be "
                                    "a constant number")
                _exponent(e, where, src)
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.USub, ast.UAdd)):
                raise ExprError(f"{where}: unary {type(node.op).__name__} is not allowed in {src!r}")
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS or node.keywords:
                fname = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
                raise ExprError(f"{where}: unknown function {fname!r} in {src!r} (allowed: {', '.join(FUNCTIONS)})")
        elif isinstance(node, ast.Name):
            if node.id not in FUNCTIONS:
                names.add(node.id)
        elif isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ExprError(f"{where}: constant {node.value!r} is not a number in {src!r}")
            _bounded(node.value, where, src)
        elif isinstance(node, ast.Subscript):
            if not (isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, int)):
                raise ExprError(f"{where}: only integer literal indices are allowed in {src!r}")
        elif isinstance(node, (ast.List, ast.Tuple, ast.Load, ast.operator, ast.unaryop)):
            pass
        else:
            raise ExprError(f"{where}: {type(node).__name__} is not allowed in {src!r}")
    return Expr(src, tree, frozenset(names - {"pi"}))


class _Evaluator:
    def __init__(self, env, backend, text):
        self.env, self.be, self.text = env, backend, text

    def fail(self, msg):
        raise ExprError(f"{self.text!r}: {msg}")

    def visit(self, node):
        method = getattr(self, "visit_" + type(node).__name__)
        return method(node)

    def visit_Constant(self, node):
        v = node.value
        if isinstance(v, int):
            return v
        return self.be.number_from_float(v)

    def visit_Name(self, node):
        if node.id == "pi":
            return self.be.pi
        if node.id not in self.env:
            self.fail(f"unknown name {node.id!r}")
        return self.env[node.id]

    def visit_List(self, node):
        items = tuple(self.visit(e) for e in node.elts)
        if not items:
            self.fail("empty vector")
        kinds = {_kind(i) for i in items}
        if kinds == {"scalar"} or kinds == {"vector"}:
            return items
        self.fail("a vector's entries must all be scalars (or all rows of a matrix)")

    visit_Tuple = visit_List

    def visit_Subscript(self, node):
        base = self.visit(node.value)
        k = node.slice.value
        if not isinstance(base, tuple):
            self.fail("only vectors and matrices can be indexed")
        if not -len(base) <= k < len(base):
            self.fail(f"index {k} out of range for a {len(base)}-vector")
        return base[k]

    def visit_UnaryOp(self, node):
        v = self.visit(node.operand)
        if isinstance(node.op, ast.UAdd):
            return v
        return _neg(v)

    def visit_BinOp(self, node):
        op = _BINOPS[type(node.op)]
        a, b = self.visit(node.left), self.visit(node.right)
        ka, kb = _kind(a), _kind(b)
        if op == "@":
            if ka == "matrix" and kb in ("vector", "matrix"):
                if kb == "vector":
                    if len(a[0]) != len(b):
                        self.fail("shape mismatch in matrix @ vector")
                    return tuple(sf.dot(row, b) for row in a)
                if len(a[0]) != len(b):
                    self.fail("shape mismatch in matrix @ matrix")
                cols = tuple(zip(*b, strict=True))
                return tuple(tuple(sf.dot(row, c) for c in cols) for row in a)
            self.fail(f"@ needs a matrix on the left, got {ka} @ {kb}")
        if ka == kb == "scalar":
            if isinstance(a, int) and isinstance(b, int) and op != "/":
                # exact integer arithmetic on literals: bounded so that it cannot grow without limit
                v = a + b if op == "+" else a - b if op == "-" else a * b if op == "*" else a**b
                if not abs(v) <= MAX_LITERAL:
                    self.fail(f"integer constant exceeds the limit |constant| <= {MAX_LITERAL:g}")
                return v
            if op == "+":
                return a + b
            if op == "-":
                return a - b
            if op == "*":
                return a * b
            if op == "/":
                return a / b
            return self.be.power(a, b)
        if op in "+-" and ka == kb == "vector":
            if len(a) != len(b):
                self.fail("vectors of different lengths")
            return sf.add(a, b) if op == "+" else sf.sub(a, b)
        if op == "*" and {ka, kb} == {"scalar", "vector"}:
            s, v = (a, b) if ka == "scalar" else (b, a)
            return sf.scale(s, v)
        if op == "/" and ka == "vector" and kb == "scalar":
            return tuple(x / b for x in a)
        self.fail(f"cannot apply {op} to {ka} and {kb}")

    def visit_Call(self, node):
        name = node.func.id
        args = [self.visit(a) for a in node.args]
        kinds = [_kind(a) for a in args]
        be = self.be

        def need(*want):
            if tuple(kinds) != want:
                self.fail(f"{name}() takes ({', '.join(want)}), got ({', '.join(kinds)})")

        if name in ("sin", "cos", "tan", "sqrt", "abs"):
            need("scalar")
            return getattr(be, name)(args[0])
        if name == "atan2":
            need("scalar", "scalar")
            return be.atan2(args[0], args[1])
        if name in ("asin", "acos"):
            need("scalar")
            return getattr(be, name)(args[0])
        if name == "hypot":
            need("scalar", "scalar")
            return be.sqrt(args[0] * args[0] + args[1] * args[1])
        if name == "dot":
            need("vector", "vector")
            return sf.dot(args[0], args[1])
        if name == "cross":
            need("vector", "vector")
            if len(args[0]) != 3 or len(args[1]) != 3:
                self.fail("cross() needs 3-vectors")
            return sf.cross(args[0], args[1])
        if name == "norm":
            need("vector")
            return be.sqrt(sf.dot(args[0], args[0]))
        if name == "unit":
            need("vector")
            n = be.sqrt(sf.dot(args[0], args[0]))
            return tuple(x / n for x in args[0])
        if name in ("rot_x", "rot_y", "rot_z"):
            need("scalar")
            c, s = be.cos(args[0]), be.sin(args[0])
            return {"rot_x": ((1, 0, 0), (0, c, -s), (0, s, c)),
                    "rot_y": ((c, 0, s), (0, 1, 0), (-s, 0, c)),
                    "rot_z": ((c, -s, 0), (s, c, 0), (0, 0, 1))}[name]
        if name == "transpose":
            need("matrix")
            return tuple(zip(*args[0], strict=True))
        if name == "revolute":
            need("vector", "vector")
            return ScrewTerm("revolute", args[0], args[1])
        if name == "prismatic":
            need("vector")
            return ScrewTerm("prismatic", args[0])
        if name == "helical":
            need("vector", "vector", "scalar")
            return ScrewTerm("helical", args[0], args[1], args[2])
        if name == "force":
            need("vector", "vector")
            return ScrewTerm("force", args[0], args[1])
        if name == "wrench":
            need("vector", "vector", "vector")
            return ScrewTerm("wrench", args[0], args[2], moment=args[1])
        self.fail(f"unknown function {name}")  # pragma: no cover - whitelisted above


def inverse_trig_arguments(expr: Expr) -> list[str]:
    """Source text of every ``asin``/``acos`` argument in ``expr`` (their domain is [-1, 1])."""
    return [ast.unparse(node.args[0]) for node in ast.walk(expr.tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("asin", "acos")
            and len(node.args) == 1]


def _neg(v):
    if isinstance(v, tuple):
        return tuple(_neg(x) for x in v)
    return -v
