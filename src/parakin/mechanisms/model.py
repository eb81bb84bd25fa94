"""A mechanism description evaluated on a backend: pose, limb screws, reciprocal wrenches.

:class:`MechanismModel` turns a :class:`~parakin.mechanisms.spec.MechanismSpec`
plus values of the coordinates and parameters (SymPy symbols, CasADi SX or
NumPy batches) into

* the platform pose R, r;
* per limb (:class:`LimbModel`): the joint twists and restriction twists (the
  columns of the generalized Jacobian J_i, Eq. 2) referred to the limb's
  reference point, the actuated joint's displacement, reach and transmission
  measures, the constraint equations, and the reciprocal wrench basis found
  automatically: the rows of adj(J_i) (:func:`parakin.formulas.linalg_formulas.adjugate`),
  each reciprocal to every generalized twist but one, all with product
  det(J_i) with their own twist.  Row j / det(J_i) is row j of J_i^-1 (Eq. 4);
  the actuation and constraint wrenches of J (Eq. 6) are the rows of the
  actuated joint and of the restriction twists.  A description may instead
  give the basis in closed form (``wrenches``); then ``norms[j]`` are the
  products w_j . $_j and ``derive/`` checks reciprocity numerically.

Screws are 6-tuples on base axes; ``ref_offset`` is the displacement from
O' to the limb's reference point (``move_twist(t_O', ref_offset)`` refers a
platform twist there).
"""

from __future__ import annotations

from dataclasses import dataclass

from parakin.formulas import linalg_formulas as la
from parakin.formulas import screw_formulas as sf
from parakin.mechanisms.expr import ExprError, ScrewTerm
from parakin.mechanisms.locate import line_of
from parakin.mechanisms.spec import DescriptionError, LimbSpec, MechanismSpec

__all__ = ["MechanismModel", "LimbModel", "BASE_AXES"]

BASE_AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1))


def _stage(backend, name, value):
    """Name every scalar of a value (vector components get suffixes)."""
    if isinstance(value, ScrewTerm):
        return value
    if isinstance(value, tuple):
        if value and isinstance(value[0], tuple):
            return tuple(tuple(backend.define(f"{name}{i}{j}", e) for j, e in enumerate(row))
                         for i, row in enumerate(value))
        return tuple(backend.define(f"{name}_{'xyzuvw'[k] if len(value) <= 6 else k}", e) for k, e in enumerate(value))
    return backend.define(name, value)


def _at(spec: MechanismSpec, lb: LimbSpec, key: str) -> str:
    """``file:line`` of a limb's key (``let.u``), else of the limb, else the description's name."""
    if not spec.source:
        return spec.name
    line = line_of(spec.text, f"{lb.path}.{key}" if key else lb.path) if spec.text and lb.path else None
    return f"{spec.source}:{line}" if line is not None else spec.source


def _vector(where, value, n=3):
    if not (isinstance(value, tuple) and len(value) == n and not isinstance(value[0], tuple)):
        raise DescriptionError(f"{where}: expected a {n}-vector")
    return value


@dataclass
class LimbModel:
    spec: LimbSpec
    index: int  # 0-based
    env: dict  # the limb's evaluated names
    labels: tuple  # joint component labels, base first (e.g. 'P', 'R', 'S1', ...)
    twists: tuple  # joint twists at the reference point
    restriction: tuple  # restriction twists at the reference point
    ref_offset: tuple  # O' -> reference point
    actuated: int | None  # index of the actuated joint component
    actuator: object  # actuated joint displacement, or None
    reach: object
    shortfall: object
    transmission: object
    constraints: tuple
    adj: tuple  # 6 rows: reciprocal wrench basis at the reference point
    norms: tuple  # adj[j] . generalized[j]: row j / norms[j] is row j of J_i^-1
    det: object  # det(J_i) when adj is the adjugate, else None

    @property
    def generalized(self) -> tuple:
        return self.twists + self.restriction

    @property
    def n(self) -> int:
        return len(self.twists)


