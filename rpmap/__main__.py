"""``python -m rpmap`` is the ``rpmap`` command."""

import signal

# Ctrl-C while Python is still importing ends the process as SIGINT does (shell status 130), not
# with a KeyboardInterrupt traceback; rpmap.cli takes over the signal once the command starts.
signal.signal(signal.SIGINT, signal.SIG_DFL)

from rpmap.cli import main  # noqa: E402

main()
