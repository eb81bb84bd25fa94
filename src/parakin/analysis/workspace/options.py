"""The options of a map, checked once before any work: geometry, quantities, actuator,
force and joint limits, backend and tolerances, gathered in one :class:`_Job`; and the
``attrs`` a map records of them."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from parakin.analysis.workspace.fields import FORCE, LIMITS, QUANTITIES, STATUS
from parakin.analysis.workspace.grid import _mechanism, _parse_grid
from parakin.core import joint_limits as jlm
from parakin.inputs import as_real_array
from parakin.mechanism import Mechanism, Parameters
from parakin.runtime import evaluators as ev
from parakin.runtime.evaluators import resolve_backend


@dataclass(frozen=True)
class _Job:
    """A map to compute, its options checked: what :func:`_prepare` returns.

    ``length`` is the characteristic length L [m]; ``rate``, ``accel`` (f,) the actuator
    limits; ``axes`` (None for samples), ``samples`` (n, n_g) (a :class:`_TensorGrid`, an
    array or a dask array) and ``shape`` the grid; ``dyn`` the options of the force
    quantities (None without them); ``lim`` the joint limits to check (None: none)."""

    mech: Mechanism
    quantities: tuple[str, ...]
    params: Parameters
    backend: str
    tol: float
    chunk: int
    length: float
    rate: np.ndarray
    accel: np.ndarray
    axes: dict | None
    samples: Any
    shape: tuple[int, ...]
    dyn: dict | None
    lim: np.ndarray | None

    def block_options(self) -> tuple:
        """The arguments of :func:`~parakin.analysis.workspace.block._evaluate_block` after
        ``(mech, g, params)``."""
        return self.backend, self.quantities, self.tol, self.rate, self.accel, self.length, self.dyn, self.lim


def _parameters(mech, geometry) -> Parameters:
    if geometry is None:
        return mech.default_geometry
    if isinstance(geometry, Parameters):
        return mech.geometry(**geometry.as_dict())
    if isinstance(geometry, Mapping):
        return mech.geometry(**dict(geometry))
    try:
        return mech.geometry(**{n: getattr(geometry, n) for n in mech.parameters})
    except AttributeError:
        raise ValueError(f"workspace_map: geometry must be None, a mapping or an object with the parameters "
                         f"{', '.join(mech.parameters)}, got {type(geometry).__name__}") from None


def _limits(mech, value, what) -> np.ndarray:
    arr = as_real_array(value, what, "workspace_map", f"() or ({mech.f},)")
    arr = np.broadcast_to(arr, (mech.f,)) if arr.ndim == 0 else arr
    if arr.shape != (mech.f,) or not (arr > 0).all():
        raise ValueError(f"workspace_map: {what} must be one positive number or {mech.f} (one per actuator, "
                         f"SI units), got {value!r}")
    return np.array(arr, dtype=float)


def _quantities(quantities) -> tuple[str, ...]:
    if isinstance(quantities, str):
        quantities = (quantities,)
    quantities = tuple(quantities)
    bad = [q for q in quantities if q not in QUANTITIES]
    if bad:
        raise ValueError(f"workspace_map: unknown quantity {bad[0]!r} (known: {', '.join(QUANTITIES)})")
    return tuple(q for q in QUANTITIES if q in quantities)  # canonical order, no duplicates


def _check_options(mech, backend, singularity_tol, chunk, length, params):
    if backend not in ev.BACKENDS:
        raise ValueError(f"workspace_map: backend must be one of {ev.BACKENDS}, got {backend!r}")
    if isinstance(singularity_tol, bool) or not (isinstance(singularity_tol, (int, float)) and 0 <= singularity_tol < 1):
        raise ValueError(f"workspace_map: singularity_tol must be a number in [0, 1), got {singularity_tol!r}")
    if isinstance(chunk, bool) or not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise ValueError(f"workspace_map: chunk must be a positive integer, got {chunk!r}")
    L = params.as_dict()[mech.spec.length] if length is None else length
    if isinstance(L, bool) or not (isinstance(L, (int, float)) and math.isfinite(L) and L > 0):
        raise ValueError(f"workspace_map: length must be a positive finite length [m], got {length!r}")
    return float(L)


def _attrs(job: _Job) -> dict:
    """The ``attrs`` of ``job``'s map (see :class:`~parakin.analysis.workspace.map.WorkspaceMap`)."""
    mech, params, dyn, lim = job.mech, job.params, job.dyn, job.lim
    coords = mech.spec.pose.coordinates
    units = {"P": ("m/s", "m/s^2"), "R": ("rad/s", "rad/s^2")}
    act = [lb.actuated_type for lb in mech.spec.limbs if lb.actuated]
    return {
        "mechanism": mech.name, "title": mech.spec.title,
        "coordinates": list(mech.coordinates), "coordinate_units": [c.unit for c in coords],
        "limbs": list(mech.limb_names),
        "geometry": params.as_dict(), "geometry_units": {p.name: p.unit for p in mech.spec.parameters},
        "length": job.length, "backend": job.backend, "singularity_tol": job.tol,
        "quantities": list(job.quantities), "units": {q: QUANTITIES[q][0] for q in job.quantities},
        "rate_limits": job.rate.tolist(), "acceleration_limits": job.accel.tolist(),
        "limit_units": [list(units.get(t, ("?", "?"))) for t in act],
        "status": {str(k): list(v) for k, v in STATUS.items()},
        "limit_names": list(mech.limits) if lim is not None else [],
        "joint_limits": lim.tolist() if lim is not None else None,
        **({} if dyn is None else {
            "force_limits": None if dyn["force_limits"] is None else dyn["force_limits"].tolist(),
            "gravity": np.asarray(mech.spec.gravity if dyn["gravity"] is None else dyn["gravity"], float).tolist(),
            "wrench": None if dyn["wrench"] is None else np.asarray(dyn["wrench"], float).tolist(),
            "inertial_parameters": mech.inertial_parameters(dyn["inertia"], geometry=params).tolist()}),
    }


