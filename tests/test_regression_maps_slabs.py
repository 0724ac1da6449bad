"""The stored regression maps (tests/maps/) made again with finalize cut into small slabs.

The map finalize step streams the work file in slabs of whole hyperplanes along the first grid
axis and joins the areas across slab boundaries (and the first axis's seam); with the slab size
lowered to a few hyperplanes, every stored map must still come out with the same labels, area
counts and bits as stored (which were labelled over the whole grid at once).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rpmap.io.areas
from rpmap.io.areas import read_map
from tests.maps.regenerate import MAPS, map_path, run_areas


@pytest.mark.parametrize("name", list(MAPS))
def test_stored_map_is_reproduced_in_slabs(name, tmp_path, monkeypatch):
    stored = read_map(map_path(name))
    plane = math.prod(stored.shape[1:])
    rows = max(1, stored.shape[0] // 4)  # about four slabs, the last one partial
    monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", rows * plane)
    monkeypatch.setattr(rpmap.io.areas, "BITS_CHUNK_ROWS", max(1, (rows * plane * 2) // 3))
    result = run_areas(name, tmp_path / f"{name}.areas.h5")
    assert result.exit_code == 0, result.output
    fresh = read_map(tmp_path / f"{name}.areas.h5")
    assert rpmap.io.areas.slab_rows(fresh.shape, -(-fresh.n_signs // 8)) == rows < fresh.shape[0]
    for what in ("reachable", "singular", "good_bits", "undecided_bits", "area_signs", "n_areas"):
        assert np.array_equal(getattr(fresh, what), getattr(stored, what)), f"{name}: {what}"
    for k in stored.area_signs:
        assert np.array_equal(fresh.labels(int(k)), stored.labels(int(k))), (
            f"{name}: labels of {stored.sign_strings[int(k)]}"
        )
    np.testing.assert_array_equal(fresh.largest_share, stored.largest_share)
    table, stored_table = fresh.area_table(), stored.area_table()
    for key in stored_table:
        np.testing.assert_array_equal(table[key], stored_table[key])
