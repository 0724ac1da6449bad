"""The ``rpmap`` command: thin click wrappers around the library.

Every :class:`rpmap.errors.RpmapError` becomes one line on stderr and exit status 2, here and only
here, and an interrupt (Ctrl-C) exit status 130; sub-commands are imported lazily so that
``rpmap --help`` stays fast.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import logging
import signal
import sys

import click

from rpmap._version import __version__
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
    ("rpmap.cli.maps", "export"),
    ("rpmap.cli.maps", "compare"),
    ("rpmap.cli.stiffness", "stiffness"),
    ("rpmap.cli.capacity", "capacity"),
    ("rpmap.cli.trajectory", "trajectory"),
    ("rpmap.cli.simulate", "simulate"),
    ("rpmap.cli.warmup", "warmup"),
    ("rpmap.cli.design", "design"),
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


#: Click's "no arguments: show the help" (a UsageError since click 8.2): shown as click shows it.
_HELP_ERRORS = tuple(
    e for e in (getattr(click.exceptions, "NoArgsIsHelpError", None),) if e is not None
)


def _usage_line(error: click.UsageError) -> str:
    """A usage error (a bad option value, an unknown option, a missing argument) as one line."""
    where = error.ctx.command_path if error.ctx is not None else "rpmap"
    return f"{' '.join(error.format_message().split())} (see {where} --help)"


class RpmapGroup(LazyGroup):
    """The root group: turns RpmapError and click's usage errors into one line and exit status
    2."""

    def make_context(self, info_name, args, parent=None, **extra):
        argv = list(args)
        interrupted: list[int] = []

        def on_interrupt(signum, frame):
            interrupted.append(signum)
            raise KeyboardInterrupt

        # An interrupt is never swallowed: even where a KeyboardInterrupt is lost (a library's
        # "exception ignored" in a destructor or a worker thread), the command ends with 130.
        previous = signal.signal(signal.SIGINT, on_interrupt)
        # a file-size limit (ulimit -f) makes a write fail with EFBIG (one line), not kill rpmap
        previous_xfsz = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

        def restore() -> None:
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGXFSZ, previous_xfsz)

        try:
            ctx = super().make_context(info_name, args, parent=parent, **extra)
        except KeyboardInterrupt:  # while the options are parsed: not click's "Aborted!", 1
            restore()
            click.echo("rpmap: interrupted", err=True)
            sys.exit(130)
        except click.UsageError as e:
            restore()
            if isinstance(e, _HELP_ERRORS):
                raise
            click.echo(f"rpmap: error: {_usage_line(e)}", err=True)
            sys.exit(2)
        except BaseException:
            restore()
            raise
        ctx.call_on_close(restore)
        ctx.meta["rpmap.interrupted"] = interrupted
        # the command line as typed, stored with every result (sys.argv is wrong under CliRunner)
        ctx.meta["rpmap.argv"] = argv
        return ctx

    def invoke(self, ctx: click.Context):
        try:
            result = super().invoke(ctx)
        except RpmapError as e:
            click.echo(f"rpmap: error: {e}", err=True)
            sys.exit(2)
        except click.UsageError as e:  # of a sub-command (its options are read here)
            if isinstance(e, _HELP_ERRORS):
                raise
            click.echo(f"rpmap: error: {_usage_line(e)}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("rpmap: interrupted", err=True)
            sys.exit(130)
        if ctx.meta.get("rpmap.interrupted"):
            click.echo("rpmap: interrupted", err=True)
            sys.exit(130)
        return result


@click.group(
    cls=RpmapGroup,
    commands_spec=COMMANDS,
    context_settings={"help_option_names": ["-h", "--help"], "auto_envvar_prefix": "RPMAP"},
)
@click.version_option(__version__, prog_name="rpmap")
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="Log to stderr: -v what is done (engine, chunks, resume, files), -vv debugging detail.",
)
def main(verbose: int) -> None:
    """Anti-backlash maps, drive forces and active stiffness of redundant parallel robots.

    Every option also takes its default from the environment: RPMAP_<COMMAND>_<OPTION>, e.g.
    RPMAP_AREAS_JOBS=1 (sub-groups add their name: RPMAP_STIFFNESS_EVAL_JSON=1).
    """
    if verbose:
        level = logging.INFO if verbose == 1 else logging.DEBUG
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("rpmap: %(levelname)s %(name)s: %(message)s"))
        root = logging.getLogger("rpmap")
        root.addHandler(handler)
        root.setLevel(level)

        def reset() -> None:  # in-process callers (tests, CliRunner) get the logger back as it was
            root.removeHandler(handler)
            root.setLevel(logging.NOTSET)

        click.get_current_context().call_on_close(reset)
