"""Workspace and capability maps: where a mechanism can go, how well, and how fast.

:func:`workspace_map` evaluates a grid (or any samples) of the generalized
coordinates g and gives, per pose, a status code with its reason and the
requested quantities:

* 0 ``reachable``: every limb reaches, no singularity (all quantities defined);
* 1 ``unreachable``: a limb cannot reach (its ``reach`` measure < 0);
* 2 ``actuation singularity``: a limb's transmission measure <=
  ``singularity_tol`` (3-PRS: the rod cosine s1 . s3_i);
* 3 ``constraint singularity``: J rank-deficient (QR pivot ratio of the
  unit-scaled J <= ``singularity_tol``) while every limb transmits;
* 4 ``overflow``: the inputs are too large to evaluate in double precision;
* 5 ``joint at limit``: every limb reaches, but a joint is beyond its declared
  limit (actuator stroke or passive joint range, :attr:`Mechanism.limits
  <parakin.mechanism.Mechanism.limits>` or ``limits=``).

``limb`` is the limb that decides (1-based, 0 for none), ``limbs`` a bit
mask of every limb failing the deciding check (bit i-1 for limb i), and
``joint`` the limit that decides code 5 (1-based index into
``attrs['limit_names']``, the one crossed by the most, 0 otherwise).
Checks run in the order overflow/unreachable, joint limits, actuation,
constraint; the first that fails decides.  A pose whose twists
:meth:`~parakin.mechanism.Mechanism.forward_velocity` cannot compute to its
accuracy contract (1e-6 relative, only close to a singularity) counts as
singular, of the kind of its smaller measure.  The singularity measures and
the condition number are given wherever every limb reaches (codes 0, 2, 3
and 5), the limit margins too, the capability figures at code 0 only.

Capability figures (derivation)
-------------------------------
At a regular pose the feasible platform twists are ``t = K q_dot`` with
``K = J^-1 [I_f; 0]`` (the first f columns of J^-1, i.e. J_a^P of Eq. 7:
``J t = (q_dot; 0)``), and the actuator rates of a feasible twist are
``q_dot = J_a t``.  Split ``K = [K_v; K_w]`` (velocity of O'; angular
velocity).  With per-actuator limits ``|q_dot_i| <= c_i``, the largest
speed s in the direction of a unit twist u is ``1 / max_i |J_a,i u| / c_i``,
and the worst direction of a subspace S of unit twists gives
``1 / max_{u in S} max_i |J_a,i u| / c_i``.

* Translation at zero rotation: ``X_0 = null(K_w)`` (actuator rates that do
  not rotate the platform, dimension k), ``V_0 = K_v X_0``.  With P an
  orthonormal basis of X_0 and ``B = K_v P`` (3 x k, full rank at a regular
  pose), a unit ``v`` in V_0 needs ``q_dot = P B^+ v``; the rows of ``B^+``
  lie in V_0, so ``max_{|v|=1} |(P B^+)_i v| = |(P B^+)_i|_2`` and

      speed_translation = 1 / max_i |(P B^+)_i|_2 / c_i     [m/s]

* Rotation: the rates whose O' velocity has no component along V_0,
  ``X_1 = null(B^T K_v)`` (for the 3-PRS: O' keeps its height; its
  parasitic x, y motion is part of the rotation), basis Q, ``C = K_w Q``:

      speed_rotation = 1 / max_i |(Q C^+)_i|_2 / c_i        [rad/s]

* At rest the velocity-product terms of Eq. 18 vanish: ``J A = (q_ddot; 0)``,
  the accelerator is the ordinary acceleration and the same K maps
  actuator accelerations to it, so ``acceleration_translation`` [m/s^2] and
  ``acceleration_rotation`` [rad/s^2] are the same formulas with the
  acceleration limits.

An empty subspace (no translation without rotation, or no rotation at all)
gives 0.  The figures are computed where the status is 0 (NaN elsewhere).

* Forces (:meth:`~parakin.mechanism.Mechanism.inverse_dynamics`): at rest the
  actuator forces are affine in the accelerations, ``F = F_0 + Psi q_ddot``
  with ``F_0`` the forces that hold the pose against gravity and the tool
  ``wrench`` (``force_hold = max_i |F_0,i|``) and ``Psi = M_g (dq/dg)^-1`` the
  joint-space inertia (``M_g = dF/dg_ddot`` from the dynamics without
  gravity).  A unit acceleration u of a subspace needs ``q_ddot = R u``
  (``R = P B^+`` or ``Q C^+``, as above), so ``|F_0,i + s (Psi R u)_i| <= F_i``
  for s up to ``(F_i - |F_0,i|) / |(Psi R u)_i|`` in the worse of ``+-u``;
  the worst direction gives ``1 / max_i |(Psi R)_i|_2 / (F_i - |F_0,i|)``
  (``force_acceleration_translation`` [m/s^2], ``..._rotation``
  [rad/s^2]), 0 where some actuator cannot even hold the load.  NaN where
  dq/dg is singular (a singularity of the coordinates, e.g. theta = 0 of the
  3-PRS) or the dynamics misses its accuracy contract.

Scale
-----
Samples are evaluated in chunks (``chunk``), each padded at both ends so that
the vectorized C kernels compute every sample the same way wherever it
falls: results do not depend on the chunking.  A ``dask.array`` grid
``(n, n_g)`` is mapped block by block (``map_blocks``) and computed with the
active dask scheduler (a ``dask.distributed`` cluster if a Client is
active), with results identical to the in-process run; install the
``dask`` extra (``pip install 'parakin[dask]'``).
"""

from __future__ import annotations

import itertools
import json
import math
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from parakin.core import joint_limits as jlm
from parakin.core.joint_limits import limit_names
from parakin.inputs import as_real_array
from parakin.mechanism import DEFAULT_SINGULARITY_TOL, Mechanism, Parameters, get
from parakin.progress import bar as progress_bar
from parakin.runtime import evaluators as ev
from parakin.runtime import threads as batch_threads

__all__ = [
    "STATUS",
    "KINEMATIC",
    "CAPABILITY",
    "FORCE",
    "REACHABLE",
    "UNREACHABLE",
    "ACTUATION_SINGULARITY",
    "CONSTRAINT_SINGULARITY",
    "OVERFLOW",
    "JOINT_LIMIT",
    "LIMITS",
    "QUANTITIES",
    "WorkspaceMap",
    "workspace_grid",
    "workspace_map",
    "geometry_sweep",
    "summarize",
    "format_summary",
    "load",
]

REACHABLE, UNREACHABLE, ACTUATION_SINGULARITY, CONSTRAINT_SINGULARITY, OVERFLOW, JOINT_LIMIT = 0, 1, 2, 3, 4, 5
# code -> (name, reason)
STATUS = {
    REACHABLE: ("reachable", "every limb reaches, no singularity"),
    UNREACHABLE: ("unreachable", "a limb cannot reach the pose"),
    ACTUATION_SINGULARITY: ("actuation singularity", "a limb's transmission measure <= singularity_tol"),
    CONSTRAINT_SINGULARITY: ("constraint singularity",
                             "J rank-deficient (QR pivot ratio <= singularity_tol), every limb transmitting"),
    OVERFLOW: ("overflow", "not finite in double precision"),
    JOINT_LIMIT: ("joint at limit", "every limb reaches, a joint is beyond its declared limit"),
}

