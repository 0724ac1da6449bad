"""Parallel throughput of the map commands: `-j 1` against `-j 2`, whole commands.

    python benchmarks/bench_parallel.py               # capacity, stiffness, areas (~5 min, 2 cores)
    python benchmarks/bench_parallel.py --section capacity --repeat 3
    python benchmarks/bench_parallel.py --quick       # tiny grids: a smoke test

Runs the installed ``rpmap`` in a subprocess, as a user would, alternating `-j 1` and `-j 2`
``--repeat`` times on the same octapod grid: ``rpmap capacity`` (a load, all 256 sign vectors),
``rpmap stiffness control --task max-k11`` (an LP per pose) and, for the per-pose cost beside
them, ``rpmap areas`` (nullspace engine). The grids are sized so that `-j 1` takes ≥ 20 s on
this machine's cores (capacity, stiffness): worker start-up (about 1 s) does not dominate.
Throughput = poses / wall time of the whole command; the speed-up is the ratio of the medians.
Prints Markdown (benchmarks/RESULTS.md). Measure on a quiet machine: the load average before
each run is printed with it.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OCTAPOD = ROOT / "robots" / "octapod.yaml"
AXES = (("x", -0.1, 0.1), ("y", -0.1, 0.1), ("z", 0.4, 0.6), ("roll_deg", -10, 10),
        ("pitch_deg", -10, 10), ("yaw_deg", -10, 10))  # fmt: skip
TARGET_SPEEDUP = 1.8

# (section, command arguments after the robot, grid points per axis, quick grid)
CASES = {
    "capacity": (["capacity", "--load", "0,0,-200,0,0,0"], (8, 8, 8, 8, 8, 6), (4, 4, 4, 2, 2, 2)),
    "stiffness": (
        ["stiffness", "control", "--task", "max-k11", "--load", "0,0,-100,0,0,0"],
        (7, 6, 6, 6, 6, 2),
        (3, 3, 3, 3, 3, 1),
    ),
    "areas": (["areas"], (10,) * 6, (10, 10, 10, 1, 1, 1)),
}


def rpmap_command() -> list[str]:
    """The console script of this interpreter, else the one on PATH, else ``python -m rpmap``."""
    beside = Path(sys.executable).with_name("rpmap")
    found = str(beside) if beside.exists() else shutil.which("rpmap")
    return [found] if found else [sys.executable, "-m", "rpmap"]


def grid_options(points: tuple[int, ...]) -> list[str]:
    out = []
    for (name, lo, hi), k in zip(AXES, points, strict=True):
        out += ["--grid", f"{name}={lo}:{hi}:{k}" if k > 1 else f"{name}=0:0:1"]
    return out


def run(args: list[str], out: Path) -> float:
    """Wall time of one command (s)."""
    cmd = [*rpmap_command(), *args, "-o", str(out)]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr[-2000:]}")
    out.unlink(missing_ok=True)
    return wall


def section(name: str, quick: bool, repeat: int) -> str:
    args, points, quick_points = CASES[name]
    points = quick_points if quick else points
    P = math.prod(points)
    base = args[:2] if name == "stiffness" else args[:1]
    extra = args[len(base) :]
    quiet = ["-q"]  # no progress bar (every command has -q)
    walls: dict[int, list[float]] = {1: [], 2: []}
    loads: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            for jobs in (1, 2):
                loads.append(os.getloadavg()[0])
                cmd = [*base, str(OCTAPOD), *extra, *grid_options(points), "-j", str(jobs), *quiet]
                walls[jobs].append(run(cmd, Path(tmp) / f"{name}.h5"))
    shown = " ".join(["rpmap", *base, "robots/octapod.yaml", *extra, *grid_options(points)])
    lines = [f"`{shown} -j J`: {P} poses; load average (1 min) before the runs "
             f"{min(loads):.2f}–{max(loads):.2f}", "",
             "| -j | runs: wall [s] | median wall [s] | poses/s | µs per pose (wall) | "
             "µs per pose × cores used |", "|---|---|---|---|---|---|"]  # fmt: skip
    median = {j: statistics.median(w) for j, w in walls.items()}
    for jobs, w in walls.items():
        lines.append(
            f"| {jobs} | {', '.join(f'{x:.2f}' for x in w)} | {median[jobs]:.2f} | "
            f"{P / median[jobs]:.0f} | {1e6 * median[jobs] / P:.1f} | "
            f"{1e6 * median[jobs] * jobs / P:.1f} |"
        )
    speedup = median[1] / median[2]
    verdict = "met" if speedup >= TARGET_SPEEDUP else "not met"
    lines += ["", f"Throughput `-j 2` / `-j 1`: **{speedup:.2f}×** (target ≥ {TARGET_SPEEDUP}×: "
              f"{verdict}{', a smoke-test size' if quick else ''})."]  # fmt: skip
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--section", choices=list(CASES), action="append")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    a = parser.parse_args()
    print(f"- {os.cpu_count()} logical cores, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}; load average at start "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    for name in a.section or list(CASES):
        print(f"\n### {name}\n")
        print(section(name, a.quick, max(1, a.repeat)), flush=True)


if __name__ == "__main__":
    main()
