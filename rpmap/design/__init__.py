"""Designing a robot's geometry: design files, evaluation of a design, the search.

- :mod:`rpmap.design.expressions`: ``${EXPR}`` values over the design variables (a safe AST walk);
- :mod:`rpmap.design.spec`: :func:`load_design`, the design file (robot with variables, required
  workspace, objectives, constraints);
- :mod:`rpmap.design.evaluate`: :func:`evaluate_design`, a design's objectives and constraints
  with the exact nullspace engine;
- :mod:`rpmap.design.search`: :func:`run_search`, differential evolution or NSGA-II over the
  variables' box, coarse-to-fine;
- :mod:`rpmap.design.run`: :func:`design_robot`, the search written to a result file.
"""

from __future__ import annotations

from rpmap.design.evaluate import Evaluation, evaluate_design
from rpmap.design.run import DesignRun, design_robot
from rpmap.design.search import SearchResult, pareto_front, run_search
from rpmap.design.spec import DesignSpec, load_design

__all__ = [
    "DesignRun",
    "DesignSpec",
    "Evaluation",
    "SearchResult",
    "design_robot",
    "evaluate_design",
    "load_design",
    "pareto_front",
    "run_search",
]
