"""``rpmap robot check|show|draw|schema``: look at a robot file before using it, and the JSON
Schema editors check robot and cycle files with."""

from __future__ import annotations

import json

import click
import numpy as np

from rpmap.cli.common import echo_json, open_robot, parse_pose, robot_argument
from rpmap.cli.records import robot_record
from rpmap.errors import RpmapError
from rpmap.outputfile import check_outputs, write_bytes

json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the result as JSON (docs/json.md)."
)


@click.group()
def robot() -> None:
    """Validate, describe and draw robot description files."""


@robot.command()
@robot_argument
@json_option
def check(robot_file: str, as_json: bool) -> None:
    """Validate ROBOT.yaml: exit 0 when valid, 2 with one line naming the key when not."""
    r = open_robot(robot_file)
    if as_json:
        echo_json({"path": robot_file, "ok": True, "name": r.name, "n": r.n, "m": r.m})
        return
    click.echo(f"{robot_file}: ok ({r.name}: n = {r.n} drives, m = {r.m} coordinates)")


@robot.command()
@robot_argument
@json_option
def show(robot_file: str, as_json: bool) -> None:
    """Print n, m, the legs, drive limits and the default grid."""
    r = open_robot(robot_file)
    if as_json:
        echo_json(robot_record(r, robot_file))
        return
    click.echo(f"robot {r.name} ({robot_file})")
    click.echo(
        f"  platform {r.platform.name}: m = {r.m} coordinates {', '.join(r.file_coordinate_names())}"
    )
    click.echo(f"  drives: n = {r.n}, redundancy n - m = {r.n - r.m}, {2**r.n} sign vectors")
    click.echo(
        "  leg  kind        base [m]                  T_min       T_max       k_phi       gear"
    )
    for k, leg in enumerate(r.legs):
        base = "[" + ", ".join(f"{v:.4g}" for v in leg.base) + "]"
        click.echo(
            f"  {k + 1:<4} {leg.kind:<11} {base:<25} {leg.T_min:<11.4g} {leg.T_max:<11.4g} "
            f"{leg.k_phi:<11.4g} {leg.gear_ratio:<6.4g} [{leg.force_unit}]"
        )
    click.echo(f"  default grid: {int(np.prod(r.grid_shape()))} poses")
    for axis, name in zip(r.workspace, r.file_coordinate_names()):
        values = np.degrees(axis.values) if axis.angular else axis.values
        unit = "deg" if axis.angular else "m"
        click.echo(f"    {name:<10} {values[0]:g} .. {values[-1]:g} {unit}, {len(values)} points")


@robot.command()
@robot_argument
@click.option(
    "--pose",
    "pose_text",
    metavar="V1,V2,…",
    help="Pose in the file's units (m, deg); default: the centre of the default grid.",
)
@click.option(
    "-o", "--output", default="robot.png", show_default=True, help="Figure file (.png, .svg, .pdf)."
)
def draw(robot_file: str, pose_text: str | None, output: str) -> None:
    """Draw the mechanism at a pose, drives marked with circles."""
    from rpmap.plotting import save_figure
    from rpmap.plotting.robot import draw_robot

    check_outputs({"ROBOT.yaml": robot_file}, {"-o": output})
    r = open_robot(robot_file)
    if pose_text is not None:
        pose = parse_pose(r, pose_text)
    else:
        pose = np.array([0.5 * (a.values[0] + a.values[-1]) for a in r.workspace])
    path = save_figure(draw_robot(r, pose), output)
    click.echo(f"wrote {path}")


@robot.command()
@click.argument(
    "robot_file", metavar="[ROBOT.yaml]", required=False, type=click.Path(dir_okay=False)
)
@click.option(
    "--cycle",
    is_flag=True,
    help="The schema of the cycle file (rpmap trajectory, simulate) instead: of ROBOT.yaml's "
    "coordinates when given, else of any robot's.",
)
@click.option(
    "-o", "--output", default="-", show_default=True, help="The schema file; - for stdout."
)
def schema(robot_file: str | None, cycle: bool, output: str) -> None:
    """Print the JSON Schema (draft 2020-12) of the robot file, or of the cycle file.

    Generated from the loaders' own keys and checks. For completion and checks in an editor with
    the YAML language server: `rpmap robot schema -o robot.schema.json`, then the first line
    `# yaml-language-server: $schema=./robot.schema.json` in the robot file. Every file the
    loader accepts is valid; the loader checks more (docs/reference/robot-file.md).
    """
    from rpmap.forces.cycle_schema import cycle_schema
    from rpmap.robot.json_schema import robot_schema

    if robot_file is not None and not cycle:
        raise RpmapError(f"{robot_file}: a robot file is read only with --cycle (its coordinates)")
    check_outputs({"ROBOT.yaml": robot_file}, {"-o": output}, stdout=("-o",))
    if cycle:
        keys = open_robot(robot_file).file_coordinate_names() if robot_file else None
        document = cycle_schema(keys)
    else:
        document = robot_schema()
    text = json.dumps(document, indent=2, ensure_ascii=False) + "\n"
    if output == "-":
        click.echo(text, nl=False)
        return
    write_bytes(output, text.encode())
    click.echo(f"wrote {output}")


@robot.group(name="import")
def import_() -> None:
    """Convert robot models of other tools into rpmap robot files."""


@import_.command()
@click.argument("bodies", type=click.Path(exists=True, dir_okay=False), metavar="BODIES.xml")
@click.argument("cables", type=click.Path(exists=True, dir_okay=False), metavar="CABLES.xml")
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False), required=True, help="The robot YAML file."
)
@click.option("--name", default=None, help="Robot name [default: from BODIES.xml's file name].")
def caspr(bodies: str, cables: str, output: str, name: str | None) -> None:
    """Import a CASPR model: one rigid body held by ideal cables (the default cable set).

    Attachments, force_min/force_max, mass, centre of mass and inertia are converted; anything
    else (several links, pulleys, other cable models, operational spaces) is refused with one
    line naming the element. The file written is checked like every robot file.
    """

    from rpmap.robot import load_robot_text
    from rpmap.robot.caspr import caspr_to_yaml

    check_outputs({"BODIES.xml": bodies, "CABLES.xml": cables}, {"-o": output})
    text = caspr_to_yaml(bodies, cables, name)
    robot = load_robot_text(text, output)
    write_bytes(output, text.encode())  # atomic: a failed write leaves no half-written file
    click.echo(f"wrote {output} ({robot.name}: n = {robot.n} cables, m = {robot.m})")
