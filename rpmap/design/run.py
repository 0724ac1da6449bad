"""``rpmap design`` as a library call: search a design file's box, write every evaluated design
(HDF5), and the best design's robot file."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rpmap.capacity import margin_unit
from rpmap.design.search import Record, SearchResult, population_size, run_search
from rpmap.design.spec import CONSTRAINTS, DesignSpec
from rpmap.io.design import Journal, journal_path, read_journal, write_design_file


@dataclass(frozen=True)
class DesignRun:
    """A finished search: the result, the best design's parameters, figures and robot text."""

    result: SearchResult
    best_x: np.ndarray
    best: Record
    robot_yaml: str
    out_path: Path

    def summary(self, spec: DesignSpec) -> dict:
        """The figures ``rpmap design --json`` prints."""
        e = self.best.evaluation
        return {
            "output": str(self.out_path),
            "evaluated": len(self.result.records),
            "best": dict(zip(spec.names, self.best_x.tolist(), strict=True)),
            "objectives": dict(zip(spec.objectives, e.objectives.tolist(), strict=True)),
            "constraints": dict(zip(CONSTRAINTS, e.constraints.tolist(), strict=True)),
            "feasible": e.feasible,
        }


def objective_units(spec: DesignSpec) -> tuple[str, ...]:
    """The unit of each objective column (payload: the capacity margin's)."""
    payload = margin_unit(tuple(a.angular for a in spec.axes))
    return tuple(payload if name == "payload" else "1" for name in spec.objectives)


def design_robot(
    spec: DesignSpec,
    out_path: str | os.PathLike,
    *,
    seed: int,
    maxiter: int,
    popsize: int = 15,
    workers: int = 1,
    confirm: int = 3,
    resume: bool = False,
    command: str = "",
    progress: Callable[[int], None] = lambda count: None,
) -> DesignRun:
    """Search ``spec``, write ``out_path`` (:mod:`rpmap.io.design`) and return the run.

    ``resume``: re-use the designs of the interrupted run's journal (same design file and
    settings, else :class:`rpmap.errors.ResultFileError`); without it a journal is started anew.
    See :func:`rpmap.design.search.run_search` for the other parameters.
    """
    header = {
        "design_yaml": spec.text, "seed": int(seed), "maxiter": int(maxiter),
        "popsize": int(popsize), "confirm": int(confirm),
    }
    cached = [Record.from_json(r) for r in read_journal(out_path, header)] if resume else []
    journal = Journal(out_path, header)
    try:
        journal.append([r.to_json() for r in cached])
        result = run_search(
            spec, seed=seed, maxiter=maxiter, popsize=popsize, workers=workers,
            confirm=confirm, cached=cached,
            on_records=lambda records: journal.append([r.to_json() for r in records]),
            progress=progress,
        )
    finally:
        journal.close()
    best = result.records[result.best]
    robot_yaml = spec.robot_yaml(best.x)
    records = result.records
    columns = {
        "parameters": np.array([r.x for r in records]),
        "objectives": np.array([r.evaluation.objectives for r in records]),
        "constraints": np.array([r.evaluation.constraints for r in records]),
        "feasible": np.array([r.evaluation.feasible for r in records]),
        "generation": np.array([r.generation for r in records], dtype=np.int64),
        "level": np.array([r.level for r in records], dtype=np.int8),
    }
    robot = spec.robot(best.x)
    attrs = {
        # provenance as in every result: the input file (here the design file) and its text
        "robot_name": str(robot.name), "robot_path": spec.path, "robot_yaml": spec.text,
        "best_robot_yaml": robot_yaml, "command": command, "seed": int(seed),
        "method": "differential_evolution" if len(spec.objectives) == 1 else "nsga2",
        "population": population_size(spec, popsize), "best": int(result.best),
        "lower": spec.lower, "upper": spec.upper,
        "fixed_signs": np.asarray(robot.fixed_signs, dtype=np.int8),  # of the best design
    }
    names = {"parameters": spec.names, "objectives": spec.objectives, "constraints": CONSTRAINTS}
    write_design_file(
        out_path, columns, result.pareto, names, spec.axes, attrs, objective_units(spec)
    )
    journal_path(out_path).unlink(missing_ok=True)
    return DesignRun(result, best.x, best, robot_yaml, Path(out_path))
