"""CI regression: every stored map under tests/maps/ is recomputed and must come out the same.

Each map is made again by ``rpmap areas`` (CliRunner, same options as stored, see
``tests/maps/regenerate.py``) into a temporary directory and compared with the stored file through
``rpmap.io.areas.read_map``: grid, reachable, singular, good and undecided bits, and the area labels
of every sign vector, exactly (what ``rpmap compare`` checks, plus reachable/singular/labels).
A deliberate change of answers is recorded by ``python -m tests.maps.regenerate`` (README there).
"""

from __future__ import annotations

import shlex

import numpy as np
import pytest

from rpmap.io.areas import read_map
from tests.maps.regenerate import MAPS, ROOT, areas_arguments, map_path, run_areas

HOW_TO_FIX = (
    "if this change of answers is deliberate, regenerate: python -m tests.maps.regenerate {name}"
)


def describe_difference(name: str, what: str, a: np.ndarray, b: np.ndarray) -> str:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return f"{name}: {what} shape {a.shape} != stored {b.shape}"
    differ = a != b
    if differ.ndim > 1:
        differ = differ.reshape(differ.shape[0], -1).any(axis=1)
    return (
        f"{name}: {what} differs at {int(np.count_nonzero(differ))} of {differ.size} entries "
        f"(first: {np.flatnonzero(differ)[:5].tolist()}); " + HOW_TO_FIX.format(name=name)
    )


def test_every_stored_map_is_listed():
    stored = sorted(p.name for p in map_path("x").parent.glob("*.areas.h5"))
    assert stored == sorted(map_path(name).name for name in MAPS)


@pytest.mark.parametrize("name", list(MAPS))
def test_stored_map_is_reproduced(name, tmp_path):
    stored = read_map(map_path(name))
    expected_command = shlex.join(
        ["rpmap", *areas_arguments(name, map_path(name).relative_to(ROOT))]
    )
    assert stored.attrs["command"] == expected_command, (
        f"{name}: the stored map was made by {stored.attrs['command']!r}, the table in "
        f"tests/maps/regenerate.py says {expected_command!r}; " + HOW_TO_FIX.format(name=name)
    )
    robot_file = ROOT / MAPS[name][0]
    assert stored.robot_yaml == robot_file.read_text(), (
        f"{name}: {MAPS[name][0]} changed since the map was made; " + HOW_TO_FIX.format(name=name)
    )

    result = run_areas(name, tmp_path / f"{name}.areas.h5")
    assert result.exit_code == 0, result.output
    fresh = read_map(tmp_path / f"{name}.areas.h5")

    assert fresh.attrs["engine"] == stored.attrs["engine"]
    assert [(a, u) for a, _, u in fresh.axes] == [(a, u) for a, _, u in stored.axes]
    for (axis, values, _), (_, stored_values, _) in zip(fresh.axes, stored.axes, strict=True):
        assert np.array_equal(values, stored_values), f"{name}: grid axis {axis} differs"
    for what in ("reachable", "singular", "good_bits", "undecided_bits", "area_signs", "n_areas"):
        a, b = getattr(fresh, what), getattr(stored, what)
        assert np.array_equal(a, b), describe_difference(name, what, a, b)
    for k in stored.area_signs:
        a, b = fresh.labels(int(k)), stored.labels(int(k))
        assert np.array_equal(a, b), describe_difference(
            name, f"labels of {stored.sign_strings[int(k)]}", a, b
        )
