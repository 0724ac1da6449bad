"""Map files (HDF5, format "rpmap-areas", format_version 1): the only h5py user for maps.

Writing is in two stages so that no reader ever accepts an unfinished map:

1. :func:`create_map` makes a *work file* ``OUT.partial`` (root attr ``complete=False``) holding the
   per-pose results as flat (P,) datasets and the bit-packed results (P, ceil(S/8)); the
   computation writes it chunk by chunk (:meth:`MapWriter.write_chunk`, flushed after every chunk,
   ``/result/chunk_done`` marks the chunk) — an interrupted run leaves exactly this file behind, and
   :func:`resume_map` continues it.
2. :meth:`MapWriter.finalize` labels the areas, computes the summary (streaming the work file in
   slabs of whole hyperplanes along the first grid axis, :data:`SLAB_POSES`, so memory does not
   grow with the grid), writes the final layout into ``OUT.tmp``, renames it to ``OUT`` (atomic
   on one file system, ``os.replace``) and deletes the work file. The final file depends only on the per-pose results, so a resumed run gives the same
   datasets and attributes as an uninterrupted one (apart from ``started``, ``finished`` and
   ``command``).

Final layout (P = prod(shape) poses in C order, S = 2**n sign vectors, B = ceil(S/8)):

- root attrs: format, format_version, rpmap_version, robot_name, robot_path, robot_yaml, command,
  engine, solver, tolerances (JSON), T_min (n,), T_max (n,), max_force_ratio, singular_threshold,
  n, m, n_signs, chunk_size, started, finished, complete, axes.
- /grid/<axis>: values in file units, attrs unit ("m"|"deg"), wraps.
- /poses/reachable, /poses/singular (*shape) bool; /poses/conditioning (*shape) float64, unit "1".
- /signs/matrix (S, n) int8, attr index_rule; /signs/strings (S,) bytes.
- /result/good, /result/undecided (P, B) uint8: ``np.packbits(bits, axis=-1, bitorder="little")``;
  /result/chunk_done (n_chunks,) bool.
- /areas/labels (K, *shape) int32 gzip (shuffled; one HDF5 chunk per sign vector and slab),
  /areas/sign_index (K,), /areas/table/{sign_index, area_id, size, share} (one row per area;
  share of tested poses).
- /summary/coverage, n_areas, undecided, rank, good_count, largest_share (S,); attributes
  n_tested, n_reachable, n_singular (pose counts).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis, count_chunks, grid_shape

FORMAT = "rpmap-areas"
FORMAT_VERSION = 1
PARTIAL_SUFFIX = ".partial"
TMP_SUFFIX = ".tmp"
# gzip level of /areas/labels (shuffled int32; level 2 is about twice as fast as 4, files barely
# larger: areas compress very well)
LABELS_COMPRESSION_LEVEL = 2
# Attributes that may differ between a resumed and an uninterrupted run of the same map.
VOLATILE_ATTRS = frozenset({"started", "finished", "command"})


def utc_now() -> str:
    """The current time as stored in every result file (ISO 8601, UTC, seconds)."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def partial_path(out_path: str | os.PathLike) -> Path:
    """The work file of a map being computed: ``OUT.partial``."""
    return Path(str(out_path) + PARTIAL_SUFFIX)


def _sign_tables(n: int) -> tuple[np.ndarray, np.ndarray]:
    from rpmap.signs import sign_matrix, sign_string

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


