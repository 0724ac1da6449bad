"""One work cycle of one robot end to end: kinematics, dynamics, sign search, drive forces.

``F_X = F_e + F_D`` (A.8) at every sample, with F_D from :func:`rpmap.kinematics.dynamics.
reduced_dynamic_force` (zero for a quasi-static cycle or ``dynamics=False``); then the sign-vector
search of :mod:`rpmap.forces.search` and the QP (4.2.9) with the chosen s. When no single s serves
the whole cycle, the fewest sign switches are planned and each interval is solved with its own s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray
from rpmap.errors import PoseError
from rpmap.forces.cycle import CycleSamples
from rpmap.forces.distribution import (
    DEFAULT_SOLVER,
    STATUS_UNDECIDED,
    DistributionResult,
    distribute_forces,
)
from rpmap.forces.robustness import (
    PerturbationResult,
    check_perturbation_size,
    perturbation_test,
    robustness_radius,
)
from rpmap.forces.search import (
    SignInterval,
    SignSearchResult,
    feasibility_mask,
    find_sign_vectors,
    plan_sign_switches,
)
from rpmap.kinematics import evaluate_kinematics
from rpmap.kinematics.dynamics import reduced_dynamic_force
from rpmap.robot import Robot
from rpmap.signs import admissible_mask, fixed_signs_text, sign_string, sign_vector


@dataclass(frozen=True)
class TrajectoryResult:
    """Everything ``rpmap trajectory`` computes for a cycle.

    Attributes
    ----------
    cycle
        The sampled cycle (t, X, Ẋ, Ẍ, F_e).
    F_D
        Shape (P, m): reduced dynamic force (A.7), N / N·m.
    F_X
        Shape (P, m): F_e + F_D.
    jacobian
        Shape (P, n, m): J⁺ along the cycle.
    conditioning
        Shape (P,): σ_min/σ_max of J⁺.
    T_min, T_max
        Shape (n,): the bounds used.
    search
        The sign-vector search (feasible set, chosen s, failures).
    T_a
        Shape (P, n): drive forces (NaN where not solved).
    status
        Shape (P,) int8: distribution status per point.
    sign_index
        Shape (P,) int64: sign vector used at each point (constant unless switches were needed;
        −1 where no sign vector works).
    intervals
        The sign intervals (one interval when a single s serves the cycle).
    rho
        Shape (P,): exact robustness radius of F_X for the sign used (see
        :func:`rpmap.forces.robustness.robustness_radius`), NaN where no sign.
    perturbation
        Random perturbation test (None unless asked for).
    """

    cycle: CycleSamples
    F_D: FloatArray
    F_X: FloatArray
    jacobian: FloatArray
    conditioning: FloatArray
    T_min: FloatArray
    T_max: FloatArray
    search: SignSearchResult
    T_a: FloatArray
    status: npt.NDArray[np.int8]
    sign_index: npt.NDArray[np.int64]
    intervals: tuple[SignInterval, ...]
    rho: FloatArray
    perturbation: PerturbationResult | None

    @property
    def single_sign(self) -> bool:
        """One sign vector serves the whole cycle."""
        return len(self.intervals) == 1 and self.intervals[0].sign_index >= 0

    def file_arrays(self, robot) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """The per-point arrays in file units, and the unit of each.

        Returns
        -------
        arrays
            t (P,) (s; the point index for a quasi-static cycle), X (P, m) m/deg, Xd (P, m)
            m/s, deg/s, Xdd (P, m) m/s², deg/s², F_e, F_D, F_X (P, m) N / N m, T_a (P, n), status,
            sign_index, rho (P,) (units of F_X), conditioning (P,).
        units
            Name → unit (one per column, comma-separated), also of ``perturbation/<name>`` and
            ``areas/<name>``.
        """
        ang = list(robot.angular)
        Xd, Xdd = self.cycle.Xd.copy(), self.cycle.Xdd.copy()
        Xd[:, ang] = np.degrees(Xd[:, ang])
        Xdd[:, ang] = np.degrees(Xdd[:, ang])
        arrays = {
            "t": self.cycle.t,
            "X": robot.to_file_units(self.cycle.X),
            "Xd": Xd,
            "Xdd": Xdd,
            "F_e": self.cycle.F_e,
            "F_D": self.F_D,
            "F_X": self.F_X,
            "T_a": self.T_a,
            "status": self.status,
            "sign_index": self.sign_index,
            "rho": self.rho,
            "conditioning": self.conditioning,
        }
        file_units = tuple("deg" if a else "m" for a in robot.angular)
        load, force = _per_column(robot.load_units), _per_column(robot.force_units)
        units = {
            "t": "1" if self.cycle.quasi_static else "s",
            "X": _per_column(file_units),
            "Xd": _per_column(file_units, "/s"),
            "Xdd": _per_column(file_units, "/s^2"),
            "F_e": load,
            "F_D": load,
            "F_X": load,
            "T_a": force,
            "status": "1",
            "sign_index": "1",
            "rho": load,
            "conditioning": "1",
            "perturbation/F_X": load,
            "perturbation/T_a": force,
            "perturbation/held": "1",
            "areas/grid_pose": _per_column(file_units),
            "areas/grid_index": "1",
            "areas/inside": "1",
            "areas/good": "1",
            "areas/on_grid": "1",
        }
        return arrays, units

    def summary_lines(
        self,
        robot,
        objective: str,
        perturb: float = 0.0,
        samples: int = 0,
        from_map: bool = False,
    ) -> list[str]:
        """What ``rpmap trajectory`` prints: the sign vectors serving the cycle and their
        ``objective``, the chosen one (``from_map``: from an areas map) or where the candidates
        fail and the fewest switches, peak |T_a|, the smallest robustness radius, the points
        not solved and the perturbation test (±``perturb`` × ``samples``)."""
        n, s = robot.n, self.search
        lines = [
            f"sign vectors serving the whole cycle ({s.method}, {len(s.candidates)} candidates): "
            + (" ".join(s.sign_strings()) if s.feasible.size else "none")
        ]
        if s.undecided.size:
            lines.append("undecided: " + " ".join(sign_string(int(k), n) for k in s.undecided))
        for k, v in zip(s.feasible, s.objective_values, strict=True):
            lines.append(f"  {sign_string(int(k), n)}  {objective} = {v:.4g}")
        if self.single_sign:
            k = self.intervals[0].sign_index
            lines.append(f"chosen: {sign_string(k, n)}" + (" (from the areas map)" * from_map))
        else:
            for failure in s.failures:
                lines.append(
                    f"  {sign_string(failure.sign_index, n)} fails at "
                    f"{failure.failing_points.size} of {self.cycle.n_points} points (first "
                    f"{failure.failing_points[:5].tolist()}), largest bound violation "
                    f"{float(np.nanmax(failure.violation)):.4g}"
                )
            lines.append(f"fewest sign switches: {len(self.intervals) - 1}")
            for iv in self.intervals:
                label = sign_string(iv.sign_index, n) if iv.sign_index >= 0 else "(none works)"
                lines.append(f"  points {iv.start}..{iv.stop - 1}: {label}")
        solved = self.status == 0
        if np.any(solved):
            peak = np.nanmax(np.abs(self.T_a), axis=0)
            lines.append(
                "peak |T_a| per drive: "
                + ", ".join(f"{v:.4g} {u}" for v, u in zip(peak, robot.force_units, strict=True))
            )
            lines.append(f"smallest robustness radius of F_X: {float(np.nanmin(self.rho)):.4g}")
        if (~solved).any():
            lines.append(f"not solved at {int((~solved).sum())} points")
        if self.perturbation is not None:
            lines.append(
                f"perturbation ±{perturb:.0%} x {samples}: signs held at "
                f"{self.perturbation.fraction_held:.1%} of the points"
            )
        return lines


def _per_column(units: tuple[str, ...], suffix: str = "") -> str:
    return ", ".join(u + suffix for u in units)


def compute_trajectory(
    robot: Robot,
    cycle: CycleSamples,
    *,
    T_min: npt.ArrayLike | None = None,
    T_max: npt.ArrayLike | None = None,
    dynamics: bool = True,
    method: str = "exact",
    objective: str = "peak",
    sign: int | None = None,
    solver: str = DEFAULT_SOLVER,
    perturb_fraction: float = 0.5,
    perturb_samples: int = 0,
    seed: int = 0,
) -> TrajectoryResult:
    """Run the whole cycle analysis.

    Parameters
    ----------
    robot
        A :class:`rpmap.robot.Robot`.
    cycle
        Sampled cycle in the robot's coordinates (m, rad).
    T_min, T_max
        Shape (n,) or scalar; default: the robot's drive bounds.
    dynamics
        Add the robot's own dynamics F_D (A.7) for a timed cycle.
    method, objective
        See :func:`rpmap.forces.search.find_sign_vectors`.
    sign
        Force this sign-vector index instead of choosing one (the search still reports the set).
    solver
        QP solver tried first.
    perturb_fraction, perturb_samples, seed
        Random perturbation test (thesis Fig. 5.8); skipped when ``perturb_samples`` is 0.
    """

    if tuple(cycle.coordinates) != tuple(robot.coordinates):
        raise PoseError(
            f"cycle coordinates {', '.join(cycle.coordinates)} do not match the robot's "
            f"{', '.join(robot.coordinates)}"
        )
    if perturb_samples > 0:
        check_perturbation_size(perturb_samples, len(cycle.t))
    lo = np.broadcast_to(
        np.asarray(robot.T_min if T_min is None else T_min, dtype=float), (robot.n,)
    )
    hi = np.broadcast_to(
        np.asarray(robot.T_max if T_max is None else T_max, dtype=float), (robot.n,)
    )
    kin = evaluate_kinematics(robot, cycle.X, hessians=False)
    if not np.all(kin.reachable):
        p = int(np.flatnonzero(~kin.reachable)[0])
        leg = int(kin.first_failing_leg()[p])
        where = np.round(robot.to_file_units(cycle.X[p]), 6).tolist()
        raise PoseError(
            f"cycle point {p} (t = {cycle.t[p]:g} s, X = {where} in "
            f"{', '.join(robot.file_coordinate_names())}) is not reachable: "
            f"leg {leg} does not close"
        )
    if dynamics and not cycle.quasi_static:
        F_D = reduced_dynamic_force(robot, cycle.X, cycle.Xd, cycle.Xdd)
    else:
        F_D = np.zeros_like(cycle.X)
    F_X = cycle.F_e + F_D
    J = kin.jacobian
    fixed = getattr(robot, "fixed_signs", None)  # fixed-sign drives: admissible s only
    fixed = fixed if fixed is not None and np.any(fixed) else None
    search = find_sign_vectors(
        J, F_X, lo, hi, method=method, objective=objective, solver=solver, fixed_signs=fixed
    )
    P, n = J.shape[0], J.shape[1]
    if sign is not None:
        if not 0 <= sign < 2**n:
            raise PoseError(f"sign index must be in [0, {2**n}), got {sign}")
        if fixed is not None and not admissible_mask(fixed)[sign]:
            raise PoseError(
                f"sign vector {sign_string(sign, n)} disagrees with the fixed drive signs "
                f"{fixed_signs_text(fixed)} ('*' free)"
            )
        intervals: tuple[SignInterval, ...] = (SignInterval(0, P, int(sign)),)
    elif search.chosen is not None:
        intervals = (SignInterval(0, P, search.chosen),)
    else:
        mask, _ = feasibility_mask(J, F_X, lo, hi)
        if fixed is not None:
            mask &= admissible_mask(fixed)
        intervals = plan_sign_switches(mask, F_X)
    T = np.full((P, n), np.nan)
    status = np.full(P, STATUS_UNDECIDED, dtype=np.int8)
    sign_index = np.full(P, -1, dtype=np.int64)
    rho = np.full(P, np.nan)
    for iv in intervals:
        sl = slice(iv.start, iv.stop)
        sign_index[sl] = iv.sign_index
        if iv.sign_index < 0:
            status[sl] = 1
            continue
        s = sign_vector(iv.sign_index, n)
        if (
            search.distribution is not None
            and len(intervals) == 1
            and iv.sign_index == search.chosen
        ):
            d: DistributionResult = search.distribution
        else:
            d = distribute_forces(J[sl], F_X[sl], s, lo, hi, solver=solver)
        T[sl], status[sl] = d.T, d.status
        rho[sl] = robustness_radius(J[sl], F_X[sl], s, lo, hi)[0]
    perturbation = None
    if perturb_samples > 0 and len(intervals) == 1 and intervals[0].sign_index >= 0:
        perturbation = perturbation_test(
            J,
            F_X,
            sign_vector(intervals[0].sign_index, n),
            lo,
            hi,
            fraction=perturb_fraction,
            samples=perturb_samples,
            rng=np.random.default_rng(seed),
            solver=solver,
        )
    return TrajectoryResult(
        cycle=cycle,
        F_D=F_D,
        F_X=F_X,
        jacobian=J,
        conditioning=kin.conditioning,
        T_min=lo.copy(),
        T_max=hi.copy(),
        search=search,
        T_a=T,
        status=status,
        sign_index=sign_index,
        intervals=intervals,
        rho=rho,
        perturbation=perturbation,
    )
