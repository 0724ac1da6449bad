"""``rpmap warmup``: compile every numba kernel once, and the first-run notice of other commands."""

from __future__ import annotations

from collections.abc import Iterable

import click


def compile_notice(groups: Iterable[str], quiet: bool = False) -> float:
    """Print the compile notice on stderr (unless ``quiet``) when a kernel of ``groups`` is cold;
    the estimated compile seconds (0 when every kernel is cached)."""
    from rpmap.kernels import cold_kernels, compile_seconds

    cold = cold_kernels(groups)
    if not cold:
        return 0.0
    seconds = compile_seconds(cold)
    if not quiet:
        click.echo(
            f"rpmap: compiling kernels ({', '.join(cold)}) — first run only, about {seconds:.0f} s",
            err=True,
        )
    return seconds


@click.command()
def warmup() -> None:
    """Compile every numba kernel once (kinematics, nullspace engine, labelling, map file, control
    distributor) into numba's cache, so that later runs start at once. One line per kernel, on
    stderr: its compile time, or 'cached'."""
    from rpmap.kernels import warmup as run_warmup

    def report(group: str, kernel: str, seconds: float | None) -> None:
        done = "cached" if seconds is None else f"compiled in {seconds:.1f} s"
        click.echo(f"  {group}: {kernel} {done}", err=True)

    total = run_warmup(report)
    click.echo(f"rpmap: kernels ready ({total:.1f} s)", err=True)
