"""Bound evaluators: one method, mechanism, geometry (and inertia) and backend, bound once for a control loop.

A computed-torque controller evaluates the same function for one pose every
0.1-1 ms.  The ordinary API checks its options, the geometry, the shapes and
the values of every argument and reduces the evaluator's diagnostic outputs in
NumPy at each call; a :class:`BoundEvaluator` does all that it can once, at
binding: it resolves the evaluator, checks the options and the geometry,
computes the shared inputs (inertia, gravity), preallocates the input, output
and status buffers and the one packed ctypes argument (:mod:`parakin.runtime.c_call_slots`).  A call copies the
inputs into place, runs the kernel and its per-sample status
(:mod:`parakin.runtime.c_status`), and when every status is 0 returns the preallocated
outputs.  When a status is not 0 -- an unreachable pose, a singularity, an
overflow, a sample for the accuracy estimate, a non-finite input -- the call is
evaluated again by the ordinary API, which raises its error or masks, with its
messages: the validation semantics are those of the ordinary API.

Example::

    ia = prs3.bind("inverse_acceleration")          # one pose, backend 'c'
    q_a_ddot = ia(g, g_dot, g_ddot)                 # (3,), reused by the next call
"""

from __future__ import annotations

import ctypes
import math
import threading
from typing import TYPE_CHECKING, Any

import numpy as np

from parakin.core.evaluator_table import EVALUATORS, resolve
from parakin.core.validity import DEFAULT_SINGULARITY_TOL, check_options
from parakin.dynamics import evaluator_inputs as _dyn
from parakin.inputs import real_array
from parakin.kinematics.continuity import StartChart
from parakin.kinematics.newton import newton_options
from parakin.results import ForwardMotion, Masked
from parakin.runtime import c_forward as forward_c
from parakin.runtime import evaluators as ev
from parakin.runtime.c_call_slots import CallSlot
from parakin.runtime.evaluators import DEFAULT_BACKEND
from parakin.runtime.tolerances import FORWARD_MAX_ITERATIONS, FORWARD_TOL
from parakin.runtime.tolerances import SCREEN as _SCREEN
from parakin.stiffness import generated as _stiff

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["BoundEvaluator", "BoundForwardKinematics", "BoundForwardMotion"]

_DYNAMICS = ("inverse_dynamics", "dynamics_regressor")
_MOTION_EQUATIONS = ("mass_matrix", "equations_of_motion")  # (M, M_g) and (M, h, M_g, h_g)
_F64 = np.dtype(np.float64)
_ND = np.ndarray
_ident = threading.get_ident
_claim_lock = threading.Lock()


class _OneThread:
    """A bound evaluator's owner check: the first thread that calls it owns it (its buffers
    are the results it returns, so a second thread would overwrite them under the first's
    feet); a call from another thread while the owner lives is a RuntimeError.  The check
    at each call is one ``threading.get_ident()`` and a comparison (25-60 ns measured, against
    a bound call of about 2 us)."""

    _owner: int | None = None
    _owner_thread: threading.Thread | None = None

    def _claim(self) -> None:
        """The slow path of the check: the first call, or a call from another thread."""
        with _claim_lock:
            owner = self._owner_thread
            if owner is not None and owner.is_alive() and self._owner != _ident():
                raise RuntimeError(f"{self!r} is used by two threads ({owner.name} and "
                                   f"{threading.current_thread().name}): it is not thread safe; bind one per thread")
            self._owner_thread, self._owner = threading.current_thread(), _ident()  # (a finished owner: handed over)