# quantity -> (unit, description)
QUANTITIES = {
    "condition": ("1", "condition number of the unit-scaled J (Mechanism.conditioning)"),
    "transmission": ("1", "smallest transmission measure of the limbs (actuation singularity at 0)"),
    "pivot_ratio": ("1", "QR pivot ratio of the unit-scaled J (an upper bound of 1/cond; singular at 0)"),
    "speed_translation": ("m/s", "largest speed of O' in every direction at zero rotation (rate limits)"),
    "speed_rotation": ("rad/s", "largest angular speed in every direction (rate limits)"),
    "acceleration_translation": ("m/s^2", "largest acceleration of O' in every direction from rest, at zero "
                                           "rotation (acceleration limits)"),
    "acceleration_rotation": ("rad/s^2", "largest angular acceleration in every direction from rest "
                                         "(acceleration limits)"),
    "force_hold": ("N", "largest actuator force holding the pose at rest against gravity and the tool wrench"),
    "force_acceleration_translation": ("m/s^2", "largest acceleration of O' in every direction from rest, at "
                                                "zero rotation, that the force limits allow with the load held"),
    "force_acceleration_rotation": ("rad/s^2", "largest angular acceleration in every direction from rest that "
                                               "the force limits allow with the load held"),
    "stroke_margin": ("m", "smallest distance of an actuator to an end of its stroke (< 0 beyond it; rad for a "
                           "revolute actuator)"),
    "joint_margin": ("rad", "smallest distance of a passive joint angle to an end of its range (< 0 beyond it)"),
}
KINEMATIC = ("condition", "transmission", "pivot_ratio")
CAPABILITY = ("speed_translation", "speed_rotation", "acceleration_translation", "acceleration_rotation")
FORCE = ("force_hold", "force_acceleration_translation", "force_acceleration_rotation")  # need the dynamics
LIMITS = ("stroke_margin", "joint_margin")  # need declared joint limits
DEFAULT_CHUNK = 65536  # poses per chunk: a 6x6 J per pose is 19 MB of temporaries
_PAD = 64  # chunks are padded by this many rows at both ends, to a multiple of it (see _padded)
# rank decision of K_w (is a direction of actuator rates rotation-free?): relative to the
# largest singular value of the length-scaled K; the built-ins' zero singular value is ~1e-16
_RANK_RTOL = 1e-9
_SUB = 8192  # samples per sub-chunk of the closed-form capability rows (measured: temporaries stay in L2)
MAX_LOAD_BYTES = 8 << 30  # load(): refuse NPZ members that would decompress beyond this


class WorkspaceMap(Mapping):
    """Result of :func:`workspace_map`: a mapping of name -> array, plus metadata.

    Attributes
    ----------
    data : dict of str -> ndarray, each of shape ``shape``
        ``status`` (int8), ``limb`` (int8, 0 = none), ``limbs`` (uint32 bit mask),
        ``joint`` (int16, the deciding joint limit of status 5, 0 = none)
        and the requested quantities (float64, SI units, NaN where undefined).
    axes : dict of str -> ndarray or None
        For a grid: the coordinate values along each axis (``shape`` is
        their lengths, axis order = the mechanism's coordinates).  None for samples.
    g : ndarray, shape (n, n_g) or None
        The samples when not a grid.
    attrs : dict
        mechanism, coordinates and their units, quantity units, geometry
        (SI), actuator limits, singularity_tol, backend, status table, the
        joint limits checked (``limit_names``, ``joint_limits``: [min, max]
        each, or None); for a geometry
        sweep (leading axis ``geometry``) the list ``geometries``.
    """

    def __init__(self, data, axes, g, attrs):
        self.data, self.axes, self.g, self.attrs = data, axes, g, attrs

    def __getitem__(self, key):
        return self.data[key]

    def __iter__(self):
        return iter(self.data)

    def __len__(self):
        return len(self.data)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.data["status"].shape

    def __repr__(self):
        return (f"WorkspaceMap({self.attrs['mechanism']!r}, shape={self.shape}, "
                f"quantities={[k for k in self.data if k in QUANTITIES]})")

    def geometry(self, i: int) -> WorkspaceMap:
        """The map of geometry ``i`` of a :func:`geometry_sweep`."""
        if "geometries" not in self.attrs:
            raise ValueError("geometry(i): this map is not a geometry sweep")
        attrs = {k: v for k, v in self.attrs.items() if k != "geometries"}
        attrs["geometry"] = self.attrs["geometries"][i]
        return WorkspaceMap({k: v[i] for k, v in self.data.items()}, self.axes, self.g, attrs)

    def save(self, path):
        """Write the map as an NPZ file (no pickled objects; read it with :func:`load`).

        ``path``: a path (returned) or a binary file object."""
        arrays = {f"data_{k}": v for k, v in self.data.items()}
        if self.axes is not None:
            arrays.update({f"axis_{k}": v for k, v in self.axes.items()})
        if self.g is not None:
            arrays["g"] = self.g
        arrays["attrs"] = np.array(json.dumps(self.attrs))
        if hasattr(path, "write"):
            np.savez(path, **arrays)
            return path
        path = Path(path)
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)
        return path


def load(path, *, max_bytes: int = MAX_LOAD_BYTES) -> WorkspaceMap:
    """Read a map written by :meth:`WorkspaceMap.save`.

    The file is untrusted: no pickles; every member's size is checked
    against its header and ``max_bytes`` before it is read.

    Raises
    ------
    ValueError
        Not such a file, or a member larger than ``max_bytes`` or than it claims.
    """
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            if total > max_bytes:
                raise ValueError(f"{path}: {total} bytes uncompressed > max_bytes = {max_bytes}")
            out = {}
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise ValueError(f"{path}: unexpected member {info.filename!r}")
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version not in ((1, 0), (2, 0)):
                        raise ValueError(f"{path}: member {info.filename!r} has an unknown format {version}")
                    read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                   else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = read_header(fh)
                    if dtype.hasobject:
                        raise ValueError(f"{path}: member {info.filename!r} holds Python objects")
                    if math.prod(shape) * dtype.itemsize > info.file_size:
                        raise ValueError(f"{path}: member {info.filename!r} is shorter than its header claims")
                with zf.open(info) as fh:
                    out[info.filename[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path}: not a workspace map NPZ file ({exc})") from None
    try:
        attrs = json.loads(str(out.pop("attrs")))
        data = {k[5:]: v for k, v in out.items() if k.startswith("data_")}
        axes = {k[5:]: v for k, v in out.items() if k.startswith("axis_")} or None
        if axes is not None:
            axes = {c: axes[c] for c in attrs["coordinates"]}
        status = data["status"]
    except (KeyError, ValueError, TypeError) as exc:
        raise ValueError(f"{path}: not a workspace map NPZ file (missing or bad {exc})") from None
    if any(v.shape != status.shape for v in data.values()):
        raise ValueError(f"{path}: arrays of different shapes")
    return WorkspaceMap(data, axes, out.get("g"), attrs)


# -- grids ------------------------------------------------------------------------------
def _mechanism(mechanism) -> Mechanism:
    return mechanism if isinstance(mechanism, Mechanism) else get(mechanism)


def workspace_grid(mechanism, resolution=21, *, box=None, centers=True) -> dict[str, np.ndarray]:
    """Axes of a regular grid over the description's ``[workspace]`` box.

    Parameters
    ----------
    mechanism : Mechanism or str
    resolution : int or sequence of int
        Points per coordinate (one for all, or one each).
    box : mapping of name -> (low, high), optional
        Overrides (some of) the description's box [m, rad].
    centers : bool
        True (default): the centres of ``resolution`` equal cells, so that
        every sample stands for the same volume (fractions of the box are
        volume fractions); False: ``resolution`` points from low to high.

    Returns
    -------
    dict of name -> ndarray, shape (resolution_i,)
    """
    mech = _mechanism(mechanism)
    names = mech.coordinates
    ranges = {k: (lo, hi) for k, lo, hi in mech.spec.workspace}
    if box is not None:
        unknown = set(box) - set(names)
        if unknown:
            raise ValueError(f"workspace_grid: {mech.name} has no coordinate(s) {sorted(unknown)} "
                             f"(coordinates: {', '.join(names)})")
        ranges.update({k: tuple(v) for k, v in box.items()})
    missing = [c for c in names if c not in ranges]
    if missing:
        raise ValueError(f"workspace_grid: {mech.name}'s description has no [workspace] range for "
                         f"{', '.join(missing)}: give box={{name: (low, high)}} or explicit axes")
    res = [resolution] * len(names) if np.ndim(resolution) == 0 else list(resolution)
    if len(res) != len(names) or not all(isinstance(r, (int, np.integer)) and not isinstance(r, bool) and r >= 1
                                         for r in res):
        raise ValueError(f"workspace_grid: resolution must be a positive integer or {len(names)} of them, "
                         f"got {resolution!r}")
    axes = {}
    for c, r in zip(names, res):
        lo, hi = (float(x) for x in ranges[c])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"workspace_grid: range of {c} must be finite with low <= high, got {ranges[c]}")
        if centers:
            axes[c] = lo + (np.arange(r) + 0.5) * (hi - lo) / r
        else:
            axes[c] = np.linspace(lo, hi, r)
    return axes


