"""Preallocated C calls for small batches: buffers, outputs, status and one packed argument, built once.

At one pose the kernel itself takes under a microsecond, but a ctypes call
with a dozen arguments costs about 1 us, reading each NumPy array's address
(``a.ctypes.data``) about 1.3 us and allocating every output and status array
a few tenths more.  A :class:`CallSlot` does all of that once for one
evaluator of one mechanism at one batch shape: it holds the input buffers
(shape ``batch + (k,)``, so that copying a user's array into one also
broadcasts it), the shared inputs (geometry, inertia, gravity), the outputs and
the status bytes, and a ctypes struct with their addresses that the packed
status function of :mod:`parakin.runtime.c_status` reads.  A call copies the inputs in
(about 0.2 us per array) and makes one ctypes call with one prebuilt pointer.

Two users:

* :class:`parakin.bound.BoundEvaluator` owns one slot (its outputs are the
  returned buffers);
* the ordinary API (``Mechanism.evaluate``) at batches of at most
  :data:`SMALL_BATCH` samples on backend 'c' takes a slot from a per-thread
  cache (:func:`slot`) and returns copies of its outputs when every status is
  0; otherwise it evaluates again by the general path, whose validity and
  accuracy decisions word the errors (so there is one validation policy).

With :meth:`CallSlot.set_limits` the same call decides the joint limits too
(bit 64 of the status: the mechanism's ``limit_check`` kernel runs inside the
status function, :mod:`parakin.runtime.c_status`), so a call beyond no limit is still
one ctypes call.

A slot is not thread safe (the cache is per thread); inputs must have passed
:func:`parakin.inputs.checked_batch` (or the bound evaluator's equivalent
check) before they are copied in.
"""

from __future__ import annotations

import ctypes
import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from parakin.errors import CompilerUnavailableError
from parakin.runtime import artifacts, c_build, c_sources, c_status
from parakin.runtime import c_status as _status
from parakin.runtime.memo import loaded, on_clear

__all__ = ["FASTCALL", "SMALL_BATCH", "CallSlot", "fastcall_module", "slot"]

# Up to this many samples the ordinary API on backend 'c' uses a cached slot (above it the
# buffers' copies and the cache's memory stop paying: allocation is then a small part of a call)
SMALL_BATCH = 1024
_SLOTS_PER_THREAD = 16  # most recently used (mechanism, evaluator, batch shape) kept per thread


