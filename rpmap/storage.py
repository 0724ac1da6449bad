"""Map files (HDF5, format "rpmap-areas", format_version 1): the only h5py user for maps.

Writing is in two stages so that no reader ever accepts an unfinished map:

1. :func:`create_map` makes a *work file* ``OUT.partial`` (root attr ``complete=False``) holding the
   per-pose results as flat (P,) datasets and the bit-packed results (P, ceil(S/8)); the
   computation writes it chunk by chunk (:meth:`MapWriter.write_chunk`, flushed after every chunk,
   ``/result/chunk_done`` marks the chunk) — an interrupted run leaves exactly this file behind, and
   :func:`resume_map` continues it.
2. :meth:`MapWriter.finalize` labels the areas, computes the summary, writes the final layout into
   ``OUT.tmp``, renames it to ``OUT`` (atomic on one file system, ``os.replace``) and deletes the
   work file. The final file depends only on the per-pose results, so a resumed run gives the same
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
- /areas/labels (K, *shape) int32 gzip, /areas/sign_index (K,), /areas/table/{sign_index, area_id,
  size, share} (one row per area; share of tested poses).
- /summary/coverage, n_areas, undecided, rank, good_count, largest_share (S,).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from collections.abc import Callable, Sequence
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
LABELS_COMPRESSION_LEVEL = 4
# Largest HDF5 chunk (bytes) of /areas/labels holding one whole sign vector's labels.
MAX_LABEL_CHUNK_BYTES = 64 * 2**20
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

    def finalize(self, label_many: LabelMany | None = None) -> Path:
        """Label areas, write the summary and the final file ``OUT``; remove the work file.

        Parameters
        ----------
        label_many
            ``label_many(masks, wraps) -> [(labels, n_areas), ...]``, one per mask, as
            :func:`rpmap.areas.label_areas` would return them: lets the caller label several sign
            vectors at once in its workers (:mod:`rpmap.batch` does). None: one by one here.

        Raises
        ------
        ResultFileError
            If some chunk is not written yet.
        """
        import h5py

        from rpmap.areas import area_sizes, label_areas, rank_signs
        from rpmap.signs import INDEX_RULE

        if self.pending_chunks:
            raise ResultFileError(
                f"{self.out_path}: {len(self.pending_chunks)} chunks are not computed yet"
            )
        h = self.header
        src = self._f
        shape = h.shape
        reachable = np.asarray(src["work/reachable"][()], dtype=bool)
        singular = np.asarray(src["work/singular"][()], dtype=bool)
        conditioning = np.asarray(src["work/conditioning"][()], dtype=float)
        tested = reachable & ~singular
        n_tested = int(np.count_nonzero(tested))
        good_all = np.asarray(src["result/good"][()], dtype=np.uint8)
        undecided_all = np.asarray(src["result/undecided"][()], dtype=np.uint8)
        wraps = tuple(a.wraps for a in h.axes)
        S = h.n_signs
        matrix, strings = _sign_tables(h.n)

        tmp = Path(str(self.out_path) + TMP_SUFFIX)
        with h5py.File(tmp, "w") as out:
            for key, value in _root_attrs(h).items():
                out.attrs[key] = value
            out.attrs["started"] = src.attrs["started"]
            if "capacity" in src:
                src.copy(src["capacity"], out, name="capacity")
            out.attrs["complete"] = False
            _write_grid(out, h.axes)
            poses = out.create_group("poses")
            poses.create_dataset("reachable", data=reachable.reshape(shape))
            d = poses.create_dataset("conditioning", data=conditioning.reshape(shape))
            d.attrs["unit"] = "1"
            poses.create_dataset("singular", data=singular.reshape(shape))
            signs = out.create_group("signs")
            d = signs.create_dataset("matrix", data=matrix)
            d.attrs["index_rule"] = "row k: " + INDEX_RULE
            signs.create_dataset("strings", data=strings)
            res = out.create_group("result")
            bits_layout = _bits_layout(good_all.shape)
            res.create_dataset("good", data=good_all, **bits_layout)
            res.create_dataset("undecided", data=undecided_all, **bits_layout)
            res.create_dataset("chunk_done", data=np.asarray(src["result/chunk_done"][()]))

            # per-sign statistics; one unpacked bit column at a time keeps memory at O(P)
            good_count = np.zeros(S, dtype=np.int64)
            undecided_count = np.zeros(S, dtype=np.int64)
            n_areas = np.zeros(S, dtype=np.int64)
            largest = np.zeros(S, dtype=np.int64)
            good_count[:] = _bit_counts(good_all, S)
            undecided_count[:] = _bit_counts(undecided_all, S)
            with_good = np.flatnonzero(good_count > 0)
            areas = out.create_group("areas")
            K = int(with_good.size)
            labels_ds = areas.create_dataset(
                "labels",
                shape=(K, *shape),
                dtype=np.int32,
                # one sign vector per HDF5 chunk while that stays small, else h5py's choice
                chunks=((1, *shape) if 4 * math.prod(shape) <= MAX_LABEL_CHUNK_BYTES else True)
                if K
                else None,
                compression="gzip" if K else None,
                compression_opts=LABELS_COMPRESSION_LEVEL if K else None,
                shuffle=bool(K),
            )
            labels_ds.attrs["unit"] = "1"
            areas.create_dataset("sign_index", data=with_good.astype(np.int64))
            table_sign, table_id, table_size, table_share = [], [], [], []
            one_row_chunks = K > 0 and labels_ds.chunks == (1, *shape)
            row_of = {int(k): row for row, k in enumerate(with_good)}
            done: dict[int, tuple[int, np.ndarray]] = {}  # sign -> (areas, sizes)
            # sign vectors to label (the others are mirrors of one of them, s and -s alike)
            to_label = [
                int(k)
                for k in with_good
                if not (
                    S - 1 - int(k) < int(k)
                    and good_count[S - 1 - int(k)] > 0
                    and np.array_equal(
                        _bit_column(good_all, int(k)), _bit_column(good_all, S - 1 - int(k))
                    )
                )
            ]
            labelled: dict[int, tuple[np.ndarray, int]] = {}
            group = LABEL_GROUP if label_many is not None else 1
            labelling = set(to_label)
            next_pos = 0  # to_label[next_pos:] are not labelled yet (same order as with_good)
            for row, k in enumerate(with_good):
                k = int(k)
                mirror = S - 1 - k
                if k in labelling and k not in labelled:  # label the next group of sign vectors
                    batch = to_label[next_pos : next_pos + group]
                    next_pos += len(batch)
                    masks = [_bit_column(good_all, j).astype(bool).reshape(shape) for j in batch]
                    if label_many is None:
                        found = [label_areas(masks[0], wraps)]
                    else:
                        found = list(label_many(masks, wraps))
                    labelled.update(zip(batch, found, strict=True))
                if k not in labelling:
                    # s and -s have the same good poses (always, for exact engines): same labels
                    count, sizes = done[mirror]
                    if one_row_chunks:
                        origin = (row_of[mirror],) + (0,) * len(shape)
                        _, raw = labels_ds.id.read_direct_chunk(origin)
                        labels_ds.id.write_direct_chunk((row,) + (0,) * len(shape), raw)
                    else:
                        labels_ds[row] = labels_ds[row_of[mirror]]
                else:
                    labels, count = labelled.pop(k)
                    labels_ds[row] = labels
                    sizes = area_sizes(labels, count)
                    done[k] = (count, sizes)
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
            _label_units(out)
            out.attrs["finished"] = utc_now()
            out.attrs["complete"] = True
        self.close()
        os.replace(tmp, self.out_path)
        partial_path(self.out_path).unlink(missing_ok=True)
        return self.out_path


# Sign vectors labelled together by a ``label_many`` callable of MapWriter.finalize.
LABEL_GROUP = 8
LabelMany = Callable[[list, tuple], Any]
# Final-file /result/good and /result/undecided: gzip level and rows per HDF5 chunk.
BITS_COMPRESSION_LEVEL = 1
BITS_CHUNK_ROWS = 65536


def _bits_layout(shape: tuple[int, int]) -> dict[str, Any]:
    """h5py dataset options for the packed bit tables (P, B) of the final file (gzip)."""
    P, B = shape
    if P == 0:
        return {}
    return {
        "chunks": (min(P, BITS_CHUNK_ROWS), B),
        "compression": "gzip",
        "compression_opts": BITS_COMPRESSION_LEVEL,
    }


def _bit_column(packed: np.ndarray, k: int) -> np.ndarray:
    """Shape (P,) uint8 0/1: bit k of the little-endian packed rows ``packed`` (P, B)."""
    byte, bit = divmod(int(k), 8)
    return (packed[:, byte] >> bit) & 1


def _bit_counts(packed: np.ndarray, S: int) -> np.ndarray:
    """Shape (S,) int64: number of rows with bit k set, for packed rows (P, ceil(S/8)).

    Works on contiguous byte columns, skipping all-zero ones (the undecided table of an exact
    engine, sign vectors never good).
    """
    counts = np.zeros(8 * packed.shape[1], dtype=np.int64)
    columns = np.ascontiguousarray(packed.T)  # one contiguous row per byte column
    for byte in range(packed.shape[1]):
        column = columns[byte]
        if not column.any():
            continue
        for bit in range(8):
            counts[8 * byte + bit] = np.count_nonzero(column & np.uint8(1 << bit))
    return counts[:S]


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
            capacity=json.loads(attr_text(a["capacity"])) if attr_text(a.get("capacity", "")) else None,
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
        if attr_text(f.attrs.get("format", "")) != FORMAT or int(f.attrs.get("format_version", -1)) != (
            FORMAT_VERSION
        ):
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
        Shape (*shape) bool.
    conditioning
        Shape (*shape) float.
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
    reachable: np.ndarray
    singular: np.ndarray
    conditioning: np.ndarray
    sign_strings: tuple[str, ...]
    sign_matrix: np.ndarray
    coverage: np.ndarray
    n_areas: np.ndarray
    undecided: np.ndarray
    rank: np.ndarray
    good_count: np.ndarray
    largest_share: np.ndarray
    n_tested: int
    attrs: dict[str, Any]
    robot_yaml: str
    good_bits: np.ndarray  # (P, ceil(S/8)) uint8, little bit order
    undecided_bits: np.ndarray
    area_signs: np.ndarray  # (K,) sign indices with labels

    @property
    def n_signs(self) -> int:
        return 2**self.n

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
            reachable = np.asarray(f["poses/reachable"][()], dtype=bool)
            singular = np.asarray(f["poses/singular"][()], dtype=bool)
            conditioning = np.asarray(f["poses/conditioning"][()], dtype=float)
            good_bits = np.asarray(f["result/good"][()], dtype=np.uint8)
            undecided_bits = np.asarray(f["result/undecided"][()], dtype=np.uint8)
            for name, arr, want in (
                ("poses/reachable", reachable, shape),
                ("poses/singular", singular, shape),
                ("poses/conditioning", conditioning, shape),
                ("result/good", good_bits, (P, B)),
                ("result/undecided", undecided_bits, (P, B)),
            ):
                if arr.shape != want:
                    raise ResultFileError(f"{path}: {name} has shape {arr.shape}, expected {want}")
            strings = tuple(attr_text(s) for s in f["signs/strings"][()])
            summ = f["summary"]
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            mf = MapFile(
                path=path,
                axes=tuple((a.name, a.file_values, a.unit) for a in axes_m),
                wraps=tuple(a.wraps for a in axes_m),
                shape=shape,
                n=n,
                m=m,
                reachable=reachable,
                singular=singular,
                conditioning=conditioning,
                sign_strings=strings,
                sign_matrix=np.asarray(f["signs/matrix"][()], dtype=np.int8),
                coverage=np.asarray(summ["coverage"][()], dtype=float),
                n_areas=np.asarray(summ["n_areas"][()], dtype=np.int64),
                undecided=np.asarray(summ["undecided"][()], dtype=np.int64),
                rank=np.asarray(summ["rank"][()], dtype=np.int64),
                good_count=np.asarray(summ["good_count"][()], dtype=np.int64),
                largest_share=np.asarray(summ["largest_share"][()], dtype=float),
                n_tested=int(summ.attrs["n_tested"]),
                attrs=attrs,
                robot_yaml=attr_text(f.attrs["robot_yaml"]),
                good_bits=good_bits,
                undecided_bits=undecided_bits,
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
