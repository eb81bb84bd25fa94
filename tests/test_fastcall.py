"""The bound evaluators' compiled call (issue 29, item 4): ``runtime.c_call_slots``' CPython
extension copies float64 inputs of the bound shape and calls the packed status function; anything
else takes the Python path.  The oracle is the ctypes path of the same bound evaluator (the
extension switched off) and the ordinary API: the same values, masks and errors for every kind
of input, the extension's own refusals included."""

from __future__ import annotations

import numpy as np
import pytest

from parakin.mechanism import get

M = get("prs3")
G, GD, GDD = np.array([0.1, 0.05, 0.665]), np.array([0.1, -0.2, 0.05]), np.array([1.0, 0.5, -0.3])


def _pair(method, **kw):
    fast, slow = M.bind(method, backend="c", **kw), M.bind(method, backend="c", **kw)
    assert fast._fast is not None  # (this machine has Python's headers: the extension is built)
    slow._fast = None  # the ctypes call
    return fast, slow


def _outcome(call):
    try:
        res = call()
    except Exception as exc:  # (the two paths must raise the same class with the same words)
        return type(exc), str(exc)
    if hasattr(res, "valid"):
        return np.array(res.value, copy=True), np.array(res.valid, copy=True)
    return tuple(np.array(x, copy=True) for x in res) if isinstance(res, tuple) else np.array(res, copy=True)


def _same(a, b):
    if isinstance(a, tuple) and a and isinstance(a[0], type):
        assert a == b
        return
    for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,), strict=True):
        np.testing.assert_array_equal(x, y)


INPUTS = {
    "float64 arrays": (G, GD, GDD),
    "lists": (G.tolist(), GD.tolist(), GDD.tolist()),
    "float32": (G.astype(np.float32), GD, GDD),
    "non-contiguous": (np.repeat(G, 2)[::2], GD, GDD),
    "NaN": (np.array([0.1, np.nan, 0.665]), GD, GDD),
    "unreachable": (np.array([0.1, 2.4, 0.665]), GD, GDD),
    "wrong shape": (np.zeros(4), GD, GDD),
    "too few": (G, GD),
    "too many": (G, GD, GDD, GDD),
    "a 0-d array": (np.float64(0.1), GD, GDD),
}


@pytest.mark.parametrize("errors", ["raise", "mask"])
@pytest.mark.parametrize("case", sorted(INPUTS))
def test_the_extension_gives_what_the_ctypes_path_gives(case, errors):
    fast, slow = _pair("inverse_acceleration", errors=errors)
    args = INPUTS[case]
    _same(_outcome(lambda: fast(*args)), _outcome(lambda: slow(*args)))
    # and after it, an ordinary call is still right (no input left behind in a buffer)
    _same(_outcome(lambda: fast(G, GD, GDD)), _outcome(lambda: M.inverse_acceleration(G, GD, GDD, errors=errors)))


def test_optional_inputs_left_out_are_zeros_after_a_call_that_gave_them():
    fast, slow = _pair("inverse_dynamics")
    force, moment = np.array([1.0, -2.0, 30.0]), np.array([0.1, 0.2, -0.3])
    for f in (fast, slow):
        with_wrench = f(G, GD, GDD, force, moment).force.copy()
        without = f(G, GD, GDD).force.copy()
        np.testing.assert_array_equal(without, M.inverse_dynamics(G, GD, GDD).force)
        np.testing.assert_array_equal(with_wrench, M.inverse_dynamics(G, GD, GDD,
                                                                      wrench=np.concatenate([force, moment])).force)


def test_a_batch_bound_evaluator_takes_the_extension_too():
    fast, slow = _pair("inverse_acceleration", batch=(4,))
    rng = np.random.default_rng(2)
    g = np.column_stack([rng.uniform(-1, 1, 4), rng.uniform(0, 0.6, 4), rng.uniform(0.55, 0.7, 4)])
    gd, gdd = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    np.testing.assert_array_equal(fast(g, gd, gdd), slow(g, gd, gdd))
    np.testing.assert_array_equal(fast(g, gd, gdd), M.inverse_acceleration(g, gd, gdd, backend="c"))
    _same(_outcome(lambda: fast(g[:3], gd[:3], gdd[:3])), _outcome(lambda: slow(g[:3], gd[:3], gdd[:3])))
