"""One HDF5 base for every rpmap result file: what all its kinds share and guarantee.

Every result file (areas map, capacity, stiffness, trajectory, simulation, design; :data:`KINDS`) has

- root attrs ``format`` (``"rpmap-<kind>"``), ``format_version`` (int), ``rpmap_version``,
  ``complete`` (bool; True only in a finished file), the provenance ``robot_name``,
  ``robot_path``, ``robot_yaml`` (the robot file's text), ``command`` (as typed), ``started`` and
  ``finished`` (ISO 8601 UTC, :func:`utc_now`);
- a ``unit`` attribute on every dataset (``"1"`` for dimensionless values, flags, indices and
  strings; one unit per column, comma-separated, where columns differ; see :func:`label_units`);
- where it has a grid, ``/grid/<axis>`` (values in file units m/deg, attrs ``unit``, ``wraps``)
  and the root attr ``axes`` (grid order): :func:`write_grid`, :func:`read_grid`.

And the netCDF-4 / CF model where it applies (files of this rpmap; older files lack it and still
read), so that ``xarray.open_datatree(path, engine="h5netcdf")`` gives named dimensions:

- the root attr ``Conventions = "CF-1.10"`` (:data:`CONVENTIONS`);
- netCDF dimensions as HDF5 dimension scales: *coordinate variables* (a dataset named like its
  dimension, holding its values: the grid axes ``/<axis>`` in file units, ``/sign`` the sign
  strings, ``/drive`` the drive numbers 1…n, ``/coordinate`` and ``/load`` the coordinate names,
  ``/t`` the time) and *dimensions without a variable* (an empty dataset, no storage, HDF5
  attr ``NAME`` = netCDF's "This is a netCDF dimension but not a netCDF variable."; e.g.
  ``/pose`` for flattened grids, ``/sign_byte`` for packed bits): :func:`add_coordinate`,
  :func:`add_dimension`; every dataset with an axis has each axis attached to its dimension
  (:func:`attach_dimensions`), dimensions live in the root or in the group that alone uses them;
- on every dataset ``units`` in UDUNITS form (``m``, ``degree``, ``N``, ``N m``, ``N/m``,
  ``N m/rad``, ``rad``, ``s``, ``1``; :func:`udunits`) beside the rpmap ``unit``, and a
  ``long_name`` (:func:`label_datasets`). Where the columns of a dataset differ (lengths and
  angles), ``units`` is an array of one UDUNITS string per column (per entry of a stiffness
  matrix); a quantity without a unit (a norm or an eigenvalue mixing N and N m, a weighted norm)
  has no ``units`` and its ``unit`` says why.

A file is never half-written under its final name: it is built as a work file ``OUT.partial``
(or ``OUT.tmp``) and renamed into place when complete (``os.replace``, atomic on one file
system): :func:`write_result` for files written in one go, :func:`start_result`,
:func:`finish_result` and :func:`publish` for the chunked writers of areas and capacity.

:func:`open_result` is the one way a result is opened for reading: every kind refuses a missing,
empty, truncated or non-HDF5 file, a foreign format (or another rpmap kind), a work file, an
incomplete file (``complete`` must be the boolean True: :func:`is_true`), a newer
``format_version`` and soft or external links (:func:`refuse_links`) with the same one-line
:class:`rpmap.errors.ResultFileError` naming the file (and the fix where there is one).

Every dataset HDF5 can filter is written with the Fletcher32 checksum (:func:`create_dataset`);
a read that fails a checksum (or a zlib stream's) becomes ``FILE: dataset X is damaged
(checksum)`` through :func:`damaged`, which every reader's error path uses.
"""

from __future__ import annotations

import datetime as _dt
import io
import math
import os
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import numpy.typing as npt

from rpmap._version import __version__
from rpmap.errors import ResultFileError, RpmapError
from rpmap.grid import MapAxis
from rpmap.outputfile import GuardedFile, atomic_output, write_error

#: Root attr ``Conventions`` of every result file (netCDF-4 / CF model where it applies).
CONVENTIONS = "CF-1.10"
#: HDF5 ``NAME`` of a dimension scale that is a netCDF dimension without a variable (as netCDF-C).
NOT_A_VARIABLE = "This is a netCDF dimension but not a netCDF variable."
#: Attributes of the HDF5 dimension-scale machinery (object references, kept out of copies).
SCALE_ATTRS = frozenset({"CLASS", "NAME", "REFERENCE_LIST", "DIMENSION_LIST"})
#: The pip command that installs the optional xarray support.
XARRAY_EXTRA = 'pip install "rpmap[xarray]"'
#: ``to_xarray`` refuses a result whose arrays (unpacked) would take more memory than this.
XARRAY_MAX_BYTES = 2**30