class BoundEvaluator(_OneThread):
    """A method of a mechanism bound to its geometry, backend and batch shape.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    method : str
        A method evaluated by one generated evaluator (a key of
        :data:`parakin.core.evaluator_table.EVALUATORS`: ``'inverse_acceleration'``,
        ``'inverse_dynamics'``, ``'jacobian'``, ...; ``'mass_matrix'`` gives ``(M, M_g)`` at g and
        ``'equations_of_motion'`` ``(M, h, M_g, h_g)`` at g, g_dot and the optional wrench).
    batch : tuple of int or int, optional
        The batch shape of every call (default ``()``: one pose, inputs of shape (k,)).
    geometry, errors, singularity_tol
        As for the ordinary method.
    backend : {'auto', 'c', 'numpy', 'casadi'}
        Default 'auto' ('c' where a C compiler works: the only one with the in-kernel status; the
        others call the ordinary method).
    inertia, gravity
        As for :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (dynamics only).
    compliance
        As for :meth:`~parakin.mechanism.Mechanism.stiffness` (``'stiffness'`` only; a sample the
        kernel's status does not accept takes the ordinary method).
    limits
        The joint limits, as for the ordinary method (None: the description's; False: none).
        On backend 'c' the kernel's status decides them in the same call (bit 64 of
        :mod:`parakin.runtime.c_status`); a pose beyond a limit takes the ordinary method's check.

    Attributes
    ----------
    inputs : tuple of str
        The positional arguments of a call, in order (each of shape ``batch + (k,)``);
        trailing optional ones (the external wrench) may be left out (zeros).

    Raises
    ------
    ValueError
        An unknown method, bad options, geometry, inertia or gravity (the ordinary API's messages).

    Notes
    -----
    The returned arrays are the evaluator's buffers, overwritten by the next call
    (copy them to keep them, or pass ``out=``).  Not thread safe: bind one per thread (the
    first thread that calls it owns it; a call from another thread while that one lives is a
    RuntimeError).
    """

    def __init__(self, mech: MechanismLike, method: str, batch: tuple[int, ...] | int = (), *, geometry: Any = None,
                 backend: str = DEFAULT_BACKEND, errors: str = "raise", singularity_tol: float = DEFAULT_SINGULARITY_TOL,
                 inertia: Any = None, gravity: Any = None, limits: Any = None, compliance: Any = None) -> None:
        if method not in EVALUATORS:
            raise ValueError(f"bind: method must be one of {', '.join(sorted([*EVALUATORS, 'forward_kinematics', 'forward_motion', 'forward_dynamics']))}, "
                             f"got {method!r}")
        backend = check_options(method, backend, errors, singularity_tol)
        batch = _batch_shape(batch)
        self.mech, self.method, self.batch, self.backend = mech, method, batch, backend
        self.errors, self.tol, self._geometry_arg = errors, float(singularity_tol), geometry
        self._limits_arg = limits
        r = resolve(method, mech.key)
        self._r = r
        geo = mech.geometry_values(method, geometry)
        self._shared_fn = None
        if method in _DYNAMICS:
            self._shared_fn = (_dyn.shared_inputs(mech, method, inertia, gravity) if method == "inverse_dynamics"
                               else _dyn.shared_inputs(mech, method, gravity=gravity, with_inertia=False))
        elif method in _MOTION_EQUATIONS:  # (mass_matrix takes no gravity: its slot has no buffer for it)
            both = _dyn.shared_inputs(mech, method, inertia, gravity)
            self._shared_fn = both if method == "equations_of_motion" else (lambda geo: {"inertia": both(geo)["inertia"]})
        elif inertia is not None or gravity is not None:
            raise ValueError(f"bind: {method} takes no inertia or gravity")
        self._compliance_arg = compliance
        if method == "stiffness":
            self._shared_fn = _stiff.bound_inputs(mech, geometry, compliance)
        elif compliance is not None:
            raise ValueError(f"bind: {method} takes no compliance")
        shared = self._shared_fn(dict(zip(mech.parameters, geo, strict=True))) if self._shared_fn else {}
        self.inputs = tuple(k for k, _ in r.inputs)
        self._required = sum(1 for k in self.inputs if k not in r.entry.optional)
        # the buffers, outputs, status and (backend 'c') the one packed argument of the kernel's
        # status function, built once (parakin.runtime.c_call_slots)
        slot = CallSlot(mech.key, r.entry.evaluator, batch, with_c=backend == "c")
        slot.set_geometry(geo)
        for k, v in shared.items():
            slot.shared[k][...] = v
        self._slot, self._n = slot, slot.n
        self._in = slot.inputs
        self._bufs = tuple(self._in[k] for k in self.inputs)
        self._shapes = tuple(b.shape for b in self._bufs)
        self._views = [slot.views[o] for o in r.entry.outputs]
        value = r.entry.combine(*self._views) if r.entry.combine else self._views[0]
        self._value = Masked(value, np.ones(batch, dtype=bool)) if errors == "mask" else value
        self._fn = self._arg = self._fast = None
        self._written = 0  # buffers beyond the first _written ones hold zeros
        if backend == "c":
            slot.set_parameters(self.tol, _SCREEN, mech.characteristic_length(geo), r.accuracy)
            slot.set_limits(_limit_vector(mech, r, limits))
            self._fn, self._arg = slot.fn, slot.arg
            self._fast = slot.fast_slot(self.inputs)  # (None: the ctypes call below)

    def __repr__(self) -> str:
        return (f"BoundEvaluator({self.mech.name}.{self.method}, batch={self.batch}, backend={self.backend!r}, "
                f"errors={self.errors!r})")

    def _take(self, buf: np.ndarray, x: Any) -> None:
        """Copy argument ``x`` into its buffer (the ordinary API's refusals for anything but float64 arrays)."""
        name = self.inputs[next(k for k, b in enumerate(self._bufs) if b is buf)]
        arr = real_array(x, name, self.method, (buf.shape[-1],))
        if arr.shape != buf.shape:
            raise ValueError(f"{self.method}: {name} must have shape {buf.shape} (the bound batch shape "
                             f"{self.batch}), got shape {arr.shape}")
        buf[...] = arr

    def __call__(self, *args: Any, out: Any = None) -> Any:
        """Evaluate at the given inputs.

        Parameters
        ----------
        *args : array_like
            The inputs named by :attr:`inputs`, each of shape ``batch + (k,)``, SI units.
        out : ndarray or tuple of ndarray, optional
            Arrays (the method's outputs' shapes) to copy the result into; returned instead.

        Returns
        -------
        object
            What the ordinary method returns (the buffers; ``Masked`` with ``errors='mask'``).

        Raises
        ------
        ValueError, UnreachablePoseError, SingularConfigurationError, JointLimitError
            As the ordinary method (a wrong number of arguments or shapes too).
        RuntimeError
            Called from a second thread while the first lives (bind one per thread).
        """
        if _ident() != self._owner:
            self._claim()
        bufs = self._bufs
        given = len(args)
        fast = self._fast
        if fast is not None and self._required <= given <= len(bufs):  # the extension: copies and the call in C
            if given < self._written:  # optional inputs left out: zeros (where an earlier call wrote values)
                for buf in bufs[given:self._written]:
                    buf.fill(0.0)
                self._written = given
            bad = fast[0](fast[1], *args)
            if bad >= 0:  # (-1: an input it does not take as it is; the path below converts or refuses it)
                self._written = given
                result = self._value if bad == 0 else self._slow()
                return result if out is None else self._copy_out(result, out)
        if given > len(bufs) or given < self._required:
            raise ValueError(f"{self.method}: takes the inputs {', '.join(self.inputs)} "
                             f"({self._required} required), got {given}")
        # the control loop's case inlined: float64 arrays of the bound shape are copied as they are
        # (the kernel's status screens their values: non-finite ones take the slow path)
        for buf, shape, x in zip(bufs, self._shapes, args):
            if type(x) is _ND and x.dtype is _F64 and x.shape == shape:
                buf[...] = x
            else:
                self._take(buf, x)
        if given < self._written:  # optional inputs left out: zeros (where an earlier call wrote values)
            for buf in bufs[given:self._written]:
                buf.fill(0.0)
        self._written = given
        # the fast C path (the kernel and its status on the slot's buffers), else the ordinary one
        if self._fn is None or self._fn(self._arg):
            result = self._slow()
        else:
            result = self._value
        if out is not None:
            return self._copy_out(result, out)
        return result

    def _slow(self) -> Any:
        """The ordinary API on the same inputs: its errors, masks and messages."""
        named = {k: self._in[k] for k in self.inputs}
        if self.method == "stiffness":  # the model decides what the kernel's status did not accept
            res = self.mech.stiffness(named["g"], compliance=self._compliance_arg, geometry=self._geometry_arg,
                                      backend=self.backend, errors=self.errors, limits=self._limits_arg)
            return _into_buffers(res, self.errors, self._views, True, self._value)
        res = self.mech.evaluate(self.method, named, self._geometry_arg, self.backend, self.errors, self.tol,
                                  shared=self._shared_fn, limits=self._limits_arg)
        return _into_buffers(res, self.errors, self._views, self._r.entry.combine is None, self._value)

    def _copy_out(self, result: Any, out: Any) -> Any:
        value = result.value if self.errors == "mask" else result
        values = [value] if self._r.entry.combine is None else list(value)
        targets = [out] if self._r.entry.combine is None else list(out)
        if len(targets) != len(values):
            raise ValueError(f"{self.method}: out must hold {len(values)} array(s)")
        for t, v in zip(targets, values, strict=True):
            if not isinstance(t, np.ndarray) or t.shape != v.shape or t.dtype != np.float64:
                raise ValueError(f"{self.method}: out arrays must be float64 of shape {v.shape}")
            np.copyto(t, v)
        res = out if self._r.entry.combine is None else (
            self._r.entry.combine(*targets) if self._r.entry.combine else targets[0])
        return Masked(res, result.valid) if self.errors == "mask" else res