def estimate_output_bytes(shape: Sequence[int], n: int) -> int:
    """Rough size of a map file in bytes (uncompressed upper bound of the big datasets).

    Counts the packed good/undecided bits, the per-pose datasets and the area labels at one
    byte per pose and sign vector (gzip typically does much better).
    """
    n_poses = math.prod(shape)
    n_bytes = -(-(2**n) // 8)
    return int(n_poses * (2 * n_bytes + 10) + n_poses * (2**n) // 4)


def _root_attrs(header: MapHeader) -> dict[str, Any]:
    from rpmap import __version__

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
        "axes": np.array([a.name for a in header.axes], dtype=h5_string_dtype()),
        "capacity": json.dumps(header.capacity, sort_keys=True) if header.capacity else "",
    }


def h5_string_dtype():
    import h5py

    return h5py.string_dtype("utf-8")


def _write_grid(f, axes: Sequence[MapAxis]) -> None:
    g = f.create_group("grid")
    for axis in axes:
        d = g.create_dataset(axis.name, data=axis.file_values)
        d.attrs["unit"] = axis.unit
        d.attrs["wraps"] = bool(axis.wraps)


def _read_grid(f, where: str) -> tuple[MapAxis, ...]:
    try:
        names = [attr_text(x) for x in f.attrs["axes"]]
        axes = []
        for name in names:
            d = f["grid"][name]
            unit = attr_text(d.attrs["unit"])
            values = np.asarray(d[()], dtype=float)
            angular = unit == "deg"
            axis = MapAxis(
                name=name,
                values=np.radians(values) if angular else values,
                angular=angular,
                wraps=bool(d.attrs["wraps"]),
            )
            axes.append(axis)
    except (KeyError, ValueError, TypeError, OSError) as e:
        raise ResultFileError(f"{where}: damaged grid ({e})") from e
    return tuple(axes)


def attr_text(value: Any) -> str:
    """An HDF5 string attribute or element as str (h5py gives bytes or str)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return str(value)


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


class MapWriter:
    """An open work file ``OUT.partial``; use :func:`create_map` or :func:`resume_map`."""

    def __init__(self, out_path: Path, header: MapHeader, file) -> None:
        self.out_path = Path(out_path)
        self.header = header
        self._f = file
        self._datasets: dict[str, Any] | None = None  # open handles, made on the first write

    @property
    def pending_chunks(self) -> list[int]:
        """Indices of chunks not written yet, ascending."""
        done = np.asarray(self._f["result/chunk_done"][()], dtype=bool)
        return [int(k) for k in np.flatnonzero(~done)]

    def write_chunk(self, chunk: ChunkResult) -> None:
        """Write one chunk's results and mark it done; the file is flushed afterwards."""
        self.write_chunks([chunk])

    def write_chunks(self, chunks: Sequence[ChunkResult]) -> None:
        """Write several chunks' results, then mark them done; flushed before and after marking.

        Runs of consecutive chunks are written with one HDF5 write per dataset (a task's chunks
        arrive together), which is much cheaper than one write and two flushes per chunk. A chunk
        is marked done only after its data has been flushed, so an interruption never leaves a
        chunk marked done without its results.
        """
        h = self.header
        f = self._f
        if self._datasets is None:
            self._datasets = {
                name: f[name]
                for name in (
                    "work/reachable",
                    "work/conditioning",
                    "work/singular",
                    "result/good",
                    "result/undecided",
                    "result/chunk_done",
                )
            }
        ds = self._datasets
        ordered = sorted(chunks, key=lambda c: c.index)
        for chunk in ordered:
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
        runs: list[list[ChunkResult]] = []
        for chunk in ordered:
            if runs and runs[-1][-1].index == chunk.index - 1:
                runs[-1].append(chunk)
            else:
                runs.append([chunk])
        for run in runs:
            start = run[0].index * h.chunk_size
            stop = min((run[-1].index + 1) * h.chunk_size, h.n_poses)

            def joined(name: str, run: list[ChunkResult] = run) -> np.ndarray:
                parts = [getattr(c, name) for c in run]
                return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=0)

            ds["work/reachable"][start:stop] = joined("reachable")
            ds["work/conditioning"][start:stop] = joined("conditioning")
            ds["work/singular"][start:stop] = joined("singular")
            ds["result/good"][start:stop] = joined("good")
            ds["result/undecided"][start:stop] = joined("undecided")
            if run[0].capacity is not None:
                from rpmap.storage_capacity import write_capacity_rows

                for chunk in run:
                    write_capacity_rows(f, chunk.index * h.chunk_size, chunk.capacity)
        f.flush()
        for run in runs:
            ds["result/chunk_done"][run[0].index : run[-1].index + 1] = True
        f.flush()

    def close(self) -> None:
        """Close the work file (it stays incomplete; --resume can continue it)."""
        self._datasets = None
        if self._f is not None:
            self._f.close()
            self._f = None

    def __enter__(self) -> MapWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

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
        import zlib

        import h5py

        from rpmap.areas import AreaStitcher, label_packed, label_shuffled, rank_signs
        from rpmap.areas_kernels import count_sizes, map_labels
        from rpmap.signs import INDEX_RULE

        if self.pending_chunks:
            raise ResultFileError(
                f"{self.out_path}: {len(self.pending_chunks)} chunks are not computed yet"
            )
        h = self.header
        src = self._f
        shape = h.shape
        S, B, P = h.n_signs, h.n_bytes, h.n_poses
        wraps = tuple(a.wraps for a in h.axes)
        plane = P // shape[0]  # poses per hyperplane of the first axis
        rows = slab_rows(shape, B)
        slabs = [(r, min(r + rows, shape[0])) for r in range(0, shape[0], rows)]
        matrix, strings = _sign_tables(h.n)
        bits_layout = _bits_layout((P, B))

        tmp = Path(str(self.out_path) + TMP_SUFFIX)
        cache = 4 * bits_layout["chunks"][0] * B if bits_layout else 2**20
        with (
            h5py.File(tmp, "w", rdcc_nbytes=cache, rdcc_w0=1.0) as out,
            _ordered_map(n_threads) as run_all,
        ):
            for key, value in _root_attrs(h).items():
                out.attrs[key] = value
            out.attrs["started"] = src.attrs["started"]
            if "capacity" in src:
                src.copy(src["capacity"], out, name="capacity")
            out.attrs["complete"] = False
            _write_grid(out, h.axes)
            poses = out.create_group("poses")
            reachable_ds = poses.create_dataset("reachable", shape=shape, dtype=bool)
            conditioning_ds = poses.create_dataset("conditioning", shape=shape, dtype=np.float64)
            conditioning_ds.attrs["unit"] = "1"
            singular_ds = poses.create_dataset("singular", shape=shape, dtype=bool)
            signs = out.create_group("signs")
            d = signs.create_dataset("matrix", data=matrix)
            d.attrs["index_rule"] = "row k: " + INDEX_RULE
            signs.create_dataset("strings", data=strings)
            res = out.create_group("result")
            good_ds = res.create_dataset("good", shape=(P, B), dtype=np.uint8, **bits_layout)
            undecided_ds = res.create_dataset(
                "undecided", shape=(P, B), dtype=np.uint8, **bits_layout
            )
            res.create_dataset("chunk_done", data=np.asarray(src["result/chunk_done"][()]))

            # one pass over the work file: copy, count bits and tested poses, compare mirrors
            good_count = np.zeros(S, dtype=np.int64)
            undecided_count = np.zeros(S, dtype=np.int64)
            mirror_differs = np.zeros(S, dtype=bool)
            n_tested = n_reachable = n_singular = 0
            good_slab = None
            for r0, r1 in slabs:
                a, b = r0 * plane, r1 * plane
                slab_shape = (r1 - r0, *shape[1:])
                reachable = np.asarray(src["work/reachable"][a:b], dtype=bool)
                singular = np.asarray(src["work/singular"][a:b], dtype=bool)
                n_tested += int(np.count_nonzero(reachable & ~singular))
                n_reachable += int(np.count_nonzero(reachable))
                n_singular += int(np.count_nonzero(singular))
                reachable_ds[r0:r1] = reachable.reshape(slab_shape)
                singular_ds[r0:r1] = singular.reshape(slab_shape)
                conditioning_ds[r0:r1] = np.asarray(
                    src["work/conditioning"][a:b], dtype=np.float64
                ).reshape(slab_shape)
                del reachable, singular
                undecided_slab = _read_bits(src["result/undecided"], a, b)
                undecided_count += _bit_counts(undecided_slab, S)
                _write_bits(undecided_ds, a, undecided_slab, run_all)
                del undecided_slab
                good_slab = _read_bits(src["result/good"], a, b)
                good_count += _bit_counts(good_slab, S)
                mirror_differs |= _mirror_differences(good_slab, S)
                _write_bits(good_ds, a, good_slab, run_all)
                if len(slabs) > 1:
                    good_slab = None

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
            for row, k in enumerate(with_good):
                rows_of.setdefault(copy_of.get(int(k), int(k)), []).append(row)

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
            areas.create_dataset("sign_index", data=with_good.astype(np.int64))

            def write_labels(k: int, r0: int, blob: bytes) -> None:
                for row in rows_of[k]:
                    labels_ds.id.write_direct_chunk((row, r0) + (0,) * (len(shape) - 1), blob)

            found: dict[int, tuple[int, np.ndarray]] = {}  # sign -> (n_areas, sizes)
            chunk_poses = rows * plane
            if len(slabs) == 1:
                column_of, columns = _sign_columns(good_slab, to_label)
                good_slab = None

                def label_whole(k: int) -> tuple[int, np.ndarray, bytes]:
                    packed = columns[column_of[k // 8]].reshape(-1, 1)
                    count, sizes, shuffled = label_shuffled(packed, k % 8, shape, wraps, P)
                    return count, sizes, zlib.compress(shuffled, LABELS_COMPRESSION_LEVEL)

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
                            _read_bits(src["result/good"], r0 * plane, r1 * plane), members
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
                    final = {k: stitchers[k].finish() for k in members}
                    for k in members:
                        found[k] = final[k][1:]
                    for j, (r0, r1) in enumerate(slabs):  # again, with the final numbering
                        column_of, columns = _sign_columns(
                            _read_bits(src["result/good"], r0 * plane, r1 * plane), members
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
                    del stitchers, final
            good_slab = None

            n_areas = np.zeros(S, dtype=np.int64)
            largest = np.zeros(S, dtype=np.int64)
            table_sign, table_id, table_size, table_share = [], [], [], []
            for k in with_good:
                k = int(k)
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

            table.create_dataset("sign_index", data=_cat(table_sign, np.int64))
            table.create_dataset("area_id", data=_cat(table_id, np.int64))
            table.create_dataset("size", data=_cat(table_size, np.int64))
            d = table.create_dataset("share", data=_cat(table_share, np.float64))
            d.attrs["unit"] = "1"

            coverage = good_count / n_tested if n_tested else np.zeros(S)
            summ = out.create_group("summary")
            d = summ.create_dataset("coverage", data=coverage)
            d.attrs["unit"] = "1"
            summ.create_dataset("n_areas", data=n_areas)
            summ.create_dataset("undecided", data=undecided_count)
            summ.create_dataset("rank", data=rank_signs(coverage))
            summ.create_dataset("good_count", data=good_count)
            d = summ.create_dataset(
                "largest_share", data=largest / n_tested if n_tested else np.zeros(S)
            )
            d.attrs["unit"] = "1"
            summ.attrs["n_tested"] = n_tested
            summ.attrs["n_reachable"] = n_reachable
            summ.attrs["n_singular"] = n_singular
            _label_units(out)
            out.attrs["finished"] = utc_now()
            out.attrs["complete"] = True
        self.close()
        os.replace(tmp, self.out_path)
        partial_path(self.out_path).unlink(missing_ok=True)
        return self.out_path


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
    import zlib

    from rpmap.areas_kernels import sizes_and_shuffle

    sizes, shuffled = sizes_and_shuffle(labels, n_areas, chunk_poses)
    return sizes, zlib.compress(shuffled, LABELS_COMPRESSION_LEVEL)


class _ordered_map:
    """``with _ordered_map(n) as run_all: run_all(fn, items)`` yields fn(item) in order, computed by
    ``n`` threads (a few items ahead, so memory stays bounded); in this thread when n ≤ 1."""

    def __init__(self, n_threads: int) -> None:
        self.n_threads = max(1, int(n_threads))
        self._pool = None

    def __enter__(self):
        if self.n_threads > 1:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(self.n_threads)
        return self.run_all

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run_all(self, fn, items):
        if self._pool is None:
            yield from map(fn, items)
            return
        from collections import deque

        pending: deque = deque()
        for item in items:
            pending.append(self._pool.submit(fn, item))
            if len(pending) >= 2 * self.n_threads:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def _sign_columns(packed: np.ndarray, signs: Sequence[int]) -> tuple[dict[int, int], np.ndarray]:
    """The byte columns of ``packed`` (P, B) holding the bits of ``signs``, each contiguous:
    ({byte: row of columns}, columns (n_bytes, P) uint8); sign k is bit k % 8 of its row."""
    from rpmap.areas_kernels import byte_columns

    needed = sorted({int(k) // 8 for k in signs})
    columns = byte_columns(packed, np.asarray(needed, dtype=np.int64))
    return {byte: row for row, byte in enumerate(needed)}, columns


def _read_bits(ds, start: int, stop: int) -> np.ndarray:
    """Rows [start, stop) of a packed bit table (P, B) as a C-contiguous uint8 array."""
    return np.ascontiguousarray(ds[start:stop], dtype=np.uint8)


def _write_bits(ds, start: int, packed: np.ndarray, run_all) -> None:
    """Write rows [start, start + len(packed)) of a final bit table (P, B) with gzip chunks.

    The HDF5 chunks lying wholly in these rows are compressed by ``run_all`` (threads) and
    written as they are stored (all-zero chunks are left unwritten: they read as the fill value
    0); the rows of a chunk shared with the previous or next slab go through h5py (the file's
    chunk cache keeps that chunk until it is complete).
    """
    import zlib

    P = ds.shape[0]
    stop = start + packed.shape[0]
    c = ds.chunks[0]
    first = -(-start // c)
    last = -(-P // c) if stop == P else stop // c
    if last <= first:
        ds[start:stop] = packed
        return
    a, b = first * c, min(last * c, P)
    if start < a:
        ds[start:a] = packed[: a - start]
    if b < stop:
        ds[b:stop] = packed[b - start :]

    def deflate(j: int) -> bytes | None:
        rows = packed[j * c - start : min((j + 1) * c, P) - start]
        if not rows.any():
            return None
        if rows.shape[0] < c:
            rows = np.concatenate([rows, np.zeros((c - rows.shape[0], rows.shape[1]), np.uint8)])
        return zlib.compress(np.ascontiguousarray(rows), BITS_COMPRESSION_LEVEL)

    for j, blob in zip(range(first, last), run_all(deflate, range(first, last)), strict=True):
        if blob is not None:
            ds.id.write_direct_chunk((j * c, 0), blob)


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
    import sys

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
_POSE_COUNTS = frozenset({"areas/table/size", "summary/good_count", "summary/undecided"})


def _label_units(f) -> None:
    """Give every dataset a ``unit`` attribute (the grid's were set when written)."""

    def visit(name, obj):
        import h5py

        if isinstance(obj, h5py.Dataset) and "unit" not in obj.attrs:
            obj.attrs["unit"] = "poses" if name in _POSE_COUNTS else "1"

    f.visititems(visit)


def create_map(out_path: str | os.PathLike, header: MapHeader) -> MapWriter:
    """Start a new map: create (overwrite) the work file ``OUT.partial``.

    Parameters
    ----------
    out_path
        The final map file ``OUT``; it is written only by :meth:`MapWriter.finalize`.
    """
    import h5py

    out_path = Path(out_path)
    work = partial_path(out_path)
    try:
        f = h5py.File(work, "w")
    except OSError as e:
        raise ResultFileError(f"{work}: cannot create ({e})") from e
    for key, value in _root_attrs(header).items():
        f.attrs[key] = value
    f.attrs["started"] = utc_now()
    f.attrs["finished"] = ""
    f.attrs["complete"] = False
    _write_grid(f, header.axes)
    P, B = header.n_poses, header.n_bytes
    work_group = f.create_group("work")
    work_group.create_dataset("reachable", shape=(P,), dtype=bool, fillvalue=False)
    work_group.create_dataset("conditioning", shape=(P,), dtype=np.float64, fillvalue=0.0)
    work_group.create_dataset("singular", shape=(P,), dtype=bool, fillvalue=False)
    res = f.create_group("result")
    row_chunk = (max(1, min(header.chunk_size, P)), B)
    res.create_dataset("good", shape=(P, B), dtype=np.uint8, chunks=row_chunk, fillvalue=0)
    res.create_dataset("undecided", shape=(P, B), dtype=np.uint8, chunks=row_chunk, fillvalue=0)
    res.create_dataset("chunk_done", data=np.zeros(header.n_chunks, dtype=bool))
    if header.capacity is not None:
        from rpmap.storage_capacity import create_capacity_group

        create_capacity_group(f, P, header.n_signs, header.capacity)
    f.flush()
    return MapWriter(out_path, header, f)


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
            axes=_read_grid(f, where),
            command=attr_text(a["command"]),
            rpmap_version=attr_text(a["rpmap_version"]),
            capacity=json.loads(attr_text(a["capacity"]))
            if attr_text(a.get("capacity", ""))
            else None,
        )
    except (KeyError, ValueError, TypeError) as e:
        raise ResultFileError(f"{where}: damaged or foreign map file ({e})") from e


def _header_differences(a: MapHeader, b: MapHeader) -> list[str]:
    diffs = []
    for key in ("robot_yaml", "engine", "solver", "n", "m", "chunk_size"):
        if getattr(a, key) != getattr(b, key):
            diffs.append(key)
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
    import h5py

    work = partial_path(out_path)
    if not work.exists():
        return None
    try:
        with h5py.File(work, "r") as f:
            return _header_from_attrs(f, str(work))
    except (OSError, ResultFileError):
        return None


def resume_map(out_path: str | os.PathLike, header: MapHeader) -> MapWriter:
    """Reopen the work file ``OUT.partial`` of an interrupted run with the same definition.

    Raises
    ------
    ResultFileError
        If there is no work file, it is damaged or foreign, or it was made for another robot
        description, grid, engine, solver, tolerances, bounds, threshold or chunk size.
    """
    import h5py

    out_path = Path(out_path)
    work = partial_path(out_path)
    if not work.exists():
        hint = f" ({out_path} exists and is complete)" if out_path.exists() else ""
        raise ResultFileError(f"{work}: nothing to resume{hint}; run without --resume")
    try:
        f = h5py.File(work, "r+")
    except OSError as e:
        raise ResultFileError(
            f"{work}: damaged work file ({e}); delete it and run without --resume"
        ) from e
    try:
        if attr_text(f.attrs.get("format", "")) != FORMAT or int(
            f.attrs.get("format_version", -1)
        ) != (FORMAT_VERSION):
            raise ResultFileError(f"{work}: not an rpmap-areas work file")
        stored = _header_from_attrs(f, str(work))
        diffs = _header_differences(stored, header)
        if diffs:
            raise ResultFileError(
                f"{work}: was started with a different {', '.join(diffs)}; "
                "run without --resume to start again"
            )
        for key in ("work/reachable", "result/good", "result/undecided", "result/chunk_done"):
            if key not in f:
                raise ResultFileError(f"{work}: damaged work file (no {key})")
    except Exception:
        f.close()
        raise
    # the caller's header (not the one read back): its grid values are the exact ones
    return MapWriter(out_path, header, f)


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

    @property
    def n_signs(self) -> int:
        return 2**self.n

    def _dataset(self, name: str, dtype: Any, want: tuple[int, ...]) -> np.ndarray:
        if name not in self._lazy:
            import h5py

            try:
                with h5py.File(self.path, "r") as f:
                    data = np.asarray(f[name][()], dtype=dtype)
            except (OSError, KeyError) as e:
                raise ResultFileError(f"{self.path}: cannot read {name} ({e})") from e
            if data.shape != want:
                raise ResultFileError(f"{self.path}: {name} has shape {data.shape}, expected {want}")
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
        import h5py

        if not 0 <= int(k) < self.n_signs:
            raise IndexError(f"sign index {k} out of range [0, {self.n_signs})")
        rows = np.flatnonzero(self.area_signs == int(k))
        if rows.size == 0:
            return np.zeros(self.shape, dtype=np.int32)
        try:
            with h5py.File(self.path, "r") as f:
                return np.asarray(f["areas/labels"][int(rows[0])], dtype=np.int32)
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read labels ({e})") from e

    def area_table(self) -> dict[str, np.ndarray]:
        """Parallel arrays sign_index, area_id, size, share (one entry per area)."""
        import h5py

        try:
            with h5py.File(self.path, "r") as f:
                return {k: np.asarray(f["areas/table"][k][()]) for k in f["areas/table"]}
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read the area table ({e})") from e

    def poses_file_units(self) -> np.ndarray:
        """Shape (P, m): all grid poses in C order, file units (m, deg)."""
        mesh = np.meshgrid(*[v for _, v, _ in self.axes], indexing="ij")
        return np.stack([g.reshape(-1) for g in mesh], axis=1)


def read_map(path: str | os.PathLike) -> MapFile:
    """Read a complete map file.

    Raises
    ------
    ResultFileError
        If the file is missing, not HDF5, truncated, foreign (another format or version), damaged
        or incomplete (an interrupted run).
    """
    import h5py

    path = Path(path)
    if not path.exists():
        if partial_path(path).exists():
            raise ResultFileError(
                f"{path} was not completed (interrupted run?); rerun with --resume"
            )
        raise ResultFileError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ResultFileError(f"{path}: not a readable HDF5 file (truncated?): {e}") from e
    try:
        with f:
            fmt = attr_text(f.attrs.get("format", ""))
            if fmt != FORMAT:
                raise ResultFileError(f"{path}: not an rpmap areas map (format {fmt!r})")
            version = int(f.attrs.get("format_version", -1))
            if version != FORMAT_VERSION:
                raise ResultFileError(
                    f"{path}: format_version {version}, this rpmap reads {FORMAT_VERSION}"
                )
            if not bool(f.attrs.get("complete", False)):
                raise ResultFileError(
                    f"{path} was not completed (interrupted run?); rerun with --resume"
                )
            axes_m = _read_grid(f, str(path))
            shape = grid_shape(axes_m)
            n, m = int(f.attrs["n"]), int(f.attrs["m"])
            S = 2**n
            B = -(-S // 8)
            P = math.prod(shape)
            for name, have, want in (
                ("poses/reachable", f["poses/reachable"].shape, shape),  # pose data: read when
                ("poses/singular", f["poses/singular"].shape, shape),  # first used
                ("poses/conditioning", f["poses/conditioning"].shape, shape),
                ("result/good", f["result/good"].shape, (P, B)),  # read when first used
                ("result/undecided", f["result/undecided"].shape, (P, B)),
            ):
                if tuple(have) != want:
                    raise ResultFileError(f"{path}: {name} has shape {have}, expected {want}")
            strings = tuple(attr_text(s) for s in f["signs/strings"][()])
            summ = f["summary"]
            if "n_reachable" in summ.attrs:
                n_reachable = int(summ.attrs["n_reachable"])
                n_singular = int(summ.attrs["n_singular"])
            else:  # maps written before the counts were stored
                n_reachable = int(np.count_nonzero(f["poses/reachable"][()]))
                n_singular = int(np.count_nonzero(f["poses/singular"][()]))
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            mf = MapFile(
                path=path,
                axes=tuple((a.name, a.file_values, a.unit) for a in axes_m),
                wraps=tuple(a.wraps for a in axes_m),
                shape=shape,
                n=n,
                m=m,
                sign_strings=strings,
                sign_matrix=np.asarray(f["signs/matrix"][()], dtype=np.int8),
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
            if len(strings) != S or mf.coverage.shape != (S,):
                raise ResultFileError(f"{path}: sign tables do not match n = {n}")
            return mf
    except ResultFileError:
        raise
    except (KeyError, ValueError, TypeError, OSError) as e:
        raise ResultFileError(f"{path}: damaged or truncated map file ({e})") from e


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in ("O", "S"):
            return tuple(attr_text(v) for v in value)
        return value.copy()
    if isinstance(value, np.generic):
        return value.item()
    return value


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
    "ChunkResult",
    "MapFile",
    "MapHeader",
    "MapWriter",
    "create_map",
    "estimate_output_bytes",
    "map_axes",
    "partial_path",
    "peek_work_file",
    "read_map",
    "resume_map",
    "same_axes",
]