PARTIAL_SUFFIX = ".partial"
TMP_SUFFIX = ".tmp"
WORK_SUFFIXES = (PARTIAL_SUFFIX, TMP_SUFFIX)
#: What h5py raises on reading a damaged file (a missing key, a wrong type or shape, bad bytes).
READ_ERRORS = (KeyError, ValueError, TypeError, OSError)


@dataclass(frozen=True)
class ResultKind:
    """One kind of result file.

    Attributes
    ----------
    name
        ``"areas"``, ``"capacity"``, ``"stiffness"``, ``"trajectory"``, ``"simulation"`` or
        ``"design"``.
    format
        The root attr ``format``.
    version
        The ``format_version`` this rpmap writes; it reads 1 … version.
    noun
        How messages call such a file ("areas map").
    rerun
        The fix for an interrupted run.
    complete_since
        First ``format_version`` that carries ``complete`` (older files of the kind were renamed
        into place only when finished, so they are complete without it).
    """

    name: str
    format: str
    version: int
    noun: str
    rerun: str
    complete_since: int = 1


KINDS: dict[str, ResultKind] = {
    "areas": ResultKind("areas", "rpmap-areas", 1, "areas map", "rerun with --resume"),
    "capacity": ResultKind(
        "capacity", "rpmap-capacity", 1, "capacity file", "run rpmap capacity again"
    ),
    # version 2: complete, started/finished and a unit on every dataset (version 1 had none)
    "stiffness": ResultKind(
        "stiffness",
        "rpmap-stiffness",
        2,
        "stiffness file",
        "run rpmap stiffness control again",
        complete_since=2,
    ),
    "trajectory": ResultKind(
        "trajectory", "rpmap-trajectory", 1, "trajectory file", "run rpmap trajectory again"
    ),
    "simulation": ResultKind(
        "simulation", "rpmap-simulation", 1, "simulation file", "run rpmap simulate again"
    ),
    "design": ResultKind("design", "rpmap-design", 1, "design file", "rerun with --resume"),
}


#: Directory part of the path of a result held in memory (it names no file on disk).
MEMORY_DIR = Path("<memory>")


def memory_path(path: str | os.PathLike[str]) -> Path:
    """The ``path`` of a result read into memory from ``path`` (its file name under
    :data:`MEMORY_DIR`, for messages; no such file exists)."""
    return MEMORY_DIR / Path(path).name


def open_stored(path: Path, data: bytes | None) -> h5py.File:
    """Open a result for reading again: from ``data`` (a whole file's bytes, a result held in
    memory) when given, else from ``path``."""
    if data is not None:
        return h5py.File(io.BytesIO(data), "r")
    return h5py.File(path, "r")


def utc_now() -> str:
    """The current time as stored in every result file (ISO 8601, UTC, seconds)."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def partial_path(out_path: str | os.PathLike) -> Path:
    """The work file of a result being written: ``OUT.partial``."""
    return Path(str(out_path) + PARTIAL_SUFFIX)


def tmp_path(out_path: str | os.PathLike) -> Path:
    """The final layout being written before the rename: ``OUT.tmp``."""
    return Path(str(out_path) + TMP_SUFFIX)


def string_dtype() -> Any:
    """The HDF5 string type of every text dataset and text-array attribute (UTF-8)."""
    return h5py.string_dtype("utf-8")


def attr_text(value: Any) -> str:
    """An HDF5 string attribute or element as str (h5py gives bytes or str)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return str(value)


