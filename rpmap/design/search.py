"""The design search: differential evolution for one objective, NSGA-II for a Pareto front.

Every design is evaluated on the coarse grid (:attr:`DesignSpec.coarse_axes`) to rank it; the
best ``confirm`` feasible ones are evaluated again on the full required grid, and the best of
those is the result. Evaluations are cached by the exact bytes of the parameter vector and
journaled as they come (:class:`rpmap.io.design.Journal`), so a resumed seeded run replays the
same path from the cache. Batches (a generation) are evaluated in ``workers`` threads (the
compiled kernels release the GIL) and come back in order: the result does not depend on
``workers``.

Single objective: :func:`scipy.optimize.differential_evolution` (``updating="deferred"``, its
population evaluated through our map, no polishing: the objectives are piecewise constant on a
grid) minimising ``-objective + PENALTY * violation``, violation the summed shortfall of the
constraint shares. Several objectives: optuna's :class:`~optuna.samplers.NSGAIISampler` (seeded;
``pip install "rpmap[design]"``), asked and told a generation at a time, with the violation as
its constraint.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from rpmap.design.evaluate import Evaluation, evaluate_design
from rpmap.design.spec import CONSTRAINTS, DesignSpec
from rpmap.errors import RpmapError

#: Weight of the constraint shortfall in differential evolution's minimised value.
PENALTY = 10.0


@dataclass(frozen=True)
class Record:
    """One evaluated design: parameters (V,), its :class:`Evaluation`, generation, grid level
    (0 coarse, 1 full)."""

    x: np.ndarray
    evaluation: Evaluation
    generation: int
    level: int

    def to_json(self) -> dict:
        e = self.evaluation
        return {
            "x": self.x.tolist(), "objectives": e.objectives.tolist(),
            "constraints": e.constraints.tolist(), "feasible": e.feasible,
            "best_sign": e.best_sign, "generation": self.generation, "level": self.level,
        }

    @staticmethod
    def from_json(data: dict) -> Record:
        e = Evaluation(
            np.array(data["objectives"], dtype=float), np.array(data["constraints"], dtype=float),
            bool(data["feasible"]), int(data["best_sign"]),
        )
        return Record(np.array(data["x"], dtype=float), e, int(data["generation"]), int(data["level"]))


@dataclass(frozen=True)
class SearchResult:
    """Every evaluated design in order, the best one's row, the Pareto flags (coarse level)."""

    records: list[Record]
    best: int
    pareto: np.ndarray


def violation(spec: DesignSpec, evaluation: Evaluation) -> float:
    """Summed shortfall of the constraint shares (0: feasible; an invalid robot: every share 0)."""
    limits = np.array([spec.constraints.get(c, 0.0) for c in CONSTRAINTS])
    shortfall = float(np.sum(np.maximum(limits - evaluation.constraints, 0.0)))
    # infeasible with no shortfall: the design makes no valid robot
    return shortfall if evaluation.feasible or shortfall > 0 else 1.0


class Evaluator:
    """Evaluates batches of designs in order (threads), from the cache where it can, recording
    each new one (``on_records``) and ticking a progress bar."""

    def __init__(
        self,
        spec: DesignSpec,
        workers: int,
        cached: Sequence[Record],
        on_records: Callable[[list[Record]], None],
        progress: Callable[[int], None],
    ) -> None:
        self.spec = spec
        self.workers = max(1, int(workers))
        self.cache: dict[tuple[bytes, int], Evaluation] = {
            (r.x.tobytes(), r.level): r.evaluation for r in cached
        }
        self.on_records = on_records
        self.progress = progress
        self.records: list[Record] = []
        self.generation = 0

    def batch(self, xs: Sequence[np.ndarray], level: int = 0) -> list[Evaluation]:
        xs = [np.ascontiguousarray(x, dtype=float) for x in xs]
        missing = [x for x in xs if (x.tobytes(), level) not in self.cache]
        missing = list({x.tobytes(): x for x in missing}.values())

        def run(x: np.ndarray) -> Evaluation:
            return evaluate_design(self.spec, x, coarse=level == 0)

        if self.workers > 1 and len(missing) > 1:
            with ThreadPoolExecutor(self.workers) as pool:
                done = list(pool.map(run, missing))
        else:
            done = [run(x) for x in missing]
        for x, e in zip(missing, done, strict=True):
            self.cache[(x.tobytes(), level)] = e
        new = [Record(x, self.cache[(x.tobytes(), level)], self.generation, level) for x in xs]
        self.records.extend(new)
        self.on_records(new)
        self.progress(len(xs))
        return [r.evaluation for r in new]

    def de_map(self, func: Callable, population) -> list[float]:
        """The map-like ``workers`` of differential evolution: one generation per call."""
        population = [np.asarray(x, dtype=float) for x in population]
        self.batch(population)
        self.generation += 1
        return [func(x) for x in population]  # cache hits

    def minimised(self, x: np.ndarray) -> float:
        """Differential evolution's value of ``x``: -objective + PENALTY * violation."""
        e = self.cache[(np.ascontiguousarray(x, dtype=float).tobytes(), 0)]
        return float(-e.objectives[0] + PENALTY * violation(self.spec, e))


