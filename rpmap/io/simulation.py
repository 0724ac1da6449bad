"""HDF5 file of one closed-loop simulation (``rpmap simulate``): format "rpmap-simulation", v1.

On the base of :mod:`rpmap.io.base` (format, format_version, rpmap_version, complete, provenance,
started/finished, atomic writing, the refusals of :func:`rpmap.io.base.open_result`). Layout (N samples at the control instants, m coordinates, n drives; every dataset has a
``unit`` attribute — one unit per column, comma-separated, where columns differ):

- ``/t`` (N,) s
- ``/X``, ``/X_d``, ``/error`` (N, m): pose, desired pose, X_d − X in FILE units (m, deg)
- ``/phi`` (N, n) drive coordinates, ``/theta`` (N, n) motor coordinates (deg for rotary
  drives, m for linear ones; θ = i·φ on the motor side), ``/delta`` (N, n) gear deflection
  θ/i − φ (deg or m)
- ``/contact`` (N, n) bool: a gear flank in contact
- ``/tau_cmd``, ``/tau`` (N, n): output torque commanded by the distribution and transmitted by
  the gear (N m or N, positive along +φ; rpmap's T_a = −τ); ``/u`` (N, n) motor torques
- ``/no_contact/drive`` (E,) int64 (0-based), ``/no_contact/start``, ``/no_contact/stop`` (E,) s:
  every interval without contact

The netCDF model of :mod:`rpmap.io.base` (files of this rpmap): ``/t`` is the coordinate variable
of ``t``; root coordinate variables ``/coordinate`` (the coordinate names) and ``/drive`` (1…n);
the dimension ``/no_contact/interval`` (E); each dataset's dimensions in :data:`DIMENSIONS`.

Root attributes: format, format_version, rpmap_version, robot_name, robot_path, robot_yaml,
cycle_path, cycle_text, command, coordinates, distribution, sign ('+-' string of rpmap's T_a
signs, "" for min-norm), gear_ratio, motor_inertia, backlash (rad or m), stiffness, damping,
options and summary (JSON), T_min, T_max, fixed_signs (n,) int8 (+1 / -1 where a drive's sign is
fixed, 0 free; files of rpmap before fixed signs lack it), started, finished, complete (False
until the file is closed; written as OUTPUT.partial and renamed).
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from rpmap.io.base import (
    KINDS,
    READ_ERRORS,
    XARRAY_MAX_BYTES,
    add_coordinate,
    add_dimension,
    attach_dimensions,
    attr_text,
    check_xarray_size,
    create_dataset,
    damaged,
    open_result,
    require_xarray,
    variable_attrs,
    write_result,
)
from rpmap.outputfile import text_output

if TYPE_CHECKING:
    import xarray  # optional: pip install "rpmap[xarray]"

FORMAT = KINDS["simulation"].format
FORMAT_VERSION = KINDS["simulation"].version
ARRAYS = (
    "t",
    "X",
    "X_d",
    "error",
    "phi",
    "theta",
    "delta",
    "contact",
    "tau_cmd",
    "tau",
    "u",
    "no_contact/drive",
    "no_contact/start",
    "no_contact/stop",
)
#: Dimensions of every dataset of a simulation file; /t is the coordinate variable of ``t``.
DIMENSIONS = {
    "t": ("t",),
    "X": ("t", "coordinate"),
    "X_d": ("t", "coordinate"),
    "error": ("t", "coordinate"),
    "phi": ("t", "drive"),
    "theta": ("t", "drive"),
    "delta": ("t", "drive"),
    "contact": ("t", "drive"),
    "tau_cmd": ("t", "drive"),
    "tau": ("t", "drive"),
    "u": ("t", "drive"),
    "no_contact/drive": ("interval",),
    "no_contact/start": ("interval",),
    "no_contact/stop": ("interval",),
}
#: ``long_name`` of every dataset of a simulation file.
LONG_NAMES = {
    "t": "time at the control instants",
    "X": "pose (coordinates in file units)",
    "X_d": "desired pose (coordinates in file units)",
    "error": "pose error X_d - X",
    "phi": "drive coordinates",
    "theta": "motor coordinates",
    "delta": "gear deflection theta/i - phi",
    "contact": "a gear flank is in contact",
    "tau_cmd": "output torque commanded by the distribution",
    "tau": "output torque transmitted by the gear",
    "u": "motor torque",
    "no_contact/interval": "interval without contact",
    "no_contact/drive": "drive without contact (0-based)",
    "no_contact/start": "start of the interval without contact",
    "no_contact/stop": "end of the interval without contact",
}
#: Root attributes stored as JSON text.
JSON_ATTRS = (
    "coordinates",
    "gear_ratio",
    "motor_inertia",
    "backlash",
    "stiffness",
    "damping",
    "options",
    "summary",
)


def write_simulation_file(
    path: str | os.PathLike, attrs: dict[str, Any], arrays: dict, units: dict[str, str]
) -> Path:
    """Write a simulation file atomically (``path.partial``, then renamed).

    Parameters
    ----------
    attrs
        Root attributes (str, numbers, arrays; lists/dicts are stored as JSON text).
    arrays, units
        Every name of :data:`ARRAYS` → array in file units, and → its unit string.
    """
    missing = [a for a in ARRAYS if a not in arrays or a not in units]
    if missing:
        raise ValueError(f"missing arrays or units {missing}")
    with write_result(path, "simulation", LONG_NAMES) as f:
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, list | dict | tuple) else value
        for name in ARRAYS:
            d = create_dataset(f, name, data=np.asarray(arrays[name]))
            d.attrs["unit"] = units[name]
        f["t"].make_scale("t")
        add_coordinate(
            f, "coordinate", [str(c) for c in attrs["coordinates"]], "1", "platform coordinate"
        )
        n_drives = np.shape(arrays["phi"])[1]
        add_coordinate(
            f, "drive", np.arange(1, n_drives + 1, dtype=np.int32), "1", "drive number (leg order)"
        )
        add_dimension(
            f["no_contact"],
            "interval",
            len(arrays["no_contact/drive"]),
            LONG_NAMES["no_contact/interval"],
        )
        for name in ARRAYS[1:]:
            attach_dimensions(f[name], DIMENSIONS[name])
    return Path(path)


@dataclass(frozen=True)
class SimulationFile:
    """A simulation file read back: arrays by name, units, attributes (JSON ones decoded)."""

    arrays: dict[str, np.ndarray]
    units: dict[str, str]
    attrs: dict[str, Any]

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Coordinate names (the robot's)."""
        return tuple(self.attrs["coordinates"])

    @property
    def summary(self) -> dict[str, Any]:
        """The run's figures (see :class:`rpmap.control.simulation.SimulationSummary`)."""
        return self.attrs["summary"]

    def motor_work(self) -> np.ndarray:
        """Shape (N, n) J: the work each motor has done up to each sample,
        ``W_k = Σ_{j<k} u_j (θ_{j+1} − θ_j)`` (exact: u is held over a period; θ in rad or m).

        The file holds θ at the N control instants only, so the last period's work is not in
        ``W``; the summary's ``motor_energy`` (the sum over the drives) includes it.
        """
        theta = np.array(self.arrays["theta"], dtype=float, copy=True)
        units = [u.strip() for u in self.units["theta"].split(",")]
        rotary = np.array([u.startswith("deg") for u in units])
        theta[:, rotary] = np.radians(theta[:, rotary])
        u = np.asarray(self.arrays["u"], dtype=float)
        work = np.zeros_like(theta)
        np.cumsum(u[:-1] * np.diff(theta, axis=0), axis=0, out=work[1:])
        return work

    def to_xarray(self, max_bytes: int = XARRAY_MAX_BYTES) -> xarray.Dataset:
        """The simulation as an ``xarray.Dataset`` along ``t`` (s) with ``coordinate`` and
        ``drive``; the intervals without contact along ``interval`` (``no_contact_<name>``);
        ``units`` attrs; the root attrs (JSON ones as text) as attrs.

        Raises
        ------
        RpmapError
            xarray is not installed (``pip install "rpmap[xarray]"``).
        ResultFileError
            The arrays would take more than ``max_bytes``.
        """
        xr = require_xarray()
        nbytes = sum(np.asarray(v).nbytes for v in self.arrays.values())
        check_xarray_size("simulation", nbytes, max_bytes)
        coords = {
            "t": ("t", self.arrays["t"], variable_attrs(self.units["t"], LONG_NAMES["t"])),
            "coordinate": (
                "coordinate",
                list(self.coordinates),
                variable_attrs("1", "platform coordinate"),
            ),
            "drive": (
                "drive",
                np.arange(1, np.shape(self.arrays["phi"])[1] + 1, dtype=np.int32),
                variable_attrs("1", "drive number (leg order)"),
            ),
        }
        data = {
            name.replace("/", "_"): (
                DIMENSIONS[name],
                self.arrays[name],
                variable_attrs(self.units[name], LONG_NAMES[name]),
            )
            for name in ARRAYS[1:]
        }
        attrs = {
            k: json.dumps(v) if k in JSON_ATTRS else v
            for k, v in self.attrs.items()
            if k != "coordinates"  # CF reserves it
        }
        attrs["coordinate_names"] = list(self.coordinates)
        return xr.Dataset(data, coords=coords, attrs=attrs)