def _parse_grid(mech, grid, resolution):
    """(axes or None, samples (n, n_g) array or dask array, shape)."""
    names = mech.coordinates
    ng = len(names)
    if grid is None:
        grid = workspace_grid(mech, resolution)
    if _is_dask(grid):
        if grid.ndim != 2 or grid.shape[1] != ng:
            raise ValueError(f"workspace_map: a dask grid needs the shape (n, {ng}), got {grid.shape}")
        return None, grid.astype(float).rechunk({1: -1}), (grid.shape[0],)
    if isinstance(grid, Mapping):
        unknown = set(grid) - set(names)
        if unknown or len(grid) != ng:
            raise ValueError(f"workspace_map: grid axes must be given for exactly {', '.join(names)}, "
                             f"got {', '.join(map(str, grid))}")
        axes = {}
        for c in names:
            ax = as_real_array(grid[c], f"grid[{c!r}]", "workspace_map", "(m,)")
            if ax.ndim != 1 or ax.size == 0:
                raise ValueError(f"workspace_map: grid[{c!r}] must be a non-empty 1-D array, got shape {ax.shape}")
            axes[c] = ax
        return axes, _TensorGrid(list(axes.values())), tuple(len(a) for a in axes.values())
    g = as_real_array(grid, "grid", "workspace_map", f"(n, {ng})")
    if g.ndim != 2 or g.shape[1] != ng:
        raise ValueError(f"workspace_map: grid samples need the shape (n, {ng}) ({', '.join(names)}), "
                         f"got shape {g.shape}")
    return None, np.ascontiguousarray(g), (g.shape[0],)


class _TensorGrid:
    """The samples (n, n_g) of a tensor grid, made chunk by chunk when sliced: the same values as
    ``np.stack([m.ravel() for m in np.meshgrid(*axes, indexing='ij')], -1)[start:stop]`` without
    storing that array (8 n_g bytes per pose, and its first touch, for a map of 1e7 poses)."""

    def __init__(self, axes):
        self.axes = axes
        self.shape = tuple(len(a) for a in axes)

    def __len__(self) -> int:
        return math.prod(self.shape)

    def __getitem__(self, key):
        start, stop, step = key.indices(len(self))
        if step != 1:
            raise ValueError("a tensor grid is sliced in order")
        index = np.unravel_index(np.arange(start, stop), self.shape)
        return np.stack([ax[i] for ax, i in zip(self.axes, index, strict=True)], axis=-1)


def _is_dask(x) -> bool:
    return type(x).__module__.startswith("dask.") and hasattr(x, "map_blocks")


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


# -- evaluation of one block ---------------------------------------------------------------
def _capability_rows(K, f, L, fast=True, W=None):
    """Row norms (n, f) of P B^+ (translation) and Q C^+ (rotation); see the module docstring.

    K : (n, 6, f), the feasible twists per unit actuator rate.  ``rank(K_w)``
    is decided against ``S = max(|K_v|_F, L |K_w|_F) / L``: singular values of
    K_w at most ``_RANK_RTOL * S`` count as zero.  For f = 3 with K_w clearly
    of rank 2 (every built-in mechanism) a closed form replaces the SVDs
    (:func:`_rows_f3_rank2`); every other sample takes the general path.

    With ``W`` (n, f, f) also the row norms of ``W P B^+`` and ``W Q C^+``
    (returned as a second pair): the actuator forces per unit acceleration when
    W is the joint-space inertia."""
    n = K.shape[0]
    Kv, Kw = K[:, :3, :], K[:, 3:, :]
    # the rows are filled as (f, n) arrays (the closed form writes whole vectors) and returned as (n, f) views
    rows_t = np.zeros((f, n)).T
    rows_r = np.zeros((f, n)).T
    w_t = np.zeros((f, n)).T if W is not None else None
    w_r = np.zeros((f, n)).T if W is not None else None
    todo = np.ones(n, dtype=bool)
    if fast and f == 3 and n:
        for s in range(0, n, _SUB):  # sub-chunks whose temporaries stay in the L2 cache
            sl = slice(s, s + _SUB)
            T = np.ascontiguousarray(K[sl].transpose(1, 2, 0))  # (6, f, m): struct of arrays
            Wt = np.ascontiguousarray(W[sl].transpose(1, 2, 0)) if W is not None else None
            S = np.maximum(np.sqrt((T[:3] ** 2).sum(axis=(0, 1))), L * np.sqrt((T[3:] ** 2).sum(axis=(0, 1)))) / L
            todo[sl] &= ~_rows_f3_rank2(T[:3], T[3:], S, rows_t.T[:, sl], rows_r.T[:, sl],
                                        *((Wt, w_t.T[:, sl], w_r.T[:, sl]) if W is not None else ()))
    idx_all = np.flatnonzero(todo)
    if len(idx_all) == 0:
        return (rows_t, rows_r) if W is None else (rows_t, rows_r, w_t, w_r)
    Ka = K[idx_all]
    S = np.maximum(np.sqrt(np.einsum("nij,nij->n", Ka[:, :3], Ka[:, :3])),
                   L * np.sqrt(np.einsum("nij,nij->n", Ka[:, 3:], Ka[:, 3:]))) / L
    _, sw, vh = np.linalg.svd(Kw[idx_all], full_matrices=True)  # vh (m, f, f); sw (m, min(3, f))
    rank = (sw > _RANK_RTOL * S[:, None]).sum(axis=1)
    for r in np.unique(rank):
        sel = np.flatnonzero(rank == r)
        idx = idx_all[sel]
        k = f - int(r)  # dimension of X_0 = null(K_w)
        P = np.swapaxes(vh[sel, int(r):, :], 1, 2)  # (m, f, k)
        if k > 0:
            B = Kv[idx] @ P  # (m, 3, k)
            Bp = np.linalg.pinv(B)  # (m, k, 3); pinv, not the normal equations: never a LinAlgError
            rows_t[idx] = np.linalg.norm(P @ Bp, axis=2)
            if W is not None:
                w_t[idx] = np.linalg.norm(W[idx] @ P @ Bp, axis=2)
            M1 = np.swapaxes(B, 1, 2) @ Kv[idx]  # (m, k, f): X_1 = null(B^T K_v)
            _, _, vh1 = np.linalg.svd(M1, full_matrices=True)
            Q = np.swapaxes(vh1[:, k:, :], 1, 2)  # (m, f, f - k)
        else:
            Q = np.broadcast_to(np.eye(f), (len(idx), f, f))
        if f - k > 0:
            C = Kw[idx] @ Q  # (m, 3, f - k)
            Cp = np.linalg.pinv(C)
            rows_r[idx] = np.linalg.norm(Q @ Cp, axis=2)
            if W is not None:
                w_r[idx] = np.linalg.norm(W[idx] @ Q @ Cp, axis=2)
    return (rows_t, rows_r) if W is None else (rows_t, rows_r, w_t, w_r)


