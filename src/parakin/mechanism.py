"""Any described mechanism: kinematics, velocity and acceleration (paper Sections II-III).

``Mechanism("prs3")`` (the paper's Sprint Z3; :mod:`parakin.prs3` is the same
with its references), ``Mechanism("rps3")``, ``Mechanism("tricept")`` or
``Mechanism("my_robot.toml")`` evaluates the evaluators ``derive/`` generated
from the mechanism's description (for a description file they are generated
once into the cache, which needs SymPy: ``pip install parakin[derive]``).

Every method works on batches: inputs carry any leading batch shape ``(...)``
and broadcast against each other; outputs have that batch shape in front.
SI units: m, rad, s.  Twists ``(v; w)`` and accelerators
``A = (v_dot - w x v; w_dot)`` are the platform's, referred to O' on base
axes.  ``J`` rows: the f actuation wrenches, then the constraint wrenches,
each normalized by its product with its twist (Eq. 6); ``H`` is layer first.

How it is put together (one job per module): :mod:`parakin.core.evaluator_table`
says which generated evaluator each method calls and what it returns;
:mod:`parakin.inputs` checks the arguments; :mod:`parakin.runtime.evaluators` runs the
evaluator on a backend; :mod:`parakin.core.validity` decides from its diagnostic
outputs which samples are valid (unreachable, singular, overflow);
:mod:`parakin.core.accuracy` checks the accuracy contract; :mod:`parakin.results`
holds the result types; :mod:`parakin.kinematics.newton`,
:mod:`parakin.kinematics.conditioning` and :mod:`parakin.screws.generic_manipulator` do what
is not one generated evaluator.

Accuracy
--------
Every output returned by an evaluator that divides by a transmission or
inverts J satisfies ``|y - y*| <= 1e-6 |y*| + 1e-12`` (2-norm of each output
vector of a sample, SI units; y* exact for the given inputs); a sample that
cannot be computed that well in double precision raises
:class:`~parakin.SingularConfigurationError` (is NaN with ``errors='mask'``).
Near singularities and for cancelling rates this is decided by an a-posteriori
error estimate (:func:`parakin.core.accuracy.check_accuracy`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.bound import BoundEvaluator, BoundForwardKinematics, BoundForwardMotion
from parakin.core import joint_limits as jl
from parakin.core.accuracy import check_accuracy
from parakin.core.evaluator_table import resolve
from parakin.core.joint_limits import enforce
from parakin.core.parameters import Parameters, check_parameters, parameter_tuple
from parakin.core.validity import (
    DEFAULT_SINGULARITY_TOL,
    check_options,
    result,
    screen_accepts,
    validity,
)
from parakin.docstrings import numpydoc
from parakin.dynamics.bound_forward import BoundForwardDynamics
from parakin.dynamics.equation_methods import EquationMethods
from parakin.dynamics.methods import DynamicsMethods
from parakin.inputs import checked_batch, flat_batch, flatten, output_array
from parakin.kinematics.forward import ForwardMethods
from parakin.kinematics.inverse import InverseMethods
from parakin.kinematics.view import ViewMethods
from parakin.mechanisms import BUILTIN, consistency, load
from parakin.mechanisms.spec import MechanismSpec, parse_description
from parakin.results import ForwardMotion, Masked, Motion, Result
from parakin.runtime import c_call_slots as call_slots
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads
from parakin.runtime.c_status import STATUS_BITS
from parakin.runtime.description_cache import generated_for
from parakin.runtime.evaluators import DEFAULT_BACKEND
from parakin.runtime.tolerances import ACCURACY_ATOL, ACCURACY_RTOL, SCREEN
from parakin.screws.generic_manipulator import manipulator as _manipulator
from parakin.screws.parallel import ParallelManipulator
from parakin.stiffness.methods import StiffnessMethods

__all__ = ["Mechanism", "Masked", "Motion", "ForwardMotion", "Parameters", "DEFAULT_SINGULARITY_TOL",
           "ACCURACY_RTOL", "ACCURACY_ATOL", "get"]


class Mechanism(InverseMethods, ForwardMethods, DynamicsMethods, EquationMethods, StiffnessMethods,
                ViewMethods):
    """A parallel manipulator from its description, with generated evaluators.

    The public methods are in :class:`~parakin.kinematics.inverse.InverseMethods`
    (from the pose), :class:`~parakin.kinematics.forward.ForwardMethods` (from the
    actuators) and :class:`~parakin.dynamics.methods.DynamicsMethods`; this class holds the description, the geometry and the one
    evaluation path every method goes through (:meth:`evaluate`).

    Parameters
    ----------
    name_or_path : str or path
        A built-in mechanism (``'prs3'`` / ``'sprint-z3'``, ``'rps3'``,
        ``'tricept'``, ``'delta'``, ``'exechon'``), a description file (``.toml``), or a folder written
        by ``python -m parakin.derive --description FILE --out DIR`` (``DIR/<name>``).

    Raises
    ------
    DescriptionError
        An unknown name, or a description that is invalid or contradicts itself.
    GeneratedArtifactError
        Generated evaluators missing, corrupt or incomplete, or SymPy missing
        to derive a description file's.
    """

    parameters_class: type[Parameters] = Parameters
    """What :meth:`geometry` returns (a named mechanism's own subclass, e.g. :class:`parakin.prs3.Geometry`)."""
    parameters_kind = "parakin.mechanism.Parameters (Mechanism.geometry(...))"
    references: tuple[str, ...] = ()
    """Where the mechanism and its numbers come from."""

    def __init__(self, name_or_path: str | Path) -> None:
        key = str(name_or_path)
        folder = Path(key)
        if folder.is_dir() and (folder / "MANIFEST.json").exists():
            self.key = str(folder.resolve())
            m = ev.manifest(self.key)
            self.spec: MechanismSpec = parse_description(tomllib.loads(m["description"]), key, m["description"])
        else:
            self.spec = load(name_or_path)
            # a built-in only when it is the packaged text itself: a user's own "rps3.toml"
            # (same file name, other content) must get evaluators derived from its own text
            builtin = self.spec.name in BUILTIN and self.spec.text == load(self.spec.name).text
            self.key = self.spec.name if builtin else generated_for(self.spec)
        self.name = self.spec.name
        # inertial parameters per (geometry, inertia), kept by parakin.dynamics.evaluator_inputs
        self.inertia_cache: dict = {}
        if self.key != self.name:  # a description file or folder (the built-ins are checked by derive/)
            resolve("motion", self.key)  # complete (GeneratedArtifactError otherwise)
            self._check_consistency()

    def _check_consistency(self) -> None:
        """A description's closed forms must agree with its screws (cached derivations too, which
        were checked when derived, but by another parakin version perhaps)."""
        geo = self.default_geometry.as_tuple()
        consistency.check(self.spec, lambda fn, g: ev.evaluate(fn, {"g": np.ascontiguousarray(g, dtype=float)}, geo, len(g),
                                                   "numpy", self.key))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}: {self.spec.title})"

    # -- description ---------------------------------------------------------------
    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the generalized coordinates g."""
        return self.spec.coordinate_names

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the geometry parameters."""
        return self.spec.parameter_names

    @property
    def f(self) -> int:
        """Number of actuated joints (= number of generalized coordinates)."""
        return self.spec.f

    @property
    def N(self) -> int:
        """Rows of J: f + sum(6 - n_i)."""
        return self.spec.N

    @property
    def limb_names(self) -> tuple[str, ...]:
        """The limbs' names, from the base."""
        return tuple(lb.name for lb in self.spec.limbs)

    @property
    def limits(self) -> dict:
        """The description's joint limits: ``{"limb 1 stroke": (min, max), "limb 1 S": (0, half angle),
        ...}`` in m or rad, in the order of the generated ``limits`` input (empty if none declared)."""
        return {f"{limb} {joint}": tuple(row) for (limb, joint, _), row in
                zip(jl.limit_names(self.spec), jl.default_limits(self.spec).tolist(), strict=True)}

    def joint_limits(self, g: ArrayLike, *, limits: Any = None, geometry: Any = None, backend: str = DEFAULT_BACKEND,
                     errors: str = "raise") -> Any:
        """Margins to every declared joint limit (actuator stroke, passive joint ranges).

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates.
        limits : None, dict or array_like (n_limits, 2), optional
            [min, max] per limit (m or rad); None: the description's (:attr:`limits`); a dict
            overrides the named ones.
        geometry : None, mapping or Parameters, optional
            The description's parameters (defaults for the missing ones).
        backend : {'auto', 'numpy', 'casadi', 'c'}
            Which generated evaluators compute the margins ('auto': :func:`parakin.runtime.evaluators.resolve_backend`).
        errors : {'raise', 'mask'}
            ``'mask'``: samples beyond a limit (or unreachable) have ``valid`` False.

        Returns
        -------
        LimitMargins
            ``value`` and ``margin`` (..., n_limits) [m or rad]: the joint's displacement or angle
            and its distance to the nearer end of the range (< 0 beyond it); ``valid`` (...,);
            ``names``.

        Raises
        ------
        JointLimitError
            A sample beyond a limit (names the limb, the joint, the value and the limit).
        UnreachablePoseError
            An unreachable sample (before any limit is looked at).
        """
        func = "joint_limits"
        backend = check_options(func, backend, errors, 0.0)
        geo = self.geometry_values(func, geometry)
        batch, flat = flat_batch(func, {"g": (g, len(self.coordinates))})
        reach = self.inverse_kinematics(g, geometry=geometry, backend=backend, errors=errors)
        res = jl.margins(self, func, flat["g"], batch, geo, limits, backend, errors)
        if errors == "mask":
            res = res._replace(valid=res.valid & np.asarray(reach.valid).reshape(batch))
        return res

    def geometry(self, **values: float) -> Parameters:
        """Checked parameter values, the description's defaults for the missing ones.

        Parameters
        ----------
        **values : float
            Parameter values by name [m or rad] (see :attr:`parameters`).

        Returns
        -------
        Parameters
            Of :attr:`parameters_class`; the ``geometry`` argument of every method.

        Raises
        ------
        ValueError
            An unknown name, a value that is not a positive finite number, or
            one of the description's ``[[conditions]]`` violated.
        """
        return self.parameters_class._checked(self.parameters, check_parameters(self.spec, values, self.name))

    @cached_property
    def default_geometry(self) -> Parameters:
        """The description's default parameter values."""
        return self.geometry()

    def geometry_values(self, func: str, geometry: Any) -> tuple[float, ...]:
        """The parameter values of ``geometry`` in the order of :attr:`parameters`, checked.

        Part of the contract the helpers use (:class:`parakin.core.protocol.MechanismLike`).

        Parameters
        ----------
        func : str
            The public function asking (named in error messages).
        geometry : Parameters, dict, sequence of float or None
            As every method's ``geometry=`` (None: :attr:`default_geometry`).

        Returns
        -------
        tuple of float
            One value per parameter [m or rad], shape (n_parameters,).

        Raises
        ------
        ValueError
            Unknown or missing names, non-finite values, a violated ``[[conditions]]`` entry.
        """
        return parameter_tuple(self.spec, func, geometry, self.default_geometry, self.parameters_kind)

    # -- evaluation ----------------------------------------------------------------------
    def evaluate(self, method: str, named: dict, geometry: Any, backend: str, errors: str,
                 singularity_tol: float = 0.0, func: str | None = None,
                 shared: Callable[[dict], dict] | None = None, limits: Any = None,
                 threads: int | None = None, out: np.ndarray | None = None) -> Result:
        """One generated evaluator through the whole policy: the one evaluation path of every method.

        Checks the arguments, evaluates, decides validity from the diagnostic outputs (and
        accuracy), then the joint limits, masks or raises, reshapes (part of
        :class:`parakin.core.protocol.MechanismLike`; users call the named methods).

        Parameters
        ----------
        method : str
            A key of :data:`parakin.core.evaluator_table.EVALUATORS`.
        named : dict of str to array_like
            Batched inputs by name, shapes (..., k); an entry's ``optional`` ones may be left out (zeros).
        geometry, backend, errors, singularity_tol, limits, threads
            As for the named methods (:meth:`inverse_acceleration`, ...).
        func : str, optional
            The public function named in messages (default ``method``).
        shared : callable, optional
            geometry dict -> the inputs shared by the batch (inertia, gravity, wrench).
        out : ndarray, optional
            As the named methods' ``out=`` (an entry of one output only): written and returned.

        Returns
        -------
        Result
            The entry's outputs, shapes batch + port shape (SI units), combined as the entry says.
        """
        func = func or method
        backend = check_options(func, backend, errors, singularity_tol)
        r = resolve(method, self.key)
        geo = self.geometry_values(func, geometry)
        args = {k: (named[k], n) for k, n in r.inputs if k in named or k not in r.entry.optional}
        # backend 'c' screens NaN and inf in the kernel's status (bit 32, while the batch is in
        # cache) instead of a pass over the inputs here; where a status is set, the checks run
        # again with finite=True, so the errors and their order are those of the full check
        deferred = backend == "c"
        batch, arrays = checked_batch(func, args, finite=not deferred)
        n = math.prod(batch)
        nthreads = batch_threads.for_batch(threads, func, n)  # (checks threads= for any batch)
        preset = _out_buffers(self, func, r, out, batch, arrays)
        checks_limits = r.entry.limits and limits is not False and self.has_joint_limits
        # on backend 'c' the kernel's status decides the joint-limit bit 64 in the same call
        # (parakin.runtime.c_status); None: not there (bad limits= raise where they did, in enforce)
        lim = self.limit_vector(func, limits) if deferred and checks_limits and ev.has_limit_bit(
            self.key, r.entry.evaluator) else None
        fused = lim is not None
        if deferred and 0 < n <= call_slots.SMALL_BATCH and (fused or not checks_limits):
            # preallocated buffers, one packed C call (the limits in it)
            res = _small_batch(self, r, arrays, batch, geo, shared, singularity_tol, errors, lim, out)
            if res is not None:
                return res  # every status 0 (finite inputs, inside the limits); else the general path decides
        flat = flatten(arrays, batch)
        inputs = _evaluator_inputs(self, r, flat, n, geo, shared, func, args if deferred else None)
        outs, bad, status = _screened(self, r, inputs, geo, n, backend, singularity_tol, nthreads, lim, preset)
        if not bad and (fused or not checks_limits):
            return _all_valid(r, outs, batch, errors, out)
        # samples with a status other than the limit bit (all of them off backend 'c'); the limit
        # bit alone needs no validity pass (its other bits are 0: validity would accept them)
        other = bad if status is None or not fused else int(np.count_nonzero(status & _NOT_LIMIT))
        if deferred and other:
            flat_batch(func, args)  # a NaN or infinite input raises here, as it would have before
        valid = np.ones(n, dtype=bool)
        if other:
            valid = validity(self, func, outs, flat, batch, geo, singularity_tol, r.guards, errors)
            if r.accuracy:  # everything that divides by a transmission or inverts J
                valid = check_accuracy(self, func, r.entry.evaluator, outs, flat, batch, geo, backend, valid, errors,
                                       fixed={k: v for k, v in inputs.items() if k not in flat})
        if checks_limits and (not fused or (status & _LIMIT).any()):  # (fused: where bit 64 is set)
            # the exact check words the error and masks (after reach and singularities)
            valid = enforce(self, func, flat["g"], batch, geo, limits, backend, errors, valid)
            if not other and valid.all():
                return _all_valid(r, outs, batch, errors, out)
        return _masked_result(r, outs, batch, valid, errors, out)

    @cached_property
    def home_pose(self) -> tuple[float, ...]:
        """The description's home pose in the order of :attr:`coordinates` (missing ones 0):
        forward kinematics' default initial guess, computed once."""
        home = dict(self.spec.pose.home)
        return tuple(float(home.get(c, 0.0)) for c in self.coordinates)

    @cached_property
    def has_joint_limits(self) -> bool:
        """Whether the description declares any joint limit."""
        return bool(self.limit_table[0])

    @cached_property
    def limit_table(self) -> tuple:
        """The limits' names and the description's values (n_limits, 2), computed once (every
        evaluation that looks at the joints checks them)."""
        return jl.limit_names(self.spec), jl.default_limits(self.spec)

    @cached_property
    def default_limit_vector(self) -> np.ndarray:
        """The description's limits as the limit kernel's flat ``limits`` input (read-only)."""
        v = np.ascontiguousarray(self.limit_table[1].reshape(-1), dtype=float)
        v.flags.writeable = False
        return v

    def limit_vector(self, func: str, limits: Any, *, strict: bool = False) -> np.ndarray | None:
        """The joint limits as the flat vector the C kernels check (status bit 64).

        The one conversion for the ordinary API, the call slots and the bound evaluators
        (part of :class:`parakin.core.protocol.MechanismLike`).

        Parameters
        ----------
        func : str
            The public function asking (named in error messages).
        limits : dict, array_like, False or None
            None: the description's; a dict or array: overrides; False: none.
        strict : bool, optional
            Raise for invalid ``limits`` instead of returning None
            (:func:`parakin.core.joint_limits.enforce` then raises their error where it always
            did: after the inputs' and the samples' own errors).

        Returns
        -------
        ndarray of float, shape (2 n_limits,), or None
            min, max per limit [m or rad]; None: nothing to check (``False``, no limits declared,
            or invalid limits unless ``strict``).

        Raises
        ------
        ValueError
            ``strict`` and invalid ``limits`` (:func:`parakin.core.joint_limits.as_limits`'s message).
        """
        if limits is False or not self.has_joint_limits:
            return None
        if limits is None:  # one array per mechanism: the call slots keep its address
            return self.default_limit_vector
        names, default = self.limit_table
        try:
            return np.ascontiguousarray(jl.as_limits(func, limits, default, names, self.spec).reshape(-1), dtype=float)
        except ValueError:
            if strict:
                raise
            return None

    def characteristic_length(self, geo: tuple[float, ...]) -> float:
        """The characteristic length L [m] among the parameter values ``geo``.

        L scales angular rates against linear ones (the unit-scaled J, the accuracy screen);
        it is the description's ``length`` parameter.

        Parameters
        ----------
        geo : tuple of float
            Parameter values in the order of :attr:`parameters` (:meth:`geometry_values`).

        Returns
        -------
        float
            L [m].
        """
        return geo[self._length_index]

    @cached_property
    def _length_index(self) -> int:
        return self.parameters.index(self.spec.length)

    def bind(self, method: str, batch: tuple[int, ...] | int = (),
             **options: Any) -> BoundEvaluator | BoundForwardKinematics | BoundForwardMotion | BoundForwardDynamics:
        """One method bound once for a control loop: see :class:`parakin.bound.BoundEvaluator`
        (:class:`parakin.bound.BoundForwardKinematics` for ``'forward_kinematics'``,
        :class:`parakin.bound.BoundForwardMotion` for ``'forward_motion'``,
        :class:`parakin.dynamics.bound_forward.BoundForwardDynamics` for ``'forward_dynamics'``).

        Parameters
        ----------
        method : str
            A public method evaluated by one generated evaluator (``'inverse_acceleration'``,
            ``'inverse_dynamics'``, ``'jacobian'``, ...), ``'forward_kinematics'``, ``'forward_motion'`` or
            ``'forward_dynamics'`` (one state).
        batch : tuple of int or int
            The fixed batch shape of every call (``()``: one pose).
        **options
            ``geometry``, ``backend`` (default ``'auto'``: ``'c'`` where a C compiler works), ``errors``, ``singularity_tol``, ``limits``,
            and for the dynamics ``inertia``, ``gravity``; for forward kinematics ``g0``, ``tol``,
            ``max_iterations`` (no ``singularity_tol``); for forward motion ``g0``, ``tol``; for forward
            dynamics ``g0``, ``inertia``, ``gravity``, ``geometry``, ``backend``, ``limits``.

        Returns
        -------
        BoundEvaluator, BoundForwardKinematics, BoundForwardMotion or BoundForwardDynamics
        """
        if method == "forward_kinematics":
            return BoundForwardKinematics(self, batch, **options)
        if method == "forward_motion":
            return BoundForwardMotion(self, batch, **options)
        if method == "forward_dynamics":
            if batch not in ((), 1, (1,)):
                raise ValueError("bind: forward_dynamics is bound for one state (batch ())")
            return BoundForwardDynamics(self, **options)
        return BoundEvaluator(self, method, batch, **options)

    @numpydoc("manipulator : ParallelManipulator\n    With batch shape (...): its J, H, J_pinv, limb_J_LP, ...")
    def manipulator(self, g: ArrayLike, *, geometry: Any = None) -> ParallelManipulator:
        """The mechanism at poses g in the generic engine (:class:`parakin.screws.parallel.ParallelManipulator`),
        from the description's screws evaluated in NumPy: the independent cross-check of the generated J, H."""
        return _manipulator(self, g, geometry=geometry)