class BoundForwardKinematics(_OneThread):
    """Forward kinematics bound to a mechanism, geometry and batch shape (backend 'c').

    Newton's method of :meth:`~parakin.mechanism.Mechanism.forward_kinematics` as the
    generated C kernel (``<name>_forward.c``), with its buffers and its one packed ctypes
    argument built once.  A call takes the actuator positions and, optionally, the initial
    guess (a control loop passes the last pose: a few iterations instead of a dozen); where
    every sample converged it returns the pose buffer, otherwise it evaluates again by the
    ordinary method, which raises its error or masks with its message.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    batch : tuple of int or int, optional
        The batch shape of every call (default ``()``: q of shape (f,)).
    g0 : array_like, shape (n_g,) or batch + (n_g,), optional
        The initial guess when a call gives none (default: the description's home pose).
    geometry, tol, max_iterations, errors, limits
        As for the ordinary method (the kernel checks the joint limits at the poses it finds).
    backend : {'auto', 'c', 'numpy', 'casadi'}
        'auto' (default: 'c' where a C compiler works); the others call the ordinary method (the NumPy reference).
    chart : {'canonical', 'start'}
        The chart of the poses returned: the description's canonical one (default, as the
        ordinary method: the 3-PRS's psi in (-pi, pi]), or the chart of each call's initial
        guess (:func:`parakin.kinematics.continuity.continuous_with`: a warm-started loop whose
        psi runs from 0 to 2 pi gets 2 pi, not 0).

    Attributes
    ----------
    inputs : tuple of str
        ``('q', 'g0')``; ``g0`` may be left out.

    Raises
    ------
    ValueError
        Bad options, geometry, limits or g0 (the ordinary API's messages).

    Notes
    -----
    The returned array is the evaluator's buffer, overwritten by the next call.  Not thread
    safe: bind one per thread (a call from a second thread is a RuntimeError, as for
    :class:`BoundEvaluator`).
    """

    method = "forward_kinematics"
    inputs = ("q", "g0")

    def __init__(self, mech: MechanismLike, batch: tuple[int, ...] | int = (), *, geometry: Any = None,
                 g0: Any = None, tol: float = FORWARD_TOL, max_iterations: int = FORWARD_MAX_ITERATIONS, errors: str = "raise",
                 backend: str = DEFAULT_BACKEND, limits: Any = None, chart: str = "canonical") -> None:
        func = self.method
        backend = check_options(func, backend, errors, 0.0)
        if chart not in ("canonical", "start"):
            raise ValueError(f"bind: chart must be 'canonical' or 'start', got {chart!r}")
        self._start_chart = StartChart(mech) if chart == "start" else None
        tol, max_iterations = newton_options(func, tol, max_iterations)
        batch = _batch_shape(batch)
        self.mech, self.batch, self.backend, self.errors = mech, batch, backend, errors
        self.tol, self.max_iterations, self._geometry_arg = tol, max_iterations, geometry
        ng = len(mech.coordinates)
        n = math.prod(batch)
        self._q = np.zeros(batch + (mech.f,))
        self._g0, self._g0_default = _initial_guess(mech, g0, batch, func)
        self._geo = np.array(mech.geometry_values(func, geometry), dtype=float)
        self._limits_arg = limits
        self._lim = mech.limit_vector("bind", limits, strict=True)
        self._g = np.zeros(batch + (ng,))
        self._res = np.zeros(n)
        self._status = np.zeros(n, dtype=np.int32)
        self._value = Masked(self._g, np.ones(batch, dtype=bool)) if errors == "mask" else self._g
        self._fn = self._arg = None
        if backend == "c":
            self._fn = forward_c.packed_kernel(mech.key)  # compiles on first use
            self._args = forward_c.Packed(n, self._q.ctypes.data, self._g0.ctypes.data, self._geo.ctypes.data,
                                          self.tol, max_iterations, self._g.ctypes.data, self._res.ctypes.data,
                                          self._status.ctypes.data,
                                          self._lim.ctypes.data if self._lim is not None else None)
            self._arg = ctypes.c_void_p(ctypes.addressof(self._args))
        self._own_g0 = True  # the g0 buffer holds the default

    def __repr__(self) -> str:
        return f"BoundForwardKinematics({self.mech.name}, batch={self.batch}, backend={self.backend!r})"

    def _copy(self, buf: np.ndarray, x: Any, name: str) -> None:
        if type(x) is _ND and x.dtype is _F64 and x.shape == buf.shape:
            buf[...] = x
            return
        arr = real_array(x, name, self.method, (buf.shape[-1],))
        if arr.shape != buf.shape:
            raise ValueError(f"{self.method}: {name} must have shape {buf.shape} (the bound batch shape "
                             f"{self.batch}), got shape {arr.shape}")
        buf[...] = arr

    def __call__(self, q: Any, g0: Any = None) -> Any:
        """Solve for the pose.

        Parameters
        ----------
        q : array_like, shape batch + (f,)
            Actuator positions [m or rad].
        g0 : array_like, shape batch + (n_g,), optional
            Initial guess (default: the one bound).

        Returns
        -------
        ndarray, shape batch + (n_g,), or Masked
            The pose in the canonical chart, or with ``chart='start'`` in g0's (the buffer,
            overwritten by the next call).

        Raises
        ------
        ValueError
            As the ordinary method (no convergence, bad values or shapes).
        RuntimeError
            Called from a second thread while the first lives (bind one per thread).
        """
        if _ident() != self._owner:
            self._claim()
        self._copy(self._q, q, "q")
        if g0 is not None:
            self._copy(self._g0, g0, "g0")
            self._own_g0 = False
        elif not self._own_g0:
            self._g0[...] = self._g0_default
            self._own_g0 = True
        result = self._value if self._fn is not None and not self._fn(self._arg) else self._slow()
        if self._start_chart is not None:  # (NaN of masked samples stays NaN)
            self._start_chart(self._g, self._g0)
        return result

    def _slow(self) -> Any:
        """A sample did not converge (or a non-finite input): the ordinary method's error or mask."""
        res = self.mech.forward_kinematics(self._q, g0=self._g0, geometry=self._geometry_arg, tol=self.tol,
                                           max_iterations=self.max_iterations, errors=self.errors,
                                           backend=self.backend, limits=self._limits_arg)
        return _into_buffers(res, self.errors, (self._g,), True, self._value)


