"""HDF5 file of one work-cycle analysis (``rpmap trajectory``): format "rpmap-trajectory", v1.

Layout (P samples, m coordinates, n drives; every dataset has a ``unit`` attribute — one unit
per column, as a comma-separated string, where columns differ):

- ``/t`` (P,) s (the point index, unit "1", for a quasi-static cycle)
- ``/X`` (P, m) pose in FILE units (m, deg); ``/Xd`` (P, m) m/s, deg/s; ``/Xdd`` (P, m) m/s², deg/s²
- ``/F_e``, ``/F_D``, ``/F_X`` (P, m) N, N m: external load, reduced dynamic force (A.7), their sum
- ``/T_a`` (P, n) drive forces (N or N m per drive; NaN where not solved)
- ``/status`` (P,) int8: 0 solved, 1 infeasible, 2 undecided (attr ``names``)
- ``/sign_index`` (P,) int64: sign vector used at each point (−1: none works); ``/rho`` (P,) the
  exact robustness radius of F_X (units of F_X); ``/conditioning`` (P,) σ_min/σ_max of J⁺
- ``/signs/feasible`` (K,) strings of every sign vector feasible along the whole cycle;
  ``/signs/objective`` (K,) their objective values; ``/signs/intervals`` (I, 3) int64
  rows (start, stop, sign_index)
- ``/areas/inside`` (P,) bool: the point's nearest grid pose lies in the map area used,
  ``/areas/good`` (P,) bool: it is good for the sign used, ``/areas/on_grid`` (P,) bool: within
  half a grid step of it, ``/areas/grid_index`` (P, m) int64 and ``/areas/grid_pose`` (P, m) (file
  units) the nearest grid pose — only with ``--areas``; root attrs ``areas_path`` (absolute
  path of the map), ``areas_sign``, ``areas_area_id``, ``areas_chosen_by``
- ``/perturbation/F_X`` (K, P, m), ``/perturbation/T_a`` (K, P, n), ``/perturbation/held`` (K, P)
  bool (only when the random perturbation test ran)

Root attributes: format, format_version, rpmap_version, robot_name, robot_path, robot_yaml,
cycle_path, cycle_text, command, solver, method, objective, sign (the '+-' string of the single
sign vector, "" when switches were needed), coordinates, T_min, T_max, quasi_static, started,
finished, complete (False until the file is closed; written as OUTPUT.partial and renamed).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rpmap import __version__
from rpmap.errors import ResultFileError
from rpmap.storage import attr_text, utc_now

FORMAT = "rpmap-trajectory"
FORMAT_VERSION = 1
ARRAYS = (
    "t",
    "X",
    "Xd",
    "Xdd",
    "F_e",
    "F_D",
    "F_X",
    "T_a",
    "status",
    "sign_index",
    "rho",
    "conditioning",
)


def write_trajectory_file(
    path: str | os.PathLike,
    attrs: dict[str, Any],
    arrays: dict[str, np.ndarray],
    units: dict[str, str],
    feasible: list[str],
    objective_values: np.ndarray,
    intervals: np.ndarray,
    perturbation: dict[str, np.ndarray] | None = None,
    areas: dict[str, np.ndarray] | None = None,
) -> None:
    """Write a trajectory file atomically (``path.partial``, then renamed).

    Parameters
    ----------
    attrs
        Root attributes (str, numbers, arrays; lists/dicts are stored as JSON text).
    arrays
        Every name of :data:`ARRAYS` → array, in file units.
    units
        Name → unit string (comma-separated per column where they differ).
    feasible, objective_values
        Sign strings feasible along the whole cycle and their objective values.
    intervals
        (I, 3) int rows (start, stop, sign_index).
    perturbation
        Optional {"F_X", "T_a", "held"}.
    areas
        Optional {"inside", "good", "on_grid", "grid_index", "grid_pose"} (``--areas``); units
        from ``units["areas/<name>"]``.
    """
    import h5py

    out = Path(path)
    partial = out.with_name(out.name + ".partial")
    missing = [a for a in ARRAYS if a not in arrays]
    if missing:
        raise ValueError(f"missing arrays {missing}")
    with h5py.File(partial, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["rpmap_version"] = __version__
        f.attrs["started"] = utc_now()
        f.attrs["complete"] = False
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, list | dict | tuple) else value
        for name in ARRAYS:
            d = f.create_dataset(name, data=np.asarray(arrays[name]))
            d.attrs["unit"] = units.get(name, "1")
        f["status"].attrs["names"] = "0 solved, 1 infeasible, 2 undecided"
        g = f.create_group("signs")
        g.create_dataset("feasible", data=np.array(feasible, dtype=h5py.string_dtype()))
        g.create_dataset("objective", data=np.asarray(objective_values, dtype=float))
        g.create_dataset("intervals", data=np.asarray(intervals, dtype=np.int64).reshape(-1, 3))
        g["intervals"].attrs["columns"] = "start, stop, sign_index"
        if perturbation is not None:
            p = f.create_group("perturbation")
            for key, value in perturbation.items():
                d = p.create_dataset(key, data=value)
                d.attrs["unit"] = units.get(f"perturbation/{key}", "1")
        if areas is not None:
            a = f.create_group("areas")
            for key, value in areas.items():
                d = a.create_dataset(key, data=value)
                d.attrs["unit"] = units.get(f"areas/{key}", "1")
        f.attrs["finished"] = utc_now()
        f.attrs["complete"] = True
    os.replace(partial, out)


@dataclass(frozen=True)
class TrajectoryFile:
    """A trajectory file read back: arrays by name, units, attributes."""

    arrays: dict[str, np.ndarray]
    units: dict[str, str]
    attrs: dict[str, Any]
    feasible: tuple[str, ...]
    objective_values: np.ndarray
    intervals: np.ndarray
    perturbation: dict[str, np.ndarray] = field(default_factory=dict)
    areas: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Coordinate names (the robot's)."""
        return tuple(json.loads(self.attrs["coordinates"]))


