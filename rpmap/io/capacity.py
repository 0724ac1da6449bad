"""Capacity result files (HDF5, format "rpmap-capacity", format_version 1), and the /capacity group.

The /capacity group is the same in a standalone capacity file (``rpmap capacity``) and in an
areas map (``rpmap areas --capacity``); :func:`create_capacity_group` and
:func:`write_capacity_rows` write it into an open h5py file, so :mod:`rpmap.io.areas` reuses
them, and :func:`read_capacity` reads it from either.

Layout (P poses of the grid, C order; S = 2**n sign vectors; index rule of :mod:`rpmap.signs`):

- root attrs (those of every result, :mod:`rpmap.io.base`): format="rpmap-capacity",
  format_version=1, rpmap_version, started, created (= started), finished (ISO 8601 UTC),
  complete (bool), command, robot_name, robot_path, robot_yaml; and n, m, n_signs,
  T_min (n,), T_max (n,) (inf allowed), T_max_eff (n,), max_force_ratio, singular_threshold,
  chunk_size, axes (grid order), fixed_signs (n,) int8 (+1 / -1 fixed, 0 free).
- /grid/<axis>: values in file units (m, deg), attrs unit ("m"|"deg"), wraps.
- /poses/reachable, /poses/singular (*shape) bool, /poses/conditioning (*shape) float64 (unit "1").
- /signs/matrix (S, n) int8, attr index_rule; /signs/strings (S,).
- /capacity/margin (P, S) float32: capacity margin of each sign vector (NaN where not tested:
  unreachable or singular; -inf where J⁺ is rank-deficient); attrs unit, weights (m,), load
  (JSON: F, ball, box), method, tolerances (JSON); NaN as well for the sign vectors that
  disagree with a fixed drive sign (not admissible).
- /capacity/best_sign (P,) int32: sign index of the largest margin (-1 where none is finite),
  attr unit "1"; /capacity/best_margin (P,) float32 (attr unit): that margin.

Every dataset has a ``unit`` ("1" for masks, sign tables and indices), and the netCDF model of
:mod:`rpmap.io.base`: root coordinate variables ``/<axis>``, ``/sign``, ``/drive`` and the root
dimension ``/pose``; poses/* (*grid), signs/matrix (sign, drive), signs/strings (sign),
capacity/margin (pose, sign), capacity/best_* (pose). A file is written as ``OUT.partial`` and
renamed when complete. The work file also holds /work (pose masks and chunk_done flags, along
``pose``) and the run's definition (attr ``work_definition``), so an interrupted run continues
with ``--resume`` (:func:`resume_capacity_work`); both are removed when it completes.
"""

from __future__ import annotations

import json
import math
import os
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis, grid_shape
from rpmap.io.base import (
    KINDS,
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    XarrayVariable,
    add_pose_dimension,
    add_sign_dimensions,
    attach_dimensions,
    attr_text,
    check_written,
    check_xarray_size,
    close_file,
    create_dataset,
    create_file,
    damaged,
    finish_result,
    memory_path,
    open_result,
    open_stored,
    partial_path,
    plain_attrs,
    publish,
    read_grid,
    require_xarray,
    set_attrs,
    start_result,
    string_dtype,
    variable_attrs,
    write_grid,
)
from rpmap.signs import INDEX_RULE

FORMAT = KINDS["capacity"].format
FORMAT_VERSION = KINDS["capacity"].version
#: Rows of /capacity/margin per HDF5 chunk (at most; fewer for many sign vectors).
MARGIN_CHUNK_ENTRIES = 1 << 18
#: gzip level of /capacity/margin (h5py's default for ``compression="gzip"``).
MARGIN_COMPRESSION_LEVEL = 4


#: ``long_name`` of every dataset of a capacity file (and of the /capacity group of a map).
LONG_NAMES = {
    "pose": "pose index of the grid flattened in C order",
    "poses/reachable": "the legs close at the pose",
    "poses/singular": "reachable, conditioning below the singularity threshold",
    "poses/conditioning": "conditioning of the Jacobian (sigma_min / sigma_max)",
    "signs/matrix": "sign vector of the drive forces (+1 or -1 per drive)",
    "signs/strings": "sign vector as a string of + and -",
    "capacity/margin": "capacity margin of the sign vector (NaN: not tested)",
    "capacity/best_sign": "sign index of the largest margin (-1: none is finite)",
    "capacity/best_margin": "largest capacity margin at the pose",
}


