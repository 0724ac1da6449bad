"""The ``rpmap`` command: ``python -m rpmap`` and the console script (entry point
``rpmap.__main__:main``).

This module is small on purpose and imports nothing heavy: importing it installs the handling of
Ctrl-C (SIGINT) *before* the command line interface and its libraries (click, numpy, h5py,
numba, …) are imported, which takes a few hundred milliseconds. An interrupt during those imports
prints one line, ``rpmap: interrupted``, and ends with exit status 130 — never a traceback. Once
a command starts, :class:`rpmap.cli.RpmapGroup` takes the signal over (the command cleans up,
e.g. keeps the work file of a map for ``--resume``, and exits 130) and hands it back when it
ends. Only the interpreter's own start-up, before this module runs, is outside rpmap's reach.
"""

import os
import signal

#: Exit status of a command ended by Ctrl-C (128 + SIGINT, as a shell reports it).
INTERRUPTED = 130


def _interrupted(signum: int, frame: object) -> None:
    """SIGINT outside a command: one line and exit status 130 at once (nothing to clean up)."""
    try:
        os.write(2, b"rpmap: interrupted\n")
    finally:
        os._exit(INTERRUPTED)


signal.signal(signal.SIGINT, _interrupted)


def main() -> None:
    """Run the ``rpmap`` command line (``sys.argv``)."""
    try:
        from rpmap.cli import main as cli
    except KeyboardInterrupt:  # raised by a handler another library installed while importing
        _interrupted(signal.SIGINT, None)
    try:
        cli()
    except KeyboardInterrupt:  # an interrupt click reports as "Aborted!" is reported here
        _interrupted(signal.SIGINT, None)


if __name__ == "__main__":
    main()
