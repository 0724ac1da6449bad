"""``rpmap warmup``: compile every numba kernel once, and the first-run notice of other commands."""

from __future__ import annotations

import os
from collections.abc import Iterable

import click

from rpmap.limits import MAX_JOBS


def compile_notice(groups: Iterable[str], quiet: bool = False, jobs: int = 1) -> float:
    """Print the compile notice on stderr (unless ``quiet``) when a kernel of ``groups`` is cold;
    the estimated compile seconds (0 when every kernel is cached) in ``jobs`` processes at once
    (:func:`rpmap.kernels.compile_ahead`; 1: on first use, in the run's own process)."""
    from rpmap.kernels import cold_kernels, compile_seconds

    cold = cold_kernels(groups)
    if not cold:
        return 0.0
    seconds = compile_seconds(cold, jobs)
    if not quiet:
        where = f" in {jobs} processes" if jobs > 1 and seconds < compile_seconds(cold) else ""
        click.echo(
            f"rpmap: compiling kernels ({', '.join(cold)}) — first run only, about "
            f"{seconds:.0f} s{where} (`rpmap warmup` compiles them all ahead)",
            err=True,
        )
    return seconds


@click.command()
@click.option(
    "-j",
    "--jobs",
    type=click.IntRange(min=1, max=MAX_JOBS),
    default=1,
    show_default=True,
    help="Processes compiling at once (at most the number of cores): faster on idle cores, more "
    "CPU time in all (each process starts numba).",
)
def warmup(jobs: int) -> None:
    """Compile every numba kernel once (kinematics, nullspace engine, labelling, bit tables,
    control distributor) into numba's cache, so that later runs start at once. One line per
    kernel, on stderr: its compile time (wall, and the CPU time of its process), or 'cached'."""
    from rpmap.kernels import warmup as run_warmup

    def report(group: str, kernel: str, seconds: tuple[float, float] | None) -> None:
        if seconds is None:
            done = "cached"
        else:
            done = f"compiled in {seconds[0]:.1f} s (CPU {seconds[1]:.1f} s)"
        click.echo(f"  {group}: {kernel} {done}", err=True)

    total = run_warmup(report, jobs=max(1, min(jobs, os.cpu_count() or 1)))
    click.echo(f"rpmap: kernels ready ({total:.1f} s)", err=True)
