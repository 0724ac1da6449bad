"""HDF5 file of one work-cycle analysis (``rpmap trajectory``): format "rpmap-trajectory", v1.

On the base of :mod:`rpmap.io.base` (format, format_version, rpmap_version, complete, provenance,
started/finished). Layout (P samples, m coordinates, n drives; every dataset has a ``unit``
attribute — one unit per column, as a comma-separated string, where columns differ):

- ``/t`` (P,) s (the point index, unit "1", for a quasi-static cycle)
- ``/X`` (P, m) pose in FILE units (m, deg); ``/Xd`` (P, m) m/s, deg/s; ``/Xdd`` (P, m) m/s², deg/s²
- ``/F_e``, ``/F_D``, ``/F_X`` (P, m) N, N m: external load, reduced dynamic force (A.7), their sum
- ``/T_a`` (P, n) drive forces (N or N m per drive; NaN where not solved)
- ``/status`` (P,) int8: 0 solved, 1 infeasible, 2 undecided (attr ``names``)
- ``/sign_index`` (P,) int64: sign vector used at each point (−1: none works); ``/rho`` (P,) the
  exact robustness radius of F_X (units of F_X); ``/conditioning`` (P,) σ_min/σ_max of J⁺
- ``/signs/feasible`` (K,) strings of every sign vector feasible along the whole cycle;
  ``/signs/objective`` (K,) their objective values (unit of the objective: the drive force
  unit for peak, its square for energy); ``/signs/intervals`` (I, 3) int64 rows (start, stop,
  sign_index)
- ``/areas/inside`` (P,) bool: the point's nearest grid pose lies in the map area used,
  ``/areas/good`` (P,) bool: it is good for the sign used, ``/areas/on_grid`` (P,) bool: within
  half a grid step of it, ``/areas/grid_index`` (P, m) int64 and ``/areas/grid_pose`` (P, m) (file
  units) the nearest grid pose — only with ``--areas``; root attrs ``areas_path`` (absolute
  path of the map), ``areas_sign``, ``areas_area_id``, ``areas_chosen_by``
- ``/perturbation/F_X`` (K, P, m), ``/perturbation/T_a`` (K, P, n), ``/perturbation/held`` (K, P)
  bool (only when the random perturbation test ran)

Root attributes: format, format_version, rpmap_version, robot_name, robot_path, robot_yaml,
cycle_path, cycle_text, command, solver, method, objective, sign (the '+-' string of the single
sign vector, "" when switches were needed), coordinates, T_min, T_max, fixed_signs (n,) int8
(+1 / -1 where a drive's sign is fixed, 0 free), quasi_static, dynamics,
started, finished, complete (False until the file is closed; written as OUTPUT.partial and
renamed).

The netCDF model of :mod:`rpmap.io.base` (files of this rpmap): ``/t`` is the coordinate variable
of ``t``; root coordinate variables ``/coordinate``, ``/load`` (the coordinate names), ``/drive``
(1…n); ``/signs/feasible_sign``, ``/signs/interval`` (dimensions), ``/signs/interval_column``
(start, stop, sign_index) and ``/perturbation/sample``; each dataset's dimensions in
:data:`DIMENSIONS`.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from rpmap.errors import ResultFileError
from rpmap.io.base import (
    KINDS,
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    XarrayVariable,
    add_coordinate,
    add_dimension,
    attach_dimensions,
    attr_text,
    check_xarray_size,
    create_dataset,
    damaged,
    open_result,
    plain_attrs,
    require_xarray,
    string_dtype,
    units_per_column,
    variable_attrs,
    write_result,
)
from rpmap.outputfile import text_output
from rpmap.signs import sign_string

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

    from rpmap.forces.map_cycle import CyclePlacement
    from rpmap.forces.trajectory import TrajectoryResult
    from rpmap.robot import Robot

FORMAT = KINDS["trajectory"].format
FORMAT_VERSION = KINDS["trajectory"].version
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


#: Dimensions of every dataset of a trajectory file; /t is the coordinate variable of ``t``.
DIMENSIONS = {
    "t": ("t",),
    "X": ("t", "coordinate"),
    "Xd": ("t", "coordinate"),
    "Xdd": ("t", "coordinate"),
    "F_e": ("t", "load"),
    "F_D": ("t", "load"),
    "F_X": ("t", "load"),
    "T_a": ("t", "drive"),
    "status": ("t",),
    "sign_index": ("t",),
    "rho": ("t",),
    "conditioning": ("t",),
    "signs/feasible": ("feasible_sign",),
    "signs/objective": ("feasible_sign",),
    "signs/intervals": ("interval", "interval_column"),
    "perturbation/F_X": ("sample", "t", "load"),
    "perturbation/T_a": ("sample", "t", "drive"),
    "perturbation/held": ("sample", "t"),
    "areas/inside": ("t",),
    "areas/good": ("t",),
    "areas/on_grid": ("t",),
    "areas/grid_index": ("t", "coordinate"),
    "areas/grid_pose": ("t", "coordinate"),
}
#: ``long_name`` of every dataset of a trajectory file.
LONG_NAMES = {
    "t": "time (the point index for a quasi-static cycle)",
    "X": "pose (coordinates in file units)",
    "Xd": "pose velocity",
    "Xdd": "pose acceleration",
    "F_e": "external load",
    "F_D": "reduced dynamic force",
    "F_X": "load on the platform (F_e + F_D)",
    "T_a": "drive forces (NaN: not solved)",
    "status": "status of the solve (0 solved, 1 infeasible, 2 undecided)",
    "sign_index": "sign index used at the point (-1: none works)",
    "rho": "robustness radius of F_X",
    "conditioning": "conditioning of the Jacobian (sigma_min / sigma_max)",
    "signs/feasible_sign": "sign vector feasible along the whole cycle",
    "signs/feasible": "sign vector feasible along the whole cycle",
    "signs/objective": "objective value of the sign vector",
    "signs/interval": "interval of points served by one sign vector",
    "signs/interval_column": "column of an interval row",
    "signs/intervals": "intervals (start, stop, sign_index)",
    "perturbation/sample": "random perturbation sample",
    "perturbation/F_X": "perturbed load on the platform",
    "perturbation/T_a": "drive forces under the perturbed load",
    "perturbation/held": "the sign vector held under the perturbed load",
    "areas/inside": "the nearest grid pose lies in the map area used",
    "areas/good": "the nearest grid pose is good for the sign vector used",
    "areas/on_grid": "the point is within half a grid step of its nearest grid pose",
    "areas/grid_index": "grid index of the nearest grid pose",
    "areas/grid_pose": "nearest grid pose (file units)",
}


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
    objective_unit: str = "1",
) -> None:
    """Write a trajectory file atomically (``path.partial``, then renamed).

    Parameters
    ----------
    attrs
        Root attributes (str, numbers, arrays; lists/dicts are stored as JSON text); with
        ``coordinates``, the robot's coordinate names (the values of /coordinate and /load).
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
    missing = [a for a in ARRAYS if a not in arrays]
    if missing:
        raise ValueError(f"missing arrays {missing}")
    coordinates = [str(c) for c in attrs["coordinates"]]
    with write_result(path, "trajectory", LONG_NAMES) as f:
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, list | dict | tuple) else value
        for name in ARRAYS:
            d = create_dataset(f, name, data=np.asarray(arrays[name]))
            d.attrs["unit"] = units.get(name, "1")
        f["t"].make_scale("t")
        add_coordinate(f, "coordinate", coordinates, "1", "platform coordinate")
        add_coordinate(f, "load", coordinates, "1", "load component (along coordinate)")
        n_drives = np.shape(arrays["T_a"])[1]
        add_coordinate(
            f, "drive", np.arange(1, n_drives + 1, dtype=np.int32), "1", "drive number (leg order)"
        )
        for name in ARRAYS[1:]:
            attach_dimensions(f[name], DIMENSIONS[name])
        f["status"].attrs["names"] = "0 solved, 1 infeasible, 2 undecided"
        g = f.create_group("signs")
        add_dimension(g, "feasible_sign", len(feasible), LONG_NAMES["signs/feasible_sign"])
        add_dimension(g, "interval", len(intervals), LONG_NAMES["signs/interval"])
        columns = ["start", "stop", "sign_index"]
        add_coordinate(g, "interval_column", columns, "1", LONG_NAMES["signs/interval_column"])
        g.create_dataset("feasible", data=np.array(feasible, dtype=string_dtype()))
        d = create_dataset(g, "objective", data=np.asarray(objective_values, dtype=float))
        d.attrs["unit"] = objective_unit
        create_dataset(g, "intervals", data=np.asarray(intervals, np.int64).reshape(-1, 3))
        g["intervals"].attrs["columns"] = ", ".join(columns)
        if perturbation is not None:
            p = f.create_group("perturbation")
            samples = np.shape(perturbation["held"])[0]
            add_dimension(p, "sample", samples, LONG_NAMES["perturbation/sample"])
            for key, value in perturbation.items():
                d = create_dataset(p, key, data=value)
                d.attrs["unit"] = units.get(f"perturbation/{key}", "1")
        if areas is not None:
            a = f.create_group("areas")
            for key, value in areas.items():
                d = create_dataset(a, key, data=value)
                d.attrs["unit"] = units.get(f"areas/{key}", "1")
        for group in ("signs", "perturbation", "areas"):
            for key, d in f.get(group, {}).items():
                if f"{group}/{key}" in DIMENSIONS:
                    attach_dimensions(d, DIMENSIONS[f"{group}/{key}"])