def _small_batch(mech: Mechanism, r, arrays: dict, batch: tuple[int, ...], geo: tuple[float, ...],
                 shared: Callable[[dict], dict] | None, tol: float, errors: str,
                 limits: np.ndarray | None, out: np.ndarray | None = None) -> Result | None:
    """``evaluate`` on backend 'c' through this thread's :class:`parakin.runtime.c_call_slots.CallSlot`:
    the result (copies of the slot's outputs; ``out``: copied into it) when every sample's status
    is 0 (with ``limits``, the flat limit vector, inside the joint limits too), else None."""
    slot = call_slots.slot(mech.key, r.entry.evaluator, batch)
    slot.set_geometry(geo)
    slot.set_parameters(tol, SCREEN, mech.characteristic_length(geo), r.accuracy)
    slot.set_limits(limits)
    extra = shared(dict(zip(mech.parameters, geo, strict=True))) if shared is not None else {}
    if slot.run(arrays, extra):
        return None
    if out is not None:
        np.copyto(out, slot.views[r.entry.outputs[0]])
        return Masked(out, np.ones(batch, dtype=bool)) if errors == "mask" else out
    values = [slot.views[o].copy() for o in r.entry.outputs]
    value = r.entry.combine(*values) if r.entry.combine else values[0]
    return Masked(value, np.ones(batch, dtype=bool)) if errors == "mask" else value