def plain(value: Any) -> Any:
    """An HDF5 attribute as plain Python: text as str, arrays of text as a tuple of str, numpy
    scalars as Python numbers, other arrays as a copy."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in ("O", "S"):
            return tuple(attr_text(v) for v in value)
        return value.copy()
    if isinstance(value, np.generic):
        return value.item()
    return value


def plain_attrs(obj: Any) -> dict[str, Any]:
    """Every attribute of an h5py object through :func:`plain`."""
    return {k: plain(v) for k, v in obj.attrs.items()}


def units_per_column(units: Sequence[str], suffix: str = "") -> str:
    """``("m", "deg")`` → ``"m, deg"``: the ``unit`` of a dataset whose columns differ."""
    return ", ".join(u + suffix for u in units)


def write_grid(f: h5py.Group, axes: Sequence[MapAxis]) -> None:
    """``/grid/<axis>`` (file units, attrs unit, wraps), the root attr ``axes`` and the root
    coordinate variable ``/<axis>`` of each axis (the same values), ``/grid/<axis>`` attached
    to it."""
    f.attrs["axes"] = np.array([a.name for a in axes], dtype=string_dtype())
    g = f.require_group("grid")
    for axis in axes:
        c = add_coordinate(f, axis.name, axis.file_values, axis.unit, f"grid axis {axis.name}")
        c.attrs["wraps"] = bool(axis.wraps)
        d = create_dataset(g, axis.name, data=axis.file_values)
        d.attrs["unit"] = axis.unit
        d.attrs["wraps"] = bool(axis.wraps)
        d.attrs["long_name"] = f"grid axis {axis.name}"
        attach_dimensions(d, (axis.name,))


def grid_dimensions(f: h5py.Group) -> tuple[str, ...]:
    """The dimension names of the grid written by :func:`write_grid` (the root attr ``axes``)."""
    return tuple(attr_text(x) for x in f.attrs["axes"])


def udunits(unit: str) -> str | np.ndarray | None:
    """The UDUNITS ``units`` of an rpmap ``unit`` string.

    ``"deg"`` → ``"degree"`` (also in ``deg/s``), ``"N·m"`` → ``"N m"``, counts (``"poses"``)
    → ``"1"``, ``"(N)^2"`` → ``"N^2"``, a qualifier is dropped (``"deg (motor)"`` → ``"degree"``); per-column units (``"m, deg"``; rows of a matrix
    separated by ``;``) give one string if all agree, else an array of them (one per column, or
    (rows, columns)). None for a quantity without a unit (``"SI, mixed: …"``, ``"weighted …"``).
    """
    text = str(unit).strip()
    if text.startswith(("SI, mixed", "weighted")):
        return None
    squared = text.startswith("(") and text.endswith(")^2")
    if squared:
        text = text[1:-3]
    rows = [[_udunits_one(u, squared) for u in row.split(",")] for row in text.split(";")]
    flat = {u for row in rows for u in row}
    if len(flat) == 1:
        return flat.pop()
    if squared or any(len(row) != len(rows[0]) for row in rows):
        return None  # the square of a sum of mixed units has none
    values = rows[0] if len(rows) == 1 else rows
    return np.array(values, dtype=string_dtype())


def _udunits_one(unit: str, squared: bool = False) -> str:
    unit = unit.strip()
    if unit.endswith(")") and "(" in unit and not unit.startswith("("):
        unit = unit[: unit.rindex("(")]  # a qualifier: "deg (motor)" is in degrees
    words = unit.replace("·", " ").split()
    if words in (["poses"], [""], []):
        return "1"
    out = " ".join(words)
    out = out.replace("deg", "degree") if "degree" not in out else out
    if squared:
        out = " ".join(f"{w}^2" for w in out.split())
    return out


def add_coordinate(
    group: h5py.Group, name: str, values: Any, unit: str, long_name: str
) -> h5py.Dataset:
    """A netCDF coordinate variable ``group/name``: the dimension ``name`` with its values
    (numbers or str), attrs unit, units (:func:`udunits`), long_name."""
    values = np.asarray(values)
    text = values.dtype.kind in ("U", "O", "S")
    if text:  # fixed-length UTF-8; ``_Encoding`` makes netCDF readers give str, not bytes
        encoded = [attr_text(v).encode("utf-8") for v in values.reshape(-1)]
        length = max([1, *(len(v) for v in encoded)])
        values = np.array(encoded, dtype=h5py.string_dtype("utf-8", length))
    d = group.create_dataset(name, data=values)
    if text:
        d.attrs["_Encoding"] = "utf-8"
    d.make_scale(name)
    d.attrs["unit"] = unit
    units = udunits(unit)
    if units is not None:
        d.attrs["units"] = units
    d.attrs["long_name"] = long_name
    return d


def add_dimension(group: h5py.Group, name: str, size: int, long_name: str) -> h5py.Dataset:
    """A netCDF dimension ``name`` of ``size`` without a variable: an empty dataset (no storage
    is allocated) made a dimension scale named as netCDF-C names such scales."""
    d = group.create_dataset(name, shape=(int(size),), dtype=np.float32)
    d.make_scale(f"{NOT_A_VARIABLE}{int(size):10d}")
    d.attrs["unit"] = "1"
    d.attrs["units"] = "1"
    d.attrs["long_name"] = long_name
    return d


def add_sign_dimensions(f: h5py.File, sign_strings: Sequence[str], n: int) -> None:
    """The root coordinate variables ``/sign`` (S,) (the sign strings, index rule of
    :mod:`rpmap.signs`) and ``/drive`` (n,) (drive numbers 1…n, the robot file's leg order)."""
    add_coordinate(f, "sign", list(sign_strings), "1", "sign vector of the drive forces")
    add_coordinate(
        f, "drive", np.arange(1, int(n) + 1, dtype=np.int32), "1", "drive number (leg order)"
    )


def add_pose_dimension(f: h5py.File, n_poses: int) -> None:
    """The root dimension ``/pose`` (P,): the grid flattened in C order."""
    add_dimension(f, "pose", n_poses, "pose index of the grid flattened in C order")


def find_dimension(obj: h5py.HLObject, name: str) -> h5py.Dataset:
    """The dimension scale ``name`` seen from ``obj``: in its group or the nearest ancestor."""
    group = obj if isinstance(obj, h5py.Group) else obj.parent
    while True:
        found = group.get(name)
        if isinstance(found, h5py.Dataset) and found.is_scale:
            return found
        if group.name == "/":
            raise KeyError(f"no dimension {name!r} above {obj.name}")
        group = group.parent


def attach_dimensions(dataset: h5py.Dataset, dims: Sequence[str]) -> None:
    """Attach axis i of ``dataset`` to the dimension ``dims[i]`` (:func:`find_dimension`)."""
    if len(dims) != dataset.ndim:
        raise ValueError(f"{dataset.name}: {dataset.ndim} axes, dimensions {tuple(dims)}")
    for axis, name in enumerate(dims):
        scale = find_dimension(dataset, name)
        if scale.shape[0] != dataset.shape[axis]:
            raise ValueError(
                f"{dataset.name}: axis {axis} has {dataset.shape[axis]} entries, dimension "
                f"{name} {scale.shape[0]}"
            )
        dataset.dims[axis].attach_scale(scale)


def attached_dimensions(dataset: h5py.Dataset) -> tuple[str, ...]:
    """The names of the dimensions attached to ``dataset``'s axes ("" where none is)."""
    return tuple(d[0].name.rsplit("/", 1)[-1] if len(d) else "" for d in dataset.dims)


def copy_group(source: h5py.Group, dest: h5py.Group, name: str) -> h5py.Group:
    """Copy ``source`` (another file's group) to ``dest/name`` with its attributes, and attach
    every copied dataset to the dimensions of the same names seen from it in the destination
    (HDF5's copy cannot carry dimension scales across files)."""
    dest.copy(source, dest, name=name, without_attrs=True)
    copied = dest[name]

    def copy_attrs(src_obj: Any, dst_obj: Any) -> None:
        for key, value in src_obj.attrs.items():
            if key not in SCALE_ATTRS:
                dst_obj.attrs[key] = value

    copy_attrs(source, copied)

    def visit(rel: str, src_obj: Any) -> None:
        dst_obj = copied[rel]
        copy_attrs(src_obj, dst_obj)
        if isinstance(src_obj, h5py.Dataset) and "DIMENSION_LIST" in src_obj.attrs:
            attach_dimensions(dst_obj, attached_dimensions(src_obj))

    source.visititems(visit)
    return copied


def label_datasets(
    f: h5py.File,
    units: Mapping[str, str] | None = None,
    long_names: Mapping[str, str] | None = None,
) -> None:
    """Give every dataset its ``unit`` (when it has none: ``units[path]``, else ``"1"``),
    ``units`` (:func:`udunits` of the unit) and ``long_name`` (``long_names[path]``, else the
    path); set the root attr ``Conventions``."""
    label_units(f, units)
    long_names = long_names or {}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            if "units" not in obj.attrs:
                value = udunits(attr_text(obj.attrs["unit"]))
                if isinstance(value, np.ndarray) and obj.shape[obj.ndim - value.ndim :] != (
                    value.shape
                ):
                    value = None  # per-column units of a quantity without columns (a norm)
                if value is not None:
                    obj.attrs["units"] = value
            if "long_name" not in obj.attrs:
                obj.attrs["long_name"] = long_names.get(name, name)

    f.visititems(visit)
    f.attrs["Conventions"] = CONVENTIONS


#: One xarray variable as ``xarray.Dataset`` takes it: (dims, values, attrs).
XarrayVariable = tuple[str | tuple[str, ...], npt.ArrayLike, dict[str, Any]]


def variable_attrs(unit: str, long_name: str) -> dict[str, Any]:
    """The attrs of an xarray variable: ``units`` (:func:`udunits`; left out when the unit is
    unknown or there is none), ``long_name`` and the rpmap ``unit``."""
    attrs: dict[str, Any] = {"long_name": long_name}
    if str(unit).strip():
        units = udunits(unit)
        if units is not None:
            attrs["units"] = units.tolist() if isinstance(units, np.ndarray) else units
        attrs["unit"] = str(unit)
    return attrs


def check_xarray_size(path: Any, n_bytes: int, max_bytes: int) -> None:
    """ResultFileError (one line) when ``to_xarray`` of ``path`` would need more than
    ``max_bytes``."""
    if n_bytes > max_bytes:
        raise ResultFileError(
            f"{path}: to_xarray would hold {n_bytes / 1e9:.2f} GB in memory (limit "
            f"{max_bytes / 1e9:.2f} GB, max_bytes); read it in parts with the rpmap.io reader"
        )


def require_xarray() -> Any:
    """The xarray module (imported here, lazily); RpmapError naming the pip extra if missing."""
    try:
        import xarray
    except ImportError as e:
        raise RpmapError(f"xarray is not installed; {XARRAY_EXTRA}") from e
    return xarray


def read_grid(f: h5py.File, where: str) -> tuple[MapAxis, ...]:
    """The grid written by :func:`write_grid` (SI values); ResultFileError if damaged."""
    try:
        axes = []
        for name in (attr_text(x) for x in f.attrs["axes"]):
            d = f["grid"][name]
            unit = attr_text(d.attrs["unit"])
            values = np.asarray(d[()], dtype=float)
            if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
                raise ResultFileError(
                    f"{where}: grid axis {name} must be a non-empty list of finite numbers"
                )
            angular = unit == "deg"
            axes.append(
                MapAxis(
                    name=name,
                    values=np.radians(values) if angular else values,
                    angular=angular,
                    wraps=bool(d.attrs.get("wraps", False)),
                )
            )
    except READ_ERRORS as e:
        raise damaged(where, "grid", e) from e
    return tuple(axes)


def set_attrs(obj: h5py.HLObject, attrs: Mapping[str, Any], json_text: Any = None) -> None:
    """Store ``attrs`` on ``obj``: None is left out, lists/tuples of str become string arrays,
    and values ``json_text`` accepts become JSON text (``json_text(value) -> str | None``)."""
    for key, value in attrs.items():
        if value is None:
            continue
        text = json_text(value) if json_text is not None else None
        if text is not None:
            value = text
        elif isinstance(value, list | tuple) and value and all(isinstance(v, str) for v in value):
            value = np.array(value, dtype=string_dtype())
        obj.attrs[key] = value


def start_result(f: h5py.File, kind: str) -> None:
    """The root attrs every result starts with: format, version, rpmap_version, started,
    finished "" and complete False (the provenance is the writer's)."""
    k = KINDS[kind]
    f.attrs["format"] = k.format
    f.attrs["format_version"] = k.version
    f.attrs["rpmap_version"] = __version__
    f.attrs["started"] = utc_now()
    f.attrs["finished"] = ""
    f.attrs["complete"] = False


def label_units(f: h5py.File, units: Mapping[str, str] | None = None) -> None:
    """Give every dataset without a ``unit`` attribute ``units[path]``, else ``"1"``."""
    units = units or {}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset) and "unit" not in obj.attrs:
            obj.attrs["unit"] = units.get(name, "1")

    f.visititems(visit)