def _limit_vector(mech: MechanismLike, r, limits: Any) -> np.ndarray | None:
    """The flat limits the bound kernel's status checks (bit 64), or None: none to check.

    Raises
    ------
    ValueError
        Bad ``limits`` (at binding, with the ordinary API's message).
    """
    if not r.entry.limits:
        return None
    lim = mech.limit_vector("bind", limits, strict=True)
    if lim is not None and not ev.has_limit_bit(mech.key, r.entry.evaluator):  # (not for the generated evaluators of today)
        raise ValueError(f"bind: {r.entry.evaluator} of {mech.name} has no joint-limit status; "
                         "regenerate its evaluators")
    return lim


class BoundForwardMotion(_OneThread):
    """Forward motion bound to a mechanism, geometry and batch shape (backend 'c'): pose, twist,
    accelerator and ordinary acceleration from the actuator positions, rates and accelerations
    in one C call.

    :meth:`~parakin.mechanism.Mechanism.forward_motion` as the generated kernel
    ``forward_motion_screened`` (``<name>_forward.c``: Newton's method, then the twist and the
    accelerator at the pose found), with its buffers and one packed ctypes argument built
    once.  The kernel also returns, per sample, every check of the ordinary method as status
    bits -- convergence, the joint limits at the pose, the validity and accuracy screens of
    the twist and the accelerator, and how well q determines the pose (Newton's next step);
    where every status is 0 the call returns the buffers, otherwise it evaluates again by the
    ordinary method, which raises its error or masks with its message.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    batch : tuple of int or int, optional
        The batch shape of every call (default ``()``: q of shape (f,)).
    g0 : array_like, shape (n_g,) or batch + (n_g,), optional
        The initial guess when a call gives none (default: the description's home pose).
    geometry, tol, errors, singularity_tol, limits
        As for the ordinary method.
    backend : {'auto', 'c', 'numpy', 'casadi'}
        'auto' (default: 'c' where a C compiler works); the others call the ordinary method.

    Attributes
    ----------
    inputs : tuple of str
        ``('q', 'q_a_dot', 'q_a_ddot', 'g0')``; ``g0`` may be left out.

    Raises
    ------
    ValueError
        Bad options, geometry, limits or g0 (the ordinary API's messages).

    Notes
    -----
    The returned :class:`~parakin.results.ForwardMotion` holds the evaluator's buffers,
    overwritten by the next call.  Not thread safe: bind one per thread (a call from a
    second thread is a RuntimeError, as for :class:`BoundEvaluator`).
    """

    method = "forward_motion"
    inputs = ("q", "q_a_dot", "q_a_ddot", "g0")

    def __init__(self, mech: MechanismLike, batch: tuple[int, ...] | int = (), *, geometry: Any = None,
                 g0: Any = None, tol: float = FORWARD_TOL, errors: str = "raise", backend: str = DEFAULT_BACKEND,
                 singularity_tol: float = DEFAULT_SINGULARITY_TOL, limits: Any = None) -> None:
        func = self.method
        backend = check_options(func, backend, errors, singularity_tol)
        tol, _ = newton_options(func, tol)
        batch = _batch_shape(batch)
        self.mech, self.batch, self.backend, self.errors = mech, batch, backend, errors
        self.tol, self.singularity_tol = float(tol), float(singularity_tol)
        self._geometry_arg, self._limits_arg = geometry, limits
        ng, f = len(mech.coordinates), mech.f
        n = math.prod(batch)
        self._q, self._qd, self._qdd = (np.zeros(batch + (f,)) for _ in range(3))
        self._g0, self._g0_default = _initial_guess(mech, g0, batch, func)
        geo = mech.geometry_values("forward_kinematics", geometry)
        self._geo = np.array(geo, dtype=float)
        self._lim = mech.limit_vector("bind", limits, strict=True)
        self._params = forward_c.screen_parameters(singularity_tol, mech.characteristic_length(geo))
        self._g = np.zeros(batch + (ng,))
        self._tw, self._A, self._acc = (np.zeros(batch + (6,)) for _ in range(3))
        self._res = np.zeros(n)
        self._status = np.zeros(n, dtype=np.int32)
        motion = ForwardMotion(self._g, self._tw, self._A, self._acc)
        self._value = Masked(motion, np.ones(batch, dtype=bool)) if errors == "mask" else motion
        self._fn = self._arg = None
        if backend == "c":
            self._fn = forward_c.motion_packed_kernel(mech.key)  # compiles on first use
            addr = [a.ctypes.data for a in (self._q, self._qd, self._qdd, self._g0, self._geo)]
            self._args = forward_c.MotionPacked(
                n, *addr, self._lim.ctypes.data if self._lim is not None else 0, self._params.ctypes.data,
                self.tol, FORWARD_MAX_ITERATIONS, *(a.ctypes.data for a in (self._g, self._tw, self._A, self._acc, self._res,
                                                          self._status)), f)
            self._arg = ctypes.c_void_p(ctypes.addressof(self._args))
        self._own_g0 = True  # the g0 buffer holds the default

    def __repr__(self) -> str:
        return f"BoundForwardMotion({self.mech.name}, batch={self.batch}, backend={self.backend!r})"

    _copy = BoundForwardKinematics._copy

    def __call__(self, q: Any, q_a_dot: Any, q_a_ddot: Any, g0: Any = None) -> Any:
        """Solve for the pose and the motion.

        Parameters
        ----------
        q, q_a_dot, q_a_ddot : array_like, shape batch + (f,)
            Actuator positions [m or rad], rates [m/s or rad/s], accelerations [m/s^2 or rad/s^2].
        g0 : array_like, shape batch + (n_g,), optional
            Initial guess (default: the one bound).

        Returns
        -------
        ForwardMotion, or Masked of it
            ``g``, ``twist``, ``accelerator``, ``acceleration`` (the buffers, overwritten by the
            next call).

        Raises
        ------
        ValueError, SingularConfigurationError, JointLimitError
            As the ordinary method.
        RuntimeError
            Called from a second thread while the first lives (bind one per thread).
        """
        if _ident() != self._owner:
            self._claim()
        self._copy(self._q, q, "q")
        self._copy(self._qd, q_a_dot, "q_a_dot")
        self._copy(self._qdd, q_a_ddot, "q_a_ddot")
        if g0 is not None:
            self._copy(self._g0, g0, "g0")
            self._own_g0 = False
        elif not self._own_g0:
            self._g0[...] = self._g0_default
            self._own_g0 = True
        if self._fn is not None and not self._fn(self._arg):
            return self._value
        return self._slow()

    def _slow(self) -> Any:
        """A sample has a status (or a non-finite input): the ordinary method's error or mask."""
        res = self.mech.forward_motion(self._q, self._qd, self._qdd, g0=self._g0, geometry=self._geometry_arg,
                                       tol=self.tol, errors=self.errors, backend=self.backend,
                                       singularity_tol=self.singularity_tol, limits=self._limits_arg)
        return _into_buffers(res, self.errors, (self._g, self._tw, self._A, self._acc), False, self._value)