def write_trajectory_result(
    path: str | os.PathLike,
    robot: Robot,
    result: TrajectoryResult,
    provenance: dict[str, Any],
    placement: CyclePlacement | None = None,
) -> dict[str, np.ndarray]:
    """Write the result of :func:`rpmap.forces.trajectory.compute_trajectory` (layout in the
    module docstring), atomically.

    Parameters
    ----------
    provenance
        robot_path, robot_yaml, cycle_path, cycle_text, command, solver, method, objective,
        dynamics (root attributes as given).
    placement
        The cycle on an areas map (``--areas``): its /areas arrays and root attributes.

    Returns
    -------
    dict
        The per-point arrays as stored (file units), for :func:`write_trajectory_csv`.
    """
    arrays, units = result.file_arrays(robot)
    n = robot.n
    attrs = {
        "robot_name": robot.name,
        **provenance,
        "sign": sign_string(result.intervals[0].sign_index, n) if result.single_sign else "",
        "coordinates": list(robot.coordinates),
        "T_min": result.T_min,
        "T_max": result.T_max,
        "fixed_signs": np.asarray(robot.fixed_signs, dtype=np.int8),
        "quasi_static": bool(result.cycle.quasi_static),
        **(placement.attrs if placement is not None else {}),
    }
    perturbation = None
    if result.perturbation is not None:
        perturbation = {
            "F_X": result.perturbation.F_X,
            "T_a": result.perturbation.T,
            "held": result.perturbation.held,
        }
    intervals = np.array([[iv.start, iv.stop, iv.sign_index] for iv in result.intervals])
    force = set(robot.force_units)
    force_unit = force.pop() if len(force) == 1 else units_per_column(robot.force_units)
    objective_unit = force_unit if provenance.get("objective") == "peak" else f"({force_unit})^2"
    write_trajectory_file(
        path,
        attrs,
        arrays,
        units,
        result.search.sign_strings(),
        result.search.objective_values,
        intervals,
        perturbation,
        areas=placement.arrays if placement is not None else None,
        objective_unit=objective_unit,
    )
    return arrays


