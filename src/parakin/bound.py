"""Bound evaluators: one method, mechanism, geometry (and inertia) and backend, bound once for a control loop.

A computed-torque controller evaluates the same function for one pose every
0.1-1 ms.  The ordinary API checks its options, the geometry, the shapes and
the values of every argument and reduces the evaluator's diagnostic outputs in
NumPy at each call; a :class:`BoundEvaluator` does all that it can once, at
binding: it resolves the evaluator, checks the options and the geometry,
computes the shared inputs (inertia, gravity), preallocates the input, output
and status buffers and builds the ctypes argument list.  A call copies the
inputs into place, runs the kernel and its per-sample status
(:mod:`parakin._status`), and when every status is 0 returns the preallocated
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
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _evaluators as ev
from . import joint_limits as jl
from .accuracy import _SCREEN
from .evaluator_table import EVALUATORS, resolve
from .inputs import real_array
from .results import Masked
from .validity import DEFAULT_SINGULARITY_TOL, check_options

if TYPE_CHECKING:  # pragma: no cover
    from .mechanism import Mechanism

__all__ = ["BoundEvaluator"]

_DYNAMICS = ("inverse_dynamics", "dynamics_regressor")
_F64 = np.dtype(np.float64)
_copyto = np.copyto


class BoundEvaluator:
    """A method of a mechanism bound to its geometry, backend and batch shape.

    Parameters
    ----------
    mech : Mechanism
        The mechanism.
    method : str
        A method evaluated by one generated evaluator (a key of
        :data:`parakin.evaluator_table.EVALUATORS`: ``'inverse_acceleration'``,
        ``'inverse_dynamics'``, ``'jacobian'``, ...).
    batch : tuple of int or int, optional
        The batch shape of every call (default ``()``: one pose, inputs of shape (k,)).
    geometry, errors, singularity_tol
        As for the ordinary method.
    backend : {'c', 'numpy', 'casadi'}
        Default 'c' (the only one with the in-kernel status; the others call the ordinary method).
    inertia, gravity
        As for :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (dynamics only).
    limits
        The joint limits, as for the ordinary method (None: the description's; False: none).
        On backend 'c' a second kernel, the margins' status, runs after the method's.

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
    (copy them to keep them, or pass ``out=``).  Not thread safe: bind one per thread.
    """

    def __init__(self, mech: Mechanism, method: str, batch: tuple[int, ...] | int = (), *, geometry: Any = None,
                 backend: str = "c", errors: str = "raise", singularity_tol: float = DEFAULT_SINGULARITY_TOL,
                 inertia: Any = None, gravity: Any = None, limits: Any = None) -> None:
        if method not in EVALUATORS:
            raise ValueError(f"bind: method must be one of {', '.join(sorted(EVALUATORS))}, got {method!r}")
        check_options(method, backend, errors, singularity_tol)
        batch = (batch,) if isinstance(batch, int) else tuple(batch)
        if not all(isinstance(b, int) and b >= 1 for b in batch):
            raise ValueError(f"bind: batch must be a tuple of positive integers, got {batch!r}")
        self.mech, self.method, self.batch, self.backend = mech, method, batch, backend
        self.errors, self.tol, self._geometry_arg = errors, float(singularity_tol), geometry
        self._limits_arg = limits
        r = resolve(method, mech.key)
        self._r = r
        geo = mech._geometry(method, geometry)
        self._shared_fn = None
        if method in _DYNAMICS:
            from . import dynamics as _dyn

            self._shared_fn = (_dyn.shared_inputs(mech, method, inertia, gravity) if method == "inverse_dynamics"
                               else _dyn.shared_inputs(mech, method, gravity=gravity, with_inertia=False))
        elif inertia is not None or gravity is not None:
            raise ValueError(f"bind: {method} takes no inertia or gravity")
        shared = self._shared_fn(dict(zip(mech.parameters, geo, strict=True))) if self._shared_fn else {}
        self.inputs = tuple(k for k, _ in r.inputs)
        self._required = sum(1 for k in self.inputs if k not in r.entry.optional)
        n = math.prod(batch)
        self._n = n
        self._in = {k: np.zeros(batch + (size,)) for k, size in r.inputs}
        self._bufs = tuple(self._in[k] for k in self.inputs)
        sig = ev.signature(r.entry.evaluator, mech.key)
        self._out = {o: np.empty((n,) + tuple(s)) for o, s in sig["outputs"]}
        self._views = [self._out[o].reshape(batch + self._out[o].shape[1:]) for o in r.entry.outputs]
        value = r.entry.combine(*self._views) if r.entry.combine else self._views[0]
        self._value = Masked(value, np.ones(batch, dtype=bool)) if errors == "mask" else value
        self._status = np.zeros(n, dtype=np.uint8)
        self._fn = None
        self._lim_fn = None  # the joint limits' status kernel (None: nothing to check)
        if backend == "c":
            self._keep = {"geometry": np.array(geo, dtype=float)}
            self._keep.update({k: np.ascontiguousarray(v, dtype=float) for k, v in shared.items()})
            args: list[Any] = []
            for name, _ in sig["inputs"]:
                arr = self._in[name] if name in self._in else self._keep[name]
                args.append(arr.ctypes.data)
            args += [self._out[o].ctypes.data for o, _ in sig["outputs"]]
            args += [self.tol, _SCREEN, mech._length(geo), int(r.accuracy), self._status.ctypes.data]
            # ctypes objects converted once, and a function pointer without argtypes (no
            # per-call conversion: half the cost of a call with argtypes)
            st = ev._c_function(mech.key, r.entry.evaluator).status  # compiles on first use
            fn = type(st).from_address(ctypes.addressof(st))  # a second pointer to the same symbol
            fn.restype, fn.argtypes = ctypes.c_int, None
            self._fn = fn
            conv = [ctypes.c_long] + [ctypes.c_void_p] * (len(args) - 5) + [ctypes.c_double] * 3 + [ctypes.c_int,
                                                                                                   ctypes.c_void_p]
            self._args = tuple(t(v) for t, v in zip(conv, (n, *args), strict=True))
            lim = jl.bound_check(mech, self._in["g"], geo, limits) if r.entry.limits else None
            if lim is not None:
                self._lim_fn, self._lim_args, self._lim_keep = lim

    def __repr__(self) -> str:
        return (f"BoundEvaluator({self.mech.name}.{self.method}, batch={self.batch}, backend={self.backend!r}, "
                f"errors={self.errors!r})")

    def _take(self, buf: np.ndarray, x: Any) -> None:
        """Copy argument ``x`` into its buffer (the ordinary API's refusals for anything but float64 arrays)."""
        name = self.inputs[next(k for k, b in enumerate(self._bufs) if b is buf)]
        if type(x) is np.ndarray and x.dtype is _F64 and x.shape == buf.shape:  # (`is`: no dtype comparison)
            np.copyto(buf, x)
            return
        arr = real_array(x, name, self.method, (buf.shape[-1],))
        if arr.shape != buf.shape:
            raise ValueError(f"{self.method}: {name} must have shape {buf.shape} (the bound batch shape "
                             f"{self.batch}), got shape {arr.shape}")
        np.copyto(buf, arr)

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
        """
        bufs = self._bufs
        if len(args) == len(bufs):  # the control loop's case, inlined
            for buf, x in zip(bufs, args):
                if type(x) is np.ndarray and x.dtype is _F64 and x.shape == buf.shape:
                    _copyto(buf, x)
                else:
                    self._take(buf, x)
        else:
            if not self._required <= len(args) <= len(bufs):
                raise ValueError(f"{self.method}: takes the inputs {', '.join(self.inputs)} "
                                 f"({self._required} required), got {len(args)}")
            for buf, x in zip(bufs, args):
                self._take(buf, x)
            for buf in bufs[len(args):]:  # optional inputs left out: zeros
                buf.fill(0.0)
        if self._fn is None or self._fn(*self._args) or (self._lim_fn is not None and self._lim_fn(*self._lim_args)):
            result = self._slow()
        else:
            result = self._value
        if out is not None:
            return self._copy_out(result, out)
        return result

    def _slow(self) -> Any:
        """The ordinary API on the same inputs: its errors, masks and messages."""
        named = {k: self._in[k] for k in self.inputs}
        res = self.mech._evaluate(self.method, named, self._geometry_arg, self.backend, self.errors, self.tol,
                                  shared=self._shared_fn, limits=self._limits_arg)
        value = res.value if self.errors == "mask" else res
        values = [value] if self._r.entry.combine is None else list(value)
        for view, v in zip(self._views, values, strict=True):
            np.copyto(view, v)
        if self.errors == "mask":
            return Masked(self._value.value, res.valid)
        return self._value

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
