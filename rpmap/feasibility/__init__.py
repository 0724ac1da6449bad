"""Anti-backlash feasibility engines (thesis 4.2.3): which sign vectors s are good at which poses.

Sign vector s is good at a pose when ``exists T_as: J⁺ᵀ D(s) T_as = 0, T_min <= T_as <= T_max_eff``
(``T_max_eff``: T_max where finite, ``MAX_FORCE_RATIO * T_min`` where infinite). Three engines
behind one declared protocol (:class:`FeasibilityEngine`: ``engine.test(jacobians (P, n, m),
bounds) -> FeasibilityResult``, its bit-packed ``test_bits``, settings and cost), registered in
:data:`ENGINES`:

- ``nullspace`` (default): exact, solver-free, vectorised over poses (vertices of the force
  polytope in the null space of J⁺ᵀ);
- ``lp``: a HiGHS feasibility LP per pose and sign vector (scipy.optimize.linprog);
- ``qp``: the thesis's minimum-norm QP per pose and sign vector (qpsolvers, default piqp).

Results cover all 2**n sign vectors (index rule in :mod:`rpmap.signs`); only the canonical half is
computed (s good <=> -s good). Solver engines report undecided solves separately, never as "no".
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from rpmap.errors import SolverError
from rpmap.feasibility.base import (
    MAX_FORCE_RATIO,
    DriveBounds,
    FeasibilityEngine,
    FeasibilityResult,
    pack_bits,
    pack_result,
)
from rpmap.feasibility.lp import LPEngine
from rpmap.feasibility.nullspace import NullspaceEngine
from rpmap.feasibility.qp import QPEngine

__all__ = [
    "ENGINES",
    "MAX_FORCE_RATIO",
    "DriveBounds",
    "FeasibilityEngine",
    "FeasibilityResult",
    "LPEngine",
    "NullspaceEngine",
    "QPEngine",
    "make_engine",
    "pack_bits",
    "pack_result",
]

#: The engines by name: the only list of them (``rpmap areas --engine`` offers its keys). A new
#: engine is a module of this package with a class implementing :class:`FeasibilityEngine`,
#: constructed as ``Engine(solver=..., **options)``, and one entry here.
ENGINES: dict[str, Callable[..., FeasibilityEngine]] = {
    "nullspace": NullspaceEngine,
    "qp": QPEngine,
    "lp": LPEngine,
}


def make_engine(name: str, solver: str | None = None, **options: Any) -> FeasibilityEngine:
    """Engine ``name`` (a key of :data:`ENGINES`) using ``solver`` (None: the engine's default).

    ``solver`` is a linprog method for "lp" ("highs", "highs-ds", "highs-ipm"), a qpsolvers
    backend for "qp" ("piqp", "osqp", "clarabel", "highs", "daqp", ...) and must be None for
    "nullspace". ``options`` go to the engine's constructor (e.g. ``method="vertices"`` for
    "nullspace", ``settings={...}`` for "qp").

    Raises
    ------
    SolverError
        Unknown engine, a solver given to "nullspace", or a solver that is not installed.
    """
    try:
        engine_class = ENGINES[name]
    except KeyError:
        raise SolverError(
            f"unknown feasibility engine {name!r}; choose one of {', '.join(ENGINES)}"
        ) from None
    engine = engine_class(solver=solver, **options)
    logging.getLogger(__name__).info("feasibility engine %s (solver %s)", name, solver or "default")
    return engine