def _out_buffers(mech: Mechanism, func: str, r, out: np.ndarray | None, batch: tuple[int, ...],
                 arrays: dict) -> dict | None:
    """``out=`` checked against the entry's one output of the batch: ``{port: (n,) + shape view of
    out}``, or None without ``out``."""
    if out is None:
        return None
    if r.entry.combine is not None or len(r.entry.outputs) != 1:
        raise ValueError(f"{func}: out= is for the methods that return one array; {func} returns several")
    port = r.entry.outputs[0]
    shape = tuple(dict(ev.signature(r.entry.evaluator, mech.key)["outputs"])[port])
    return {port: output_array(func, out, batch + shape, arrays).reshape((math.prod(batch),) + shape)}


def _screened(mech: Mechanism, r, inputs: dict, geo: tuple[float, ...], n: int, backend: str, tol: float,
              nthreads: int, lim: np.ndarray | None, preset: dict | None = None) -> tuple[dict, int, np.ndarray | None]:
    """The evaluator on ``backend`` and how many samples its screen does not pass: on 'c' the kernel's
    per-sample status (returned too; ``lim``: the joint-limit bit in the same call), elsewhere the
    same screen on the outputs (:func:`parakin.core.validity.screen_accepts`: 0 or ``n``, status None).
    Validity and accuracy run only where the screen does not pass.  ``preset``: output arrays written
    in place (on 'c' by the kernel; elsewhere copied into)."""
    length = mech.characteristic_length(geo)
    if backend == "c":
        return ev.evaluate_status(r.entry.evaluator, inputs, geo, n, mech.key, tol, SCREEN, length, r.accuracy,
                                  nthreads, lim, with_status=True, preset=preset)
    out = ev.evaluate(r.entry.evaluator, inputs, geo, n, backend, mech.key)
    for port, buf in (preset or {}).items():
        buf[...] = out[port]
        out[port] = buf
    return out, 0 if screen_accepts(r.entry.evaluator, out, inputs, tol, length, r.accuracy) else n, None