def read_trajectory_file(path: str | os.PathLike) -> TrajectoryFile:
    """Read a trajectory file; ResultFileError when missing, foreign or incomplete."""
    import h5py

    p = str(path)
    if not Path(p).exists():
        raise ResultFileError(f"{p}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        raise ResultFileError(f"{p}: not an HDF5 file ({e})") from e
    try:
        with f:
            return _read_open_file(f, p)
    except ResultFileError:
        raise
    except (KeyError, ValueError, TypeError, OSError) as e:
        raise ResultFileError(f"{p}: damaged or truncated trajectory file ({e})") from e


def _read_open_file(f, p: str) -> TrajectoryFile:
    fmt = attr_text(f.attrs.get("format", ""))
    if fmt != FORMAT:
        raise ResultFileError(f"{p}: not an rpmap trajectory file (format {fmt or 'missing'!r})")
    if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
        raise ResultFileError(f"{p}: unsupported format_version {f.attrs.get('format_version')}")
    if not bool(f.attrs.get("complete", False)):
        raise ResultFileError(f"{p} was not completed (interrupted run?); rerun the command")
    attrs = {k: (attr_text(v) if isinstance(v, bytes | str) else v) for k, v in f.attrs.items()}
    arrays = {name: f[name][()] for name in ARRAYS}
    units = {name: attr_text(f[name].attrs["unit"]) for name in ARRAYS}
    feasible = tuple(attr_text(s) for s in f["signs/feasible"][()])
    perturbation = {}
    if "perturbation" in f:
        for key in f["perturbation"]:
            perturbation[key] = f["perturbation"][key][()]
            units[f"perturbation/{key}"] = attr_text(f["perturbation"][key].attrs["unit"])
    areas = {}
    if "areas" in f:
        for key in f["areas"]:
            areas[key] = f["areas"][key][()]
            units[f"areas/{key}"] = attr_text(f["areas"][key].attrs["unit"])
    return TrajectoryFile(
        arrays=arrays,
        units=units,
        attrs=attrs,
        feasible=feasible,
        objective_values=f["signs/objective"][()],
        intervals=f["signs/intervals"][()],
        perturbation=perturbation,
        areas=areas,
    )
