"""The ``rpmap`` command: thin click wrappers around the library.

Every :class:`rpmap.errors.RpmapError` becomes one line on stderr and exit status 2, here and only
here; sub-commands are imported lazily so that ``rpmap --help`` stays fast.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import sys

import click

from rpmap import __version__
from rpmap.errors import RpmapError

# The objects die with the process: skip the interpreter's last garbage collections, which cost
# ~0.1 s of every command that ran a compiled kernel (numba's type registries are large).
atexit.register(gc.freeze)

# (module, attribute) of every top-level sub-command, in help order.
COMMANDS: list[tuple[str, str]] = [
    ("rpmap.cli.robot", "robot"),
    ("rpmap.cli.kinematics", "kinematics"),
    ("rpmap.cli.plot", "plot"),
    ("rpmap.cli.areas", "areas"),
    ("rpmap.cli.areas", "export"),
    ("rpmap.cli.areas", "compare"),
    ("rpmap.cli.stiffness", "stiffness"),
    ("rpmap.cli.capacity", "capacity"),
    ("rpmap.cli.trajectory", "trajectory"),
]


class LazyGroup(click.Group):
    """A group whose sub-commands are imported only when asked for."""

    def __init__(self, *args, commands_spec: list[tuple[str, str]], **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._spec = {attr.replace("_", "-"): (mod, attr) for mod, attr in commands_spec}

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(self._spec)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self._spec:
            return None
        module, attr = self._spec[cmd_name]
        return getattr(importlib.import_module(module), attr)


class RpmapGroup(LazyGroup):
    """The root group: turns RpmapError into one line and exit status 2."""

    def make_context(self, info_name, args, parent=None, **extra):
        argv = list(args)
        ctx = super().make_context(info_name, args, parent=parent, **extra)
        # the command line as typed, stored with every result (sys.argv is wrong under CliRunner)
        ctx.meta["rpmap.argv"] = argv
        return ctx

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RpmapError as e:
            click.echo(f"rpmap: error: {e}", err=True)
            sys.exit(2)


@click.group(
    cls=RpmapGroup, commands_spec=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]}
)
@click.version_option(__version__, prog_name="rpmap")
def main() -> None:
    """Anti-backlash maps, drive forces and active stiffness of redundant parallel robots."""
