"""Any described mechanism: kinematics, velocity and acceleration (paper Sections II-III).

``Mechanism("prs3")`` (the paper's Sprint Z3), ``Mechanism("rps3")``,
``Mechanism("tricept")`` or ``Mechanism("my_robot.toml")`` evaluates the
evaluators ``derive/`` generated from the mechanism's description (for a
description file they are generated once into the cache, which needs SymPy:
``pip install parakin[derive]``).

Every method works on batches: inputs carry any leading batch shape ``(...)``
and broadcast against each other; outputs have that batch shape in front.
SI units: m, rad, s.  Twists ``(v; w)`` and accelerators
``A = (v_dot - w x v; w_dot)`` are the platform's, referred to O' on base
axes.  ``J`` rows: the f actuation wrenches, then the constraint wrenches,
each normalized by its product with its twist (Eq. 6); ``H`` is layer first.

Common keyword arguments
------------------------
geometry : None, mapping or object with the parameter attributes
    The description's parameters (e.g. ``{"a": 0.25}``); missing ones take
    their defaults.  :meth:`Mechanism.geometry` builds a checked one.
backend : {'numpy', 'casadi', 'c'}
    Generated NumPy (default), CasADi VM, or compiled generated C.
errors : {'raise', 'mask'}
    ``'raise'`` (default): an unreachable or singular sample raises
    :class:`~parakin.UnreachablePoseError` /
    :class:`~parakin.SingularConfigurationError`; ``'mask'`` returns
    ``Masked(value, valid)`` with NaN in the invalid samples.
singularity_tol : float
    Threshold on the dimensionless singularity measures (default 1e-4):
    each limb's transmission measure (the description's, or the Hadamard
    ratio ``|det J_i| / prod |$_j|`` of its unit-scaled generalized Jacobian)
    for everything that divides by it, and the QR pivot ratio of the
    unit-scaled J (an upper bound of 1/cond) for everything that inverts J.

Accuracy
--------
Every output returned by an evaluator that divides by a transmission or
inverts J satisfies ``|y - y*| <= 1e-6 |y*| + 1e-12`` (2-norm of each output
vector of a sample, SI units; y* exact for the given inputs); a sample that
cannot be computed that well in double precision raises
:class:`~parakin.SingularConfigurationError` (is NaN with ``errors='mask'``).
Near singularities and for cancelling rates this is decided by an a-posteriori
error estimate; the derivation is in ``Mechanism._accuracy``.
"""

from __future__ import annotations

import math
import os
import shutil
import tomllib
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from . import _evaluators as ev
from ._backend import NUMPY, as_real_array, broadcast_batch
from .errors import GeneratedArtifactError, SingularConfigurationError, UnreachablePoseError
from .mechanisms import BUILTIN, DescriptionError, load
from .mechanisms.spec import MechanismSpec, parse_description

__all__ = ["Mechanism", "Masked", "Motion", "ForwardMotion", "Parameters", "DEFAULT_SINGULARITY_TOL"]

# A transmission measure c is computed with relative error ~eps / c^2 when it
# is a square root of a difference (the 3-PRS rod cosine sqrt(1 - s3x^2 -
# s3y^2)); below 1e-4 that exceeds 1e-8 and joint rates grow like 1/c.  The
# same threshold bounds the QR pivot ratio (cond(J) >~ 1e4 is reported).
# Velocity-level outputs (J, q_a_dot, twists) then err by at most ~eps/c^2
# (measured: 1e-9 at c = 1e-4, 1e-6 only at c ~ 1e-5); acceleration-level
# ones are checked beyond that by the error estimate of _accuracy below.
DEFAULT_SINGULARITY_TOL = 1e-4
_DIAGNOSTICS = ("min_reach", "min_transmission", "pivot_ratio", "reach")
# Accuracy contract of every returned output y (see Mechanism._accuracy):
# |y - y_exact| <= ACCURACY_RTOL |y_exact| + ACCURACY_ATOL (2-norms, SI units).
ACCURACY_RTOL = 1e-6
ACCURACY_ATOL = 1e-12
_EPS = float(np.finfo(float).eps)
_PERTURBATION = 2 * _EPS  # relative perturbation of the data for the error estimate (>= 1 ulp change)
# estimate = safety x largest change, calibrated against 100-digit references
# (tests/test_singular_accuracy.py): explicit formulas (no J^+) err like the
# data perturbation or less (measured change / error 1 to 80); through J^+ the
# QR's own rounding, amplified by cond(J), comes on top (change / error down
# to 0.45), hence the larger factor.
_SAFETY = {"explicit": 2.0, "through_J_pinv": 8.0}
_SCREEN = 1e-2  # the estimate is computed where min(transmission, pivot ratio) is below this


def _sign(pattern: int, k: int) -> float:
    """Sign of the k-th datum's perturbation: alternating, or in pairs (pattern 1), so
    that no pattern is a uniform scaling (which leaves every ratio unchanged)."""
    return -1.0 if (k if pattern == 0 else k // 2) % 2 else 1.0


class Masked(NamedTuple):
    """Result of ``errors='mask'``: ``value`` has NaN where ``valid`` is False."""

    value: object
    valid: np.ndarray


class Motion(NamedTuple):
    """Kinematic quantities along a path (see :meth:`Mechanism.motion`)."""

    q: np.ndarray  # (..., f) actuated joint displacements [m or rad]
    q_a_dot: np.ndarray  # (..., f)
    q_a_ddot: np.ndarray  # (..., f)
    twist: np.ndarray  # (..., 6) (v [m/s]; w [rad/s]) of the platform at O'
    acceleration: np.ndarray  # (..., 6) (v_dot [m/s^2]; w_dot [rad/s^2]), ordinary


class ForwardMotion(NamedTuple):
    """Platform motion from actuator inputs alone (see :meth:`Mechanism.forward_motion`)."""

    g: np.ndarray  # (..., n_g) generalized coordinates of the pose [m, rad]
    twist: np.ndarray  # (..., 6) (v [m/s]; w [rad/s]) of the platform at O'
    accelerator: np.ndarray  # (..., 6) A = (v_dot - w x v; w_dot) (Eq. 13)
    acceleration: np.ndarray  # (..., 6) (v_dot [m/s^2]; w_dot [rad/s^2]), ordinary


class Parameters:
    """Checked values of a description's parameters (positive finite lengths)."""

    __slots__ = ("_names", "_values")

    def __init__(self, names, values):
        object.__setattr__(self, "_names", tuple(names))
        object.__setattr__(self, "_values", tuple(values))

    def __getattr__(self, name):
        try:
            return self._values[self._names.index(name)]
        except ValueError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("Parameters are immutable")

    def as_tuple(self) -> tuple[float, ...]:
        return self._values

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self._names, self._values, strict=True))

    def __repr__(self):
        return "Parameters(" + ", ".join(f"{n}={v!r}" for n, v in zip(self._names, self._values, strict=True)) + ")"

    def __eq__(self, other):
        return isinstance(other, Parameters) and self.as_dict() == other.as_dict()

    def __hash__(self):
        return hash(self._values)


