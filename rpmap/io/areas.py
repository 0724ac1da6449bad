"""Areas maps (HDF5, format "rpmap-areas", format_version 1) on the base of :mod:`rpmap.io.base`.

Writing is in two stages so that no reader ever accepts an unfinished map:

1. :func:`create_map` makes a *work file* ``OUT.partial`` (:mod:`rpmap.io.workfile`, not HDF5): a
   header (the map's definition, root attr ``complete=False``) written whole or not at all, then
   one checksummed record per chunk, appended as the computation delivers them
   (:meth:`MapWriter.write_chunks`) — nothing written is ever rewritten, so a failed write (a full
   disk, ``ulimit -f``) or a kill at any moment leaves a file that :func:`resume_map` continues
   (records torn or damaged are dropped and their chunks computed again).
2. :meth:`MapWriter.finalize` labels the areas, computes the summary (streaming the work file in
   slabs of whole hyperplanes along the first grid axis, :data:`SLAB_POSES`, so memory does not
   grow with the grid), writes the final layout into ``OUT.tmp``, renames it to ``OUT`` (atomic
   on one file system, ``os.replace``) and deletes the work file. The final file depends only on
   the per-pose results, so a resumed run gives the same datasets and attributes as an
   uninterrupted one (apart from ``started``, ``finished`` and ``command``).

Final layout (P = prod(shape) poses in C order, S = 2**n sign vectors, B = ceil(S/8)):

- root attrs (those of every result, :mod:`rpmap.io.base`: format, format_version,
  rpmap_version, robot_name, robot_path, robot_yaml, command, started, finished, complete) and
  engine, solver, tolerances (JSON), T_min (n,), T_max (n,), max_force_ratio,
  singular_threshold, n, m, n_signs, chunk_size, axes, capacity (JSON, or ""), kernels
  ("compiled" or "numpy": which code computed the results; maps made before it was stored
  lack it), fixed_signs (n,) int8 (+1 / -1 where a drive's sign is fixed, a cable's +1; 0 where it is free: sign
  vectors disagreeing with it are never good; maps written before it was stored: all free).
- /grid/<axis>: values in file units, attrs unit ("m"|"deg"), wraps.
- /poses/reachable, /poses/singular (*shape) bool; /poses/conditioning (*shape) float64, unit "1".
- /signs/matrix (S, n) int8, attr index_rule; /signs/strings (S,) bytes.
- /result/good, /result/undecided (P, B) uint8: ``np.packbits(bits, axis=-1, bitorder="little")``;
  /result/chunk_done (n_chunks,) bool.
- /areas/labels (K, *shape) int32 gzip (shuffled; one HDF5 chunk per sign vector and slab),
  /areas/sign_index (K,), /areas/table/{sign_index, area_id, size, share} (one row per area;
  share of tested poses).
- /capacity (``rpmap areas --capacity``): the group of :mod:`rpmap.io.capacity`.
- /summary/coverage, n_areas, undecided, rank, good_count, largest_share (S,); attributes
  n_tested, n_reachable, n_singular (pose counts).

Every dataset has a ``unit`` (pose counts "poses", the grid m/deg, everything else "1"), and the
netCDF model of :mod:`rpmap.io.base` (``units``, ``long_name``, ``Conventions``; not in older
files): root coordinate variables ``/<axis>`` (file units), ``/sign`` (S,) strings, ``/drive``
(n,) 1…n; root dimensions ``/pose`` (P) and ``/sign_byte`` (B); ``/result/chunk``,
``/areas/labelled_sign`` (K), ``/areas/table/area``. Dimensions: poses/* (*grid), signs/matrix
(sign, drive), signs/strings and summary/* (sign), result/good|undecided (pose, sign_byte),
result/chunk_done (chunk), areas/labels (labelled_sign, *grid; CF ``coordinates`` sign_index),
areas/sign_index (labelled_sign), areas/table/* (area), capacity/margin (pose, sign),
capacity/best_* (pose). The work file has the same dimensions (work/* along pose).
"""

from __future__ import annotations

import io
import json
import math
import os
import sys
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from rpmap._malloc import release_freed_memory
from rpmap._version import __version__
from rpmap.areas import AreaStitcher, label_packed, label_shuffled, rank_signs
from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis, count_chunks, grid_shape
from rpmap.io.base import (
    CONVENTIONS,
    KINDS,
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    XarrayVariable,
    add_dimension,
    add_pose_dimension,
    add_sign_dimensions,
    attach_dimensions,
    attr_text,
    check_xarray_size,
    create_dataset,
    damaged,
    label_datasets,
    memory_path,
    new_file,
    open_result,
    open_stored,
    ordered_map,
    partial_path,
    plain_attrs,
    read_grid,
    require_xarray,
    string_dtype,
    tmp_path,
    utc_now,
    variable_attrs,
    write_deflated,
    write_grid,
)
from rpmap.io.capacity import (
    CAPACITY_ROWS,
    capacity_fields,
    copy_capacity_rows,
    create_capacity_group,
)
from rpmap.io.capacity import LONG_NAMES as CAPACITY_LONG_NAMES
from rpmap.io.workfile import (
    ChunkWriter,
    Field,
    WorkFile,
    estimate_bytes,
    header_file,
    work_to_resume,
)
from rpmap.outputfile import atomic_output
from rpmap.signs import INDEX_RULE, sign_matrix, sign_string

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

# rpmap.areas_kernels (numba) is imported where used: numba takes a while to import.

FORMAT = KINDS["areas"].format
FORMAT_VERSION = KINDS["areas"].version
# gzip level of /areas/labels (shuffled int32; level 2 is about twice as fast as 4, files barely
# larger: areas compress very well)
LABELS_COMPRESSION_LEVEL = 2
# Attributes that may differ between a resumed and an uninterrupted run of the same map.
VOLATILE_ATTRS = frozenset({"started", "finished", "command"})


def _sign_tables(n: int) -> tuple[np.ndarray, np.ndarray]:
    matrix = np.asarray(sign_matrix(n), dtype=np.int8)
    strings = np.array([sign_string(k, n) for k in range(2**n)], dtype=f"S{n}")
    return matrix, strings


