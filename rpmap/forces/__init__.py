"""Drive forces along a work cycle (thesis 4.2.2, 5.2.1): cycles, the QP distribution (4.2.9),
the search for one sign vector serving the whole cycle, and robustness to load errors.

Modules: :mod:`~rpmap.forces.cycle` (cycle files, exact sampling), :mod:`~rpmap.forces.distribution`
(QP per point), :mod:`~rpmap.forces.search` (candidate sets A/B, exact search, sign switches),
:mod:`~rpmap.forces.robustness` (random perturbation, exact robustness radius),
:mod:`~rpmap.forces.vertex` (vectorised feasibility certificates and exact QP for small n − m),
:mod:`~rpmap.forces.map_cycle` (a cycle on an anti-backlash map: same robot, nearest grid poses,
the area holding the most points).
"""

from __future__ import annotations

from rpmap.forces.cycle import (
    CycleDescription,
    CycleSamples,
    load_cycle,
    parse_cycle,
    read_cycle,
    read_cycle_csv,
    sample_cycle,
)
from rpmap.forces.distribution import (
    STATUS_INFEASIBLE,
    STATUS_NAMES,
    STATUS_SOLVED,
    STATUS_UNDECIDED,
    DistributionResult,
    distribute_forces,
    distribute_forces_many,
    minimum_norm_forces,
)
from rpmap.forces.map_cycle import AreaChoice, check_same_robot, choose_area, nearest_grid_indices
from rpmap.forces.robustness import PerturbationResult, perturbation_test, robustness_radius
from rpmap.forces.search import (
    SignFailure,
    SignInterval,
    SignSearchResult,
    analyse_failures,
    candidate_set_a,
    candidate_set_b,
    feasibility_mask,
    find_sign_vectors,
    plan_sign_switches,
    violations,
)

__all__ = [
    "STATUS_INFEASIBLE",
    "STATUS_NAMES",
    "STATUS_SOLVED",
    "STATUS_UNDECIDED",
    "AreaChoice",
    "CycleDescription",
    "CycleSamples",
    "DistributionResult",
    "PerturbationResult",
    "SignFailure",
    "SignInterval",
    "SignSearchResult",
    "analyse_failures",
    "candidate_set_a",
    "candidate_set_b",
    "check_same_robot",
    "choose_area",
    "distribute_forces",
    "distribute_forces_many",
    "feasibility_mask",
    "find_sign_vectors",
    "load_cycle",
    "minimum_norm_forces",
    "nearest_grid_indices",
    "parse_cycle",
    "perturbation_test",
    "plan_sign_switches",
    "read_cycle",
    "read_cycle_csv",
    "robustness_radius",
    "sample_cycle",
    "violations",
]