def _into_buffers(res: Any, errors: str, buffers: Any, single: bool, value: Any) -> Any:
    """The ordinary method's result ``res`` copied into a bound evaluator's output ``buffers``
    (``single``: ``res`` is one array, else a tuple of them in the order of ``buffers``); returns
    the bound result ``value`` over those buffers, with ``res``'s mask when ``errors='mask'``."""
    got = res.value if errors == "mask" else res
    for buf, v in zip(buffers, [got] if single else got, strict=True):
        np.copyto(buf, v)
    return Masked(value.value, res.valid) if errors == "mask" else value


def _initial_guess(mech: MechanismLike, g0: Any, batch: tuple[int, ...], func: str) -> tuple[np.ndarray, np.ndarray]:
    """The bound forward methods' g0 buffer and its default (``g0``, else the home pose), each of
    shape ``batch + (n_g,)``.

    Raises
    ------
    ValueError
        A ``g0`` that is not real and finite or does not broadcast to the batch."""
    ng = len(mech.coordinates)
    g0 = real_array(mech.home_pose if g0 is None else g0, "g0", func, (ng,))
    try:
        default = np.broadcast_to(g0, batch + (ng,)).copy()
    except ValueError:
        raise ValueError(f"{func}: g0 must have shape ({ng},) or {batch + (ng,)} (the bound batch shape "
                         f"{batch}), got shape {g0.shape}") from None
    return default.copy(), default


def _batch_shape(batch: tuple[int, ...] | int) -> tuple[int, ...]:
    batch = (batch,) if isinstance(batch, int) else tuple(batch)
    if not all(isinstance(b, int) and b >= 1 for b in batch):
        raise ValueError(f"bind: batch must be a tuple of positive integers, got {batch!r}")
    return batch
