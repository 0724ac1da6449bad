"""Benchmarks of the anti-backlash maps: engines side by side, kinematics, HDF5, scaling, targets.

    python benchmarks/bench_areas.py                     # everything (~3 min on 2 cores)
    python benchmarks/bench_areas.py --section engines   # one section: machine, engines,
                                  # kinematics, hdf5, solvers_cli, scaling, target
    python benchmarks/bench_areas.py --quick             # fewer poses, for a smoke test

Prints Markdown (the sections of benchmarks/RESULTS.md) to stdout. Every section uses the same
random poses per robot (seed 0, uniform over the robot's workspace box, reachable and
non-singular ones kept). The end-to-end runs call the installed ``rpmap`` command in a
subprocess, exactly as a user would, and read its peak memory from ``/usr/bin/time -v`` (largest
process of the tree) when that tool exists.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rpmap.feasibility import DriveBounds, LPEngine, NullspaceEngine, QPEngine
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = sorted((ROOT / "robots").glob("*.yaml"))
OCTAPOD = ROOT / "robots" / "octapod.yaml"
SINGULAR = 1e-3

# targets of issue 6 (octapod, 10**6 poses, 256 sign vectors, nullspace engine, -j 2)
TARGET_WALL_S = 3.0
TARGET_PEAK_BYTES = 1.5 * 2**30
TARGET_FILE_BYTES = 64e6
TARGET_SPEEDUP = 1000.0
TARGET_QP_MEDIAN_S = 1e-4


def machine() -> str:
    """Cores, CPU model, load and versions, as Markdown lines."""
    model = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import h5py
    import joblib
    import numba
    import scipy

    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",) * 3
    return "\n".join(
        [
            f"- CPU: {model}, {os.cpu_count()} logical cores",
            f"- load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}",
            f"- Python {platform.python_version()}, numpy {np.__version__}, scipy "
            f"{scipy.__version__}, numba {numba.__version__}, h5py {h5py.__version__}, "
            f"joblib {joblib.__version__}",
            f"- command: `{' '.join([Path(sys.executable).name, *sys.argv])}`",
        ]
    )


def sample_poses(robot, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` random reachable, non-singular poses (P, m) and their J⁺ (P, n, m)."""
    rng = np.random.default_rng(seed)
    lo = np.array([a.values[0] for a in robot.workspace])
    hi = np.array([a.values[-1] for a in robot.workspace])
    poses, jacobians = [], []
    have = 0
    for _ in range(50):
        X = rng.uniform(lo, hi, size=(2 * count, robot.m))
        kin = evaluate_kinematics(robot, X, hessians=False)
        keep = kin.reachable & (kin.conditioning >= SINGULAR)
        poses.append(X[keep])
        jacobians.append(kin.jacobian[keep])
        have += int(keep.sum())
        if have >= count:
            break
    return np.concatenate(poses)[:count], np.concatenate(jacobians)[:count]


