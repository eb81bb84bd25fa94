"""The generated condition-number kernel (``generated/<name>/<name>_condition.c``, one-sided
Jacobi in C) against independent computations:

* the exact condition number of the unit-scaled J of the generic engine
  (``Mechanism.manipulator``: the description's screws in NumPy, not the generated code),
  scaled and decomposed in 40-digit mpmath (``mpmath.svd_r``);
* ``numpy.linalg.svd`` (LAPACK), the reference of backends 'numpy'/'casadi', through the
  public API: statuses, masks, errors and values.

Error bound.  The kernel and LAPACK are backward stable: each is exact for a J
perturbed by dJ with ||dJ||_2 <= k eps ||J||_2 (the scaling: one rounding per entry,
~sqrt(6) eps normwise; Jacobi: one rounding per rotation).  Weyl's inequality
|d sigma_i| <= ||dJ||_2 then bounds the relative error of cond = sigma_max / sigma_min
by k eps (1 + cond).  We test k = 32 against the exact SVD of the kernel's own J (the
generated C code of J; measured: k <= 1, mostly far below it: Jacobi is more accurate
than the bound wherever the ill-conditioning is a row scaling, as near reach
singularities).  That is <= 1e-12 up to cond = 140 and 7e-9 at cond = 1e6: near a
singularity no double-precision method can promise 1e-12, since rounding J's entries
alone moves cond by up to eps cond / 2 relative (1.1e-10 at cond = 1e6).

J itself is not computed to eps near a reach singularity (its entries carry relative
errors ~eps / c^2, c the rod cosine; see parakin.core.validity): two implementations of J
(the generic engine, the generated code) differ there by up to ~150 eps cond in cond
(measured on the prs3 reach sweep, for LAPACK as for the kernel).  Comparisons with J of
another implementation therefore use the bound above where cond <= 100 and the
project's accuracy contract (1e-6 relative) up to cond = 1e6.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest

from parakin import UnreachablePoseError
from parakin.mechanism import get
from parakin.runtime import c_build, c_sources
from parakin.runtime import c_condition as conditioning_c
from parakin.runtime import evaluators as ev

EPS = np.finfo(float).eps
K = 32  # see the module docstring
CONTRACT = 1e-6  # parakin.mechanism.ACCURACY_RTOL
BUILTINS = ("prs3", "rps3", "tricept", "delta", "exechon")
# toward singularities: (mechanism, fixed coordinates with None at the swept one, singular value)
# (the sweeps of tests/test_singular_accuracy.py)
SWEEPS = [
    ("prs3", [0.0, None, 0.645], 1.8476529546432756),
    ("prs3", [0.75921822, None, 0.645], 1.1350109030441504),
    ("rps3", [0.3, None, 0.45], 1.5721349046159516),
    ("tricept", [None, 0.0, 0.6], 1.6124750277662872),
]


def bound(cond):
    return K * EPS * (1.0 + np.asarray(cond))


def exact_condition(mech, g, length=None, J=None):
    """cond_2 of the unit-scaled J (default: the generic engine's), scaled and decomposed in mpmath."""
    L = mpmath.mpf(mech.default_geometry.as_dict()[mech.spec.length] if length is None else length)
    J = mech.manipulator(g).J if J is None else J  # (n, N, 6) from the description's screws
    rows = [lb for lb in mech.spec.limbs if lb.actuated]
    out = []
    with mpmath.workdps(40):
        for Jk in J:
            A = mpmath.matrix(Jk.tolist())
            for r in range(A.rows):
                for c in range(3, 6):
                    A[r, c] /= L
            for r in range(A.rows):
                if r < mech.f:
                    scale = 1 if rows[r].actuated_type == "P" else L
                else:
                    scale = 1 / mpmath.sqrt(sum(A[r, c] ** 2 for c in range(6)))
                for c in range(6):
                    A[r, c] *= scale
            s = mpmath.svd_r(A, compute_uv=False)
            out.append(float(max(s) / min(s)))
    return np.array(out)


def generated_J(mech, g):
    """J of the generated C code, each sample evaluated in a full vector block (as in the kernel)."""
    n = len(g)
    out = ev.evaluate("jacobian", {"g": np.repeat(g, 8, axis=0)}, mech.default_geometry.as_tuple(), 8 * n, "c",
                      mech.key)
    return out["J"][::8]


def reachable(mech, g):
    # the geometry's reach only: the sweeps run past the example joint limits on purpose
    return g[np.asarray(mech.inverse_kinematics(g, errors="mask", limits=False).valid)]


def box(mech, n, seed, widen=0.0):
    rng = np.random.default_rng(seed)
    lo = np.array([w[1] for w in mech.spec.workspace])
    hi = np.array([w[2] for w in mech.spec.workspace])
    span = hi - lo
    return rng.uniform(lo - widen * span, hi + widen * span, (n, len(lo)))


def kernel(mech, g, length=None):
    L = mech.default_geometry.as_dict()[mech.spec.length] if length is None else length
    return conditioning_c.condition(mech.key, np.asarray(g, float), mech.default_geometry.as_tuple(), L)


def sweep(name, fixed, singular, distances):
    k = fixed.index(None)
    g = np.tile(np.array([0.0 if v is None else v for v in fixed]), (len(distances), 1))
    g[:, k] = singular - np.asarray(distances)
    return g


# -- accuracy ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", BUILTINS)
def test_against_mpmath_on_random_poses(name):
    """Random poses of the workspace box and around it; every sample decided by the kernel."""
    mech = get(name)
    g = reachable(mech, box(mech, 120, 7, widen=0.3))
    assert len(g) > 50
    cond, status = kernel(mech, g)
    assert (status == conditioning_c.REGULAR).all()
    exact = exact_condition(mech, g)
    rel = np.abs(cond - exact) / exact
    assert (rel <= bound(exact)).all(), (rel / (EPS * exact)).max()
    tight = exact <= 1e-12 / (K * EPS) - 1  # where the bound is 1e-12 or less
    assert tight.any() and (rel[tight] <= 1e-12).all()


@pytest.mark.parametrize("name, fixed, singular", SWEEPS, ids=[f"{s[0]}-{i}" for i, s in enumerate(SWEEPS)])
def test_against_mpmath_toward_singularities(name, fixed, singular):
    """cond from ~1 up to beyond 1e6 along the sweeps toward reach, constraint and pivot
    singularities: against the exact SVD of the kernel's J (the bound) and of the generic
    engine's J (the bound where cond <= 100, the accuracy contract beyond)."""
    mech = get(name)
    g = reachable(mech, sweep(name, fixed, singular, [10.0 ** (-k / 2) for k in range(0, 17)]))
    cond, status = kernel(mech, g)
    own = exact_condition(mech, g, J=generated_J(mech, g))
    upto = own <= 1e6
    assert upto.sum() >= 5 and own.max() > 1e4, own  # the sweep gets near the singularity
    assert (status[upto] == conditioning_c.REGULAR).all()
    rel = np.abs(cond[upto] - own[upto]) / own[upto]
    assert (rel <= bound(own[upto])).all(), (rel / (EPS * own[upto])).max()
    generic = exact_condition(mech, g[upto])
    rel = np.abs(cond[upto] - generic) / generic
    assert (rel[generic <= 100] <= bound(generic[generic <= 100])).all()
    assert (rel <= CONTRACT).all()


def test_results_do_not_depend_on_the_block():
    """A sample gets the same bits alone, in a partial block and anywhere in a long batch."""
    mech = get("prs3")
    g = box(mech, 1000, 3, widen=0.2)
    ref, st = kernel(mech, g)
    for n in (1, 5, 8, 9, 17):
        for start in (0, 3, 11):
            c, s = kernel(mech, g[start:start + n])
            np.testing.assert_array_equal(c, ref[start:start + n])
            np.testing.assert_array_equal(s, st[start:start + n])
    c, s = kernel(mech, g[::-1])
    np.testing.assert_array_equal(c, ref[::-1])


# -- the public API: the same semantics on every backend ---------------------------------------
@pytest.mark.parametrize("name", BUILTINS)
def test_backend_c_matches_the_lapack_reference(name):
    """Values, infinities and masks of Mechanism.conditioning(backend='c') against backend
    'numpy' (J from the NumPy module and LAPACK's SVD) on samples with every status."""
    mech = get(name)
    g = box(mech, 4000, 11, widen=1.5)
    ref = mech.conditioning(g, backend="numpy", errors="mask")
    got = mech.conditioning(g, backend="c", errors="mask")
    np.testing.assert_array_equal(got.valid, ref.valid)
    assert (~ref.valid).any() or name in ("rps3", "tricept", "exechon")  # (these have no reach limit)
    v = np.asarray(ref.valid)
    np.testing.assert_array_equal(np.isinf(got.value[v]), np.isinf(ref.value[v]))
    fin = v & np.isfinite(ref.value) & (ref.value <= 1e6)
    rel = np.abs(got.value[fin] - ref.value[fin]) / ref.value[fin]
    small = ref.value[fin] <= 100  # (J from another implementation: see the module docstring)
    assert small.sum() > 100 and (rel[small] <= bound(ref.value[fin][small])).all()
    assert (rel <= CONTRACT).all()
    assert np.isnan(got.value[~v]).all()


def test_singular_pose_as_the_reference():
    """At the singular value of each sweep (rank-deficient J) backend 'c' reports what LAPACK does:
    an infinite or a huge condition number, valid, and the same mask."""
    for name, fixed, singular in SWEEPS:
        mech = get(name)
        g = sweep(name, fixed, singular, [0.0])
        ref = mech.conditioning(g, backend="numpy", errors="mask")
        got = mech.conditioning(g, backend="c", errors="mask")
        np.testing.assert_array_equal(got.valid, ref.valid)
        if ref.valid.all():
            assert got.value[0] >= 1e12 and ref.value[0] >= 1e12, (name, got.value, ref.value)


def test_errors_are_the_reference_errors():
    mech = get("prs3")
    g = np.array([[0.0, 0.3, 0.645], [0.0, 1.9, 0.645]])  # the second: a rod cannot reach
    for backend in ("numpy", "c"):
        with pytest.raises(UnreachablePoseError) as info:
            mech.conditioning(g, backend=backend)
        if backend == "numpy":
            message = str(info.value)
    assert str(info.value) == message
    big = np.array([[0.0, 0.3, 1e300]])
    messages = []
    for backend in ("numpy", "c"):
        with pytest.raises(ValueError) as info:
            mech.conditioning(big, backend=backend)
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    np.testing.assert_array_equal(mech.conditioning(big, backend="c", errors="mask").valid, [False])


def test_undecided_samples_go_to_lapack():
    """A length so small that the scaled entries exceed PK_CBIG: the kernel leaves the samples
    (status 4) and the runtime gives LAPACK's values, bit for bit those of the reference path."""
    mech = get("prs3")
    g = box(mech, 40, 5)
    _, status = kernel(mech, g, length=1e-80)
    assert (status == conditioning_c.UNDECIDED).all()
    got = mech.conditioning(g, backend="c", length=1e-80)
    from parakin.kinematics.conditioning import _reference

    ref, valid = _reference(mech, {"g": g}, (len(g),), mech.default_geometry.as_tuple(), 1e-80, "c", "mask")
    assert valid.all()
    np.testing.assert_array_equal(got, ref)
    # and in the ordinary range nothing is left to LAPACK
    _, status = kernel(mech, box(mech, 20000, 6, widen=0.3))
    assert not (status == conditioning_c.UNDECIDED).any()


def test_length_scales_as_documented():
    """cond with a length L' equals mpmath's with the moment columns divided by L'."""
    mech = get("prs3")
    g = box(mech, 30, 9)
    for L in (0.05, 1.0):
        cond, status = kernel(mech, g, length=L)
        exact = exact_condition(mech, g, length=L)
        assert (status == 0).all() and (np.abs(cond - exact) <= bound(exact) * exact).all()
    assert not math.isclose(kernel(mech, g[:1], 0.05)[0][0], kernel(mech, g[:1], 1.0)[0][0])


def test_batch_shapes_and_empty_batches():
    mech = get("prs3")
    g = box(mech, 24, 4).reshape(2, 4, 3, 3)
    got, ref = mech.conditioning(g, backend="c"), mech.conditioning(g, backend="numpy")
    assert got.shape == (2, 4, 3) and (np.abs(got - ref) <= bound(ref) * ref).all()
    assert np.ndim(mech.conditioning(g[0, 0, 0], backend="c")) == 0
    assert mech.conditioning(np.zeros((0, 3)), backend="c").shape == (0,)
    masked = mech.conditioning(np.zeros((0, 3)), backend="c", errors="mask")
    assert masked.value.shape == masked.valid.shape == (0,)


def test_block_statuses_on_synthetic_matrices(tmp_path):
    """The kernel's block function on matrices no built-in pose produces: a vanishing constraint
    row (status 1, inf), a NaN entry (3), a negative reach (2), an entry beyond PK_CBIG (4), a
    rank-deficient J (4: an exactly zero singular value is LAPACK's call) and random matrices
    with a prescribed condition number up to 1e8 (0, within the bound of SVD's)."""
    import ctypes
    import subprocess

    source, _ = c_sources.kernel_source("prs3", c_sources.CONDITION)
    wrapper = (b"\nvoid test_block(const double *J, const double *reach, double length, double *cond, "
               b"unsigned char *status) { pk_cond_block(J, reach, length, cond, status); }\n")
    (tmp_path / "t.c").write_bytes(source + wrapper)
    cc = c_build.find_compiler()
    subprocess.run([cc, *c_build.C_FLAGS, str(tmp_path / "t.c"), "-o", str(tmp_path / "t.so"), "-lm"], check=True)
    lib = ctypes.CDLL(str(tmp_path / "t.so"))
    lib.test_block.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]

    def block(J, reach=None):
        J = np.ascontiguousarray(J, dtype=float)  # (8, 6, 6)
        reach = np.ones(8) if reach is None else np.asarray(reach, dtype=float)
        cond, status = np.empty(8), np.empty(8, dtype=np.uint8)
        lib.test_block(J.ctypes.data, reach.ctypes.data, 1.0, cond.ctypes.data, status.ctypes.data)
        return cond, status

    rng = np.random.default_rng(21)
    conds = np.array([1.0, 3.0, 10.0, 1e2, 1e4, 1e6, 1e7, 1e8])
    Js = []
    for c in conds:  # U diag(s) V^T with singular values from 1 down to 1/c
        U, _ = np.linalg.qr(rng.standard_normal((6, 6)))
        V, _ = np.linalg.qr(rng.standard_normal((6, 6)))
        J = U @ np.diag(np.geomspace(1.0, 1.0 / c, 6)) @ V.T
        J[3:] /= np.linalg.norm(J[3:], axis=1, keepdims=True)  # the kernel scales constraint rows so: keep them
        Js.append(J)
    Js = np.array(Js)
    cond, status = block(Js)
    assert (status == 0).all()
    ref = np.linalg.cond(Js)
    assert (np.abs(cond - ref) <= bound(ref) * ref).all()
    bad = Js.copy()
    bad[0, 4] = 0.0  # a vanishing constraint row
    bad[1, 2, 3] = np.nan
    bad[3, 0, 0] = 1e80
    bad[4, :, 5] = 0.0  # a zero column: rank-deficient
    bad[5, 1] = 2 * bad[5, 0]  # dependent actuation rows: rank-deficient
    cond, status = block(bad, reach=[1, 1, -1e-3, 1, 1, 1, 1, 1])
    assert status[:6].tolist() == [conditioning_c.SINGULAR, conditioning_c.OVERFLOW, conditioning_c.UNREACHABLE,
                                   conditioning_c.UNDECIDED, conditioning_c.UNDECIDED, status[5]]
    assert cond[0] == np.inf and np.isnan(cond[1:5]).all()
    # the dependent rows: sigma_min is rounding noise; undecided, or decided as huge as LAPACK's
    assert status[5] == conditioning_c.UNDECIDED or cond[5] > 1e13
    assert (status[6:] == 0).all() and np.allclose(cond[6:], ref[6:], rtol=1e-6)  # other lanes untouched


def test_compile_all_includes_the_condition_kernel(monkeypatch):
    """``parakin compile`` (compile_c with every evaluator) builds the condition library too."""
    built = []

    class _Lib:
        path = ev.cache_dir() / "x.so"

    monkeypatch.setattr(c_build, "c_library", lambda mech, name: built.append(name) or _Lib())
    ev.compile_c("prs3", threads=1)
    assert c_sources.CONDITION in built and "jacobian" in built