def finish_result(
    f: h5py.File,
    units: Mapping[str, str] | None = None,
    long_names: Mapping[str, str] | None = None,
) -> None:
    """Label the units and long names left (:func:`label_datasets`), set ``finished`` and
    ``complete``."""
    label_datasets(f, units, long_names)
    f.attrs["finished"] = utc_now()
    f.attrs["complete"] = True


def publish(work: Path, out_path: str | os.PathLike) -> Path:
    """Rename the finished (and closed) work file ``work`` to ``out_path`` (atomic)."""
    try:
        os.replace(work, out_path)
    except OSError as e:
        raise write_error(out_path, e) from e
    return Path(out_path)


def create_file(path: Path, mode: str = "w", **kwargs: Any) -> h5py.File:
    """A new (overwritten, ``mode="w"``) or an existing (``"r+"``) HDF5 file to write, through a
    :class:`rpmap.outputfile.GuardedFile`: a write that fails is raised by :func:`check_written`
    as one line, and HDF5 never sees it (it would crash the process on closing the file).

    Raises
    ------
    OutputFileError
        When the file cannot be created or opened for writing.
    """
    try:
        guard = GuardedFile(path, mode)
    except OSError as e:
        raise write_error(path, e) from e
    try:
        f = h5py.File(guard, mode, **kwargs)
    except BaseException:
        guard.close()
        raise
    f._rpmap_guard = guard
    return f