def _dynamics_options(mech, quantities, force_limits, inertia, gravity, wrench):
    """The options of the force quantities (None when none is requested), checked once here."""
    if not any(q in FORCE for q in quantities):
        return None
    if not mech.spec.bodies:
        raise ValueError(f"workspace_map: {mech.name} declares no bodies, so it has no dynamics for "
                         f"{', '.join(q for q in quantities if q in FORCE)}")
    needs = [q for q in quantities if q in FORCE and q != "force_hold"]
    if needs and force_limits is None:
        raise ValueError(f"workspace_map: {', '.join(needs)} need force_limits (N, or N m for revolute actuators)")
    limits = None if force_limits is None else _limits(mech, force_limits, "force_limits")
    if wrench is not None:
        wrench = as_real_array(wrench, "wrench", "workspace_map", "(6,)")
        if wrench.shape != (6,):
            raise ValueError(f"workspace_map: wrench needs the shape (6,) (f [N]; m [N m] about O', base axes), "
                             f"got shape {wrench.shape}")
    mech.inertial_parameters(inertia)  # checks the inertia (InertiaError, a ValueError) before any work
    return {"force_limits": limits, "inertia": inertia, "gravity": gravity, "wrench": wrench}


def _joint_limits(mech, limits, quantities):
    """The joint limits to check, (n_limits, 2) [m, rad], or None (``limits=False`` or none declared)."""
    names = jlm.limit_names(mech.spec)
    wanted = [q for q in quantities if q in LIMITS]
    if limits is False:
        if wanted:
            raise ValueError(f"workspace_map: {', '.join(wanted)} need the joint limits (limits=False given)")
        return None
    if not names:
        if limits is not None or wanted:
            raise ValueError(f"workspace_map: {mech.name} declares no joint limits"
                             + (f" (needed by {', '.join(wanted)})" if wanted else ""))
        return None
    kinds = {kind == "stroke" for _, _, kind in names}
    for q in wanted:
        if (q == "stroke_margin") not in kinds:
            raise ValueError(f"workspace_map: {mech.name} declares no {'stroke' if q == 'stroke_margin' else 'passive joint'}"
                             f" limits for {q}")
    return jlm.as_limits("workspace_map", limits, jlm.default_limits(mech.spec), names, mech.spec)


def _prepare(mechanism, grid, resolution, quantities, geometry, backend, singularity_tol, chunk, length,
             rate_limits, acceleration_limits, force_limits=None, inertia=None, gravity=None, wrench=None,
             limits=None) -> _Job:
    mech = _mechanism(mechanism)
    quantities = _quantities(quantities)
    params = _parameters(mech, geometry)
    backend = resolve_backend(backend, "workspace_map")  # ('auto': the blocks call the evaluators directly)
    L = _check_options(mech, backend, singularity_tol, chunk, length, params)
    rate = _limits(mech, rate_limits, "rate_limits")
    accel = _limits(mech, acceleration_limits, "acceleration_limits")
    axes, samples, shape = _parse_grid(mech, grid, resolution)
    dyn = _dynamics_options(mech, quantities, force_limits, inertia, gravity, wrench)
    lim = _joint_limits(mech, limits, quantities)
    return _Job(mech, quantities, params, backend, singularity_tol, chunk, L, rate, accel, axes, samples, shape, dyn,
                lim)
