"""What numba's just-in-time kernels cost a map command, and what would be left without them.

    python benchmarks/bench_floor.py [--repeat 3] [--section startup|aot|resident]

Sections (Markdown):

- ``startup``: fresh processes, each timing inside itself: ``import numpy``, ``import numba``
  (as rpmap's kernel modules do it, ``rpmap._numba``), and the first and second call of a kernel
  loaded from numba's cache (the kinematics kernel, then the nullspace kernel's ``null_bases``),
  one octapod pose each — the first call of a process initialises numba's CPU target.
- ``aot``: the octapod's kinematics kernel compiled ahead of time with ``numba.pycc`` (the only
  ahead-of-time route numba has; pending deprecation since numba 0.57) into a temporary folder,
  with the signature the maps call it with: build time; in fresh processes that import no numba,
  its import and first call; µs per pose on 10⁵ poses against the cached JIT kernel, and whether
  both give bit-identical results. Needs a C compiler; nothing of it is used by rpmap.
- ``resident``: the 10⁶-pose octapod map of ``bench_areas.py --section target`` (``-j 2``) as
  ``rpmap.map_areas`` called several times in one process: from the second call on, nothing is
  imported or loaded, so that is the floor of the whole command without its start-up; beside it
  the whole command in a fresh process.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OCTAPOD = ROOT / "robots" / "octapod.yaml"
GRID = ["x=-0.1:0.1:10", "y=-0.1:0.1:10", "z=0.4:0.6:10",
        "roll=-10:10:10", "pitch=-10:10:10", "yaw=-10:10:10"]

# the octapod as the kinematics kernel's arrays, and a pose batch (same seed in every process)
ROBOT_ARRAYS = """
import numpy as np
import rpmap
from rpmap.kinematics.compiled import CompiledRobot
cr = CompiledRobot.of(rpmap.load_robot({robot!r}))
np.savez({out!r}, platform=cr.platform, dim=cr.dim, kinds=cr.leg_kind, base=cr.base,
         anchor=cr.anchor, params=cr.params, scale=cr.scale)
"""

# one kernel call on P poses: `kernel` is bound before this runs
CALL = """
r = dict(np.load({arrays!r}))
rng = np.random.default_rng(1)
P = {poses}
poses = np.zeros((P, 6))
poses[:, :3] = rng.uniform(-0.05, 0.05, (P, 3))
poses[:, 2] += 0.5
poses[:, 3:] = rng.uniform(-0.1, 0.1, (P, 3))
n = r["kinds"].shape[0]
reach = np.empty(P, np.bool_)
jac = np.empty((P, n, 6))
cond = np.empty(P)
def call():
    kernel(poses, int(r["platform"]), int(r["dim"]), r["kinds"], r["base"], r["anchor"],
           r["params"], r["scale"], 2e-9, 1e-6, reach, jac, cond)
"""

STARTUP = """
import time
t0 = time.perf_counter()
import numpy as np
t1 = time.perf_counter()
import rpmap._numba
t2 = time.perf_counter()
from rpmap.kinematics._kernels import kinematics_kernel as kernel
from rpmap.feasibility._kernels import null_bases
t3 = time.perf_counter()
""" + CALL + """
t4 = time.perf_counter()
call()
t5 = time.perf_counter()
N = np.zeros((1, 8, 2)); proven = np.zeros(1, np.bool_)
null_bases(jac, 1e-9, N, proven)
t6 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t5 - t4, t6 - t5)
"""

TIMED = """
import time
t0 = time.perf_counter()
import numpy as np
t1 = time.perf_counter()
{bind}
t2 = time.perf_counter()
""" + CALL + """
t3 = time.perf_counter()
call()
t4 = time.perf_counter()
best = float("inf")
for _ in range({repeat}):
    s = time.perf_counter()
    call()
    best = min(best, time.perf_counter() - s)
import sys
np.save({out!r}, np.concatenate([reach, jac.ravel(), cond]))
print(t1 - t0, t2 - t1, t4 - t3, best / P, "numba" in sys.modules)
"""

RESIDENT = """
import os, tempfile, time
import rpmap
from rpmap.grid import build_axes
robot = rpmap.load_robot({robot!r})
axes = build_axes(robot.coordinates, robot.angular, robot.workspace, {grid!r})
with tempfile.TemporaryDirectory() as d:
    for i in range({calls}):
        s = time.perf_counter()
        rpmap.map_areas(robot, axes, out_path=os.path.join(d, f"m{{i}}.h5"), n_jobs=2)
        print(time.perf_counter() - s, flush=True)