def _json_dict(value: Any) -> str | None:
    return json.dumps(value) if isinstance(value, dict) else None


def margin_chunk_rows(n_poses: int, n_signs: int) -> int:
    """Rows (poses) of one HDF5 chunk of /capacity/margin (P, S)."""
    return max(1, min(int(n_poses), MARGIN_CHUNK_ENTRIES // max(1, int(n_signs))))


@dataclass(frozen=True)
class PackedMargin:
    """Rows ``[start, start + len(blobs) * rows)`` of /capacity/margin as the dataset stores them:
    one blob per HDF5 chunk, the float32 rows (the grid's last chunk padded with the fill value
    NaN) deflated at :data:`MARGIN_COMPRESSION_LEVEL` — HDF5's gzip filter, byte for byte.

    Compressed where the margins are computed (a map worker, in parallel), so that the process
    writing the file only copies the chunks (:func:`write_capacity_rows`).
    """

    start: int
    rows: int
    blobs: tuple[bytes, ...]


def pack_margin(margin: np.ndarray, start: int, n_poses: int) -> PackedMargin | None:
    """The rows ``margin`` (p, S) from pose ``start`` on as whole HDF5 chunks of
    /capacity/margin, or None when they do not cover whole chunks (written as arrays then)."""
    count, n_signs = (int(k) for k in margin.shape)
    rows = margin_chunk_rows(n_poses, n_signs)
    if count == 0 or start % rows or (count % rows and start + count != n_poses):
        return None
    values = np.ascontiguousarray(margin, dtype=np.float32)
    blobs = []
    for r in range(0, count, rows):
        part = values[r : r + rows]
        if part.shape[0] < rows:  # the last chunk of the grid: HDF5 fills it with NaN
            pad = np.full((rows - part.shape[0], n_signs), np.nan, dtype=np.float32)
            part = np.concatenate([part, pad], axis=0)
        blobs.append(zlib.compress(part.data, MARGIN_COMPRESSION_LEVEL))
    return PackedMargin(int(start), rows, tuple(blobs))


def unpack_margin(packed: PackedMargin, n_signs: int) -> np.ndarray:
    """The rows of ``packed`` (whole chunks, the last one padded) as a float32 (rows, S) array."""
    parts = [np.frombuffer(zlib.decompress(b), dtype=np.float32) for b in packed.blobs]
    return np.concatenate(parts).reshape(-1, int(n_signs))


def _takes_packed(d: Any, packed: PackedMargin) -> bool:
    """Whether the margin dataset ``d`` stores chunks as ``packed`` has them (a file made by an
    older version, to resume, may not)."""
    return (
        d.chunks == (packed.rows, d.shape[1])
        and d.dtype == np.float32
        and d.compression == "gzip"
        and d.compression_opts == MARGIN_COMPRESSION_LEVEL
        and not d.shuffle
        and not d.fletcher32
        and d.scaleoffset is None
    )


def create_capacity_group(f: Any, n_poses: int, n_signs: int, attrs: dict[str, Any]) -> None:
    """Create the /capacity datasets (filled with NaN / -1) in the open h5py file ``f``.

    The dimensions ``pose`` (P) and ``sign`` (S) must exist (root of ``f``).

    Parameters
    ----------
    n_poses, n_signs
        P and S.
    attrs
        Attributes of /capacity/margin: ``unit`` (str), ``weights`` (m,), ``load`` (dict, stored
        as JSON), optionally ``method``, ``tolerances`` (dict, JSON).
    """
    rows = margin_chunk_rows(n_poses, n_signs)
    g = f.require_group("capacity")
    d = g.create_dataset(
        "margin",
        shape=(int(n_poses), int(n_signs)),
        dtype=np.float32,
        chunks=(rows, int(n_signs)) if n_poses else None,
        fillvalue=np.nan,
        compression="gzip" if n_poses else None,
        compression_opts=MARGIN_COMPRESSION_LEVEL if n_poses else None,
    )
    set_attrs(d, attrs, _json_dict)
    unit = str(attrs.get("unit", ""))
    b = create_dataset(g, "best_sign", shape=(int(n_poses),), dtype=np.int32, fillvalue=-1)
    b.attrs["unit"] = "1"
    b.attrs["meaning"] = "sign index of the largest margin, -1 where none is finite"
    bm = create_dataset(
        g, "best_margin", shape=(int(n_poses),), dtype=np.float32, fillvalue=np.nan
    )
    bm.attrs["unit"] = unit
    attach_dimensions(d, ("pose", "sign"))
    attach_dimensions(b, ("pose",))
    attach_dimensions(bm, ("pose",))


def write_capacity_rows(
    f: Any,
    start: int,
    chunk: dict[str, np.ndarray],
    packed: PackedMargin | None = None,
    margin_only: bool = False,
) -> None:
    """Write the rows [start, start + len) of /capacity from ``chunk`` (see
    :func:`rpmap.capacity.capacity_for_chunk`: margin (p, S), best_sign (p,), best_margin (p,)),
    or with the margins as the compressed chunks ``packed`` instead (:func:`pack_margin` of the
    same rows; ``chunk`` then needs no ``margin``): copied as they are when the dataset stores
    its chunks so, else unpacked and written. ``margin_only``: the margins alone (the caller
    writes best_sign and best_margin)."""
    stop = int(start) + int(chunk["best_sign"].shape[0])
    margin = f["capacity/margin"]
    if packed is not None and packed.start == int(start) and _takes_packed(margin, packed):
        for i, blob in enumerate(packed.blobs):
            margin.id.write_direct_chunk((packed.start + i * packed.rows, 0), blob)
    else:
        margin[start:stop] = (
            np.asarray(chunk["margin"], dtype=np.float32)
            if packed is None
            else unpack_margin(packed, margin.shape[1])[: stop - int(start)]
        )
    if margin_only:
        return
    f["capacity/best_sign"][start:stop] = np.asarray(chunk["best_sign"], dtype=np.int32)
    f["capacity/best_margin"][start:stop] = np.asarray(chunk["best_margin"], dtype=np.float32)


#: Root attribute of a work file: the JSON definition of the run, compared on --resume.
DEFINITION_ATTR = "work_definition"
#: The per-pose datasets of a work file's /work group (along the dimension ``pose``).
WORK_DATASETS = ("reachable", "singular", "conditioning")


@dataclass(frozen=True)
class CapacityChunk:
    """The results of one chunk of a capacity file (poses from ``index * chunk_size`` on).

    Attributes
    ----------
    reachable, singular, conditioning
        Shape (p,): the chunk's pose masks and σ_min/σ_max of J⁺ (0 where unreachable).
    capacity
        ``margin`` (p, S), ``best_sign`` (p,), ``best_margin`` (p,), see
        :func:`rpmap.capacity.capacity_for_chunk`; without ``margin`` when ``packed_margin``
        holds the margins.
    packed_margin
        The margins compressed as the file stores them (:func:`pack_margin`), or None.
    """

    index: int
    reachable: np.ndarray
    singular: np.ndarray
    conditioning: np.ndarray
    capacity: dict[str, np.ndarray]
    packed_margin: PackedMargin | None = None


def _definition(
    root_attrs: dict[str, Any], axes: Sequence[MapAxis], margin_attrs: dict[str, Any]
) -> str:
    """JSON of everything that defines a capacity file's numbers (not the command line)."""
    plain_definition = {
        "root": {k: v for k, v in root_attrs.items() if k != "command" and v is not None},
        "grid": [[a.name, a.unit, bool(a.wraps), np.asarray(a.file_values).tolist()] for a in axes],
        "margin": margin_attrs,
    }
    return json.dumps(plain_definition, sort_keys=True, default=lambda o: np.asarray(o).tolist())


class CapacityWriter:
    """The work file ``OUT.partial`` of a capacity run, written chunk by chunk (each chunk is
    flushed before it is marked done); ``finalize`` completes it and moves it into place. Use
    :func:`create_capacity_work` or :func:`resume_capacity_work`."""

    def __init__(
        self,
        path: Path,
        file: h5py.File,
        shape: tuple[int, ...],
        chunk_size: int,
        grid_dims: Sequence[str],
    ) -> None:
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.shape = shape
        self.n_poses = math.prod(shape)
        self.chunk_size = int(chunk_size)
        self._grid_dims = tuple(grid_dims)
        self._f = file
        self._datasets: dict[str, Any] | None = None

    @property
    def pending_chunks(self) -> list[int]:
        """Indices of the chunks not written yet, ascending."""
        done = np.asarray(self._f["work/chunk_done"][()], dtype=bool)
        return [int(k) for k in np.flatnonzero(~done)]

    def write_chunks(self, chunks: Sequence[CapacityChunk]) -> None:
        """Store the chunks' masks and capacity datasets, flush, then mark them done.

        Runs of consecutive chunks are written with one HDF5 write per dataset (the margins as
        their compressed chunks, where the chunks carry them)."""
        f = self._f
        if self._datasets is None:  # open handles, made on the first write
            names = ("work/reachable", "work/singular", "work/conditioning", "work/chunk_done",
                     "capacity/best_sign", "capacity/best_margin")  # fmt: skip
            self._datasets = {name: f[name] for name in names}
        ds = self._datasets
        runs: list[list[CapacityChunk]] = []
        for chunk in sorted(chunks, key=lambda c: c.index):
            if runs and runs[-1][-1].index == chunk.index - 1:
                runs[-1].append(chunk)
            else:
                runs.append([chunk])
        for run in runs:
            start = run[0].index * self.chunk_size
            stop = start + sum(len(c.reachable) for c in run)

            def joined(values: list[np.ndarray]) -> np.ndarray:
                return values[0] if len(values) == 1 else np.concatenate(values, axis=0)

            ds["work/reachable"][start:stop] = joined([c.reachable for c in run])
            ds["work/singular"][start:stop] = joined([c.singular for c in run])
            ds["work/conditioning"][start:stop] = joined([c.conditioning for c in run])
            for key in ("best_sign", "best_margin"):
                ds[f"capacity/{key}"][start:stop] = joined([c.capacity[key] for c in run])
            for chunk in run:
                write_capacity_rows(
                    f, chunk.index * self.chunk_size, chunk.capacity, chunk.packed_margin,
                    margin_only=True,
                )
        f.flush()
        check_written(f)  # a chunk is marked done only when its data is on disk
        for run in runs:
            ds["work/chunk_done"][run[0].index : run[-1].index + 1] = True
        f.flush()
        check_written(f)

    def finalize(self) -> Path:
        """Write the pose masks, mark the file complete, close it and move it into place."""
        f = self._f
        self._datasets = None
        for name in ("reachable", "singular", "conditioning"):
            d = create_dataset(
                f, f"poses/{name}", data=f[f"work/{name}"][()].reshape(self.shape)
            )
            attach_dimensions(d, self._grid_dims)
        # detach the work datasets first, or /pose keeps references to deleted datasets
        pose = f["pose"]
        for name in WORK_DATASETS:
            f[f"work/{name}"].dims[0].detach_scale(pose)
        del f["work"]
        del f.attrs[DEFINITION_ATTR]
        finish_result(f, long_names=LONG_NAMES)
        try:
            close_file(f)
        except BaseException:  # the work file was being rewritten in place: not resumable
            self.partial.unlink(missing_ok=True)
            raise
        return publish(self.partial, self.path)

    def close(self) -> None:
        """Close without finishing (the .partial file stays; --resume continues it)."""
        self._datasets = None
        close_file(self._f, check=False)


def create_capacity_work(
    path: str | os.PathLike,
    root_attrs: dict[str, Any],
    axes: Sequence[MapAxis],
    sign_matrix: np.ndarray,
    sign_strings: Sequence[str],
    margin_attrs: dict[str, Any],
) -> CapacityWriter:
    """Start a capacity file: create (overwrite) its work file ``path + ".partial"``.

    ``root_attrs`` must hold ``chunk_size``. Besides the final layout's groups the work file has
    /work/reachable, /work/singular, /work/conditioning (P,), /work/chunk_done (n_chunks,) bool
    and the run's definition (attr ``work_definition``), all removed when it is finished; it is
    ``complete`` False, so no reader accepts it.
    """
    path = Path(path)
    shape = tuple(int(a.values.size) for a in axes)
    n_poses = math.prod(shape)
    chunk_size = int(root_attrs["chunk_size"])
    f = create_file(partial_path(path))
    start_result(f, "capacity")
    f.attrs["created"] = f.attrs["started"]
    f.attrs[DEFINITION_ATTR] = _definition(root_attrs, axes, margin_attrs)
    set_attrs(f, root_attrs, _json_dict)
    write_grid(f, axes)
    sign_matrix = np.asarray(sign_matrix, dtype=np.int8)
    add_sign_dimensions(f, sign_strings, sign_matrix.shape[1])
    add_pose_dimension(f, n_poses)
    d = create_dataset(f, "signs/matrix", data=sign_matrix)
    d.attrs["index_rule"] = INDEX_RULE
    attach_dimensions(d, ("sign", "drive"))
    d = f.create_dataset("signs/strings", data=np.array(list(sign_strings), dtype=string_dtype()))
    attach_dimensions(d, ("sign",))
    create_capacity_group(f, n_poses, len(sign_strings), margin_attrs)
    for name, dtype, fill in (
        ("reachable", bool, False),
        ("singular", bool, False),
        ("conditioning", np.float64, 0.0),
    ):
        d = f.create_dataset(f"work/{name}", shape=(n_poses,), dtype=dtype, fillvalue=fill)
        attach_dimensions(d, ("pose",))
    f.create_dataset("work/chunk_done", data=np.zeros(-(-n_poses // chunk_size), dtype=bool))
    f.flush()
    return CapacityWriter(path, f, shape, chunk_size, tuple(a.name for a in axes))


def capacity_work_chunk_size(path: str | os.PathLike) -> int | None:
    """The chunk size stored in the work file ``path + ".partial"``, or None (no readable one)."""
    work = partial_path(path)
    if not work.exists():
        return None
    try:
        with h5py.File(work, "r") as f:
            return int(f.attrs["chunk_size"])
    except READ_ERRORS:
        return None


def resume_capacity_work(
    path: str | os.PathLike,
    root_attrs: dict[str, Any],
    axes: Sequence[MapAxis],
    margin_attrs: dict[str, Any],
) -> CapacityWriter:
    """Reopen the work file of an interrupted capacity run with the same definition.

    Raises
    ------
    ResultFileError
        No work file, a damaged or foreign one, or one started with another robot description,
        grid, load, weights, bounds, threshold or chunk size.
    """
    path = Path(path)
    work = partial_path(path)
    if not work.exists():
        hint = f" ({path} exists and is complete)" if path.exists() else ""
        raise ResultFileError(f"{work}: nothing to resume{hint}; run without --resume")
    try:
        f = create_file(work, "r+")
    except OSError as e:
        raise ResultFileError(
            f"{work}: damaged work file ({e}); delete it and run without --resume"
        ) from e
    shape = tuple(int(a.values.size) for a in axes)
    try:
        if attr_text(f.attrs.get("format", "")) != FORMAT or "work/chunk_done" not in f:
            raise ResultFileError(f"{work}: not an rpmap-capacity work file")
        if attr_text(f.attrs.get(DEFINITION_ATTR, "")) != _definition(
            root_attrs, axes, margin_attrs
        ):
            raise ResultFileError(
                f"{work}: was started with a different robot, grid, load, weights, bounds, "
                "threshold or chunk size; run without --resume to start again"
            )
        if f["work/reachable"].shape != (math.prod(shape),):
            raise ResultFileError(f"{work}: damaged work file (work/reachable)")
    except Exception:
        close_file(f, check=False)
        raise
    return CapacityWriter(
        path, f, shape, int(root_attrs["chunk_size"]), tuple(a.name for a in axes)
    )


@dataclass(frozen=True)
class CapacityFile:
    """The /capacity results of a capacity file or of an areas map, read back.

    Attributes
    ----------
    axes
        Tuple of (name, values in file units, unit ("m"|"deg")) in grid order.
    wraps
        Per axis: it covers a full turn.
    shape
        Grid shape; P = prod(shape), poses in C order.
    reachable, singular
        Shape (*shape) bool; capacity is NaN where not reachable or singular.
    best_sign
        Shape (*shape) int32 (-1: none).
    best_margin
        Shape (*shape) float.
    unit
        Unit of the margins.
    """

    path: Path
    format: str
    attrs: dict[str, Any]
    margin_attrs: dict[str, Any]
    axes: tuple[tuple[str, np.ndarray, str], ...]
    wraps: tuple[bool, ...]
    shape: tuple[int, ...]
    n: int
    m: int
    sign_strings: tuple[str, ...]
    reachable: np.ndarray
    singular: np.ndarray
    best_sign: np.ndarray
    best_margin: np.ndarray
    #: The whole file's bytes when held in memory (``map_capacity`` without a path).
    data: bytes | None = field(default=None, repr=False)

    @property
    def unit(self) -> str:
        return str(self.margin_attrs.get("unit", ""))

    @property
    def load(self) -> dict[str, Any]:
        text = self.margin_attrs.get("load")
        return json.loads(text) if isinstance(text, str) else {}

    def margin(self, k: int) -> np.ndarray:
        """Shape (*shape) float: the margin of sign vector ``k`` (NaN untested)."""
        if not 0 <= int(k) < len(self.sign_strings):
            raise ResultFileError(
                f"{self.path}: sign index {k} out of range [0, {len(self.sign_strings)})"
            )
        try:
            with open_stored(self.path, self.data) as f:
                column = np.asarray(f["capacity/margin"][:, int(k)], dtype=float)
        except (OSError, KeyError) as e:
            raise damaged(self.path, "capacity file: cannot read /capacity/margin", e) from e
        return column.reshape(self.shape)

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> Any:
        """The capacity results as an ``xarray.Dataset``: ``margin`` (*grid, sign), ``best_sign``,
        ``best_margin``, ``reachable``, ``singular`` (*grid), coordinates the grid axes (file
        units) and ``sign``; ``units`` attrs; the file's root attrs as attrs.

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The margins would take more than ``max_bytes``.
        """
        xr = require_xarray()
        S = len(self.sign_strings)
        check_xarray_size(self.path, 4 * math.prod(self.shape) * (S + 3), max_bytes)
        try:
            with open_stored(self.path, self.data) as f:
                margin = np.asarray(f["capacity/margin"][()], dtype=np.float32)
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read /capacity/margin ({e})") from e
        grid = tuple(name for name, _, _ in self.axes)
        coords: dict[str, XarrayVariable] = {
            name: (name, values, variable_attrs(unit, f"grid axis {name}"))
            for name, values, unit in self.axes
        }
        coords["sign"] = ("sign", list(self.sign_strings), variable_attrs("1", "sign vector"))

        def var(dims, values, path: str, unit: str = "1"):
            return (dims, values, variable_attrs(unit, LONG_NAMES[path]))

        data = {
            "margin": var(
                (*grid, "sign"), margin.reshape(*self.shape, S), "capacity/margin", self.unit
            ),
            "best_sign": var(grid, self.best_sign, "capacity/best_sign"),
            "best_margin": var(grid, self.best_margin, "capacity/best_margin", self.unit),
            "reachable": var(grid, self.reachable, "poses/reachable"),
            "singular": var(grid, self.singular, "poses/singular"),
        }
        return xr.Dataset(data, coords=coords, attrs=dict(self.attrs))


def read_capacity(path: str | os.PathLike, *, in_memory: bool = False) -> CapacityFile:
    """Read the capacity results of a capacity file or of an areas map with a /capacity group
    (``in_memory``: and all the file's bytes, as :func:`rpmap.io.areas.read_map`).

    Raises
    ------
    ResultFileError
        Refused by :func:`rpmap.io.base.open_result` (as a capacity file or an areas map),
        damaged, or an areas map without /capacity.
    """
    path = Path(path)
    with open_result(path, ("capacity", "areas")) as f:
        fmt = attr_text(f.attrs["format"])
        if "capacity" not in f:
            raise ResultFileError(
                f"{path}: no capacity results; compute them with rpmap areas --capacity or "
                "rpmap capacity"
            )
        grid = read_grid(f, str(path))
        axes = tuple((a.name, a.file_values, a.unit) for a in grid)
        wraps = tuple(a.wraps for a in grid)
        shape = grid_shape(grid)
        try:
            P = math.prod(shape)
            n, m = int(f.attrs["n"]), int(f.attrs["m"])
            strings = tuple(attr_text(s) for s in f["signs/strings"][()])
            reachable = np.asarray(f["poses/reachable"][()], dtype=bool).reshape(shape)
            singular = np.asarray(f["poses/singular"][()], dtype=bool).reshape(shape)
            g = f["capacity"]
            if g["margin"].shape != (P, len(strings)):
                raise ResultFileError(
                    f"{path}: /capacity/margin has shape {g['margin'].shape}, expected "
                    f"{(P, len(strings))}"
                )
            best_sign = np.asarray(g["best_sign"][()], dtype=np.int32).reshape(shape)
            best_margin = np.asarray(g["best_margin"][()], dtype=float).reshape(shape)
            margin_attrs = plain_attrs(g["margin"])
            attrs = plain_attrs(f)
        except READ_ERRORS as e:
            raise damaged(path, "capacity results", e) from e
    cf = CapacityFile(
        path=path,
        format=fmt,
        attrs=attrs,
        margin_attrs=margin_attrs,
        axes=axes,
        wraps=wraps,
        shape=shape,
        n=n,
        m=m,
        sign_strings=strings,
        reachable=reachable,
        singular=singular,
        best_sign=best_sign,
        best_margin=best_margin,
    )
    return replace(cf, path=memory_path(path), data=path.read_bytes()) if in_memory else cf


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "CapacityFile",
    "CapacityWriter",
    "create_capacity_group",
    "read_capacity",
    "write_capacity_rows",
]
