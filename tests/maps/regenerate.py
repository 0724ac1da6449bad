"""Write the stored regression maps under tests/maps/ (for deliberate changes only).

Run from anywhere::

    python -m tests.maps.regenerate            # all maps
    python -m tests.maps.regenerate crosshead  # only the maps whose name contains "crosshead"

Each map is made by ``rpmap areas`` (through click's CliRunner, in the repository root so the
stored ``robot_path`` and ``command`` attributes hold relative paths) with the options of
:data:`MAPS`; ``tests/test_regression_maps.py`` recomputes every map with the same options and
compares it with the stored file. Regenerate only when an answer is meant to change (a robot
file, the grid, an engine's tolerance), and say why in the commit.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MAPS_DIR = Path(__file__).resolve().parent

#: name -> ``rpmap areas`` arguments without the output (``-o``): robot file (relative to the
#: repository root), coarse ``--grid`` overrides that keep each file small (<= ~200 kB) and
#: keep the degenerate symmetric poses on the grid, and the engine.
MAPS: dict[str, list[str]] = {
    "planar_3rr": ["robots/planar_3rr.yaml"],
    "planar_3rr_masses": ["robots/planar_3rr_masses.yaml"],  # planar_3rr's geometry, with masses
    "planar_4rr": ["robots/planar_4rr.yaml"],  # 36 x 36, the centre (0.25, 0.25) on the grid
    "planar_3rr_of_4rr": ["robots/planar_3rr_of_4rr.yaml"],
    "sliding_star": [
        "robots/sliding_star.yaml",
        "--grid",
        "x=-0.1:0.1:11",
        "--grid",
        "y=-0.1:0.1:11",
        "--grid",
        "psi=-30:30:7",
    ],
    "sliding_delta": [
        "robots/sliding_delta.yaml",
        "--grid",
        "x=-0.1:0.1:11",
        "--grid",
        "y=-0.1:0.1:11",
        "--grid",
        "psi=-20:20:9",
    ],
    "crosshead": [  # psi in 20 deg steps over the full turn (wraps), 80 deg included
        "robots/crosshead.yaml",
        "--grid",
        "x=0.1:0.5:11",
        "--grid",
        "y=0.1:0.5:11",
        "--grid",
        "psi=-180:180:19",
    ],
    "octapod": [  # 3^6 poses, the home pose (0, 0, 0.5, 0, 0, 0) among them
        "robots/octapod.yaml",
        "--grid",
        "x=-0.1:0.1:3",
        "--grid",
        "y=-0.1:0.1:3",
        "--grid",
        "z=0.4:0.6:3",
        "--grid",
        "roll=-10:10:3",
        "--grid",
        "pitch=-10:10:3",
        "--grid",
        "yaw=-10:10:3",
    ],
    # the robots of cables and spatial rotary drives (fixed signs: a cable's is +1): their own
    # grids where these are coarse, coarser ones where not
    "planar_cable4": ["robots/planar_cable4.yaml"],  # 17 x 13 x 5, the frame's centre included
    "kntu_planar": ["robots/kntu_planar.yaml"],  # 17 x 17 x 7, the frame's centre included
    "point_cables5": ["robots/point_cables5.yaml"],  # 43 x 39 over the pentagon and around it
    "cogiro": [  # 7 x 5 x 9 at zero orientation; z = 4.5 puts the upper anchors above the exits
        "robots/cogiro.yaml",
        "--grid",
        "x=-6:6:7",
        "--grid",
        "y=-4.5:4.5:5",
        "--grid",
        "z=0.5:4.5:9",
    ],
    "cubic_spatial": [  # 5^3 x 3 x 1 x 3, the cube's centre (0.38, 0.44, 0.47) among them
        "robots/cubic_spatial.yaml",
        "--grid",
        "x=0.08:0.68:5",
        "--grid",
        "y=0.14:0.74:5",
        "--grid",
        "z=0.17:0.77:5",
        "--grid",
        "roll=-10:10:3",
        "--grid",
        "yaw=-10:10:3",
    ],
    "rus8": ["robots/rus8.yaml"],  # 3^6, the home pose (0, 0, 0.4, 0, 0, 0) among them
    # the solver engines on a coarse grid of the smallest robot
    "planar_3rr.lp": [
        "robots/planar_3rr.yaml",
        "--grid",
        "x=-0.4:0.4:21",
        "--grid",
        "y=-0.4:0.4:21",
        "--engine",
        "lp",
    ],
    "planar_3rr.qp": [
        "robots/planar_3rr.yaml",
        "--grid",
        "x=-0.4:0.4:21",
        "--grid",
        "y=-0.4:0.4:21",
        "--engine",
        "qp",
    ],
}

#: Options added to every map's arguments: one process (the file does not depend on it), quiet.
COMMON = ["-j", "1", "-q"]


def map_path(name: str) -> Path:
    """The stored file of map ``name``."""
    return MAPS_DIR / f"{name}.areas.h5"


def areas_arguments(name: str, output: str | os.PathLike) -> list[str]:
    """The full ``rpmap`` argument list that makes map ``name`` into ``output``."""
    return ["areas", *MAPS[name], *COMMON, "-o", str(output)]


@contextmanager
def in_repository_root():
    """Run with the repository root as working directory (relative robot paths)."""
    before = Path.cwd()
    os.chdir(ROOT)
    try:
        yield
    finally:
        os.chdir(before)


def run_areas(name: str, output: str | os.PathLike):
    """Make map ``name`` into ``output`` with ``rpmap areas``; returns the CliRunner result."""
    from click.testing import CliRunner

    from rpmap.cli import main

    with in_repository_root():
        return CliRunner().invoke(main, areas_arguments(name, output))


def main(argv: list[str] | None = None) -> int:
    """Regenerate the maps whose names contain any of ``argv`` (all maps when empty)."""
    wanted = list(sys.argv[1:] if argv is None else argv)
    names = [n for n in MAPS if not wanted or any(w in n for w in wanted)]
    if not names:
        print(f"no map matches {wanted}; maps: {', '.join(MAPS)}", file=sys.stderr)
        return 2
    for name in names:
        out = map_path(name)
        # relative to the root, so the stored command reads "rpmap areas ... -o tests/maps/..."
        result = run_areas(name, out.relative_to(ROOT))
        if result.exit_code != 0:
            print(
                f"{name}: rpmap areas failed (exit {result.exit_code}):\n{result.output}",
                file=sys.stderr,
            )
            return 1
        print(f"wrote {out.relative_to(ROOT)} ({out.stat().st_size / 1000:.1f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
