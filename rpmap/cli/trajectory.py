"""``rpmap trajectory ROBOT.yaml CYCLE.yaml``: one sign vector and the drive forces for a cycle."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from rpmap.cli.common import FINITE_FLOAT, FLOAT_OR_INF, command_line, echo_json
from rpmap.cli.records import trajectory_record
from rpmap.limits import MAX_PERTURBED_CYCLES, MAX_SEED
from rpmap.outputfile import check_outputs


@click.command()
@click.argument("robot_file", metavar="ROBOT.yaml", type=click.Path(exists=True, dir_okay=False))
@click.argument("cycle_file", metavar="CYCLE.yaml", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Result file [default: <cycle stem>.trajectory.h5 in the current directory].",
)
@click.option(
    "--t-min",
    type=FINITE_FLOAT,
    default=None,
    help="Reserve T_min for every drive (N or N m) [default: the robot's].",
)
@click.option(
    "--t-max",
    type=FLOAT_OR_INF,
    default=None,
    help="Upper bound for every drive ('inf' for none) [default: the robot's].",
)
@click.option(
    "--method",
    type=click.Choice(["exact", "A", "B"]),
    default="exact",
    show_default=True,
    help="Candidate sign vectors: exact (all that work), A or B of thesis 4.2.2.3.",
)
@click.option(
    "--objective",
    type=click.Choice(["peak", "energy"]),
    default="peak",
    show_default=True,
    help="Choose among the working sign vectors: smallest max |T|, or smallest sum of T^2.",
)
@click.option(
    "--sign",
    "sign_text",
    default=None,
    metavar="+-+-",
    help="Use this sign vector instead of the best one.",
)
@click.option(
    "--areas",
    "areas_file",
    default=None,
    metavar="MAP.h5",
    type=click.Path(dir_okay=False),
    help="Use an area of this rpmap areas map (same robot): the sign vector whose area holds the "
    "most cycle points (or --sign's); points outside the area are listed.",
)
@click.option("--solver", default="piqp", show_default=True, help="QP solver tried first.")
@click.option("--no-dynamics", is_flag=True, help="Leave out the robot's own dynamics F_D.")
@click.option(
    "--perturb",
    type=FINITE_FLOAT,
    default=0.5,
    show_default=True,
    help="Relative size of the random load perturbations (thesis Fig. 5.8).",
)
@click.option(
    "--samples",
    type=click.IntRange(min=0, max=MAX_PERTURBED_CYCLES),
    default=0,
    show_default=True,
    help="Number of randomly perturbed cycles to re-solve (0: skip).",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0, max=MAX_SEED),
    default=0,
    show_default=True,
    help="Seed of the perturbations.",
)
@click.option(
    "--csv",
    "csv_file",
    default=None,
    metavar="FILE.csv",
    type=click.Path(dir_okay=False, allow_dash=True),
    help="Also write one row per point: t, X (m, deg), F_e, F_D, F_X, T_a, status, sign, rho "
    "('-': stdout; the summary then goes to stderr).",
)
@click.option("-q", "--quiet", is_flag=True, help="Print the result summary only.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON (docs/json.md).")
def trajectory(
    robot_file: str,
    cycle_file: str,
    output: str | None,
    t_min: float | None,
    t_max: float | None,
    method: str,
    objective: str,
    sign_text: str | None,
    areas_file: str | None,
    solver: str,
    no_dynamics: bool,
    perturb: float,
    samples: int,
    seed: int,
    csv_file: str | None,
    quiet: bool,
    as_json: bool,
) -> None:
    """Find a sign vector that keeps the backlash closed over the work cycle CYCLE.yaml
    (or a CSV) and the drive forces of the QP (4.2.9) along it; write them to HDF5.

    Lists every sign vector that works, the chosen one, peak forces and the smallest robustness
    radius; when none works, the best candidates, where they fail, and the fewest sign switches.

    With --areas MAP.h5 the sign vector comes from the map (thesis 4.2.22-23): each cycle point
    is mapped to its nearest grid pose, the sign vector whose area holds the most points is used
    (with --sign: that sign vector's area holding the most points), and every point outside the
    area is listed; the QP is still solved there.
    """
    from rpmap.errors import PoseError
    from rpmap.forces.cycle import load_cycle
    from rpmap.forces.map_cycle import place_cycle
    from rpmap.forces.trajectory import compute_trajectory
    from rpmap.io.areas import read_map
    from rpmap.io.trajectory import write_trajectory_csv, write_trajectory_result
    from rpmap.robot import load_robot
    from rpmap.signs import parse_sign

    if as_json and csv_file == "-":
        raise PoseError("--json and --csv - both write to stdout: give --csv a file name")
    out = Path(output) if output else Path(Path(cycle_file).stem + ".trajectory.h5")
    check_outputs(
        {"ROBOT.yaml": robot_file, "CYCLE.yaml": cycle_file, "--areas": areas_file},
        {"-o": out, "--csv": csv_file},
        stdout=("--csv",),
    )
    robot = load_robot(robot_file)
    robot_text = Path(robot_file).read_text(encoding="utf-8")
    cycle = load_cycle(cycle_file, robot.coordinates, robot.angular)
    sign = parse_sign(sign_text, robot.n) if sign_text is not None else None
    if t_min is not None and not t_min > 0:
        raise PoseError(f"--t-min must be > 0, got {t_min}")
    placement = None
    if areas_file is not None:
        placement = place_cycle(robot, robot_text, cycle, read_map(areas_file), sign)
        sign = placement.sign_index
    if not quiet:
        kind = "quasi-static" if cycle.quasi_static else f"{cycle.t[-1]:g} s"
        click.echo(
            f"{robot.name}: cycle {cycle_file}: {cycle.n_points} points ({kind}), "
            f"n = {robot.n}, m = {robot.m}",
            err=True,
        )
    res = compute_trajectory(
        robot,
        cycle,
        T_min=t_min,
        T_max=t_max,
        dynamics=not no_dynamics,
        method=method,
        objective=objective,
        sign=sign,
        solver=solver,
        perturb_fraction=perturb,
        perturb_samples=samples,
        seed=seed,
    )
    # written before the result is printed: a write that fails is one line, not a printed result
    # that was then lost
    provenance = {
        "robot_path": str(robot_file),
        "robot_yaml": robot_text,
        "cycle_path": str(cycle_file),
        "cycle_text": Path(cycle_file).read_text(encoding="utf-8"),
        "command": command_line(),
        "solver": solver,
        "method": method,
        "objective": objective,
        "dynamics": not no_dynamics,
    }
    arrays = write_trajectory_result(out, robot, res, provenance, placement)
    if csv_file == "-":
        write_trajectory_csv(sys.stdout, robot, arrays)
    elif csv_file:
        write_trajectory_csv(csv_file, robot, arrays)
    if as_json:
        echo_json(trajectory_record(robot, res, str(out), placement))
    else:
        lines = [] if placement is None else placement.lines
        lines += res.summary_lines(robot, objective, perturb, samples, from_map=placement is not None)
        click.echo("\n".join(lines), err=csv_file == "-")
    if not quiet:
        click.echo(f"wrote {out}", err=True)
        if csv_file and csv_file != "-":
            click.echo(f"wrote {csv_file}", err=True)