def close_file(f: h5py.File, check: bool = True) -> None:
    """Close ``f`` (a file of :func:`create_file`) and its file object; then, with ``check``,
    :func:`check_written`."""
    f.close()
    guard = getattr(f, "_rpmap_guard", None)
    if guard is not None:
        guard.close()
    if check:
        check_written(f)


def check_written(f: h5py.File) -> None:
    """Raise the first failed write to ``f`` (a file of :func:`create_file`) as one line
    (:class:`rpmap.errors.OutputFileError` naming the file and the cause); call it after a flush
    or a close."""
    guard = getattr(f, "_rpmap_guard", None)
    if guard is not None:
        guard.check()


@contextmanager
def new_file(path: Path, **kwargs: Any) -> Iterator[h5py.File]:
    """``with new_file(OUT.tmp) as f:`` — a new HDF5 file (:func:`create_file`), closed and
    checked (:func:`check_written`) when the block ends. On any error the file is closed and
    removed; an HDF5 error that follows a failed write of the file (HDF5 reading back what the
    guard dropped: "address past end of allocation", "filter returned failure") is raised as that
    write's one-line :class:`rpmap.errors.OutputFileError` instead.
    """
    f = create_file(path, **kwargs)
    try:
        with f:
            yield f
        close_file(f)
    except BaseException as e:
        close_file(f, check=False)
        path.unlink(missing_ok=True)
        if isinstance(e, Exception) and not isinstance(e, RpmapError):
            check_written(f)
        raise