def _rows_f3_rank2(Kv, Kw, S, rows_t, rows_r, W=None, w_t=None, w_r=None):
    """The f = 3, rank(K_w) = 2 case in closed form (no LAPACK call per sample).

    null(K_w) is spanned by the columns of adj(K_w) (K_w adj(K_w) = det I = 0,
    and adj has rank 1 when K_w has rank 2); with sigma_1 sigma_2 <= |adj|_F
    <= sqrt(3) sigma_1 sigma_2, a sample is taken only where the rank is clear
    by a factor 10 on both sides of the threshold (else: general path):
    ``|det|/|adj|_F <= 0.1 tol S`` (sigma_3 below it) and
    ``|adj|_F / (sqrt 3 |K_w|_F) >= 10 tol S`` (sigma_2 above it).
    Then ``P = p`` (unit), ``B = K_v p``: ``|(P B^+)_i| = |p_i| / |B|``;
    ``Q`` = an orthonormal basis of ``(B^T K_v)^perp``, ``C = K_w Q``:
    ``|(Q C^+)_i|^2 = Q_i^T (C^T C)^-1 Q_i``.  Fills the rows of the samples it
    takes; returns their mask.  ``Kv``, ``Kw``, ``W``: (3, 3, m), struct of arrays
    (entry [i, j] is a vector over the samples); the rows are written as (3, m)."""
    kv, kw = Kv, Kw
    cof = np.stack([_cross(kw[1], kw[2]), _cross(kw[2], kw[0]), _cross(kw[0], kw[1])])  # rows of cof(K_w)
    det = _dot(kw[0], cof[0])
    cn2 = (cof * cof).sum(axis=1)  # (3, m): squared norms of adj's columns (cof's rows)
    adj_norm = np.sqrt(cn2.sum(axis=0))
    kw_norm = np.sqrt((kw * kw).sum(axis=(0, 1)))
    tol = _RANK_RTOL
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ok = (np.abs(det) <= 0.1 * tol * S * adj_norm) & (adj_norm >= 10 * tol * S * math.sqrt(3) * kw_norm)
        ok &= adj_norm > 0
        m = ok.sum()
        if m == 0:
            return ok
        sel = ok if m < len(ok) else slice(None)  # (a slice writes faster than a full mask)
        if m < len(ok):
            kv, kw, cof, cn2 = kv[..., ok], kw[..., ok], cof[..., ok], cn2[:, ok]
        j = np.argmax(cn2, axis=0)
        p = np.take_along_axis(cof, j[None, None, :], axis=0)[0]  # (3, m), the largest column of adj
        p = p / np.sqrt(_dot(p, p))
        B = np.einsum("ijn,jn->in", kv, p)
        Bn = np.sqrt(_dot(B, B))
        rows_t[:, sel] = np.abs(p) / Bn
        if W is not None:
            w = W[..., ok] if m < len(ok) else W  # (3, 3, m)
            w_t[:, sel] = np.abs(np.einsum("ijn,jn->in", w, p)) / Bn
        m1 = np.einsum("in,ijn->jn", B, kv)  # B^T K_v
        nh = m1 / np.sqrt(_dot(m1, m1))
        least = np.argmin(np.abs(nh), axis=0)  # cross with the axis least aligned with nh
        zero = np.zeros_like(nh[0])
        cx = np.stack([zero, nh[2], -nh[1]])
        cy = np.stack([-nh[2], zero, nh[0]])
        cz = np.stack([nh[1], -nh[0], zero])
        q1 = np.where(least == 0, cx, np.where(least == 1, cy, cz))
        q1 = q1 / np.sqrt(_dot(q1, q1))
        q2 = _cross(nh, q1)
        c1 = np.einsum("ijn,jn->in", kw, q1)
        c2 = np.einsum("ijn,jn->in", kw, q2)
        g11, g12, g22 = _dot(c1, c1), _dot(c1, c2), _dot(c2, c2)
        gdet = g11 * g22 - g12 * g12
        rr = (g22 * q1 * q1 - 2 * g12 * q1 * q2 + g11 * q2 * q2) / gdet
        rows_r[:, sel] = np.sqrt(np.maximum(rr, 0.0))
        if W is not None:  # the same with the rows of W Q in place of Q's
            u1 = np.einsum("ijn,jn->in", w, q1)
            u2 = np.einsum("ijn,jn->in", w, q2)
            rr = (g22 * u1 * u1 - 2 * g12 * u1 * u2 + g11 * u2 * u2) / gdet
            w_r[:, sel] = np.sqrt(np.maximum(rr, 0.0))
    return ok


