"""``out=`` on the ordinary API (issue 29, item 2): the result written into the caller's array and
returned as it, bit-equal to the call without it on every path (one pose through the call slot,
a small batch, a batch in cache blocks, two threads, NumPy), with the same checks and errors.
The oracle is the call without ``out`` (its own correctness is the rest of the suite's)."""

from __future__ import annotations

import numpy as np
import pytest

from parakin import JointLimitError, UnreachablePoseError
from parakin.mechanism import get

M = get("prs3")


def _calls(g, gd, gdd):
    return {
        "inverse_kinematics": (lambda **k: M.inverse_kinematics(g, **k), (3,)),
        "jacobian": (lambda **k: M.jacobian(g, **k), (6, 6)),
        "actuator_jacobian": (lambda **k: M.actuator_jacobian(g, **k), (3, 3)),
        "hessian": (lambda **k: M.hessian(g, **k), (6, 6, 6)),
        "twist": (lambda **k: M.twist(g, gd, **k), (6,)),
        "accelerator": (lambda **k: M.accelerator(g, gd, gdd, **k), (6,)),
        "inverse_velocity": (lambda **k: M.inverse_velocity(g, gd, **k), (3,)),
        "inverse_acceleration": (lambda **k: M.inverse_acceleration(g, gd, gdd, **k), (3,)),
        "forward_velocity": (lambda **k: M.forward_velocity(g, gd * 0.1, **k), (6,)),
        "forward_accelerator": (lambda **k: M.forward_accelerator(g, gd * 0.1, gdd, **k), (6,)),
        "limb_joint_rates": (lambda **k: M.limb_joint_rates(g, gd * 0.1, **k), (3, 6)),
        "limb_joint_accelerations": (lambda **k: M.limb_joint_accelerations(g, gd * 0.1, gdd, **k), (3, 6)),
    }


def _poses(n, seed=1):
    rng = np.random.default_rng(seed)
    g = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(0, 0.6, n), rng.uniform(0.55, 0.7, n)])
    return g, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))


@pytest.mark.parametrize("n, backend, threads", [(1, "c", None), (7, "c", None), (7, "numpy", None),
                                                 (20_000, "c", 1), (20_000, "c", 2)])
def test_out_is_the_result_and_bit_equal_to_a_fresh_one(n, backend, threads):
    g, gd, gdd = _poses(n)
    if n == 1:
        g, gd, gdd = g[0], gd[0], gdd[0]
    batch = () if n == 1 else (n,)
    for name, (call, shape) in _calls(g, gd, gdd).items():
        if n > 100 and name == "hessian":
            continue  # (216 values a sample: the blocks' path is the others')
        fresh = call(backend=backend, threads=threads)
        out = np.full(batch + shape, 7.0)
        got = call(backend=backend, threads=threads, out=out)
        assert got is out, name
        np.testing.assert_array_equal(out, fresh, err_msg=name)


def test_masked_samples_are_nan_in_out_and_errors_are_the_same():
    g, gd, gdd = _poses(4)
    g[2] = [0.3, 2.4, 0.645]  # a rod cannot reach
    for backend in ("c", "numpy"):
        out = np.zeros((4, 3))
        res = M.inverse_acceleration(g, gd, gdd, backend=backend, errors="mask", out=out)
        assert res.value is out and res.valid.tolist() == [True, True, False, True]
        assert np.isnan(out[2]).all()
        np.testing.assert_array_equal(out, M.inverse_acceleration(g, gd, gdd, backend=backend, errors="mask").value)
        with pytest.raises(UnreachablePoseError) as without:
            M.inverse_acceleration(g, gd, gdd, backend=backend)
        with pytest.raises(UnreachablePoseError) as with_out:
            M.inverse_acceleration(g, gd, gdd, backend=backend, out=np.zeros((4, 3)))
        assert str(with_out.value) == str(without.value)
    beyond = np.array([0.3, 1.4, 0.645])  # reachable, beyond the S joint's example range
    with pytest.raises(JointLimitError):
        M.inverse_kinematics(beyond, out=np.zeros(3))


@pytest.mark.parametrize("bad, message", [
    (np.zeros((2, 4)), r"got shape \(2, 4\)"),
    (np.zeros((2, 3), dtype=np.float32), r"got dtype float32"),
    (np.zeros((3, 2)).T, r"got a non-contiguous array"),
    ([[0.0] * 3] * 2, r"got list"),
])
def test_a_bad_out_is_one_line_naming_it(bad, message):
    g, gd, gdd = _poses(2)
    with pytest.raises(ValueError, match=r"^inverse_acceleration: out must be a writeable C-contiguous float64 ndarray "
                                         r"of shape \(2, 3\), " + message + "$"):
        M.inverse_acceleration(g, gd, gdd, out=bad)


def test_a_read_only_or_overlapping_out_and_out_for_several_outputs_are_refused():
    g, gd, gdd = _poses(2)
    ro = np.zeros((2, 3))
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="got a read-only array"):
        M.inverse_acceleration(g, gd, gdd, out=ro)
    with pytest.raises(ValueError, match="out must not share memory with the input g_dot"):
        M.inverse_acceleration(g, gd, gdd, out=gd)
    with pytest.raises(ValueError, match="inverse_kinematics: out must not share memory with the input g"):
        M.inverse_kinematics(g, out=g)
    with pytest.raises(ValueError, match="out= is for the methods that return one array"):
        M.evaluate("motion", {"g": g, "g_dot": gd, "g_ddot": gdd}, None, "c", "raise", out=np.zeros((2, 3)))