@dataclass(frozen=True)
class MapHeader:
    """Everything that defines a map (and must match for --resume).

    Attributes
    ----------
    axes
        Grid axes (SI values) in pose-column order.
    T_min, T_max
        Shape (n,): drive bounds (N or N·m); T_max may be inf.
    tolerances
        Engine tolerances, stored as JSON text.
    """

    robot_name: str
    robot_path: str
    robot_yaml: str
    engine: str
    solver: str
    tolerances: dict[str, Any]
    T_min: np.ndarray
    T_max: np.ndarray
    max_force_ratio: float
    singular_threshold: float
    n: int
    m: int
    chunk_size: int
    axes: tuple[MapAxis, ...]
    command: str = ""
    rpmap_version: str = field(default="")
    capacity: dict[str, Any] | None = None  # JSON-able attrs of /capacity/margin, when mapped
    #: Which code computed the results: "compiled" (numba kernels), "numpy" (--numpy, the
    #: reference code) or "custom" (a caller's evaluate function); their conditioning differs in
    #: the last bits, so a resume never mixes them.
    kernels: str = "compiled"
    fixed_signs: np.ndarray | None = None  # (n,) int8: +1 / -1 fixed, 0 free; None: all free

    @property
    def shape(self) -> tuple[int, ...]:
        return grid_shape(self.axes)

    @property
    def n_poses(self) -> int:
        return math.prod(self.shape)

    @property
    def n_signs(self) -> int:
        return 2**self.n

    @property
    def n_bytes(self) -> int:
        return -(-self.n_signs // 8)

    @property
    def n_chunks(self) -> int:
        return count_chunks(self.n_poses, self.chunk_size)


#: Bytes of a map file before any pose: HDF5 metadata (dimension scales included), the root
#: attributes (robot file text, command) and the small datasets, each chunked for its checksum
#: (measured on the shipped robots: 88-112 kB).
MAP_FILE_OVERHEAD_BYTES = 92_000


def estimate_output_bytes(shape: Sequence[int], n: int) -> int:
    """Expected size of a map file in bytes (within x1.5 of the written file on the shipped
    robots, tests/test_estimates.py).

    Per pose: ``poses/conditioning`` (8 B) and ``reachable``/``singular`` (1 B each), stored
    uncompressed; the gzip'ed good bits (~8 % of their ceil(2**n / 8) bytes); the gzip'ed area
    labels (~0.05 B per pose and labelled sign vector, a quarter of the 2**n, at least 4).
    Per sign vector: the summary and area-table rows (~64 B). Plus
    :data:`MAP_FILE_OVERHEAD_BYTES`.
    """
    n_poses = math.prod(shape)
    n_signs = 2**n
    packed = -(-n_signs // 8)
    labelled = min(n_signs, max(4, n_signs // 4))
    per_pose = 10 + 0.08 * packed + 0.05 * labelled
    return int(MAP_FILE_OVERHEAD_BYTES + n_poses * per_pose + 64 * n_signs)


def _root_attrs(header: MapHeader) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "rpmap_version": header.rpmap_version or __version__,
        "robot_name": header.robot_name,
        "robot_path": header.robot_path,
        "robot_yaml": header.robot_yaml,
        "command": header.command,
        "engine": header.engine,
        "solver": header.solver,
        "tolerances": json.dumps(header.tolerances, sort_keys=True),
        "T_min": np.asarray(header.T_min, dtype=float),
        "T_max": np.asarray(header.T_max, dtype=float),
        "max_force_ratio": float(header.max_force_ratio),
        "singular_threshold": float(header.singular_threshold),
        "n": int(header.n),
        "m": int(header.m),
        "n_signs": int(header.n_signs),
        "chunk_size": int(header.chunk_size),
        "axes": np.array([a.name for a in header.axes], dtype=string_dtype()),
        "capacity": json.dumps(header.capacity, sort_keys=True) if header.capacity else "",
        "kernels": header.kernels,
        "fixed_signs": _fixed_signs(header),
    }


def _fixed_signs(header: MapHeader) -> np.ndarray:
    """(n,) int8: the header's fixed drive signs, zeros (all free) when not given."""
    if header.fixed_signs is None:
        return np.zeros(int(header.n), dtype=np.int8)
    return np.asarray(header.fixed_signs, dtype=np.int8)


@dataclass(frozen=True)
class ChunkResult:
    """Results of one chunk of poses.

    Attributes
    ----------
    index
        Chunk index; poses [index*chunk_size, index*chunk_size + len) of the flat grid.
    reachable, singular
        Shape (len,) bool.
    conditioning
        Shape (len,) float: σ_min/σ_max of J⁺ (0 where unreachable).
    good, undecided
        Shape (len, ceil(S/8)) uint8, packed with ``bitorder="little"``; 0 at masked poses.
    """

    index: int
    reachable: np.ndarray
    conditioning: np.ndarray
    singular: np.ndarray
    good: np.ndarray
    undecided: np.ndarray
    capacity: dict[str, np.ndarray] | None = None  # rpmap.capacity.capacity_for_chunk output


def work_fields(header: MapHeader) -> tuple[Field, ...]:
    """The per-pose arrays of a map's chunk records (:mod:`rpmap.io.workfile`)."""
    return _work_fields(header.n, header.capacity is not None)


def estimate_work_bytes(
    shape: Sequence[int], n: int, chunk_size: int, capacity: bool = False
) -> int:
    """Size of a map's work file ``OUT.partial`` once every chunk is written (it exists beside
    the final file while that is written): per pose 10 bytes and the uncompressed good and
    undecided bits (2 ceil(2**n / 8)), with ``capacity`` the margins (4 * 2**n + 8)."""
    return estimate_bytes(_work_fields(n, capacity), math.prod(shape), chunk_size)


def _work_fields(n: int, capacity: bool) -> tuple[Field, ...]:
    S = 2**n
    B = -(-S // 8)
    fields = [
        Field("reachable", "|b1"),
        Field("conditioning", "<f8"),
        Field("singular", "|b1"),
        Field("good", "|u1", (B,)),
        Field("undecided", "|u1", (B,)),
    ]
    if capacity:
        fields += capacity_fields(S)
    return tuple(fields)


class MapWriter(ChunkWriter):
    """An open work file ``OUT.partial`` (:class:`rpmap.io.workfile.WorkFile`); use
    :func:`create_map` or :func:`resume_map`."""

    def __init__(self, out_path: Path, header: MapHeader, work: WorkFile, started: str) -> None:
        super().__init__(out_path, work, started)
        self.header = header

    @property
    def out_path(self) -> Path:
        """The final file OUT (:attr:`path`)."""
        return self.path

    def write_chunk(self, chunk: ChunkResult) -> None:
        """Write one chunk's results (one record appended to the work file)."""
        self.write_chunks([chunk])

    def write_chunks(self, chunks: Sequence[ChunkResult]) -> None:
        """Append the chunks' results to the work file, one checksummed record each; they
        count as done once written whole (:meth:`rpmap.io.workfile.WorkFile.append`).

        Raises
        ------
        ResultFileError
            A chunk's results have the wrong shape.
        OutputFileError
            The work file cannot be written (a full disk, a file-size limit): the chunks of
            this call are not kept, those before are; ``--resume`` continues.
        """
        h = self.header
        records = []
        for chunk in sorted(chunks, key=lambda c: c.index):
            start = chunk.index * h.chunk_size
            count = min(start + h.chunk_size, h.n_poses) - start
            if chunk.good.shape != (count, h.n_bytes) or chunk.undecided.shape != (
                count,
                h.n_bytes,
            ):
                raise ResultFileError(
                    f"chunk {chunk.index}: result shape {chunk.good.shape}, "
                    f"expected {(count, h.n_bytes)}"
                )
            arrays = {
                "reachable": chunk.reachable,
                "conditioning": chunk.conditioning,
                "singular": chunk.singular,
                "good": chunk.good,
                "undecided": chunk.undecided,
            }
            if h.capacity is not None:
                if chunk.capacity is None:
                    raise ResultFileError(f"chunk {chunk.index}: no capacity margins")
                arrays.update({k: chunk.capacity[k] for k in CAPACITY_ROWS})
            records.append((chunk.index, arrays))
        self._append(records)

    def finalize(self, n_threads: int = 1) -> Path:
        """Label areas, write the summary and the final file ``OUT``; remove the work file.

        The work file is streamed in slabs of whole hyperplanes along the first grid axis
        (:func:`slab_rows`), so memory does not grow with the grid: one pass copies the per-pose
        datasets and the bit tables and counts bits; the areas of each sign vector are labelled
        slab by slab and joined across slab boundaries (:class:`rpmap.areas.AreaStitcher`), then
        labelled again and written with their final numbering (when the grid is one slab, the
        first labelling is final and written at once). Mirror sign vectors (s and −s with equal
        good poses) share the labels of the first of the two.

        Parameters
        ----------
        n_threads
            Threads labelling and compressing sign vectors at once (the file is the same for
            any number).

        Raises
        ------
        ResultFileError
            If some chunk is not written yet.
        """
        from rpmap.areas_kernels import count_sizes, map_labels

        release_freed_memory()  # what the map's tasks freed, before the slabs need memory
        self._check_complete()
        h = self.header
        src = self._work
        shape = h.shape
        S, B, P = h.n_signs, h.n_bytes, h.n_poses
        wraps = tuple(a.wraps for a in h.axes)
        plane = P // shape[0]  # poses per hyperplane of the first axis
        rows = slab_rows(shape, B)
        slabs = [(r, min(r + rows, shape[0])) for r in range(0, shape[0], rows)]
        matrix, strings = _sign_tables(h.n)
        bits_layout = _bits_layout((P, B))

        tmp = tmp_path(self.out_path)
        cache = 4 * bits_layout["chunks"][0] * B if bits_layout else 2**20
        # a failed write: OUT.tmp is removed, the work file stays, to finalize again (--resume)
        with new_file(tmp, rdcc_nbytes=cache, rdcc_w0=1.0) as out, ordered_map(
            n_threads
        ) as run_all:
            for key, value in _root_attrs(h).items():
                out.attrs[key] = value
            out.attrs["started"] = self.started
            out.attrs["complete"] = False
            write_grid(out, h.axes)
            _add_map_dimensions(out, h)
            if h.capacity is not None:
                create_capacity_group(out, P, S, h.capacity)
                copy_capacity_rows(src, out, run_all)
            grid_dims = tuple(a.name for a in h.axes)
            poses = out.create_group("poses")
            reachable_ds = create_dataset(poses, "reachable", shape=shape, dtype=bool)
            conditioning_ds = create_dataset(poses, "conditioning", shape=shape, dtype=np.float64)
            conditioning_ds.attrs["unit"] = "1"
            singular_ds = create_dataset(poses, "singular", shape=shape, dtype=bool)
            for d in (reachable_ds, conditioning_ds, singular_ds):
                attach_dimensions(d, grid_dims)
            signs = out.create_group("signs")
            d = create_dataset(signs, "matrix", data=matrix)
            d.attrs["index_rule"] = "row k: " + INDEX_RULE
            attach_dimensions(d, ("sign", "drive"))
            attach_dimensions(create_dataset(signs, "strings", data=strings), ("sign",))
            res = out.create_group("result")
            good_ds = res.create_dataset("good", shape=(P, B), dtype=np.uint8, **bits_layout)
            undecided_ds = res.create_dataset(
                "undecided", shape=(P, B), dtype=np.uint8, **bits_layout
            )
            _add_result_dimensions(res, h.n_chunks, good_ds, undecided_ds)
            done = create_dataset(res, "chunk_done", data=src.done.copy())
            attach_dimensions(done, ("chunk",))

            # one pass over the work file: copy, count bits and tested poses, compare mirrors
            good_count = np.zeros(S, dtype=np.int64)
            undecided_count = np.zeros(S, dtype=np.int64)
            mirror_differs = np.zeros(S, dtype=bool)
            n_tested = n_reachable = n_singular = 0
            good_slab = None
            for r0, r1 in slabs:
                a, b = r0 * plane, r1 * plane
                slab_shape = (r1 - r0, *shape[1:])
                reachable = np.asarray(src.read("reachable", a, b), dtype=bool)
                singular = np.asarray(src.read("singular", a, b), dtype=bool)
                n_tested += int(np.count_nonzero(reachable & ~singular))
                n_reachable += int(np.count_nonzero(reachable))
                n_singular += int(np.count_nonzero(singular))
                reachable_ds[r0:r1] = reachable.reshape(slab_shape)
                singular_ds[r0:r1] = singular.reshape(slab_shape)
                conditioning_ds[r0:r1] = np.asarray(
                    src.read("conditioning", a, b), dtype=np.float64
                ).reshape(slab_shape)
                del reachable, singular
                undecided_slab = src.read("undecided", a, b)
                undecided_count += _bit_counts(undecided_slab, S)
                _write_bits(undecided_ds, a, undecided_slab, run_all)
                del undecided_slab
                good_slab = src.read("good", a, b)
                good_count += _bit_counts(good_slab, S)
                mirror_differs |= _mirror_differences(good_slab, S)
                _write_bits(good_ds, a, good_slab, run_all)
                if len(slabs) > 1:
                    good_slab = None
                    release_freed_memory()

            with_good = np.flatnonzero(good_count > 0)
            K = int(with_good.size)
            # sign vectors to label; the others are mirrors (-s of an earlier s, same good poses)
            copy_of = {
                int(k): S - 1 - int(k)
                for k in with_good
                if S - 1 - int(k) < int(k)
                and good_count[S - 1 - int(k)] > 0
                and not mirror_differs[int(k)]
            }
            to_label = [int(k) for k in with_good if int(k) not in copy_of]
            rows_of: dict[int, list[int]] = {}
            for row, sign in enumerate(with_good):
                rows_of.setdefault(copy_of.get(int(sign), int(sign)), []).append(row)

            areas = out.create_group("areas")
            chunk = (1, rows, *shape[1:])
            labels_ds = areas.create_dataset(
                "labels",
                shape=(K, *shape),
                dtype=np.int32,
                chunks=chunk if K else None,
                compression="gzip" if K else None,
                compression_opts=LABELS_COMPRESSION_LEVEL if K else None,
                shuffle=bool(K),
            )
            labels_ds.attrs["unit"] = "1"
            labels_ds.attrs["coordinates"] = "sign_index"  # CF: the sign index of each row
            add_dimension(areas, "labelled_sign", K, "sign vectors with a good pose")
            attach_dimensions(labels_ds, ("labelled_sign", *grid_dims))
            d = create_dataset(areas, "sign_index", data=with_good.astype(np.int64))
            attach_dimensions(d, ("labelled_sign",))

            def write_labels(k: int, r0: int, blob: bytes) -> None:
                for row in rows_of[k]:
                    labels_ds.id.write_direct_chunk((row, r0) + (0,) * (len(shape) - 1), blob)

            found: dict[int, tuple[int, np.ndarray]] = {}  # sign -> (n_areas, sizes)
            chunk_poses = rows * plane
            if len(slabs) == 1:
                assert good_slab is not None  # one slab: kept from the first pass
                column_of, columns = _sign_columns(good_slab, to_label)
                good_slab = None

                def label_whole(k: int) -> tuple[int, np.ndarray, bytes]:
                    packed = columns[column_of[k // 8]].reshape(-1, 1)
                    count, sizes, shuffled = label_shuffled(packed, k % 8, shape, wraps, P)
                    return count, sizes, zlib.compress(shuffled.data, LABELS_COMPRESSION_LEVEL)

                for k, (count, sizes, blob) in zip(
                    to_label, run_all(label_whole, to_label), strict=True
                ):
                    found[k] = (count, sizes)
                    write_labels(k, 0, blob)
            else:
                slab_wraps = (False, *wraps[1:])
                group = max(1, STITCH_BYTES // (8 * plane))
                for g0 in range(0, len(to_label), group):
                    members = to_label[g0 : g0 + group]
                    stitchers = {k: AreaStitcher(wraps[0], shape[0]) for k in members}
                    for r0, r1 in slabs:  # first labelling: join across slab boundaries
                        column_of, columns = _sign_columns(
                            src.read("good", r0 * plane, r1 * plane), members
                        )
                        slab_shape = (r1 - r0, *shape[1:])

                        def label_slab(
                            k, column_of=column_of, columns=columns, slab_shape=slab_shape
                        ):
                            packed = columns[column_of[k // 8]].reshape(-1, 1)
                            labels, count = label_packed(packed, k % 8, slab_shape, slab_wraps)
                            sizes = count_sizes(labels, count)
                            return count, sizes, labels[:plane].copy(), labels[-plane:].copy()

                        for k, part in zip(members, run_all(label_slab, members), strict=True):
                            stitchers[k].add(*part)
                        release_freed_memory()
                    final = {k: stitchers[k].finish() for k in members}
                    for k in members:
                        found[k] = final[k][1:]
                    for j, (r0, r1) in enumerate(slabs):  # again, with the final numbering
                        column_of, columns = _sign_columns(
                            src.read("good", r0 * plane, r1 * plane), members
                        )
                        slab_shape = (r1 - r0, *shape[1:])

                        def relabel_slab(
                            k,
                            column_of=column_of,
                            columns=columns,
                            slab_shape=slab_shape,
                            j=j,
                            final=final,
                            stitchers=stitchers,
                        ):
                            packed = columns[column_of[k // 8]].reshape(-1, 1)
                            labels, _ = label_packed(packed, k % 8, slab_shape, slab_wraps)
                            map_labels(labels, final[k][0], stitchers[k].offsets[j])
                            return _deflate_labels(labels, final[k][1], chunk_poses)[1]

                        for k, blob in zip(members, run_all(relabel_slab, members), strict=True):
                            write_labels(k, r0, blob)
                        release_freed_memory()
                    del stitchers, final
            good_slab = None

            n_areas = np.zeros(S, dtype=np.int64)
            largest = np.zeros(S, dtype=np.int64)
            table_sign, table_id, table_size, table_share = [], [], [], []
            for sign in with_good:
                k = int(sign)
                count, sizes = found[copy_of.get(k, k)]
                n_areas[k] = count
                largest[k] = int(sizes.max()) if count else 0
                table_sign.append(np.full(count, k, dtype=np.int64))
                table_id.append(np.arange(1, count + 1, dtype=np.int64))
                table_size.append(sizes)
                table_share.append(sizes / n_tested if n_tested else np.zeros(count))
            table = areas.create_group("table")

            def _cat(parts, dtype):
                return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

            table_columns = {
                "sign_index": _cat(table_sign, np.int64),
                "area_id": _cat(table_id, np.int64),
                "size": _cat(table_size, np.int64),
                "share": _cat(table_share, np.float64),
            }
            add_dimension(table, "area", table_columns["size"].size, "area (one row per area)")
            for name, column in table_columns.items():
                attach_dimensions(create_dataset(table, name, data=column), ("area",))
            table["share"].attrs["unit"] = "1"

            coverage = good_count / n_tested if n_tested else np.zeros(S)
            summ = out.create_group("summary")
            d = create_dataset(summ, "coverage", data=coverage)
            d.attrs["unit"] = "1"
            create_dataset(summ, "n_areas", data=n_areas)
            create_dataset(summ, "undecided", data=undecided_count)
            create_dataset(summ, "rank", data=rank_signs(coverage))
            create_dataset(summ, "good_count", data=good_count)
            d = create_dataset(
                summ, "largest_share", data=largest / n_tested if n_tested else np.zeros(S)
            )
            d.attrs["unit"] = "1"
            for d in summ.values():
                attach_dimensions(d, ("sign",))
            summ.attrs["n_tested"] = n_tested
            summ.attrs["n_reachable"] = n_reachable
            summ.attrs["n_singular"] = n_singular
            label_datasets(out, _POSE_COUNTS, LONG_NAMES)
            out.attrs["finished"] = utc_now()
            out.attrs["complete"] = True
        return self._publish(tmp)


# Finalize streams the work file in slabs of whole hyperplanes along the first grid axis, of at
# most SLAB_POSES poses and SLAB_BYTES bytes of packed bits per table (at least one hyperplane):
# its memory is bounded by the slab, not the grid. A grid of one slab is labelled in one pass.
SLAB_POSES = 2**20
SLAB_BYTES = 2**25
# Bytes of slab-boundary labels held at once (two hyperplanes per sign vector being joined).
STITCH_BYTES = 2**26
# Final-file /result/good and /result/undecided: gzip level and rows per HDF5 chunk (≤ 2 MiB).
BITS_COMPRESSION_LEVEL = 1
BITS_CHUNK_ROWS = 65536
BITS_CHUNK_BYTES = 2**21


def slab_rows(shape: Sequence[int], n_bytes: int) -> int:
    """Hyperplanes of the first axis per finalize slab (≥ 1): SLAB_POSES, SLAB_BYTES allowing."""
    plane = math.prod(shape[1:])
    poses = max(1, min(SLAB_POSES, SLAB_BYTES // max(1, n_bytes)))
    return max(1, min(int(shape[0]), poses // max(1, plane)))


def _deflate_labels(labels: np.ndarray, n_areas: int, chunk_poses: int) -> tuple[np.ndarray, bytes]:
    """Area sizes (n_areas,) of flat labels, and their /areas/labels chunk as stored: int32
    padded with 0 to ``chunk_poses``, shuffled, gzip (the dataset's filters, applied here)."""
    from rpmap.areas_kernels import sizes_and_shuffle

    sizes, shuffled = sizes_and_shuffle(labels, n_areas, chunk_poses)
    return sizes, zlib.compress(shuffled, LABELS_COMPRESSION_LEVEL)


def _sign_columns(packed: np.ndarray, signs: Sequence[int]) -> tuple[dict[int, int], np.ndarray]:
    """The byte columns of ``packed`` (P, B) holding the bits of ``signs``, each contiguous:
    ({byte: row of columns}, columns (n_bytes, P) uint8); sign k is bit k % 8 of its row."""
    from rpmap.areas_kernels import byte_columns

    needed = sorted({int(k) // 8 for k in signs})
    columns = byte_columns(packed, np.asarray(needed, dtype=np.int64))
    return {byte: row for row, byte in enumerate(needed)}, columns


def _write_bits(ds, start: int, packed: np.ndarray, run_all) -> None:
    """Write rows [start, start + len(packed)) of a final bit table (P, B): its gzip chunks
    compressed by ``run_all`` (threads), all-zero chunks left unwritten (fill value 0)."""
    write_deflated(ds, start, packed, run_all, BITS_COMPRESSION_LEVEL, skip_zero=True)


def _bits_layout(shape: tuple[int, int]) -> dict[str, Any]:
    """h5py dataset options for the packed bit tables (P, B) of the final file (gzip)."""
    P, B = shape
    if P == 0:
        return {}
    rows = max(1, min(P, BITS_CHUNK_ROWS, BITS_CHUNK_BYTES // max(1, B)))
    return {
        "chunks": (rows, B),
        "compression": "gzip",
        "compression_opts": BITS_COMPRESSION_LEVEL,
    }


def _as_words(packed: np.ndarray) -> np.ndarray | None:
    """Packed rows (P, B) as little-endian uint64 words (P, B/8), or None when B % 8 != 0."""
    if packed.shape[1] % 8 or sys.byteorder != "little":
        return None
    return np.ascontiguousarray(packed, dtype=np.uint8).view(np.uint64)


def _bit_counts(packed: np.ndarray, S: int) -> np.ndarray:
    """Shape (S,) int64: number of rows with bit k set, for packed rows (P, ceil(S/8))."""
    from rpmap.areas_kernels import bit_counts_bytes, bit_counts_words

    packed = np.ascontiguousarray(packed, dtype=np.uint8)
    if not packed.any():  # the undecided table of an exact engine
        return np.zeros(S, dtype=np.int64)
    words = _as_words(packed)
    counts = bit_counts_bytes(packed) if words is None else bit_counts_words(words)
    return counts[:S]


def _mirror_differences(packed: np.ndarray, S: int) -> np.ndarray:
    """Shape (S,) bool: bit column k of ``packed`` differs from bit column S-1-k in some row."""
    from rpmap.areas_kernels import mirror_differences_bytes, mirror_differences_words

    packed = np.ascontiguousarray(packed, dtype=np.uint8)
    words = _as_words(packed)
    if words is None or 64 * words.shape[1] != S:
        return mirror_differences_bytes(packed, S)
    acc = mirror_differences_words(words)
    return np.unpackbits(acc.view(np.uint8), bitorder="little").astype(bool)


# Datasets counted in poses; every other dataset without a unit is dimensionless ("1").
_POSE_COUNTS = {
    name: "poses" for name in ("areas/table/size", "summary/good_count", "summary/undecided")
}
#: ``long_name`` of every dataset of a map (grid axes: "grid axis <name>").
LONG_NAMES = {
    "pose": "pose index of the grid flattened in C order",
    "sign_byte": "byte of packed sign-vector bits (bit k % 8 of byte k // 8, bitorder little)",
    "poses/reachable": "the legs close at the pose",
    "poses/singular": "reachable, conditioning below the singularity threshold",
    "poses/conditioning": "conditioning of the Jacobian (sigma_min / sigma_max)",
    "signs/matrix": "sign vector of the drive forces (+1 or -1 per drive)",
    "signs/strings": "sign vector as a string of + and -",
    "result/good": "packed bits: the sign vector is good at the pose",
    "result/undecided": "packed bits: the test of the sign vector was undecided",
    "result/chunk": "chunk of poses computed together",
    "result/chunk_done": "the chunk of poses is computed",
    "areas/labelled_sign": "sign vectors with a good pose",
    "areas/labels": "connected area id of the sign vector (0 outside every area)",
    "areas/sign_index": "sign index of the labels",
    "areas/table/area": "area (one row per area)",
    "areas/table/sign_index": "sign index of the area",
    "areas/table/area_id": "area id (label) within its sign vector",
    "areas/table/size": "number of poses in the area",
    "areas/table/share": "share of the tested poses in the area",
    "summary/coverage": "share of the tested poses where the sign vector is good",
    "summary/n_areas": "number of connected areas of the sign vector",
    "summary/undecided": "number of poses where the test of the sign vector was undecided",
    "summary/rank": "rank of the sign vector by coverage (0 = largest)",
    "summary/good_count": "number of poses where the sign vector is good",
    "summary/largest_share": "share of the tested poses in the largest area of the sign vector",
    **{k: v for k, v in CAPACITY_LONG_NAMES.items() if k.startswith("capacity/")},
}


def _add_map_dimensions(f: h5py.File, header: MapHeader) -> None:
    """The root dimensions of a map beside the grid axes: sign, drive, pose, sign_byte."""
    _, strings = _sign_tables(header.n)
    add_sign_dimensions(f, [s.decode("ascii") for s in strings], header.n)
    add_pose_dimension(f, header.n_poses)
    add_dimension(f, "sign_byte", header.n_bytes, LONG_NAMES["sign_byte"])


def _add_result_dimensions(res: h5py.Group, n_chunks: int, good, undecided) -> None:
    """/result/chunk, and the bit tables attached to (pose, sign_byte)."""
    add_dimension(res, "chunk", n_chunks, LONG_NAMES["result/chunk"])
    attach_dimensions(good, ("pose", "sign_byte"))
    attach_dimensions(undecided, ("pose", "sign_byte"))


def create_map(out_path: str | os.PathLike, header: MapHeader) -> MapWriter:
    """Start a new map: create (overwrite) the work file ``OUT.partial``.

    The work file (:class:`rpmap.io.workfile.WorkFile`) appears only with its whole header: it
    is written as ``OUT.partial.tmp`` and renamed (atomic); the chunks are then appended to it as
    checksummed records — a failed write or an interrupt at any moment leaves either no work file
    (a previous one as it was) or one that ``--resume`` continues.

    Parameters
    ----------
    out_path
        The final map file ``OUT``; it is written only by :meth:`MapWriter.finalize`.
    """
    out_path = Path(out_path)
    started = utc_now()
    image = _work_header_image(header, started)
    work = WorkFile.create(
        partial_path(out_path), image, work_fields(header), header.n_poses, header.chunk_size
    )
    return MapWriter(out_path, header, work, started)


def _work_header_image(header: MapHeader, started: str) -> bytes:
    """The header of a work file: an HDF5 image (built in memory) of the map's root attrs and
    grid, ``complete`` False."""
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        for key, value in _root_attrs(header).items():
            f.attrs[key] = value
        f.attrs["started"] = started
        f.attrs["finished"] = ""
        f.attrs["complete"] = False
        write_grid(f, header.axes)
    return image.getvalue()


def _read_work_header(work: Path) -> tuple[MapHeader, str]:
    """The definition and the start time stored in the work file ``work``.

    Raises
    ------
    ResultFileError
        The work file is damaged, foreign, or of another kind or format version (one line).
    """
    with header_file(work, FORMAT, FORMAT_VERSION) as f:
        return _header_from_attrs(f, str(work)), attr_text(f.attrs["started"])


def _header_from_attrs(f, where: str) -> MapHeader:
    a = f.attrs
    try:
        return MapHeader(
            robot_name=attr_text(a["robot_name"]),
            robot_path=attr_text(a["robot_path"]),
            robot_yaml=attr_text(a["robot_yaml"]),
            engine=attr_text(a["engine"]),
            solver=attr_text(a["solver"]),
            tolerances=json.loads(attr_text(a["tolerances"])),
            T_min=np.asarray(a["T_min"], dtype=float),
            T_max=np.asarray(a["T_max"], dtype=float),
            max_force_ratio=float(a["max_force_ratio"]),
            singular_threshold=float(a["singular_threshold"]),
            n=int(a["n"]),
            m=int(a["m"]),
            chunk_size=int(a["chunk_size"]),
            axes=read_grid(f, where),
            command=attr_text(a["command"]),
            rpmap_version=attr_text(a["rpmap_version"]),
            capacity=json.loads(attr_text(a["capacity"]))
            if attr_text(a.get("capacity", ""))
            else None,
            # work files of an rpmap that did not store it: unknown, never resumed by either
            kernels=attr_text(a.get("kernels", "unknown")),
            fixed_signs=np.asarray(a["fixed_signs"], dtype=np.int8)
            if "fixed_signs" in a
            else None,
        )
    except (KeyError, ValueError, TypeError) as e:
        raise ResultFileError(f"{where}: damaged or foreign map file ({e})") from e


def _header_differences(a: MapHeader, b: MapHeader) -> list[str]:
    diffs = []
    for key in ("robot_yaml", "engine", "solver", "n", "m", "chunk_size"):
        if getattr(a, key) != getattr(b, key):
            diffs.append(key)
    if a.kernels != b.kernels:
        diffs.append(f"code ({a.kernels} kernels, now {b.kernels}; --numpy)")
    if json.dumps(a.tolerances, sort_keys=True) != json.dumps(b.tolerances, sort_keys=True):
        diffs.append("tolerances")
    if json.dumps(a.capacity, sort_keys=True) != json.dumps(b.capacity, sort_keys=True):
        diffs.append("capacity (--load, --weights)")
    for key in ("T_min", "T_max"):
        x, y = np.asarray(getattr(a, key)), np.asarray(getattr(b, key))
        if x.shape != y.shape or not np.array_equal(x, y):
            diffs.append(key)
    for key in ("max_force_ratio", "singular_threshold"):
        if float(getattr(a, key)) != float(getattr(b, key)):
            diffs.append(key)
    if not same_axes(a.axes, b.axes):
        diffs.append("grid")
    return diffs


def same_axes(a: Sequence[MapAxis], b: Sequence[MapAxis]) -> bool:
    """True when two grids have the same axis names, units, wrap flags and values (file units)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if (x.name, x.angular, x.wraps) != (y.name, y.angular, y.wraps):
            return False
        if x.values.shape != y.values.shape or not np.allclose(
            x.file_values, y.file_values, rtol=0.0, atol=1e-12
        ):
            return False
    return True


def peek_work_file(out_path: str | os.PathLike) -> MapHeader | None:
    """The definition stored in ``OUT.partial``, or None when there is no readable work file."""
    work = partial_path(out_path)
    if not work.exists():
        return None
    try:
        return _read_work_header(work)[0]
    except ResultFileError:
        return None


def resume_map(out_path: str | os.PathLike, header: MapHeader) -> MapWriter:
    """Reopen the work file ``OUT.partial`` of an interrupted run with the same definition.

    Its valid chunk records count as done; a record torn by a failed write or a kill is dropped
    (:meth:`rpmap.io.workfile.WorkFile.resume`), and its chunk is computed again.

    Raises
    ------
    ResultFileError
        If there is no work file, it is damaged or foreign, or it was made for another robot
        description, grid, engine, solver, tolerances, bounds, threshold or chunk size (one
        line: run without --resume).
    """
    out_path = Path(out_path)
    work = work_to_resume(out_path)
    stored, started = _read_work_header(work)
    diffs = _header_differences(stored, header)
    if diffs:
        raise ResultFileError(
            f"{work}: was started with a different {', '.join(diffs)}; "
            "run without --resume to start again"
        )
    opened = WorkFile.resume(work, work_fields(header), header.n_poses, header.chunk_size)
    # the caller's header (not the one read back): its grid values are the exact ones
    return MapWriter(out_path, header, opened, started)


@dataclass
class MapFile:
    """A complete map read from disk (see the module docstring for the layout).

    Attributes
    ----------
    axes
        Tuple of (name, values in file units (num,), unit).
    shape
        Grid shape.
    reachable, singular
        Shape (*shape) bool (read on first use).
    conditioning
        Shape (*shape) float (read on first use).
    n_reachable, n_singular
        Counts of reachable and of singular poses.
    coverage
        Shape (S,): share of tested poses where sign s is good.
    n_areas, undecided
        Shape (S,) int.
    """

    path: Path
    axes: tuple[tuple[str, np.ndarray, str], ...]
    wraps: tuple[bool, ...]
    shape: tuple[int, ...]
    n: int
    m: int
    sign_strings: tuple[str, ...]
    sign_matrix: np.ndarray
    coverage: np.ndarray
    n_areas: np.ndarray
    undecided: np.ndarray
    rank: np.ndarray
    good_count: np.ndarray
    largest_share: np.ndarray
    n_tested: int
    n_reachable: int
    n_singular: int
    attrs: dict[str, Any]
    robot_yaml: str
    area_signs: np.ndarray  # (K,) sign indices with labels
    # the per-pose arrays are read on first use: a summary of a 10⁶-pose map needs none of their
    # 74 MB (bit tables 64 MB, pose arrays 10 MB)
    _lazy: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    #: The whole file's bytes when the map is held in memory (``map_areas`` without a path).
    data: bytes | None = field(default=None, repr=False)

    @property
    def n_signs(self) -> int:
        return 2**self.n

    def _dataset(self, name: str, dtype: Any, want: tuple[int, ...]) -> np.ndarray:
        if name not in self._lazy:
            try:
                with open_stored(self.path, self.data) as f:
                    data = np.asarray(f[name][()], dtype=dtype)
            except (OSError, KeyError) as e:
                raise damaged(self.path, f"map file: cannot read {name}", e) from e
            if data.shape != want:
                raise ResultFileError(
                    f"{self.path}: {name} has shape {data.shape}, expected {want}"
                )
            self._lazy[name] = data
        return self._lazy[name]

    def _bit_table(self, name: str) -> np.ndarray:
        return self._dataset(name, np.uint8, (math.prod(self.shape), -(-self.n_signs // 8)))

    @property
    def reachable(self) -> np.ndarray:
        """(*shape) bool: the legs close at the pose."""
        return self._dataset("poses/reachable", bool, self.shape)

    @property
    def singular(self) -> np.ndarray:
        """(*shape) bool: reachable, conditioning below the singularity threshold."""
        return self._dataset("poses/singular", bool, self.shape)

    @property
    def conditioning(self) -> np.ndarray:
        """(*shape) float: σ_min / σ_max of J⁺ (0 where unreachable)."""
        return self._dataset("poses/conditioning", float, self.shape)

    @property
    def good_bits(self) -> np.ndarray:
        """(P, ceil(S/8)) uint8, bit order "little": bit k of row p is sign vector k at pose p."""
        return self._bit_table("result/good")

    @property
    def undecided_bits(self) -> np.ndarray:
        """(P, ceil(S/8)) uint8 like :attr:`good_bits`: the undecided tests."""
        return self._bit_table("result/undecided")

    def _column(self, packed: np.ndarray, k: int) -> np.ndarray:
        if not 0 <= int(k) < self.n_signs:
            raise IndexError(f"sign index {k} out of range [0, {self.n_signs})")
        byte, bit = divmod(int(k), 8)
        return ((packed[:, byte] >> bit) & 1).astype(bool).reshape(self.shape)

    def good(self, k: int) -> np.ndarray:
        """Shape (*shape) bool: poses where sign vector k is good."""
        return self._column(self.good_bits, k)

    def undecided_at(self, k: int) -> np.ndarray:
        """Shape (*shape) bool: poses where the test of sign vector k was undecided."""
        return self._column(self.undecided_bits, k)

    def labels(self, k: int) -> np.ndarray:
        """Shape (*shape) int32: area ids of sign vector k (0 outside; all 0 if never good)."""
        if not 0 <= int(k) < self.n_signs:
            raise IndexError(f"sign index {k} out of range [0, {self.n_signs})")
        rows = np.flatnonzero(self.area_signs == int(k))
        if rows.size == 0:
            return np.zeros(self.shape, dtype=np.int32)
        try:
            with open_stored(self.path, self.data) as f:
                return np.asarray(f["areas/labels"][int(rows[0])], dtype=np.int32)
        except (OSError, KeyError) as e:
            raise damaged(self.path, "map file: cannot read labels", e) from e

    def area_table(self) -> dict[str, np.ndarray]:
        """Parallel arrays sign_index, area_id, size, share (one entry per area)."""
        try:
            with open_stored(self.path, self.data) as f:
                table = f["areas/table"]
                return {k: np.asarray(d[()]) for k, d in table.items() if not d.is_scale}
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read the area table ({e})") from e

    def poses_file_units(self) -> np.ndarray:
        """Shape (P, m): all grid poses in C order, file units (m, deg)."""
        mesh = np.meshgrid(*[v for _, v, _ in self.axes], indexing="ij")
        return np.stack([g.reshape(-1) for g in mesh], axis=1)

    def xarray_bytes(self) -> int:
        """Memory of :meth:`to_xarray`'s arrays in bytes (bits unpacked to one byte each)."""
        P, S = math.prod(self.shape), self.n_signs
        return P * (2 * S + 10) + 4 * P * int(self.area_signs.size) + 64 * S

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
        """The map as an ``xarray.Dataset`` with named dimensions (the grid axes in file units,
        ``sign``, ``drive``, ``labelled_sign``, ``area``), coordinates and ``units`` attrs.

        ``good`` and ``undecided`` are the bit tables unpacked to bool (*grid, sign);
        ``labels`` (labelled_sign, *grid) the area ids of the sign vectors with a good pose;
        the summary per sign vector; the area table along ``area``; the root attrs as attrs.
        Works on files of every format version.

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The arrays would take more than ``max_bytes`` (:meth:`xarray_bytes`).
        """
        xr = require_xarray()
        check_xarray_size(self.path, self.xarray_bytes(), max_bytes)
        grid = tuple(name for name, _, _ in self.axes)
        S = self.n_signs

        def unpacked(packed: np.ndarray) -> np.ndarray:
            bits = np.unpackbits(packed, axis=-1, bitorder="little")[:, :S]
            return bits.astype(bool).reshape(*self.shape, S)

        def var(dims, values, path: str, unit: str = "1"):
            return (dims, values, variable_attrs(unit, LONG_NAMES[path]))

        coords: dict[str, XarrayVariable] = {
            name: (name, values, variable_attrs(unit, f"grid axis {name}"))
            for name, values, unit in self.axes
        }
        coords["sign"] = ("sign", list(self.sign_strings), variable_attrs("1", "sign vector"))
        coords["drive"] = (
            "drive",
            np.arange(1, self.n + 1, dtype=np.int32),
            variable_attrs("1", "drive number (leg order)"),
        )
        coords["labelled_sign"] = (
            "labelled_sign",
            [self.sign_strings[int(k)] for k in self.area_signs],
            variable_attrs("1", LONG_NAMES["areas/labelled_sign"]),
        )
        coords["sign_index"] = var("labelled_sign", self.area_signs, "areas/sign_index")
        try:
            with open_stored(self.path, self.data) as f:
                labels = np.asarray(f["areas/labels"][()], dtype=np.int32)
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read labels ({e})") from e
        table = self.area_table()
        data = {
            "reachable": var(grid, self.reachable, "poses/reachable"),
            "singular": var(grid, self.singular, "poses/singular"),
            "conditioning": var(grid, self.conditioning, "poses/conditioning"),
            "good": var((*grid, "sign"), unpacked(self.good_bits), "result/good"),
            "undecided": var((*grid, "sign"), unpacked(self.undecided_bits), "result/undecided"),
            "sign_matrix": var(("sign", "drive"), self.sign_matrix, "signs/matrix"),
            "labels": var(("labelled_sign", *grid), labels, "areas/labels"),
            "coverage": var("sign", self.coverage, "summary/coverage"),
            "n_areas": var("sign", self.n_areas, "summary/n_areas"),
            "undecided_count": var("sign", self.undecided, "summary/undecided"),
            "rank": var("sign", self.rank, "summary/rank"),
            "good_count": var("sign", self.good_count, "summary/good_count"),
            "largest_share": var("sign", self.largest_share, "summary/largest_share"),
        }
        for name, column in table.items():
            data[f"area_{name}"] = var("area", column, f"areas/table/{name}")
        data["good"][2]["long_name"] = "the sign vector is good at the pose"
        data["undecided"][2]["long_name"] = "the test of the sign vector was undecided"
        attrs = {key: value for key, value in self.attrs.items() if not isinstance(value, bool)}
        attrs.update({k: int(v) for k, v in self.attrs.items() if isinstance(v, bool)})
        attrs["Conventions"] = CONVENTIONS
        return xr.Dataset(data, coords=coords, attrs=attrs)


def read_map(path: str | os.PathLike, *, in_memory: bool = False) -> MapFile:
    """Read a complete map file (``in_memory``: and all its bytes, so that the map stays readable
    after the file is removed; its ``path`` is then :func:`rpmap.io.base.memory_path`).

    Raises
    ------
    ResultFileError
        If the file is refused by :func:`rpmap.io.base.open_result` (missing, not HDF5,
        truncated, foreign, a work file, incomplete, newer) or damaged.
    """
    path = Path(path)
    f = open_result(path, "areas")
    try:
        with f:
            axes_m = read_grid(f, str(path))
            shape = grid_shape(axes_m)
            n, m = int(f.attrs["n"]), int(f.attrs["m"])
            S = 2**n
            B = -(-S // 8)
            P = math.prod(shape)
            if not 1 <= n <= MAX_STORED_DRIVES or m < 1:
                raise ResultFileError(f"{path}: n = {n}, m = {m} drives and coordinates")
            n_areas_stored = int(np.prod(f["areas/sign_index"].shape[:1]))
            for name, kinds, want in (
                ("poses/reachable", "b", shape),  # pose data: read when first used
                ("poses/singular", "b", shape),
                ("poses/conditioning", "f", shape),
                ("result/good", "u", (P, B)),  # read when first used
                ("result/undecided", "u", (P, B)),
                ("areas/labels", "iu", (n_areas_stored, *shape)),
                ("areas/sign_index", "iu", (n_areas_stored,)),
                ("signs/matrix", "iu", (S, n)),
            ):
                _check_dataset(f, path, name, kinds, want)
            strings = tuple(attr_text(s) for s in f["signs/strings"][()])
            matrix = np.asarray(f["signs/matrix"][()], dtype=np.int8)
            canonical = tuple(sign_string(k, n) for k in range(S))
            if not np.array_equal(matrix, sign_matrix(n)) or strings != canonical:
                raise ResultFileError(
                    f"{path}: the sign strings or the sign matrix are not those of n = {n} drives "
                    f"({INDEX_RULE}); a forged or damaged file"
                )
            summ = f["summary"]
            if "n_reachable" in summ.attrs:
                n_reachable = int(summ.attrs["n_reachable"])
                n_singular = int(summ.attrs["n_singular"])
            else:  # maps written before the counts were stored
                n_reachable = int(np.count_nonzero(f["poses/reachable"][()]))
                n_singular = int(np.count_nonzero(f["poses/singular"][()]))
            attrs = plain_attrs(f)
            mf = MapFile(
                path=path,
                axes=tuple((a.name, a.file_values, a.unit) for a in axes_m),
                wraps=tuple(a.wraps for a in axes_m),
                shape=shape,
                n=n,
                m=m,
                sign_strings=strings,
                sign_matrix=matrix,
                coverage=np.asarray(summ["coverage"][()], dtype=float),
                n_areas=np.asarray(summ["n_areas"][()], dtype=np.int64),
                undecided=np.asarray(summ["undecided"][()], dtype=np.int64),
                rank=np.asarray(summ["rank"][()], dtype=np.int64),
                good_count=np.asarray(summ["good_count"][()], dtype=np.int64),
                largest_share=np.asarray(summ["largest_share"][()], dtype=float),
                n_tested=int(summ.attrs["n_tested"]),
                n_reachable=n_reachable,
                n_singular=n_singular,
                attrs=attrs,
                robot_yaml=attr_text(f.attrs["robot_yaml"]),
                area_signs=np.asarray(f["areas/sign_index"][()], dtype=np.int64),
            )
            if len(strings) != S or any(
                getattr(mf, k).shape != (S,)
                for k in ("coverage", "n_areas", "undecided", "rank", "good_count", "largest_share")
            ):
                raise ResultFileError(f"{path}: sign tables do not match n = {n}")
            if np.any((mf.area_signs < 0) | (mf.area_signs >= S)):
                raise ResultFileError(f"{path}: areas/sign_index outside 0 … {S - 1}")
    except ResultFileError:
        raise
    except READ_ERRORS as e:
        raise damaged(path, "or truncated map file", e) from e
    if in_memory:
        mf.data = path.read_bytes()
        mf.path = memory_path(path)
    return mf


#: More drives than any map holds (2**n sign vectors per pose): a larger ``n`` is a forged file.
MAX_STORED_DRIVES = 32


def _check_dataset(f: h5py.File, path: Path, name: str, kinds: str, want: tuple[int, ...]) -> None:
    """``f[name]`` must be a dataset of a numpy kind in ``kinds`` ("b" bool, "u"/"i" integer,
    "f" float) and shape ``want``; ResultFileError naming it otherwise."""
    d = f[name]
    if not isinstance(d, h5py.Dataset):
        raise ResultFileError(f"{path}: {name} is not a dataset")
    if d.dtype.kind not in kinds:
        raise ResultFileError(f"{path}: {name} has type {d.dtype}, expected {_KIND_NAMES[kinds]}")
    if tuple(d.shape) != tuple(want):
        raise ResultFileError(f"{path}: {name} has shape {d.shape}, expected {tuple(want)}")


_KIND_NAMES = {"b": "bool", "u": "uint8", "f": "float", "iu": "integers"}


def export_netcdf(map_path: str | os.PathLike, out_path: str | os.PathLike) -> Path:
    """Write the map ``map_path`` as a netCDF-4 file ``out_path`` (:meth:`MapFile.to_xarray`,
    bits unpacked; through xarray and h5netcdf, built in memory), atomically (``OUT.partial``,
    then renamed; :func:`rpmap.outputfile.atomic_output`).

    Raises
    ------
    RpmapError
        xarray is not installed; ResultFileError: the map is refused, too large for memory or
        cannot be encoded; OutputFileError: the output cannot be written.
    """
    ds = read_map(map_path).to_xarray()
    try:  # built in memory: HDF5 itself never writes to disk (see write_result)
        image = ds.to_netcdf(engine="h5netcdf")
    except (OSError, ValueError) as e:
        raise ResultFileError(f"{out_path}: cannot be written: {e}") from e
    with atomic_output(out_path, "wb", work=partial_path(out_path)) as fh:
        fh.write(image)
    return Path(out_path)


def map_axes(mf: MapFile) -> tuple[MapAxis, ...]:
    """The grid of a map file as :class:`rpmap.grid.MapAxis` (SI values)."""
    return tuple(
        MapAxis(
            name=name,
            values=np.radians(values) if unit == "deg" else np.asarray(values, dtype=float),
            angular=unit == "deg",
            wraps=wrap,
        )
        for (name, values, unit), wrap in zip(mf.axes, mf.wraps, strict=True)
    )


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "VOLATILE_ATTRS",
    "ChunkResult",
    "MapFile",
    "MapHeader",
    "MapWriter",
    "create_map",
    "estimate_output_bytes",
    "estimate_work_bytes",
    "export_netcdf",
    "map_axes",
    "partial_path",
    "peek_work_file",
    "read_map",
    "resume_map",
    "same_axes",
    "slab_rows",
]
