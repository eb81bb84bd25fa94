"""The labelled container of a workspace map, and its NPZ file format (no pickles)."""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from parakin.analysis.workspace.fields import QUANTITIES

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

