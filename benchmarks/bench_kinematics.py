"""Time the vectorised inverse kinematics of every shipped robot.

    python benchmarks/bench_kinematics.py [--poses 100000] [--repeat 3]

Prints a Markdown table: poses per second with and without the Hessians (one call, one process).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def random_poses(robot, count: int, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([a.values[0] for a in robot.workspace])
    hi = np.array([a.values[-1] for a in robot.workspace])
    return rng.uniform(lo, hi, size=(count, robot.m))


def best_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print("| robot | n | m | poses | J⁺ only [s] | µs/pose | J⁺ + Hessians [s] | µs/pose |")
    print("|---|---|---|---|---|---|---|---|")
    for path in sorted(ROBOTS.glob("*.yaml")):
        robot = load_robot(path)
        poses = random_poses(robot, args.poses, rng)
        t1 = best_time(
            lambda r=robot, p=poses: evaluate_kinematics(r, p, hessians=False), args.repeat
        )
        t2 = best_time(lambda r=robot, p=poses: evaluate_kinematics(r, p), args.repeat)
        print(
            f"| {robot.name} | {robot.n} | {robot.m} | {args.poses} | {t1:.3f} | {1e6 * t1 / args.poses:.2f} "
            f"| {t2:.3f} | {1e6 * t2 / args.poses:.2f} |"
        )


if __name__ == "__main__":
    main()
