"""The chunk runner's parallel paths: one BLAS thread per task wherever it runs, a one-task job in
this process, and a stiffness study in chunks equal to the study of all poses at once."""

from __future__ import annotations

import os
from dataclasses import dataclass, fields

import numpy as np
import pytest

from rpmap.jobs.runner import run_chunks
from rpmap.jobs.stiffness import study_stiffness
from rpmap.robot import load_robot
from rpmap.stiffness.study import circle_poses, grid_poses, run_control_study
from tests.conftest import ROOT


@dataclass(frozen=True, eq=False)
class BlasThreads:
    """A task reporting, per chunk, the BLAS threads it ran with and its process id."""

    def __call__(self, chunk_indices):
        from threadpoolctl import threadpool_info

        blas = [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]
        np.ones((64, 64)) @ np.ones((64, 64))  # BLAS loaded and used
        return [(int(k), max(blas, default=1), os.getpid()) for k in chunk_indices]


class Collect:
    def __init__(self, n):
        self.results = {}
        self.n = n

    @property
    def pending_chunks(self):
        return [k for k in range(self.n) if k not in self.results]

    def write_chunks(self, chunks):
        self.results.update({k: rest for k, *rest in chunks})

    def close(self):
        pass


def _run(n_chunks, n_jobs):
    writer = Collect(n_chunks)
    run_chunks(
        BlasThreads(), lambda: writer, n_chunks=n_chunks, chunk_size=1, n_jobs=n_jobs,
        task_poses=1, finish=lambda w: None,
    )  # fmt: skip
    return writer.results


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_tasks_compute_with_one_blas_thread(n_jobs):
    results = _run(6, n_jobs)
    assert sorted(results) == list(range(6))
    assert {threads for threads, _ in results.values()} == {1}
    if n_jobs == 2:  # in worker processes
        assert os.getpid() not in {pid for _, pid in results.values()}


def test_a_job_of_one_task_runs_in_this_process():
    results = _run(1, 2)
    assert results[0][1] == os.getpid()


def _same(a, b):
    if hasattr(a, "__dataclass_fields__"):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)
    return a == b


def test_stiffness_study_in_chunks_is_the_study_of_all_poses():
    robot = load_robot(ROOT / "robots" / "planar_4rr.yaml")
    poses = grid_poses(robot, ["x=0.05:0.45:9", "y=0.05:0.45:8"])
    options = {"load": np.array([4.0, 4.0]), "direction": np.array([1.0, 2.0]), "n_directions": 3}
    whole = run_control_study(robot, "max-directional", poses, **options)
    assert whole.result.solved.sum() > 10
    parallel = study_stiffness(robot, "max-directional", poses, n_jobs=2, chunk_size=5, **options)
    assert _same(parallel, whole)
    circle = circle_poses(robot, np.array([0.25, 0.25, 0.05, 40]))
    whole = run_control_study(robot, "isotropic", circle, circle_load=10.0)
    in_chunks = study_stiffness(robot, "isotropic", circle, n_jobs=1, chunk_size=7, circle_load=10.0)
    assert _same(in_chunks, whole)


def test_all_cores_when_n_jobs_is_minus_one():
    results = _run(4, -1)
    assert sorted(results) == list(range(4))
    assert {threads for threads, _ in results.values()} == {1}


@pytest.mark.parametrize("n_threads", [1, 2])
@pytest.mark.parametrize("start, stop", [(0, 2500), (300, 2500), (0, 1700), (1100, 2048)])
def test_deflated_rows_read_back_as_h5py_writes_them(tmp_path, n_threads, start, stop):
    """rpmap.io.base.write_deflated (chunks compressed in threads, written as stored) against
    h5py's own gzip filter: the same values, whatever the rows' alignment with the chunks, the
    grid's last (padded) chunk and all-zero chunks left unwritten included."""
    import h5py

    from rpmap.io.base import ordered_map, write_deflated

    rng = np.random.default_rng(start + stop)
    margin = rng.normal(size=(2500, 64)).astype(np.float32)
    margin[rng.random(margin.shape) < 0.1] = np.nan
    bits = (rng.random((2500, 8)) < 0.02).astype(np.uint8) * 255
    bits[:1024] = 0  # whole zero chunks
    files = {}
    for how in ("h5py", "deflated"):
        files[how] = tmp_path / f"{how}.h5"
        with h5py.File(files[how], "w") as f, ordered_map(n_threads) as run_all:
            m = f.create_dataset("m", shape=margin.shape, dtype=np.float32, chunks=(256, 64),
                                 fillvalue=np.nan, compression="gzip", compression_opts=4)  # fmt: skip
            b = f.create_dataset("b", shape=bits.shape, dtype=np.uint8, chunks=(512, 8),
                                 compression="gzip", compression_opts=1)  # fmt: skip
            for ds, values, level, skip in ((m, margin, 4, False), (b, bits, 1, True)):
                parts = [(0, start), (start, stop), (stop, values.shape[0])]
                for a, z in parts:
                    if z <= a:
                        continue
                    if how == "h5py":
                        ds[a:z] = values[a:z]
                    else:
                        write_deflated(ds, a, values[a:z], run_all, level, skip_zero=skip)
    with h5py.File(files["h5py"], "r") as f, h5py.File(files["deflated"], "r") as g:
        assert np.array_equal(f["m"][()], g["m"][()], equal_nan=True)
        assert np.array_equal(g["m"][()], margin, equal_nan=True)
        assert np.array_equal(f["b"][()], g["b"][()])
        assert np.array_equal(g["b"][()], bits)


@pytest.mark.parametrize("n_threads", [1, 2])
@pytest.mark.parametrize("rows", [2500, 2048, 300])
def test_deflated_rows_read_in_threads_are_h5pys(tmp_path, n_threads, rows):
    """rpmap.io.base.write_deflated_rows (each chunk's rows read and compressed in a thread)
    against h5py's gzip filter, the grid's last padded chunk included; every row is read once."""
    import threading

    import h5py

    from rpmap.io.base import ordered_map, write_deflated_rows

    rng = np.random.default_rng(rows)
    margin = rng.normal(size=(rows, 64)).astype(np.float32)
    margin[rng.random(margin.shape) < 0.1] = np.nan
    read, lock = [], threading.Lock()

    def read_rows(a: int, b: int) -> np.ndarray:
        with lock:
            read.append((a, b))
        return margin[a:b].astype("<f4")

    with h5py.File(tmp_path / "a.h5", "w") as f, ordered_map(n_threads) as run_all:
        for name in ("h5py", "threads"):
            ds = f.create_dataset(name, shape=margin.shape, dtype=np.float32, chunks=(256, 64),
                                  fillvalue=np.nan, compression="gzip", compression_opts=4)  # fmt: skip
            if name == "h5py":
                ds[:] = margin
            else:
                write_deflated_rows(ds, read_rows, run_all, 4)
    with h5py.File(tmp_path / "a.h5", "r") as f:
        assert np.array_equal(f["h5py"][()], f["threads"][()], equal_nan=True)
        assert np.array_equal(f["threads"][()], margin, equal_nan=True)
    assert sorted(read) == [(a, min(a + 256, rows)) for a in range(0, rows, 256)]
