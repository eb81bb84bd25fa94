"""Condition number of the unit-scaled generalized Jacobian: a unit-independent singularity map.

``cond_2(D_r J D_c)``: ``D_c`` divides the moment columns of J by a
characteristic length L; ``D_r`` keeps the actuation rows (times L for a
revolute actuator) and scales the constraint rows, whose size is only a
normalization convention, to unit length.  Every entry is then
dimensionless, so the measure is the same in m and in mm.

Backends 'numpy' and 'casadi' take J from their evaluator and the exact SVD of
LAPACK (``numpy.linalg.svd``): the reference.  Backend 'c' runs the generated
kernel ``<name>_condition.c`` (:mod:`parakin.runtime.c_condition`): J's generated C
code, the same scaling and a one-sided Jacobi SVD, 8 samples in lockstep, about
0.4 us per pose instead of 4; it agrees with the reference to a few eps * cond
relative (both are backward stable: a perturbation of J by eps |J| moves
sigma_min by eps sigma_max), and leaves the samples it cannot decide to the
reference.  Statuses and masks are the same on every backend.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from parakin.core.joint_limits import enforce
from parakin.core.validity import check_options, guards_of, result, sample_label, validity
from parakin.inputs import flat_batch
from parakin.runtime import c_condition as cc
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads
from parakin.runtime.evaluators import DEFAULT_BACKEND

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["conditioning"]


def conditioning(mech: MechanismLike, g: ArrayLike, *, geometry: Any = None, length: float | None = None,
                 backend: str = DEFAULT_BACKEND, errors: str = "raise", limits: Any = None, threads: int | None = None) -> Any:
    """``cond_2(D_r J D_c)`` for :meth:`parakin.mechanism.Mechanism.conditioning`.

    Parameters
    ----------
    mech : MechanismLike
        The mechanism.
    g, geometry, length, backend, errors, limits, threads
        As :meth:`parakin.mechanism.Mechanism.conditioning` (documented there).

    Returns
    -------
    cond : ndarray, shape (...), or Masked
        Dimensionless, >= 1; ``inf`` at a singularity.
    """
    geo = mech.geometry_values("conditioning", geometry)
    L = dict(zip(mech.parameters, geo, strict=True))[mech.spec.length] if length is None else length
    if isinstance(L, bool) or not (isinstance(L, (int, float)) and math.isfinite(L) and L > 0):
        raise ValueError(f"conditioning: length must be a positive finite length [m], got {L!r}")
    backend = check_options("conditioning", backend, errors, 0.0)
    nthreads = batch_threads.requested(threads, "conditioning")
    batch, flat = flat_batch("conditioning", {"g": (g, len(mech.coordinates))})
    if backend == "c":
        cond, valid = _c_kernel(mech, flat, batch, geo, L, errors, nthreads)
    else:
        cond, valid = _reference(mech, flat, batch, geo, L, backend, errors, nthreads)
    # the joints' limits after reach and overflow (the order of the other methods' checks)
    valid = enforce(mech, "conditioning", flat["g"], batch, geo, limits, backend, errors, valid)
    cond = np.where(valid, cond, np.nan)  # (a sample beyond a limit is masked as NaN, like the others)
    return result(cond.reshape(batch), valid.reshape(batch), errors)


def _c_kernel(mech: MechanismLike, flat: dict, batch: tuple[int, ...], geo: tuple[float, ...], L: float,
              errors: str, nthreads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Backend 'c': the generated condition kernel (one-sided Jacobi in C, :mod:`parakin.runtime.c_condition`).

    The kernel decides the samples it can: regular (status 0), a vanishing constraint row
    (1, ``inf``), unreachable (2) and overflow (3), as the reference does.  A batch with
    status 2 or 3 and ``errors='raise'`` goes through the reference, which raises its error
    (the same message as the other backends); samples the kernel leaves undecided (4: no
    convergence, entries near overflow or a singular value near underflow) are computed by
    the reference, i.e. LAPACK's SVD."""
    cond, status = cc.condition(mech.key, flat["g"], geo, L, nthreads)
    valid = status <= cc.SINGULAR
    if errors == "raise" and not valid.all() and ((status == cc.UNREACHABLE) | (status == cc.OVERFLOW)).any():
        return _reference(mech, flat, batch, geo, L, "c", errors, nthreads)  # raises
    redo = np.flatnonzero(status == cc.UNDECIDED)
    if len(redo):
        sub_cond, sub_valid = _reference(mech, {"g": flat["g"][redo]}, (len(redo),), geo, L, "c", "mask")
        if errors == "raise" and not sub_valid.all():
            return _reference(mech, flat, batch, geo, L, "c", errors, nthreads)  # raises, naming the sample in the batch
        cond[redo], valid[redo] = sub_cond, sub_valid
    return cond, valid


def _reference(mech: MechanismLike, flat: dict, batch: tuple[int, ...], geo: tuple[float, ...], L: float,
               backend: str, errors: str, nthreads: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """J from ``backend``, scaled, and numpy's exact SVD (LAPACK): the reference semantics."""
    n = math.prod(batch)
    out = ev.evaluate("jacobian", flat, geo, n, backend, mech.key, nthreads)
    # J itself goes through the overflow check: a non-finite J is overflow, not a singularity
    checked = {k: out[k] for k in ("min_reach", "J") if k in out}
    valid = validity(mech, "conditioning", checked, flat, batch, geo, 0.0, guards_of(checked), errors)
    d_c = np.array([1, 1, 1, 1 / L, 1 / L, 1 / L])
    d_r = np.ones((n, mech.N, 1))
    for r, lb in enumerate(lb for lb in mech.spec.limbs if lb.actuated):
        if lb.actuated_type != "P":
            d_r[:, r] = L
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        J = np.where(valid[:, None, None], out["J"], 0.0) * d_c
        norms = np.linalg.norm(J[:, mech.f:, :], axis=2, keepdims=True)
        # a vanishing constraint wrench is a singularity (cond = inf); everything
        # else that is not finite below is overflow of finite inputs
        vanishing = (norms == 0).any(axis=(1, 2))
        d_r[:, mech.f:] = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1.0), 1.0)
        Js = J * d_r
        overflow = valid & ~(np.isfinite(Js).all(axis=(1, 2)) & np.isfinite(norms).all(axis=(1, 2)))
        cond = np.full(n, np.inf)
        ok = valid & ~overflow & ~vanishing
        if ok.any():
            s = np.linalg.svd(Js[ok], compute_uv=False)
            cond[ok] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
            overflow[ok] |= ~np.isfinite(s[:, 0])
    if overflow.any():
        k = int(np.flatnonzero(overflow)[0])
        if errors == "raise":
            biggest = float(np.max(np.abs(flat["g"][k])))
            raise ValueError(
                f"conditioning: the unit-scaled J overflows (is not finite) at {sample_label(batch, k)}: the "
                f"inputs, up to {biggest:.3g} in magnitude there, are too large to evaluate in double precision")
        valid = valid & ~overflow
    cond[~valid] = np.nan
    return cond, valid
