"""What the tests need of each leg kind, beside the kind's own code: random YAML keys for the
random robots of tests/test_kinematics.py and tests/test_dynamics.py, and an independent closure
oracle (the chain's geometry, not the kind's F). Every registered kind must have an entry here
(tests/test_legs.py checks it), so a new kind is drawn into the random robots at once."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rpmap.robot.legs import LEG_KINDS, TelescopicLeg, register_leg_kind


@dataclass(frozen=True)
class KindTestData:
    """dims: the base-space dimensions the kind exists in; ``keys(draw, dim)`` and
    ``dynamics_keys(draw, dim)``: YAML lines (4-space indent) of the kind's own keys, the latter
    for well-conditioned robots with masses; ``residual(leg, phi, p)``: |closure error| (P,)
    relative to the leg's length, from φ (P,) and the platform points p (P, d)."""

    dims: tuple[int, ...]
    keys: Callable[..., str]
    dynamics_keys: Callable[..., str]
    residual: Callable[..., np.ndarray]


length = st.floats(0.2, 1.0)


def _rotary_keys(draw, dim: int) -> str:
    return (
        f"    l1: {draw(length)}\n    l2: {draw(length)}\n"
        f"    branch: {draw(st.sampled_from([1, -1]))}\n"
    )


def _rotary_dynamics_keys(draw, dim: int) -> str:
    return f"    l1: {draw(st.floats(0.5, 1))}\n    l2: {draw(st.floats(0.8, 1.5))}\n"


def _rotary_residual(leg, phi, p) -> np.ndarray:
    elbow = leg.base + leg.l1 * np.stack([np.cos(phi), np.sin(phi)], -1)
    return np.abs(np.linalg.norm(p - elbow, axis=1) - leg.l2) / leg.l2


def _unit_vector_keys(draw) -> list[float]:
    vector = [draw(st.floats(-1, 1)) for _ in range(3)]
    vector[2] += 1.5  # keep it away from the zero vector
    return vector


def _rotary3d_keys(draw, dim: int) -> str:
    axis = _unit_vector_keys(draw)
    zero = [1.0 + draw(st.floats(-0.3, 0.3)), draw(st.floats(-1, 1)), 0.0]  # never along the axis
    return (
        f"    l1: {draw(length)}\n    l2: {draw(length)}\n    axis: {axis}\n    zero: {zero}\n"
        f"    branch: {draw(st.sampled_from([1, -1]))}\n"
    )


def _rotary3d_dynamics_keys(draw, dim: int) -> str:
    return (
        f"    l1: {draw(st.floats(0.5, 1))}\n    l2: {draw(st.floats(0.8, 1.5))}\n"
        f"    axis: {_unit_vector_keys(draw)}\n"
    )


def _rotary3d_residual(leg, phi, p) -> np.ndarray:
    # the elbow by turning the zero direction about the axis (scipy's rotation vectors), not e(φ)
    crank = Rotation.from_rotvec(phi[:, None] * leg.axis).apply(leg.zero)
    elbow = leg.base + leg.l1 * crank
    return np.abs(np.linalg.norm(p - elbow, axis=1) - leg.l2) / leg.l2


def _slider_keys(draw, dim: int) -> str:
    direction = [draw(st.floats(-1, 1)) for _ in range(dim)]
    direction[0] += 1.5  # keep it away from the zero vector
    return (
        f"    direction: {direction}\n    length: {draw(st.floats(1.5, 3.0))}\n"
        f"    branch: {draw(st.sampled_from([1, -1]))}\n"
    )


def _slider_dynamics_keys(draw, dim: int) -> str:
    return f"    direction: {[1.0] + [0.3] * (dim - 1)}\n    length: {draw(st.floats(1.5, 2.5))}\n"


def _slider_residual(leg, phi, p) -> np.ndarray:
    slider = leg.base + phi[:, None] * leg.direction
    return np.abs(np.linalg.norm(p - slider, axis=1) - leg.length) / leg.length


def _no_keys(draw, dim: int) -> str:
    return ""


def _cable_keys(draw, dim: int) -> str:
    return f"    EA: {draw(st.floats(1e3, 1e6))}\n" if draw(st.booleans()) else ""


def _telescopic_residual(leg, phi, p) -> np.ndarray:
    return np.abs(np.linalg.norm(p - leg.base, axis=1) - phi)


KIND_TEST_DATA: dict[str, KindTestData] = {
    "rotary": KindTestData((2,), _rotary_keys, _rotary_dynamics_keys, _rotary_residual),
    "cable": KindTestData((2, 3), _cable_keys, _cable_keys, _telescopic_residual),
    "rotary3d": KindTestData((3,), _rotary3d_keys, _rotary3d_dynamics_keys, _rotary3d_residual),
    "slider": KindTestData((2, 3), _slider_keys, _slider_dynamics_keys, _slider_residual),
    "telescopic": KindTestData((2, 3), _no_keys, _no_keys, _telescopic_residual),
}


def kinds_in(dim: int) -> list[str]:
    """The registered leg kinds that exist in a base space of dimension ``dim``, sorted."""
    return [k for k in sorted(LEG_KINDS) if k in KIND_TEST_DATA and dim in KIND_TEST_DATA[k].dims]


@dataclass(frozen=True)
class NumpyTelescopicLeg(TelescopicLeg):
    """A test-only kind: the telescopic leg as a kind added in Python only, without kernel code
    (registered by :func:`registered` for one test)."""

    kind = "telescopic_numpy"
    kernel_code = None


@contextmanager
def registered(cls) -> Iterator[type]:
    """Register a leg kind for the duration of a ``with`` block (and its test data, a copy of
    its parent kind's)."""
    register_leg_kind(cls)
    KIND_TEST_DATA[cls.kind] = KIND_TEST_DATA[cls.__mro__[1].kind]
    try:
        yield cls
    finally:
        del LEG_KINDS[cls.kind]
        del KIND_TEST_DATA[cls.kind]
