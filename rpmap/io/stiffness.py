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

While ``rpmap stiffness control -o`` runs (:func:`rpmap.jobs.stiffness.study_stiffness_file`),
the per-pose results are in the work file ``OUT.partial`` (:mod:`rpmap.io.workfile`: a header
holding the study's definition, attr ``work_definition``, then one checksummed record per chunk
of poses, :func:`work_fields`), so an interrupted or failed run continues with ``--resume``
(:func:`resume_stiffness_work`); the file is then written from it as ``OUT.tmp``, slab by slab,
renamed to OUT, and the work file removed (:meth:`StiffnessWriter.finalize`). A study held in
memory is written by :func:`write_stiffness_study`: the same file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis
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
    finish_result,
    new_file,
    open_result,
    partial_path,
    plain_attrs,
    require_xarray,
    set_attrs,
    start_result,
    string_dtype,
    tmp_path,
    units_per_column,
    utc_now,
    variable_attrs,
    write_grid,
    write_result,
)
from rpmap.io.workfile import ChunkWriter, Field, WorkFile, header_image, resumable
from rpmap.stiffness.matrices import positive_definite_of, stiffness_eigenvalues
from rpmap.stiffness.study import ControlStudy, StudySummary
from rpmap.stiffness.tasks import StiffnessTaskResult

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

    from rpmap.robot import Robot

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


#: The per-pose results of a study as its work file's chunk records store them
#: (:func:`study_rows`), each with the dataset it fills; K_X, its eigenvalues and whether it is
#: positive definite follow from K_Xa + K_Xp when the file is written (:data:`DERIVED`).
FIELD_DATASETS = {
    "status": "result/status",
    "T": "result/T",
    "F_e": "result/F_e",
    "K_Xa": "result/K_Xa",
    "K_Xp": "result/K_Xp",
    "objective": "result/objective",
    "direction": "result/direction",
    "K_S": "directional/K_S",
    "sweep": "directional/sweep",
}
#: Per-pose datasets computed from K_X = K_Xa + K_Xp of the records, with their dtypes.
DERIVED = {"result/K_X": "<f8", "result/eigenvalues": "<f8", "result/positive_definite": "|b1"}
#: Bytes of per-pose rows copied from the work file at once when the file is written.
COPY_BYTES = 2**25


def study_rows(study: ControlStudy) -> dict[str, np.ndarray]:
    """The per-pose arrays of ``study`` that a work file's chunk record stores, by field name
    (:data:`FIELD_DATASETS`; direction, K_S and sweep only when the study has them)."""
    result = study.result
    rows = {
        "status": result.status,
        "T": result.T,
        "F_e": study.F_e,
        "K_Xa": result.K_Xa,
        "K_Xp": result.K_Xp,
        "objective": result.objective,
        "direction": result.direction,
        "K_S": study.K_S,
        "sweep": study.sweep,
    }
    return {k: np.asarray(v) for k, v in rows.items() if v is not None}


def work_fields(study: ControlStudy) -> tuple[Field, ...]:
    """The per-pose arrays of the chunk records of a study like ``study`` (the same task and
    options, any poses): the rows of :func:`study_rows`."""
    return tuple(
        Field(name, "|i1" if name == "status" else "<f8", tuple(np.shape(values)[1:]))
        for name, values in study_rows(study).items()
    )


def _study_attrs(study: ControlStudy, robot: Robot, robot_path: str) -> dict[str, Any]:
    """The root attrs of the stiffness file of ``study`` but ``command`` and ``summary``: its
    robot, task and options, nothing per pose."""
    result = study.result
    n = robot.n
    return {
        "robot_name": robot.name,
        "robot_path": str(robot_path),
        "robot_yaml": robot.text,
        "task": study.task,
        "condition_on": study.condition_on,
        "criterion": result.criterion,
        "n": n,
        "m": robot.m,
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
    }


def _json_value(value: Any) -> Any:
    return np.asarray(value).tolist()


