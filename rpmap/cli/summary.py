"""The text a map run prints: the preamble line and the summary table of a map file."""

from __future__ import annotations

import math
from collections.abc import Sequence

from rpmap.areas import AreaSummary, format_summary
from rpmap.grid import MapAxis
from rpmap.io.areas import MapFile
from rpmap.jobs.cost import format_bytes, format_seconds


def preamble_text(
    robot_name: str,
    axes: Sequence[MapAxis],
    n: int,
    engine: str,
    workers: str,
    n_chunks: int,
    out: str,
    n_bytes: int,
    seconds: float,
) -> str:
    """The line printed before a map run: grid, engine, workers, chunks, file and estimates."""
    dims = " x ".join(f"{a.name} {a.values.size}{' (wraps)' if a.wraps else ''}" for a in axes)
    n_poses = math.prod(a.values.size for a in axes)
    return (
        f"{robot_name}: {dims} = {n_poses} poses, {2**n} sign vectors, engine {engine}, "
        f"{workers}, {n_chunks} chunks; output {out} (about {format_bytes(n_bytes)}); "
        f"estimated time {format_seconds(seconds)}"
    )


def summary_text(mf: MapFile, limit: int = 20) -> str:
    """The plain-text summary table of a map file."""
    summary = AreaSummary(
        n_tested=mf.n_tested,
        good_count=mf.good_count,
        coverage=mf.coverage,
        n_areas=mf.n_areas,
        undecided=mf.undecided,
        largest_share=mf.largest_share,
        rank=mf.rank,
    )
    return format_summary(
        summary,
        mf.sign_strings,
        n_poses=math.prod(mf.shape),
        n_reachable=mf.n_reachable,
        n_singular=mf.n_singular,
        limit=limit,
        fixed_signs=mf.attrs.get("fixed_signs"),
    )
