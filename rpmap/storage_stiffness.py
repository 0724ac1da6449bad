"""Stiffness result files (HDF5, format "rpmap-stiffness", format_version 1): h5py for stiffness.

Kept beside :mod:`rpmap.storage` (the map files) so that the two formats evolve separately; the
only h5py users are these two modules. Layout (P poses, n drives, m coordinates, D directions):

- root attrs: format, format_version, rpmap_version, created (ISO 8601 UTC), command, robot_name,
  robot_path, robot_yaml, task, condition_on, criterion, n, m, n_equations, coordinates,
  coordinate_units, F_e_unit, T_max (n,), k_phi (n,), gear_ratio (n,), singular_threshold,
  status_names, summary (the printed summary), and when given the task's parameters k,
  K_target and ``circle`` = [cx, cy, R, N] (m) of a ``--circle`` run.
- /poses/values (P, m) in file units (m, deg), attr ``coordinates`` (file names, e.g. psi_deg);
  with a grid also root attr ``axes`` and /grid/<axis> (file units, attr unit) and root attr
  ``shape``: poses are the C-order flattening of the grid.
- /result/status (P,) int8 (attr names), /result/T (P, n) (attr unit per drive), /result/F_e (P, m),
  /result/K_Xa, /result/K_Xp, /result/K_X (P, m, m), /result/eigenvalues (P, m),
  /result/positive_definite (P,) bool, /result/objective (P,), /result/direction (P, m) (only for
  max-directional). NaN where not solved.
- optional /directional/directions (D, m) unit vectors and /directional/K_S (P, D) (K_S of the
  resulting K_X along each direction), /directional/sweep (P, D) (K_S maximised along each).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from rpmap import __version__
from rpmap.errors import ResultFileError
from rpmap.storage import attr_text, utc_now

FORMAT = "rpmap-stiffness"
FORMAT_VERSION = 1


def write_stiffness_file(
    path: str | os.PathLike,
    attrs: dict[str, Any],
    poses_file_units: np.ndarray,
    datasets: dict[str, np.ndarray],
    grid: dict[str, tuple[np.ndarray, str]] | None = None,
    coordinate_file_names: tuple[str, ...] = (),
) -> None:
    """Write one stiffness result file (layout in the module docstring), atomically.

    Parameters
    ----------
    attrs
        Root attributes (strings, numbers, arrays; dicts/lists of str are stored as JSON text).
    poses_file_units
        (P, m) poses in m / deg.
    datasets
        Paths below the root (``"result/K_X"``, ``"directional/K_S"``) to arrays.
    grid
        Optional ``{axis name: (values in file units, unit)}`` in grid order.
    """
    import h5py

    tmp = f"{os.fspath(path)}.tmp"
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["rpmap_version"] = __version__
            f.attrs["created"] = utc_now()
            for key, value in attrs.items():
                if value is None:
                    continue
                if isinstance(value, dict):
                    value = json.dumps(value)
                elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
                    value = np.array(value, dtype=h5py.string_dtype("utf-8"))
                f.attrs[key] = value
            d = f.create_dataset("poses/values", data=np.asarray(poses_file_units, dtype=float))
            d.attrs["coordinates"] = np.array(
                coordinate_file_names, dtype=h5py.string_dtype("utf-8")
            )
            if grid is not None:
                f.attrs["axes"] = np.array(list(grid), dtype=h5py.string_dtype("utf-8"))
                f.attrs["shape"] = np.array([len(v) for v, _ in grid.values()], dtype=np.int64)
                for name, (values, unit) in grid.items():
                    g = f.create_dataset(f"grid/{name}", data=np.asarray(values, dtype=float))
                    g.attrs["unit"] = unit
            for name, data in datasets.items():
                f.create_dataset(name, data=data)
        os.replace(tmp, path)
    except OSError as e:
        raise ResultFileError(f"{path}: cannot be written: {e}") from e


@dataclass(frozen=True)
class StiffnessFile:
    """A stiffness result file read back: root ``attrs`` and every dataset by path."""

    path: str
    attrs: dict[str, Any]
    data: dict[str, np.ndarray]

    @property
    def status_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.attrs["status_names"])

    @property
    def shape(self) -> tuple[int, ...] | None:
        """Grid shape, or None for a list of poses."""
        s = self.attrs.get("shape")
        return None if s is None else tuple(int(v) for v in s)


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray) and value.dtype.kind in "OS":
        return [attr_text(v) for v in value]
    return value


def read_stiffness_file(path: str | os.PathLike) -> StiffnessFile:
    """Read a file written by :func:`write_stiffness_file`; ResultFileError if it is not one."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise ResultFileError(
                    f"{path}: not an rpmap stiffness file (format {f.attrs.get('format')!r})"
                )
            if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
                raise ResultFileError(
                    f"{path}: format_version {f.attrs.get('format_version')} is not "
                    f"{FORMAT_VERSION}; this rpmap cannot read it"
                )
            attrs = {k: _plain(v) for k, v in f.attrs.items()}
            data: dict[str, np.ndarray] = {}

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    data[name] = obj[()]

            f.visititems(visit)
    except OSError as e:
        raise ResultFileError(f"{path}: cannot be read as HDF5 ({e})") from e
    return StiffnessFile(path=os.fspath(path), attrs=attrs, data=data)
