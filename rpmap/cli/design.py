"""``rpmap design``: choose a robot's geometry for anti-backlash coverage and payload."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from rpmap.cli.common import command_line, echo_json
from rpmap.limits import MAX_CONFIRM, MAX_GENERATIONS, MAX_JOBS, MAX_POPSIZE, MAX_SEED


@click.command()
@click.argument("design_file", metavar="DESIGN.yaml", type=click.Path(dir_okay=False))
@click.option(
    "-o", "--output", required=True, type=click.Path(dir_okay=False),
    help="Result file (HDF5): every evaluated design.",
)
@click.option(
    "--seed", type=click.IntRange(min=0, max=MAX_SEED), default=0, show_default=True,
    help="Seed of the optimiser.",
)
@click.option(
    "--maxiter", type=click.IntRange(min=0, max=MAX_GENERATIONS), default=20, show_default=True,
    help="Generations after the initial population.",
)
@click.option(
    "--popsize", type=click.IntRange(min=1, max=MAX_POPSIZE), default=15, show_default=True,
    help="Designs per generation per variable.",
)
@click.option(
    "-j", "--workers", type=click.IntRange(min=1, max=MAX_JOBS), default=1, show_default=True,
    help="Threads evaluating a generation (the result does not depend on it).",
)
@click.option(
    "--confirm", type=click.IntRange(min=1, max=MAX_CONFIRM), default=3, show_default=True,
    help="Best coarse-grid designs re-evaluated on the full required grid.",
)
@click.option("--resume", is_flag=True, help="Re-use the designs of an interrupted run.")
@click.option(
    "--best-yaml", type=click.Path(dir_okay=False), default=None,
    help="Write the best design as a robot file (its workspace: the required one).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def design(
    design_file: str, output: str, seed: int, maxiter: int, popsize: int, workers: int,
    confirm: int, resume: bool, best_yaml: str | None, as_json: bool,
) -> None:
    """Search the variables of DESIGN.yaml (a robot file with ${...} values, the required
    workspace, objectives, constraints) for the best robot: differential evolution for one
    objective, NSGA-II (optuna) for several; ranked on a coarse grid, confirmed on the full one."""
    from tqdm import tqdm

    from rpmap.design import design_robot, load_design
    from rpmap.design.search import population_size
    from rpmap.outputfile import atomic_output, check_outputs

    check_outputs({"DESIGN.yaml": design_file}, {"-o": output, "--best-yaml": best_yaml})
    spec = load_design(design_file)
    total = (maxiter + 1) * population_size(spec, popsize) + confirm
    with tqdm(
        total=total, desc=f"design {Path(design_file).stem}", unit="design", file=sys.stderr,
        disable=not sys.stderr.isatty(),
    ) as bar:
        run = design_robot(
            spec, output, seed=seed, maxiter=maxiter, popsize=popsize, workers=workers,
            confirm=confirm, resume=resume, command=command_line(), progress=bar.update,
        )
    if best_yaml is not None:
        with atomic_output(best_yaml) as fh:
            fh.write(f"# best design of {design_file} (rpmap design --seed {seed})\n")
            fh.write(run.robot_yaml)
    summary = run.summary(spec)
    if best_yaml is not None:
        summary["best_yaml"] = best_yaml
    if as_json:
        echo_json(summary)
        return
    click.echo(f"evaluated: {summary['evaluated']} designs")
    click.echo("best: " + ", ".join(f"{k} = {v:.6g}" for k, v in summary["best"].items()))
    click.echo(
        "objectives (full grid): "
        + ", ".join(f"{k} = {v:.6g}" for k, v in summary["objectives"].items())
        + ("" if summary["feasible"] else "  (constraints NOT met)")
    )
    click.echo(f"written: {output}" + (f", {best_yaml}" if best_yaml else ""))
