"""``python -m rpmap`` is the ``rpmap`` command."""

from rpmap.cli import main

main()
