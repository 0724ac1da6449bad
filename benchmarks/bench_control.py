"""Calls per second of the real-time force distributor, one call at a time, on the shipped cycles.

    python benchmarks/bench_control.py [--repeat 5] [--points N] [--solver-points 300]

For planar_4rr (configs/circle_3rr.yaml), crosshead (configs/crosshead_cycle.yaml) and octapod
(configs/octapod_cycle.yaml): F_X = F_e + F_D and the sign vector that serves the whole cycle
come from ``compute_trajectory``; then ``ForceDistributor(robot, s).distribute(F_X[p],
pose=X[p])`` is called once per point, in the cycle's order (warm-started from the previous
point, kinematics included), on one thread; the best of ``--repeat`` passes is reported (wall
clock, and the thread's CPU time, which on a shared machine leaves out the waits for a core),
also with J⁺ given instead of the pose. Beside it, every installed qpsolvers backend (piqp, clarabel,
osqp, daqp, proxqp) solves the same QP at the first ``--solver-points`` points, one
``solve_problem`` call each with J⁺ already computed (the solvers get the kinematics for free);
a backend counts as correct when every T it returns is within 1e-6 of the force scale of our
optimum. The last column is the fastest correct backend's time against ours (with kinematics).
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from rpmap.control import ForceDistributor
from rpmap.forces.cycle import load_cycle
from rpmap.forces.trajectory import compute_trajectory
from rpmap.robot import load_robot
from rpmap.signs import sign_string

ROOT = Path(__file__).resolve().parent.parent
CASES = (
    ("planar_4rr.yaml", "circle_3rr.yaml"),
    ("crosshead.yaml", "crosshead_cycle.yaml"),
    ("octapod.yaml", "octapod_cycle.yaml"),
)
SOLVERS = ("piqp", "clarabel", "osqp", "daqp", "proxqp")
#: A backend's T counts as correct within this fraction of the force scale of our optimum.
CORRECT_RTOL = 1e-6


def per_call(fn, items, repeat: int) -> float:
    """Best over ``repeat`` passes of the mean seconds per call of ``fn(*item)`` (wall clock)."""
    return per_call_both(fn, items, repeat)[0]


def per_call_both(fn, items, repeat: int) -> tuple[float, float]:
    """Best over ``repeat`` passes of the mean wall and thread-CPU seconds per call: on a shared
    machine the CPU time leaves out the time the thread waited for a core."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.thread_time()
        for item in items:
            fn(*item)
        wall = min(wall, (time.perf_counter() - start) / len(items))
        cpu = min(cpu, (time.thread_time() - start_cpu) / len(items))
    return wall, cpu


def solver_call(name: str, J, F, s, lo, hi):
    """One qpsolvers solve of min TᵀT, J⁺ᵀT = F, lo ≤ D(s)T ≤ hi (in T_as = D(s)T); T or None."""
    from qpsolvers import Problem, solve_problem
    from scipy import sparse

    n = J.shape[0]
    P, A = np.eye(n), J.T * s
    if name in ("osqp", "clarabel"):
        P, A = sparse.csc_matrix(P), sparse.csc_matrix(A)
    upper = np.where(np.isfinite(hi), hi, 1e20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve_problem(Problem(P, np.zeros(n), None, None, A, F, lo, upper), solver=name)
    return s * sol.x if sol.found and sol.x is not None else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--points", type=int, default=0, help="first N cycle points (0: all)")
    parser.add_argument("--solver-points", type=int, default=300)
    args = parser.parse_args()
    import qpsolvers

    installed = [name for name in SOLVERS if name in qpsolvers.available_solvers]
    machine = platform.processor() or platform.machine()
    print(f"machine: {machine}, python {platform.python_version()}, solvers: {', '.join(installed)}")
    print()
    header = (
        "| robot | n | m | points | s | µs/call (pose) | calls/s (pose) | CPU µs/call (pose) "
        "| µs/call (J⁺ given) "
        "| ok | fastest correct qpsolvers backend | µs/call | ratio |"
    )
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    cases = []
    for robot_file, cycle_file in CASES:  # first ours on every robot, then the solvers (whose
        robot = load_robot(ROOT / "robots" / robot_file)  # threads may linger)
        cycle = load_cycle(ROOT / "configs" / cycle_file, robot.coordinates, robot.angular)
        result = compute_trajectory(robot, cycle)
        k = int(result.search.chosen)
        count = cycle.n_points if args.points <= 0 else min(args.points, cycle.n_points)
        X = [np.array(x) for x in cycle.X[:count]]
        F = [np.array(f) for f in result.F_X[:count]]
        J = [np.array(j) for j in result.jacobian[:count]]
        fd = ForceDistributor(robot, sign_string(k, robot.n))
        ours = np.array([fd.distribute(f, pose=x).T for f, x in zip(F, X)])
        ok = all(fd.distribute(f, pose=x).ok for f, x in zip(F, X))
        with_pose, cpu_pose = per_call_both(
            lambda f, x, d=fd: d.distribute(f, pose=x), list(zip(F, X)), args.repeat
        )
        with_jacobian = per_call(
            lambda f, j, d=fd: d.distribute(f, jacobian=j), list(zip(F, J)), args.repeat
        )
        cases.append((robot, k, count, F, J, fd, ours, ok, with_pose, cpu_pose, with_jacobian))
    for robot, k, count, F, J, fd, ours, ok, with_pose, cpu_pose, with_jacobian in cases:
        s = fd.sign.astype(float)
        lo, hi = fd.T_min, fd.T_max
        m_solver = min(args.solver_points, count)
        best_name, best_time = "-", float("nan")
        for name in installed:
            items = [(name, J[p], F[p], s, lo, hi) for p in range(m_solver)]
            answers = [solver_call(*item) for item in items]
            correct = all(
                T is not None
                and np.abs(T - ours[p]).max() <= CORRECT_RTOL * max(np.abs(ours[p]).max(), 1.0)
                for p, T in enumerate(answers)
            )
            if not correct:
                continue
            seconds = per_call(solver_call, items, max(1, args.repeat // 2))
            if not seconds >= best_time:
                best_name, best_time = name, seconds
        ratio = best_time / with_pose if best_name != "-" else float("nan")
        print(
            f"| {robot.name} | {robot.n} | {robot.m} | {count} | {sign_string(k, robot.n)} "
            f"| {1e6 * with_pose:.2f} | {1 / with_pose:,.0f} | {1e6 * cpu_pose:.2f} "
            f"| {1e6 * with_jacobian:.2f} "
            f"| {'yes' if ok else 'no'} | {best_name} | {1e6 * best_time:.1f} | {ratio:.0f}× |"
        )


if __name__ == "__main__":
    main()