def _evaluator_inputs(mech: Mechanism, r, flat: dict, n: int, geo: tuple[float, ...],
                      shared: Callable[[dict], dict] | None, func: str, deferred_args: dict | None) -> dict:
    """The evaluator's inputs: the batch's (flat), zeros for optional ones left out, and the
    inputs ``shared`` makes from the geometry.  ``deferred_args``: the arguments whose finite
    check the C status deferred (a NaN in an input is then reported before an error of
    ``shared``, as the full check would)."""
    inputs = dict(flat)
    for k, size in r.inputs:
        if k not in inputs:  # an optional input left out
            inputs[k] = np.zeros((n, size))
    if shared is not None:
        try:
            inputs.update(shared(dict(zip(mech.parameters, geo, strict=True))))
        except Exception:
            if deferred_args is not None:
                flat_batch(func, deferred_args)
            raise
    return inputs


def _masked_result(r, out: dict, batch: tuple[int, ...], valid: np.ndarray, errors: str,
                   target: np.ndarray | None = None) -> Result:
    """The entry's outputs reshaped to the batch; with ``errors='mask'`` invalid samples NaN
    (``target``: the ``out=`` array the outputs were written into, NaN written there, returned)."""
    values = []
    for o in r.entry.outputs:
        arr = out[o]
        if errors == "mask" and not valid.all():
            arr = arr if target is not None else arr.copy()
            arr[~valid] = np.nan
        values.append(arr.reshape(batch + arr.shape[1:]))
    if target is not None:
        values = [target]
    return result(r.entry.combine(*values) if r.entry.combine else values[0], valid.reshape(batch), errors)


