"""The labelled container of a workspace map, and its NPZ file format (no pickles)."""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from parakin import budget, files
from parakin.analysis.workspace.fields import QUANTITIES
from parakin.errors import FileAccessError

MAX_LOAD_BYTES = 8 << 30  # load(): refuse NPZ files and members that would decompress beyond this
MAX_ATTRS_BYTES = 64 << 20  # load(): the attrs JSON (a few KiB; a geometry sweep's list of geometries: MiB)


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

        ``path``: a path (returned; written atomically, an existing symbolic link or an empty
        path refused, :class:`~parakin.errors.FileAccessError`) or a binary file object."""
        arrays = {f"data_{k}": v for k, v in self.data.items()}
        if self.axes is not None:
            arrays.update({f"axis_{k}": v for k, v in self.axes.items()})
        if self.g is not None:
            arrays["g"] = self.g
        arrays["attrs"] = np.array(json.dumps(self.attrs))
        if hasattr(path, "write"):
            np.savez(path, **arrays)
            return path
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return files.write_bytes(path, buf.getbuffer(), what="workspace map")  # atomic, never through a link


def load(path, *, max_bytes: int = MAX_LOAD_BYTES) -> WorkspaceMap:
    """Read a map written by :meth:`WorkspaceMap.save`.

    The file is untrusted: it must be a regular file of at most ``max_bytes``
    (:func:`parakin.files.read_bytes`); no pickles, no object or zero-size
    dtypes; every member's header (shape, dtype) is checked before any data is
    read: its data must fill the member exactly, the data arrays must have the
    shape the map's axes (or samples) and ``attrs`` declare, and the memory of
    all of it must fit the budget (:func:`parakin.budget.check`).

    Raises
    ------
    ValueError
        Not such a file (one line saying why), a member larger than ``max_bytes``
        or than it claims (:class:`~parakin.errors.FileAccessError` and
        :class:`~parakin.errors.MemoryBudgetError` are ValueErrors too).
    """
    path = Path(path)
    try:
        raw = files.read_bytes(path, limit=max_bytes, what="workspace map")
    except FileAccessError as exc:
        hint = f" (load's max_bytes = {max_bytes})" if "accepted" in str(exc) else ""
        raise FileAccessError(f"{exc}{hint}") from None
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            headers = _headers(path, zf, max_bytes, len(raw))
            attrs = _attrs(path, zf, headers)
            _check_shapes(path, headers, attrs)
            out = {}
            for name, (info, _, _) in headers.items():
                with zf.open(info) as fh:
                    out[name] = np.lib.format.read_array(fh, allow_pickle=False)
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path}: not a workspace map NPZ file ({exc})") from None
    data = {k[5:]: v for k, v in out.items() if k.startswith("data_")}
    axes = {k[5:]: v for k, v in out.items() if k.startswith("axis_")} or None
    if axes is not None:
        axes = {c: axes[c] for c in attrs["coordinates"]}
    return WorkspaceMap(data, axes, out.get("g"), attrs)


def _headers(path, zf, max_bytes, file_bytes) -> dict:
    """name -> (ZipInfo, shape, dtype) of every member, from its header only (no data read)."""
    infos = zf.infolist()
    total = sum(i.file_size for i in infos)
    if total > max_bytes:
        raise ValueError(f"{path}: {total} bytes uncompressed > max_bytes = {max_bytes}")
    budget.check(file_bytes + total, f"loading {path} ({total} bytes of arrays)", "load a smaller map")
    headers = {}
    for info in infos:
        name = info.filename[:-4]
        if not info.filename.endswith(".npy") or name in headers:
            raise ValueError(f"{path}: unexpected member {info.filename!r}")
        with zf.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version not in ((1, 0), (2, 0)):
                raise ValueError(f"{path}: member {info.filename!r} has an unknown format {version}")
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read_header(fh)
            offset = fh.tell()
        if dtype.hasobject:
            raise ValueError(f"{path}: member {info.filename!r} holds Python objects")
        if dtype.itemsize == 0 or dtype.kind not in _KINDS.get(name, "biuf"):
            raise ValueError(f"{path}: member {info.filename!r} has dtype {dtype}, not one a workspace map uses")
        need = math.prod(shape) * dtype.itemsize
        if need > info.file_size - offset:
            raise ValueError(f"{path}: member {info.filename!r} is shorter than its header claims")
        if need != info.file_size - offset:
            raise ValueError(f"{path}: member {info.filename!r} is longer than its header claims")
        headers[name] = (info, shape, dtype)
    return headers


_KINDS = {"attrs": "U"}  # dtype kinds by member (the others: bool, integer, float)


def _attrs(path, zf, headers) -> dict:
    """The ``attrs`` member: JSON text of a bounded size, parsed (a document nested too deep is
    refused like any other bad one)."""
    if "attrs" not in headers or "data_status" not in headers:
        raise ValueError(f"{path}: not a workspace map NPZ file (missing or bad 'attrs' or 'data_status')")
    info, shape, dtype = headers["attrs"]
    if shape != () or dtype.itemsize > MAX_ATTRS_BYTES:
        raise ValueError(f"{path}: the 'attrs' member must be one string of at most {MAX_ATTRS_BYTES} bytes")
    with zf.open(info) as fh:
        text = str(np.lib.format.read_array(fh, allow_pickle=False))
    try:
        attrs = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ValueError(f"{path}: not a workspace map NPZ file (bad attrs: {type(exc).__name__})") from None
    coords = attrs.get("coordinates") if isinstance(attrs, dict) else None
    if not (isinstance(coords, list) and coords and all(isinstance(c, str) for c in coords)):
        raise ValueError(f"{path}: not a workspace map NPZ file (attrs without a list of coordinates)")
    geometries = attrs.get("geometries")
    if geometries is not None and not isinstance(geometries, list):
        raise ValueError(f"{path}: not a workspace map NPZ file (attrs 'geometries' is not a list)")
    return attrs


def _check_shapes(path, headers, attrs) -> None:
    """Every data array of the shape the axes (or the samples ``g``) and attrs declare, before
    any of them is read."""
    coords = attrs["coordinates"]
    lead = (len(attrs["geometries"]),) if "geometries" in attrs else ()
    axes = {n[5:]: shape for n, (_, shape, _) in headers.items() if n.startswith("axis_")}
    if axes:
        if set(axes) != set(coords) or any(len(axes[c]) != 1 for c in coords):
            raise ValueError(f"{path}: the axes {sorted(axes)} are not one 1-D array per coordinate {coords}")
        expected = lead + tuple(axes[c][0] for c in coords)
    elif "g" in headers:
        g = headers["g"][1]
        if len(g) != 2 or g[1] != len(coords):
            raise ValueError(f"{path}: the samples g have shape {g}, not (n, {len(coords)})")
        expected = lead + (g[0],)
    else:  # samples not stored (a dask grid): the arrays need only agree
        expected = headers["data_status"][1]
    for name, (_, shape, _) in headers.items():
        if name.startswith("data_") and shape != expected:
            raise ValueError(f"{path}: arrays of different shapes ({name[5:]} is {shape}, the map's grid is "
                             f"{expected})")
