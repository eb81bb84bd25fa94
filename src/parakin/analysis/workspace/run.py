"""Running a map: chunk by chunk in this process (on a thread pool for backend 'c', with a
progress bar), or block by block on dask; for one geometry or a sweep of them."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping

import numpy as np

from parakin import budget
from parakin.analysis.workspace.block import _evaluate_block
from parakin.analysis.workspace.fields import _INT_FIELDS, CAPABILITY, KINEMATIC
from parakin.analysis.workspace.grid import _is_dask, _mechanism
from parakin.analysis.workspace.map import WorkspaceMap
from parakin.analysis.workspace.options import _attrs, _Job, _parameters, _prepare
from parakin.inputs import as_real_array
from parakin.mechanism import DEFAULT_SINGULARITY_TOL, Parameters, get
from parakin.progress import bar as progress_bar
from parakin.runtime import threads as batch_threads
from parakin.runtime.evaluators import DEFAULT_BACKEND

DEFAULT_CHUNK = 65536  # poses per chunk: a 6x6 J per pose is 19 MB of temporaries

# The memory of a map, for parakin.budget: each pose's row of fields (the integer fields and 8
# bytes per quantity) ROW_COPIES times (the fields, their reshaped or unpacked copies; measured:
# the peak RSS grows by 2.1 rows per pose between 0.2 and 0.5 million poses of the 3-PRS with 10
# quantities), and CHUNK_POSE_BYTES per pose of every chunk being evaluated at once (the blocks'
# temporaries: about 1 kB per pose measured with every quantity, rounded up).
ROW_COPIES = 3
CHUNK_POSE_BYTES = 1500
# a dask grid: the blocks packed as float64 columns, their concatenation and the unpacked fields
# (measured: 4.1 rows per pose between 0.2 and 0.5 million poses, as above)
DASK_ROW_COPIES = 5


def map_bytes(n, quantities, chunk=DEFAULT_CHUNK, workers=1, copies=ROW_COPIES) -> float:
    """Bytes a map of ``n`` poses needs at its peak: ``copies`` rows of fields per pose and the
    temporaries of ``workers`` chunks of ``chunk`` poses (see :data:`CHUNK_POSE_BYTES`)."""
    row = sum(np.dtype(t).itemsize for t in _INT_FIELDS.values()) + 8 * len(quantities)
    return float(n) * copies * row + min(float(n), float(chunk) * workers) * CHUNK_POSE_BYTES


def _check_budget(job: _Job, threads, maps=1) -> None:
    """Refuse (:func:`parakin.budget.check`) ``maps`` maps of ``job``'s grid that would not fit (a
    sweep's maps: one row more each, for their stack)."""
    n = job.samples.shape[0] if _is_dask(job.samples) else len(job.samples)
    workers = batch_threads.requested(threads, "workspace_map") if job.backend == "c" else 1
    what = f"geometry_sweep: {maps} maps" if maps > 1 else "workspace_map: a map"
    shape = " x ".join(str(k) for k in job.shape)
    copies = (DASK_ROW_COPIES if _is_dask(job.samples) else ROW_COPIES) + (maps > 1)
    budget.check(map_bytes(float(n) * maps, job.quantities, job.chunk, workers, copies),
                 f"{what} of {n:.4g} poses ({shape}, {len(job.quantities)} quantities)",
                 "lower the resolution, narrow the grid or map fewer quantities")


def _dask_block(g, key, geometry, backend, quantities, tol, rate, accel, length, dyn=None, lim=None):
    """One dask block: the block's fields packed as float64 columns (exact for the integer fields)."""
    mech = get(key)
    g = as_real_array(g, "grid", "workspace_map", f"(n, {len(mech.coordinates)})")  # NaN/inf refused here too
    out = _evaluate_block(mech, np.ascontiguousarray(g, dtype=float), mech.geometry(**geometry), backend,
                          quantities, tol, rate, accel, length, dyn, lim)
    return np.stack([out[k].astype(float) for k in (*_INT_FIELDS, *quantities)], axis=1)


class _Progress:
    """Progress of a map: a bar on stderr (:mod:`parakin.progress`), or a callback."""

    def __init__(self, progress, total, label):
        self.total, self.done = total, 0
        self.callback = progress if callable(progress) else None
        self.bar = None if self.callback else progress_bar(total, label, unit="poses", show=progress)

    def __call__(self, done):
        if self.callback is not None:
            self.callback(done, self.total)
            return
        self.bar.update(done - self.done)
        self.done = done
        if done >= self.total:
            self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if self.bar is not None and kind is not None:  # an error: clear the bar, the message follows
            self.bar.leave = False
            self.bar.close()


