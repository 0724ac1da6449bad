"""``rpmap stiffness``: evaluate K_Xa/K_Xp, solve the stiffness control tasks, estimate K_S."""

from __future__ import annotations

import click
import numpy as np

from rpmap.cli.common import (
    command_line,
    echo_json,
    open_robot,
    parse_pose,
    read_pose_csv,
    robot_argument,
)
from rpmap.errors import PoseError, RpmapError


def _floats(text: str, what: str, count: int | None = None) -> np.ndarray:
    parts = [p for p in text.replace(" ", ",").split(",") if p.strip()]
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise PoseError(f"{what} {text!r}: not a list of numbers") from None
    if count is not None and values.size != count:
        raise PoseError(f"{what} {text!r}: expected {count} values, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise PoseError(f"{what} {text!r}: values must be finite")
    return values


def _gear_ratio(robot, text: str | None) -> np.ndarray | None:
    """--gear-ratio I or I1,…,In; default: the robot file's gear_ratio (None when all are 1)."""
    if text is not None:
        g = _floats(text, "--gear-ratio")
        if g.size not in (1, robot.n):
            raise PoseError(f"--gear-ratio {text!r}: give 1 or {robot.n} ratios")
        return np.broadcast_to(g, (robot.n,)).copy()
    g = robot.gear_ratio
    return None if np.all(g == 1.0) else g


def _trajectory_points(robot, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Poses (P, m) in m/rad and drive forces T_a (P, n) of a trajectory result of this robot;
    points where no force was found are left out."""
    from rpmap.errors import ResultFileError
    from rpmap.storage_trajectory import read_trajectory_file

    tf = read_trajectory_file(path)
    T_a, X = tf.arrays["T_a"], tf.arrays["X"]
    if tf.coordinates != robot.coordinates or T_a.shape[1] != robot.n:
        raise ResultFileError(
            f"{path}: a trajectory of another robot ({tf.attrs.get('robot_name')})"
        )
    solved = np.all(np.isfinite(T_a), axis=1)
    if not solved.any():
        raise ResultFileError(f"{path}: no point of the trajectory has drive forces")
    return robot.from_file_units(X[solved]), T_a[solved]


def _poses(robot, pose_texts, poses_file, grids, circle):
    """(poses (P, m) m/rad, grid dict or None, circle angles or None) from the pose options."""
    given = sum([bool(pose_texts), poses_file is not None, circle is not None])
    if given > 1:
        raise PoseError(
            "give at most one of --pose, --poses, --circle (default: the workspace grid)"
        )
    if pose_texts:
        return np.stack([parse_pose(robot, t) for t in pose_texts]), None, None
    if poses_file is not None:
        return read_pose_csv(robot, poses_file), None, None
    if circle is not None:
        if robot.coordinates[:2] != ("x", "y") or robot.m != 2:
            raise PoseError("--circle needs a point2d robot (coordinates x, y)")
        cx, cy, radius, count = _floats(circle, "--circle", 4)
        if radius <= 0 or count < 1 or count != int(count):
            raise PoseError(f"--circle {circle!r}: need R > 0 and an integer N >= 1")
        angle = 2 * np.pi * np.arange(int(count)) / int(count)
        return (
            np.column_stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)]),
            None,
            angle,
        )
    from rpmap.grid import build_axes

    axes = build_axes(robot.coordinates, robot.angular, robot.workspace, grids)
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    poses = np.stack([g.reshape(-1) for g in mesh], axis=1)
    grid = {
        a.name: (np.degrees(a.values) if a.angular else a.values, "deg" if a.angular else "m")
        for a in axes
    }
    return poses, grid, None


pose_options = [
    click.option(
        "--pose",
        "pose_texts",
        multiple=True,
        metavar="V1,V2,…",
        help="A pose in file units (m, deg), coordinate order or name=value; repeatable.",
    ),
    click.option(
        "--poses",
        "poses_file",
        type=click.Path(dir_okay=False),
        metavar="FILE.csv",
        help="Poses from a CSV whose header names the coordinates (x, y, psi_deg …).",
    ),
    click.option(
        "--grid",
        "grids",
        multiple=True,
        metavar="NAME=LO:HI:NUM",
        help="Override one workspace grid axis (deg for angles); repeatable.",
    ),
    click.option(
        "--circle",
        metavar="CX,CY,R,N",
        help="N poses on a circle (m) of a point2d robot, counter-clockwise from +x.",
    ),
]


def _with_pose_options(f):
    for option in reversed(pose_options):
        f = option(f)
    return f


@click.group()
def stiffness() -> None:
    """Active and passive workspace stiffness (thesis 4.1, 5.1).

    F_e is the load the environment exerts on the platform (N, N·m), J⁺ᵀ T = F_e; K_X = ∂F_e/∂X,
    so a restoring robot has a positive definite K_X. Drive forces T are N or N·m; with gears
    (--gear-ratio, or the robot file's gear_ratio) T, T_max and k_phi are motor quantities.
    """


@stiffness.command("eval")
@robot_argument
@_with_pose_options
@click.option(
    "--forces",
    "forces_text",
    default=None,
    metavar="T1,…,Tn",
    help="Drive forces/torques T (N, N·m), held constant.",
)
@click.option(
    "--trajectory",
    "trajectory_file",
    default=None,
    metavar="RESULT.h5",
    type=click.Path(dir_okay=False),
    help="Instead of poses and --forces: every point of an rpmap trajectory result, with its T_a.",
)
@click.option(
    "--gear-ratio",
    "gear_text",
    metavar="I | I1,…,In",
    help="Gear ratio per drive (motor turns per output turn); default: the robot file's.",
)
@click.option(
    "--direction",
    "direction_texts",
    multiple=True,
    metavar="D1,…,Dm",
    help="Also K_S = dᵀK_X d/dᵀd along this direction; repeatable.",
)
@click.option(
    "--directions",
    "n_directions",
    type=click.IntRange(min=1),
    default=None,
    help="Also K_S along N directions spread over the circle/sphere (min and max shown).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON (a list, one object per pose).")
def eval_(
    robot_file,
    pose_texts,
    poses_file,
    grids,
    circle,
    forces_text,
    trajectory_file,
    gear_text,
    direction_texts,
    n_directions,
    as_json,
) -> None:
    """K_Xa (4.1.7a), K_Xp (4.1.8), K_X, eigenvalues and K_S at poses for given drive forces
    (or along a trajectory result, with the drive forces found there)."""
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.stiffness import directional_stiffness, evaluate_stiffness, sample_directions

    robot = open_robot(robot_file)
    if (forces_text is None) == (trajectory_file is None):
        raise PoseError("give exactly one of --forces and --trajectory")
    if trajectory_file is not None:
        poses, T = _trajectory_points(robot, trajectory_file)
    else:
        poses, _, _ = _poses(robot, pose_texts, poses_file, grids, circle)
        T = _floats(forces_text, "--forces", robot.n)
    gear = _gear_ratio(robot, gear_text)
    kin = evaluate_kinematics(robot, poses)
    J = kin.jacobian if gear is None else kin.jacobian * gear[None, :, None]
    res = evaluate_stiffness(kin.jacobian, kin.hessian, T, robot.k_phi, gear_ratio=gear)
    F_e = np.einsum("pkm,pk->pm", J, np.broadcast_to(T, (len(poses), robot.n)))
    dirs = [_floats(t, "--direction", robot.m) for t in direction_texts]
    sampled = sample_directions(robot.m, n_directions) if n_directions else None
    records = []
    for p in range(len(poses)):
        rec = {
            "pose": robot.to_file_units(poses[p]),
            "coordinates": list(robot.file_coordinate_names()),
            "reachable": bool(kin.reachable[p]),
            "F_e": F_e[p],
            "K_Xa": res.K_Xa[p],
            "K_Xp": res.K_Xp[p],
            "K_X": res.K_X[p],
            "eigenvalues": res.eigenvalues()[p],
            "positive_definite": bool(res.positive_definite()[p]),
        }
        if dirs:
            rec["K_S"] = directional_stiffness(res.K_X[p], np.array(dirs))[0]
        if sampled is not None:
            ks = directional_stiffness(res.K_X[p], sampled)[0]
            rec["K_S_sampled"] = {"directions": sampled, "K_S": ks}
        records.append(rec)
    if as_json:
        echo_json(records)
        return
    with np.printoptions(precision=6, linewidth=120):
        for rec in records:
            pairs = zip(rec["coordinates"], rec["pose"], strict=True)
            click.echo("pose " + ", ".join(f"{n}={v:g}" for n, v in pairs))
            if not rec["reachable"]:
                click.echo("  unreachable")
                continue
            click.echo(f"  F_e = J+^T T: {rec['F_e']}")
            for key in ("K_Xa", "K_Xp", "K_X"):
                click.echo(f"  {key}:\n  " + str(rec[key]).replace("\n", "\n  "))
            click.echo(
                f"  eigenvalues of K_X: {rec['eigenvalues']}  positive definite: "
                f"{rec['positive_definite']}"
            )
            if "K_S" in rec:
                click.echo(f"  K_S along the given directions: {rec['K_S']}")
            if "K_S_sampled" in rec:
                ks = rec["K_S_sampled"]["K_S"]
                click.echo(
                    f"  K_S over {ks.size} directions: min {ks.min():.6g}, max {ks.max():.6g}"
                )


def _summary_lines(result, robot, report_gear_scale: float | None) -> list[str]:
    ok = result.solved
    counts = ", ".join(f"{k} {v}" for k, v in result.status_counts().items() if v)
    lines = [
        f"task {result.task} (conditions on {result.condition_on} stiffness), "
        f"{result.n_equations} equality rows, n = {robot.n}: {counts}",
        f"  T chosen by: {result.criterion}",
    ]
    if not np.any(ok):
        return lines
    ka, kp = result.K_Xa[ok, 0, 0], result.K_Xp[ok, 0, 0]

    def stats(name, v):
        return (
            f"  {name}: mean {np.mean(v):.4g}, mean |.| {np.mean(np.abs(v)):.4g}, median "
            f"{np.median(v):.4g}, min {np.min(v):.4g}, max {np.max(v):.4g}"
        )

    lines += [
        stats("k_a11 [N/m]", ka),
        stats("k_p11 [N/m]", kp),
        stats("objective", result.objective[ok]),
        f"  K_X positive definite at {int(np.sum(result.positive_definite()))} of "
        f"{int(np.sum(ok))} solved poses",
    ]
    if report_gear_scale:
        i = report_gear_scale
        lines.append(
            f"  with {i:g}:1 gears and the same T (5.1.6): mean k_a11 {i * np.mean(ka):.4g}, "
            f"mean k_p11 {i * i * np.mean(kp):.4g}"
        )
    return lines


def _load_config(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    """--config FILE.yaml: option values (keys = option names with _ for -) as defaults."""
    if value is None:
        return None
    import yaml

    try:
        with open(value, encoding="utf-8") as f:
            data = yaml.safe_load(f) or {}
    except OSError as e:
        raise click.BadParameter(f"{value}: cannot be read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise click.BadParameter(f"{value}: not YAML: {e}") from None
    if not isinstance(data, dict):
        raise click.BadParameter(f"{value}: must be a mapping of option names to values")
    known = {p.name: p for p in ctx.command.params if isinstance(p, click.Option)}
    aliases = {
        opt.lstrip("-").replace("-", "_").lower(): name
        for name, p in known.items()
        for opt in p.opts
    }
    defaults = {}
    for key, v in data.items():
        name = aliases.get(str(key).replace("-", "_").lower())
        if name is None or name == "config":
            raise click.BadParameter(
                f"{value}: unknown key {key!r}; keys are option names such as task, circle, load"
            )
        if known[name].multiple and not isinstance(v, list):
            v = [v]
        defaults[name] = [str(x) for x in v] if isinstance(v, list) else v
    ctx.default_map = {**(ctx.default_map or {}), **defaults}
    return value


@stiffness.command("control")
@robot_argument
@click.option(
    "--config",
    type=click.Path(dir_okay=False),
    is_eager=True,
    expose_value=False,
    callback=_load_config,
    help="YAML file of option values (keys: option names); the command line overrides.",
)
@click.option(
    "--task",
    type=click.Choice(
        ["isotropic", "isotropic-k", "max-isotropic", "max-k11", "max-directional", "assign"]
    ),
    required=True,
    help="The control task (thesis 4.1.2.1–4.1.2.5; max-k11: max k_11 without isotropy).",
)
@_with_pose_options
@click.option(
    "--load",
    "load_text",
    metavar="F1,…,Fm",
    help="Required load F_e on the platform (N, N·m), the same at every pose.",
)
@click.option(
    "--circle-load",
    type=float,
    default=None,
    metavar="MAG",
    help="With --circle: F_e = MAG × the outward normal of the circle at each pose (N).",
)
@click.option(
    "--direction",
    "direction_text",
    metavar="D1,…,Dm",
    help="max-directional: direction of K_S (the same at every pose).",
)
@click.option(
    "--normal-to-circle",
    is_flag=True,
    help="max-directional with --circle: maximise K_S along the circle's normal.",
)
@click.option(
    "--k", "k_value", type=float, default=None, help="isotropic-k: prescribed k_11 (N/m)."
)
@click.option(
    "--target",
    "target_text",
    metavar="K11,K12,…,Kmm",
    help="assign: the upper triangle of K_X row by row (m(m+1)/2 values).",
)
@click.option(
    "--condition-on",
    type=click.Choice(["total", "active"]),
    default="total",
    show_default=True,
    help="Impose the conditions/objective on K_X = K_Xa + K_Xp, or on K_Xa alone.",
)
@click.option(
    "--T-max",
    "tmax_text",
    metavar="T | T1,…,Tn",
    help="Override the robot file's T_max (N, N·m; motor side with gears).",
)
@click.option(
    "--no-T-max",
    "no_tmax",
    is_flag=True,
    help="Equality tasks: ignore T_max (report the unbounded solution).",
)
@click.option("--k-phi", "kphi_text", metavar="K | K1,…,Kn", help="Override the drive stiffnesses.")
@click.option(
    "--gear-ratio",
    "gear_text",
    metavar="I | I1,…,In",
    help="Gear ratio per drive; default: the robot file's gear_ratio.",
)
@click.option(
    "--report-gear-scale",
    type=float,
    default=None,
    metavar="I",
    help="Also print the means scaled as the thesis does for I:1 gears (same T: ×I, ×I²).",
)
@click.option(
    "--directions",
    "n_directions",
    type=click.IntRange(min=1),
    default=None,
    help="Store K_S of each resulting K_X along N sampled directions.",
)
@click.option(
    "--sweep",
    "n_sweep",
    type=click.IntRange(min=1),
    default=None,
    help="max-directional: also maximise K_S along each of N sampled directions.",
)
@click.option(
    "--singular-threshold",
    type=float,
    default=None,
    help="Poses with σ_min/σ_max(J⁺) below this are singular (default 1e-6).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False),
    default=None,
    help="Write an HDF5 result file (format rpmap-stiffness).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def control(
    robot_file,
    task,
    pose_texts,
    poses_file,
    grids,
    circle,
    load_text,
    circle_load,
    direction_text,
    normal_to_circle,
    k_value,
    target_text,
    condition_on,
    tmax_text,
    no_tmax,
    kphi_text,
    gear_text,
    report_gear_scale,
    n_directions,
    n_sweep,
    singular_threshold,
    output,
    as_json,
) -> None:
    """Solve a stiffness control task at every pose (default: the robot's workspace grid).

    Every pose gets a status (solved, infeasible within T_max, singular, unreachable, failed),
    the drive forces T and the resulting K_Xa, K_Xp. Tasks refuse robots with too few drives.
    """
    from rpmap.kinematics import evaluate_kinematics
    from rpmap.stiffness import (
        STATUS_NAMES,
        directional_stiffness,
        sample_directions,
        solve_stiffness_task,
        sweep_max_directional,
    )
    from rpmap.stiffness.tasks import DEFAULT_SINGULAR_THRESHOLD, check_drive_count

    robot = open_robot(robot_file)
    check_drive_count(task, robot.n, robot.m)
    poses, grid, angle = _poses(robot, pose_texts, poses_file, grids, circle)
    P, m, n = len(poses), robot.m, robot.n
    if (load_text is None) == (circle_load is None):
        raise PoseError("give exactly one of --load and --circle-load")
    if circle_load is not None:
        if angle is None:
            raise PoseError("--circle-load needs --circle")
        F_e = circle_load * np.column_stack([np.cos(angle), np.sin(angle)])
    else:
        F_e = np.broadcast_to(_floats(load_text, "--load", m), (P, m)).copy()
    direction = None
    if task == "max-directional":
        if normal_to_circle == (direction_text is not None):
            raise PoseError(
                "max-directional: give exactly one of --direction and --normal-to-circle"
            )
        if normal_to_circle:
            if angle is None:
                raise PoseError("--normal-to-circle needs --circle")
            direction = np.column_stack([np.cos(angle), np.sin(angle)])
        else:
            direction = np.broadcast_to(_floats(direction_text, "--direction", m), (P, m)).copy()
    elif direction_text is not None or normal_to_circle:
        raise PoseError(f"--direction/--normal-to-circle belong to max-directional, not {task}")
    K_target = None
    if task == "assign":
        if target_text is None:
            raise PoseError("assign needs --target K11,K12,…,Kmm (upper triangle, row by row)")
        upper = _floats(target_text, "--target", m * (m + 1) // 2)
        K_target = np.zeros((m, m))
        K_target[np.triu_indices(m)] = upper
        K_target = K_target + np.triu(K_target, 1).T
    if task == "isotropic-k" and k_value is None:
        raise PoseError("isotropic-k needs --k")
    T_max = (
        robot.T_max
        if tmax_text is None
        else np.broadcast_to(_floats(tmax_text, "--T-max"), (n,)).copy()
    )
    if no_tmax:
        if task.startswith("max-"):
            raise RpmapError(f"--no-T-max: task {task} is an LP over the T_max box; it needs T_max")
        T_max = np.full(n, np.inf)
    k_phi = (
        robot.k_phi
        if kphi_text is None
        else np.broadcast_to(_floats(kphi_text, "--k-phi"), (n,)).copy()
    )
    gear = _gear_ratio(robot, gear_text)
    threshold = DEFAULT_SINGULAR_THRESHOLD if singular_threshold is None else singular_threshold

    kin = evaluate_kinematics(robot, poses)
    result = solve_stiffness_task(
        task,
        kin.jacobian,
        kin.hessian,
        F_e,
        k_phi=k_phi,
        T_max=T_max,
        k=k_value,
        K_target=K_target,
        direction=direction,
        gear_ratio=gear,
        singular_threshold=threshold,
        condition_on=condition_on,
    )
    datasets = {
        "result/status": result.status,
        "result/T": result.T,
        "result/F_e": F_e,
        "result/K_Xa": result.K_Xa,
        "result/K_Xp": result.K_Xp,
        "result/K_X": result.K_X,
        "result/eigenvalues": result.eigenvalues(),
        "result/positive_definite": result.positive_definite(),
        "result/objective": result.objective,
    }
    if result.direction is not None:
        datasets["result/direction"] = result.direction
    if n_directions:
        d = sample_directions(m, n_directions)
        datasets["directional/directions"] = d
        datasets["directional/K_S"] = directional_stiffness(result.K_X, d)
        if n_sweep:
            raise PoseError("give --directions or --sweep, not both (they share /directional)")
    if n_sweep:
        if task != "max-directional":
            raise PoseError("--sweep belongs to max-directional")
        d = sample_directions(m, n_sweep)
        datasets["directional/directions"] = d
        datasets["directional/sweep"] = sweep_max_directional(
            kin.jacobian,
            kin.hessian,
            F_e,
            d,
            T_max=T_max,
            k_phi=k_phi,
            gear_ratio=gear,
            singular_threshold=threshold,
            condition_on=condition_on,
        )
    lines = _summary_lines(result, robot, report_gear_scale)
    if output:
        from rpmap.storage_stiffness import write_stiffness_file

        attrs = {
            "command": command_line(),
            "robot_name": robot.name,
            "robot_path": str(robot_file),
            "robot_yaml": robot.text,
            "task": task,
            "condition_on": condition_on,
            "criterion": result.criterion,
            "n": n,
            "m": m,
            "n_equations": result.n_equations,
            "coordinates": list(robot.coordinates),
            "coordinate_units": list(robot.coordinate_units),
            "F_e_unit": list(robot.load_units),
            "T_max": T_max,
            "k_phi": k_phi,
            "gear_ratio": np.ones(n) if gear is None else gear,
            "singular_threshold": threshold,
            "status_names": list(STATUS_NAMES),
            "circle": None if circle is None else _floats(circle, "--circle", 4),
            "k": k_value,
            "K_target": K_target,
            "summary": "\n".join(lines),
        }
        write_stiffness_file(
            output,
            attrs,
            robot.to_file_units(poses),
            datasets,
            grid=grid,
            coordinate_file_names=robot.file_coordinate_names(),
        )
        lines.append(f"  written: {output}")
    if as_json:
        ok = result.solved
        echo_json(
            {
                "task": task,
                "condition_on": condition_on,
                "n_equations": result.n_equations,
                "criterion": result.criterion,
                "status_counts": result.status_counts(),
                "mean_k_a11": float(np.mean(result.K_Xa[ok, 0, 0])) if ok.any() else None,
                "mean_abs_k_a11": float(np.mean(np.abs(result.K_Xa[ok, 0, 0])))
                if ok.any()
                else None,
                "mean_k_p11": float(np.mean(result.K_Xp[ok, 0, 0])) if ok.any() else None,
                "positive_definite": int(np.sum(result.positive_definite())),
                "output": output,
            }
        )
        return
    for line in lines:
        click.echo(line)


@stiffness.command("estimate")
@click.argument("csv_file", metavar="READINGS.csv", type=click.Path(dir_okay=False))
@click.option(
    "--robot",
    "robot_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="Take the coordinate names from this robot file (default: x, y).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def estimate(csv_file, robot_file, as_json) -> None:
    """Directional stiffness from loads measured at two nearby poses (5.1.1) and its error (5.1.2).

    READINGS.csv: one row per reading; columns ``pose`` (a label, exactly two distinct; the first
    is pose A), the coordinates (``x``, ``y`` in m; angles as ``<name>_deg``) and the measured
    loads ``F_<coordinate>`` (N, N·m; a missing F_ column = not measured, allowed where the pose
    does not change). K_Sm = ΔFᵀΔX/ΔXᵀΔX, S_Ks = 2/ΔXᵀΔX · Σ|ΔX_i| S_Fi with S_Fi the mean of
    the two poses' sample standard deviations.
    """
    from rpmap.stiffness import read_force_measurements

    if robot_file:
        robot = open_robot(robot_file)
        est = read_force_measurements(csv_file, robot.coordinates, robot.angular)
    else:
        est = read_force_measurements(csv_file)
    if as_json:
        echo_json({k: getattr(est, k) for k in est.__dataclass_fields__})
        return
    with np.printoptions(precision=6):
        click.echo(
            f"poses {est.labels[0]} ({est.count_a} readings) -> {est.labels[1]} "
            f"({est.count_b} readings), coordinates {', '.join(est.coordinates)}"
        )
        click.echo(f"  delta X [m, rad]: {est.delta_X}")
        click.echo(f"  mean F at {est.labels[0]}: {est.mean_F_a}  sample std: {est.std_F_a}")
        click.echo(f"  mean F at {est.labels[1]}: {est.mean_F_b}  sample std: {est.std_F_b}")
        click.echo(f"  delta F: {est.delta_F}  S_F: {est.S_F}")
        click.echo(f"  K_Sm = {est.K_Sm:.6g} N/m (5.1.1), S_Ks = {est.S_Ks:.6g} N/m (5.1.2)")
