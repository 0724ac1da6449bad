"""Size limits of rpmap's options, in one place.

Every integer option of the ``rpmap`` command is bounded (``click.IntRange`` with a minimum and a
maximum): a value outside is one line and exit status 2 while the command line is read, before
anything is computed or allocated (``tests/test_attacks_inputs.py`` checks every such option of
the command tree). The bounds are these, and those next to the code they protect:
:data:`rpmap.grid.MAX_AXIS_POINTS` and :data:`rpmap.grid.MAX_GRID_POSES` (grids),
:data:`rpmap.signs.MAX_DRIVES` (sign vectors), :data:`rpmap.forces.cycle.MAX_SAMPLES` (cycles,
and the control steps of a simulation), :data:`rpmap.plotting.map_slice.MAX_PANELS` (figures).
Where a size is a product (directions × poses, perturbed cycles × cycle points, grid poses /
chunk size), the product is checked too, also before anything is allocated.
"""

from __future__ import annotations

#: Workers of a map, capacity or design run (``-j``).
MAX_JOBS = 256
#: Poses per chunk (``--chunk-size``): a chunk's results are held in memory until written.
MAX_CHUNK_SIZE = 1 << 20
#: Chunks of one map or capacity run (grid poses / chunk size; the work file indexes each).
MAX_CHUNKS = 1 << 22
#: Sampled directions of K_S (``stiffness eval|control --directions``, ``--sweep``) ...
MAX_DIRECTIONS = 3600
#: ... and directions × poses (the table of K_S values held in memory).
MAX_DIRECTION_VALUES = 10_000_000
#: Perturbed cycles re-solved by ``trajectory --samples`` ...
MAX_PERTURBED_CYCLES = 10_000
#: ... and perturbed cycles × cycle points (the perturbed loads and drive forces in memory).
MAX_PERTURBED_POINTS = 4_000_000
#: Seeds (``--seed``): the range numpy's and optuna's generators take.
MAX_SEED = 2**32 - 1
#: ``rpmap design``: generations (``--maxiter``), population factor (``--popsize``) and
#: designs confirmed on the full grid (``--confirm``).
MAX_GENERATIONS = 1000
MAX_POPSIZE = 1000
MAX_CONFIRM = 1000
#: Voxels per axis of ``plot volume --max-voxels`` (matplotlib draws every one).
MAX_VOXELS = 100
#: Integrator steps per control period of ``simulate`` (``--control-period / --max-step``).
MAX_SUBSTEPS = 1000

__all__ = [
    "MAX_CHUNKS",
    "MAX_CHUNK_SIZE",
    "MAX_CONFIRM",
    "MAX_DIRECTIONS",
    "MAX_DIRECTION_VALUES",
    "MAX_GENERATIONS",
    "MAX_JOBS",
    "MAX_PERTURBED_CYCLES",
    "MAX_PERTURBED_POINTS",
    "MAX_POPSIZE",
    "MAX_SEED",
    "MAX_SUBSTEPS",
    "MAX_VOXELS",
]