@dataclass(frozen=True)
class StiffnessLayout:
    """Everything a stiffness file holds besides its per-pose results (made again on
    --resume); see :func:`stiffness_layout`.

    Attributes
    ----------
    attrs
        Root attrs but ``command`` and ``summary``.
    poses
        (P, m) the poses in file units (m, deg).
    axes
        The grid the poses are the C-order flattening of, or None.
    fields
        The per-pose arrays of the chunk records (:func:`work_fields`).
    directions
        (D, m) the unit directions of K_S or of the sweep, or None.
    chunk_size
        Poses per chunk record.
    definition
        JSON of everything that decides the file's numbers (compared on --resume).
    """

    robot: Robot
    attrs: dict[str, Any]
    poses: np.ndarray
    axes: tuple[MapAxis, ...] | None
    fields: tuple[Field, ...]
    directions: np.ndarray | None
    chunk_size: int
    definition: str

    @property
    def n_poses(self) -> int:
        return int(self.poses.shape[0])

    @property
    def n_directions(self) -> int | None:
        """D, or None without directions."""
        if self.directions is not None:
            return int(self.directions.shape[0])
        widths = [f.row_shape[0] for f in self.fields if f.name in ("K_S", "sweep")]
        return widths[0] if widths else None


def stiffness_layout(
    study: ControlStudy,
    robot: Robot,
    robot_path: str,
    chunk_size: int,
    options: Mapping[str, object] | None = None,
) -> StiffnessLayout:
    """The layout of the stiffness file of the poses ``study.pose_set`` for a study like
    ``study`` (the same task and options; it may hold fewer poses), computed in chunks of
    ``chunk_size`` poses. ``options``: the keyword arguments of
    :func:`rpmap.stiffness.study.run_control_study` it was made with (the load and targets
    decide the numbers: they are part of the definition)."""
    attrs = _study_attrs(study, robot, robot_path)
    pose_set = study.pose_set
    poses = robot.to_file_units(np.asarray(pose_set.poses, dtype=float))
    axes = None if pose_set.axes is None else tuple(pose_set.axes)
    fields = work_fields(study)
    digest = hashlib.sha256(np.ascontiguousarray(poses, dtype="<f8").tobytes()).hexdigest()
    grid = None
    if axes is not None:
        grid = [[a.name, a.unit, bool(a.wraps), np.asarray(a.file_values).tolist()] for a in axes]
    definition = {
        "attrs": attrs,
        "options": dict(options or {}),
        "poses": {"shape": list(poses.shape), "sha256": digest},
        "grid": grid,
        "fields": [[f.name, f.dtype, list(f.row_shape)] for f in fields],
        "chunk_size": int(chunk_size),
    }
    return StiffnessLayout(
        robot=robot,
        attrs=attrs,
        poses=poses,
        axes=axes,
        fields=fields,
        directions=None if study.directions is None else np.asarray(study.directions),
        chunk_size=int(chunk_size),
        definition=json.dumps(definition, sort_keys=True, default=_json_value),
    )


