"""A description's geometry parameters: checked values, and the ``geometry=`` argument.

Every set of parameter values goes through :func:`check_parameters`: each one
a finite number in its declared sign range (positive unless the description says
``sign = "nonnegative"`` or ``"any"``), and every condition of the description's
``[[conditions]]`` met (``smaller < than``, e.g. the 3-PRS's
``abs(b - a) < l3``), evaluated by the safe expression evaluator of
:mod:`parakin.mechanisms.expr`.  :class:`Parameters` holds values that passed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from parakin.formulas.backend import NUMPY
from parakin.mechanisms.spec import SIGNS, MechanismSpec, Parameter, in_range

__all__ = ["Parameters", "check_parameters", "format_parameter", "parameter_tuple"]



def format_parameter(p: Parameter, value: float, length_unit: str = "m", per_metre: float = 1.0) -> str:
    """A parameter's value for people: a length in ``length_unit``, an angle in rad and deg.

    Parameters
    ----------
    p : Parameter
        The description's parameter (its ``name`` and ``unit``).
    value : float
        Its value in SI [m or rad].
    length_unit : str
        The unit lengths are printed in.
    per_metre : float
        How many ``length_unit`` make a metre (1000 for mm).

    Returns
    -------
    str
        ``a = 250 mm`` or ``alpha = 0.261799 rad (15 deg)``.
    """
    if p.unit == "rad":
        return f"{p.name} = {value:g} rad ({math.degrees(value):g} deg)"
    return f"{p.name} = {value * per_metre:g} {length_unit}"


class Parameters:
    """Checked values of a description's parameters [m or rad], immutable.

    Built by :meth:`parakin.mechanism.Mechanism.geometry` (or a named mechanism's
    own class, such as :class:`parakin.prs3.Geometry`); read as attributes
    (``p.a``), :meth:`as_tuple` (in the description's order) or :meth:`as_dict`.

    Parameters
    ----------
    names : tuple of str
        The description's parameter names, in its order.
    values : tuple of float
        Their values, already checked (:func:`check_parameters`).
    """

    __slots__ = ("_names", "_values")

    def __init__(self, names: tuple[str, ...], values: tuple[float, ...]) -> None:
        object.__setattr__(self, "_names", tuple(names))
        object.__setattr__(self, "_values", tuple(float(v) for v in values))

    @classmethod
    def _checked(cls, names, values):
        """An instance of ``cls`` (a subclass may have another constructor) from checked values."""
        self = object.__new__(cls)
        Parameters.__init__(self, names, values)
        return self

    def __getattr__(self, name: str) -> float:
        try:
            return self._values[self._names.index(name)]
        except ValueError:
            raise AttributeError(name) from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} values are immutable")

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names, in the description's order."""
        return self._names

    def as_tuple(self) -> tuple[float, ...]:
        """The values in the description's order.

        Returns
        -------
        tuple of float
            The generated evaluators' ``geometry`` input [m or rad].
        """
        return self._values

    def as_dict(self) -> dict[str, float]:
        """The values by name.

        Returns
        -------
        dict of str to float
            [m or rad].
        """
        return dict(zip(self._names, self._values, strict=True))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(" + ", ".join(f"{n}={v!r}" for n, v in self.as_dict().items()) + ")"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Parameters) and self.as_dict() == other.as_dict()

    def __hash__(self) -> int:
        return hash(self._values)


def check_parameters(spec: MechanismSpec, values: Mapping[str, Any], owner: str) -> tuple[float, ...]:
    """Parameter values checked against the description, defaults for the missing ones.

    Parameters
    ----------
    spec : MechanismSpec
        The description (its ``parameters`` and ``conditions``).
    values : mapping of str to float
        Given values [m or rad] by parameter name.
    owner : str
        Who checks (the start of a message), e.g. ``'prs3'`` or ``'Geometry'``.

    Returns
    -------
    tuple of float
        Every parameter's value, in the description's order.

    Raises
    ------
    ValueError
        An unknown name, a value that is not a finite number in its sign range, or a
        condition that does not hold (``|b - a| = 0.0625 m must be smaller than
        l3 = 0.05 m, ...``).
    """
    known = spec.parameter_names
    unknown = set(values) - set(known)
    if unknown:
        raise ValueError(f"{owner}: unknown parameter(s) {', '.join(sorted(unknown))} (parameters: "
                         f"{', '.join(known)})")
    out = []
    for p in spec.parameters:
        v = values.get(p.name, p.default)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ValueError(f"{owner}: parameter {p.name} must be a number [{p.unit}], got {v!r}")
        if not in_range(float(v), p.sign):
            raise ValueError(f"{owner}: parameter {p.name} must be {SIGNS[p.sign]} finite {p.kind} [{p.unit}], "
                             f"got {v!r}")
        out.append(float(v))
    env = dict(zip(known, out, strict=True))
    for c in spec.conditions:
        lhs, rhs = float(c.smaller.evaluate(env, NUMPY)), float(c.than.evaluate(env, NUMPY))
        if not lhs < rhs:
            unit = f" {c.unit}" if c.unit else ""
            raise ValueError(f"{owner}: {c.label or c.smaller.text} = {lhs:g}{unit} must be smaller than "
                             f"{c.than.text} = {rhs:g}{unit}" + (f", {c.doc}" if c.doc else ""))
    return tuple(out)


def parameter_tuple(spec: MechanismSpec, func: str, geometry: Any, default: Parameters,
                    kind: str) -> tuple[float, ...]:
    """The ``geometry=`` argument of an evaluation as checked values.

    Parameters
    ----------
    spec : MechanismSpec
        The description.
    func : str
        The public function (for messages).
    geometry : None, Parameters, mapping or object with the parameter attributes
        None: ``default``; a :class:`Parameters` of this description; a mapping
        or an object with attributes by parameter name (missing ones default).
    default : Parameters
        The description's default values.
    kind : str
        How messages name the mechanism's parameter class (``'parakin.prs3.Geometry'``).

    Returns
    -------
    tuple of float
        The values in the description's order.

    Raises
    ------
    ValueError
        Anything else, or values that :func:`check_parameters` refuses.
    """
    if geometry is None:
        return default.as_tuple()
    if isinstance(geometry, Parameters):
        if geometry.names != spec.parameter_names:
            raise ValueError(f"{func}: geometry is for parameters {geometry.names}, not {spec.parameter_names}")
        return geometry.as_tuple()
    if isinstance(geometry, Mapping):
        return check_parameters(spec, geometry, spec.name)
    try:
        values = {n: getattr(geometry, n) for n in spec.parameter_names}
    except AttributeError:
        raise ValueError(
            f"{func}: geometry must be a {kind}, a dict or an object with the parameters "
            f"{', '.join(spec.parameter_names)}, or None; got {type(geometry).__name__}"
        ) from None
    return check_parameters(spec, values, spec.name)
