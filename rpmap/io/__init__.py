"""rpmap's result files (HDF5): one base, one module per result kind; the only h5py user.

- :mod:`rpmap.io.base`: what every result file has and guarantees (format, format_version,
  rpmap_version, complete, provenance, a unit on every dataset, atomic writing) and
  :func:`open_result`, the one check every reader makes;
- :mod:`rpmap.io.areas`: anti-backlash area maps (``rpmap areas``);
- :mod:`rpmap.io.capacity`: capacity margins (``rpmap capacity``, ``rpmap areas --capacity``);
- :mod:`rpmap.io.stiffness`: stiffness control studies (``rpmap stiffness control``);
- :mod:`rpmap.io.trajectory`: work-cycle analyses (``rpmap trajectory``);
- :mod:`rpmap.io.simulation`: closed-loop simulations (``rpmap simulate``);
- :mod:`rpmap.io.design`: design searches (``rpmap design``);
- :mod:`rpmap.io.results`: :func:`read_result`, one reader for any kind (by its ``format``).
- :mod:`rpmap.io.workfile`: the work file ``OUT.partial`` of the chunked jobs (areas, capacity): a
  header, then one checksummed record per chunk, never rewritten (``--resume`` after any failure).
"""

from __future__ import annotations

from rpmap.io.areas import MapFile, MapHeader, MapWriter, create_map, read_map, resume_map
from rpmap.io.base import KINDS, ResultKind, open_result
from rpmap.io.capacity import CapacityFile, CapacityWriter, read_capacity
from rpmap.io.design import DesignFile, read_design_file
from rpmap.io.results import READERS, Result, read_result
from rpmap.io.simulation import (
    SimulationFile,
    read_simulation_file,
    write_simulation_csv,
    write_simulation_file,
)
from rpmap.io.stiffness import StiffnessFile, read_stiffness_file, write_stiffness_study
from rpmap.io.trajectory import (
    TrajectoryFile,
    read_trajectory_file,
    write_trajectory_csv,
    write_trajectory_result,
)

__all__ = [
    "KINDS",
    "READERS",
    "CapacityFile",
    "CapacityWriter",
    "DesignFile",
    "MapFile",
    "MapHeader",
    "MapWriter",
    "Result",
    "ResultKind",
    "SimulationFile",
    "StiffnessFile",
    "TrajectoryFile",
    "create_map",
    "open_result",
    "read_capacity",
    "read_design_file",
    "read_map",
    "read_result",
    "read_simulation_file",
    "read_stiffness_file",
    "read_trajectory_file",
    "resume_map",
    "write_simulation_csv",
    "write_simulation_file",
    "write_stiffness_study",
    "write_trajectory_csv",
    "write_trajectory_result",
]
