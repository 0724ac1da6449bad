"""Stiffness result files (HDF5, format "rpmap-stiffness", format_version 2).

Layout (P poses, n drives, m coordinates, D directions), besides the root attrs of every result
(:mod:`rpmap.io.base`: format, format_version, rpmap_version, complete, robot_name, robot_path,
robot_yaml, command, started, finished):

- root attrs: created (= started), task, condition_on, criterion, n, m, fixed_signs (n,) int8
  (+1 / -1 where a drive's sign is fixed, 0 free), n_equations,
  coordinates, coordinate_units, F_e_unit, T_max (n,), k_phi (n,), gear_ratio (n,),
  singular_threshold, status_names, summary (the printed summary), and when given the task's
  parameters k, K_target and ``circle`` = [cx, cy, R, N] (m) of a ``--circle`` run.
- /poses/values (P, m) in file units (m, deg), attr ``coordinate_names`` (file names, e.g.
  psi_deg; ``coordinates`` before rpmap wrote netCDF dimensions);
  with a grid also root attrs ``axes``, ``shape`` and /grid/<axis> (file units, attrs unit,
  wraps): poses are the C-order flattening of the grid.
- /result/status (P,) int8 (attr names), /result/T (P, n), /result/F_e (P, m),
  /result/K_Xa, /result/K_Xp, /result/K_X (P, m, m), /result/eigenvalues (P, m),
  /result/positive_definite (P,) bool, /result/objective (P,), /result/direction (P, m) (only for
  max-directional). NaN where not solved.
- optional /directional/directions (D, m) unit vectors and /directional/K_S (P, D) (K_S of the
  resulting K_X along each direction), /directional/sweep (P, D) (K_S maximised along each).

Every dataset has a ``unit`` (SI: m, rad, N, N m; one per column, comma-separated, and for the
(m, m) stiffness matrices rows separated by ``;``). Version 1 files (no ``complete``, units only
on the grid) still read.

The netCDF model of :mod:`rpmap.io.base` (files of this rpmap): root coordinate variables
``/coordinate`` and ``/load`` (the coordinate names), ``/drive`` (1…n), with a grid ``/<axis>``;
dimensions ``/pose`` (P), ``/result/eigenvalue`` (m), ``/directional/direction`` (D); each
dataset's dimensions in :data:`DIMENSIONS` (K_X: pose, load, coordinate).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from rpmap.errors import ResultFileError
from rpmap.io.base import (
    KINDS,
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    add_coordinate,
    add_dimension,
    add_pose_dimension,
    attach_dimensions,
    check_xarray_size,
    create_dataset,
    damaged,
    open_result,
    plain_attrs,
    require_xarray,
    set_attrs,
    string_dtype,
    units_per_column,
    variable_attrs,
    write_grid,
    write_result,
)

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

    from rpmap.robot import Robot
    from rpmap.stiffness.study import ControlStudy

FORMAT = KINDS["stiffness"].format
FORMAT_VERSION = KINDS["stiffness"].version
STATUS_NAMES_ATTR = "status_names"


#: Dimensions of every dataset of a stiffness file (P poses, the grid flattened in C order).
DIMENSIONS = {
    "poses/values": ("pose", "coordinate"),
    "result/status": ("pose",),
    "result/T": ("pose", "drive"),
    "result/F_e": ("pose", "load"),
    "result/K_Xa": ("pose", "load", "coordinate"),
    "result/K_Xp": ("pose", "load", "coordinate"),
    "result/K_X": ("pose", "load", "coordinate"),
    "result/eigenvalues": ("pose", "eigenvalue"),
    "result/positive_definite": ("pose",),
    "result/objective": ("pose",),
    "result/direction": ("pose", "coordinate"),
    "directional/directions": ("direction", "coordinate"),
    "directional/K_S": ("pose", "direction"),
    "directional/sweep": ("pose", "direction"),
}
#: ``long_name`` of every dataset of a stiffness file (grid axes: "grid axis <name>").
LONG_NAMES = {
    "pose": "pose index (a grid flattened in C order)",
    "poses/values": "pose (coordinates in file units)",
    "result/status": "status of the solve at the pose (attr names)",
    "result/T": "drive forces",
    "result/F_e": "external load",
    "result/K_Xa": "active stiffness matrix dF/dX (rows: load, columns: coordinate)",
    "result/K_Xp": "passive stiffness matrix dF/dX (rows: load, columns: coordinate)",
    "result/K_X": "stiffness matrix dF/dX (rows: load, columns: coordinate)",
    "result/eigenvalue": "eigenvalue index, ascending",
    "result/eigenvalues": "eigenvalues of the stiffness matrix, ascending",
    "result/positive_definite": "the stiffness matrix is positive definite",
    "result/objective": "objective of the stiffness task",
    "result/direction": "direction of the largest directional stiffness (unit vector)",
    "directional/direction": "direction of the sweep",
    "directional/directions": "directions of the sweep (unit vectors)",
    "directional/K_S": "directional stiffness of K_X along each direction",
    "directional/sweep": "directional stiffness maximised along each direction",
}


def _json_dict(value: Any) -> str | None:
    return json.dumps(value) if isinstance(value, dict) else None


def stiffness_units(robot: Robot) -> dict[str, str]:
    """The ``unit`` of every dataset of a stiffness file of ``robot`` (SI units)."""
    coords, loads = robot.coordinate_units, robot.load_units
    entries = [[f"{f}/{x}" for x in coords] for f in loads]  # K_X = ∂F_e/∂X
    flat = {u for row in entries for u in row}
    matrix = flat.pop() if len(flat) == 1 else "; ".join(", ".join(row) for row in entries)
    along = matrix if len(set(loads)) == 1 and len(set(coords)) == 1 else "SI, mixed: " + matrix
    file_units = ["deg" if a else "m" for a in robot.angular]
    return {
        "poses/values": units_per_column(file_units),
        "result/status": "1",
        "result/T": units_per_column(robot.force_units),
        "result/F_e": units_per_column(loads),
        "result/K_Xa": matrix,
        "result/K_Xp": matrix,
        "result/K_X": matrix,
        "result/eigenvalues": along,
        "result/positive_definite": "1",
        "result/objective": along,
        "result/direction": "1",
        "directional/directions": "1",
        "directional/K_S": along,
        "directional/sweep": along,
    }


def write_stiffness_study(
    path: str | os.PathLike,
    study: ControlStudy,
    robot: Robot,
    robot_path: str,
    command: str,
    summary: str,
) -> None:
    """Write a :class:`rpmap.stiffness.study.ControlStudy` (layout in the module docstring),
    atomically (``path.partial``, renamed when complete)."""
    result = study.result
    n, m = robot.n, robot.m
    datasets = {
        "result/status": result.status,
        "result/T": result.T,
        "result/F_e": study.F_e,
        "result/K_Xa": result.K_Xa,
        "result/K_Xp": result.K_Xp,
        "result/K_X": result.K_X,
        "result/eigenvalues": result.eigenvalues(),
        "result/positive_definite": result.positive_definite(),
        "result/objective": result.objective,
    }
    if result.direction is not None:
        datasets["result/direction"] = result.direction
    if study.directions is not None:
        datasets["directional/directions"] = study.directions
    if study.K_S is not None:
        datasets["directional/K_S"] = study.K_S
    if study.sweep is not None:
        datasets["directional/sweep"] = study.sweep
    attrs = {
        "command": command,
        "robot_name": robot.name,
        "robot_path": str(robot_path),
        "robot_yaml": robot.text,
        "task": study.task,
        "condition_on": study.condition_on,
        "criterion": result.criterion,
        "n": n,
        "m": m,
        "fixed_signs": np.asarray(robot.fixed_signs, dtype=np.int8),
        "n_equations": result.n_equations,
        "coordinates": list(robot.coordinates),
        "coordinate_units": list(robot.coordinate_units),
        "F_e_unit": list(robot.load_units),
        "T_max": study.T_max,
        "k_phi": study.k_phi,
        "gear_ratio": np.ones(n) if study.gear_ratio is None else study.gear_ratio,
        "singular_threshold": study.singular_threshold,
        STATUS_NAMES_ATTR: list(study.status_names),
        "circle": study.pose_set.circle,
        "k": study.k,
        "K_target": study.K_target,
        "summary": summary,
    }
    units = stiffness_units(robot)
    poses = robot.to_file_units(study.pose_set.poses)
    try:
        with write_result(path, "stiffness", LONG_NAMES) as f:
            f.attrs["created"] = f.attrs["started"]
            set_attrs(f, attrs, _json_dict)
            axes = study.pose_set.axes
            if axes is not None:
                write_grid(f, axes)
                f.attrs["shape"] = np.array([a.values.size for a in axes], dtype=np.int64)
            _add_dimensions(f, robot, poses.shape[0], datasets)
            d = create_dataset(f, "poses/values", data=poses)
            # (not "coordinates": a CF attribute naming auxiliary coordinate variables)
            d.attrs["coordinate_names"] = np.array(
                robot.file_coordinate_names(), dtype=string_dtype()
            )
            d.attrs["unit"] = units["poses/values"]
            attach_dimensions(d, DIMENSIONS["poses/values"])
            for name, data in datasets.items():
                d = create_dataset(f, name, data=data)
                d.attrs["unit"] = units[name]
                attach_dimensions(d, DIMENSIONS[name])
    except OSError as e:
        raise ResultFileError(f"{path}: cannot be written: {e}") from e


def _add_dimensions(f: Any, robot: Robot, n_poses: int, datasets: dict[str, Any]) -> None:
    """The dimensions of a stiffness file: /pose, /coordinate and /load (the coordinate names:
    K_X = dF/dX has rows along the load, columns along the coordinates), /drive,
    /result/eigenvalue, and /directional/direction when there are directions."""
    add_pose_dimension(f, n_poses)
    add_coordinate(f, "coordinate", list(robot.coordinates), "1", "platform coordinate")
    add_coordinate(f, "load", list(robot.coordinates), "1", "load component (along coordinate)")
    add_coordinate(
        f, "drive", np.arange(1, robot.n + 1, dtype=np.int32), "1", "drive number (leg order)"
    )
    add_dimension(f.require_group("result"), "eigenvalue", robot.m, LONG_NAMES["result/eigenvalue"])
    for name in ("directional/directions", "directional/K_S", "directional/sweep"):
        if name in datasets:
            group = f.require_group("directional")
            count = np.shape(datasets[name])[0 if name == "directional/directions" else 1]
            add_dimension(group, "direction", count, LONG_NAMES["directional/direction"])
            break


@dataclass(frozen=True)
class StiffnessFile:
    """A stiffness result file read back: root ``attrs``, every dataset by path and its unit
    (not the netCDF dimensions and coordinate variables)."""

    path: str
    attrs: dict[str, Any]
    data: dict[str, np.ndarray]
    units: dict[str, str]

    @property
    def status_names(self) -> tuple[str, ...]:
        return tuple(str(s) for s in self.attrs[STATUS_NAMES_ATTR])

    @property
    def shape(self) -> tuple[int, ...] | None:
        """Grid shape, or None for a list of poses."""
        s = self.attrs.get("shape")
        return None if s is None else tuple(int(v) for v in s)

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
        """The study as an ``xarray.Dataset`` with named dimensions and ``units`` attrs.

        Dimensions: the grid axes (file units) when the poses are a grid (``pose`` otherwise),
        ``coordinate`` and ``load`` (the coordinate names; K_X = dF/dX has rows along ``load``),
        ``drive``, ``eigenvalue``, ``direction``. Variables by their dataset names (``X`` for
        /poses/values). Works on version-1 files (no units: none given).

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The arrays would take more than ``max_bytes``.
        """
        xr = require_xarray()
        check_xarray_size(self.path, sum(v.nbytes for v in self.data.values()), max_bytes)
        coordinates = [str(c) for c in self.attrs["coordinates"]]
        coords: dict[str, Any] = {
            "coordinate": ("coordinate", coordinates, variable_attrs("1", "platform coordinate")),
            "load": ("load", coordinates, variable_attrs("1", "load component")),
            "drive": (
                "drive",
                np.arange(1, int(self.attrs["n"]) + 1, dtype=np.int32),
                variable_attrs("1", "drive number (leg order)"),
            ),
        }
        shape = self.shape
        pose_dims: tuple[str, ...] = ("pose",)
        if shape is not None:
            pose_dims = tuple(str(a) for a in self.attrs["axes"])
            for name in pose_dims:
                coords[name] = (
                    name,
                    self.data[f"grid/{name}"],
                    variable_attrs(self.units.get(f"grid/{name}", ""), f"grid axis {name}"),
                )
        data = {}
        for path, dims in DIMENSIONS.items():
            if path not in self.data:
                continue
            values = np.asarray(self.data[path])
            if dims[0] == "pose" and shape is not None:
                values = values.reshape(*shape, *values.shape[1:])
                dims = (*pose_dims, *dims[1:])
            name = "X" if path == "poses/values" else path.rsplit("/", 1)[-1]
            data[name] = (dims, values, variable_attrs(self.units.get(path, ""), LONG_NAMES[path]))
        attrs = {k: v for k, v in self.attrs.items() if k != "coordinates"}
        attrs["coordinate_names"] = coordinates
        return xr.Dataset(data, coords=coords, attrs=attrs)


def read_stiffness_file(path: str | os.PathLike) -> StiffnessFile:
    """Read a stiffness result file (version 1 or 2).

    Raises
    ------
    ResultFileError
        Refused by :func:`rpmap.io.base.open_result`, or damaged.
    """
    data: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    with open_result(path, "stiffness") as f:
        try:
            attrs = plain_attrs(f)

            def visit(name: str, obj: Any) -> None:  # dimension scales are index machinery
                if isinstance(obj, h5py.Dataset) and not obj.is_scale:
                    data[name] = obj[()]
                    units[name] = str(plain_attrs(obj).get("unit", ""))

            f.visititems(visit)
        except READ_ERRORS as e:
            raise damaged(path, "stiffness file", e) from e
    return StiffnessFile(path=os.fspath(path), attrs=attrs, data=data, units=units)


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "StiffnessFile",
    "read_stiffness_file",
    "stiffness_units",
    "write_stiffness_study",
]
