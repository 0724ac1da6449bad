"""Shared fixtures: the shipped robots and a seeded generator."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import settings

# CI (CI=true) runs the property tests on hypothesis's derandomized examples: a submission is judged
# on a fixed sample, and new random examples are explored by every local run.
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"
SHIPPED = sorted(p.stem for p in ROBOTS.glob("*.yaml"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture(params=SHIPPED)
def shipped_robot_path(request) -> Path:
    return ROBOTS / f"{request.param}.yaml"


def resolve_references(f: h5py.File, value):
    """An HDF5 attribute value with each object reference replaced by the path of the object it
    points to (the dimension-scale attrs DIMENSION_LIST and REFERENCE_LIST hold references, and
    h5py compares references by identity, so two files are compared by what they point to)."""
    if isinstance(value, h5py.Reference):
        return f[value].name if value else None
    if isinstance(value, np.ndarray) and value.dtype.names:
        return [tuple(resolve_references(f, x) for x in row.item()) for row in value.reshape(-1)]
    if isinstance(value, np.ndarray) and value.dtype.kind == "O":
        if any(isinstance(x, h5py.Reference | np.ndarray) for x in value.reshape(-1)):
            return [resolve_references(f, x) for x in value.reshape(-1)]
    return value


def kill_after_chunks(command, work: Path, chunks: int = 3, **popen) -> int:
    """Start ``command``, SIGKILL it once its work file ``work`` holds ``chunks`` finished chunks
    (peeked at while it is written), and return how many it held then (fewer: the run finished
    or wrote nothing within 60 s)."""
    from rpmap.errors import ResultFileError
    from rpmap.io.workfile import work_progress

    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **popen)
    done = 0
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if work.exists():
                try:  # read the work file while it is written (we only peek)
                    done = int(np.count_nonzero(work_progress(work)))
                except ResultFileError:
                    pass
                if done >= chunks:
                    break
            time.sleep(0.01)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    return done


def killed_mid_run(command, out: Path, read, **popen) -> Path:
    """Run ``command`` (writing ``out``) and SIGKILL it after 3 chunks (:func:`kill_after_chunks`);
    check that it left its work file and no ``out``, with some but not all chunks done, and that
    ``read`` (the kind's reader) accepts neither. Returns the work file."""
    import pytest

    from rpmap.errors import ResultFileError
    from rpmap.io.workfile import work_progress

    work = Path(f"{out}.partial")
    done = kill_after_chunks(command, work, **popen)
    assert done >= 3, "the run finished or wrote no chunk before it could be killed"
    assert not out.exists() and work.exists()
    chunk_done = work_progress(work)
    assert 3 <= chunk_done.sum() < chunk_done.size
    for path in (out, work):  # no reader accepts what the killed run left
        with pytest.raises(ResultFileError, match="not completed"):
            read(path)
    return work