def _generated_for(spec: MechanismSpec) -> str:
    """Evaluators of a description file, generated once into the cache.

    Raises
    ------
    GeneratedArtifactError
        SymPy (the ``derive`` extra) is not installed, or the cache folder
        cannot be written; one line saying what to do."""
    try:
        from parakin.derive.generate import generate, inputs_digest

        digest = inputs_digest(spec.text)  # imports SymPy (its version is part of the digest)
    except ImportError as exc:
        missing = getattr(exc, "name", None) or str(exc)
        raise GeneratedArtifactError(
            f"{spec.source} is a description file: deriving its evaluators needs SymPy, which is not installed "
            f"({missing}); pip install 'parakin[derive]'"
        ) from None
    folder = ev.cache_dir() / "mechanisms"
    base = folder / f"{spec.name}-{digest[:16]}"
    target = base / spec.name
    if not (target / "MANIFEST.json").exists():
        from . import _cache

        _cache.ensure_folder(folder)
        _cache.remove_stale_builds(folder)  # left by a derivation that was killed
        tmp = _cache.build_folder(folder)
        try:
            try:
                generate(spec, tmp, progress=lambda *a: None)
            except OSError as exc:
                raise _cache.cache_error(folder, exc, "write to") from None
            try:
                os.replace(tmp, base)  # atomic; fails if another process won the race
            except OSError as exc:
                if not (target / "MANIFEST.json").exists():
                    raise _cache.cache_error(folder, exc, "write to") from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)  # gone already when the rename succeeded
    return str(target)