def read_simulation_file(path: str | os.PathLike) -> SimulationFile:
    """Read a simulation file; ResultFileError (one line) when missing, foreign, of another kind,
    incomplete or damaged (:func:`rpmap.io.base.open_result`)."""
    with open_result(path, "simulation") as f:
        try:
            attrs = {
                k: (attr_text(v) if isinstance(v, bytes | str) else v) for k, v in f.attrs.items()
            }
            for key in JSON_ATTRS:
                attrs[key] = json.loads(attrs[key])
            arrays = {name: f[name][()] for name in ARRAYS}
            units = {name: attr_text(f[name].attrs["unit"]) for name in ARRAYS}
        except READ_ERRORS as e:
            raise damaged(path, "simulation file", e) from e
    return SimulationFile(arrays=arrays, units=units, attrs=attrs)


def write_simulation_csv(
    path: str | os.PathLike | TextIO,
    coordinates: tuple[str, ...],
    force_units: tuple[str, ...],
    arrays: dict,
) -> None:
    """One row per sample: t, X, X_d (``coordinates`` as in files: m, deg), τ_cmd, τ, contact
    per drive; column names carry the unit. ``arrays`` as for :func:`write_simulation_file`.
    ``path`` may be an open text stream (written to, not closed); a path is written through
    :func:`rpmap.outputfile.atomic_output`."""
    header = [
        "t",
        *coordinates,
        *(f"{c}_d" for c in coordinates),
        *(f"tau_cmd_{k + 1}[{u}]" for k, u in enumerate(force_units)),
        *(f"tau_{k + 1}[{u}]" for k, u in enumerate(force_units)),
        *(f"contact_{k + 1}" for k in range(len(force_units))),
    ]
    with text_output(path) as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for p in range(len(arrays["t"])):
            values = [arrays[key][p] for key in ("X", "X_d", "tau_cmd", "tau")]
            writer.writerow(
                [
                    repr(float(arrays["t"][p])),
                    *(repr(float(v)) for row in values for v in row),
                    *(int(v) for v in arrays["contact"][p]),
                ]
            )


__all__ = [
    "ARRAYS",
    "FORMAT",
    "FORMAT_VERSION",
    "SimulationFile",
    "read_simulation_file",
    "write_simulation_csv",
    "write_simulation_file",
]
