"""Area labelling against an independent brute-force flood fill (pure Python, no scipy); the
compiled labelling and the slab-by-slab stitching against the scipy reference ``label_areas``."""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.areas import (
    AreaStitcher,
    AreaSummary,
    area_sizes,
    format_summary,
    label_areas,
    label_areas_fast,
    label_packed,
    rank_signs,
)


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


@pytest.mark.parametrize("label", [label_areas, label_areas_fast])
@settings(max_examples=60, deadline=None)
@given(case=grids())
def test_labels_match_flood_fill(label, case):
    good, wraps = case
    labels, n = label(good, wraps)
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


@st.composite
def masks(draw, max_dims=6):
    """Random masks of 1..max_dims axes; sizes 1..7 (smaller in more dimensions), sizes 1 and 2
    included on wrapping axes; densities from sparse to full."""
    d = draw(st.integers(1, max_dims))
    top = {1: 40, 2: 12, 3: 7, 4: 5}.get(d, 4)
    shape = tuple(draw(st.integers(1, top)) for _ in range(d))
    wraps = tuple(draw(st.booleans()) for _ in range(d))
    density = draw(st.sampled_from([0.05, 0.3, 0.5, 0.7, 0.95, 1.0]))
    seed = draw(st.integers(0, 2**31 - 1))
    good = np.random.default_rng(seed).random(shape) < density
    return good, wraps


@settings(max_examples=300, deadline=None)
@given(masks())
def test_compiled_labels_equal_scipy_labels(case):
    good, wraps = case
    expected, n_expected = label_areas(good, wraps)
    labels, n = label_areas_fast(good, wraps)
    assert n == n_expected
    assert labels.dtype == np.int32 and labels.shape == good.shape
    np.testing.assert_array_equal(labels, expected)


@pytest.mark.parametrize("size", [1, 2, 3])
def test_short_wrapping_axes(size):
    # sizes 1 and 2: the seam adds no neighbour; 3: it joins index 0 and 2
    good = np.zeros((size, 5), dtype=bool)
    good[0, ::2] = True
    good[-1, ::2] = True
    for wraps in [(True, True), (True, False), (False, True)]:
        expected, n = label_areas(good, wraps)
        labels, m = label_areas_fast(good, wraps)
        assert m == n
        np.testing.assert_array_equal(labels, expected)


def stitch(
    good: np.ndarray, wraps: tuple[bool, ...], rows: int
) -> tuple[np.ndarray, int, np.ndarray]:
    """Label ``good`` in slabs of ``rows`` hyperplanes along axis 0 as the map finalize step does."""
    shape = good.shape
    plane = int(np.prod(shape[1:]))
    packed = np.packbits(good.reshape(-1, 1), axis=1, bitorder="little")
    stitcher = AreaStitcher(wraps[0], shape[0])
    slabs = []
    for r0 in range(0, shape[0], rows):
        r1 = min(shape[0], r0 + rows)
        labels, n = label_packed(
            packed[r0 * plane : r1 * plane], 0, (r1 - r0, *shape[1:]), (False, *wraps[1:])
        )
        offset = stitcher.add(n, area_sizes(labels, n), labels[:plane], labels[-plane:])
        slabs.append((labels, offset))
    new_id, n, sizes = stitcher.finish()
    joined = np.concatenate([np.where(lab > 0, new_id[lab + offset], 0) for lab, offset in slabs])
    return joined.reshape(shape), n, sizes


@settings(max_examples=300, deadline=None)
@given(masks(), st.integers(1, 8))
def test_slabs_stitched_equal_whole_grid_labels(case, rows):
    good, wraps = case
    expected, n_expected = label_areas(good, wraps)
    labels, n, sizes = stitch(good, wraps, rows)
    assert n == n_expected
    np.testing.assert_array_equal(labels, expected)
    np.testing.assert_array_equal(sizes, area_sizes(expected, n_expected))


def test_stitching_across_the_first_axis_seam():
    # a U-shaped area cut into one-row slabs: joined only through later slabs and the seam
    good = np.array(
        [
            [1, 0, 1, 0, 1],
            [1, 0, 1, 0, 0],
            [1, 1, 1, 0, 0],
            [0, 0, 0, 0, 1],
        ],
        dtype=bool,
    )
    for wrap in (False, True):
        expected, n = label_areas(good, (wrap, False))
        labels, m, _ = stitch(good, (wrap, False), 1)
        assert m == n == (2 if wrap else 3)
        np.testing.assert_array_equal(labels, expected)


@settings(max_examples=100, deadline=None)
@given(masks(max_dims=4), st.integers(0, 7), st.integers(0, 5))
def test_shuffled_labels_are_the_labels_as_hdf5_stores_them(case, bit, pad):
    # bit `bit` of a random byte table holds the mask; the other bits are noise
    from rpmap.areas import label_shuffled

    good, wraps = case
    rng = np.random.default_rng(bit)
    table = rng.integers(0, 256, (good.size, 2), dtype=np.uint8)
    mask = np.uint8(1 << bit)
    table[:, 1] = np.where(good.reshape(-1), table[:, 1] | mask, table[:, 1] & ~mask)
    expected, n_expected = label_areas(good, wraps)
    n, sizes, shuffled = label_shuffled(table, 8 + bit, good.shape, wraps, good.size + pad)
    assert n == n_expected
    np.testing.assert_array_equal(sizes, area_sizes(expected, n_expected))
    padded = np.concatenate([expected.reshape(-1), np.zeros(pad, np.int32)]).astype("<i4")
    np.testing.assert_array_equal(shuffled, padded.view(np.uint8).reshape(-1, 4).T.reshape(-1))
