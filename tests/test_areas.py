"""Area labelling against an independent brute-force flood fill (pure Python, no scipy)."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.areas import AreaSummary, area_sizes, format_summary, label_areas, rank_signs


def flood_fill(good: np.ndarray, wraps: tuple[bool, ...]) -> tuple[np.ndarray, int]:
    """Oracle: BFS over face neighbours, wrapping where flagged, areas numbered in C order."""
    shape = good.shape
    labels = np.zeros(shape, dtype=np.int64)
    current = 0
    for start in itertools.product(*[range(s) for s in shape]):
        if not good[start] or labels[start]:
            continue
        current += 1
        labels[start] = current
        queue = deque([start])
        while queue:
            cell = queue.popleft()
            for axis in range(len(shape)):
                for step in (-1, 1):
                    j = cell[axis] + step
                    if wraps[axis]:
                        j %= shape[axis]
                    elif not 0 <= j < shape[axis]:
                        continue
                    nb = cell[:axis] + (j,) + cell[axis + 1 :]
                    if good[nb] and not labels[nb]:
                        labels[nb] = current
                        queue.append(nb)
    return labels, current


@st.composite
def grids(draw):
    d = draw(st.integers(1, 3))
    shape = tuple(draw(st.integers(1, 7 if d < 3 else 5)) for _ in range(d))
    wraps = tuple(draw(st.booleans()) for _ in range(d))
    density = draw(st.floats(0.2, 0.8))
    seed = draw(st.integers(0, 2**31 - 1))
    good = np.random.default_rng(seed).random(shape) < density
    return good, wraps


@settings(max_examples=60, deadline=None)
@given(grids())
def test_labels_match_flood_fill(case):
    good, wraps = case
    labels, n = label_areas(good, wraps)
    expected, n_expected = flood_fill(good, wraps)
    assert n == n_expected
    assert labels.dtype == np.int32
    np.testing.assert_array_equal(labels, expected)


@pytest.mark.parametrize("wrap", [False, True])
def test_seam_joins_areas_only_when_wrapping(wrap):
    good = np.array([1, 1, 0, 0, 1, 1, 0, 1], dtype=bool)
    labels, n = label_areas(good, (wrap,))
    if wrap:
        assert n == 2
        np.testing.assert_array_equal(labels, [1, 1, 0, 0, 2, 2, 0, 1])
    else:
        assert n == 3
        np.testing.assert_array_equal(labels, [1, 1, 0, 0, 2, 2, 0, 3])


def test_seam_chain_merges_transitively():
    # columns 0 and 4 touch across the seam in two rows, linking three scipy labels into one
    good = np.array(
        [
            [1, 0, 1, 0, 1],
            [0, 0, 1, 0, 1],
            [1, 0, 0, 0, 1],
        ],
        dtype=bool,
    )
    labels, n = label_areas(good, (False, True))
    expected, n_expected = flood_fill(good, (False, True))
    assert n == n_expected == 2
    np.testing.assert_array_equal(labels, expected)


def test_diagonal_contact_does_not_join():
    good = np.eye(3, dtype=bool)
    labels, n = label_areas(good, (False, False))
    assert n == 3


def test_empty_and_full():
    labels, n = label_areas(np.zeros((3, 4), bool), (True, True))
    assert n == 0 and not labels.any()
    labels, n = label_areas(np.ones((3, 4), bool), (True, False))
    assert n == 1 and (labels == 1).all()


def test_sizes_rank_and_table():
    good = np.array([1, 1, 0, 1, 0, 1, 1, 1], dtype=bool)
    labels, n = label_areas(good, (False,))
    np.testing.assert_array_equal(area_sizes(labels, n), [2, 1, 3])
    np.testing.assert_array_equal(rank_signs([0.1, 0.5, 0.5, 0.0]), [1, 2, 0, 3])
    summary = AreaSummary(
        n_tested=10,
        good_count=np.array([1, 5, 5, 0]),
        coverage=np.array([0.1, 0.5, 0.5, 0.0]),
        n_areas=np.array([1, 2, 1, 0]),
        undecided=np.array([0, 0, 1, 0]),
        largest_share=np.array([0.1, 0.3, 0.5, 0.0]),
        rank=rank_signs([0.1, 0.5, 0.5, 0.0]),
    )
    text = format_summary(summary, ["++", "+-", "-+", "--"], 12, 11, 1)
    lines = text.splitlines()
    assert "tested: 10" in lines[0]
    assert lines[4].split()[:2] == ["1", "+-"] and "50.00%" in lines[4]
    assert "--" not in [ln.split()[1] for ln in lines[4:] if ln[:4].strip().isdigit()]