def population_size(spec: DesignSpec, popsize: int) -> int:
    """Designs per generation: ``popsize`` × the number of variables (scipy's rule)."""
    return int(popsize) * len(spec.names)


def run_search(
    spec: DesignSpec,
    *,
    seed: int,
    maxiter: int,
    popsize: int = 15,
    workers: int = 1,
    confirm: int = 3,
    cached: Sequence[Record] = (),
    on_records: Callable[[list[Record]], None] = lambda records: None,
    progress: Callable[[int], None] = lambda count: None,
) -> SearchResult:
    """Search the design box of ``spec``; same ``seed`` (and settings) → same result.

    Parameters
    ----------
    seed
        Seeds the optimiser (its initial population and every draw).
    maxiter
        Generations after the initial population.
    popsize
        Population = ``popsize`` × V designs.
    workers
        Threads evaluating a generation (results do not depend on it).
    confirm
        Feasible designs (the best by the first objective, or the Pareto set) re-evaluated on the
        full grid; the best of them is the result.
    cached
        Records of an interrupted run (``--resume``): not evaluated again.
    on_records, progress
        Called with each batch of new records (the journal) and with its size (a bar).
    """
    evaluator = Evaluator(spec, workers, cached, on_records, progress)
    if len(spec.objectives) == 1:
        _run_de(spec, evaluator, seed, maxiter, popsize)
    else:
        _run_nsga2(spec, evaluator, seed, maxiter, population_size(spec, popsize))
    coarse = [r for r in evaluator.records if r.level == 0]
    pareto = pareto_front(
        np.array([r.evaluation.objectives for r in coarse]),
        np.array([r.evaluation.feasible for r in coarse]),
    )
    chosen = _candidates(coarse, pareto, confirm)
    evaluator.generation = max((r.generation for r in coarse), default=0) + 1
    full = evaluator.batch([coarse[i].x for i in chosen], level=1)
    order = sorted(
        range(len(full)),
        key=lambda k: (not full[k].feasible, -full[k].objectives[0], chosen[k]),
    )
    best = len(coarse) + order[0]
    flags = np.zeros(len(evaluator.records), dtype=bool)
    flags[: len(coarse)] = pareto
    return SearchResult(evaluator.records, best, flags)


def _candidates(coarse: list[Record], pareto: np.ndarray, confirm: int) -> list[int]:
    """Rows to confirm: the first ``confirm`` distinct designs by (feasible, first objective)."""
    order = sorted(
        range(len(coarse)),
        key=lambda i: (
            not coarse[i].evaluation.feasible, not pareto[i], -coarse[i].evaluation.objectives[0], i
        ),
    )
    chosen: list[int] = []
    seen: set[bytes] = set()
    for i in order:
        key = coarse[i].x.tobytes()
        if key not in seen:
            seen.add(key)
            chosen.append(i)
        if len(chosen) == max(1, confirm):
            break
    return chosen


def _run_de(spec: DesignSpec, evaluator: Evaluator, seed: int, maxiter: int, popsize: int) -> None:
    differential_evolution(
        evaluator.minimised,
        list(zip(spec.lower, spec.upper, strict=True)),
        maxiter=maxiter,
        popsize=popsize,
        rng=np.random.default_rng(seed),
        polish=False,
        updating="deferred",
        workers=evaluator.de_map,
        tol=0.0,  # run the generations asked for: the objective is flat on plateaus
    )


def _run_nsga2(
    spec: DesignSpec, evaluator: Evaluator, seed: int, maxiter: int, population: int
) -> None:
    try:
        import optuna
    except ImportError:
        raise RpmapError(
            'several objectives need optuna\'s NSGA-II: pip install "rpmap[design]"'
        ) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.NSGAIISampler(population_size=max(population, 2), seed=seed)
    study = optuna.create_study(directions=["maximize"] * len(spec.objectives), sampler=sampler)
    for _ in range(maxiter + 1):
        trials = [study.ask() for _ in range(max(population, 2))]
        xs = [
            np.array(
                [t.suggest_float(n, lo, hi) for n, lo, hi in zip(spec.names, spec.lower, spec.upper)]
            )
            for t in trials
        ]
        for trial, e in zip(trials, evaluator.batch(xs), strict=True):
            trial.set_constraint("violation", violation(spec, e))
            study.tell(trial, [float(v) for v in e.objectives])
        evaluator.generation += 1


def pareto_front(objectives: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """(E,) bool: feasible rows no other feasible row dominates (all objectives maximised;
    duplicates of a non-dominated row are all on the front)."""
    E = objectives.shape[0]
    front = np.zeros(E, dtype=bool)
    rows = np.flatnonzero(feasible)
    for i in rows:
        other = objectives[rows]
        dominated = np.any(np.all(other >= objectives[i], axis=1) & np.any(other > objectives[i], axis=1))
        front[i] = not dominated
    return front
