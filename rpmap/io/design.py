"""Design searches (``rpmap design``): format "rpmap-design", version 1, and the run's journal.

On the base of :mod:`rpmap.io.base` (format, format_version, rpmap_version, complete, provenance,
started/finished, atomic writing, the refusals of :func:`rpmap.io.base.open_result`). Layout (E
evaluated designs, V variables, K objectives):

- ``/parameters`` (E, V): variable values (the values they set in the robot file; unit "SI,
  mixed: …"); ``/variable`` (V,) their names (a coordinate variable);
- ``/objectives/<name>`` (E,), maximised, in the spec's order (root attr ``objectives``;
  coverage and conditioning ``1``, payload the capacity margin's unit);
- ``/constraints/<name>`` (E,): the ``reachable`` and ``nonsingular`` shares of the grid's poses;
- ``/feasible`` (E,) bool, ``/generation`` (E,) int (0: the initial population), ``/level`` (E,)
  int (0: the coarse grid, 1: the full required grid, the confirmations), ``/pareto`` (E,) bool
  (non-dominated among the feasible designs of the coarse level);
- ``/grid/<axis>``: the required workspace (file units).

netCDF model (:mod:`rpmap.io.base`): the dimension ``/design`` (E) without a variable, the
coordinate variable ``/variable``, the grid's coordinate variables; every dataset's axes attached.

Root attributes: the base's, ``robot_name``, ``robot_path`` (the design file), ``robot_yaml`` (the
design file's text), ``best_robot_yaml`` (the best design's robot file), ``method``, ``seed``,
``best`` (row of the best design, a level-1 row), ``lower``, ``upper`` (V,) the search box,
``fixed_signs`` (n,) int8 the best design's fixed drive signs (+1 / -1 fixed, 0 free; files of
rpmap before fixed signs lack it).

While a run goes on every evaluation is appended to the journal ``OUT.journal`` (JSON lines:
a header with the design text and the search settings, then one line per design); ``--resume``
reads it back (:func:`read_journal`) and the finished file replaces it.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rpmap.errors import ResultFileError
from rpmap.grid import MapAxis
from rpmap.io.base import (
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    add_coordinate,
    add_dimension,
    attach_dimensions,
    attr_text,
    check_xarray_size,
    open_result,
    plain_attrs,
    read_grid,
    require_xarray,
    string_dtype,
    variable_attrs,
    write_grid,
    write_result,
)
from rpmap.outputfile import write_error

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

JOURNAL_SUFFIX = ".journal"
#: The unit of ``/parameters``: the variables are the numbers they set in the robot file.
PARAMETER_UNIT = "SI, mixed: the units of the robot-file values the variables set"
COLUMNS = ("parameters", "objectives", "constraints", "feasible", "generation", "level")


def journal_path(out_path: str | os.PathLike) -> Path:
    """The journal of a run writing ``out_path``: ``OUT.journal``."""
    return Path(str(out_path) + JOURNAL_SUFFIX)


class Journal:
    """Append-only record of the evaluated designs of a run (JSON lines, flushed per batch)."""

    def __init__(self, out_path: str | os.PathLike, header: dict[str, Any]) -> None:
        self.path = journal_path(out_path)
        try:
            self._file = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 (closed by close())
            self._file.write(json.dumps({"header": header}) + "\n")
            self._file.flush()
        except OSError as e:  # a missing directory, no permission, a full disk: one line
            raise write_error(self.path, e) from e

    def append(self, records: list[dict[str, Any]]) -> None:
        try:
            for record in records:
                self._file.write(json.dumps(record) + "\n")
            self._file.flush()
        except OSError as e:
            raise write_error(self.path, e) from e

    def close(self) -> None:
        self._file.close()


def read_journal(out_path: str | os.PathLike, header: dict[str, Any]) -> list[dict[str, Any]]:
    """The records of an interrupted run's journal; ResultFileError if there is none or it was
    written for another design file or other settings. A cut last line is dropped."""
    path = journal_path(out_path)
    if not path.is_file():
        raise ResultFileError(f"{path}: no journal of an interrupted run to resume")
    lines = path.read_text(encoding="utf-8").splitlines()
    try:
        stored = json.loads(lines[0])["header"]
    except (IndexError, ValueError, KeyError, TypeError) as e:
        raise ResultFileError(f"{path}: not a design journal ({e})") from None
    if stored != header:
        changed = sorted(k for k in set(stored) | set(header) if stored.get(k) != header.get(k))
        raise ResultFileError(
            f"{path}: written for other settings ({', '.join(changed)}); run without --resume"
        )
    records = []
    for line in lines[1:]:
        try:
            records.append(json.loads(line))
        except ValueError:
            break  # the line being written when the run stopped
    return records


@dataclass(frozen=True)
class DesignFile:
    """A design search read back: parameters (E, V), objectives (E, K), constraints (E, 2),
    the (E,) columns, names, the required grid, the root attrs."""

    parameters: np.ndarray
    objectives: np.ndarray
    constraints: np.ndarray
    feasible: np.ndarray
    generation: np.ndarray
    level: np.ndarray
    pareto: np.ndarray
    names: tuple[str, ...]
    objective_names: tuple[str, ...]
    constraint_names: tuple[str, ...]
    axes: tuple[MapAxis, ...]
    attrs: dict[str, Any]
    objective_units: tuple[str, ...] = ()

    @property
    def best(self) -> int:
        """Row of the best design (confirmed on the full grid)."""
        return int(self.attrs["best"])

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
        """The search as an ``xarray.Dataset`` along ``design`` (evaluation order) with
        ``variable`` (the design variables' names): ``parameters`` (design, variable),
        ``objective_<name>`` and ``constraint_<name>`` (design), ``feasible``, ``generation``,
        ``level``, ``pareto``; ``units`` attrs (none on ``parameters``: each variable has the
        unit of the robot-file value it sets); the root attrs as attrs.

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The arrays would take more than ``max_bytes``.
        """
        xr = require_xarray()
        columns = (self.parameters, self.objectives, self.constraints, self.feasible,
                   self.generation, self.level, self.pareto)  # fmt: skip
        check_xarray_size("design", sum(np.asarray(c).nbytes for c in columns), max_bytes)
        E = int(self.feasible.shape[0])
        coords: dict[str, Any] = {
            "design": ("design", np.arange(E), variable_attrs("1", "evaluated design")),
            "variable": ("variable", list(self.names), variable_attrs("1", "design variable")),
        }
        data: dict[str, Any] = {
            "parameters": (("design", "variable"), self.parameters,
                           {"long_name": "design variables", "unit": PARAMETER_UNIT}),
        }  # fmt: skip
        units = self.objective_units or ("",) * len(self.objective_names)
        for k, (name, unit) in enumerate(zip(self.objective_names, units, strict=True)):
            data[f"objective_{name}"] = (
                "design", self.objectives[:, k], variable_attrs(unit, f"objective {name}")
            )
        for k, name in enumerate(self.constraint_names):
            data[f"constraint_{name}"] = (
                "design", self.constraints[:, k], variable_attrs("1", f"constraint {name}")
            )
        for name, values, long_name in (
            ("feasible", self.feasible, "every constraint holds"),
            ("generation", self.generation, "generation of the search (0: initial population)"),
            ("level", self.level, "grid level (0: coarse, 1: full required grid)"),
            ("pareto", self.pareto, "non-dominated among the feasible coarse-grid designs"),
        ):
            data[name] = ("design", values, variable_attrs("1", long_name))
        return xr.Dataset(data, coords=coords, attrs=dict(self.attrs))


def write_design_file(
    path: str | os.PathLike,
    columns: dict[str, np.ndarray],
    pareto: np.ndarray,
    names: dict[str, tuple[str, ...]],
    axes: tuple[MapAxis, ...],
    attrs: dict[str, Any],
    objective_units: tuple[str, ...],
) -> Path:
    """Write a design search atomically (``path.partial``, then renamed).

    ``columns`` holds every name of :data:`COLUMNS` (``objectives`` (E, K) and ``constraints``
    (E, C) as arrays whose columns are ``names["objectives"]``, ``names["constraints"]``);
    ``names["parameters"]`` the variables.
    """
    E = int(np.asarray(columns["feasible"]).shape[0])
    long_names = {
        "parameters": "design variables", "feasible": "every constraint holds",
        "generation": "generation of the search (0: initial population)",
        "level": "grid level (0: coarse, 1: full required grid)",
        "pareto": "non-dominated among the feasible coarse-grid designs",
    }
    with write_result(path, "design", long_names=long_names) as f:
        for key, value in attrs.items():
            f.attrs[key] = value
        f.attrs["objectives"] = np.array(names["objectives"], dtype=string_dtype())
        f.attrs["constraints"] = np.array(names["constraints"], dtype=string_dtype())
        add_dimension(f, "design", E, "evaluated design, in evaluation order")
        add_coordinate(f, "variable", list(names["parameters"]), "1", "design variable")
        d = f.create_dataset("parameters", data=np.asarray(columns["parameters"], dtype=float))
        d.attrs["unit"] = PARAMETER_UNIT
        attach_dimensions(d, ("design", "variable"))
        for group, unit_of in (
            ("objectives", dict(zip(names["objectives"], objective_units, strict=True))),
            ("constraints", {c: "1" for c in names["constraints"]}),
        ):
            g = f.create_group(group)
            for k, name in enumerate(names[group]):
                d = g.create_dataset(name, data=np.asarray(columns[group], dtype=float)[:, k])
                d.attrs["unit"] = unit_of[name]
                d.attrs["long_name"] = f"{group[:-1]} {name}"
                attach_dimensions(d, ("design",))
        for name in ("feasible", "generation", "level"):
            attach_dimensions(f.create_dataset(name, data=np.asarray(columns[name])), ("design",))
        d = f.create_dataset("pareto", data=np.asarray(pareto, dtype=bool))
        attach_dimensions(d, ("design",))
        write_grid(f, axes)
    return Path(path)


def read_design_file(path: str | os.PathLike) -> DesignFile:
    """Read a design search; ResultFileError (one line) when missing, foreign, of another kind,
    incomplete or damaged (:func:`rpmap.io.base.open_result`)."""
    with open_result(path, "design") as f:
        try:
            data = {name: f[name][()] for name in ("parameters", "feasible", "generation",
                                                   "level", "pareto")}
            labels = {
                "parameters": tuple(attr_text(v) for v in f["variable"][()]),
                "objectives": tuple(attr_text(v) for v in f.attrs["objectives"]),
                "constraints": tuple(attr_text(v) for v in f.attrs["constraints"]),
            }
            for group in ("objectives", "constraints"):
                data[group] = np.stack(
                    [f[group][name][()] for name in labels[group]], axis=1
                ).astype(float)
            objective_units = tuple(
                attr_text(f["objectives"][name].attrs.get("unit", ""))
                for name in labels["objectives"]
            )
            attrs = plain_attrs(f)
            axes = read_grid(f, str(path))
        except READ_ERRORS as e:
            raise ResultFileError(f"{path}: damaged design file ({e})") from e
    return DesignFile(
        parameters=np.asarray(data["parameters"], dtype=float),
        objectives=np.asarray(data["objectives"], dtype=float),
        constraints=np.asarray(data["constraints"], dtype=float),
        feasible=np.asarray(data["feasible"], dtype=bool),
        generation=np.asarray(data["generation"], dtype=int),
        level=np.asarray(data["level"], dtype=int),
        pareto=np.asarray(data["pareto"], dtype=bool),
        names=labels["parameters"],
        objective_names=labels["objectives"],
        constraint_names=labels["constraints"],
        axes=axes,
        attrs=attrs,
        objective_units=objective_units,
    )


__all__ = ["DesignFile", "Journal", "journal_path", "read_design_file", "read_journal",
           "write_design_file"]
