"""Capacity result files (HDF5, format "rpmap-capacity", format_version 1), and the /capacity group.

The /capacity group is the same in a standalone capacity file (``rpmap capacity``) and in an
areas map (``rpmap areas --capacity``); :func:`create_capacity_group` and
:func:`copy_capacity_rows` (from a work file's records, :func:`capacity_fields`) write it into an
open h5py file, so :mod:`rpmap.io.areas` reuses them, and :func:`read_capacity` reads it from
either.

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
capacity/margin (pose, sign), capacity/best_* (pose). While it runs, the results are in the work
file ``OUT.partial`` (:mod:`rpmap.io.workfile`: a header holding the run's definition, attr
``work_definition``, then one checksummed record per chunk), so an interrupted or failed run
continues with ``--resume`` (:func:`resume_capacity_work`); the file is then written as
``OUT.tmp``, renamed to OUT, and the work file removed.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
    check_xarray_size,
    create_dataset,
    damaged,
    finish_result,
    memory_path,
    new_file,
    open_result,
    open_stored,
    ordered_map,
    partial_path,
    plain_attrs,
    read_grid,
    require_xarray,
    set_attrs,
    start_result,
    string_dtype,
    tmp_path,
    utc_now,
    variable_attrs,
    write_deflated_rows,
    write_grid,
)
from rpmap.io.workfile import (
    ChunkWriter,
    Field,
    WorkFile,
    estimate_bytes,
    header_image,
    resumable,
)
from rpmap.signs import INDEX_RULE

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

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
    rows = max(1, min(int(n_poses), MARGIN_CHUNK_ENTRIES // max(1, int(n_signs))))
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


def write_capacity_rows(f: Any, start: int, chunk: dict[str, np.ndarray]) -> None:
    """Write the rows [start, start + len) of /capacity from ``chunk`` (see
    :func:`rpmap.capacity.capacity_for_chunk`: margin (p, S), best_sign (p,), best_margin (p,))."""
    stop = int(start) + int(chunk["margin"].shape[0])
    f["capacity/margin"][start:stop] = np.asarray(chunk["margin"], dtype=np.float32)
    f["capacity/best_sign"][start:stop] = np.asarray(chunk["best_sign"], dtype=np.int32)
    f["capacity/best_margin"][start:stop] = np.asarray(chunk["best_margin"], dtype=np.float32)


def copy_capacity_rows(work: WorkFile, f: Any, run_all: Any) -> None:
    """Every /capacity row of ``f`` (made by :func:`create_capacity_group`) from the records of
    a finished work file (fields :func:`capacity_fields`): each HDF5 chunk of margins read and
    compressed in a thread of ``run_all`` (:func:`rpmap.io.base.write_deflated_rows`; pread,
    CRC32 and zlib release the interpreter), best_sign and best_margin in blocks of
    :data:`COPY_ROWS` poses."""
    margin = f["capacity/margin"]
    n_poses = margin.shape[0]
    if margin.chunks is not None:  # None: no poses
        write_deflated_rows(
            margin, lambda a, b: work.read("margin", a, b), run_all, MARGIN_COMPRESSION_LEVEL
        )
    for a in range(0, n_poses, COPY_ROWS):
        b = min(n_poses, a + COPY_ROWS)
        for name in ("best_sign", "best_margin"):
            f[f"capacity/{name}"][a:b] = work.read(name, a, b)


#: The per-pose arrays of a capacity work file's chunk records besides the /capacity rows.
WORK_DATASETS = ("reachable", "singular", "conditioning")
#: The /capacity rows of a chunk record.
CAPACITY_ROWS = ("margin", "best_sign", "best_margin")
#: Poses of best_sign and best_margin copied from the work file at once when the file is finished.
COPY_ROWS = 2**22


def capacity_fields(n_signs: int) -> tuple[Field, ...]:
    """The /capacity rows (:data:`CAPACITY_ROWS`) as fields of a work file's chunk records
    (:mod:`rpmap.io.workfile`; also those of an areas map with capacity)."""
    return (
        Field("margin", "<f4", (int(n_signs),)),
        Field("best_sign", "<i4"),
        Field("best_margin", "<f4"),
    )


def work_fields(n_signs: int) -> tuple[Field, ...]:
    """The per-pose arrays of a capacity run's chunk records (:mod:`rpmap.io.workfile`)."""
    return (
        Field("reachable", "|b1"),
        Field("singular", "|b1"),
        Field("conditioning", "<f8"),
        *capacity_fields(n_signs),
    )


