"""Capacity result files (HDF5, format "rpmap-capacity", format_version 1), and the /capacity group.

The /capacity group is the same in a standalone capacity file (``rpmap capacity``) and in an
areas map (``rpmap areas --capacity``); :func:`create_capacity_group` and
:func:`write_capacity_rows` write it into an open h5py file, so :mod:`rpmap.storage` can reuse
them. With :mod:`rpmap.storage` and :mod:`rpmap.storage_stiffness` the only h5py users.

Layout (P poses of the grid, C order; S = 2**n sign vectors; index rule of :mod:`rpmap.signs`):

- root attrs: format="rpmap-capacity", format_version=1, rpmap_version, created, finished (ISO
  8601 UTC), complete (bool), command, robot_name, robot_path, robot_yaml, n, m, n_signs,
  T_min (n,), T_max (n,) (inf allowed), T_max_eff (n,), max_force_ratio, singular_threshold,
  chunk_size, axes (grid order).
- /grid/<axis>: values in file units (m, deg), attrs unit ("m"|"deg"), wraps.
- /poses/reachable, /poses/singular (*shape) bool, /poses/conditioning (*shape) float64 (unit "1").
- /signs/matrix (S, n) int8, attr index_rule; /signs/strings (S,).
- /capacity/margin (P, S) float32: capacity margin of each sign vector (NaN where not tested:
  unreachable or singular; -inf where J⁺ is rank-deficient); attrs unit, weights (m,), load
  (JSON: F, ball, box), method, tolerances (JSON).
- /capacity/best_sign (P,) int32: sign index of the largest margin (-1 where none is finite),
  attr unit "1"; /capacity/best_margin (P,) float32 (attr unit): that margin.

A file is written as ``OUT.partial`` and renamed when complete.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rpmap import __version__
from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis
from rpmap.storage import attr_text, utc_now

FORMAT = "rpmap-capacity"
FORMAT_VERSION = 1
AREAS_FORMAT = "rpmap-areas"
#: Rows of /capacity/margin per HDF5 chunk (at most; fewer for many sign vectors).
MARGIN_CHUNK_ENTRIES = 1 << 18


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray) and value.dtype.kind in "OS":
        return [attr_text(v) for v in value]
    return value


def create_capacity_group(f: Any, n_poses: int, n_signs: int, attrs: dict[str, Any]) -> None:
    """Create the /capacity datasets (filled with NaN / -1) in the open h5py file ``f``.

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
    )
    for key, value in attrs.items():
        if isinstance(value, dict):
            value = json.dumps(value)
        d.attrs[key] = value
    unit = str(attrs.get("unit", ""))
    b = g.create_dataset("best_sign", shape=(int(n_poses),), dtype=np.int32, fillvalue=-1)
    b.attrs["unit"] = "1"
    b.attrs["meaning"] = "sign index of the largest margin, -1 where none is finite"
    bm = g.create_dataset("best_margin", shape=(int(n_poses),), dtype=np.float32, fillvalue=np.nan)
    bm.attrs["unit"] = unit


def write_capacity_rows(f: Any, start: int, chunk: dict[str, np.ndarray]) -> None:
    """Write the rows [start, start + len) of /capacity from ``chunk`` (see
    :func:`rpmap.capacity.capacity_for_chunk`: margin (p, S), best_sign (p,), best_margin (p,))."""
    stop = int(start) + int(chunk["margin"].shape[0])
    f["capacity/margin"][start:stop] = np.asarray(chunk["margin"], dtype=np.float32)
    f["capacity/best_sign"][start:stop] = np.asarray(chunk["best_sign"], dtype=np.int32)
    f["capacity/best_margin"][start:stop] = np.asarray(chunk["best_margin"], dtype=np.float32)


