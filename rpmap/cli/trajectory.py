"""``rpmap trajectory ROBOT.yaml CYCLE.yaml``: one sign vector and the drive forces for a cycle."""

from __future__ import annotations

from pathlib import Path

import click

from rpmap.cli.common import command_line


def _units_per_column(units: tuple[str, ...], suffix: str = "") -> str:
    return ", ".join(u + suffix for u in units)


def _fmt_float(v: float) -> str:
    return f"{v:.4g}"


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
    type=float,
    default=None,
    help="Reserve T_min for every drive (N or N m) [default: the robot's].",
)
@click.option(
    "--t-max",
    type=float,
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
    type=float,
    default=0.5,
    show_default=True,
    help="Relative size of the random load perturbations (thesis Fig. 5.8).",
)
@click.option(
    "--samples",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Number of randomly perturbed cycles to re-solve (0: skip).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the perturbations.")
@click.option(
    "--csv",
    "csv_file",
    default=None,
    metavar="FILE.csv",
    type=click.Path(dir_okay=False),
    help="Also write one row per point: t, X (m, deg), F_e, F_D, F_X, T_a, status, sign, rho.",
)
@click.option("-q", "--quiet", is_flag=True, help="Print the result summary only.")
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
    import numpy as np

    from rpmap.errors import PoseError
    from rpmap.forces.cycle import load_cycle
    from rpmap.forces.trajectory import compute_trajectory
    from rpmap.robot import load_robot
    from rpmap.signs import parse_sign
    from rpmap.signs import sign_string as to_sign_text
    from rpmap.storage_trajectory import write_trajectory_file

    robot = load_robot(robot_file)
    cycle = load_cycle(cycle_file, robot.coordinates, robot.angular)
    sign = parse_sign(sign_text, robot.n) if sign_text is not None else None
    if t_min is not None and not t_min > 0:
        raise PoseError(f"--t-min must be > 0, got {t_min}")
    area_lines: list[str] = []
    area_arrays = None
    area_attrs: dict[str, object] = {}
    if areas_file is not None:
        sign, area_lines, area_arrays, area_attrs = _use_map(
            robot, robot_file, cycle, areas_file, sign
        )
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
    n = robot.n
    s = res.search
    lines = area_lines + [
        f"sign vectors serving the whole cycle ({s.method}, {len(s.candidates)} candidates): "
        + (" ".join(s.sign_strings()) if s.feasible.size else "none")
    ]
    if s.undecided.size:
        lines.append("undecided: " + " ".join(to_sign_text(int(k), n) for k in s.undecided))
    for k, v in zip(s.feasible, s.objective_values, strict=True):
        lines.append(f"  {to_sign_text(int(k), n)}  {objective} = {_fmt_float(v)}")
    if res.single_sign:
        k = res.intervals[0].sign_index
        lines.append(
            f"chosen: {to_sign_text(k, n)}" + (" (from the areas map)" if areas_file else "")
        )
    else:
        for failure in s.failures:
            lines.append(
                f"  {to_sign_text(failure.sign_index, n)} fails at "
                f"{failure.failing_points.size} of "
                f"{cycle.n_points} points (first {failure.failing_points[:5].tolist()}), "
                f"largest bound violation {_fmt_float(float(np.nanmax(failure.violation)))}"
            )
        lines.append(f"fewest sign switches: {len(res.intervals) - 1}")
        for iv in res.intervals:
            label = to_sign_text(iv.sign_index, n) if iv.sign_index >= 0 else "(none works)"
            lines.append(f"  points {iv.start}..{iv.stop - 1}: {label}")
    solved = res.status == 0
    if np.any(solved):
        peak = np.nanmax(np.abs(res.T_a), axis=0)
        lines.append(
            "peak |T_a| per drive: "
            + ", ".join(
                f"{_fmt_float(v)} {u}" for v, u in zip(peak, robot.force_units, strict=True)
            )
        )
        lines.append(f"smallest robustness radius of F_X: {_fmt_float(float(np.nanmin(res.rho)))}")
    if (~solved).any():
        lines.append(f"not solved at {int((~solved).sum())} points")
    if res.perturbation is not None:
        lines.append(
            f"perturbation ±{perturb:.0%} x {samples}: signs held at "
            f"{res.perturbation.fraction_held:.1%} of the points"
        )
    click.echo("\n".join(lines))

    out = Path(output) if output else Path(Path(cycle_file).stem + ".trajectory.h5")
    ang = list(robot.angular)
    deg = np.degrees
    Xf = robot.to_file_units(res.cycle.X)
    Xd = res.cycle.Xd.copy()
    Xdd = res.cycle.Xdd.copy()
    Xd[:, ang] = deg(Xd[:, ang])
    Xdd[:, ang] = deg(Xdd[:, ang])
    file_units = tuple("deg" if a else "m" for a in robot.angular)
    load_units = _units_per_column(robot.load_units)
    units = {
        "t": "1" if cycle.quasi_static else "s",
        "X": _units_per_column(file_units),
        "Xd": _units_per_column(file_units, "/s"),
        "Xdd": _units_per_column(file_units, "/s^2"),
        "F_e": load_units,
        "F_D": load_units,
        "F_X": load_units,
        "T_a": _units_per_column(robot.force_units),
        "status": "1",
        "sign_index": "1",
        "rho": load_units,
        "conditioning": "1",
        "perturbation/F_X": load_units,
        "perturbation/T_a": _units_per_column(robot.force_units),
        "perturbation/held": "1",
    }
    arrays = {
        "t": res.cycle.t,
        "X": Xf,
        "Xd": Xd,
        "Xdd": Xdd,
        "F_e": res.cycle.F_e,
        "F_D": res.F_D,
        "F_X": res.F_X,
        "T_a": res.T_a,
        "status": res.status,
        "sign_index": res.sign_index,
        "rho": res.rho,
        "conditioning": res.conditioning,
    }
    attrs = {
        "robot_name": robot.name,
        "robot_path": str(robot_file),
        "robot_yaml": Path(robot_file).read_text(encoding="utf-8"),
        "cycle_path": str(cycle_file),
        "cycle_text": Path(cycle_file).read_text(encoding="utf-8"),
        "command": command_line(),
        "solver": solver,
        "method": method,
        "objective": objective,
        "sign": to_sign_text(res.intervals[0].sign_index, n) if res.single_sign else "",
        "coordinates": list(robot.coordinates),
        "T_min": res.T_min,
        "T_max": res.T_max,
        "quasi_static": bool(cycle.quasi_static),
        "dynamics": not no_dynamics,
        **area_attrs,
    }
    perturbation = None
    if res.perturbation is not None:
        perturbation = {
            "F_X": res.perturbation.F_X,
            "T_a": res.perturbation.T,
            "held": res.perturbation.held,
        }
    intervals = np.array([[iv.start, iv.stop, iv.sign_index] for iv in res.intervals])
    units.update(
        {
            "areas/grid_pose": _units_per_column(file_units),
            "areas/grid_index": "1",
            "areas/inside": "1",
            "areas/good": "1",
            "areas/on_grid": "1",
        }
    )
    write_trajectory_file(
        out,
        attrs,
        arrays,
        units,
        s.sign_strings(),
        s.objective_values,
        intervals,
        perturbation,
        areas=area_arrays,
    )
    if not quiet:
        click.echo(f"wrote {out}", err=True)
    if csv_file:
        _write_csv(csv_file, robot, arrays, n)
        if not quiet:
            click.echo(f"wrote {csv_file}", err=True)


def _write_csv(path: str, robot, arrays: dict, n: int) -> None:
    """One row per cycle point; column names carry the unit (angles in deg)."""
    import csv

    from rpmap.signs import sign_string

    coords = robot.file_coordinate_names()
    load = [f"{c}[{u}]" for c, u in zip(robot.coordinates, robot.load_units, strict=True)]
    header = [
        "t",
        *coords,
        *(f"F_e_{c}" for c in load),
        *(f"F_D_{c}" for c in load),
        *(f"F_X_{c}" for c in load),
        *(f"T_{k + 1}[{u}]" for k, u in enumerate(robot.force_units)),
        "status",
        "sign",
        "rho",
    ]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for p in range(len(arrays["t"])):
            k = int(arrays["sign_index"][p])
            writer.writerow(
                [
                    repr(float(arrays["t"][p])),
                    *(
                        repr(float(v))
                        for key in ("X", "F_e", "F_D", "F_X", "T_a")
                        for v in arrays[key][p]
                    ),
                    int(arrays["status"][p]),
                    sign_string(k, n) if k >= 0 else "",
                    repr(float(arrays["rho"][p])),
                ]
            )


#: Points outside the area listed one per line; the rest are counted.
MAX_LISTED_POINTS = 20


def _use_map(robot, robot_file: str, cycle, areas_file: str, sign: int | None):
    """Read the map, check it is of this robot, choose the sign vector and area.

    Returns (sign index, output lines, arrays for /areas, root attributes).
    """
    import numpy as np

    from rpmap.forces.map_cycle import (
        check_same_robot,
        choose_area,
        nearest_grid_indices,
        on_grid_mask,
    )
    from rpmap.signs import sign_string as to_sign_text
    from rpmap.storage import read_map

    mf = read_map(areas_file)
    check_same_robot(robot, Path(robot_file).read_text(encoding="utf-8"), mf, cycle.X)
    X_file = robot.to_file_units(cycle.X)
    index = nearest_grid_indices(mf.axes, mf.wraps, X_file)
    flat = np.ravel_multi_index(tuple(index.T), mf.shape)
    on_grid = on_grid_mask(mf.axes, mf.wraps, X_file, index)
    choice = choose_area(mf, flat, sign)
    inside = choice.inside & on_grid
    k, n = choice.sign_index, robot.n
    grid_pose = np.stack([mf.axes[i][1][index[:, i]] for i in range(robot.m)], axis=1)
    P = cycle.n_points
    how = "most cycle points" if sign is None else "most cycle points of the --sign areas"
    area = (
        f"area {choice.area_id} of {int(mf.n_areas[k])} ({how})"
        if choice.area_id
        else "no area of it holds a cycle point"
    )
    lines = [
        f"areas map {areas_file}: sign vector {to_sign_text(k, n)}, {area}: {int(inside.sum())} "
        f"of {P} points inside (each point is mapped to its nearest grid pose)"
    ]
    outside = np.flatnonzero(~inside)
    if outside.size:
        names = ", ".join(robot.file_coordinate_names())
        lines.append(
            f"{outside.size} of {P} cycle points outside the area (QP solved there anyway): "
            f"index, t, pose ({names})"
        )
        for p in outside[:MAX_LISTED_POINTS]:
            pose = ", ".join(f"{v:.6g}" for v in X_file[p])
            why = (
                "off the map's grid"
                if not on_grid[p]
                else ("good in another area" if choice.good[p] else "not good")
            )
            lines.append(f"  {p}  t = {cycle.t[p]:g}  ({pose})  {why}")
        if outside.size > MAX_LISTED_POINTS:
            lines.append(f"  ... {outside.size - MAX_LISTED_POINTS} more")
    else:
        lines.append("every cycle point is inside the area")
    arrays = {
        "inside": inside,
        "good": choice.good,
        "on_grid": on_grid,
        "grid_index": index,
        "grid_pose": grid_pose,
    }
    attrs = {
        "areas_path": str(Path(areas_file).resolve()),
        "areas_sign": to_sign_text(k, n),
        "areas_area_id": int(choice.area_id),
        "areas_chosen_by": choice.chosen_by,
    }
    return k, lines, arrays, attrs
