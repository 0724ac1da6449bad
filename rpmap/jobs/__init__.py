"""Jobs over a grid: the one chunk runner (joblib threads/processes or Dask), the map jobs built
on it, and the cost model.

- :mod:`rpmap.jobs.runner`: :func:`run_chunks` runs any map-like job given a per-chunk task and
  a work-file writer (ordered writing, resume, bounded memory, the same file for any ``-j``);
- :mod:`rpmap.jobs.areas`: :func:`map_areas`, the anti-backlash map;
- :mod:`rpmap.jobs.capacity`: :func:`map_capacity`, the capacity margins over a grid;
- :mod:`rpmap.jobs.stiffness`: ``study_stiffness``, a stiffness control study solved in chunks
  of poses by worker processes, and ``study_stiffness_file``, the same into a stiffness file
  through its work file (``--resume``) (imported from there: the area maps do not need them);
- :mod:`rpmap.jobs.cost`: time and size estimates from the engines' declared cost, and the
  resource checks.
"""

from __future__ import annotations

from rpmap.jobs.areas import DEFAULT_SINGULAR_THRESHOLD, map_areas
from rpmap.jobs.capacity import map_capacity
from rpmap.jobs.cost import check_resources, estimate_seconds
from rpmap.jobs.runner import BACKENDS, DEFAULT_N_JOBS, run_chunks

__all__ = [
    "BACKENDS",
    "DEFAULT_N_JOBS",
    "DEFAULT_SINGULAR_THRESHOLD",
    "check_resources",
    "estimate_seconds",
    "map_areas",
    "map_capacity",
    "run_chunks",
]
