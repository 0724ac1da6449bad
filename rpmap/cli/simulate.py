"""``rpmap simulate ROBOT.yaml CYCLE.yaml``: closed-loop simulation of a cycle with gear backlash."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click
import numpy as np

from rpmap.cli.common import FINITE_FLOAT, FLOAT_OR_INF, command_line, echo_json
from rpmap.cli.warmup import compile_notice
from rpmap.outputfile import check_outputs


@click.command()
@click.argument("robot_file", metavar="ROBOT.yaml", type=click.Path(exists=True, dir_okay=False))
@click.argument("cycle_file", metavar="CYCLE.yaml", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--distribution",
    type=click.Choice(["anti-backlash", "min-norm"]),
    default="anti-backlash",
    show_default=True,
    help="Drive torques: the QP (4.2.9) with one sign vector for the cycle, or min-norm.",
)
@click.option(
    "--backlash-deg",
    type=FINITE_FLOAT,
    default=0.1,
    show_default=True,
    help="Whole play of every rotary drive's gear, deg at the output.",
)
@click.option(
    "--backlash-mm",
    type=FINITE_FLOAT,
    default=0.01,
    show_default=True,
    help="Whole play of every linear drive, mm.",
)
@click.option(
    "--sign",
    "sign_text",
    default=None,
    metavar="+-+-",
    help="Sign vector of T_a (as rpmap trajectory prints it) [default: the search's choice].",
)
@click.option(
    "--t-min",
    type=FINITE_FLOAT,
    default=0.2,
    show_default=True,
    help="Reserve T_min of the anti-backlash QP (N m or N).",
)
@click.option(
    "--t-max", type=FLOAT_OR_INF, default=None, help="Upper bound [default: the robot's]."
)
@click.option(
    "--stiffness",
    type=FINITE_FLOAT,
    default=None,
    help="Gear stiffness at the output (N m/rad or N/m) [default: the robot's k_phi, else 1e3 / 1e6].",
)
@click.option(
    "--motor-inertia",
    type=FINITE_FLOAT,
    default=None,
    help="Motor inertia (kg m², or kg) [default: 1e-3 kg m² rotary, 1 kg linear].",
)
@click.option(
    "--gear-damping",
    type=FINITE_FLOAT,
    default=0.3,
    show_default=True,
    help="Damping ratio of each gear in contact.",
)
@click.option(
    "--bandwidth",
    type=FINITE_FLOAT,
    default=60.0,
    show_default=True,
    help="Task-space PD: K_p = w², K_d = 2w (rad/s).",
)
@click.option(
    "--control-period",
    type=FINITE_FLOAT,
    default=1e-3,
    show_default=True,
    help="Control period, s (zero-order hold).",
)
@click.option(
    "--max-step",
    type=FINITE_FLOAT,
    default=2.5e-4,
    show_default=True,
    help="Largest integrator step, s.",
)
@click.option("--start", type=FINITE_FLOAT, default=0.0, help="Start time in the cycle, s.")
@click.option(
    "--duration",
    type=FINITE_FLOAT,
    default=None,
    help="Simulated time, s [default: to the end of the cycle].",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Result file [default: <cycle stem>.simulation.h5 in the current directory].",
)
@click.option(
    "--csv",
    "csv_file",
    default=None,
    metavar="FILE.csv",
    type=click.Path(dir_okay=False, allow_dash=True),
    help="Also write one row per sample: t, X, X_d (m, deg), tau_cmd, tau, contact per drive "
    "('-': stdout; the summary then goes to stderr).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def simulate(
    robot_file: str,
    cycle_file: str,
    distribution: str,
    backlash_deg: float,
    backlash_mm: float,
    sign_text: str | None,
    t_min: float,
    t_max: float | None,
    stiffness: float | None,
    motor_inertia: float | None,
    gear_damping: float,
    bandwidth: float,
    control_period: float,
    max_step: float,
    start: float,
    duration: float | None,
    output: str | None,
    csv_file: str | None,
    as_json: bool,
) -> None:
    """Simulate the robot following CYCLE.yaml (timed segments, or a timed CSV) under
    computed-torque control, with backlash in every gear; write the samples to HDF5 and print
    the tracking error, lost gear contacts and motor energy (model: rpmap.control.simulation)."""


    from rpmap.control.simulation import (
        SimulationOptions,
        cycle_sign_vector,
        describe_result,
        drive_parameters,
        make_distributor,
        result_arrays,
        result_attributes,
    )
    from rpmap.control.simulation import simulate as run_simulation
    from rpmap.errors import PoseError
    from rpmap.forces.cycle import (
        CycleDescription,
        CycleSamples,
        read_cycle,
        read_cycle_csv,
        sample_cycle,
    )
    from rpmap.io.simulation import write_simulation_csv, write_simulation_file
    from rpmap.robot import load_robot
    from rpmap.signs import admissible_mask, fixed_signs_text, parse_sign, sign_vector

    if as_json and csv_file == "-":
        raise PoseError("--json and --csv - both write to stdout: give --csv a file name")
    check_outputs(
        {"ROBOT.yaml": robot_file, "CYCLE.yaml": cycle_file},
        {
            "-o": Path(output) if output else Path(Path(cycle_file).stem + ".simulation.h5"),
            "--csv": csv_file,
        },
        stdout=("--csv",),
    )
    robot = load_robot(robot_file)
    cycle: CycleDescription | CycleSamples
    if cycle_file.lower().endswith(".csv"):
        cycle = samples = read_cycle_csv(cycle_file, robot.coordinates, robot.angular)
    else:
        cycle = description = read_cycle(cycle_file, robot.coordinates, robot.angular)
        if description.circle_points is not None:
            raise PoseError(f"{cycle_file}: a simulation needs a timed cycle, not a circle")
        samples = sample_cycle(description)
    if not t_min > 0:
        raise PoseError(f"--t-min must be > 0, got {t_min}")
    T_max = robot.T_max if t_max is None else t_max
    sign = None
    if distribution == "anti-backlash":
        if sign_text is not None:
            k = parse_sign(sign_text, robot.n)
            if not admissible_mask(robot.fixed_signs)[k]:
                raise PoseError(
                    f"--sign {sign_text}: disagrees with the fixed drive signs "
                    f"{fixed_signs_text(robot.fixed_signs)} ('*' free)"
                )
            sign = sign_vector(k, robot.n)
        else:
            sign = cycle_sign_vector(robot, samples, T_min=t_min, T_max=T_max)
    backlash = [
        math.radians(backlash_deg) if u == "rad" else backlash_mm * 1e-3 for u in robot.drive_units
    ]
    drives = drive_parameters(
        robot,
        backlash=backlash,
        stiffness=stiffness,
        motor_inertia=motor_inertia,
        damping_ratio=gear_damping,
    )
    options = SimulationOptions(
        control_period=control_period,
        max_step=max_step,
        bandwidth=bandwidth,
        start=start,
        duration=duration,
    )
    compile_notice(["kinematics", "control distributor"])
    result = run_simulation(
        robot,
        cycle,
        make_distributor(robot, distribution, sign, t_min, T_max),
        drives=drives,
        options=options,
        distribution=distribution,
        sign=sign,
    )
    arrays, units = result_arrays(robot, result)
    attrs = {
        "robot_name": robot.name,
        "robot_path": str(robot_file),
        "robot_yaml": Path(robot_file).read_text(encoding="utf-8"),
        "cycle_path": str(cycle_file),
        "cycle_text": Path(cycle_file).read_text(encoding="utf-8"),
        "command": command_line(),
        "coordinates": list(robot.coordinates),
        "T_min": np.broadcast_to(float(t_min), (robot.n,)),
        "T_max": np.broadcast_to(np.asarray(T_max, dtype=float), (robot.n,)),
        "fixed_signs": np.asarray(robot.fixed_signs, dtype=np.int8),
        **result_attributes(result),
    }
    out = Path(output) if output else Path(Path(cycle_file).stem + ".simulation.h5")
    write_simulation_file(out, attrs, arrays, units)
    if csv_file:
        stream = sys.stdout if csv_file == "-" else csv_file
        write_simulation_csv(stream, robot.file_coordinate_names(), robot.force_units, arrays)
    s = result.summary
    if as_json:
        echo_json({"output": str(out), "sign": attrs["sign"], **s.as_dict()})
        return
    lines = [f"{robot.name}: {cycle_file}", *describe_result(robot, result)]
    lines.append(f"wrote {out}" + (f", {csv_file}" if csv_file not in (None, "-") else ""))
    click.echo("\n".join(lines), err=csv_file == "-")
