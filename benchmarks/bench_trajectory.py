"""Time ``compute_trajectory`` (sign search + QP + robustness) on the shipped cycles.

    python benchmarks/bench_trajectory.py [--repeat 3] [--slow]

Cases: the thesis's two cycles (Fig. 5.5: planar_3rr + configs/circle_3rr.yaml, T_min = 0.02;
Fig. 5.6: crosshead + configs/crosshead_cycle.yaml, T_min = 0.02, with dynamics) and the
~1 000-point octapod cycle (configs/octapod_cycle.yaml, with dynamics). Prints a Markdown table
with the best of ``--repeat`` runs; ``--slow`` adds a run with the vectorised fast paths switched
off (LP per point and candidate, a QP solver call per point), for comparison.
"""

from __future__ import annotations

import argparse
import time
from contextlib import contextmanager
from pathlib import Path

from rpmap.forces.cycle import load_cycle
from rpmap.forces.trajectory import compute_trajectory
from rpmap.robot import load_robot

ROOT = Path(__file__).resolve().parent.parent
CASES = (
    ("Fig. 5.5 circle", "planar_3rr.yaml", "circle_3rr.yaml", 0.02),
    ("Fig. 5.6 crosshead", "crosshead.yaml", "crosshead_cycle.yaml", 0.02),
    ("octapod cycle", "octapod.yaml", "octapod_cycle.yaml", None),
)


@contextmanager
def fast_paths_off():
    """Disable the vectorised certificates and the enumeration QP (the pre-issue-5 code paths)."""
    import rpmap.forces.vertex as vertex

    saved = vertex.MAX_ACTIVE_SETS
    vertex.MAX_ACTIVE_SETS = -1
    try:
        yield
    finally:
        vertex.MAX_ACTIVE_SETS = saved


def best_time(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--slow", action="store_true", help="also time without the fast paths")
    args = parser.parse_args()
    header = "| cycle | robot | n | m | points | feasible s | chosen | time [s] | ms/point |"
    if args.slow:
        header += " without fast paths [s] |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for label, robot_file, cycle_file, t_min in CASES:
        robot = load_robot(ROOT / "robots" / robot_file)
        cycle = load_cycle(ROOT / "configs" / cycle_file, robot.coordinates, robot.angular)

        def run(r=robot, c=cycle, t=t_min):
            return compute_trajectory(r, c, T_min=t)

        seconds, res = best_time(run, args.repeat)
        from rpmap.signs import sign_string

        chosen = sign_string(res.search.chosen, robot.n) if res.search.chosen is not None else "-"
        row = (
            f"| {label} | {robot.name} | {robot.n} | {robot.m} | {cycle.n_points} "
            f"| {res.search.feasible.size} | {chosen} | {seconds:.2f} "
            f"| {1e3 * seconds / cycle.n_points:.2f} |"
        )
        if args.slow:
            with fast_paths_off():
                slow, _ = best_time(run, 1)
            row += f" {slow:.2f} |"
        print(row)


if __name__ == "__main__":
    main()
