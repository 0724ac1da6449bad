"""rpmap: anti-backlash area maps, drive-force distribution and active stiffness of redundantly
actuated parallel robots (after Florián, "Active stiffness and anti-backlash control of redundant
parallel robots", CTU Prague).

The names a user needs are here (:data:`__all__`)::

    import rpmap
    robot = rpmap.load_robot("robots/planar_4rr.yaml")
    m = rpmap.map_areas(robot)  # in memory; out_path=... writes a file

Importing rpmap is cheap and without side effects: the names load their modules (numba kernels,
h5py, scipy) on first use (PEP 562). The ``rpmap`` command is in :mod:`rpmap.cli`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from rpmap._version import __version__
from rpmap.errors import (
    InputFileError,
    PoseError,
    ResultFileError,
    RobotFileError,
    RpmapError,
    SolverError,
)

#: Public name -> the module that defines it (imported on first use).
_LAZY: dict[str, str] = {
    "Robot": "rpmap.robot",
    "load_robot": "rpmap.robot",
    "load_robot_text": "rpmap.robot",
    "KinematicsResult": "rpmap.kinematics",
    "evaluate_kinematics": "rpmap.kinematics",
    "DriveBounds": "rpmap.feasibility",
    "ENGINES": "rpmap.feasibility",
    "FeasibilityEngine": "rpmap.feasibility",
    "make_engine": "rpmap.feasibility",
    "build_axes": "rpmap.grid",
    "map_areas": "rpmap.jobs",
    "map_capacity": "rpmap.jobs",
    "read_result": "rpmap.io",
    "MapFile": "rpmap.io",
    "CapacityFile": "rpmap.io",
    "StiffnessFile": "rpmap.io",
    "TrajectoryFile": "rpmap.io",
    "SimulationFile": "rpmap.io",
    "compute_trajectory": "rpmap.forces.trajectory",
    "ForceDistributor": "rpmap.control",
    "SignScheduler": "rpmap.control",
    "simulate": "rpmap.control",
    "DesignSpec": "rpmap.design",
    "load_design": "rpmap.design",
    "evaluate_design": "rpmap.design",
    "design_robot": "rpmap.design",
    "DesignFile": "rpmap.io",
}

__all__ = [
    "CapacityFile",
    "DesignFile",
    "DesignSpec",
    "DriveBounds",
    "ENGINES",
    "FeasibilityEngine",
    "ForceDistributor",
    "InputFileError",
    "KinematicsResult",
    "MapFile",
    "PoseError",
    "ResultFileError",
    "Robot",
    "RobotFileError",
    "RpmapError",
    "SignScheduler",
    "SimulationFile",
    "SolverError",
    "StiffnessFile",
    "TrajectoryFile",
    "__version__",
    "build_axes",
    "compute_trajectory",
    "design_robot",
    "evaluate_design",
    "evaluate_kinematics",
    "load_design",
    "load_robot",
    "load_robot_text",
    "make_engine",
    "map_areas",
    "map_capacity",
    "read_result",
    "simulate",
]

if TYPE_CHECKING:
    from rpmap.control import ForceDistributor, SignScheduler, simulate
    from rpmap.design import DesignSpec, design_robot, evaluate_design, load_design
    from rpmap.feasibility import ENGINES, DriveBounds, FeasibilityEngine, make_engine
    from rpmap.forces.trajectory import compute_trajectory
    from rpmap.grid import build_axes
    from rpmap.io import (
        CapacityFile,
        DesignFile,
        MapFile,
        SimulationFile,
        StiffnessFile,
        TrajectoryFile,
        read_result,
    )
    from rpmap.jobs import map_areas, map_capacity
    from rpmap.kinematics import KinematicsResult, evaluate_kinematics
    from rpmap.robot import Robot, load_robot, load_robot_text


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rpmap' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
