"""Kernel compile time and start-up of rpmap: cold (empty numba cache) and warm, whole commands.

Every run is a fresh process (``python -m rpmap ...``) with its own numba cache folder
(``NUMBA_CACHE_DIR``), so nothing is shared between runs and the package's own cache is not
touched. Reported per run: wall time and the CPU time of the process and its children (user +
system) — on a shared machine the CPU time is the steadier figure. ``--tree`` runs another
checkout (e.g. an older commit unpacked with ``git archive``) for before/after figures under the
same conditions; ``--repeat`` alternates the runs.

    python benchmarks/bench_compile.py [--repeat 3] [--robots octapod planar_4rr] [--tree DIR]
                                       [--section warmup|cold|warm] [--warmup-jobs N]

Sections (Markdown): ``warmup`` (``rpmap warmup`` from an empty cache, per kernel as it reports
them, and again warm), ``cold`` (the first ``rpmap areas ROBOT`` with an empty cache, on the
robot's default grid) and ``warm`` (the same command after ``rpmap warmup``, and the time from
starting the process to the end of its first map task).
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

# ``rpmap`` with the end of its first map task stamped on stderr (time.time()): the map tasks
# are rpmap.jobs.areas.AreaChunks calls, in threads of this process for the nullspace engine.
FIRST_CHUNK = """
import sys, time
import rpmap.jobs.areas as a
call = a.AreaChunks.__call__
def stamped(self, chunks, _done=[]):
    out = call(self, chunks)
    if not _done:
        _done.append(1)
        print(f"first-chunk {time.time():.6f}", file=sys.stderr, flush=True)
    return out
a.AreaChunks.__call__ = stamped
from rpmap.cli import main
sys.argv[0] = "rpmap"
main()
"""


def run(cmd: list[str], env: dict[str, str], cwd: str) -> tuple[float, float, str]:
    """(wall s, CPU s of the process and its children, stderr) of one command."""
    before = os.times()
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = os.times()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr}")
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    return wall, cpu, proc.stderr


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def fmt(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} ({min(values):.2f}–{max(values):.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--robots", nargs="+", default=["octapod", "planar_4rr"])
    parser.add_argument("--tree", type=Path, default=ROOT, help="checkout to run [this one]")
    parser.add_argument("--section", choices=("warmup", "cold", "warm"), action="append")
    parser.add_argument(
        "--warmup-jobs", type=int, default=None, help="rpmap warmup -j N [its default]"
    )
    args = parser.parse_args()
    sections = args.section or ["warmup", "cold", "warm"]
    tree = args.tree.resolve()
    base_env = {**os.environ, "PYTHONPATH": str(tree)}
    rpmap = [sys.executable, "-m", "rpmap"]
    print(f"- tree: {tree}; load average before: {load()}")
    with tempfile.TemporaryDirectory(prefix="bench-compile-") as tmp:
        if "warmup" in sections:
            walls, cpus, per_kernel = [], [], {}
            warm_walls, warm_cpus = [], []
            for i in range(args.repeat):
                env = {**base_env, "NUMBA_CACHE_DIR": str(Path(tmp) / f"warmup{i}")}
                jobs = [] if args.warmup_jobs is None else ["-j", str(args.warmup_jobs)]
                wall, cpu, err = run([*rpmap, "warmup", *jobs], env, tmp)
                walls.append(wall)
                cpus.append(cpu)
                for group, kernel, seconds, cpu in re.findall(
                    r"^\s+(.+?): (\w+) compiled in ([\d.]+) s(?: \(CPU ([\d.]+) s\))?", err, re.M
                ):
                    per_kernel.setdefault((group, kernel), ([], []))
                    per_kernel[group, kernel][0].append(float(seconds))
                    if cpu:
                        per_kernel[group, kernel][1].append(float(cpu))
                wall, cpu, _ = run([*rpmap, "warmup", *jobs], env, tmp)
                warm_walls.append(wall)
                warm_cpus.append(cpu)
            print(f"\n### warmup (load average after: {load()})\n")
            print("| command | wall [s] median (range) | CPU [s] median (range) |")
            print("|---|---|---|")
            print(f"| `rpmap warmup`, empty cache | {fmt(walls)} | {fmt(cpus)} |")
            print(f"| `rpmap warmup`, warm | {fmt(warm_walls)} | {fmt(warm_cpus)} |")
            print("\n| group | kernel | compile wall [s] | compile CPU [s] |")
            print("|---|---|---|---|")
            for (group, kernel), (walls_k, cpus_k) in per_kernel.items():
                cpu_k = fmt(cpus_k) if cpus_k else "—"
                print(f"| {group} | {kernel} | {fmt(walls_k)} | {cpu_k} |")
        if "cold" in sections or "warm" in sections:
            rows = []
            warm_env = {**base_env, "NUMBA_CACHE_DIR": str(Path(tmp) / "warm")}
            if "warm" in sections:
                run([*rpmap, "warmup"], warm_env, tmp)
            for robot in args.robots:
                path = str(tree / "robots" / f"{robot}.yaml")
                cold_w, cold_c, warm_w, warm_c, first = [], [], [], [], []
                for i in range(args.repeat):
                    cache = str(Path(tmp) / f"{robot}{i}")
                    env = {**base_env, "NUMBA_CACHE_DIR": cache}
                    out = str(Path(tmp) / f"{robot}{i}.areas.h5")
                    if "cold" in sections:
                        wall, cpu, _ = run([*rpmap, "areas", path, "-o", out, "-q"], env, tmp)
                        cold_w.append(wall)
                        cold_c.append(cpu)
                        os.remove(out)
                    if "warm" in sections:
                        env = warm_env
                        wall, cpu, _ = run([*rpmap, "areas", path, "-o", out, "-q"], env, tmp)
                        warm_w.append(wall)
                        warm_c.append(cpu)
                        os.remove(out)
                        start = time.time()
                        _, _, err = run(
                            [sys.executable, "-c", FIRST_CHUNK, "areas", path, "-o", out, "-q"],
                            env, tmp,
                        )
                        first.append(float(re.search(r"first-chunk ([\d.]+)", err)[1]) - start)
                        os.remove(out)
                rows.append((robot, cold_w, cold_c, warm_w, warm_c, first))
            print(f"\n### areas, default grid, `-j 2` (load average after: {load()})\n")
            print("| robot | cold wall [s] | cold CPU [s] | warm wall [s] | warm CPU [s] | "
                  "warm: process start to first chunk [s] |")
            print("|---|---|---|---|---|---|")
            for robot, cw, cc, ww, wc, first in rows:
                cells = [fmt(v) if v else "—" for v in (cw, cc, ww, wc, first)]
                print(f"| {robot} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
