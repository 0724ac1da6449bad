"""``rpmap plot capacity``: the capacity margin map of a capacity file or an areas map."""

from __future__ import annotations

import math

import click

from rpmap.errors import PoseError


def _parse_at(texts: tuple[str, ...]) -> dict[str, float]:
    out: dict[str, float] = {}
    for text in texts:
        name, sep, value = text.partition("=")
        try:
            if not sep:
                raise ValueError
            number = float(value)
            if not math.isfinite(number):
                raise ValueError
            out[name.strip()] = number
        except ValueError:
            raise PoseError(f"--at {text!r}: expected NAME=VALUE, a finite number (file units: m, deg)") from None
    return out


def _sign_index(text: str, strings: tuple[str, ...], n: int) -> int | None:
    """None for "best", else the index of ``text`` (an index or a '+-+-' string)."""
    if text == "best":
        return None
    if text.lstrip("+-") == "" and len(text) == n:
        from rpmap.signs import parse_sign

        return int(parse_sign(text, n))
    try:
        k = int(text)
    except ValueError:
        raise PoseError(
            f"--sign {text!r}: give 'best', an index in [0, {len(strings)}) or a string of "
            f"{n} '+'/'-'"
        ) from None
    if not 0 <= k < len(strings):
        raise PoseError(f"--sign {k}: index out of range [0, {len(strings)})")
    return k


@click.command("capacity")
@click.argument("result_file", metavar="FILE.h5", type=click.Path(dir_okay=False))
@click.option(
    "--sign",
    "sign_text",
    default="best",
    show_default=True,
    help="'best' (largest margin per pose, with the best sign vector beside it), a "
    "sign index, or a '+-+-' string.",
)
@click.option(
    "--at",
    "at_texts",
    multiple=True,
    metavar="NAME=VALUE",
    help="Fix a grid axis at the nearest value (file units: m, deg); axes beyond two "
    "free ones are fixed at their middle value. Repeatable.",
)
@click.option(
    "-o",
    "--output",
    default="capacity.png",
    show_default=True,
    help="Figure file (.png, .svg, .pdf).",
)
def capacity(result_file: str, sign_text: str, at_texts: tuple[str, ...], output: str) -> None:
    """Draw the capacity margin over the grid, with its zero contour.

    FILE.h5 is an ``rpmap capacity`` file or an ``rpmap areas --capacity`` map. Blue: the
    required loads are producible with reserve (the margin, N / N·m / weighted); red: they are
    not; blank: not evaluated (unreachable or singular poses).
    """
    from rpmap.io.capacity import read_capacity
    from rpmap.outputfile import check_outputs
    from rpmap.plotting import fixed_signs_note, save_figure
    from rpmap.plotting.capacity import draw_capacity_map, slice_grid

    check_outputs({"FILE.h5": result_file}, {"-o": output})
    cf = read_capacity(result_file)
    k = _sign_index(sign_text, cf.sign_strings, cf.n)
    free, index, notes = slice_grid(cf.axes, _parse_at(at_texts))
    free_axes = [cf.axes[i] for i in free]
    load = cf.load
    load_note = ""
    if load.get("F") is not None and any(load["F"]):
        load_note = f", F = [{', '.join(f'{v:g}' for v in load['F'])}]"
    where = f" ({', '.join(notes)})" if notes else ""
    robot = cf.attrs.get("robot_name", "") + fixed_signs_note(cf.attrs)
    if k is None:
        values = cf.best_margin[index]
        title = f"{robot}: best capacity margin{load_note}{where}"
        fig = draw_capacity_map(
            free_axes,
            values,
            title,
            cf.unit,
            best_sign=cf.best_sign[index],
            sign_strings=cf.sign_strings,
        )
    else:
        values = cf.margin(k)[index]
        title = f"{robot}: capacity margin of s = {cf.sign_strings[k]}{load_note}{where}"
        fig = draw_capacity_map(free_axes, values, title, cf.unit)
    path = save_figure(fig, output)
    click.echo(f"wrote {path}")
