"""The stiffness control study over many poses in parallel: :func:`study_stiffness` runs
:func:`rpmap.stiffness.study.run_control_study` on chunks of consecutive poses through the chunk
runner and joins the chunks in pose order; :func:`study_stiffness_file` (``rpmap stiffness
control -o``) does the same into a stiffness file through its work file.

Every pose is solved on its own (its LP or its equations, its K_S), so the joined study is the
study of all poses at once, for any number of workers and any chunk size
(tests/test_parallel_jobs.py checks both). :func:`study_stiffness` holds the study in memory;
:func:`study_stiffness_file` appends every chunk's results to the work file ``OUT.partial`` as
it arrives (:mod:`rpmap.io.workfile`: one checksummed record per chunk), so an interrupted run
continues with ``resume=True`` (``--resume``), and writes the file from it at the end, slab by
slab (:class:`rpmap.io.stiffness.StiffnessWriter`): memory is bounded by the chunks in flight
and the poses, not by the results.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Unpack

import numpy as np

from rpmap.grid import check_chunk_count, poses_of_chunk
from rpmap.io.stiffness import (
    StiffnessWriter,
    create_stiffness_work,
    resume_stiffness_work,
    stiffness_layout,
)
from rpmap.io.workfile import stored_chunk_size
from rpmap.jobs.runner import DEFAULT_N_JOBS, run_chunks
from rpmap.robot import Robot
from rpmap.stiffness.study import (
    ControlOptions,
    ControlStudy,
    PoseSet,
    StudySummary,
    check_study_directions,
    run_control_study,
)
from rpmap.stiffness.tasks import StiffnessTaskResult

#: Poses per chunk of a study whose task solves an LP per pose (the max- tasks: about 1.5 ms per
#: octapod pose, so ~0.2 s per chunk; ``--sweep D`` makes it D LPs per pose) and of one that
#: solves equations (tens of µs per pose).
LP_CHUNK_POSES = 128
EQUATION_CHUNK_POSES = 4096
#: Fewer chunks than this per worker run in this process: starting the workers (about 1 s)
#: would cost more than they save.
MIN_CHUNKS_PER_WORKER = 4


def study_chunk_size(task: str, n_sweep: int | None = None) -> int:
    """Poses per chunk for ``task`` (LP tasks: fewer, ``--sweep`` more so)."""
    if task.startswith("max-") or n_sweep:
        return max(1, LP_CHUNK_POSES // max(1, int(n_sweep or 0)))
    return EQUATION_CHUNK_POSES


def _part(pose_set: PoseSet, start: int, stop: int) -> PoseSet:
    """Poses [start, stop) of ``pose_set`` (their circle angles, the circle; no grid axes)."""
    angle = None if pose_set.angle is None else pose_set.angle[start:stop]
    return PoseSet(poses=pose_set.poses[start:stop], circle=pose_set.circle, angle=angle)


def _check_directions(pose_set: PoseSet, options: ControlOptions) -> None:
    """The K_S table of the whole study within the limits (a chunk checks only its own)."""
    check_study_directions(
        len(pose_set.poses), options.get("n_directions"), options.get("n_sweep")
    )


def _sent(pose_set: PoseSet) -> PoseSet:
    """What a task carries of ``pose_set`` (it is sent with every task): a grid's axes without
    its poses (a chunk's poses are made from them, the same values), else everything."""
    if pose_set.axes is None:
        return pose_set
    return PoseSet(poses=np.zeros((0, len(pose_set.axes))), axes=pose_set.axes)


@dataclass(frozen=True, eq=False)  # hashed by identity: joblib's dask backend hashes tasks
class StudyChunks:
    """The study's per-chunk function (a :class:`rpmap.jobs.runner.ChunkTask`): the study of
    the chunk's poses, one :class:`ControlStudy` per chunk index."""

    robot: Robot
    task: str
    pose_set: PoseSet  # _sent(): a grid without its poses
    chunk_size: int
    options: ControlOptions

    def __call__(self, chunk_indices: Sequence[int]) -> list[tuple[int, ControlStudy]]:
        out = []
        for k in chunk_indices:
            if self.pose_set.axes is not None:
                part = PoseSet(poses=poses_of_chunk(self.pose_set.axes, self.chunk_size, int(k)))
            else:
                start = int(k) * self.chunk_size
                part = _part(self.pose_set, start, start + self.chunk_size)
            out.append((int(k), run_control_study(self.robot, self.task, part, **self.options)))
        return out


class _Collected:
    """The in-memory "work file" of a study (a :class:`rpmap.jobs.runner.ChunkWriter`)."""

    def __init__(self, n_chunks: int) -> None:
        self.parts: list[ControlStudy | None] = [None] * n_chunks

    @property
    def pending_chunks(self) -> list[int]:
        return [k for k, part in enumerate(self.parts) if part is None]

    def write_chunks(self, chunks: Sequence[tuple[int, ControlStudy]]) -> None:
        for k, part in chunks:
            self.parts[k] = part

    def close(self) -> None:
        pass


def _join_optional(parts: list[Any]) -> Any:
    return None if parts[0] is None else np.concatenate(parts, axis=0)


def join_studies(pose_set: PoseSet, parts: Sequence[ControlStudy]) -> ControlStudy:
    """The study of all poses from the studies of consecutive chunks of them (in order)."""
    first = parts[0]
    results = [p.result for p in parts]
    per_pose = {"status", "T", "K_Xa", "K_Xp", "objective", "direction"}
    result = StiffnessTaskResult(
        **{
            f.name: _join_optional([getattr(r, f.name) for r in results])
            if f.name in per_pose
            else getattr(first.result, f.name)
            for f in fields(StiffnessTaskResult)
        }
    )
    return replace(
        first,
        pose_set=pose_set,
        F_e=np.concatenate([p.F_e for p in parts], axis=0),
        result=result,
        K_S=_join_optional([p.K_S for p in parts]),
        sweep=_join_optional([p.sweep for p in parts]),
    )


def study_stiffness(
    robot: Robot,
    task: str,
    pose_set: PoseSet,
    *,
    n_jobs: int = DEFAULT_N_JOBS,
    chunk_size: int | None = None,
    progress: bool = False,
    **options: Unpack[ControlOptions],
) -> ControlStudy:
    """:func:`rpmap.stiffness.study.run_control_study` of ``pose_set``, its poses solved in
    chunks by ``n_jobs`` worker processes (the same study for any ``n_jobs``, ``chunk_size``).

    Parameters
    ----------
    robot, task, pose_set, options
        As :func:`~rpmap.stiffness.study.run_control_study` (``load``, ``circle_load``, ...).
    n_jobs
        Worker processes (see :func:`rpmap.jobs.runner.run_chunks`); 1, or fewer than
        :data:`MIN_CHUNKS_PER_WORKER` chunks per worker: in this process.
    chunk_size
        Poses per chunk; None: :func:`study_chunk_size` of the task with workers,
        :data:`EQUATION_CHUNK_POSES` in this process.
    progress
        Show a tqdm bar on stderr (only when stderr is a terminal).

    Raises
    ------
    PoseError, RpmapError
        As :func:`~rpmap.stiffness.study.run_control_study` (checked on the first pose, before
        any worker starts).
    """
    _check_directions(pose_set, options)
    P = len(pose_set.poses)
    size = study_chunk_size(task, options.get("n_sweep")) if chunk_size is None else chunk_size
    if size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {size}")
    if n_jobs != 1 and math.ceil(P / size) < MIN_CHUNKS_PER_WORKER * max(2, n_jobs):
        n_jobs = 1  # too little work to pay for starting workers
    if n_jobs == 1 and chunk_size is None:
        size = EQUATION_CHUNK_POSES  # in this process: chunks only bound the memory
    if P <= size:
        return run_control_study(robot, task, pose_set, **options)
    if n_jobs != 1:  # bad options: raised here, once, before any worker starts
        run_control_study(robot, task, _part(pose_set, 0, 1), **options)
    n_chunks = math.ceil(P / size)
    collected = _Collected(n_chunks)
    run_chunks(
        StudyChunks(robot, task, _sent(pose_set), size, options.copy()),
        lambda: collected,
        n_chunks=n_chunks,
        chunk_size=size,
        n_jobs=n_jobs,
        task_poses=size,
        progress=f"{robot.name} {task}" if progress else None,
        finish=lambda writer: None,
    )
    return join_studies(pose_set, [p for p in collected.parts if p is not None])


def study_stiffness_file(
    out_path: str | os.PathLike[str],
    robot: Robot,
    task: str,
    pose_set: PoseSet,
    *,
    robot_path: str | None = None,
    n_jobs: int = DEFAULT_N_JOBS,
    chunk_size: int | None = None,
    resume: bool = False,
    progress: bool = False,
    command: str = "",
    report_gear_scale: float | None = None,
    **options: Unpack[ControlOptions],
) -> StudySummary:
    """:func:`rpmap.stiffness.study.run_control_study` of ``pose_set`` written to the stiffness
    file ``out_path`` (layout in :mod:`rpmap.io.stiffness`), its poses solved in chunks by
    ``n_jobs`` worker processes: the same file for any ``n_jobs``, and for a run interrupted
    and continued with ``resume`` (every dataset and attribute but the times and the command).

    Parameters
    ----------
    out_path
        The stiffness file; ``out_path + ".partial"`` (the work file) until it is complete.
    robot, task, pose_set, options
        As :func:`~rpmap.stiffness.study.run_control_study`.
    robot_path
        The robot file as given (attr ``robot_path``); None: ``robot.source``.
    n_jobs
        Worker processes (:func:`rpmap.jobs.runner.run_chunks`); fewer than
        :data:`MIN_CHUNKS_PER_WORKER` chunks per worker: in this process.
    chunk_size
        Poses per chunk (a record of the work file); None: the work file's when resuming,
        else :func:`study_chunk_size` of the task, whatever ``n_jobs``.
    resume
        Continue the work file of an interrupted run (the same robot text, task, poses,
        options and chunk size, else :class:`rpmap.errors.ResultFileError`, one line).
    progress
        Show a tqdm bar on stderr (only when stderr is a terminal).
    command, report_gear_scale
        Stored as attr ``command``; the ``summary`` attr is the summary's
        :meth:`~rpmap.stiffness.study.StudySummary.lines` with ``report_gear_scale``.

    Returns
    -------
    rpmap.stiffness.study.StudySummary
        The summary of the whole study (what the file's ``summary`` attr says).

    Raises
    ------
    PoseError, RpmapError
        As :func:`~rpmap.stiffness.study.run_control_study` (checked on the first pose, before
        the work file is touched or any worker starts).
    ResultFileError, OutputFileError
        A work file that cannot be resumed; a file that cannot be written.
    """
    out_path = Path(out_path)
    # the first pose: bad options raise here, and the study's per-task values (bounds,
    # directions, equation count) for the file's attrs
    first = run_control_study(robot, task, _part(pose_set, 0, 1), **options)
    _check_directions(pose_set, options)
    P = len(pose_set.poses)
    if chunk_size is None:
        stored = stored_chunk_size(out_path, "stiffness") if resume else None
        chunk_size = study_chunk_size(task, options.get("n_sweep")) if stored is None else stored
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    n_chunks = check_chunk_count(P, chunk_size)
    if n_jobs != 1 and n_chunks < MIN_CHUNKS_PER_WORKER * max(2, n_jobs):
        n_jobs = 1  # too little work to pay for starting workers
    layout = stiffness_layout(
        replace(first, pose_set=pose_set), robot, robot_path or robot.source, chunk_size, options
    )

    def open_writer() -> StiffnessWriter:
        start = resume_stiffness_work if resume else create_stiffness_work
        return start(out_path, layout)

    def summary_text(summary: StudySummary) -> str:
        return "\n".join(summary.lines(report_gear_scale))

    done: list[StudySummary] = []
    run_chunks(
        StudyChunks(robot, task, _sent(pose_set), chunk_size, options.copy()),
        open_writer,
        n_chunks=n_chunks,
        chunk_size=chunk_size,
        n_jobs=n_jobs,
        task_poses=chunk_size,
        progress=f"{robot.name} stiffness {task}" if progress else None,
        finish=lambda writer: done.append(writer.finalize(command, summary_text)),
    )
    return done[0]
