"""One screw algebra, three kinds of numbers.

The kinematic formulas in parakin are written once, on *tuples of scalar
components* (a 3-vector is a 3-tuple, a screw a 6-tuple).  A scalar component
can be a NumPy array holding a whole batch of samples, a SymPy expression or a
CasADi SX/MX/DM scalar: the formulas only use ``+ - * /`` and the functions of
the backend object (``sin``, ``cos``, ``sqrt``).  This module converts the
public array-like inputs to component tuples and back, and picks the backend.

* NumPy: an input of shape ``(..., n)`` becomes ``n`` arrays of the batch shape
  ``(...)``; outputs are stacked back on a new last axis.  Inputs are validated
  (shape, real dtype, finite) by :mod:`parakin.inputs`, the run-time module
  that holds every input check and its messages (``derive/`` reads this module,
  not that one: editing a message leaves generated/ as it is).
* SymPy: a ``Matrix`` of shape ``(n, 1)`` or ``(1, n)`` (or a list of
  expressions); outputs are column ``Matrix`` objects.
* CasADi: an ``SX``/``MX``/``DM`` column of length ``n``; outputs are columns
  built with ``vertcat``.

SymPy is imported only when SymPy objects are passed in, so the runtime does
not depend on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["Backend", "NUMPY", "backend_of"]


def _module_root(x: Any) -> str:
    return type(x).__module__.split(".")[0]


class Backend:
    """Scalar functions and packing for one kind of numbers."""

    name = "abstract"

    def sin(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def cos(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def sqrt(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    pi = math.pi

    def number_from_float(self, value: float):
        """A number literal of a description (exact decimal on SymPy)."""
        return float(value)

    def power(self, a, b):
        return a**b

    def atan2(self, y, x):  # pragma: no cover - interface
        raise NotImplementedError

    def tan(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def asin(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def acos(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def abs(self, x):  # pragma: no cover - interface
        raise NotImplementedError

    def define(self, name: str, value):
        """Mark ``value`` as a named intermediate quantity.

        The identity here; derive/ overrides it to introduce a symbol, which
        keeps symbolic expressions small and the generated code readable."""
        return value

    def split(self, x, n: int, name: str, func: str) -> tuple:
        raise NotImplementedError  # pragma: no cover - interface

    def join(self, components: Sequence):
        raise NotImplementedError  # pragma: no cover - interface


class _NumPyBackend(Backend):
    name = "numpy"
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    tan = staticmethod(np.tan)
    sqrt = staticmethod(np.sqrt)
    atan2 = staticmethod(np.arctan2)
    asin = staticmethod(np.arcsin)
    acos = staticmethod(np.arccos)
    abs = staticmethod(np.abs)

    def split(self, x, n, name, func):
        from parakin.inputs import real_array  # run-time validation (not an input of derive/)

        arr = real_array(x, name, func, (n,))
        return tuple(arr[..., k] for k in range(n))

    def join(self, components):
        parts = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in components])
        return np.stack(parts, axis=-1)


class _SymPyBackend(Backend):
    name = "sympy"

    def __init__(self):
        import sympy

        self._sp = sympy
        self.sin = sympy.sin
        self.cos = sympy.cos
        self.tan = sympy.tan
        self.sqrt = sympy.sqrt
        self.atan2 = sympy.atan2
        self.asin = sympy.asin
        self.acos = sympy.acos
        self.abs = sympy.Abs
        self.pi = sympy.pi

    def number_from_float(self, value):
        return self._sp.Rational(repr(float(value)))  # 0.3125 -> 5/16, 0.1 -> 1/10

    def split(self, x, n, name, func):
        sp = self._sp
        if isinstance(x, sp.MatrixBase):
            if x.shape not in ((n, 1), (1, n)):
                raise ValueError(f"{func}: {name} must be a {n}x1 Matrix, got shape {x.shape}")
            return tuple(x)
        items = tuple(sp.sympify(v) for v in x)
        if len(items) != n:
            raise ValueError(f"{func}: {name} must have {n} components, got {len(items)}")
        return items

    def join(self, components):
        return self._sp.Matrix(list(components))


class _CasADiBackend(Backend):
    name = "casadi"

    def __init__(self):
        import casadi

        self._ca = casadi
        self.sin = casadi.sin
        self.cos = casadi.cos
        self.tan = casadi.tan
        self.sqrt = casadi.sqrt
        self.atan2 = casadi.atan2
        self.asin = casadi.asin
        self.acos = casadi.acos
        self.abs = casadi.fabs

    def split(self, x, n, name, func):
        ca = self._ca
        if not isinstance(x, (ca.SX, ca.MX, ca.DM)):
            x = ca.DM(x)
        if x.shape == (1, n):
            x = x.T
        if x.shape != (n, 1):
            raise ValueError(f"{func}: {name} must be a {n}x1 CasADi column, got shape {x.shape}")
        return tuple(x[k] for k in range(n))

    def join(self, components):
        return self._ca.vertcat(*components)


NUMPY: Backend = _NumPyBackend()
_SYMPY: Backend | None = None
_CASADI: Backend | None = None


def _is_sympy(x) -> bool:
    if _module_root(x) == "sympy":
        return True
    if isinstance(x, (list, tuple)):
        return any(_module_root(v) == "sympy" for v in x)
    return False


def backend_of(*values) -> Backend:
    """The backend for a call: CasADi if any argument is CasADi, else SymPy if
    any is SymPy, else NumPy."""
    global _SYMPY, _CASADI
    roots = {_module_root(v) for v in values}
    if "casadi" in roots:
        if _CASADI is None:
            _CASADI = _CasADiBackend()
        return _CASADI
    if any(_is_sympy(v) for v in values):
        if _SYMPY is None:
            _SYMPY = _SymPyBackend()
        return _SYMPY
    return NUMPY