class Mechanism:
    """A parallel manipulator from its description, with generated evaluators.

    Parameters
    ----------
    name_or_path : str or path
        A built-in mechanism (``'prs3'`` / ``'sprint-z3'``, ``'rps3'``,
        ``'tricept'``), a description file (``.toml``), or a folder written
        by ``python -m derive --description FILE --out DIR`` (``DIR/<name>``).
    """

    def __init__(self, name_or_path):
        key = str(name_or_path)
        folder = Path(key)
        if folder.is_dir() and (folder / "MANIFEST.json").exists():
            self.key = str(folder.resolve())
            m = ev.manifest(self.key)
            self.spec = parse_description(tomllib.loads(m["description"]), key, m["description"])
        else:
            self.spec = load(name_or_path)
            # a built-in only when it is the packaged text itself: a user's own "rps3.toml"
            # (same file name, other content) must get evaluators derived from its own text
            builtin = self.spec.name in BUILTIN and self.spec.text == load(self.spec.name).text
            self.key = self.spec.name if builtin else _generated_for(self.spec)
        self.name = self.spec.name
        self._f = self.spec.f
        ng = len(self.spec.coordinate_names)
        self._sizes = {"g": ng, "g_dot": ng, "g_ddot": ng, "q_a_dot": self._f, "q_a_ddot": self._f, "q": self._f}
        sig = ev.manifest(self.key)["signatures"]
        if "motion" not in sig:
            raise GeneratedArtifactError(f"{self.key}: generated evaluators are incomplete; regenerate them")
        if self.key != self.name:  # a description file or folder (the built-ins are checked by derive/)
            self._check_consistency()

    def _check_consistency(self):
        """A description's closed forms must agree with its screws (cached derivations too, which
        were checked when derived, but by another parakin version perhaps)."""
        from .mechanisms.consistency import check

        geo = self.default_geometry.as_tuple()
        check(self.spec, lambda fn, g: ev.evaluate(fn, {"g": np.ascontiguousarray(g, dtype=float)}, geo, len(g),
                                                   "numpy", self.key))

    def __repr__(self):
        return f"Mechanism({self.name!r}: {self.spec.title})"

    # -- description ---------------------------------------------------------------
    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the generalized coordinates g."""
        return self.spec.coordinate_names

    @property
    def parameters(self) -> tuple[str, ...]:
        return self.spec.parameter_names

    @property
    def f(self) -> int:
        """Number of actuated joints (= number of generalized coordinates)."""
        return self._f

    @property
    def N(self) -> int:
        """Rows of J: f + sum(6 - n_i)."""
        return self.spec.N

    @property
    def limb_names(self) -> tuple[str, ...]:
        return tuple(lb.name for lb in self.spec.limbs)

    def geometry(self, **values) -> Parameters:
        """Checked parameter values (defaults for the missing ones)."""
        known = self.spec.parameter_names
        unknown = set(values) - set(known)
        if unknown:
            raise ValueError(f"{self.name}: unknown parameter(s) {', '.join(sorted(unknown))} (parameters: "
                             f"{', '.join(known)})")
        out = []
        for p in self.spec.parameters:
            v = values.get(p.name, p.default)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ValueError(f"{self.name}: parameter {p.name} must be a number [{p.unit}], got {v!r}")
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"{self.name}: parameter {p.name} must be a positive finite length [{p.unit}], got {v!r}")
            out.append(float(v))
        return Parameters(known, out)

    @cached_property
    def default_geometry(self) -> Parameters:
        return self.geometry()

    def _geometry(self, func, geometry) -> tuple[float, ...]:
        if geometry is None:
            return self.default_geometry.as_tuple()
        if isinstance(geometry, Parameters):
            if geometry._names != self.spec.parameter_names:
                raise ValueError(f"{func}: geometry is for parameters {geometry._names}, not {self.parameters}")
            return geometry.as_tuple()
        if isinstance(geometry, dict):
            return self.geometry(**geometry).as_tuple()
        try:
            return self.geometry(**{n: getattr(geometry, n) for n in self.spec.parameter_names}).as_tuple()
        except AttributeError:
            raise ValueError(
                f"{func}: geometry must be None, a dict or an object with the parameters "
                f"{', '.join(self.parameters)} (e.g. Mechanism.geometry(...)), got {type(geometry).__name__}"
            ) from None

    # -- evaluation core -------------------------------------------------------------
    def _prepare(self, func, named):
        arrays, shapes = {}, {}
        for name, (value, n) in named.items():
            arr = as_real_array(value, name, func, f"(..., {n})")
            if arr.ndim < 1 or arr.shape[-1] != n:
                raise ValueError(f"{func}: {name} must have shape (..., {n}), got shape {arr.shape}")
            arrays[name], shapes[name] = arr, arr.shape[:-1]
        batch = broadcast_batch(func, **shapes)
        n = math.prod(batch)
        flat = {k: np.ascontiguousarray(np.broadcast_to(v, batch + (v.shape[-1],)).reshape(n, v.shape[-1]))
                for k, v in arrays.items()}
        return batch, flat

    @staticmethod
    def _options(func, backend, errors, singularity_tol):
        if backend not in ev.BACKENDS:
            raise ValueError(f"{func}: backend must be one of {ev.BACKENDS}, got {backend!r}")
        if errors not in ("raise", "mask"):
            raise ValueError(f"{func}: errors must be 'raise' or 'mask', got {errors!r}")
        if isinstance(singularity_tol, bool) or not (isinstance(singularity_tol, (int, float)) and 0 <= singularity_tol < 1):
            raise ValueError(f"{func}: singularity_tol must be a number in [0, 1), got {singularity_tol!r}")

    @staticmethod
    def _sample(batch, k: int) -> str:
        if len(batch) <= 1:
            return f"sample {k}"
        return f"sample {k} (batch index {tuple(int(i) for i in np.unravel_index(k, batch))})"

    def _diagnose(self, g_sample, geometry) -> dict:
        out = ev.evaluate("diagnostics", {"g": np.asarray(g_sample, dtype=float).reshape(1, -1)}, geometry, 1,
                          "numpy", self.key)
        return {k: v[0] for k, v in out.items()}

    def _validity(self, func, out, flat, batch, geometry, tol, checks, errors):
        with np.errstate(invalid="ignore", over="ignore"):  # inf - inf in the fast-path sums
            return self._validity_checks(func, out, flat, batch, geometry, tol, checks, errors)

    def _validity_checks(self, func, out, flat, batch, geometry, tol, checks, errors):
        n = math.prod(batch)
        valid = np.ones(n, dtype=bool)
        if n == 0:
            return valid
        limbs = self.spec.limbs
        reach_limbs = [lb for lb in limbs if lb.reach is not None]
        if "reach" in checks and ("min_reach" in out or "reach" in out):
            rmin = out["min_reach"][:, 0] if "min_reach" in out else out["reach"].min(axis=1)
            if rmin.min() < 0:
                bad = rmin < 0
                k = int(np.flatnonzero(bad)[0])
                if errors == "raise":
                    d = self._diagnose(flat["g"][k], geometry)
                    i = int(np.argmin(d["reach"]))
                    lb = reach_limbs[i]
                    short = f"; {d['shortfall'][i] * 1e3:.4g} mm short" if "shortfall" in d else ""
                    count = int(bad.sum())
                    raise UnreachablePoseError(
                        f"{func}: the pose is unreachable at {self._sample(batch, k)}: {lb.name} cannot reach "
                        f"({lb.reach_doc or lb.reach.text} = {d['reach'][i]:.3g} < 0{short})"
                        + (f"; {count} of {n} samples are unreachable" if count > 1 else ""),
                        samples=np.flatnonzero(bad),
                        limbs=np.array([limbs.index(reach_limbs[j]) + 1 for j in np.flatnonzero(d["reach"] < 0)]),
                    )
                valid &= ~bad
        # a NaN measure means overflow inside the evaluator (reported below as such)
        overflow = np.zeros(n, dtype=bool)
        for name in ("min_transmission", "pivot_ratio"):
            if name in out:
                overflow |= np.isnan(out[name][:, 0])
        if "transmission" in checks and "min_transmission" in out:
            tmin = out["min_transmission"][:, 0]
            if not tmin.min() > tol:  # (NaN: overflow, above)
                bad = (tmin <= tol) & valid
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    if errors == "raise":
                        d = self._diagnose(flat["g"][k], geometry)
                        i = int(np.nanargmin(d["transmission"]))
                        lb = limbs[i]
                        what = lb.transmission_doc or (lb.transmission.text if lb.transmission is not None
                                                       else "transmission (Hadamard ratio of its unit-scaled J_i)")
                        raise SingularConfigurationError(
                            f"{func}: actuation singularity at {self._sample(batch, k)}: {lb.name}: {what} = "
                            f"{d['transmission'][i]:.3g} <= singularity_tol = {tol:g}",
                            samples=np.flatnonzero(bad),
                        )
                    valid &= ~bad
        if "pivot" in checks and "pivot_ratio" in out:
            ratio = out["pivot_ratio"][:, 0]
            if not ratio.min() > tol:
                bad = (ratio <= tol) & valid
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    if errors == "raise":
                        raise SingularConfigurationError(
                            f"{func}: J is singular or ill-conditioned at {self._sample(batch, k)}: QR pivot "
                            f"ratio {ratio[k]:.3g} <= singularity_tol = {tol:g} (constraint or actuation "
                            "singularity); see conditioning()",
                            samples=np.flatnonzero(bad),
                        )
                    valid &= ~bad
        for name, arr in out.items():  # overflow is never returned silently
            if name in _DIAGNOSTICS or (math.isfinite(np.sum(arr)) and not overflow.any()):
                continue
            bad = (~np.isfinite(arr.reshape(n, -1 if n else 1)).all(axis=1) | overflow) & valid
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                if errors == "raise":
                    biggest = max(float(np.max(np.abs(v[k]))) for v in flat.values())
                    raise ValueError(
                        f"{func}: {name} overflows (is not finite) at {self._sample(batch, k)}: the inputs, up "
                        f"to {biggest:.3g} in magnitude there, are too large to evaluate in double precision")
                valid &= ~bad
        return valid

    def _accuracy(self, func, name, out, flat, batch, geometry, backend, valid, errors):
        """A-posteriori error estimate near singularities and for cancelling rates.

        Contract: every returned output y (each output vector of a sample, e.g.
        its q_a_ddot (f,), its twist (6,), its J (N, 6)) satisfies
        ``|y - y*| <= ACCURACY_RTOL |y*| + ACCURACY_ATOL`` (2-norms, SI units)
        where y* is the exact value for the given double inputs; otherwise the
        sample raises :class:`SingularConfigurationError` (``'mask'``: NaN).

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
        elsewhere the measured errors are below 1e-10.  Verified against 100-digit mpmath in
        tests/test_singular_accuracy.py (figures there).
        """
        n = len(valid)
        if n == 0 or not valid.any():
            return valid
        ports = [o for o in out if o not in _DIAGNOSTICS]
        near = np.zeros(n, dtype=bool)
        for m_name in ("min_transmission", "pivot_ratio"):
            if m_name in out and out[m_name].min() < _SCREEN:  # (whole-array reductions: cheap)
                near |= out[m_name][:, 0] < _SCREEN
        L = dict(zip(self.parameters, geometry, strict=True))[self.spec.length]
        angle = np.array([c.unit == "rad" for c in self.spec.pose.coordinates])
        v = a = 0.0  # the largest rate [m/s] and acceleration input [m/s^2] of the batch
        for key in ("g_dot", "q_a_dot", "g_ddot", "q_a_ddot"):
            if key in flat and flat[key].size:
                x = flat[key]
                big = max(float(x.max()), -float(x.min())) * max(L, 1.0)
                if key.endswith("ddot"):
                    a = max(a, big)
                else:
                    v = max(v, big)
        threshold = 1e7 * _EPS * (v + v / L + v * v / L + a) - ACCURACY_ATOL
        if threshold > 0:  # an output smaller than that may be cancellation noise
            for o in ports:
                arr = out[o].reshape(n, -1)
                with np.errstate(invalid="ignore"):
                    # |y| >= |y_0|: only samples with a small first entry can be small (one strided pass)
                    cand = np.flatnonzero(~(np.abs(arr[:, 0]) >= threshold))
                    if len(cand):
                        near[cand] |= ~(np.linalg.norm(arr[cand], axis=1) >= threshold)
        idx = np.flatnonzero(near & valid)
        if len(idx) == 0:
            return valid
        estimate = {o: np.zeros(len(idx)) for o in ports}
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
                other = ev.evaluate(name, pert, tuple(geo), len(idx), backend, self.key)
                for o in ports:
                    d = np.linalg.norm((other[o] - out[o][idx]).reshape(len(idx), -1), axis=1)
                    estimate[o] = np.maximum(estimate[o], np.where(np.isnan(d), np.inf, d))
        norms = {o: np.zeros(n) for o in ports}
        for o in ports:
            norms[o][idx] = np.linalg.norm(out[o][idx].reshape(len(idx), -1), axis=1)
        bad = np.zeros(n, dtype=bool)
        first = {}  # port -> (sample, estimate, size) at its first failing sample
        for o in ports:
            y = norms[o][idx]
            e = _SAFETY["through_J_pinv" if "pivot_ratio" in out else "explicit"] * estimate[o]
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
                f"{self._sample(batch, k)}: estimated error {e:.3g} against its size {y:.3g}"
                + (f" ({measures})" if measures else "")
                + "; too close to a singularity, or rates so large that their products cancel",
                samples=np.flatnonzero(bad),
            )
        return valid & ~bad

    def _run(self, func, name, named, geometry, backend, errors, tol, checks):
        self._options(func, backend, errors, tol)
        geo = self._geometry(func, geometry)
        batch, flat = self._prepare(func, {k: (v, self._sizes[k]) for k, v in named.items()})
        n = math.prod(batch)
        out = ev.evaluate(name, flat, geo, n, backend, self.key)
        valid = self._validity(func, out, flat, batch, geo, tol, checks, errors)
        if "transmission" in checks:  # everything that divides by a transmission or inverts J
            valid = self._accuracy(func, name, out, flat, batch, geo, backend, valid, errors)
        shaped = {}
        for o, arr in out.items():
            if o in _DIAGNOSTICS:
                continue
            if errors == "mask" and not valid.all():
                arr = arr.copy()
                arr[~valid] = np.nan
            shaped[o] = arr.reshape(batch + arr.shape[1:])
        return shaped, valid.reshape(batch)

    @staticmethod
    def _result(value, valid, errors):
        return Masked(value, valid) if errors == "mask" else value

    # -- public API ---------------------------------------------------------------------
    @property
    def limits(self) -> dict:
        """The description's joint limits: ``{"limb 1 stroke": (min, max), "limb 1 S": (0, half angle),
        ...}`` in m or rad, in the order of the generated ``limits`` input (empty if none declared)."""
        from . import joint_limits as jl

        return {f"{limb} {joint}": tuple(row) for (limb, joint, _), row in
                zip(jl.limit_names(self.spec), jl.default_limits(self.spec).tolist(), strict=True)}

    def joint_limits(self, g, *, limits=None, geometry=None, backend="numpy", errors="raise"):
        """Margins to every declared joint limit (actuator stroke, passive joint ranges).

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates.
        limits : None, dict or array_like (n_limits, 2), optional
            [min, max] per limit (m or rad); None: the description's (:attr:`limits`); a dict
            overrides the named ones.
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
        from . import joint_limits as jl

        func = "joint_limits"
        self._options(func, backend, errors, 0.0)
        geo = self._geometry(func, geometry)
        batch, flat = self._prepare(func, {"g": (g, len(self.coordinates))})
        reach = self.inverse_kinematics(g, geometry=geometry, backend=backend, errors=errors)
        res = jl.margins(self, func, flat["g"], batch, geo, limits, backend, errors)
        if errors == "mask":
            res = res._replace(valid=res.valid & np.asarray(reach.valid).reshape(batch))
        return res

    def inverse_kinematics(self, g, *, geometry=None, backend="numpy", errors="raise",
                           singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Actuated joint displacements from the closed-form inverse kinematics.

        Parameters
        ----------
        g : array_like, shape (..., n_g)
            Generalized coordinates (see :attr:`coordinates`).

        Returns
        -------
        q : ndarray, shape (..., f) [m for sliders, rad for revolutes]
        """
        out, valid = self._run("inverse_kinematics", "inverse_kinematics", {"g": g}, geometry, backend, errors,
                               singularity_tol, ("reach",))
        return self._result(out["q"], valid, errors)

    def pose(self, g, *, geometry=None, backend="numpy", errors="raise"):
        """Platform pose: ``r`` (..., 3) position of O' [m], ``R`` (..., 3, 3) orientation."""
        out, valid = self._run("pose", "pose", {"g": g}, geometry, backend, errors, 0.0, ())
        return self._result((out["r"], out["R"]), valid, errors)

    def constrained_coordinates(self, g, *, geometry=None, backend="numpy"):
        """Values of the constrained coordinates (..., n_c), e.g. (phi, x, y) of the 3-PRS."""
        if not self.spec.pose.constrained:
            return np.zeros(np.shape(g)[:-1] + (0,))
        out, _ = self._run("constrained_coordinates", "pose", {"g": g}, geometry, backend, "raise", 0.0, ())
        return out["constrained"]

    def coordinate_maps(self, g, *, geometry=None, backend="numpy", errors="raise"):
        """J_v, H_v, J_w, H_w: ``v = J_v g_dot``, ``v_dot = J_v g_ddot + g_dot^T H_v g_dot``.

        Returns ``J_v`` (..., 3, n_g), ``H_v`` (..., 3, n_g, n_g), ``J_w``, ``H_w`` likewise,
        with ``H[..., i, j, k] = d J[..., i, k] / d g_j``."""
        out, valid = self._run("coordinate_maps", "coordinate_maps", {"g": g}, geometry, backend, errors, 0.0, ())
        return self._result((out["J_v"], out["H_v"], out["J_w"], out["H_w"]), valid, errors)

    def jacobian(self, g, *, geometry=None, backend="numpy", errors="raise", singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Generalized Jacobian J = [J_a; J_c] (Eq. 6), (..., N, 6): ``J $_t = (q_a_dot; 0)``."""
        out, valid = self._run("jacobian", "jacobian", {"g": g}, geometry, backend, errors, singularity_tol,
                               ("reach", "transmission"))
        return self._result(out["J"], valid, errors)

    def actuator_jacobian(self, g, *, geometry=None, backend="numpy", errors="raise",
                          singularity_tol=DEFAULT_SINGULARITY_TOL):
        """``dq/dg = J_a [J_v; J_w]``, (..., f, n_g)."""
        out, valid = self._run("actuator_jacobian", "actuator_jacobian", {"g": g}, geometry, backend, errors,
                               singularity_tol, ("reach", "transmission"))
        return self._result(out["J_q"], valid, errors)

    def hessian(self, g, *, geometry=None, backend="numpy", errors="raise", singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Manipulator Hessian H = [H_a; H_c] (Eq. 17, Fig. 2), (..., N, N, N), layer first:
        ``J A = q_ddot + q_dot^T H q_dot`` row by row."""
        out, valid = self._run("hessian", "hessian", {"g": g}, geometry, backend, errors, singularity_tol,
                               ("reach", "transmission", "pivot"))
        return self._result(out["H"], valid, errors)

    def twist(self, g, g_dot, *, geometry=None, backend="numpy", errors="raise"):
        """Platform twist ``(v; w)`` (..., 6) at O' from coordinate rates."""
        out, valid = self._run("twist", "twist", {"g": g, "g_dot": g_dot}, geometry, backend, errors, 0.0, ())
        return self._result(out["twist"], valid, errors)

    def accelerator(self, g, g_dot, g_ddot, *, geometry=None, backend="numpy", errors="raise"):
        """Platform accelerator ``(v_dot - w x v; w_dot)`` (..., 6) at O' (Eq. 13)."""
        out, valid = self._run("accelerator", "accelerator", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry,
                               backend, errors, 0.0, ())
        return self._result(out["accelerator"], valid, errors)

    def inverse_velocity(self, g, g_dot, *, geometry=None, backend="numpy", errors="raise",
                         singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Actuator rates ``q_a_dot = J_a $_t`` (Eq. 6), (..., f)."""
        out, valid = self._run("inverse_velocity", "inverse_velocity", {"g": g, "g_dot": g_dot}, geometry, backend,
                               errors, singularity_tol, ("reach", "transmission"))
        return self._result(out["q_a_dot"], valid, errors)

    def inverse_acceleration(self, g, g_dot, g_ddot, *, geometry=None, backend="numpy", errors="raise",
                             singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Actuator accelerations ``q_a_ddot = J_a A - $_t^T J_a^T H_a J_a $_t`` (Eq. 18), (..., f).

        Evaluated as ``(w_i . A - sum_{j<k} th_j th_k w_i . [$_j, $_k]) / (w_i . $_i)``
        with the limb joint rates ``th = J_i^-1 $_t`` (the same sum: ``J $_t = q_dot``
        and ``J_i^LP q_dot = th``), at each limb's reference point."""
        out, valid = self._run("inverse_acceleration", "inverse_acceleration",
                               {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend, errors,
                               singularity_tol, ("reach", "transmission"))
        return self._result(out["q_a_ddot"], valid, errors)

    def forward_velocity(self, g, q_a_dot, *, geometry=None, backend="numpy", errors="raise",
                         singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Platform twist ``$_t = J^+ (q_a_dot; 0)`` (Eq. 7), (..., 6)."""
        out, valid = self._run("forward_velocity", "forward_velocity", {"g": g, "q_a_dot": q_a_dot}, geometry,
                               backend, errors, singularity_tol, ("reach", "transmission", "pivot"))
        return self._result(out["twist"], valid, errors)

    def forward_acceleration(self, g, q_a_dot, q_a_ddot, *, geometry=None, backend="numpy", errors="raise",
                             singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Platform accelerator ``A = J^+ (q_ddot + q_dot^T H q_dot)`` (Eq. 19), (..., 6)."""
        out, valid = self._run("forward_acceleration", "forward_acceleration",
                               {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, geometry, backend, errors,
                               singularity_tol, ("reach", "transmission", "pivot"))
        return self._result(out["accelerator"], valid, errors)

    def limb_joint_rates(self, g, q_a_dot, *, geometry=None, backend="numpy", errors="raise",
                         singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Joint rates of every limb ``theta_dot_i = J_i^LP q_dot`` (Eq. 8), (..., L, 6):
        joint components from the base, then restriction intensities (zero)."""
        out, valid = self._run("limb_joint_rates", "limb_joint_rates", {"g": g, "q_a_dot": q_a_dot}, geometry,
                               backend, errors, singularity_tol, ("reach", "transmission", "pivot"))
        return self._result(out["theta_dot"], valid, errors)

    def limb_joint_accelerations(self, g, q_a_dot, q_a_ddot, *, geometry=None, backend="numpy", errors="raise",
                                 singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Joint accelerations of every limb (Eq. 20), (..., L, 6)."""
        out, valid = self._run("limb_joint_accelerations", "limb_joint_accelerations",
                               {"g": g, "q_a_dot": q_a_dot, "q_a_ddot": q_a_ddot}, geometry, backend, errors,
                               singularity_tol, ("reach", "transmission", "pivot"))
        return self._result(out["theta_ddot"], valid, errors)

    def motion(self, g, g_dot, g_ddot, *, geometry=None, backend="numpy", errors="raise",
               singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Everything along a path in one evaluation: a :class:`Motion` with q, q_a_dot,
        q_a_ddot (..., f), twist and ordinary acceleration (v_dot; w_dot) (..., 6)."""
        out, valid = self._run("motion", "motion", {"g": g, "g_dot": g_dot, "g_ddot": g_ddot}, geometry, backend,
                               errors, singularity_tol, ("reach", "transmission"))
        m = Motion(out["q"], out["q_a_dot"], out["q_a_ddot"], out["twist"], out["acceleration"])
        return self._result(m, valid, errors)

    # -- rigid-body dynamics (delegated to parakin.dynamics / parakin.inertia) -------------
    @property
    def body_names(self) -> tuple[str, ...]:
        """Moving bodies, in the order of the inertial parameters: the platform, then each limb's links."""
        return tuple(b.name for b in self.spec.bodies)

    def inertial_parameters(self, inertia=None, *, geometry=None):
        """The 10 standard inertial parameters per body, stacked: (10 n_bodies,).

        Per body ``(m, m c_x, m c_y, m c_z, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)`` [kg, kg m,
        kg m^2], first moment and inertia about the body origin on body axes, in the
        order of :attr:`body_names`.  ``inertia``: None (the description's values,
        evaluated with ``geometry``), a dict ``{body name: {"mass", "com", "inertia"}}``
        of overrides (com and inertia about the com, body axes), an inertia file
        (TOML, see :mod:`parakin.inertia`) or the pi vector itself.  Raises
        :class:`parakin.inertia.InertiaError` (a ValueError naming the body) for
        non-physical values."""
        from .inertia import inertial_parameters

        geo = self._geometry("inertial_parameters", geometry)
        return inertial_parameters(self.spec, dict(zip(self.parameters, geo, strict=True)), inertia)

    def inverse_dynamics(self, g, g_dot, g_ddot, *, inertia=None, gravity=None, wrench=None, geometry=None,
                         backend="numpy", errors="raise", singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Rigid-body inverse dynamics: actuator forces, constraint loads, actuator powers.

        Newton-Euler wrenches of every body from its twist and accelerator (partial
        sums of the limb's joint twists and of Eq. 13, with the limb joint rates and
        accelerations of Eqs. 8 and 20), projected by virtual work on the columns of
        J^+ through J_i^LP (see derive/dynamics.py).

        Parameters
        ----------
        g, g_dot, g_ddot : array_like, shape (..., n_g)
            Pose, rates and accelerations of the generalized coordinates.
        inertia : see :meth:`inertial_parameters`
            Default: the description's values.
        gravity : array_like, shape (3,), optional
            Gravitational acceleration [m/s^2] on base axes; default the
            description's (``(0, 0, -9.81)`` for the built-ins).
        wrench : array_like, shape (..., 6), optional
            External wrench ON the platform, ``(f [N]; m [N m])`` with the moment
            about O', base axes (e.g. a cutting force: :meth:`wrench_at_point`).

        Returns
        -------
        Dynamics
            ``force`` (..., f): the force [N] (torque [N m] for a revolute
            actuator) each actuator exerts on its moving link, positive along the
            actuated joint's positive direction (the direction q grows);
            ``constraint`` (..., N - f): for each constraint row k of J (row f + k),
            the intensity with which the constraint wrench ``J_c[k]`` appears in the
            wrench its limb exerts on the platform, written in the limb's
            normalized reciprocal basis (rows of J_i^-T); equivalently that wrench's
            power on the limb's restriction twist (normalized to ``J_c[k] . $_c = 1``).
            Units: N times the inverse unit of J_c's force part (N m for the 3-PRS,
            whose J_c rows are ``(s2; a_i x s2) / (l3 s1.s3)``).  With massless limb
            links, ``J_a^T force + J_c^T constraint`` is the platform's Newton-Euler
            wrench minus ``wrench``.  ``power`` (..., f): ``force * q_a_dot`` [W].
            With ``errors='mask'``: ``Masked(Dynamics, valid)``.

        Raises
        ------
        ValueError
            Bad shapes or values of any input; :class:`parakin.inertia.InertiaError`
            for non-physical inertia; the usual unreachable/singular pose errors.
        """
        from .dynamics import inverse_dynamics

        return inverse_dynamics(self, g, g_dot, g_ddot, inertia=inertia, gravity=gravity, wrench=wrench,
                                geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol)

    def dynamics_regressor(self, g, g_dot, g_ddot, *, gravity=None, geometry=None, backend="numpy", errors="raise",
                           singularity_tol=DEFAULT_SINGULARITY_TOL):
        """Regressor Y (..., f, 10 n_bodies) of the actuator forces: ``force = Y @ pi``
        (no external wrench), pi from :meth:`inertial_parameters`.  The dynamics is
        linear in the inertial parameters: this is what identifies them from measured
        actuator forces.  Arguments as :meth:`inverse_dynamics`."""
        from .dynamics import dynamics_regressor

        return dynamics_regressor(self, g, g_dot, g_ddot, gravity=gravity, geometry=geometry, backend=backend,
                                  errors=errors, singularity_tol=singularity_tol)

    def wrench_at_point(self, force, point, *, g=None, axes="platform", geometry=None):
        """The wrench (..., 6) at O' of a force applied at a point of the platform.

        Parameters
        ----------
        force : array_like, shape (..., 3)
            Force on the platform [N], base axes (e.g. the cutting force on the tool).
        point : array_like, shape (..., 3)
            Point of application measured from O' [m]: on platform axes
            (``axes='platform'``, the default: the tool tip is a fixed point of the
            platform; needs the pose ``g``) or on base axes (``axes='base'``).

        Returns
        -------
        wrench : ndarray, shape (..., 6)
            ``(f; p x f)`` with ``p`` the point on base axes: the ``wrench`` argument
            of :meth:`inverse_dynamics`.
        """
        from .dynamics import wrench_at_point

        return wrench_at_point(self, force, point, g=g, axes=axes, geometry=geometry)

    def conditioning(self, g, *, geometry=None, length=None, backend="numpy", errors="raise"):
        """Condition number of the unit-scaled generalized Jacobian, (...).

        ``cond_2(D_r J D_c)``: ``D_c`` divides the moment columns by a
        characteristic length L (default the description's ``length``);
        ``D_r`` keeps the actuation rows (actuator rate per unit twist; times
        L for a revolute actuator) and scales the constraint rows, whose size
        is only a normalization convention, to unit length.  Every entry is
        then dimensionless: the measure does not depend on the unit of length.
        Large near actuation (limb) singularities, where actuation rows grow,
        and near constraint singularities, where the rows become dependent;
        ``inf`` at a singularity.
        """
        geo = self._geometry("conditioning", geometry)
        L = dict(zip(self.parameters, geo, strict=True))[self.spec.length] if length is None else length
        if isinstance(L, bool) or not (isinstance(L, (int, float)) and math.isfinite(L) and L > 0):
            raise ValueError(f"conditioning: length must be a positive finite length [m], got {L!r}")
        self._options("conditioning", backend, errors, 0.0)
        batch, flat = self._prepare("conditioning", {"g": (g, len(self.coordinates))})
        n = math.prod(batch)
        out = ev.evaluate("jacobian", flat, geo, n, backend, self.key)
        # J itself goes through the overflow check: a non-finite J is overflow, not a singularity
        checked = {k: out[k] for k in ("min_reach", "J") if k in out}
        valid = self._validity("conditioning", checked, flat, batch, geo, 0.0, ("reach",), errors)
        d_c = np.array([1, 1, 1, 1 / L, 1 / L, 1 / L])
        d_r = np.ones((n, self.N, 1))
        for r, lb in enumerate(lb for lb in self.spec.limbs if lb.actuated):
            if lb.actuated_type != "P":
                d_r[:, r] = L
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            J = np.where(valid[:, None, None], out["J"], 0.0) * d_c
            norms = np.linalg.norm(J[:, self.f:, :], axis=2, keepdims=True)
            # a vanishing constraint wrench is a singularity (cond = inf); everything
            # else that is not finite below is overflow of finite inputs
            vanishing = (norms == 0).any(axis=(1, 2))
            d_r[:, self.f:] = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1.0), 1.0)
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
                    f"conditioning: the unit-scaled J overflows (is not finite) at {self._sample(batch, k)}: the "
                    f"inputs, up to {biggest:.3g} in magnitude there, are too large to evaluate in double precision")
            valid = valid & ~overflow
        cond[~valid] = np.nan
        return self._result(cond.reshape(batch), valid.reshape(batch), errors)

    def forward_kinematics(self, q, *, g0=None, geometry=None, tol=1e-12, max_iterations=40, errors="raise"):
        """Forward position kinematics: the pose g with ``inverse_kinematics(g) = q``.

        Newton's method on the closure equations ``q(g) - q_target = 0`` with
        the actuator Jacobian ``dq/dg = J_a [J_v; J_w]`` (minimum-norm steps,
        so a coordinate the actuators do not determine, like psi of the 3-PRS
        at theta = 0, is left where it is) and a backtracking line search.

        Convergence: every sample's residual ``max_i |q_i(g) - q_target_i|``
        at most ``tol`` (in the actuators' units, m or rad).  Assembly mode:
        the inverse kinematics fixes each limb's branch (e.g. sliders below
        the platform) and Newton from ``g0`` converges to the pose connected
        to ``g0``, so choose ``g0`` in the wanted assembly mode; the default
        is the description's home pose.  Several g may describe one pose
        (for the 3-PRS and 3-RPS, (psi, theta) and (psi + pi, -theta)); the
        result is reported in the description's canonical chart
        (``pose.canonical``: there theta >= 0 and psi in (-pi, pi]), each
        change checked to leave the pose as it was.

        Parameters
        ----------
        q : array_like, shape (..., f)
            Actuator displacements.
        g0 : array_like, shape (..., n_g), optional
            Initial guesses (default: the home pose).

        Returns
        -------
        g : ndarray, shape (..., n_g)

        Raises
        ------
        ValueError
            If a sample does not converge (no pose reaches q near g0).
        """
        self._options("forward_kinematics", "numpy", errors, 0.0)
        if not (isinstance(tol, (int, float)) and tol > 0) or not (isinstance(max_iterations, int) and max_iterations > 0):
            raise ValueError("forward_kinematics: tol must be positive and max_iterations a positive integer")
        ng = len(self.coordinates)
        if g0 is None:
            home = dict(self.spec.pose.home)
            g0 = [home.get(c, 0.0) for c in self.coordinates]
        batch, flat = self._prepare("forward_kinematics", {"q": (q, self.f), "g": (g0, ng)})
        n = math.prod(batch)
        geo = self._geometry("forward_kinematics", geometry)
        target, g = flat["q"], flat["g"].copy()

        def residual(gg, rows):
            out = ev.evaluate("inverse_kinematics", {"g": gg}, geo, len(gg), "numpy", self.key)
            res = out["q"] - target[rows]
            if "reach" in out:
                res[(out["reach"] < 0).any(axis=1)] = np.inf  # unreachable: reject the step
            return res

        err = np.full(n, np.inf)
        res = residual(g, np.arange(n)) if n else np.zeros((0, self.f))
        err[:] = np.max(np.abs(res), axis=1) if n else 0
        active = err > tol
        for _ in range(max_iterations):
            if not active.any():
                break
            idx = np.flatnonzero(active)
            out = ev.evaluate("actuator_jacobian", {"g": g[idx]}, geo, len(idx), "numpy", self.key)
            # an unreachable guess has a NaN J_q (LAPACK's SVD fails on it): no step, so it stalls
            J_q = np.where(np.isfinite(out["J_q"]).all(axis=(1, 2))[:, None, None], out["J_q"], 0.0)
            with np.errstate(invalid="ignore", over="ignore"):
                step = -np.einsum("nij,nj->ni", np.linalg.pinv(J_q), np.where(np.isfinite(res[idx]), res[idx], 0))
            r0 = err[idx]
            alpha = np.ones(len(idx))
            for _ in range(30):  # backtracking: accept the first alpha that reduces the residual
                trial = g[idx] + alpha[:, None] * step
                with np.errstate(invalid="ignore"):
                    r_new = residual(trial, idx)
                e_new = np.max(np.abs(r_new), axis=1)
                ok = e_new < r0
                if ok.all():
                    break
                alpha = np.where(ok, alpha, alpha / 2)
            g[idx] = np.where(ok[:, None], trial, g[idx])
            res[idx] = np.where(ok[:, None], r_new, res[idx])
            err[idx] = np.where(ok, e_new, err[idx])
            active[idx] = ok & (err[idx] > tol)  # stalled samples (no decrease) stop here
        valid = err <= tol
        g[valid] = self._canonical_chart(g[valid], geo)
        if not valid.all() and errors == "raise":
            k = int(np.flatnonzero(~valid)[0])
            raise ValueError(
                f"forward_kinematics: no convergence at {self._sample(batch, k)}: residual {err[k]:.3g} > tol = "
                f"{tol:g} after {max_iterations} Newton iterations from g0 = {flat['g'][k].tolist()} (q unreachable, "
                "or g0 in another assembly mode or across a singularity)")
        g_out = g.copy()
        if errors == "mask":
            g_out[~valid] = np.nan
        return self._result(g_out.reshape(batch + (ng,)), valid.reshape(batch), errors)

    def _canonical_chart(self, g, geo):
        """g (n, n_g) in the description's canonical chart (``pose.canonical``):
        the ``nonnegative`` coordinate made >= 0 by its ``flip`` map, periodic
        angles in (-pi, pi]; each change checked to leave the pose (r, R) as it was."""
        pose = self.spec.pose
        names = list(self.coordinates)
        out = g.copy()
        if pose.nonnegative is not None:
            neg = out[:, names.index(pose.nonnegative)] < 0
            if neg.any():
                env = {n: g[neg, i] for i, n in enumerate(names)}
                for name, expr in pose.flip:
                    out[neg, names.index(name)] = expr.evaluate(env, NUMPY)
        for name in pose.periodic:
            i = names.index(name)
            out[:, i] = np.pi - np.mod(np.pi - out[:, i], 2 * np.pi)
        changed = np.flatnonzero(np.any(out != g, axis=1))
        if len(changed):
            before = ev.evaluate("pose", {"g": g[changed]}, geo, len(changed), "numpy", self.key)
            after = ev.evaluate("pose", {"g": out[changed]}, geo, len(changed), "numpy", self.key)
            # the same pose up to rounding of O(1) trigonometry (and |r| ~ 1 m)
            dev = np.maximum(np.abs(before["r"] - after["r"]).max(axis=1),
                             np.abs(before["R"] - after["R"]).reshape(len(changed), -1).max(axis=1))
            if dev.max() > 1e-9:
                k = int(changed[np.argmax(dev)])
                raise DescriptionError(
                    f"{self.name}: pose.canonical maps g = {g[k].tolist()} to {out[k].tolist()}, another pose "
                    f"(differs by {dev.max():.3g}); fix the description's flip or periodic coordinates")
        return out

    def forward_motion(self, q, q_a_dot, q_a_ddot, *, g0=None, geometry=None, backend="numpy", errors="raise",
                       singularity_tol=DEFAULT_SINGULARITY_TOL, tol=1e-12):
        """Platform pose and motion from the actuators alone: :meth:`forward_kinematics`
        (Newton's method from ``g0``), then the twist ``J^+ (q_a_dot; 0)``
        (Eq. 7) and the accelerator (Eq. 19) at that pose.

        Parameters
        ----------
        q, q_a_dot, q_a_ddot : array_like, shape (..., f)
            Actuator displacements, rates and accelerations [m or rad, per s, per s^2].
        g0 : array_like, shape (..., n_g), optional
            Initial guesses of the pose (default: the home pose); they select
            the assembly mode, as in :meth:`forward_kinematics`.

        Returns
        -------
        ForwardMotion
            ``g`` (..., n_g); ``twist``, ``accelerator`` and the ordinary
            ``acceleration`` (v_dot; w_dot) of the platform at O' (..., 6).
            With ``errors='mask'``: ``Masked(ForwardMotion, valid)``, invalid
            where Newton did not converge or the pose is singular.

        Raises
        ------
        SingularConfigurationError
            Also where q determines the pose too loosely for the accuracy
            contract: Newton's next step (rounding-level residual times
            cond(J_q)) would move g, twist or accelerator by more than 1e-6
            relative (see ``_pose_error``).
        """
        self._options("forward_motion", backend, errors, singularity_tol)
        home = dict(self.spec.pose.home)
        ng = len(self.coordinates)
        g0 = [home.get(c, 0.0) for c in self.coordinates] if g0 is None else g0
        batch, flat = self._prepare("forward_motion", {"q": (q, self.f), "q_a_dot": (q_a_dot, self.f),
                                                       "q_a_ddot": (q_a_ddot, self.f), "g0": (g0, ng)})
        fk = self.forward_kinematics(flat["q"], g0=flat["g0"], geometry=geometry, tol=tol, errors=errors)
        kw = dict(geometry=geometry, backend=backend, errors=errors, singularity_tol=singularity_tol)
        if errors == "raise":
            twist = self.forward_velocity(fk, flat["q_a_dot"], **kw)
            A = self.forward_acceleration(fk, flat["q_a_dot"], flat["q_a_ddot"], **kw)
            self._pose_error(fk, flat, twist, A, np.ones(len(fk), dtype=bool), batch, kw, "raise")
            out = ForwardMotion(fk, twist, A, _acceleration(twist, A))
            return ForwardMotion(*(x.reshape(batch + x.shape[1:]) for x in out))
        # evaluate where Newton failed at the guess instead, then mask those samples
        g = np.where(fk.valid[:, None], fk.value, flat["g0"])
        twist = self.forward_velocity(g, flat["q_a_dot"], **kw)
        A = self.forward_acceleration(g, flat["q_a_dot"], flat["q_a_ddot"], **kw)
        valid = fk.valid & twist.valid & A.valid
        valid = self._pose_error(g, flat, twist.value, A.value, valid, batch, kw, "mask")
        out = ForwardMotion(g, twist.value, A.value, _acceleration(twist.value, A.value))
        out = ForwardMotion(*(np.where(valid[:, None], x, np.nan).reshape(batch + x.shape[1:]) for x in out))
        return Masked(out, valid.reshape(batch))

    def _pose_error(self, g, flat, twist, A, valid, batch, kw, errors):
        """Accuracy of :meth:`forward_motion` beyond the evaluators' own: the pose g
        from Newton's method is off by about its next step ``dg = -J_q^+ (q(g) - q*)``
        (rounding-level residual times cond(J_q), large near a singularity); g,
        twist and accelerator must stay within the accuracy contract when g moves
        by dg (estimate: twice the change).  Returns the valid samples."""
        idx = np.flatnonzero(valid)
        if len(idx) == 0:
            return valid
        geo = self._geometry("forward_motion", kw["geometry"])
        gi = g[idx]
        qi = ev.evaluate("inverse_kinematics", {"g": gi}, geo, len(idx), "numpy", self.key)["q"]
        J_q = ev.evaluate("actuator_jacobian", {"g": gi}, geo, len(idx), "numpy", self.key)["J_q"]
        with np.errstate(all="ignore"):
            dg = -np.einsum("nij,nj->ni", np.linalg.pinv(J_q), qi - flat["q"][idx])
        mask = dict(kw, errors="mask")
        tw2 = self.forward_velocity(gi + dg, flat["q_a_dot"][idx], **mask)
        A2 = self.forward_acceleration(gi + dg, flat["q_a_dot"][idx], flat["q_a_ddot"][idx], **mask)
        bad = ~(tw2.valid & A2.valid)
        what = np.full(len(idx), "", dtype=object)
        for label, y, change in (("g", gi, dg), ("twist", twist[idx], tw2.value - twist[idx]),
                                 ("accelerator", A[idx], A2.value - A[idx])):
            e = 2 * np.linalg.norm(change, axis=1)
            b = ~(e <= ACCURACY_RTOL * np.linalg.norm(y, axis=1) + ACCURACY_ATOL)
            what[b & (what == "")] = label
            bad |= b
        if bad.any() and errors == "raise":
            j = int(np.flatnonzero(bad)[0])
            raise SingularConfigurationError(
                f"forward_motion: the pose is determined by q only to {np.linalg.norm(dg[j]):.3g} at "
                f"{self._sample(batch, int(idx[j]))} (Newton's next step; J_q is ill-conditioned there), so "
                f"{what[j] or 'the motion'} cannot be computed to {ACCURACY_RTOL:g} relative",
                samples=idx[bad])
        out = valid.copy()
        out[idx[bad]] = False
        return out

    def manipulator(self, g, *, geometry=None):
        """The same mechanism in the generic engine (:class:`parakin.parallel.ParallelManipulator`),
        from the description's screws evaluated in NumPy (J_i, J_i^LP, ... for cross-checks)."""
        from . import screw_formulas as sf
        from .mechanisms.model import MechanismModel
        from .parallel import Limb, ParallelManipulator

        geo = self._geometry("manipulator", geometry)
        self.inverse_kinematics(g, geometry=dict(zip(self.parameters, geo, strict=True)))  # reachability first
        batch, flat = self._prepare("manipulator", {"g": (g, len(self.coordinates))})
        values = dict(zip(self.parameters, geo, strict=True))
        values.update({c: flat["g"][:, k] for k, c in enumerate(self.coordinates)})
        if self.spec.pose.constrained:
            cc = self.constrained_coordinates(flat["g"], geometry=dict(zip(self.parameters, geo, strict=True)))
            values.update({c: cc[:, k] for k, c in enumerate(self.spec.pose.constrained)})
        model = MechanismModel(self.spec, NUMPY, values)
        limbs = []
        for lm in model.limbs:
            back = sf.scale(-1, lm.ref_offset)

            def stack(screws, move):
                return np.stack([NUMPY.join(move(t, back)) for t in screws], axis=-2).reshape(batch + (len(screws), 6))

            basis = stack(lm.adj, sf.move_wrench)  # generalized_jacobian_inverse normalizes the rows
            wa = basis[..., lm.actuated, :] if lm.actuated is not None else None
            limbs.append(Limb(
                twists=stack(lm.twists, sf.move_twist),
                constraint_wrenches=basis[..., lm.n:, :],
                restriction_twists=stack(lm.restriction, sf.move_twist) if lm.restriction else np.zeros(batch + (0, 6)),
                actuated=lm.actuated, actuation_wrench=wa,
                wrench_basis=basis,
                name=lm.spec.name,
            ))
        return ParallelManipulator(limbs)


_CACHE: dict[str, Mechanism] = {}


def _acceleration(twist, accelerator):
    """Ordinary acceleration (v_dot; w_dot) of O' from the accelerator (Eq. 13):
    v_dot = A_v + w x v."""
    v, w = twist[..., :3], twist[..., 3:]
    return np.concatenate([accelerator[..., :3] + np.cross(w, v), accelerator[..., 3:]], axis=-1)


def get(name_or_path) -> Mechanism:
    """A cached :class:`Mechanism` (built-ins are loaded once per process)."""
    key = str(name_or_path)
    if key not in _CACHE:
        _CACHE[key] = Mechanism(name_or_path)
    return _CACHE[key]

