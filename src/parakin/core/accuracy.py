"""The accuracy contract: an a-posteriori error estimate of every returned output.

Contract: every output y returned by an evaluator that divides by a
transmission or inverts J (each output vector of a sample, e.g. its q_a_ddot
(f,), its twist (6,), its J (N, 6)) satisfies
``|y - y*| <= ACCURACY_RTOL |y*| + ACCURACY_ATOL`` (2-norms, SI units), y* the
exact value for the given double inputs; a sample that cannot be computed that
well raises :class:`~parakin.SingularConfigurationError` (is NaN with
``errors='mask'``).  The error propagation and the estimate are derived in
:func:`check_accuracy`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from parakin.core.validity import DIAGNOSTICS, sample_label
from parakin.errors import SingularConfigurationError
from parakin.runtime import evaluators as ev
from parakin.runtime.tolerances import ACCURACY_ATOL, ACCURACY_RTOL, EPS, SCREEN, output_threshold

if TYPE_CHECKING:  # pragma: no cover
    from parakin.core.protocol import MechanismLike

__all__ = ["ACCURACY_RTOL", "ACCURACY_ATOL", "check_accuracy"]

# (the contract's numbers and the output threshold are in parakin.runtime.tolerances, shared with C)
_PERTURBATION = 2 * EPS  # relative perturbation of the data for the error estimate (>= 1 ulp change)
# estimate = safety x largest change, calibrated against 100-digit references
# (tests/test_singular_accuracy.py): explicit formulas (no J^+) err like the
# data perturbation or less (measured change / error 1 to 80); through J^+ the
# QR's own rounding, amplified by cond(J), comes on top (change / error down
# to 0.45), hence the larger factor.
_SAFETY = {"explicit": 2.0, "through_J_pinv": 8.0}
_SCREEN = SCREEN  # the estimate is computed where min(transmission, pivot ratio) is below this


def _sign(pattern: int, k: int) -> float:
    """Sign of the k-th datum's perturbation: alternating, or in pairs (pattern 1), so
    that no pattern is a uniform scaling (which leaves every ratio unchanged)."""
    return -1.0 if (k if pattern == 0 else k // 2) % 2 else 1.0


def check_accuracy(mech: MechanismLike, func: str, name: str, out: Mapping[str, np.ndarray], flat: Mapping[str, np.ndarray],
                   batch: tuple[int, ...], geometry: tuple[float, ...], backend: str, valid: np.ndarray,
                   errors: str, fixed: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """A-posteriori error estimate near singularities and for cancelling rates.

    Contract (the module's): every output y returned has ``|y - y*| <= ACCURACY_RTOL |y*| +
    ACCURACY_ATOL`` (2-norms, SI units, y* exact for the given double inputs), or its sample
    raises :class:`SingularConfigurationError` (``'mask'``: NaN).

    Error propagation (c = transmission measure, p = QR pivot ratio):

    * c itself: the 3-PRS rod cosine sqrt(1 - s3x^2 - s3y^2) is a square root
      of a difference of O(1) terms, each rounded by ~eps: relative error
      eps / (2 c^2).  Everything that divides by c inherits eps / c^2 times the
      power of c it contains: J_a and q_a_dot (1/c), limb rates J_i^-1, H and
      q_a_ddot (up to 1/c^3): k eps / c^2 with k <= ~3; at the default
      singularity_tol = 1e-4 that is <= ~1e-8.
    * Inverting J (J^+ from QR, forward quantities and limb rates): relative
      error eps cond(J) on top, cond(J) >= 1/p.
    * Accelerations through J^+, A = J^+ (q_ddot + q_dot^T H q_dot): for a
      motion of the platform the right-hand side grows like 1/c^3 while A
      stays O(1); J^+ cancels it, and the relative error eps / c^2 of the big
      entries is amplified by that ratio: measured growth c^-3.6 to c^-4,
      1e-6 reached at p ~ 2e-4 on the 3-PRS (8% at 1.8e-4 with other rates).
      No power of c or p alone bounds it: it depends on the rates.
    * Rates so large that their products cancel (z_dot = 1e16: the exact
      q_a_ddot is z_ddot, but each product th_j th_k carries ~eps th^2):
      absolute error ~ eps V^2 / L at any pose.

    Estimate: the dominant rounding errors are those of O(1) geometric
    intermediates, equivalent to relative perturbations of the data of a
    few eps.  So the sample is evaluated again with its data perturbed by
    ``_PERTURBATION`` (2 eps) in two sign patterns -- lengths of the
    geometry, length coordinates and all rates; angles are left alone,
    their sin/cos being exact to an ulp after libm's reduction -- and the
    estimate is ``_SAFETY`` (2, or 8 through J^+, whose QR adds its own
    rounding times cond(J)) times the largest change of the output.  The
    change also contains both evaluations' own rounding noise, which is
    what exposes cancelling rates (whose exact result does not move).
    The estimate is computed where it can matter: min(c, p) <
    ``_SCREEN`` (1e-2), or an output smaller than 1e7 eps times the batch's
    input scale (V/L + V + V^2/L + A, V the largest rate and A the largest
    acceleration input, angular ones times the length L, in SI units) --
    elsewhere the measured errors are below 1e-10.  Verified against 100-digit mpmath
    evaluations along sweeps toward reach, actuation and constraint singularities of the
    3-PRS, 3-RPS and Tricept (distances 1e-1 ... 1e-10 in the swept coordinate): every
    value returned meets the contract, every value that would not is refused or masked.

    Parameters
    ----------
    mech : MechanismLike
        Whose evaluator ``name`` produced ``out`` from ``flat``.
    func, name : str
        The public function (for messages) and the generated evaluator.
    out, flat : mapping of str to ndarray
        The evaluator's outputs ``(n,) + shape`` and inputs ``(n, k)``.
    batch, geometry, backend
        The batch shape (for messages), the parameter values, the backend (re-evaluated on).
    valid : ndarray of bool, shape (n,)
        The samples still valid after :func:`parakin.core.validity.validity`.
    errors : {'raise', 'mask'}
    fixed : mapping of str to ndarray, optional
        The evaluator's other inputs, unperturbed (``ev.SHARED`` ones whole, batched ones sliced).

    Returns
    -------
    valid : ndarray of bool, shape (n,)
        ``valid`` without the samples that miss the contract.

    Raises
    ------
    SingularConfigurationError
        With ``errors='raise'``, at the first sample that misses the contract.
    """
    ports = [o for o in out if o not in DIAGNOSTICS]
    idx = np.flatnonzero(_near(mech, out, flat, geometry, ports, len(valid)) & valid) if valid.any() else ()
    if len(idx) == 0:
        return valid
    return _decide(func, out, ports, idx, _change(mech, name, out, flat, fixed, idx, geometry, backend, ports),
                   valid, batch, errors)


def _near(mech: MechanismLike, out: Mapping[str, np.ndarray], flat: Mapping[str, np.ndarray],
          geometry: tuple[float, ...], ports: list[str], n: int) -> np.ndarray:
    """The samples where the estimate can matter: min(c, p) < ``_SCREEN``, or an output smaller
    than :func:`~parakin.runtime.tolerances.output_threshold` of the batch's input scale."""
    near = np.zeros(n, dtype=bool)
    for m_name in ("min_transmission", "pivot_ratio"):
        if m_name in out and out[m_name].min() < _SCREEN:  # (whole-array reductions: cheap)
            near |= out[m_name][:, 0] < _SCREEN
    L = dict(zip(mech.parameters, geometry, strict=True))[mech.spec.length]
    v = a = 0.0  # the largest rate [m/s] and acceleration input [m/s^2] of the batch
    for key in ("g_dot", "q_a_dot", "g_ddot", "q_a_ddot"):
        if key in flat and flat[key].size:
            x = flat[key]
            big = max(float(x.max()), -float(x.min())) * max(L, 1.0)
            if key.endswith("ddot"):
                a = max(a, big)
            else:
                v = max(v, big)
    threshold = output_threshold(v, a, L)
    if threshold > 0:  # an output smaller than that may be cancellation noise
        for o in ports:
            arr = out[o].reshape(n, -1)
            with np.errstate(invalid="ignore", over="ignore"):  # (an overflowing norm is not small)
                # |y| >= |y_0|: only samples with a small first entry can be small (one strided pass)
                cand = np.flatnonzero(~(np.abs(arr[:, 0]) >= threshold))
                if len(cand):
                    near[cand] |= ~(np.linalg.norm(arr[cand], axis=1) >= threshold)
    return near


def _change(mech: MechanismLike, name: str, out: Mapping[str, np.ndarray], flat: Mapping[str, np.ndarray],
            fixed: Mapping[str, np.ndarray] | None, idx: np.ndarray, geometry: tuple[float, ...], backend: str,
            ports: list[str]) -> dict[str, np.ndarray]:
    """Per port, the largest change of samples ``idx``'s output (2-norm; inf for NaN) when evaluator
    ``name`` runs again with the data perturbed by ``_PERTURBATION`` in the two sign patterns."""
    angle = np.array([c.unit == "rad" for c in mech.spec.pose.coordinates])
    change = {o: np.zeros(len(idx)) for o in ports}
    for pattern in (0, 1):
        geo, pert, k = list(geometry), {}, 0
        for j in range(len(geo)):
            geo[j] *= 1 + _PERTURBATION * _sign(pattern, k)
            k += 1
        for key, arr in flat.items():
            x = arr[idx].copy()
            for j in range(x.shape[1]):
                if not (key == "g" and angle[j]):
                    x[:, j] *= 1 + _PERTURBATION * _sign(pattern, k)
                k += 1
            pert[key] = np.ascontiguousarray(x)
        with np.errstate(all="ignore"):
            for key, arr in (fixed or {}).items():
                pert[key] = arr if key in ev.SHARED else arr[idx]
            other = ev.evaluate(name, pert, tuple(geo), len(idx), backend, mech.key)
            for o in ports:
                d = np.linalg.norm((other[o] - out[o][idx]).reshape(len(idx), -1), axis=1)
                change[o] = np.maximum(change[o], np.where(np.isnan(d), np.inf, d))
    return change


def _decide(func: str, out: Mapping[str, np.ndarray], ports: list[str], idx: np.ndarray,
            change: dict[str, np.ndarray], valid: np.ndarray, batch: tuple[int, ...], errors: str) -> np.ndarray:
    """``valid`` without the samples whose estimate (``_SAFETY`` times ``change``) misses the
    contract; with ``errors='raise'`` the error at the first of them."""
    n = len(valid)
    bad = np.zeros(n, dtype=bool)
    first = {}  # port -> (sample, estimate, size) at its first failing sample
    for o in ports:
        y = np.linalg.norm(out[o][idx].reshape(len(idx), -1), axis=1)
        e = _SAFETY["through_J_pinv" if "pivot_ratio" in out else "explicit"] * change[o]
        b = ~(e <= ACCURACY_RTOL * y + ACCURACY_ATOL)
        if b.any():
            j = int(np.flatnonzero(b)[0])
            first[o] = (int(idx[j]), e[j], y[j])
            bad[idx[b]] = True
    if first and errors == "raise":
        o, (k, e, y) = min(first.items(), key=lambda item: item[1][0])
        measures = ", ".join(f"{m_name.replace('min_', '').replace('_', ' ')} {out[m_name][k, 0]:.3g}"
                             for m_name in ("min_transmission", "pivot_ratio") if m_name in out)
        raise SingularConfigurationError(
            f"{func}: {o} cannot be computed to {ACCURACY_RTOL:g} relative in double precision at "
            f"{sample_label(batch, k)}: estimated error {e:.3g} against its size {y:.3g}"
            + (f" ({measures})" if measures else "")
            + "; too close to a singularity, or rates so large that their products cancel",
            samples=np.flatnonzero(bad),
        )
    return valid & ~bad
