"""rpmap._malloc: the capacity map's tasks reuse freed memory instead of faulting new pages in."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rpmap import _malloc

ROOT = Path(__file__).resolve().parent.parent

# chunks of the capacity map of the octapod, as rpmap.jobs.capacity.CapacityChunks computes them;
# prints the minor page faults of the last 6 of 8 chunks
CHUNKS = """
import resource, sys
import numpy as np
from rpmap import _malloc, load_robot
from rpmap.capacity import LoadSet, capacity_for_chunk
from rpmap.grid import build_axes, poses_of_chunk
from rpmap.kinematics import evaluate_kinematics
from rpmap.signs import sign_matrix
if sys.argv[1] == "keep":
    _malloc.keep_freed_memory()
robot = load_robot(sys.argv[2])
axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
signs = sign_matrix(robot.n)
load = LoadSet(F=np.array([0.0, 0.0, -200.0, 0.0, 0.0, 0.0]))
for k in range(8):
    if k == 2:
        start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    J = evaluate_kinematics(robot, poses_of_chunk(axes, 1024, k), hessians=False).jacobian
    capacity_for_chunk(robot, J, signs, load)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start)
"""


def _faults(mode: str) -> int:
    args = [sys.executable, "-c", CHUNKS, mode, str(ROOT / "robots" / "octapod.yaml")]
    return int(subprocess.run(args, capture_output=True, text=True, check=True).stdout)


@pytest.mark.skipif(_malloc._libc() is None, reason="glibc only")
def test_capacity_chunks_reuse_their_memory():
    """With keep_freed_memory the chunks after the first two fault (nearly) no page in; with
    glibc's defaults each chunk's temporaries are fresh memory (≈ 4 000 faults a chunk)."""
    kept, default = _faults("keep"), _faults("default")
    assert default > 6 * 1000
    assert kept < default / 10


def test_release_and_keep_are_harmless_calls():
    _malloc.release_freed_memory()
    _malloc.keep_freed_memory()  # this test process keeps its memory from now on: harmless