def estimate_work_bytes(n_poses: int, n_signs: int, chunk_size: int) -> int:
    """Size of a capacity run's work file ``OUT.partial`` once every chunk is written."""
    return estimate_bytes(work_fields(n_signs), n_poses, chunk_size)


@dataclass(frozen=True)
class CapacityChunk:
    """The results of one chunk of a capacity file (poses from ``index * chunk_size`` on).

    Attributes
    ----------
    reachable, singular, conditioning
        Shape (p,): the chunk's pose masks and σ_min/σ_max of J⁺ (0 where unreachable).
    capacity
        ``margin`` (p, S), ``best_sign`` (p,), ``best_margin`` (p,), see
        :func:`rpmap.capacity.capacity_for_chunk`.
    """

    index: int
    reachable: np.ndarray
    singular: np.ndarray
    conditioning: np.ndarray
    capacity: dict[str, np.ndarray]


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


@dataclass(frozen=True)
class _Layout:
    """What a capacity file holds besides its per-pose results (given again on --resume)."""

    root_attrs: dict[str, Any]
    axes: tuple[MapAxis, ...]
    sign_matrix: np.ndarray
    sign_strings: tuple[str, ...]
    margin_attrs: dict[str, Any]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(int(a.values.size) for a in self.axes)

    @property
    def n_poses(self) -> int:
        return math.prod(self.shape)

    @property
    def chunk_size(self) -> int:
        return int(self.root_attrs["chunk_size"])


class CapacityWriter(ChunkWriter):
    """The work file ``OUT.partial`` of a capacity run (:class:`rpmap.io.workfile.WorkFile`: a
    header, then one checksummed record per chunk); ``finalize`` writes the capacity file from it
    (as ``OUT.tmp``, renamed to OUT) and removes it. Use :func:`create_capacity_work` or
    :func:`resume_capacity_work`."""

    def __init__(self, path: Path, work: WorkFile, layout: _Layout, started: str) -> None:
        super().__init__(path, work, started)
        self._layout = layout
        self.shape = layout.shape
        self.n_poses = layout.n_poses
        self.chunk_size = layout.chunk_size

    def write_chunks(self, chunks: Sequence[CapacityChunk]) -> None:
        """Append the chunks' masks and capacity rows to the work file, one record each.

        Raises
        ------
        OutputFileError
            The work file cannot be written (the chunks of this call are not kept).
        """
        records = []
        for chunk in chunks:
            arrays = {
                "reachable": chunk.reachable,
                "singular": chunk.singular,
                "conditioning": chunk.conditioning,
                **{k: chunk.capacity[k] for k in CAPACITY_ROWS},
            }
            records.append((chunk.index, arrays))
        self._append(records)

    def finalize(self, n_threads: int = 1) -> Path:
        """Write the capacity file as ``OUT.tmp`` from the work file, rename it to OUT, then
        remove the work file (a failure on the way leaves the work file to finish with
        --resume). ``n_threads`` compress the margins (the run's ``-j``; the file is the same
        for any number).

        Raises
        ------
        ResultFileError
            If some chunk is not written yet.
        OutputFileError
            The file cannot be written.
        """
        self._check_complete()
        lay = self._layout
        work = self._work
        tmp = tmp_path(self.path)
        with new_file(tmp) as f, ordered_map(n_threads) as run_all:
            start_result(f, "capacity")
            f.attrs["started"] = self.started
            f.attrs["created"] = self.started
            set_attrs(f, lay.root_attrs, _json_dict)
            write_grid(f, lay.axes)
            add_sign_dimensions(f, lay.sign_strings, lay.sign_matrix.shape[1])
            add_pose_dimension(f, lay.n_poses)
            d = create_dataset(f, "signs/matrix", data=lay.sign_matrix)
            d.attrs["index_rule"] = INDEX_RULE
            attach_dimensions(d, ("sign", "drive"))
            d = f.create_dataset(
                "signs/strings", data=np.array(list(lay.sign_strings), dtype=string_dtype())
            )
            attach_dimensions(d, ("sign",))
            S = len(lay.sign_strings)
            create_capacity_group(f, lay.n_poses, S, lay.margin_attrs)
            copy_capacity_rows(work, f, run_all)
            grid_dims = tuple(a.name for a in lay.axes)
            for name in WORK_DATASETS:
                values = work.read(name, 0, lay.n_poses).reshape(lay.shape)
                dtype = np.float64 if name == "conditioning" else bool
                d = create_dataset(f, f"poses/{name}", data=np.asarray(values, dtype=dtype))
                attach_dimensions(d, grid_dims)
            finish_result(f, long_names=LONG_NAMES)
        return self._publish(tmp)