def write_trajectory_csv(
    path: str | os.PathLike | TextIO, robot: Robot, arrays: dict
) -> None:
    """One row per cycle point: t, X (m, deg), F_e, F_D, F_X, T_a, status, sign, rho; column
    names carry the unit. ``path`` may be an open text stream (written to, not closed); a path
    is written through :func:`rpmap.outputfile.atomic_output`."""
    n = robot.n
    coords = robot.file_coordinate_names()
    load = [f"{c}[{u}]" for c, u in zip(robot.coordinates, robot.load_units, strict=True)]
    header = [
        "t",
        *coords,
        *(f"F_e_{c}" for c in load),
        *(f"F_D_{c}" for c in load),
        *(f"F_X_{c}" for c in load),
        *(f"T_{k + 1}[{u}]" for k, u in enumerate(robot.force_units)),
        "status",
        "sign",
        "rho",
    ]
    with text_output(path) as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for p in range(len(arrays["t"])):
            k = int(arrays["sign_index"][p])
            writer.writerow(
                [
                    repr(float(arrays["t"][p])),
                    *(
                        repr(float(v))
                        for key in ("X", "F_e", "F_D", "F_X", "T_a")
                        for v in arrays[key][p]
                    ),
                    int(arrays["status"][p]),
                    sign_string(k, n) if k >= 0 else "",
                    repr(float(arrays["rho"][p])),
                ]
            )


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
    objective_unit: str = ""

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Coordinate names (the robot's)."""
        return tuple(json.loads(self.attrs["coordinates"]))

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
        """The trajectory as an ``xarray.Dataset`` along ``t`` (time in s; the point index for a
        quasi-static cycle) with ``coordinate``, ``load`` (the coordinate names) and ``drive``;
        the feasible sign vectors along ``feasible_sign`` (their strings) with ``objective``,
        ``intervals`` (interval, interval_column); ``perturbation_<name>`` along ``sample`` and
        ``areas_<name>`` when the file has them; ``units`` attrs.

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The arrays would take more than ``max_bytes``.
        """
        xr = require_xarray()
        arrays = {**self.arrays}
        arrays.update({f"perturbation/{k}": v for k, v in self.perturbation.items()})
        arrays.update({f"areas/{k}": v for k, v in self.areas.items()})
        check_xarray_size(
            "trajectory", sum(np.asarray(v).nbytes for v in arrays.values()), max_bytes
        )
        coordinates = list(self.coordinates)
        coords: dict[str, Any] = {
            "t": ("t", self.arrays["t"], variable_attrs(self.units["t"], LONG_NAMES["t"])),
            "coordinate": ("coordinate", coordinates, variable_attrs("1", "platform coordinate")),
            "load": ("load", coordinates, variable_attrs("1", "load component")),
            "drive": (
                "drive",
                np.arange(1, np.shape(self.arrays["T_a"])[1] + 1, dtype=np.int32),
                variable_attrs("1", "drive number (leg order)"),
            ),
            "feasible_sign": (
                "feasible_sign",
                list(self.feasible),
                variable_attrs("1", LONG_NAMES["signs/feasible_sign"]),
            ),
            "interval_column": (
                "interval_column",
                ["start", "stop", "sign_index"],
                variable_attrs("1", LONG_NAMES["signs/interval_column"]),
            ),
        }
        data: dict[str, XarrayVariable] = {}
        for path, values in arrays.items():
            if path == "t":
                continue
            name = path.replace("/", "_")
            unit = self.units.get(path, "")
            data[name] = (DIMENSIONS[path], values, variable_attrs(unit, LONG_NAMES[path]))
        data["objective"] = (
            "feasible_sign",
            self.objective_values,
            variable_attrs(self.objective_unit, LONG_NAMES["signs/objective"]),
        )
        data["intervals"] = (
            ("interval", "interval_column"),
            np.asarray(self.intervals).reshape(-1, 3),
            variable_attrs("1", LONG_NAMES["signs/intervals"]),
        )
        attrs = {k: v for k, v in self.attrs.items() if k != "coordinates"}  # CF reserves it
        attrs["coordinate_names"] = coordinates
        return xr.Dataset(data, coords=coords, attrs=attrs)


def read_trajectory_file(path: str | os.PathLike) -> TrajectoryFile:
    """Read a trajectory file.

    Raises
    ------
    ResultFileError
        Refused by :func:`rpmap.io.base.open_result`, or damaged.
    """
    p = str(path)
    with open_result(p, "trajectory") as f:
        try:
            tf = _read_open_file(f)
        except READ_ERRORS as e:
            raise damaged(p, "or truncated trajectory file", e) from e
    n_points = tf.arrays["t"].shape[:1]
    for name, values in tf.arrays.items():
        if values.dtype.kind not in "biuf" or values.ndim not in (1, 2):
            raise ResultFileError(f"{p}: {name} has type {values.dtype}, shape {values.shape}")
        if values.shape[:1] != n_points:
            raise ResultFileError(f"{p}: {name} has {values.shape[:1]} rows, t {n_points}")
    return tf


def trajectory_drive_forces(path: str | os.PathLike, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Poses (P, m) in m/rad and drive forces T_a (P, n) of a trajectory result of ``robot``;
    points where no force was found are left out.

    Raises
    ------
    ResultFileError
        Not a trajectory file, one of another robot, or one without any drive forces.
    """
    tf = read_trajectory_file(path)
    T_a, X = tf.arrays["T_a"], tf.arrays["X"]
    if tf.coordinates != robot.coordinates or T_a.shape[1] != robot.n:
        raise ResultFileError(
            f"{path}: a trajectory of another robot ({tf.attrs.get('robot_name')})"
        )
    solved = np.all(np.isfinite(T_a), axis=1)
    if not solved.any():
        raise ResultFileError(f"{path}: no point of the trajectory has drive forces")
    return robot.from_file_units(X[solved]), T_a[solved]


def _read_open_file(f) -> TrajectoryFile:
    attrs = plain_attrs(f)
    arrays = {name: f[name][()] for name in ARRAYS}
    units = {name: attr_text(f[name].attrs["unit"]) for name in ARRAYS}
    feasible = tuple(attr_text(s) for s in f["signs/feasible"][()])
    perturbation = {}
    if "perturbation" in f:
        for key in f["perturbation"]:
            if f["perturbation"][key].is_scale:  # the dimension ``sample``
                continue
            perturbation[key] = f["perturbation"][key][()]
            units[f"perturbation/{key}"] = attr_text(f["perturbation"][key].attrs["unit"])
    areas = {}
    if "areas" in f:
        for key in f["areas"]:
            areas[key] = f["areas"][key][()]
            units[f"areas/{key}"] = attr_text(f["areas"][key].attrs["unit"])
    return TrajectoryFile(
        objective_unit=attr_text(f["signs/objective"].attrs.get("unit", "")),
        arrays=arrays,
        units=units,
        attrs=attrs,
        feasible=feasible,
        objective_values=f["signs/objective"][()],
        intervals=f["signs/intervals"][()],
        perturbation=perturbation,
        areas=areas,
    )


__all__ = [
    "ARRAYS",
    "FORMAT",
    "FORMAT_VERSION",
    "TrajectoryFile",
    "read_trajectory_file",
    "trajectory_drive_forces",
    "write_trajectory_csv",
    "write_trajectory_file",
    "write_trajectory_result",
]