def _write_study(
    f: Any,
    layout: StiffnessLayout,
    command: str,
    read: Callable[[str, int, int], np.ndarray],
) -> StudySummary:
    """Write the attrs and datasets of a stiffness file into the new file ``f`` (whose root
    attrs :func:`rpmap.io.base.start_result` set): the per-pose rows ``read(field, start,
    stop)`` copied in slabs of about :data:`COPY_BYTES`. Returns the study's summary (the
    caller stores the ``summary`` attr)."""
    robot = layout.robot
    P = layout.n_poses
    f.attrs["created"] = f.attrs["started"]
    set_attrs(f, {"command": command, **layout.attrs}, _json_dict)
    if layout.axes is not None:
        write_grid(f, layout.axes)
        f.attrs["shape"] = np.array([a.values.size for a in layout.axes], dtype=np.int64)
    _add_dimensions(f, robot, P, layout.n_directions)
    units = stiffness_units(robot)
    d = create_dataset(f, "poses/values", data=layout.poses)
    # (not "coordinates": a CF attribute naming auxiliary coordinate variables)
    d.attrs["coordinate_names"] = np.array(robot.file_coordinate_names(), dtype=string_dtype())
    d.attrs["unit"] = units["poses/values"]
    attach_dimensions(d, DIMENSIONS["poses/values"])
    m = robot.m
    per_pose = {FIELD_DATASETS[fl.name]: (fl.stored, fl.row_shape) for fl in layout.fields}
    derived_rows = {"result/K_X": (m, m), "result/eigenvalues": (m,)}
    for name, derived_dtype in DERIVED.items():
        per_pose[name] = (np.dtype(derived_dtype), derived_rows.get(name, ()))
    datasets: dict[str, Any] = {}
    for name in DIMENSIONS:
        if name == "directional/directions" and layout.directions is not None:
            d = create_dataset(f, name, data=layout.directions)
        elif name in per_pose:
            dtype, row_shape = per_pose[name]
            datasets[name] = d = create_dataset(f, name, shape=(P, *row_shape), dtype=dtype)
        else:
            continue
        d.attrs["unit"] = units[name]
        attach_dimensions(d, DIMENSIONS[name])
    row_bytes = sum(dtype.itemsize * math.prod(shape) for dtype, shape in per_pose.values())
    step = max(1, COPY_BYTES // max(1, row_bytes))
    parts: list[StudySummary] = []
    for a in range(0, P, step) or [0]:
        b = min(P, a + step)
        rows = {fl.name: read(fl.name, a, b) for fl in layout.fields}
        result = StiffnessTaskResult(
            task=str(layout.attrs["task"]),
            condition_on=str(layout.attrs["condition_on"]),
            status=rows["status"].astype(np.int8),
            T=rows["T"],
            K_Xa=rows["K_Xa"],
            K_Xp=rows["K_Xp"],
            objective=rows["objective"],
            direction=rows.get("direction"),
            n_equations=int(layout.attrs["n_equations"]),
            criterion=str(layout.attrs["criterion"]),
        )
        K_X = result.K_X
        eigenvalues = stiffness_eigenvalues(K_X)
        positive = positive_definite_of(eigenvalues)
        values = {FIELD_DATASETS[k]: v for k, v in rows.items()}
        values["result/K_X"] = K_X
        values["result/eigenvalues"] = eigenvalues
        values["result/positive_definite"] = positive
        if b > a:
            for name, v in values.items():
                datasets[name][a:b] = v
        parts.append(StudySummary.of(result, robot.n, positive))
    return StudySummary.join(parts)


def write_stiffness_study(
    path: str | os.PathLike,
    study: ControlStudy,
    robot: Robot,
    robot_path: str,
    command: str,
    summary: str,
) -> None:
    """Write a :class:`rpmap.stiffness.study.ControlStudy` held in memory (layout in the module
    docstring), atomically (``path.partial``, renamed when complete).

    ``rpmap stiffness control -o`` writes through a work file instead
    (:func:`create_stiffness_work`, :meth:`StiffnessWriter.finalize`): the same file.
    """
    layout = stiffness_layout(study, robot, robot_path, max(1, len(study.pose_set.poses)))
    rows = study_rows(study)
    try:
        with write_result(path, "stiffness", LONG_NAMES) as f:
            _write_study(f, layout, command, lambda name, a, b: rows[name][a:b])
            f.attrs["summary"] = summary
    except OSError as e:
        raise ResultFileError(f"{path}: cannot be written: {e}") from e


class StiffnessWriter(ChunkWriter):
    """The work file ``OUT.partial`` of a stiffness study (:class:`rpmap.io.workfile.WorkFile`:
    a header, then one checksummed record per chunk of poses); :meth:`finalize` writes the
    stiffness file from it (as ``OUT.tmp``, renamed to OUT) and removes it. Use
    :func:`create_stiffness_work` or :func:`resume_stiffness_work`."""

    def __init__(self, path: Path, work: WorkFile, layout: StiffnessLayout, started: str) -> None:
        super().__init__(path, work, started)
        self._layout = layout

    def write_chunks(self, chunks: Sequence[tuple[int, ControlStudy]]) -> None:
        """Append the per-pose results of every ``(chunk index, study of its poses)``, one
        record each.

        Raises
        ------
        OutputFileError
            The work file cannot be written (the chunks of this call are not kept).
        """
        self._append([(k, study_rows(part)) for k, part in chunks])

    def finalize(
        self, command: str = "", summary_text: Callable[[StudySummary], str] | None = None
    ) -> StudySummary:
        """Write the stiffness file as ``OUT.tmp`` from the work file, rename it to OUT, then
        remove the work file (a failure on the way leaves the work file to finish with
        --resume). ``summary_text`` makes the stored ``summary`` attr from the study's summary
        (returned).

        Raises
        ------
        ResultFileError
            If some chunk is not written yet.
        OutputFileError
            The file cannot be written.
        """
        self._check_complete()
        tmp = tmp_path(self.path)
        with new_file(tmp) as f:
            start_result(f, "stiffness")
            f.attrs["started"] = self.started
            summary = _write_study(f, self._layout, command, self._work.read)
            f.attrs["summary"] = "" if summary_text is None else summary_text(summary)
            finish_result(f, long_names=LONG_NAMES)
        self._publish(tmp)
        return summary


def create_stiffness_work(path: str | os.PathLike, layout: StiffnessLayout) -> StiffnessWriter:
    """Start the stiffness file ``path``: create (overwrite) its work file ``path + ".partial"``
    (:mod:`rpmap.io.workfile`: it appears with its whole header, holding the study's
    definition, or not at all); the chunks are appended to it."""
    path = Path(path)
    started = utc_now()
    root_attrs = {**layout.attrs, "chunk_size": layout.chunk_size}
    image = header_image("stiffness", layout.definition, root_attrs, started, _json_dict)
    work = WorkFile.create(
        partial_path(path), image, layout.fields, layout.n_poses, layout.chunk_size
    )
    return StiffnessWriter(path, work, layout, started)


def resume_stiffness_work(path: str | os.PathLike, layout: StiffnessLayout) -> StiffnessWriter:
    """Reopen the work file of an interrupted stiffness study with the same definition (its
    valid chunk records count as done; a torn one is dropped and its chunk computed again).

    Raises
    ------
    ResultFileError
        No work file, a damaged or foreign one, or one started with another robot, task, poses,
        load, targets, bounds or chunk size (one line: run without --resume).
    """
    path = Path(path)
    started = resumable(
        path, "stiffness", layout.definition,
        "robot, task, poses, load, targets, bounds or chunk size",
    )  # fmt: skip
    opened = WorkFile.resume(partial_path(path), layout.fields, layout.n_poses, layout.chunk_size)
    return StiffnessWriter(path, opened, layout, started)


def _add_dimensions(f: Any, robot: Robot, n_poses: int, n_directions: int | None) -> None:
    """The dimensions of a stiffness file: /pose, /coordinate and /load (the coordinate names:
    K_X = dF/dX has rows along the load, columns along the coordinates), /drive,
    /result/eigenvalue, and /directional/direction with ``n_directions``."""
    add_pose_dimension(f, n_poses)
    add_coordinate(f, "coordinate", list(robot.coordinates), "1", "platform coordinate")
    add_coordinate(f, "load", list(robot.coordinates), "1", "load component (along coordinate)")
    add_coordinate(
        f, "drive", np.arange(1, robot.n + 1, dtype=np.int32), "1", "drive number (leg order)"
    )
    add_dimension(f.require_group("result"), "eigenvalue", robot.m, LONG_NAMES["result/eigenvalue"])
    if n_directions is not None:
        group = f.require_group("directional")
        add_dimension(group, "direction", n_directions, LONG_NAMES["directional/direction"])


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
    "StiffnessLayout",
    "StiffnessWriter",
    "create_stiffness_work",
    "read_stiffness_file",
    "resume_stiffness_work",
    "stiffness_layout",
    "stiffness_units",
    "write_stiffness_study",
]