def _run_local(job: _Job, progress, label, threads=None) -> dict:
    """The fields of ``job``'s map computed in this process, each of shape ``job.shape``."""
    samples, chunk, n = job.samples, job.chunk, len(job.samples)
    data = {k: np.empty(n, dtype=t) for k, t in _INT_FIELDS.items()}
    data.update({q: np.empty(n) for q in job.quantities})
    # backend 'c': `threads` chunks at a time on the thread pool (each as in one thread: the same
    # map); progress is reported here, in this thread
    workers = batch_threads.requested(threads, "workspace_map")
    workers = workers if job.backend == "c" else 1
    starts = list(range(0, n, chunk))
    with _Progress(progress, n, label) as report:
        for r in range(0, len(starts), workers):
            round_ = starts[r:r + workers]
            outs = batch_threads.run([lambda s=s: _evaluate_block(job.mech, samples[s:s + chunk], job.params,
                                                                  *job.block_options())
                                      for s in round_], workers)
            for s, out in zip(round_, outs, strict=True):
                for k, v in out.items():
                    data[k][s:s + chunk] = v
                report(min(s + chunk, n))  # after each chunk, as in one thread
        if n == 0:
            report(0)
    return {k: v.reshape(job.shape) for k, v in data.items()}


def _lazy(job: _Job):
    """``job``'s map as a dask array (n, fields), one block per block of the samples."""
    ncol = len(_INT_FIELDS) + len(job.quantities)
    return job.samples.map_blocks(_dask_block, job.mech.key, job.params.as_dict(), *job.block_options(),
                                  dtype=float, chunks=(job.samples.chunks[0], (ncol,)))


def _unpack(packed, quantities):
    data = {k: packed[:, i].astype(t) for i, (k, t) in enumerate(_INT_FIELDS.items())}
    data.update({q: np.ascontiguousarray(packed[:, len(_INT_FIELDS) + i]) for i, q in enumerate(quantities)})
    return data


def workspace_map(mechanism, grid=None, *, resolution=21, quantities=KINEMATIC + CAPABILITY, geometry=None,
                  rate_limits=1.0, acceleration_limits=1.0, backend=DEFAULT_BACKEND, singularity_tol=DEFAULT_SINGULARITY_TOL,
                  length=None, chunk=DEFAULT_CHUNK, progress=None, force_limits=None, inertia=None, gravity=None,
                  wrench=None, limits=None, threads=None) -> WorkspaceMap:
    """Status and quality of every pose of a grid of the generalized coordinates.

    Parameters
    ----------
    mechanism : Mechanism or str
        E.g. ``'prs3'`` or a :class:`~parakin.mechanism.Mechanism`.
    grid : None, mapping, array_like (n, n_g) or dask.array (n, n_g)
        None: the description's ``[workspace]`` box at ``resolution`` (cell centres, :func:`workspace_grid`);
        a mapping coordinate name -> 1-D array: the tensor grid of those axes (``shape`` = their lengths, in
        the mechanism's coordinate order); an array: samples (``shape = (n,)``); a dask array: samples mapped
        block by block.
    resolution : int or sequence of int
        Points per coordinate of the default box grid.
    quantities : sequence of str
        Any of :data:`QUANTITIES` (default: :data:`KINEMATIC` and :data:`CAPABILITY`; :data:`FORCE` evaluates
        the inverse dynamics).  :data:`LIMITS` needs declared joint limits.  ``condition`` costs about 0.4 us
        per pose on backend 'c' (the generated Jacobi kernel) and ~5 us on the others (a 6x6 LAPACK SVD per
        pose).
    geometry : None, mapping, Parameters or object with the parameters
        The mechanism's parameters [m] (default: the description's).
    rate_limits, acceleration_limits : float or array_like (f,)
        Actuator rate and acceleration limits (per actuator, m/s and m/s^2 for sliders, rad/s and rad/s^2 for
        revolute actuators).  The default 1 gives the figures per unit actuator limit.
    backend : {'c', 'numpy', 'casadi'}
    singularity_tol : float
        Threshold of the transmission measures and the QR pivot ratio (as in
        :class:`~parakin.mechanism.Mechanism`).
    length : float, optional
        Characteristic length of the unit-scaled J [m] (default: the description's, e.g. a) for ``condition``
        and the rank decision of the capability figures.
    chunk : int
        Poses per evaluation chunk (memory about 1 kB per pose and chunk with every quantity; see
        :mod:`parakin.budget`).
    progress : None, bool or callable
        A progress bar on stderr (:mod:`parakin.progress`): None (default) only when stderr is a terminal and
        the map takes over a second, True always, False never (``PARAKIN_PROGRESS=1`` or ``0`` overrides
        None); a callable gets ``(done, total)`` after each chunk instead.
    force_limits : float or array_like (f,), optional
        Actuator force limits [N, or N m for revolute actuators], needed by ``force_acceleration_*``.
    inertia, gravity : optional
        For the force quantities, as in :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (default: the
        description's inertia and gravity).
    wrench : array_like (6,), optional
        A constant tool load on the platform ``(f [N]; m [N m])``, moment about O', base axes, held by
        ``force_hold``.
    limits : None, False, dict or array_like (n_limits, 2)
        The joint limits of status 5 and of the :data:`LIMITS` quantities [m or rad]: None (default) the
        description's (:attr:`~parakin.mechanism.Mechanism.limits`, none checked if it declares none); a dict
        by limit name or an array overrides them (as :meth:`~parakin.mechanism.Mechanism.joint_limits`);
        False: not checked.
    threads : None or int, optional
        Backend 'c': chunks evaluated at once on a thread pool, at most (None: ``PARAKIN_NUM_THREADS``, else
        every core this process may run on); the map is the same for any number.

    Returns
    -------
    WorkspaceMap
        ``status``, ``limb``, ``limbs``, ``joint`` and the quantities, each of shape ``shape``; see the module
        docstring for codes and the capability figures' derivation.

    Raises
    ------
    ValueError
        Bad grid, quantity, limits or options (one line naming the argument).
    """
    job = _prepare(mechanism, grid, resolution, quantities, geometry, backend, singularity_tol, chunk, length,
                   rate_limits, acceleration_limits, force_limits, inertia, gravity, wrench, limits)
    _check_budget(job, threads)
    attrs = _attrs(job)
    if _is_dask(job.samples):
        return WorkspaceMap(_unpack(_lazy(job).compute(), job.quantities), None, None, attrs)
    data = _run_local(job, progress, f"workspace {job.mech.name}", threads)
    return WorkspaceMap(data, job.axes, None if job.axes is not None else job.samples, attrs)


