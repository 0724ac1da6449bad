"""Estimated vs measured size and time of ``rpmap areas`` on every shipped robot's default grid.

Runs ``python -m rpmap areas ROBOT -o TMP -j JOBS`` once per robot in a fresh process (the
whole command, as a user runs it: start-up, imports, workers, HDF5) after ``rpmap warmup``,
reads the estimates from the preamble line and prints a Markdown table (benchmarks/RESULTS.md).

    python benchmarks/bench_estimates.py [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
UNITS = {"B": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}


def parse_seconds(text: str) -> float:
    if text == "< 1 s":
        return 0.5
    value, unit = text.split()
    return float(value) * {"s": 1, "min": 60, "h": 3600, "days": 86400}[unit]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "rpmap", "warmup"], env=env, check=True,
                   capture_output=True)
    print("| robot | poses | size estimated | size written | ratio | time estimated | "
          "time measured | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for robot in sorted((ROOT / "robots").glob("*.yaml")):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "map.areas.h5"
            start = time.perf_counter()
            run = subprocess.run(
                [sys.executable, "-m", "rpmap", "areas", str(robot), "-o", str(out),
                 "-j", str(args.jobs)],
                env=env, check=True, capture_output=True, text=True,
            )
            wall = time.perf_counter() - start
            size = out.stat().st_size
        line = run.stderr.splitlines()[0]
        poses = int(re.search(r"= (\d+) poses", line).group(1))
        value, unit = re.search(r"\(about ([\d.]+) (\w+)\)", line).groups()
        est_size = float(value) * UNITS[unit]
        est_time = parse_seconds(re.search(r"estimated time (.+)$", line).group(1))
        print(f"| {robot.stem} | {poses} | {est_size / 1e3:.1f} kB | {size / 1e3:.1f} kB | "
              f"{est_size / size:.2f} | {est_time:.1f} s | {wall:.1f} s | {est_time / wall:.2f} |")


if __name__ == "__main__":
    main()
