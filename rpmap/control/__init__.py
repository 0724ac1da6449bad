"""Online anti-backlash control (thesis 4.2.22–23).

The drive-force distribution of every control period (:class:`ForceDistributor`), the choice of
the sign vector along the way (:class:`SignScheduler`), and a closed-loop simulation of a robot
with gear backlash that compares distributions (:func:`simulate`). Nothing is compiled at import:
the kernels load on first use.
"""

from __future__ import annotations

from rpmap.control.distributor import Distribution, ForceDistributor, min_norm_forces
from rpmap.control.scheduler import SignScheduler
from rpmap.control.simulation import (
    DISTRIBUTIONS,
    DriveParameters,
    SimulationOptions,
    SimulationResult,
    SimulationSummary,
    cycle_sign_vector,
    drive_parameters,
    make_distributor,
    simulate,
)

__all__ = [
    "DISTRIBUTIONS",
    "Distribution",
    "DriveParameters",
    "ForceDistributor",
    "SignScheduler",
    "SimulationOptions",
    "SimulationResult",
    "SimulationSummary",
    "cycle_sign_vector",
    "drive_parameters",
    "make_distributor",
    "min_norm_forces",
    "simulate",
]
