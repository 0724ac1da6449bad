"""Pieces shared by the CLI commands: loading robots, parsing poses, writing JSON."""

from __future__ import annotations

import csv
import io
import json
import math
import shlex
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import click
import numpy as np

from rpmap.errors import PoseError, RpmapError
from rpmap.inputfile import MAX_CSV_BYTES, read_text_file
from rpmap.limits import MAX_CHUNK_SIZE, MAX_JOBS
from rpmap.robot import Robot, load_robot

#: Most poses one command takes as a list (``--poses FILE.csv``); a grid is the way to more.
MAX_POSES_PER_CALL = 100_000


class FiniteFloat(click.ParamType):
    """A float option refusing NaN (and ±inf unless ``allow_inf``): one line, exit 2."""

    name = "float"

    def __init__(self, allow_inf: bool = False) -> None:
        self.allow_inf = allow_inf

    def convert(self, value, param, ctx) -> float:
        number = click.FLOAT.convert(value, param, ctx)
        if math.isnan(number) or (math.isinf(number) and not self.allow_inf):
            option = param.opts[0] if param is not None and param.opts else "value"
            kind = "a number ('inf' allowed)" if self.allow_inf else "a finite number"
            raise RpmapError(f"{option} {value!r}: must be {kind}")
        return number


#: ``type=`` of every float option; ``FLOAT_OR_INF`` where ``inf`` means "no bound".
FINITE_FLOAT = FiniteFloat()
FLOAT_OR_INF = FiniteFloat(allow_inf=True)

robot_argument = click.argument("robot_file", metavar="ROBOT.yaml", type=click.Path(dir_okay=False))


def runner_options(jobs_help: str, chunk_size_default: str) -> Callable[[Any], Any]:
    """``-j/--jobs``, ``--chunk-size`` and ``--resume`` of a command on the chunk runner (areas,
    capacity, stiffness control): one declaration, the same bounds (:mod:`rpmap.limits`)."""

    def decorate(command: Any) -> Any:
        command = click.option(
            "--resume", is_flag=True, help="Continue the unfinished OUTPUT.partial of a run."
        )(command)
        command = click.option(
            "--chunk-size",
            type=click.IntRange(min=1, max=MAX_CHUNK_SIZE),
            default=None,
            help=f"Poses per work unit [default: {chunk_size_default}, or the unfinished file's "
            "with --resume].",
        )(command)
        return click.option(
            "-j",
            "--jobs",
            type=click.IntRange(min=1, max=MAX_JOBS),
            default=2,
            show_default=True,
            help=jobs_help,
        )(command)

    return decorate


def command_line() -> str:
    """The full command line as typed (stored with every result)."""
    ctx = click.get_current_context(silent=True)
    argv = ctx.meta.get("rpmap.argv") if ctx is not None else None
    return shlex.join(["rpmap", *(sys.argv[1:] if argv is None else argv)])


def open_robot(path: str) -> Robot:
    return load_robot(path)


def _list_items(text: str) -> list[str]:
    return [p.strip() for p in text.replace(" ", ",").split(",") if p.strip()]


