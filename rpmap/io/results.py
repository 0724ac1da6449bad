"""One reader for every result kind: :func:`read_result` chooses by the file's ``format``."""

from __future__ import annotations

import os
from collections.abc import Callable

from rpmap.io.areas import MapFile, read_map
from rpmap.io.base import KINDS, attr_text, open_result
from rpmap.io.capacity import CapacityFile, read_capacity
from rpmap.io.design import DesignFile, read_design_file
from rpmap.io.simulation import SimulationFile, read_simulation_file
from rpmap.io.stiffness import StiffnessFile, read_stiffness_file
from rpmap.io.trajectory import TrajectoryFile, read_trajectory_file

#: Any result read back.
Result = MapFile | CapacityFile | StiffnessFile | TrajectoryFile | SimulationFile | DesignFile

#: The reader of each result kind (keys of :data:`rpmap.io.base.KINDS`).
READERS: dict[str, Callable[[str | os.PathLike[str]], Result]] = {
    "areas": read_map,
    "capacity": read_capacity,
    "stiffness": read_stiffness_file,
    "trajectory": read_trajectory_file,
    "simulation": read_simulation_file,
    "design": read_design_file,
}


def read_result(path: str | os.PathLike[str]) -> Result:
    """Read a finished result file of any kind, chosen by its ``format`` attribute.

    Returns the kind's reader object (:class:`~rpmap.io.areas.MapFile` for an areas map,
    :class:`~rpmap.io.capacity.CapacityFile`, :class:`~rpmap.io.stiffness.StiffnessFile`,
    :class:`~rpmap.io.trajectory.TrajectoryFile`, :class:`~rpmap.io.simulation.SimulationFile`,
    :class:`~rpmap.io.design.DesignFile`).

    Raises
    ------
    ResultFileError
        The refusals of :func:`rpmap.io.base.open_result` (missing, empty, truncated, foreign,
        work file, incomplete, newer version), or the kind's reader's (damaged).
    """
    with open_result(path, tuple(READERS)) as f:
        fmt = attr_text(f.attrs["format"])
    kind = next(k.name for k in KINDS.values() if k.format == fmt)
    return READERS[kind](path)


__all__ = ["READERS", "Result", "read_result"]