def _geometries(mech, geometries) -> list[Parameters]:
    if isinstance(geometries, Mapping):  # a grid: name -> values
        names = list(geometries)
        values = [np.atleast_1d(np.asarray(geometries[k], dtype=float)) for k in names]
        return [_parameters(mech, dict(zip(names, combo))) for combo in itertools.product(*values)]
    out = [_parameters(mech, g) for g in geometries]
    if not out:
        raise ValueError("geometry_sweep: no geometries given")
    return out


def geometry_sweep(mechanism, geometries, grid=None, **options) -> WorkspaceMap:
    """:func:`workspace_map` for many geometries on one pose grid.

    Parameters
    ----------
    geometries : sequence of geometries, or mapping name -> values
        A list (mappings, Parameters, ...), or a grid of parameter values
        (``{'a': [0.2, 0.25], 'l3': [0.5, 0.54, 0.6]}``: every combination,
        the others at their defaults, the last name varying fastest).
    grid, **options
        As for :func:`workspace_map` (``geometry`` excluded).  With a dask
        grid every geometry's blocks go into one graph, computed at once.

    Returns
    -------
    WorkspaceMap
        Arrays of shape ``(n_geometries,) + shape``; ``attrs['geometries']``
        lists the geometries (SI); ``.geometry(i)`` is the map of one.
    """
    if "geometry" in options:
        raise ValueError("geometry_sweep: pass the geometries as its second argument, not geometry=")
    mech = _mechanism(mechanism)
    params_list = _geometries(mech, geometries)
    kw = {k: options.get(k, v) for k, v in (("resolution", 21), ("quantities", KINEMATIC + CAPABILITY),
                                             ("backend", "c"), ("singularity_tol", DEFAULT_SINGULARITY_TOL),
                                             ("length", None), ("chunk", DEFAULT_CHUNK), ("rate_limits", 1.0),
                                             ("acceleration_limits", 1.0), ("force_limits", None),
                                             ("inertia", None), ("gravity", None), ("wrench", None),
                                             ("limits", None))}
    unknown = set(options) - set(kw) - {"progress", "threads"}
    if unknown:
        raise ValueError(f"geometry_sweep: unknown option(s) {', '.join(sorted(unknown))}")
    maps = []
    lazies = []
    for i, params in enumerate(params_list):
        job = _prepare(mech, grid, kw["resolution"], kw["quantities"], params, kw["backend"], kw["singularity_tol"],
                       kw["chunk"], kw["length"], kw["rate_limits"], kw["acceleration_limits"], kw["force_limits"],
                       kw["inertia"], kw["gravity"], kw["wrench"], kw["limits"])
        if i == 0:  # the same grid for every geometry
            _check_budget(job, options.get("threads"), len(params_list))
        if _is_dask(job.samples):
            lazies.append(_lazy(job))
            continue
        maps.append(_run_local(job, options.get("progress"), f"workspace {mech.name} geometry {i + 1}/"
                               f"{len(params_list)}", options.get("threads")))
    if lazies:
        import dask

        maps = [_unpack(p, job.quantities) for p in dask.compute(*lazies)]
    attrs = _attrs(dataclasses.replace(job, params=params_list[0]))
    attrs.pop("inertial_parameters", None)  # depends on the geometry
    del attrs["geometry"]
    attrs["geometries"] = [p.as_dict() for p in params_list]
    data = {k: np.stack([m[k] for m in maps]) for k in maps[0]}
    return WorkspaceMap(data, job.axes, None if job.axes is not None or _is_dask(job.samples) else job.samples, attrs)