def parse_floats(text: str, what: str, counts: tuple[int, ...] | None = None) -> np.ndarray:
    """``"1,2,3"`` (commas or spaces) → finite float array; its length must be one of ``counts``.

    ``what`` names the option in messages (``--load``); PoseError for anything else.
    """
    try:
        values = np.array([float(p) for p in _list_items(text)], dtype=float)
    except ValueError:
        raise PoseError(f"{what} {text!r}: not a list of numbers") from None
    if counts is not None and values.size not in counts:
        want = " or ".join(str(c) for c in counts)
        raise PoseError(f"{what} {text!r}: expected {want} values, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise PoseError(f"{what} {text!r}: values must be finite")
    return values


def parse_pose(robot: Robot, text: str) -> np.ndarray:
    """``"0.1,0.2,45"`` (coordinate order) or ``"x=0.1,y=0.2,psi_deg=45"``, file units → (m,) m/rad."""
    names = robot.file_coordinate_names()
    parts = _list_items(text)
    values: list[float | None] = [None] * robot.m
    try:
        if parts and all("=" in p for p in parts):
            for part in parts:
                key, value = (s.strip() for s in part.split("=", 1))
                if key not in names:
                    raise PoseError(
                        f"--pose {text!r}: unknown coordinate {key!r} (coordinates: {', '.join(names)})"
                    )
                if values[names.index(key)] is not None:
                    raise PoseError(f"--pose {text!r}: coordinate {key!r} given twice")
                values[names.index(key)] = float(value)
        elif len(parts) == robot.m and not any("=" in p for p in parts):
            values = list(parse_floats(text, "--pose"))
        else:
            raise PoseError(
                f"--pose {text!r}: give {robot.m} values ({', '.join(names)}), in m and deg"
            )
    except ValueError:
        raise PoseError(f"--pose {text!r}: not a list of numbers") from None
    missing = [n for n, v in zip(names, values) if v is None]
    if missing:
        raise PoseError(f"--pose {text!r}: missing {', '.join(missing)}")
    pose = np.array(values, dtype=float)
    if not np.all(np.isfinite(pose)):
        raise PoseError(f"--pose {text!r}: values must be finite")
    return robot.from_file_units(pose)


def read_pose_csv(robot: Robot, path: str) -> np.ndarray:
    """A CSV with a header naming the coordinates (file names: ``x, y, psi_deg``) → (P, m) m/rad."""
    names = robot.file_coordinate_names()
    text = read_text_file(path, MAX_CSV_BYTES)
    rows = []
    for row in csv.reader(io.StringIO(text, newline="")):
        rows.append(row)
        if len(rows) > MAX_POSES_PER_CALL + 1:
            raise PoseError(f"{path}: more than {MAX_POSES_PER_CALL} poses; give a grid for more")
    if not rows:
        raise PoseError(
            f"{path}: empty file; the first line must name the coordinates {', '.join(names)}"
        )
    header = [h.strip() for h in rows[0]]
    repeated = sorted({h for h in header if h and header.count(h) > 1})
    if repeated:
        raise PoseError(f"{path}: line 1: column {', '.join(repeated)} given twice")
    missing = [n for n in names if n not in header]
    if missing:
        raise PoseError(
            f"{path}: line 1: the header must name {', '.join(names)}; missing {', '.join(missing)}"
        )
    columns = [header.index(n) for n in names]
    poses = []
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        try:
            poses.append([float(row[c]) for c in columns])
        except (ValueError, IndexError):
            raise PoseError(
                f"{path}: line {line}: expected numbers in columns {', '.join(names)}, got {row}"
            ) from None
    if not poses:
        raise PoseError(f"{path}: no poses after the header")
    values = np.array(poses, dtype=float)
    if not np.all(np.isfinite(values)):
        raise PoseError(f"{path}: poses must be finite numbers")
    return robot.from_file_units(values)


def to_jsonable(value):
    """numpy → plain Python, NaN → None (JSON has no NaN)."""
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    return value


def echo_json(value) -> None:
    click.echo(json.dumps(to_jsonable(value), indent=1))


def output_path(option: str | None, robot_file: str, suffix: str) -> Path:
    """The -o path, or ``<robot stem><suffix>`` in the current directory."""
    return Path(option) if option else Path(Path(robot_file).stem + suffix)


def exit_interrupted(out: str | Path | None) -> NoReturn:
    """After Ctrl-C in a command on the chunk runner writing ``out`` (None: nothing written):
    one line on whether its work file ``OUT.partial`` was kept for ``--resume``; exit status 130."""
    if out is not None:
        from rpmap.io.base import partial_path

        if partial_path(out).exists():
            click.echo(
                f"interrupted: {partial_path(out)} kept; continue with the same command and "
                "--resume",
                err=True,
            )
        else:
            click.echo("interrupted before the work file was started: nothing written", err=True)
    sys.exit(130)