"""


def python(code: str, env: dict[str, str] | None = None) -> list[float]:
    """Run ``code`` in a fresh interpreter; the numbers it prints on its last line."""
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
        env={**os.environ, **(env or {})},
    )
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return [float(x == "True") if x in ("True", "False") else float(x)
            for x in proc.stdout.split()]


def fmt(values: list[float], scale: float = 1.0, digits: int = 3) -> str:
    values = [v * scale for v in values]
    return f"{statistics.median(values):.{digits}f} ({min(values):.{digits}f}–{max(values):.{digits}f})"


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def section_startup(repeat: int, tmp: Path) -> str:
    arrays = str(tmp / "octapod.npz")
    python(ROBOT_ARRAYS.format(robot=str(OCTAPOD), out=arrays))
    python(STARTUP.format(arrays=arrays, poses=1))  # numba's cache filled, if it was not
    runs = [python(STARTUP.format(arrays=arrays, poses=1)) for _ in range(repeat)]
    names = ["`import numpy`", "`import numba` (`rpmap._numba`)", "import the two kernel modules",
             "first kernel call (kinematics, 1 pose)", "second kernel (`null_bases`, 1 pose)"]
    lines = [f"\n### startup ({repeat} fresh processes, load before {load()})\n",
             "| step | wall [s] median (range) |", "|---|---|"]
    lines += [f"| {name} | {fmt([r[i] for r in runs])} |" for i, name in enumerate(names)]
    return "\n".join(lines)


def section_aot(repeat: int, tmp: Path) -> str:
    arrays = str(tmp / "octapod.npz")
    python(ROBOT_ARRAYS.format(robot=str(OCTAPOD), out=arrays))
    build = f"""
import time, warnings
warnings.simplefilter("ignore")
import numpy as np
from numba import types
from numba.pycc import CC
from rpmap.kinematics import _kernels as K
kernel = K.kinematics_kernel
{CALL.format(arrays=arrays, poses=1)}
call()
sig = kernel.signatures[0]
cc = CC("aot_kinematics")
cc.output_dir = {str(tmp)!r}
cc.target_cpu = "host"
cc.export("kinematics_kernel", types.void(*sig))(kernel.py_func)
s = time.perf_counter()
cc.compile()
print(time.perf_counter() - s)
"""
    with warnings.catch_warnings():
        built = python(build)[0]
    aot_bind = f"import sys; sys.path.insert(0, {str(tmp)!r}); from aot_kinematics import kinematics_kernel as kernel"
    jit_bind = "from rpmap.kinematics._kernels import kinematics_kernel as kernel"
    rows, equal = {"AOT (numba.pycc)": [], "JIT (numba's cache)": []}, True
    for _ in range(repeat):
        for name, bind in (("AOT (numba.pycc)", aot_bind), ("JIT (numba's cache)", jit_bind)):
            out = str(tmp / f"{'aot' if 'AOT' in name else 'jit'}.npy")
            rows[name].append(python(TIMED.format(bind=bind, arrays=arrays, poses=100_000,
                                                  repeat=10, out=out)))
        a, b = np.load(tmp / "aot.npy"), np.load(tmp / "jit.npy")
        equal &= bool(np.array_equal(a, b, equal_nan=True))
    lines = [f"\n### aot (load before {load()})\n",
             f"`numba.pycc` build of the kinematics kernel: {built:.1f} s. {repeat} fresh "
             f"processes each, alternating; 10⁵ octapod poses; results bit-identical: {equal}.\n",
             "| kernel | `import numpy` [s] | import the kernel [s] | first call, 10⁵ poses [s] "
             "| µs per pose (best of 10) | numba imported |", "|---|---|---|---|---|---|"]
    for name, runs in rows.items():
        lines.append(
            f"| {name} | {fmt([r[0] for r in runs])} | {fmt([r[1] for r in runs], digits=4)} | "
            f"{fmt([r[2] for r in runs])} | {fmt([r[3] for r in runs], 1e6)} | "
            f"{'yes' if runs[0][4] else 'no'} |"
        )
    return "\n".join(lines)


def section_resident(repeat: int) -> str:
    calls = python(RESIDENT.format(robot=str(OCTAPOD), grid=GRID, calls=repeat + 1))
    whole = []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(repeat):
            grid = [x for g in GRID for x in ("--grid", g)]
            s = time.perf_counter()
            subprocess.run([sys.executable, "-m", "rpmap", "areas", str(OCTAPOD), *grid, "-j", "2",
                            "-q", "-o", os.path.join(d, "m.h5")], check=True, cwd=ROOT,
                           stdout=subprocess.DEVNULL)
            whole.append(time.perf_counter() - s)
    return "\n".join([
        f"\n### resident (load before {load()})\n",
        "| octapod, 10⁶ poses, `-j 2` | wall [s] median (range) |", "|---|---|",
        f"| `rpmap areas` in a fresh process ({repeat} runs) | {fmt(whole, digits=2)} |",
        f"| `rpmap.map_areas`, first call of a process | {calls[0]:.2f} |",
        f"| `rpmap.map_areas`, later calls in the same process ({repeat}) | "
        f"{fmt(calls[1:], digits=2)} |",
    ])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--section", choices=("startup", "aot", "resident"), action="append")
    args = parser.parse_args()
    sections = args.section or ["startup", "aot", "resident"]
    print(f"- {sys.executable} {' '.join(sys.argv)}; {os.cpu_count()} cores; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    with tempfile.TemporaryDirectory(prefix="bench-floor-") as tmp:
        for name in sections:
            if name == "startup":
                print(section_startup(args.repeat, Path(tmp)))
            elif name == "aot":
                print(section_aot(args.repeat, Path(tmp)))
            else:
                print(section_resident(args.repeat))


if __name__ == "__main__":
    main()
