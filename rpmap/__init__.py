"""rpmap: anti-backlash area maps, drive-force distribution and active stiffness of redundantly
actuated parallel robots (after Florián, "Active stiffness and anti-backlash control of redundant
parallel robots", CTU Prague).

The library is importable without side effects; the ``rpmap`` command is in :mod:`rpmap.cli`.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