# The bound evaluators' call without ctypes (issue 29): a CPython extension, compiled once per
# machine and interpreter, whose ``call(slot, *inputs)`` (METH_FASTCALL) copies each input into
# its buffer when it is a C-contiguous float64 buffer of exactly the bound shape and calls the
# packed status function; -1 (nothing called) for anything else, which takes the Python path
# (its conversions and errors).  ~0.1 us instead of ctypes' ~0.5 plus ~0.25 per NumPy copy.
FASTCALL = "_parakin_fastcall"
_FASTCALL_C = b"""#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

#define MAX_IN 8
#define MAX_DIM 8
typedef int (*packed_fn)(void *);
typedef struct {
    packed_fn fn; void *arg; Py_ssize_t n_in;
    char *buf[MAX_IN]; Py_ssize_t nbytes[MAX_IN]; int ndim[MAX_IN]; Py_ssize_t shape[MAX_IN][MAX_DIM];
} slot_t;

static void slot_free(PyObject *cap) { PyMem_Free(PyCapsule_GetPointer(cap, "parakin.slot")); }

/* make(fn, arg, buffers, shapes): fn and arg addresses (int), the input buffers' addresses and
   shapes (tuples); the caller keeps every buffer alive as long as the capsule */
static PyObject *make(PyObject *self, PyObject *args) {
    PyObject *fn, *arg, *bufs, *shapes;
    if (!PyArg_ParseTuple(args, "OOO!O!", &fn, &arg, &PyTuple_Type, &bufs, &PyTuple_Type, &shapes)) return NULL;
    Py_ssize_t n = PyTuple_GET_SIZE(bufs);
    if (n > MAX_IN || PyTuple_GET_SIZE(shapes) != n) { PyErr_SetString(PyExc_ValueError, "too many inputs"); return NULL; }
    slot_t *s = PyMem_Calloc(1, sizeof(slot_t));
    if (!s) return PyErr_NoMemory();
    s->fn = (packed_fn)PyLong_AsVoidPtr(fn); s->arg = PyLong_AsVoidPtr(arg); s->n_in = n;
    for (Py_ssize_t i = 0; i < n; ++i) {
        PyObject *sh = PyTuple_GET_ITEM(shapes, i);
        s->buf[i] = PyLong_AsVoidPtr(PyTuple_GET_ITEM(bufs, i));
        if (!PyTuple_Check(sh) || PyTuple_GET_SIZE(sh) > MAX_DIM) { PyMem_Free(s); PyErr_SetString(PyExc_ValueError, "bad shape"); return NULL; }
        s->ndim[i] = (int)PyTuple_GET_SIZE(sh);
        Py_ssize_t bytes = 8;
        for (int d = 0; d < s->ndim[i]; ++d) { s->shape[i][d] = PyLong_AsSsize_t(PyTuple_GET_ITEM(sh, d)); bytes *= s->shape[i][d]; }
        s->nbytes[i] = bytes;
    }
    if (PyErr_Occurred()) { PyMem_Free(s); return NULL; }
    return PyCapsule_New(s, "parakin.slot", slot_free);
}

/* call(slot, *inputs): the packed function's status count, or -1 (nothing called) when an input
   is not a matching float64 buffer or there are more inputs than buffers; fewer inputs fill the
   first buffers only (the caller keeps the others zero: optional inputs left out) */
static PyObject *call(PyObject *self, PyObject *const *a, Py_ssize_t nargs) {
    if (nargs < 1) { PyErr_SetString(PyExc_TypeError, "call(slot, *inputs)"); return NULL; }
    slot_t *s = PyCapsule_GetPointer(a[0], "parakin.slot");
    if (!s) return NULL;
    if (nargs - 1 > s->n_in) return PyLong_FromLong(-1);
    for (Py_ssize_t i = 0; i < nargs - 1; ++i) {
        Py_buffer v;
        if (PyObject_GetBuffer(a[1 + i], &v, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) { PyErr_Clear(); return PyLong_FromLong(-1); }
        int ok = v.format && v.format[0] == 'd' && v.format[1] == 0 && v.itemsize == 8 && v.len == s->nbytes[i]
                 && v.ndim == s->ndim[i];
        for (int d = 0; ok && d < v.ndim; ++d) ok = v.shape[d] == s->shape[i][d];
        if (ok) memcpy(s->buf[i], v.buf, (size_t)v.len);
        PyBuffer_Release(&v);
        if (!ok) return PyLong_FromLong(-1);
    }
    return PyLong_FromLong(s->fn(s->arg));
}

static PyMethodDef methods[] = {
    {"make", make, METH_VARARGS, "make(fn, arg, buffers, shapes) -> slot"},
    {"call", (PyCFunction)(void (*)(void))call, METH_FASTCALL, "call(slot, *inputs) -> status count, or -1"},
    {NULL, NULL, 0, NULL}};
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_parakin_fastcall", NULL, -1, methods};
PyMODINIT_FUNC PyInit__parakin_fastcall(void) { return PyModule_Create(&module); }
"""


def fastcall_module():
    """The extension of :data:`_FASTCALL_C` (compiled at first use, cached), or None where this
    interpreter has no headers."""
    return c_build.python_extension(FASTCALL, _FASTCALL_C)