def create_capacity_work(
    path: str | os.PathLike,
    root_attrs: dict[str, Any],
    axes: Sequence[MapAxis],
    sign_matrix: np.ndarray,
    sign_strings: Sequence[str],
    margin_attrs: dict[str, Any],
) -> CapacityWriter:
    """Start a capacity file: create (overwrite) its work file ``path + ".partial"``.

    ``root_attrs`` must hold ``chunk_size``. The work file (:mod:`rpmap.io.workfile`) appears
    with its whole header (the run's definition) or not at all; the chunks are appended to it.
    """
    path = Path(path)
    layout = _Layout(
        dict(root_attrs), tuple(axes), np.asarray(sign_matrix, dtype=np.int8),
        tuple(sign_strings), dict(margin_attrs),
    )  # fmt: skip
    started = utc_now()
    image = header_image(
        "capacity", _definition(root_attrs, axes, margin_attrs), root_attrs, started, _json_dict
    )
    work = WorkFile.create(
        partial_path(path), image, work_fields(len(layout.sign_strings)), layout.n_poses,
        layout.chunk_size,
    )  # fmt: skip
    return CapacityWriter(path, work, layout, started)


def resume_capacity_work(
    path: str | os.PathLike,
    root_attrs: dict[str, Any],
    axes: Sequence[MapAxis],
    sign_matrix: np.ndarray,
    sign_strings: Sequence[str],
    margin_attrs: dict[str, Any],
) -> CapacityWriter:
    """Reopen the work file of an interrupted capacity run with the same definition (its valid
    chunk records count as done; a torn one is dropped and its chunk computed again).

    Raises
    ------
    ResultFileError
        No work file, a damaged or foreign one, or one started with another robot description,
        grid, load, weights, bounds, threshold or chunk size (one line: run without --resume).
    """
    path = Path(path)
    started = resumable(
        path, "capacity", _definition(root_attrs, axes, margin_attrs),
        "robot, grid, load, weights, bounds, threshold or chunk size",
    )  # fmt: skip
    layout = _Layout(
        dict(root_attrs), tuple(axes), np.asarray(sign_matrix, dtype=np.int8),
        tuple(sign_strings), dict(margin_attrs),
    )  # fmt: skip
    opened = WorkFile.resume(
        partial_path(path), work_fields(len(layout.sign_strings)), layout.n_poses,
        layout.chunk_size,
    )  # fmt: skip
    return CapacityWriter(path, opened, layout, started)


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

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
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
    "estimate_work_bytes",
    "read_capacity",
    "copy_capacity_rows",
    "write_capacity_rows",
]