class MechanismModel:
    """Evaluate a description; ``values`` maps coordinate, constrained-coordinate
    and parameter names to backend values."""

    def __init__(self, spec: MechanismSpec, backend, values: dict, *, wrenches: bool = True):
        self.spec, self.B = spec, backend
        env = dict(values)
        try:
            R = spec.pose.R.evaluate(env, backend)
            if not (isinstance(R, tuple) and len(R) == 3 and all(isinstance(x, tuple) and len(x) == 3 for x in R)):
                raise DescriptionError(f"{spec.name}: pose.R must be a 3x3 matrix")
            env["R"] = self.R = _stage(backend, "R", R)
            r = spec.pose.r.evaluate(env, backend)  # may use R
        except ExprError as exc:
            raise DescriptionError(f"{spec.source or spec.name}: pose: {exc}") from None
        env["r"] = self.r = _stage(backend, "r", _vector(f"{spec.name}: pose.r", r))
        self.env = env
        self.limbs = [self._limb(lb, k, wrenches) for k, lb in enumerate(spec.limbs)]

    def _limb(self, lb: LimbSpec, k: int, wrenches: bool) -> LimbModel:
        B = self.B
        env = dict(self.env)
        where = f"{self.spec.name}: {lb.name}"

        def ev(expr, what, key=""):
            try:
                return expr.evaluate(env, B)
            except ExprError as exc:
                raise DescriptionError(f"{_at(self.spec, lb, key)}: {lb.name}: {what}: {exc}") from None

        for name, expr in lb.lets:
            env[name] = _stage(B, f"{name}{k + 1}", ev(expr, f"let {name}", f"let.{name}"))
        points = [ev(j.point, "joint point") for j in lb.joints if j.point is not None]
        ref = _vector(f"{where}: reference", ev(lb.reference, "reference")) if lb.reference is not None else (
            _vector(f"{where}: joint point", points[-1]) if points else self.r)
        ref_offset = sf.sub(ref, self.r)
        twists, labels, actuated = [], [], None
        for jspec in lb.joints:
            p = sf.sub(_vector(where, ev(jspec.point, "joint point", "joints")), ref) if jspec.point is not None else None
            axes = [_vector(where, ev(a, f"{jspec.type} axis")) for a in jspec.axes] or list(BASE_AXES)
            if jspec.actuated:
                actuated = len(twists)
            if jspec.type == "P":
                twists.append(sf.prismatic(axes[0]))
                labels.append("P")
            elif jspec.type == "R":
                twists.append(sf.revolute(axes[0], p))
                labels.append("R")
            elif jspec.type == "H":
                twists.append(sf.helical(axes[0], p, ev(jspec.pitch, "pitch")))
                labels.append("H")
            elif jspec.type == "C":
                twists += [sf.revolute(axes[0], p), sf.prismatic(axes[0])]
                labels += ["C_R", "C_P"]
            else:  # U, S: concurrent revolutes
                for m, axis in enumerate(axes):
                    twists.append(sf.revolute(axis, p))
                    labels.append(f"{jspec.type}{m + 1}")
        twists = [tuple(B.define(f"t{k + 1}_{j}_{c}", e) for c, e in enumerate(t)) for j, t in enumerate(twists)]
        restriction = []
        for expr in lb.restriction:
            term = ev(expr, "restriction", "restriction")
            if not isinstance(term, ScrewTerm) or term.kind == "force":
                raise DescriptionError(f"{where}: restriction twists are revolute(), prismatic() or helical()")
            restriction.append(self._screw(term, ref))
        if not restriction and len(twists) == 5:
            # the single constraint wrench, as a twist, completes the basis:
            # it is orthogonal (dot product) to the joint twists, hence independent
            restriction = [la.complement_vector(B, tuple(twists), name=f"c{k + 1}")]
        restriction = [tuple(B.define(f"tc{k + 1}_{m}_{c}", e) for c, e in enumerate(t)) for m, t in enumerate(restriction)]
        if len(twists) + len(restriction) != 6:
            raise DescriptionError(f"{where}: {len(twists)} joint + {len(restriction)} restriction twists != 6")
        adj = det = norms = None
        if wrenches and lb.wrenches:
            # closed-form reciprocal wrenches given by the description (derive checks them)
            rows = []
            for m, expr in enumerate(lb.wrenches):
                term = ev(expr, "wrenches", "wrenches")
                if not isinstance(term, ScrewTerm) or term.kind not in ("force", "wrench"):
                    raise DescriptionError(f"{where}: wrenches[{m}] must be force() or wrench()")
                rows.append(self._wrench(term, ref))
            adj = tuple(tuple(B.define(f"w{k + 1}_{j}_{c}", e) for c, e in enumerate(row)) for j, row in enumerate(rows))
            gen = tuple(twists) + tuple(restriction)
            norms = tuple(B.define(f"wn{k + 1}_{j}", sf.reciprocal(adj[j], gen[j])) for j in range(6))
        elif wrenches:
            A = tuple(tuple(t[K] for t in twists + restriction) for K in range(6))  # rows of J_i
            adj, det = la.adjugate(B, A, name=f"w{k + 1}")
            adj = tuple(tuple(B.define(f"w{k + 1}_{j}_{c}", e) for c, e in enumerate(row)) for j, row in enumerate(adj))
            norms = (det,) * 6
        return LimbModel(
            spec=lb, index=k, env=env, labels=tuple(labels + [f"c{m + 1}" for m in range(len(restriction))]),
            twists=tuple(twists), restriction=tuple(restriction), ref_offset=ref_offset, actuated=actuated,
            actuator=ev(lb.actuator, "actuator", "actuator") if lb.actuator is not None else None,
            reach=ev(lb.reach, "reach", "reach") if lb.reach is not None else None,
            shortfall=ev(lb.shortfall, "shortfall") if lb.shortfall is not None else None,
            transmission=ev(lb.transmission, "transmission", "transmission") if lb.transmission is not None else None,
            constraints=tuple(ev(c, "constraint", "constraints") for c in lb.constraints), adj=adj, norms=norms, det=det,
        )

    @staticmethod
    def _wrench(term: ScrewTerm, ref) -> tuple:
        """Wrench (f; moment about ref) from a force through a point (plus a couple)."""
        p = sf.sub(term.point, ref)
        m = sf.cross(p, term.axis)
        if term.kind == "wrench":
            m = sf.add(m, term.moment)
        return tuple(term.axis) + m

    @staticmethod
    def _screw(term: ScrewTerm, ref) -> tuple:
        if term.kind == "prismatic":
            return sf.prismatic(term.axis)
        p = sf.sub(term.point, ref)
        if term.kind == "revolute":
            return sf.revolute(term.axis, p)
        return sf.helical(term.axis, p, term.pitch)
