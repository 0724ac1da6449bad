"""Grid axes, --grid overrides, wrap detection and chunked flattening."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.errors import PoseError
from rpmap.grid import (
    build_axes,
    count_chunks,
    grid_shape,
    iter_pose_chunks,
    make_axis,
    parse_grid_override,
    poses_of_chunk,
)


@dataclass(frozen=True)
class Axis:
    name: str
    values: np.ndarray
    angular: bool


def test_parse_override():
    assert parse_grid_override("x=-0.2:0.2:41") == ("x", -0.2, 0.2, 41)
    assert parse_grid_override("psi_deg=-180:180:37") == ("psi", -180.0, 180.0, 37)
    assert parse_grid_override(" z = 1:1:1 ") == ("z", 1.0, 1.0, 1)
    for bad in ["x", "x=1:2", "x=a:2:3", "x=0:1:0", "x=1:0:3", "x=0:1:1.5", "x=0:1:1"]:
        with pytest.raises(PoseError):
            parse_grid_override(bad)


def test_full_turn_with_duplicate_end_point_is_dropped_and_wraps():
    axis = make_axis("psi", np.radians(np.linspace(-180, 180, 37)), angular=True)
    assert axis.wraps and axis.values.size == 36
    np.testing.assert_allclose(axis.file_values, np.arange(-180, 180, 10), atol=1e-12)


def test_full_turn_with_end_point_omitted_wraps():
    axis = make_axis("psi", np.radians(np.linspace(-180, 170, 36)), angular=True)
    assert axis.wraps and axis.values.size == 36


def test_partial_turn_and_lengths_do_not_wrap():
    assert not make_axis("psi", np.radians(np.linspace(-90, 90, 19)), True).wraps
    assert not make_axis("psi", np.radians([45.0]), True).wraps
    length = make_axis("x", np.linspace(0, 2 * math.pi, 37), angular=False)
    assert not length.wraps and length.values.size == 37
    with pytest.raises(PoseError):
        make_axis("psi", np.radians(np.linspace(0, 400, 5)), True)
    with pytest.raises(PoseError):
        make_axis("x", [0.0, 0.0, 1.0], False)


def test_build_axes_overrides_in_degrees_and_order():
    workspace = (
        Axis("x", np.linspace(-1, 1, 3), False),
        Axis("y", np.linspace(-1, 1, 5), False),
        Axis("psi", np.radians([0.0]), True),
    )
    axes = build_axes(("x", "y", "psi"), (False, False, True), workspace, ["psi_deg=-180:180:37"])
    assert [a.name for a in axes] == ["x", "y", "psi"]
    assert grid_shape(axes) == (3, 5, 36)
    assert axes[2].wraps and axes[2].unit == "deg"
    np.testing.assert_allclose(axes[2].values[:2], np.radians([-180, -170]))
    axes = build_axes(("x", "y", "psi"), (False, False, True), workspace, ["y=0:0.5:2"])
    np.testing.assert_allclose(axes[1].values, [0, 0.5])
    with pytest.raises(PoseError, match="unknown coordinate"):
        build_axes(("x", "y", "psi"), (False, False, True), workspace, ["z=0:1:2"])
    with pytest.raises(PoseError, match="twice"):
        build_axes(("x", "y", "psi"), (False, False, True), workspace, ["x=0:1:2", "x=0:1:3"])
    with pytest.raises(PoseError, match="no grid"):
        build_axes(("x", "y", "psi"), (False, False, True), workspace[:2])


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.integers(1, 5), min_size=1, max_size=4),
    st.integers(1, 50),
)
def test_chunks_concatenate_to_c_order_grid(sizes, chunk_size):
    axes = tuple(
        make_axis(f"c{i}", np.arange(s, dtype=float) + 10 * i, False) for i, s in enumerate(sizes)
    )
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    expected = np.stack([g.reshape(-1) for g in mesh], axis=1)
    chunks = list(iter_pose_chunks(axes, chunk_size))
    assert [k for k, _ in chunks] == list(range(count_chunks(expected.shape[0], chunk_size)))
    assert all(p.shape[0] <= chunk_size for _, p in chunks)
    np.testing.assert_array_equal(np.concatenate([p for _, p in chunks]), expected)
    k = len(chunks) - 1
    np.testing.assert_array_equal(poses_of_chunk(axes, chunk_size, k), chunks[k][1])