def best_of(fn, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


# A solver that has not finished its poses after this long is reported as hanging (s).
SOLVER_TIMEOUT_S = 60.0


def time_per_pose(engine, J: np.ndarray, bounds) -> tuple[list[float], np.ndarray, np.ndarray]:
    """One engine call per pose: wall time per pose (s), good and undecided (P, S)."""
    times, goods, undecided = [], [], []
    for Jp in J:
        start = time.perf_counter()
        result = engine.test(Jp[None], bounds)
        times.append(time.perf_counter() - start)
        goods.append(result.good[0])
        undecided.append(result.undecided[0])
    return times, np.array(goods), np.array(undecided)


def time_batched(engine, J: np.ndarray, bounds) -> tuple[float, np.ndarray, np.ndarray]:
    """All poses in one engine call, as a map chunk is tested: wall time (s), good, undecided."""
    start = time.perf_counter()
    result = engine.test(J, bounds)
    return time.perf_counter() - start, result.good, result.undecided


def run_with_timeout(fn, args: tuple, timeout: float):
    """``fn(*args)`` in a forked child process; None when it has not returned within ``timeout``
    (some solvers never return on some problems; the child is then terminated)."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return fn(*args)
    pool = multiprocessing.get_context("fork").Pool(1)
    try:
        return pool.apply_async(fn, args).get(timeout=timeout)
    except multiprocessing.TimeoutError:
        return None
    finally:
        pool.terminate()
        pool.join()


def installed_qp_solvers() -> list[str]:
    import qpsolvers

    return sorted(qpsolvers.available_solvers)


# ------------------------------------------------------------------------------------- engines


def section_engines(quick: bool) -> str:
    """Nullspace (fast, vertex reference) against the qp solvers and the lp engine per robot."""
    n_null = 2000 if quick else 20000
    solver_tests = 64 if quick else 512  # per solver and robot
    lines = [
        "| robot | n | m | engine | solver | poses | tests | median µs/test | µs/pose | "
        "batched µs/test | equal to nullspace | undecided | wrong |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    speedups = []
    medians = {}
    for path in ROBOTS:
        robot = load_robot(path)
        bounds = DriveBounds(robot.T_min, robot.T_max)
        _, J = sample_poses(robot, n_null)
        half = 2 ** (robot.n - 1)
        fast = NullspaceEngine()
        truth = fast.test(J, bounds).good
        # as the maps call it: the compiled kernel, bit-packed table (s and -s)
        fast.test_packed(J[:2], bounds)  # compile or load numba's cache outside the timing
        t_fast = best_of(lambda fast=fast, J=J, bounds=bounds: fast.test_packed(J, bounds), 3)
        packed = fast.test_packed(J, bounds)
        same_packed = np.array_equal(
            np.unpackbits(packed, axis=-1, bitorder="little")[:, : 2 * half].astype(bool), truth
        )
        per_pose_fast = t_fast / len(J)
        lines.append(
            f"| {robot.name} | {robot.n} | {robot.m} | nullspace | (fast, compiled) | {len(J)} | "
            f"{len(J) * half} | {1e6 * per_pose_fast / half:.4f} | {1e6 * per_pose_fast:.2f} "
            f"| — | {'yes' if same_packed else 'NO'} | 0 | — |"
        )
        numpy_fast = NullspaceEngine(compiled=False)
        t_np = best_of(
            lambda e=numpy_fast, J=J, bounds=bounds: e.test_packed(J, bounds), 3
        )
        lines.append(
            f"| {robot.name} | {robot.n} | {robot.m} | nullspace | (fast, numpy) | {len(J)} | "
            f"{len(J) * half} | {1e6 * t_np / len(J) / half:.4f} | {1e6 * t_np / len(J):.2f} "
            f"| — | {'yes' if np.array_equal(numpy_fast.test_packed(J, bounds), packed) else 'NO'} "
            "| 0 | — |"
        )
        ref = NullspaceEngine(method="vertices")
        Jr = J[: max(1, len(J) // 10)]
        t_ref = best_of(lambda ref=ref, Jr=Jr, bounds=bounds: ref.test(Jr, bounds), 1)
        same = np.array_equal(ref.test(Jr, bounds).good, truth[: len(Jr)])
        lines.append(
            f"| {robot.name} | {robot.n} | {robot.m} | nullspace | (vertices) | {len(Jr)} | "
            f"{len(Jr) * half} | {1e6 * t_ref / len(Jr) / half:.4f} | "
            f"{1e6 * t_ref / len(Jr):.2f} | — | {'yes' if same else 'NO'} | 0 | — |"
        )
        n_solver_poses = max(2, solver_tests // half)
        Js = J[:n_solver_poses]
        engines = [("lp", "highs", LPEngine())] + [
            ("qp", s, QPEngine(s)) for s in installed_qp_solvers()
        ]
        best_qp = math.inf  # per pose, one call per pose
        best_qp_batched = math.inf  # per pose, all poses in one call
        for kind, solver, engine in engines:
            print(f"  {robot.name}: {kind} {solver}", file=sys.stderr, flush=True)
            timed = run_with_timeout(time_per_pose, (engine, Js, bounds), SOLVER_TIMEOUT_S)
            if timed is None:
                lines.append(
                    f"| {robot.name} | {robot.n} | {robot.m} | {kind} | {solver} | {len(Js)} | "
                    f"{len(Js) * half} | — | — | — | no: no answer within "
                    f"{SOLVER_TIMEOUT_S:.0f} s (hangs) | — | — |"
                )
                continue
            per_test, goods, undecided = timed
            per_test = [t / half for t in per_test]
            batched = run_with_timeout(time_batched, (engine, Js, bounds), SOLVER_TIMEOUT_S)
            expected = truth[: len(Js)]
            if batched is not None:  # both modes' answers count
                goods = np.concatenate([goods, batched[1]])
                undecided = np.concatenate([undecided, batched[2]])
                expected = np.concatenate([expected, expected])
            wrong = int(np.count_nonzero((goods != expected) & ~undecided))
            equal = (
                batched is not None  # a solver that hangs batched is not a correct one
                and bool(np.array_equal(goods, expected))
                and not undecided.any()
            )
            median = statistics.median(per_test)
            per_test_batched = batched[0] / (len(Js) * half) if batched else math.nan
            medians[(robot.name, kind, solver)] = (median, per_test_batched)
            if kind == "qp" and equal:
                best_qp = min(best_qp, median * half)
                best_qp_batched = min(best_qp_batched, per_test_batched * half)
            lines.append(
                f"| {robot.name} | {robot.n} | {robot.m} | {kind} | {solver} | {len(Js)} | "
                f"{len(Js) * half} | {1e6 * median:.1f} | {1e6 * median * half:.0f} | "
                f"{1e6 * per_test_batched:.1f} | {'yes' if equal else 'no'} | "
                f"{int(undecided.sum()) // 2} | {wrong // 2} |"
            )
        speedups.append(  # NaN without a correct qp solver: never "met"
            (robot.name, *(t / per_pose_fast if t < math.inf else math.nan
                           for t in (best_qp, best_qp_batched)))
        )
    out = ["\n".join(lines), ""]
    out.append(
        "Tests are (pose, canonical sign vector) pairs, 2^(n-1) per pose (s and −s are one "
        "test). *wrong* counts decided answers that differ from the nullspace engine, "
        "*undecided* the answers a solver left open (never read as “no”); both count the "
        "one-call-per-pose and the batched runs."
    )
    out.append("")
    out.append(
        "Speed-up per pose of the compiled nullspace engine over the fastest correct qp solver, "
        "called once per pose (all its sign vectors in one call) and batched (all poses in one "
        "call, as a map chunk is tested); the target counts the harder of the two."
    )
    out.append("")
    out.append("| robot | over qp, one call per pose | over qp, batched | "
               f"≥ {TARGET_SPEEDUP:.0f}× |")
    out.append("|---|---|---|---|")
    for name, single, batched in speedups:
        met = "met" if single >= TARGET_SPEEDUP and batched >= TARGET_SPEEDUP else "not met"
        out.append(f"| {name} | {single:,.0f}× | {batched:,.0f}× | {met} |")
    for label, engine_kind, solver_name in [
        ("Default qp solver (piqp)", "qp", "piqp"),
        ("lp engine (HiGHS)", "lp", "highs"),
    ]:
        found = [
            v for (_, kind, s), v in medians.items() if (kind, s) == (engine_kind, solver_name)
        ]
        if found:
            single = max(v[0] for v in found)
            batched = max(v[1] for v in found)
            out.append("")
            out.append(
                f"{label}, one process: at most {1e6 * single:.0f} µs median per test over the "
                f"robots with one call per pose, {1e6 * batched:.0f} µs per test batched (the "
                f"≤ {1e6 * TARGET_QP_MEDIAN_S:.0f} µs target is for runs batched across workers: "
                "*solvers_cli*)."
            )
    return "\n".join(out)


# ---------------------------------------------------------------------------------- kinematics


def section_kinematics(quick: bool) -> str:
    """J⁺ per robot: the compiled kernel the maps use, and the numpy reference (vectorised, in
    blocks of 4096 poses and in one call, and with Hessians)."""
    count = 8192 if quick else 65536
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    lines = [
        "| robot | n | m | poses | compiled J⁺ + conditioning µs/pose (maps) | "
        "numpy J⁺ µs/pose (blocks of 4096) | numpy J⁺ µs/pose (one call) | "
        "numpy J⁺ + Hessians µs/pose |",
        "|---|---|---|---|---|---|---|---|",
    ]
    rng = np.random.default_rng(0)
    for path in ROBOTS:
        robot = load_robot(path)
        lo = np.array([a.values[0] for a in robot.workspace])
        hi = np.array([a.values[-1] for a in robot.workspace])
        X = rng.uniform(lo, hi, size=(count, robot.m))
        compiled = CompiledRobot.of(robot)
        compiled_kinematics(compiled, X[:2])  # compile or load numba's cache outside the timing
        t_compiled = best_of(lambda c=compiled, X=X: compiled_kinematics(c, X), 3)

        def blocks(robot=robot, X=X):
            for i in range(0, len(X), 4096):
                evaluate_kinematics(robot, X[i : i + 4096], hessians=False)

        t_blocks = best_of(blocks, 3)
        t_one = best_of(lambda robot=robot, X=X: evaluate_kinematics(robot, X, hessians=False), 3)
        t_hess = best_of(lambda robot=robot, X=X: evaluate_kinematics(robot, X), 2)
        lines.append(
            f"| {robot.name} | {robot.n} | {robot.m} | {count} | {1e6 * t_compiled / count:.2f} | "
            f"{1e6 * t_blocks / count:.2f} | {1e6 * t_one / count:.2f} | "
            f"{1e6 * t_hess / count:.2f} |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------- hdf5


def section_hdf5(quick: bool) -> str:
    """Writing a map file: chunk writes of the work file, and the finalize step (bit counts,
    area labels, summary, final file) timed and its peak memory measured in a fresh process."""
    from rpmap.grid import make_axis
    from rpmap.io.areas import ChunkResult, MapHeader, create_map, slab_rows

    shapes = [(10, 10, 10, 10, 1, 1), (10, 10, 10, 10, 10, 1), (10,) * 6]
    if not quick:
        shapes += [(20,) + (10,) * 5, (40,) + (10,) * 5]
    n, chunk_size, per_task = 8, 1024, 32
    timer = shutil.which("time") or ("/usr/bin/time" if Path("/usr/bin/time").exists() else None)
    # finalize alone, in a fresh process, 2 threads as `-j 2` uses; numba's start-up (import,
    # loading the cached kernels) timed apart
    finalize_script = (
        "import sys, time, numpy as np\n"
        "from rpmap.io.areas import peek_work_file, resume_map\n"
        "start = time.perf_counter()\n"
        "from rpmap.areas import label_areas_fast\n"
        "label_areas_fast(np.ones((2, 2), bool), (False, False))\n"
        "print(time.perf_counter() - start)\n"
        "out = sys.argv[1]\n"
        "writer = resume_map(out, peek_work_file(out))\n"
        "start = time.perf_counter()\n"
        "writer.finalize(n_threads=2)\n"
        "print(time.perf_counter() - start)\n"
    )

    def blob_bits(shape, centres, radii, start, stop):
        """Packed good bits of poses [start, stop): 26 sign vectors good on L1 balls, mirrored."""
        coords = np.stack(np.unravel_index(np.arange(start, stop), shape), axis=1)
        half = np.zeros((stop - start, 2 ** (n - 1)), dtype=bool)
        for k, (centre, radius) in enumerate(zip(centres, radii, strict=True)):
            half[:, ks[k]] = np.abs(coords - centre).sum(axis=1) < radius
        return np.packbits(np.concatenate([half, half[:, ::-1]], axis=1), axis=1, bitorder="little")

    rng = np.random.default_rng(0)
    ks = rng.choice(2 ** (n - 1), 26, replace=False)
    lines = [
        f"- load average before the runs: {' '.join(f'{x:.2f}' for x in os.getloadavg())}",
        "",
        "| poses | grid | slabs | chunk writes [s] | numba start-up [s] | finalize [s] | "
        "finalize µs/pose | finalize process [s] | finalize peak RSS [MB] | file [MB] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for shape in shapes:
        P = math.prod(shape)
        axes = tuple(
            make_axis(f"a{i}", np.linspace(0, 1, size), False) for i, size in enumerate(shape)
        )
        header = MapHeader(
            robot_name="bench", robot_path="", robot_yaml="", engine="nullspace", solver="",
            tolerances={}, T_min=np.ones(n), T_max=np.full(n, np.inf), max_force_ratio=1e6,
            singular_threshold=SINGULAR, n=n, m=len(shape), chunk_size=chunk_size, axes=axes,
        )
        centres = [rng.integers(0, shape) for _ in ks]
        radii = [int(rng.integers(10, 30)) for _ in ks]
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "bench.areas.h5"
            start = time.perf_counter()
            writer = create_map(out, header)
            for first in range(0, header.n_chunks, per_task):
                last = min(first + per_task, header.n_chunks)
                good = blob_bits(shape, centres, radii, first * chunk_size,
                                 min(last * chunk_size, P))
                chunks = []
                for k in range(first, last):
                    a, b = (k - first) * chunk_size, min((k + 1) * chunk_size, P) - first * chunk_size
                    chunks.append(
                        ChunkResult(
                            index=k, reachable=np.ones(b - a, bool),
                            conditioning=np.full(b - a, 0.5), singular=np.zeros(b - a, bool),
                            good=good[a:b], undecided=np.zeros_like(good[a:b]),
                        )
                    )
                writer.write_chunks(chunks)
            writer.close()
            t_chunks = time.perf_counter() - start
            cmd = [sys.executable, "-c", finalize_script, str(out)]
            start = time.perf_counter()
            proc = subprocess.run([timer, "-v", *cmd] if timer else cmd, capture_output=True,
                                  text=True, check=False)
            t_process = time.perf_counter() - start
            if proc.returncode != 0:
                raise RuntimeError(f"finalize failed: {proc.stderr[-2000:]}")
            t_numba, t_final = (float(x) for x in proc.stdout.split()[-2:])
            match = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
            peak = int(match.group(1)) / 1024 if match else math.nan
            size = out.stat().st_size
        n_slabs = -(-shape[0] // slab_rows(shape, 2 ** n // 8))
        lines.append(
            f"| {P} | {'x'.join(map(str, shape))} | {n_slabs} | {t_chunks:.2f} | {t_numba:.2f} | "
            f"{t_final:.2f} | "
            f"{1e6 * t_final / P:.2f} | {t_process:.2f} | {peak:.0f} | {size / 1e6:.1f} |"
        )
    lines += [
        "",
        "Synthetic maps, 256 sign vectors: 52 good (26 mirrored pairs) on L1 balls of the grid; "
        "labels are computed for one of each pair s, −s and copied to the other. *finalize* is "
        "`MapWriter.finalize(n_threads=2)` alone, after *numba start-up* (importing numba and "
        "loading the cached kernels, once per process); *finalize process* is the whole fresh "
        "Python process running both, whose peak RSS is given. Slabs: "
        "finalize streams the work file in slabs of ≤ 2²⁰ poses along the first axis.",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ end to end


def grid_options(points: tuple[int, ...]) -> list[str]:
    """--grid options for the octapod: ``points`` values per axis over its workspace box."""
    ranges = [
        ("x", -0.1, 0.1), ("y", -0.1, 0.1), ("z", 0.4, 0.6),
        ("roll", -10, 10), ("pitch", -10, 10), ("yaw", -10, 10),
    ]
    out = []
    for (name, lo, hi), num in zip(ranges, points, strict=True):
        if num == 1:
            mid = 0.5 * (lo + hi)
            out += ["--grid", f"{name}={mid}:{mid}:1"]
        else:
            out += ["--grid", f"{name}={lo}:{hi}:{num}"]
    return out


def rpmap_command() -> list[str]:
    """The console script of this interpreter (a version manager's shim on PATH would add its own
    start-up to every timing), else the one on PATH, else ``python -m rpmap``."""
    beside = Path(sys.executable).with_name("rpmap")
    rpmap = str(beside) if beside.exists() else shutil.which("rpmap")
    return [rpmap] if rpmap else [sys.executable, "-m", "rpmap"]


def run_cli(args: list[str], out: Path) -> dict:
    """Run ``rpmap areas`` in a subprocess: wall time, peak RSS (largest process), file size."""
    cmd = [*rpmap_command(), "areas", *args, "-o", str(out), "-q"]
    timer = shutil.which("time") or ("/usr/bin/time" if Path("/usr/bin/time").exists() else None)
    full = [timer, "-v", *cmd] if timer else cmd
    start = time.perf_counter()
    proc = subprocess.run(full, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr[-2000:]}")
    peak = math.nan
    match = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    if match:
        peak = int(match.group(1)) * 1024
    shown = ["rpmap", "areas", *args, "-o", "OUT.h5", "-q"]  # as a user types it
    return {"wall": wall, "peak": peak, "size": out.stat().st_size, "command": " ".join(shown)}


def section_scaling(quick: bool) -> str:
    """Wall time, peak memory and file size against the number of poses; per-pose cost against n."""
    sizes = [(10, 10, 10, 1, 1, 1), (10, 10, 10, 10, 1, 1), (10, 10, 10, 10, 10, 1)]
    if not quick:  # beyond one finalize slab (2**20 poses) the peak memory must stay flat
        sizes += [(10,) * 6, (20,) + (10,) * 5, (40,) + (10,) * 5, (80,) + (10,) * 5,
                  (160,) + (10,) * 5]
    lines = [
        "| grid | poses | wall [s] | µs/pose | peak RSS [MB] | file [MB] |",
        "|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for points in sizes:
            P = math.prod(points)
            res = run_cli([str(OCTAPOD), *grid_options(points), "-j", "2"], Path(tmp) / "s.h5")
            lines.append(
                f"| {'x'.join(map(str, points))} | {P} | {res['wall']:.2f} | "
                f"{1e6 * res['wall'] / P:.2f} | {res['peak'] / 2**20:.0f} | "
                f"{res['size'] / 1e6:.1f} |"
            )
    lines += [
        "",
        "Octapod, nullspace engine, `-j 2`, whole command (start-up, kinematics, engine, "
        "writing, labelling).",
        "",
        "Per-pose cost of the nullspace engine against n (random J⁺, one process; the compiled "
        "kernel covers r ≤ 2, r ≥ 3 runs the numpy vertex or facet method either way):",
        "",
        "| n | m | r | µs/pose (fast, compiled) | µs/pose (fast, numpy) | sign vectors | "
        "ns per pose × sign vector (compiled) |",
        "|---|---|---|---|---|---|---|",
    ]
    rng = np.random.default_rng(0)
    count = 2000 if quick else 10000
    for n, m in [(3, 2), (4, 3), (4, 2), (6, 4), (8, 7), (8, 6), (10, 8), (12, 10)]:
        J = rng.normal(size=(count, n, m))
        bounds = DriveBounds(np.full(n, 1e-6), np.full(n, np.inf))
        engine = NullspaceEngine()
        engine.test_packed(J[:2], bounds)  # compile or load numba's cache outside the timing
        t = best_of(lambda engine=engine, J=J, bounds=bounds: engine.test_packed(J, bounds), 3)
        reference = NullspaceEngine(compiled=False)
        t_np = best_of(lambda e=reference, J=J, bounds=bounds: e.test_packed(J, bounds), 3)
        lines.append(
            f"| {n} | {m} | {n - m} | {1e6 * t / count:.2f} | {1e6 * t_np / count:.2f} | "
            f"{2**n} | {1e9 * t / count / 2**n:.1f} |"
        )
    return "\n".join(lines)


def section_target(quick: bool, repeat: int) -> str:
    """The headline: octapod, 10**6 poses, 256 sign vectors, nullspace engine, -j 2."""
    points = (10, 10, 10, 10, 10, 1) if quick else (10,) * 6
    P = math.prod(points)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            load = os.getloadavg()[0]
            res = run_cli([str(OCTAPOD), *grid_options(points), "-j", "2"], Path(tmp) / "t.h5")
            res["load"] = load
            runs.append(res)
    walls = sorted(r["wall"] for r in runs)
    best = walls[0]
    peak = max(r["peak"] for r in runs)
    size = runs[0]["size"]
    lines = [
        f"`{runs[0]['command'].replace(str(ROOT) + '/', '')}`",
        "",
        "| run | load average (1 min) before | wall [s] | peak RSS [MB] | file [MB] |",
        "|---|---|---|---|---|",
    ]
    for i, r in enumerate(runs, 1):
        lines.append(
            f"| {i} | {r['load']:.2f} | {r['wall']:.2f} | {r['peak'] / 2**20:.0f} | "
            f"{r['size'] / 1e6:.1f} |"
        )
    lines += [
        "",
        "| target | measured | |",
        "|---|---|---|",
        f"| wall ≤ {TARGET_WALL_S:.0f} s for {P} poses | best {best:.2f} s, median "
        f"{statistics.median(walls):.2f} s | {'met' if best <= TARGET_WALL_S else 'not met'} |",
        f"| peak memory ≤ 1.5 GiB | {peak / 2**20:.0f} MB (largest process) | "
        f"{'met' if peak <= TARGET_PEAK_BYTES else 'not met'} |",
        f"| file ≤ 64 MB | {size / 1e6:.1f} MB | "
        f"{'met' if size <= TARGET_FILE_BYTES else 'not met'} |",
    ]
    return "\n".join(lines)


def section_solvers_cli(quick: bool) -> str:
    """qp (default piqp) and lp engines batched across 2 workers, whole command, per test."""
    points = (5, 5, 2, 1, 1, 1) if quick else (5, 5, 4, 4, 1, 1)
    P = math.prod(points)
    tests = P * 2 ** (8 - 1)
    lines = [
        "| engine | solver | poses | tests | wall [s] | wall − nullspace wall [s] | "
        f"µs per test | ≤ {1e6 * TARGET_QP_MEDIAN_S:.0f} µs | same file as nullspace |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        # chunks of 10 poses: the solver engines' work is spread over both workers
        base_args = [str(OCTAPOD), *grid_options(points), "-j", "2", "--chunk-size", "10"]
        ref = Path(tmp) / "nullspace.h5"
        base = run_cli(base_args, ref)
        for engine, solver in [("qp", None), ("lp", None)]:
            out = Path(tmp) / f"{engine}.h5"
            extra = ["--engine", engine] + (["--solver", solver] if solver else [])
            res = run_cli([*base_args, *extra], out)
            same = subprocess.run([*rpmap_command(), "compare", str(ref), str(out)], capture_output=True,
                                  text=True, check=False).returncode == 0
            extra_wall = res["wall"] - base["wall"]
            per_test = extra_wall / tests
            met = "met" if per_test <= TARGET_QP_MEDIAN_S else "not met"
            lines.append(
                f"| {engine} | {solver or 'default'} | {P} | {tests} | {res['wall']:.2f} | "
                f"{extra_wall:.2f} | {1e6 * per_test:.0f} | {met} | {'yes' if same else 'no'} |"
            )
    lines += [
        "",
        f"Octapod, `-j 2`; the nullspace run of the same grid took {base['wall']:.2f} s "
        "(start-up, kinematics, writing), subtracted to get the solver time per test.",
    ]
    return "\n".join(lines)


SECTIONS = {
    "machine": lambda args: machine(),
    "engines": lambda args: section_engines(args.quick),
    "kinematics": lambda args: section_kinematics(args.quick),
    "hdf5": lambda args: section_hdf5(args.quick),
    "solvers_cli": lambda args: section_solvers_cli(args.quick),
    "scaling": lambda args: section_scaling(args.quick),
    "target": lambda args: section_target(args.quick, args.repeat),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--section", choices=[*SECTIONS, "all"], default="all")
    parser.add_argument("--quick", action="store_true", help="fewer poses (smoke test)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of the 10^6-pose target")
    args = parser.parse_args()
    names = list(SECTIONS) if args.section == "all" else ["machine", args.section]
    for name in names:
        print(f"## {name}\n")
        print(SECTIONS[name](args))
        print(flush=True)


if __name__ == "__main__":
    main()