@loaded
def _packed_type(n_in: int, n_out: int) -> type:
    """The ctypes Structure of the packed status function (the C struct of parakin.runtime.c_status)."""
    return type(f"Packed_{n_in}_{n_out}", (ctypes.Structure,), {"_fields_": [
        ("n", ctypes.c_long), ("inp", ctypes.c_void_p * n_in), ("out", ctypes.c_void_p * n_out),
        ("tol", ctypes.c_double), ("screen", ctypes.c_double), ("length", ctypes.c_double),
        ("accuracy", ctypes.c_long), ("status", ctypes.c_void_p), ("check_limits", ctypes.c_void_p)]})


@loaded
def _packed_function(mechanism: str, name: str):
    """The packed status function, without argtypes (the one argument is a prebuilt c_void_p)."""
    lib = c_build.c_library(mechanism, name).lib  # compiles on first use
    fn = getattr(lib, _status.packed_symbol(f"parakin_{artifacts.stem(mechanism)}_", name))
    fn.restype, fn.argtypes = ctypes.c_int, None
    return fn


class CallSlot:
    """One evaluator of one mechanism at one batch shape, with every buffer preallocated.

    Parameters
    ----------
    mechanism : str
        The mechanism's key (built-in name or generated folder).
    name : str
        The generated evaluator.
    batch : tuple of int
        The batch shape (at least one sample).
    with_c : bool
        Whether to load the compiled kernel (False: buffers only, for another backend).

    Attributes
    ----------
    inputs : dict of str to ndarray
        Batched inputs, shape ``batch + (k,)``, in the evaluator's order.
    shared : dict of str to ndarray
        Inputs shared by the batch (``geometry``, ``inertia``, ...), flat.
    outputs : dict of str to ndarray
        Every output port, shape ``(n,) + port shape`` (the evaluator's layout).
    views : dict of str to ndarray
        The same memory as ``batch + port shape``.
    status : ndarray of uint8, shape (n,)
    """

    def __init__(self, mechanism: str, name: str, batch: tuple[int, ...], with_c: bool = True) -> None:
        sig = artifacts.signature(name, mechanism)
        n = math.prod(batch)
        self.batch, self.n = batch, n
        self.inputs: dict[str, np.ndarray] = {}
        self.shared: dict[str, np.ndarray] = {}
        ordered = []
        for p, shape in sig["inputs"]:
            if p in c_status.SHARED:
                self.shared[p] = arr = np.zeros(math.prod(shape))
            else:  # (k,) per sample, as parakin.core.evaluator_table.resolve counts it
                self.inputs[p] = arr = np.zeros(batch + (int(shape[0]) if shape else 1,))
            ordered.append(arr)
        self.outputs = {o: np.empty((n,) + tuple(s)) for o, s in sig["outputs"]}
        self.views = {o: a.reshape(batch + a.shape[1:]) for o, a in self.outputs.items()}
        self.status = np.zeros(n, dtype=np.uint8)
        self._geo: tuple[float, ...] | None = None
        self._params: tuple[float, float, float, bool] | None = None
        self.limits: np.ndarray | None = None  # the limit kernel's limits (set_limits); None: no bit 64
        self._limits_from: np.ndarray | None = None  # the array they were copied from
        self._has_limit_bit = c_sources.has_limit_bit(mechanism, name)
        self.fn = self.arg = None
        if with_c:
            self.fn = _packed_function(mechanism, name)
            self._args = _packed_type(len(ordered), len(self.outputs))(
                n, tuple(a.ctypes.data for a in ordered), tuple(a.ctypes.data for a in self.outputs.values()),
                0.0, 0.0, 1.0, 0, self.status.ctypes.data)
            self.arg = ctypes.c_void_p(ctypes.addressof(self._args))  # one prebuilt argument
        self.fast = None  # (fast_slot: the extension's capsule for this slot)

    def fast_slot(self, names: tuple[str, ...]):
        """``(call, handle)`` of the compiled extension for this slot, the inputs ``names`` in that
        order (``call(handle, *inputs)``: see :data:`FASTCALL`), made once; None without the kernel,
        the interpreter's headers, or where the extension does not compile (the ctypes path stays)."""
        if self.fast is None and self.fn is not None:
            try:
                ext = fastcall_module()
            except CompilerUnavailableError:
                return None
            if ext is not None:
                fn = ctypes.cast(self.fn, ctypes.c_void_p).value
                bufs = [self.inputs[k] for k in names]
                self.fast = (ext.call, ext.make(fn, ctypes.addressof(self._args), tuple(b.ctypes.data for b in bufs),
                                                 tuple(b.shape for b in bufs)))
        return self.fast

    def set_geometry(self, geo: tuple[float, ...]) -> None:
        """Copy the parameter values in (only when they changed: a tuple comparison)."""
        if geo != self._geo:
            self.shared["geometry"][:] = geo
            self._geo = tuple(geo)

    def set_limits(self, limits: np.ndarray | None) -> None:
        """The joint limits the status checks in the same call (bit 64; flat, the limit kernel's
        ``limits`` input), or None: none.  Copied in unless ``limits`` is the array of the last
        call (so pass a new array, or one never changed, such as the description's default).

        Raises
        ------
        ValueError
            The evaluator's status has no joint-limit bit (it takes no pose)."""
        if limits is self._limits_from:  # (the same array as the last call: the control loop's case)
            return
        self._limits_from = limits
        if limits is None:
            self.limits = None
            if self.fn is not None:
                self._args.check_limits = None
            return
        if not self._has_limit_bit:
            raise ValueError("this evaluator's status has no joint-limit bit")
        if self.limits is None or self.limits.shape != limits.shape:
            self.limits = np.array(limits, dtype=float)
            if self.fn is not None:
                self._args.check_limits = self.limits.ctypes.data
        else:
            self.limits[...] = limits

    def set_parameters(self, tol: float, screen: float, length: float, accuracy: bool) -> None:
        """The status screen's parameters (see :mod:`parakin.runtime.c_status`)."""
        params = (tol, screen, length, accuracy)
        if params != self._params:
            a = self._args
            a.tol, a.screen, a.length, a.accuracy = float(tol), float(screen), float(length), int(accuracy)
            self._params = params

    def run(self, arrays: dict[str, np.ndarray], shared: dict[str, Any]) -> int:
        """Copy the inputs in (broadcasting them to the batch; a batched input missing from
        ``arrays`` is zero) and the shared ones, evaluate; returns the number of samples whose
        status is not 0."""
        for p, buf in self.inputs.items():
            x = arrays.get(p)
            if x is None:
                buf.fill(0.0)
            else:
                buf[...] = x
        for p, v in shared.items():
            self.shared[p][...] = v
        return self.fn(self.arg)


class _Slots(threading.local):
    def __init__(self) -> None:
        self.lru: OrderedDict = OrderedDict()
        self.generation = _generation


_generation = 0  # counts clear_caches(): another thread's slots of older kernels are dropped too
_local = _Slots()


def slot(mechanism: str, name: str, batch: tuple[int, ...]) -> CallSlot:
    """This thread's slot for (mechanism, evaluator, batch shape), made on first use.

    Parameters
    ----------
    mechanism, name : str
        The mechanism's key and the generated evaluator.
    batch : tuple of int
        The batch shape.

    Returns
    -------
    CallSlot
    """
    local = _local
    if local.generation != _generation:
        local.lru.clear()
        local.generation = _generation
    lru = local.lru
    key = (mechanism, name, batch)
    s = lru.get(key)
    if s is None:
        s = lru[key] = CallSlot(mechanism, name, batch)
        if len(lru) > _SLOTS_PER_THREAD:
            lru.popitem(last=False)
    else:
        lru.move_to_end(key)
    return s


@on_clear
def _forget_slots() -> None:
    """Forget every thread's slots at the next call of :func:`slot` (after swapping generated files)."""
    global _generation
    _generation += 1