#: Target bytes of one chunk of a checksummed dataset (:func:`create_dataset`).
CHUNK_BYTES = 1 << 20


def create_dataset(group: h5py.Group, name: str, **kwargs: Any) -> h5py.Dataset:
    """``group.create_dataset(name, **kwargs)`` with the Fletcher32 checksum wherever HDF5 allows
    it (a fixed-size type and at least one dimension; not text, not scalars): a reader of a
    damaged chunk gets an error (:data:`CHECKSUM_ERROR`), not wrong numbers. Values are the same.

    A checksum needs a chunked layout; unless the caller gives ``chunks``, a chunk spans every
    axis but the first and about :data:`CHUNK_BYTES` of rows (h5py's own guess splits every axis,
    and its edge chunks, allocated whole, made a 5⁶ float64 grid 2.5 times its size)."""
    data = kwargs.get("data")
    array = None if data is None else np.asarray(data)
    shape = kwargs.get("shape", None if array is None else array.shape)
    dtype = np.dtype(kwargs.get("dtype", None if array is None else array.dtype))
    if shape is not None and len(shape) > 0 and dtype.kind not in ("O", "U"):
        kwargs.setdefault("fletcher32", True)
        if "chunks" not in kwargs and "maxshape" not in kwargs and all(int(k) > 0 for k in shape):
            row_bytes = dtype.itemsize * math.prod(int(k) for k in shape[1:])
            rows = min(int(shape[0]), max(1, CHUNK_BYTES // max(1, row_bytes)))
            kwargs["chunks"] = (rows, *(int(k) for k in shape[1:]))
    return group.create_dataset(name, **kwargs)


@contextmanager
def write_result(
    out_path: str | os.PathLike, kind: str, long_names: Mapping[str, str] | None = None
) -> Iterator[h5py.File]:
    """``with write_result(OUT, kind) as f:`` — ``f`` is a new HDF5 file with the root attrs of
    :func:`start_result`, built in memory; on leaving the block it is finished
    (:func:`finish_result` with ``long_names``), written to the work file ``OUT.partial`` (which
    exists from the start: a reader of OUT meanwhile is told the run is not complete) and renamed
    to OUT (:func:`rpmap.outputfile.atomic_output`). On an error nothing is left and OUT is as it
    was.

    HDF5 itself never writes to disk here: a write that fails (full disk, ``ulimit -f``) is an
    ordinary OSError of Python's file, one line (:func:`rpmap.outputfile.write_error`) — HDF5
    crashes the process when its own writes fail.
    """
    with atomic_output(out_path, "wb", work=partial_path(out_path)) as fh:
        image = io.BytesIO()
        with h5py.File(image, "w") as f:
            start_result(f, kind)
            yield f
            finish_result(f, long_names=long_names)
        fh.write(image.getbuffer())


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def is_true(value: Any) -> bool:
    """True only for a stored boolean True (``complete``): the text ``'false'``, 1 or an array
    are not."""
    return isinstance(value, bool | np.bool_) and bool(value)


def refuse_links(f: h5py.File, path: str | os.PathLike) -> None:
    """Refuse soft and external links (rpmap writes neither): a link to another file, or a loop
    of soft links, is a forged or foreign file, never followed."""

    def visit(name: str, link: Any) -> str | None:  # a non-None value ends the visit
        if isinstance(link, h5py.ExternalLink):
            return f"/{name} is a link to another file ({link.filename}), not data"
        if isinstance(link, h5py.SoftLink):
            return f"/{name} is a soft link (to {link.path}), not data"
        return None

    found = f.visititems_links(visit)
    if found is not None:
        raise ResultFileError(f"{path}: {found}; a forged or foreign file")


def damaged_dataset(path: str | os.PathLike) -> tuple[str, str] | None:
    """The first dataset of ``path`` whose filtered data does not read back, and why
    (``"checksum"`` for a Fletcher32 failure, ``"zlib checksum"`` for gzip data that does not
    decode — the bit tables and labels, written as zlib streams — else ``"compressed data"``);
    None if all do."""
    found: list[tuple[str, str]] = []

    def visit(name: str, obj: Any) -> Any:
        if isinstance(obj, h5py.Dataset) and (obj.fletcher32 or obj.compression):
            try:
                for block in obj.iter_chunks() if obj.chunks else [()]:
                    obj[block]
            except OSError:
                why = "checksum" if obj.fletcher32 else "compressed data"
                found.append((name, "zlib checksum" if obj.compression == "gzip" else why))
                return True
        return None

    try:
        with h5py.File(path, "r") as f:
            f.visititems(visit)
    except OSError:
        return None
    return found[0] if found else None


def damaged(path: str | os.PathLike, noun: str, error: BaseException) -> ResultFileError:
    """The one-line error of a result file that fails while being read: ``FILE: dataset X is
    damaged (checksum)`` when a dataset's checksum (or compression) filter fails, else ``FILE:
    damaged NOUN (CAUSE)``."""
    if isinstance(error, OSError) and "filter" in str(error):
        bad = damaged_dataset(path)
        if bad is not None:
            return ResultFileError(f"{path}: dataset {bad[0]} is damaged ({bad[1]})")
    return ResultFileError(f"{path}: damaged {noun} ({_one_line(error)})")


def open_result(path: str | os.PathLike, kind: str | Sequence[str]) -> h5py.File:
    """Open a finished result file of ``kind`` (or of one of several kinds) for reading.

    Returns the open h5py file (use it in a ``with`` block).

    Raises
    ------
    ResultFileError
        One line naming the file: missing, empty, not HDF5 or truncated, another format or rpmap
        kind, a ``.partial``/``.tmp`` work file, not complete, or a newer ``format_version``.
    """
    kinds = [KINDS[k] for k in ((kind,) if isinstance(kind, str) else kind)]
    first = kinds[0]
    noun = " or ".join(k.noun for k in kinds)
    path = Path(path)
    for suffix in WORK_SUFFIXES:
        if path.name.endswith(suffix) and len(path.name) > len(suffix):
            raise ResultFileError(
                f"{path}: the work file of a run that was not completed (interrupted run?), not "
                f"a result; {first.rerun}"
            )
    if not path.exists():
        if any(Path(str(path) + s).exists() for s in WORK_SUFFIXES):
            raise ResultFileError(f"{path} was not completed (interrupted run?); {first.rerun}")
        raise ResultFileError(f"{path}: no such file")
    if path.is_file() and path.stat().st_size == 0:
        raise ResultFileError(f"{path}: empty file (0 bytes), not an rpmap {noun}")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ResultFileError(
            f"{path}: not a readable HDF5 file (truncated?): {_one_line(e)}"
        ) from e
    try:
        fmt = attr_text(f.attrs.get("format", ""))
        matching = [k for k in kinds if k.format == fmt]
        if not matching:
            other = [k for k in KINDS.values() if k.format == fmt]
            if other:
                raise ResultFileError(f"{path}: an rpmap {other[0].noun}, not an rpmap {noun}")
            raise ResultFileError(f"{path}: not an rpmap {noun} (format {fmt!r})")
        found = matching[0]
        raw = f.attrs.get("format_version", None)
        try:
            version = int(raw)
        except (TypeError, ValueError):
            version = -1
        if version > found.version:
            raise ResultFileError(
                f"{path}: format_version {version} is newer than this rpmap reads "
                f"({found.version}); update rpmap"
            )
        if version < 1:
            raise ResultFileError(
                f"{path}: format_version {raw!r}, this rpmap reads 1 to {found.version}"
            )
        if version >= found.complete_since and not is_true(f.attrs.get("complete", False)):
            raise ResultFileError(f"{path} was not completed (interrupted run?); {found.rerun}")
        refuse_links(f, path)
    except ResultFileError:
        f.close()
        raise
    except READ_ERRORS as e:
        f.close()
        raise ResultFileError(f"{path}: damaged {noun} ({_one_line(e)})") from e
    return f


__all__ = [
    "CONVENTIONS",
    "KINDS",
    "MEMORY_DIR",
    "NOT_A_VARIABLE",
    "PARTIAL_SUFFIX",
    "READ_ERRORS",
    "SCALE_ATTRS",
    "TMP_SUFFIX",
    "XARRAY_EXTRA",
    "XARRAY_MAX_BYTES",
    "XarrayVariable",
    "ResultKind",
    "add_coordinate",
    "add_dimension",
    "add_pose_dimension",
    "add_sign_dimensions",
    "attach_dimensions",
    "attached_dimensions",
    "attr_text",
    "create_dataset",
    "damaged",
    "damaged_dataset",
    "check_written",
    "close_file",
    "check_xarray_size",
    "copy_group",
    "create_file",
    "find_dimension",
    "finish_result",
    "is_true",
    "grid_dimensions",
    "label_datasets",
    "label_units",
    "memory_path",
    "new_file",
    "open_stored",
    "open_result",
    "partial_path",
    "plain",
    "plain_attrs",
    "publish",
    "read_grid",
    "refuse_links",
    "require_xarray",
    "set_attrs",
    "start_result",
    "string_dtype",
    "tmp_path",
    "udunits",
    "units_per_column",
    "variable_attrs",
    "utc_now",
    "write_grid",
    "write_result",
]


class ordered_map:
    """``with ordered_map(n) as run_all: run_all(fn, items)`` yields fn(item) in order, computed by
    ``n`` threads (a few items ahead, so memory stays bounded); in this thread when n ≤ 1."""

    def __init__(self, n_threads: int) -> None:
        self.n_threads = max(1, int(n_threads))
        self._pool: ThreadPoolExecutor | None = None

    def __enter__(self) -> Callable[[Callable[[Any], Any], Iterable[Any]], Iterator[Any]]:
        if self.n_threads > 1:
            self._pool = ThreadPoolExecutor(self.n_threads)
        return self.run_all

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run_all(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        if self._pool is None:
            yield from map(fn, items)
            return
        pending: deque = deque()
        for item in items:
            pending.append(self._pool.submit(fn, item))
            if len(pending) >= 2 * self.n_threads:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()


def write_deflated(
    ds: h5py.Dataset,
    start: int,
    values: np.ndarray,
    run_all: Callable[[Callable[[Any], Any], Iterable[Any]], Iterator[Any]],
    level: int,
    skip_zero: bool = False,
) -> None:
    """Write rows [start, start + len(values)) of the gzip-chunked dataset ``ds`` (P, ...).

    The HDF5 chunks lying wholly in these rows are compressed by ``run_all`` (threads: zlib
    releases the GIL, where h5py's own filter runs one chunk at a time) at ``level`` — the
    dataset's gzip level, no other filter — and written as they are stored; the grid's last chunk
    is padded with the dataset's fill value, as HDF5 pads it. ``skip_zero``: all-zero chunks are
    left unwritten (they read as a fill value of 0). The rows of a chunk shared with the rows
    before or after go through h5py (the file's chunk cache keeps that chunk until it is complete).
    """
    P = ds.shape[0]
    stop = start + values.shape[0]
    c = ds.chunks[0]
    first = -(-start // c)
    last = -(-P // c) if stop == P else stop // c
    if last <= first:
        ds[start:stop] = values
        return
    a, b = first * c, min(last * c, P)
    if start < a:
        ds[start:a] = values[: a - start]
    if b < stop:
        ds[b:stop] = values[b - start :]
    _deflate_chunks(ds, range(first, last), lambda r0, r1: values[r0 - start : r1 - start],
                    run_all, level, skip_zero)  # fmt: skip


def write_deflated_rows(
    ds: h5py.Dataset,
    read_rows: Callable[[int, int], np.ndarray],
    run_all: Callable[[Callable[[Any], Any], Iterable[Any]], Iterator[Any]],
    level: int,
) -> None:
    """Write the whole gzip-chunked dataset ``ds`` (P, ...) as :func:`write_deflated` does, each
    HDF5 chunk's rows read by ``read_rows(a, b)`` in the thread that compresses it: reading (a
    work file: ``pread`` and CRC32, which release the GIL) overlaps the compression, and only a
    few chunks are in memory at once."""
    _deflate_chunks(ds, range(-(-ds.shape[0] // ds.chunks[0])), read_rows, run_all, level, False)


def _deflate_chunks(
    ds: h5py.Dataset,
    chunks: range,
    read_rows: Callable[[int, int], np.ndarray],
    run_all: Callable[[Callable[[Any], Any], Iterable[Any]], Iterator[Any]],
    level: int,
    skip_zero: bool,
) -> None:
    """Compress the whole HDF5 chunks ``chunks`` of ``ds`` (their rows from ``read_rows``) by
    ``run_all`` and write them as stored; the grid's last chunk padded with the fill value."""
    P = ds.shape[0]
    c = ds.chunks[0]
    fill = np.asarray(ds.fillvalue, dtype=ds.dtype)

    def deflate(j: int) -> bytes | None:
        rows = read_rows(j * c, min((j + 1) * c, P))
        if skip_zero and not rows.any():
            return None
        rows = np.ascontiguousarray(rows, dtype=ds.dtype)
        if rows.shape[0] < c:
            pad = np.full((c - rows.shape[0], *rows.shape[1:]), fill, dtype=ds.dtype)
            rows = np.concatenate([rows, pad])
        return zlib.compress(rows.data, level)

    for j, blob in zip(chunks, run_all(deflate, chunks), strict=True):
        if blob is not None:
            ds.id.write_direct_chunk((j * c,) + (0,) * (ds.ndim - 1), blob)
