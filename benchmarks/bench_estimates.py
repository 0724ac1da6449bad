"""Estimated vs measured size and time of ``rpmap areas`` on every shipped robot's default grid.

Runs ``python -m rpmap areas ROBOT -o TMP -j JOBS`` ``--repeat`` times per robot, each in a fresh
process (the whole command, as a user runs it: start-up, imports, workers, HDF5) after
``rpmap warmup``, reads the estimates from the preamble line and prints a Markdown table
(benchmarks/RESULTS.md): the fastest and the median wall time, the estimate's ratio to the
fastest (other jobs on a shared machine only ever add time: the fastest run is the least
disturbed), and the median CPU time of the process and its workers.

    python benchmarks/bench_estimates.py [--jobs 2] [--repeat 3] [--robots octapod ...]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UNITS = {"B": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}


def parse_seconds(text: str) -> float:
    value, unit = text.split()
    return float(value) * {"s": 1, "min": 60, "h": 3600, "days": 86400}[unit]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--robots", nargs="+", default=None, help="robot stems [all shipped]")
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "rpmap", "warmup"], env=env, check=True,
                   capture_output=True)
    robots = sorted((ROOT / "robots").glob("*.yaml"))
    if args.robots:
        robots = [ROOT / "robots" / f"{name}.yaml" for name in args.robots]
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print("| robot | poses | size estimated | size written | ratio | time estimated | "
          "time measured, fastest | ratio | median [s] | CPU [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    worst = 1.0
    for robot in robots:
        walls, cpus = [], []
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "map.areas.h5"
                before = os.times()
                start = time.perf_counter()
                run = subprocess.run(
                    [sys.executable, "-m", "rpmap", "areas", str(robot), "-o", str(out),
                     "-j", str(args.jobs)],
                    env=env, check=True, capture_output=True, text=True,
                )
                walls.append(time.perf_counter() - start)
                after = os.times()
                cpus.append(after.children_user - before.children_user
                            + after.children_system - before.children_system)
                size = out.stat().st_size
        line = run.stderr.splitlines()[0]
        poses = int(re.search(r"= (\d+) poses", line).group(1))
        value, unit = re.search(r"\(about ([\d.]+) (\w+)\)", line).groups()
        est_size = float(value) * UNITS[unit]
        est_time = parse_seconds(re.search(r"estimated time (.+)$", line).group(1))
        wall = min(walls)
        ratio = est_time / wall
        worst = max(worst, ratio, 1 / ratio)
        print(f"| {robot.stem} | {poses} | {est_size / 1e3:.1f} kB | {size / 1e3:.1f} kB | "
              f"{est_size / size:.2f} | {est_time:.1f} s | {wall:.2f} s | {ratio:.2f} | "
              f"{statistics.median(walls):.2f} | {statistics.median(cpus):.2f} |")
    print(f"\nworst time ratio: x{worst:.2f}; load average after: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