class CapacityWriter:
    """Writes a standalone capacity file chunk by chunk; ``finalize`` renames it into place."""

    def __init__(
        self,
        path: str | os.PathLike,
        root_attrs: dict[str, Any],
        axes: Sequence[MapAxis],
        sign_matrix: np.ndarray,
        sign_strings: Sequence[str],
        margin_attrs: dict[str, Any],
    ) -> None:
        import h5py

        self.path = Path(path)
        self.partial = Path(f"{self.path}.partial")
        self.shape = tuple(int(a.values.size) for a in axes)
        self.n_poses = math.prod(self.shape)
        self._reachable = np.zeros(self.n_poses, dtype=bool)
        self._singular = np.zeros(self.n_poses, dtype=bool)
        self._conditioning = np.zeros(self.n_poses)
        try:
            self._f = h5py.File(self.partial, "w")
        except OSError as e:
            raise ResultFileError(f"{self.partial}: cannot be written: {e}") from e
        f = self._f
        string = h5py.string_dtype("utf-8")
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["rpmap_version"] = __version__
        f.attrs["created"] = utc_now()
        f.attrs["complete"] = False
        for key, value in root_attrs.items():
            if value is None:
                continue
            if isinstance(value, dict):
                value = json.dumps(value)
            f.attrs[key] = value
        f.attrs["axes"] = np.array([a.name for a in axes], dtype=string)
        for axis in axes:
            d = f.create_dataset(f"grid/{axis.name}", data=axis.file_values)
            d.attrs["unit"] = axis.unit
            d.attrs["wraps"] = bool(axis.wraps)
        from rpmap.signs import INDEX_RULE

        d = f.create_dataset("signs/matrix", data=np.asarray(sign_matrix, dtype=np.int8))
        d.attrs["index_rule"] = INDEX_RULE
        f.create_dataset("signs/strings", data=np.array(list(sign_strings), dtype=string))
        create_capacity_group(f, self.n_poses, len(sign_strings), margin_attrs)

    def write_chunk(
        self,
        start: int,
        reachable: np.ndarray,
        singular: np.ndarray,
        conditioning: np.ndarray,
        chunk: dict[str, np.ndarray],
    ) -> None:
        """Store the poses [start, start + p): masks (p,) and the capacity datasets of the chunk."""
        stop = int(start) + len(reachable)
        self._reachable[start:stop] = reachable
        self._singular[start:stop] = singular
        self._conditioning[start:stop] = conditioning
        write_capacity_rows(self._f, start, chunk)

    def finalize(self) -> Path:
        """Write the pose masks, mark the file complete, close it and move it into place."""
        f = self._f
        f.create_dataset("poses/reachable", data=self._reachable.reshape(self.shape))
        f.create_dataset("poses/singular", data=self._singular.reshape(self.shape))
        c = f.create_dataset("poses/conditioning", data=self._conditioning.reshape(self.shape))
        c.attrs["unit"] = "1"
        f.attrs["finished"] = utc_now()
        f.attrs["complete"] = True
        f.close()
        os.replace(self.partial, self.path)
        return self.path

    def close(self) -> None:
        """Close without finishing (the .partial file stays)."""
        if self._f.id.valid:
            self._f.close()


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

    @property
    def unit(self) -> str:
        return str(self.margin_attrs.get("unit", ""))

    @property
    def load(self) -> dict[str, Any]:
        text = self.margin_attrs.get("load")
        return json.loads(text) if isinstance(text, str) else {}

    def margin(self, k: int) -> np.ndarray:
        """Shape (*shape) float: the margin of sign vector ``k`` (NaN untested)."""
        import h5py

        if not 0 <= int(k) < len(self.sign_strings):
            raise ResultFileError(
                f"{self.path}: sign index {k} out of range [0, {len(self.sign_strings)})"
            )
        try:
            with h5py.File(self.path, "r") as f:
                column = np.asarray(f["capacity/margin"][:, int(k)], dtype=float)
        except (OSError, KeyError) as e:
            raise ResultFileError(f"{self.path}: cannot read /capacity/margin ({e})") from e
        return column.reshape(self.shape)


def read_capacity(path: str | os.PathLike) -> CapacityFile:
    """Read the capacity results of a capacity file or of an areas map with a /capacity group.

    Raises
    ------
    ResultFileError
        Missing, unreadable, foreign, incomplete, damaged, or an areas map without /capacity.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        if Path(f"{path}.partial").exists():
            raise ResultFileError(f"{path} was not completed (interrupted run?)")
        raise ResultFileError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ResultFileError(f"{path}: not a readable HDF5 file (truncated?): {e}") from e
    with f:
        fmt = attr_text(f.attrs.get("format", ""))
        if fmt not in (FORMAT, AREAS_FORMAT):
            raise ResultFileError(f"{path}: not an rpmap capacity or areas file (format {fmt!r})")
        if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
            raise ResultFileError(
                f"{path}: format_version {f.attrs.get('format_version')}, this rpmap reads "
                f"{FORMAT_VERSION}"
            )
        if not bool(f.attrs.get("complete", False)):
            raise ResultFileError(f"{path} was not completed (interrupted run?)")
        if "capacity" not in f:
            raise ResultFileError(
                f"{path}: no capacity results; compute them with rpmap areas --capacity or "
                "rpmap capacity"
            )
        try:
            names = [attr_text(x) for x in f.attrs["axes"]]
            axes, wraps = [], []
            for name in names:
                d = f["grid"][name]
                axes.append((name, np.asarray(d[()], dtype=float), attr_text(d.attrs["unit"])))
                wraps.append(bool(d.attrs.get("wraps", False)))
            shape = tuple(v.size for _, v, _ in axes)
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
            margin_attrs = {k: _plain(v) for k, v in g["margin"].attrs.items()}
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
        except (KeyError, ValueError, TypeError) as e:
            raise ResultFileError(f"{path}: damaged capacity results ({e})") from e
    return CapacityFile(
        path=path,
        format=fmt,
        attrs=attrs,
        margin_attrs=margin_attrs,
        axes=tuple(axes),
        wraps=tuple(wraps),
        shape=shape,
        n=n,
        m=m,
        sign_strings=strings,
        reachable=reachable,
        singular=singular,
        best_sign=best_sign,
        best_margin=best_margin,
    )
