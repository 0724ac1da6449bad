"""Active and passive workspace stiffness and its control by redundant drives (thesis 4.1, 5.1).

- :mod:`rpmap.stiffness.matrices`: K_Xa (4.1.7a), K_Xp (4.1.8), gears (5.1.6), eigenvalues,
  directional stiffness K_S (4.1.33), direction sampling;
- :mod:`rpmap.stiffness.tasks`: the control tasks 4.1.2.1–4.1.2.5 (+ ``max-k11``) per pose;
- :mod:`rpmap.stiffness.estimate`: K_S from forces measured at two poses (5.1.1, 5.1.2).

All functions take arrays (J⁺ (P, n, m), Hessians (P, n, m, m)); :func:`evaluate_kinematics`
of :mod:`rpmap.kinematics` provides them for a robot.
"""

from __future__ import annotations

from rpmap.stiffness.estimate import (
    StiffnessEstimate,
    estimate_directional_stiffness,
    estimate_from_readings,
    read_force_measurements,
)
from rpmap.stiffness.matrices import (
    StiffnessMatrices,
    active_stiffness,
    apply_gear_ratios,
    directional_stiffness,
    evaluate_stiffness,
    is_positive_definite,
    passive_stiffness,
    sample_directions,
    stiffness_eigenvalues,
)
from rpmap.stiffness.tasks import (
    STATUS_NAMES,
    TASKS,
    StiffnessTaskResult,
    check_drive_count,
    directional_profile,
    isotropy_equation_count,
    required_drives,
    solve_stiffness_task,
    sweep_max_directional,
)

__all__ = [
    "STATUS_NAMES",
    "TASKS",
    "StiffnessEstimate",
    "StiffnessMatrices",
    "StiffnessTaskResult",
    "active_stiffness",
    "apply_gear_ratios",
    "check_drive_count",
    "directional_profile",
    "directional_stiffness",
    "estimate_directional_stiffness",
    "estimate_from_readings",
    "evaluate_stiffness",
    "is_positive_definite",
    "isotropy_equation_count",
    "passive_stiffness",
    "read_force_measurements",
    "required_drives",
    "sample_directions",
    "solve_stiffness_task",
    "stiffness_eigenvalues",
    "sweep_max_directional",
]