def _cross(u, v):
    """Cross product of (3, m) arrays."""
    return np.stack([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _worst(rows, limits):
    """1 / max_i rows_i / c_i; 0 for an empty subspace (all rows zero) or a limit <= 0.

    ``limits``: (f,) or per sample (n, f)."""
    limits = np.broadcast_to(limits, rows.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = rows[:, 0] / limits[:, 0]
        for i in range(1, rows.shape[1]):
            m = np.maximum(m, rows[:, i] / limits[:, i])
        out = np.where(m > 0, 1.0 / np.where(m > 0, m, 1.0), 0.0)
    return np.where((limits > 0).all(axis=1), out, 0.0)


def _evaluate_block(mech, g, params, backend, quantities, tol, rate, accel, length, dyn=None, lim=None):
    """Status and quantities of samples g (n, n_g): dict of (n,) arrays.  ``lim``: the joint
    limits (n_limits, 2) to check, or None."""
    n0 = len(g)
    if n0 == 0:
        return {**{k: np.empty(0, dtype=t) for k, t in _INT_FIELDS.items()}, **{q: np.empty(0) for q in quantities}}
    g, front = _padded(g)
    n = len(g)
    geo = params.as_tuple()
    spec = mech.spec
    limbs = spec.limbs
    status = np.zeros(n, dtype=np.int8)
    limb = np.zeros(n, dtype=np.int8)
    mask = np.zeros(n, dtype=np.uint32)
    joint = np.zeros(n, dtype=np.int16)
    undecided = np.ones(n, dtype=bool)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        d = ev.evaluate("diagnostics", {"g": g}, geo, n, backend, mech.key)
        if "reach" in d:
            reach_limbs = np.array([i for i, lb in enumerate(limbs) if lb.reach is not None])
            r = d["reach"]
            unreach = _columns(np.fmin, r) < 0  # (fmin: a NaN beside a negative measure is unreachable)
            status[unreach] = UNREACHABLE
            ru = r[unreach]
            limb[unreach] = reach_limbs[np.argmin(np.where(np.isnan(ru), np.inf, ru), axis=1)] + 1
            mask[unreach] = ((ru < 0) * (1 << reach_limbs).astype(np.uint32)).sum(axis=1)
            undecided &= ~unreach
            over = undecided & np.isnan(_columns(np.minimum, r))
            status[over], undecided[over] = OVERFLOW, False
        margins = _joint_limit_status(mech, g, geo, backend, lim, undecided, status, limb, mask, joint,
                                      any(q in LIMITS for q in quantities))
        tr = d["transmission"]
        tr_min = _columns(np.minimum, tr)  # NaN if any is
        over = undecided & ~(np.isfinite(tr_min) & np.isfinite(_columns(np.maximum, tr)))
        status[over], undecided[over] = OVERFLOW, False
        fv = ev.evaluate("forward_velocity", {"g": g, "q_a_dot": np.zeros((n, mech.f))}, geo, n, backend, mech.key)
        pivot = fv["pivot_ratio"][:, 0]
        over = undecided & ~np.isfinite(pivot)
        status[over], undecided[over] = OVERFLOW, False
        act = undecided & (_columns(np.fmin, tr) <= tol)
        status[act] = ACTUATION_SINGULARITY
        ta = tr[act]
        limb[act] = np.argmin(ta, axis=1) + 1
        mask[act] = ((ta <= tol) * (1 << np.arange(len(limbs))).astype(np.uint32)).sum(axis=1)
        undecided &= ~act
        con = undecided & (pivot <= tol)
        status[con], undecided[con] = CONSTRAINT_SINGULARITY, False
        defined = (status != UNREACHABLE) & (status != OVERFLOW)  # the measures exist there
        out = {}
        if "transmission" in quantities:
            out["transmission"] = np.where(defined, tr_min, np.nan)
        if "pivot_ratio" in quantities:
            out["pivot_ratio"] = np.where(defined, pivot, np.nan)
        for q in LIMITS:
            if q in quantities:
                kinds = _limit_kinds(mech)
                cols = [k for k, kind in enumerate(kinds) if (kind == "stroke") == (q == "stroke_margin")]
                out[q] = np.where(defined, _columns(np.minimum, margins[:, cols]), np.nan)
        if "condition" in quantities:
            c = mech.conditioning(g, geometry=params, length=length, backend=backend, errors="mask", limits=False)
            # not finite where the limbs reach: overflow inside J (a singular J gives inf, valid)
            over = defined & ~c.valid
            status[over] = OVERFLOW
            out["condition"] = np.where(defined & c.valid, c.value, np.nan)
        cap = [q for q in quantities if q in CAPABILITY or q in FORCE]
        if cap:
            ok = np.flatnonzero(status == REACHABLE)
            gk, fk = _padded(g[ok]) if len(ok) else (g[ok], 0)
            res = mech.forward_velocity(gk[:, None, :], np.eye(mech.f), geometry=params, backend=backend,
                                        errors="mask", singularity_tol=tol, limits=False)
            res = type(res)(res.value[fk:fk + len(ok)], res.valid[fk:fk + len(ok)])
            K = np.swapaxes(res.value, 1, 2)  # (m, 6, f): column j = twist per unit rate j (used where finite)
            finite = res.valid.all(axis=1) & np.isfinite(res.value).all(axis=(1, 2))
            if not finite.all():
                # refused by the accuracy contract (a near-singular J: singular by its smaller measure)
                # or not finite (overflow)
                bad = ok[~finite]
                raw = np.stack([ev.evaluate("forward_velocity", {"g": g[bad], "q_a_dot": np.tile(e, (len(bad), 1))},
                                            geo, len(bad), backend, mech.key)["twist"] for e in np.eye(mech.f)], 1)
                over = ~np.isfinite(raw).all(axis=(1, 2))
                status[bad[over]] = OVERFLOW
                sing = bad[~over]
                by_limb = tr[sing].min(axis=1) < pivot[sing]
                status[sing] = np.where(by_limb, ACTUATION_SINGULARITY, CONSTRAINT_SINGULARITY)
                limb[sing[by_limb]] = np.argmin(tr[sing[by_limb]], axis=1) + 1
                mask[sing[by_limb]] = (1 << (limb[sing[by_limb]].astype(np.uint32) - 1)).astype(np.uint32)
            good = ok[finite]
            forces = [q for q in quantities if q in FORCE]
            W = F0 = None
            if forces:
                W, F0 = _joint_space_inertia(mech, g[good], params, backend, tol, dyn)
                usable = np.isfinite(W).all(axis=(1, 2)) & np.isfinite(F0).all(axis=1)
                rows_t, rows_r, w_t, w_r = _capability_rows(K[finite], mech.f, length, W=np.where(
                    usable[:, None, None], W, 0.0))
            else:
                rows_t, rows_r = _capability_rows(K[finite], mech.f, length)
            figures = {"speed_translation": (rows_t, rate), "speed_rotation": (rows_r, rate),
                       "acceleration_translation": (rows_t, accel), "acceleration_rotation": (rows_r, accel)}
            if forces and dyn["force_limits"] is not None:  # force_hold alone needs no force limits
                margin = dyn["force_limits"] - np.abs(np.where(usable[:, None], F0, 0.0))
                figures["force_acceleration_translation"] = (w_t, margin)
                figures["force_acceleration_rotation"] = (w_r, margin)
            for q in cap:
                v = np.full(n, np.nan)
                if q == "force_hold":
                    v[good] = np.where(usable, np.abs(F0).max(axis=1), np.nan)
                else:
                    rows, lim = figures[q]
                    v[good] = _worst(rows, lim)
                    if q in FORCE:
                        v[good[~usable]] = np.nan
                out[q] = v
        valid = status == REACHABLE
        for q in quantities:  # a non-finite quantity at a regular pose is overflow (never returned silently)
            if q in CAPABILITY:
                over = valid & ~np.isfinite(out[q])
                status[over] = OVERFLOW
        for q in CAPABILITY + FORCE:
            if q in out:
                out[q][status != REACHABLE] = np.nan
        for q in LIMITS:
            if q in out:
                out[q][(status == UNREACHABLE) | (status == OVERFLOW)] = np.nan
        limb[(status == OVERFLOW) | (status == CONSTRAINT_SINGULARITY)] = 0
        mask[(status == OVERFLOW) | (status == CONSTRAINT_SINGULARITY)] = 0
        joint[status != JOINT_LIMIT] = 0
    res = {"status": status, "limb": limb, "limbs": mask, "joint": joint, **out}
    return {k: v[front:front + n0] for k, v in res.items()}


def _limit_kinds(mech) -> list[str]:
    return [kind for _, _, kind in limit_names(mech.spec)]


def _joint_limit_status(mech, g, geo, backend, lim, undecided, status, limb, mask, joint, want_margins):
    """Code 5 where ``undecided`` and a joint is beyond its limit (in place); returns the margins
    (n, n_limits) [m or rad] if ``want_margins``, else None.

    The sign test is the generated ``joint_limits`` evaluator's (as :meth:`Mechanism.joint_limits`);
    the deciding limit is the one with the most negative margin (as :class:`JointLimitError`)."""
    if lim is None:
        return None
    n = len(g)
    flat_lim = np.ascontiguousarray(lim.reshape(-1))
    cm = ev.evaluate("joint_limits", {"g": g, "limits": flat_lim}, geo, n, backend, mech.key)["margin"]
    margins = jlm.margins(mech, "workspace_map", g, (n,), geo, lim, backend, "mask").margin if want_margins else None
    beyond = undecided & (_columns(np.fmin, cm) < 0)
    idx = np.flatnonzero(beyond)
    if len(idx):
        if margins is not None:
            mb = margins[idx]
        else:  # the margins of these rows only, padded (the same values wherever a row falls)
            gk, fk = _padded(g[idx])
            mb = jlm.margins(mech, "workspace_map", gk, (len(gk),), geo, lim, backend, "mask").margin[fk:fk + len(idx)]
        crossed = cm[idx] < 0
        k = np.argmin(np.where(crossed, mb, np.inf), axis=1)
        names = jlm.limit_names(mech.spec)
        limb_of = np.array([mech.limb_names.index(lb) for lb, _, _ in names])
        status[idx] = JOINT_LIMIT
        joint[idx] = k + 1
        limb[idx] = limb_of[k] + 1
        bits = (1 << limb_of).astype(np.uint32)
        mask[idx] = np.bitwise_or.reduce(np.where(crossed, bits, np.uint32(0)), axis=1)
        undecided &= ~beyond
    return margins


def _columns(ufunc, x):
    """``ufunc`` reduced over the columns of x (n, k), column by column: the same values as
    ``ufunc.reduce(x, axis=1)`` and several times faster for the few columns of a measure."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        ufunc(out, x[:, j], out=out)
    return out


def _joint_space_inertia(mech, g, params, backend, tol, dyn):
    """``(Psi, F_0)`` at rest: Psi (m, f, f) = M_g (dq/dg)^-1 and the holding forces F_0 (m, f);
    NaN rows where they cannot be had (singular dq/dg, the dynamics' accuracy contract)."""
    m, ng, f = len(g), len(mech.coordinates), mech.f
    if m == 0:
        return np.zeros((0, f, f)), np.zeros((0, f))
    gp, front = _padded(g)
    # joint limits are not (yet) a status of the map: limits=False keeps their samples in it
    kw = dict(inertia=dyn["inertia"], geometry=params, backend=backend, errors="mask", singularity_tol=tol, limits=False)
    zeros = np.zeros(ng)
    hold = mech.inverse_dynamics(gp, zeros, zeros, gravity=dyn["gravity"], wrench=dyn["wrench"], **kw)
    F0 = np.where(hold.valid[:, None], hold.value.force, np.nan)[front:front + m]
    inert = mech.inverse_dynamics(gp[:, None, :], zeros, np.eye(ng), gravity=np.zeros(3), **kw)
    Mg = np.swapaxes(np.where(inert.valid[..., None], inert.value.force, np.nan), 1, 2)[front:front + m]  # (m, f, ng)
    Jq = mech.actuator_jacobian(gp, geometry=params, backend=backend, errors="mask", singularity_tol=tol,
                                limits=False)
    Jq = np.where(Jq.valid[:, None, None], Jq.value, np.nan)[front:front + m]  # (m, f, ng)
    # dq/dg singular (a coordinate singularity, theta = 0 of the 3-PRS): no Psi there
    with np.errstate(invalid="ignore"):
        regular = np.abs(np.linalg.det(np.nan_to_num(Jq))) > 1e-12 * np.linalg.norm(np.nan_to_num(Jq), axis=(1, 2)) ** f
    regular &= np.isfinite(Jq).all(axis=(1, 2)) & np.isfinite(Mg).all(axis=(1, 2))
    Psi = np.full((m, f, f), np.nan)
    if regular.any():
        Psi[regular] = np.swapaxes(np.linalg.solve(np.swapaxes(Jq[regular], 1, 2), np.swapaxes(Mg[regular], 1, 2)), 1, 2)
    return Psi, F0


def _padded(g):
    """``(g', front)``: g with ``_PAD`` copies of its first row in front and at least ``_PAD``
    copies of its last row behind, the length a multiple of ``_PAD``.  The C kernels compute
    the last samples of a call in their loops' epilogue, which can round differently (by an
    ulp: measured on the diagnostics); padded, every sample is computed the same way
    wherever it falls, so results do not depend on chunks or dask blocks."""
    n = len(g)
    back = _PAD + (-(n + 2 * _PAD) % _PAD)
    return np.concatenate([np.repeat(g[:1], _PAD, axis=0), g, np.repeat(g[-1:], back, axis=0)]), _PAD


_INT_FIELDS = {"status": np.int8, "limb": np.int8, "limbs": np.uint32, "joint": np.int16}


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


def _attrs(mech, params, quantities, backend, tol, rate, accel, L, dyn=None, lim=None):
    coords = mech.spec.pose.coordinates
    units = {"P": ("m/s", "m/s^2"), "R": ("rad/s", "rad/s^2")}
    act = [lb.actuated_type for lb in mech.spec.limbs if lb.actuated]
    return {
        "mechanism": mech.name, "title": mech.spec.title,
        "coordinates": list(mech.coordinates), "coordinate_units": [c.unit for c in coords],
        "limbs": list(mech.limb_names),
        "geometry": params.as_dict(), "length": L, "backend": backend, "singularity_tol": tol,
        "quantities": list(quantities), "units": {q: QUANTITIES[q][0] for q in quantities},
        "rate_limits": rate.tolist(), "acceleration_limits": accel.tolist(),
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
             limits=None):
    mech = _mechanism(mechanism)
    quantities = _quantities(quantities)
    params = _parameters(mech, geometry)
    L = _check_options(mech, backend, singularity_tol, chunk, length, params)
    rate = _limits(mech, rate_limits, "rate_limits")
    accel = _limits(mech, acceleration_limits, "acceleration_limits")
    axes, samples, shape = _parse_grid(mech, grid, resolution)
    dyn = _dynamics_options(mech, quantities, force_limits, inertia, gravity, wrench)
    lim = _joint_limits(mech, limits, quantities)
    return mech, quantities, params, L, rate, accel, axes, samples, shape, dyn, lim


def _run_local(mech, samples, params, backend, quantities, tol, rate, accel, L, chunk, progress, label, dyn=None,
               lim=None, threads=None):
    n = len(samples)
    data = {k: np.empty(n, dtype=t) for k, t in _INT_FIELDS.items()}
    data.update({q: np.empty(n) for q in quantities})
    # backend 'c': `threads` chunks at a time on the thread pool (each as in one thread: the same
    # map); progress is reported here, in this thread
    workers = batch_threads.requested(threads, "workspace_map")
    workers = workers if backend == "c" else 1
    starts = list(range(0, n, chunk))
    with _Progress(progress, n, label) as report:
        for r in range(0, len(starts), workers):
            round_ = starts[r:r + workers]
            outs = batch_threads.run([lambda s=s: _evaluate_block(mech, samples[s:s + chunk], params, backend,
                                                                  quantities, tol, rate, accel, L, dyn, lim)
                                      for s in round_], workers)
            for s, out in zip(round_, outs, strict=True):
                for k, v in out.items():
                    data[k][s:s + chunk] = v
                report(min(s + chunk, n))  # after each chunk, as in one thread
        if n == 0:
            report(0)
    return data


def _lazy(mech, samples, params, backend, quantities, tol, rate, accel, L, dyn=None, lim=None):
    ncol = len(_INT_FIELDS) + len(quantities)
    return samples.map_blocks(_dask_block, mech.key, params.as_dict(), backend, quantities, tol, rate, accel, L,
                              dyn, lim, dtype=float, chunks=(samples.chunks[0], (ncol,)))


def _unpack(packed, quantities):
    data = {k: packed[:, i].astype(t) for i, (k, t) in enumerate(_INT_FIELDS.items())}
    data.update({q: np.ascontiguousarray(packed[:, len(_INT_FIELDS) + i]) for i, q in enumerate(quantities)})
    return data


def workspace_map(mechanism, grid=None, *, resolution=21, quantities=KINEMATIC + CAPABILITY, geometry=None,
                  rate_limits=1.0, acceleration_limits=1.0, backend="c", singularity_tol=DEFAULT_SINGULARITY_TOL,
                  length=None, chunk=DEFAULT_CHUNK, progress=None, force_limits=None, inertia=None, gravity=None,
                  wrench=None, limits=None, threads=None) -> WorkspaceMap:
    """Status and quality of every pose of a grid of the generalized coordinates.

    Parameters
    ----------
    mechanism : Mechanism or str
        E.g. ``'prs3'`` or a :class:`~parakin.mechanism.Mechanism`.
    grid : None, mapping, array_like (n, n_g) or dask.array (n, n_g)
        None: the description's ``[workspace]`` box at ``resolution``
        (cell centres, :func:`workspace_grid`); a mapping coordinate name ->
        1-D array: the tensor grid of those axes (``shape`` = their
        lengths, in the mechanism's coordinate order); an array: samples
        (``shape = (n,)``); a dask array: samples mapped block by block.
    resolution : int or sequence of int
        Points per coordinate of the default box grid.
    quantities : sequence of str
        Any of :data:`QUANTITIES` (default: :data:`KINEMATIC` and
        :data:`CAPABILITY`; :data:`FORCE` evaluates the inverse dynamics).
        :data:`LIMITS` needs declared joint limits.  ``condition`` costs
        about 0.4 us per pose on backend 'c' (the generated Jacobi kernel)
        and ~5 us on the others (a 6x6 LAPACK SVD per pose).
    geometry : None, mapping, Parameters or object with the parameters
        The mechanism's parameters [m] (default: the description's).
    rate_limits, acceleration_limits : float or array_like (f,)
        Actuator rate and acceleration limits (per actuator, m/s and m/s^2
        for sliders, rad/s and rad/s^2 for revolute actuators).  The
        default 1 gives the figures per unit actuator limit.
    backend : {'c', 'numpy', 'casadi'}
    singularity_tol : float
        Threshold of the transmission measures and the QR pivot ratio
        (as in :class:`~parakin.mechanism.Mechanism`).
    length : float, optional
        Characteristic length of the unit-scaled J [m] (default: the
        description's, e.g. a) for ``condition`` and the rank decision of
        the capability figures.
    chunk : int
        Poses per evaluation chunk (memory ~300 bytes per pose and chunk).
    progress : None, bool or callable
        A progress bar on stderr (:mod:`parakin.progress`): None (default)
        only when stderr is a terminal and the map takes over a second, True
        always, False never (``PARAKIN_PROGRESS=1`` or ``0`` overrides None);
        a callable gets ``(done, total)`` after each chunk instead.
    force_limits : float or array_like (f,), optional
        Actuator force limits [N, or N m for revolute actuators], needed by
        ``force_acceleration_*``.
    inertia, gravity : optional
        For the force quantities, as in
        :meth:`~parakin.mechanism.Mechanism.inverse_dynamics` (default: the
        description's inertia and gravity).
    wrench : array_like (6,), optional
        A constant tool load on the platform ``(f [N]; m [N m])``, moment about
        O', base axes, held by ``force_hold``.
    limits : None, False, dict or array_like (n_limits, 2)
        The joint limits of status 5 and of the :data:`LIMITS` quantities
        [m or rad]: None (default) the description's
        (:attr:`~parakin.mechanism.Mechanism.limits`, none checked if it
        declares none); a dict by limit name or an array overrides them (as
        :meth:`~parakin.mechanism.Mechanism.joint_limits`); False: not checked.
    threads : None or int, optional
        Backend 'c': chunks evaluated at once on a thread pool, at most
        (None: ``PARAKIN_NUM_THREADS``, else every core this process may
        run on); the map is the same for any number.

    Returns
    -------
    WorkspaceMap
        ``status``, ``limb``, ``limbs``, ``joint`` and the quantities, each of shape
        ``shape``; see the module docstring for codes and the capability
        figures' derivation.

    Raises
    ------
    ValueError
        Bad grid, quantity, limits or options (one line naming the argument).
    """
    mech, quantities, params, L, rate, accel, axes, samples, shape, dyn, lim = _prepare(
        mechanism, grid, resolution, quantities, geometry, backend, singularity_tol, chunk, length, rate_limits,
        acceleration_limits, force_limits, inertia, gravity, wrench, limits)
    attrs = _attrs(mech, params, quantities, backend, singularity_tol, rate, accel, L, dyn, lim)
    if _is_dask(samples):
        packed = _lazy(mech, samples, params, backend, quantities, singularity_tol, rate, accel, L, dyn,
                       lim).compute()
        return WorkspaceMap(_unpack(packed, quantities), None, None, attrs)
    data = _run_local(mech, samples, params, backend, quantities, singularity_tol, rate, accel, L, chunk, progress,
                      f"workspace {mech.name}", dyn, lim, threads)
    data = {k: v.reshape(shape) for k, v in data.items()}
    return WorkspaceMap(data, axes, None if axes is not None else samples, attrs)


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
        mech_, quantities, params, L, rate, accel, axes, samples, shape, dyn, lim = _prepare(
            mech, grid, kw["resolution"], kw["quantities"], params, kw["backend"], kw["singularity_tol"],
            kw["chunk"], kw["length"], kw["rate_limits"], kw["acceleration_limits"], kw["force_limits"],
            kw["inertia"], kw["gravity"], kw["wrench"], kw["limits"])
        if _is_dask(samples):
            lazies.append(_lazy(mech, samples, params, kw["backend"], quantities, kw["singularity_tol"], rate,
                                accel, L, dyn, lim))
            continue
        data = _run_local(mech, samples, params, kw["backend"], quantities, kw["singularity_tol"], rate, accel, L,
                          kw["chunk"], options.get("progress"), f"workspace {mech.name} geometry {i + 1}/"
                          f"{len(params_list)}", dyn, lim, options.get("threads"))
        maps.append({k: v.reshape(shape) for k, v in data.items()})
    if lazies:
        import dask

        maps = [_unpack(p, quantities) for p in dask.compute(*lazies)]
    attrs = _attrs(mech, params_list[0], quantities, kw["backend"], kw["singularity_tol"], rate, accel, L, dyn, lim)
    attrs.pop("inertial_parameters", None)  # depends on the geometry
    del attrs["geometry"]
    attrs["geometries"] = [p.as_dict() for p in params_list]
    data = {k: np.stack([m[k] for m in maps]) for k in maps[0]}
    return WorkspaceMap(data, axes, None if axes is not None or _is_dask(samples) else samples, attrs)


# -- summaries ------------------------------------------------------------------------------
def _weights(wmap) -> np.ndarray:
    """Volume of the box each sample stands for (cells between midpoints), normalized to 1."""
    if wmap.axes is None:
        w = np.ones(wmap.shape)
    else:
        w = np.ones(())
        for ax in wmap.axes.values():
            if len(ax) == 1:
                width = np.ones(1)
            else:
                mid = (ax[1:] + ax[:-1]) / 2
                edges = np.concatenate([[ax[0] - (mid[0] - ax[0])], mid, [ax[-1] + (ax[-1] - mid[-1])]])
                width = np.abs(np.diff(edges))
            w = np.multiply.outer(w, width)
    return w / w.sum() if w.sum() > 0 else w


def summarize(wmap: WorkspaceMap, thresholds=(10.0, 100.0)) -> dict:
    """Fractions of the box by status, by condition number and the worst-case capability.

    Returns
    -------
    dict
        ``samples``; ``status`` (name -> {count, fraction}); ``reachable_fraction``
        (every limb reaches within the joint limits, singular or not) and
        ``regular_fraction`` (status 0); ``limits`` (limit name -> {count,
        fraction} of the poses whose status 5 it decides);
        ``condition_below`` (threshold -> volume fraction of the box with status 0
        and a smaller condition number) and ``condition_percentiles`` (over
        status 0); per capability figure and limit margin its ``worst`` value
        over status 0 and the pose there.  Fractions are volume fractions of a grid's box (samples
        weighted by their cells), else of the samples.
    """
    if "geometries" in wmap.attrs:
        raise ValueError("summarize: a geometry sweep; summarize wmap.geometry(i)")
    st = wmap["status"]
    w = _weights(wmap)
    out = {"samples": int(st.size), "status": {}}
    for code, (name, _) in STATUS.items():
        sel = st == code
        out["status"][name] = {"code": code, "count": int(sel.sum()), "fraction": float(w[sel].sum())}
    ok = st == REACHABLE
    out["reachable_fraction"] = float(w[(st != UNREACHABLE) & (st != OVERFLOW) & (st != JOINT_LIMIT)].sum())
    names_lim = wmap.attrs.get("limit_names") or []
    if names_lim and "joint" in wmap:
        at_limit = st == JOINT_LIMIT
        out["limits"] = {name: {"count": int((at_limit & (wmap["joint"] == k + 1)).sum()),
                                "fraction": float(w[at_limit & (wmap["joint"] == k + 1)].sum())}
                         for k, name in enumerate(names_lim)}
    out["regular_fraction"] = float(w[ok].sum())
    if "condition" in wmap:
        c = wmap["condition"]
        out["condition_below"] = {str(t): float(w[ok & (c < t)].sum()) for t in thresholds}
        if ok.any():
            out["condition_percentiles"] = {str(p): float(np.percentile(c[ok], p)) for p in (0, 50, 90, 99, 100)}
    names = wmap.attrs["coordinates"]
    for q in CAPABILITY + FORCE + LIMITS:
        if q in wmap and ok.any() and np.isfinite(wmap[q][ok]).any():
            # the worst pose; force_hold's worst is its largest value
            v = np.where(ok & np.isfinite(wmap[q]), -wmap[q] if q == "force_hold" else wmap[q], np.inf)
            k = np.unravel_index(int(np.argmin(v)), v.shape)
            pose = ([float(wmap.axes[c][i]) for c, i in zip(names, k)] if wmap.axes is not None
                    else wmap.g[k[0]].tolist() if wmap.g is not None else None)
            out[q] = {"worst": float(wmap[q][k]), "unit": wmap.attrs.get("units", {}).get(q, QUANTITIES[q][0]),
                      "at": dict(zip(names, pose)) if pose is not None else None}
    return out


def _shown(value, unit, length_unit):
    """A value in SI as displayed: lengths (and their rates) in length_unit."""
    if length_unit == "mm" and (unit == "m" or unit.startswith("m/")):
        return value * 1e3, "mm" + unit[1:]
    return value, unit


def _coord_shown(value, unit, length_unit):
    """A coordinate value as displayed: angles in deg, lengths in length_unit."""
    if abs(value) < 1e-12:  # a cell centre at 0 up to the grid's rounding (-2.5e-14 deg reads as noise)
        value = 0.0
    if unit == "rad":
        return math.degrees(value), "deg"
    return _shown(value, unit, length_unit)


def format_summary(wmap: WorkspaceMap, summary: dict, *, length_unit: str = "m") -> str:
    """The text of :func:`summarize` for people (``parakin workspace``'s summary.txt)."""
    at = wmap.attrs
    names, units = at["coordinates"], at["coordinate_units"]
    lines = [f"workspace map: {at['title']}, backend {at['backend']}, singularity_tol {at['singularity_tol']:g}"]
    geo = ", ".join(f"{k} = {_shown(v, 'm', length_unit)[0]:g} {length_unit}" for k, v in at["geometry"].items())
    lines.append(f"geometry: {geo}")
    if wmap.axes is not None:
        parts = []
        for c, u in zip(names, units):
            ax = wmap.axes[c]
            lo, u_ = _coord_shown(float(ax.min()), u, length_unit)
            hi, _ = _coord_shown(float(ax.max()), u, length_unit)
            parts.append(f"{c} {lo:.6g}..{hi:.6g} {u_} ({len(ax)})")
        lines.append(f"grid: {' x '.join(parts)} = {summary['samples']} poses")
    else:
        lines.append(f"samples: {summary['samples']} poses")
    lu = at["limit_units"]
    lines.append("actuator limits: rates " + ", ".join(
        f"{_shown(v, u[0], length_unit)[0]:g} {_shown(v, u[0], length_unit)[1]}" for v, u in zip(at["rate_limits"], lu))
        + "; accelerations " + ", ".join(
        f"{_shown(v, u[1], length_unit)[0]:g} {_shown(v, u[1], length_unit)[1]}"
        for v, u in zip(at["acceleration_limits"], lu)))
    if at.get("force_limits"):
        lines.append("force limits: " + ", ".join(f"{v:g} N" for v in at["force_limits"])
                     + f"; gravity {at['gravity']} m/s^2" + (f"; tool wrench {at['wrench']} (N; N m at O')"
                                                            if at.get("wrench") else ""))
    lines.append("")
    lines.append(f"{'status':32s} {'poses':>9s}  {'fraction':>8s}   reason")
    for code, (name, reason) in STATUS.items():
        s = summary["status"][name]
        lines.append(f"{code} {name:30s} {s['count']:9d}  {s['fraction']:8.4f}   {reason}")
    crossed = [(name, s) for name, s in (summary.get("limits") or {}).items() if s["count"]]
    if crossed:
        lines.append("")
        lines.append("status 5 by the limit crossed by the most")
        lines += [f"  {name:30s} {s['count']:9d}  {s['fraction']:8.4f}" for name, s in crossed]
    lines.append("")
    lines.append(f"reachable fraction of the box (every limb reaches within its limits): "
                 f"{summary['reachable_fraction']:.4f}")
    lines.append(f"regular fraction (status 0): {summary['regular_fraction']:.4f}")
    if "condition_below" in summary:
        for t, frac in summary["condition_below"].items():
            lines.append(f"fraction with condition number < {float(t):g}: {frac:.4f}")
    if "condition_percentiles" in summary:
        p = summary["condition_percentiles"]
        lines.append(f"condition number over the regular poses: min {p['0']:.4g}, median {p['50']:.4g}, "
                     f"90% {p['90']:.4g}, 99% {p['99']:.4g}, max {p['100']:.4g}")
    margins = [q for q in LIMITS if q in summary]
    if margins:
        lines.append("")
        lines.append("smallest joint-limit margins over the regular poses")
        for q in margins:
            s = summary[q]
            v, u = _shown(s["worst"], s["unit"], length_unit)
            lines.append(f"  {q:31s} {v:12.6g} {u:9s}")
    cap = [q for q in CAPABILITY + FORCE if q in summary]
    if cap:
        lines.append("")
        lines.append("worst-case capability over the regular poses (worst direction, per the limits above)")
        for q in cap:
            s = summary[q]
            v, u = _shown(s["worst"], s["unit"], length_unit)
            where = ""
            if s["at"]:
                where = "  at " + ", ".join(
                    "{} = {:.4g} {}".format(c, *_coord_shown(s["at"][c], cu, length_unit))
                    for c, cu in zip(names, units))
            lines.append(f"  {q:31s} {v:12.6g} {u:9s}{where}")
    return "\n".join(lines) + "\n"