def _all_valid(r, out: dict, batch: tuple[int, ...], errors: str, target: np.ndarray | None = None) -> Result:
    """The result when every sample is valid (the kernel's status says so); ``target``: the ``out=``
    array the outputs were written into (returned itself)."""
    if target is not None:
        return Masked(target, np.ones(batch, dtype=bool)) if errors == "mask" else target
    values = [out[o].reshape(batch + out[o].shape[1:]) for o in r.entry.outputs]
    value = r.entry.combine(*values) if r.entry.combine else values[0]
    return Masked(value, np.ones(batch, dtype=bool)) if errors == "mask" else value


_LIMIT = np.uint8(STATUS_BITS["limit"])  # the joint-limit bit of the C status
_NOT_LIMIT = np.uint8(0xFF & ~STATUS_BITS["limit"])  # the other bits

_CACHE: dict[str, Mechanism] = {}


def get(name_or_path: str | Path) -> Mechanism:
    """A cached :class:`Mechanism` (loaded once per process).

    Parameters
    ----------
    name_or_path : str or path
        As for :class:`Mechanism`.

    Returns
    -------
    Mechanism
    """
    key = str(name_or_path)
    if key not in _CACHE:
        _CACHE[key] = Mechanism(name_or_path)
    return _CACHE[key]
