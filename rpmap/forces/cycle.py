"""Work cycles: description (YAML or CSV), validation and exact sampling of t, X, Ẋ, Ẍ and F_e.

YAML cycle file (lengths in m, angles in deg for keys ending in ``_deg``, times in s, forces in N,
moments in N·m; coordinate names as in the robot, e.g. ``x, y, psi`` → keys ``x, y, psi_deg``)::

    time_step: 0.01                 # s, sampling step of the whole cycle
    start: {x: 0.0, y: -0.1, psi_deg: 0}   # every coordinate
    load: {constant: [0, 0, 0]}     # optional default load of every segment
    segments:
      - line:                       # straight line to an absolute pose (omitted coordinates
          to: {x: 0.1}              # keep their value; orientation interpolated linearly)
          profile: accelerate       # constant | accelerate | decelerate (uniform acceleration)
          v0: 0                     # m/s, default: speed at the end of the previous segment
          v1: 0.2                   # m/s  (or duration: s)
          load: {normal: 50}        # optional, overrides the default
      - arc:                        # circular arc of the platform point in the xy plane
          center: {x: 0.1, y: 0.05}
          angle_deg: 360            # signed sweep, + counter-clockwise about +z; full circle 360
          profile: constant         # speed: inherited unless ``speed`` or ``duration`` is given
      - dwell: {duration: 0.5}

Profiles (path parameter σ = arc length in m; for a line that only rotates the platform σ is the
Euclidean norm of the angle change in rad and ``duration`` is required): ``constant`` speed —
``speed`` (m/s) or ``duration`` or, if neither, the previous segment's end speed; ``accelerate`` /
``decelerate`` — uniform acceleration from ``v0`` (default: previous end speed, 0 at the start) to
``v1`` (``decelerate`` defaults ``v1 = 0``) or over ``duration``; ``accelerate`` needs v1 > v0,
``decelerate`` v1 < v0. σ(τ) = v0 τ + a τ²/2, so X, Ẋ, Ẍ are analytic at every sample.

Loads (``load`` keys, summed): ``constant: [F_1, …, F_m]`` (one value per coordinate: N, N·m);
``normal: F`` (N) along the unit normal of the path in the xy plane — for arcs pointing toward the
centre, for lines the left normal (the direction of motion turned by +90° about +z);
``tangential: F`` (N) along the direction of motion. ``F_e`` is the load the environment exerts on
the platform (contract: F_e = J⁺ᵀ T_a).

Validation raises :class:`rpmap.errors.RobotFileError` naming the segment and key, e.g.
``cycles/c.yaml: segments[2].arc.angle_deg: must be non-zero``. Continuity: a segment may repeat its
start pose as ``from`` (checked against the previous end, :data:`POSITION_TOL`); the velocity
vector Ẋ must not jump between segments (:data:`VELOCITY_TOL`) — a corner needs a stop. The
first segment may start in motion (e.g. a periodic cycle); acceleration may jump between segments.

Quasi-static circle (thesis Fig. 5.5), no timing::

    circle: {center: {x: 0, y: 0}, radius: 0.1, points: 100, start_angle_deg: 0}
    pose: {psi_deg: 0}              # other coordinates (default 0), robots with m > 2 only
    load: {constant: [5, 0]}

gives P = ``points`` distinct points counter-clockwise, Ẋ = Ẍ = 0 and ``t`` = point index.

CSV alternative (:func:`read_cycle_csv`), one header row, comma separated, columns:
``t`` (s), every coordinate ``x, y, z`` (m) or ``psi_deg, roll_deg, …`` (deg); optional velocity
columns ``dx`` (m/s) / ``dpsi_deg`` (deg/s) — all or none; accelerations ``ddx`` (m/s²) /
``ddpsi_deg`` (deg/s²) — all or none; loads ``Fe_x`` (N) / ``Fe_psi`` (N·m), any subset (missing
= 0). Angles in the CSV are in degrees, always with the ``_deg`` suffix. Missing derivatives are 0.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from rpmap._typing import FloatArray
from rpmap.errors import RobotFileError
from rpmap.inputfile import (
    MAX_CSV_BYTES,
    describe_value,
    exponent_number,
    read_text_file,
    read_yaml_file,
)

# the largest magnitude of any number in a cycle file too (SI units, degrees for angles): beyond
# it lies a unit error, and squares and products of such numbers overflow along the way
from rpmap.robot.schema import MAX_MAGNITUDE

#: Coordinates that are angles when the caller does not say (contract names).
ANGULAR_NAMES = frozenset({"psi", "roll", "pitch", "yaw"})
#: ``from`` pose vs previous end: allowed mismatch, m (rad for angles).
POSITION_TOL = 1e-9
#: Velocity jump allowed between segments: ``‖ΔẊ‖ ≤ VELOCITY_TOL · (1 + ‖Ẋ‖)`` (m/s, rad/s).
VELOCITY_TOL = 1e-9
#: A sample time within ``TIME_TOL · time_step`` of the end is not added twice.
TIME_TOL = 1e-9
#: An end speed ``|v0 + a·T| ≤ SPEED_ZERO_TOL · max(|v0|, 1 m/s)`` is a stop (exactly 0 m/s).
SPEED_ZERO_TOL = 1e-12
#: Largest number of samples a cycle may produce (time steps, circle points, CSV rows).
MAX_SAMPLES = 1_000_000

PROFILES = ("constant", "accelerate", "decelerate")
#: The keys of a load, of a circle (those it requires) and of a centre (both required).
LOAD_KEYS = ("constant", "normal", "tangential")
CIRCLE_KEYS = ("center", "radius", "points", "start_angle_deg")
CIRCLE_REQUIRED = ("center", "radius", "points")
CENTER_KEYS = ("x", "y")


@dataclass(frozen=True)
class CycleSamples:
    """A sampled cycle.

    Attributes
    ----------
    t
        Shape (P,): time, s (the point index for a quasi-static cycle).
    X, Xd, Xdd
        Shape (P, m): pose, velocity, acceleration (m, m/s, m/s²; rad, rad/s, rad/s² for angles).
    F_e
        Shape (P, m): external load on the platform (N, N·m).
    segment
        Shape (P,) int: index of the segment each sample belongs to (0 for circle/CSV).
    coordinates
        Names of the m coordinates.
    quasi_static
        True when no timing is given (Ẋ = Ẍ = 0, no dynamics to add).
    """

    t: FloatArray
    X: FloatArray
    Xd: FloatArray
    Xdd: FloatArray
    F_e: FloatArray
    segment: npt.NDArray[np.int64]
    coordinates: tuple[str, ...]
    quasi_static: bool

    @property
    def n_points(self) -> int:
        """P."""
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Load:
    """Load of one segment: constant (m,) in N / N·m, plus normal and tangential magnitudes (N)."""

    constant: FloatArray
    normal: float = 0.0
    tangential: float = 0.0


@dataclass(frozen=True)
class Segment:
    """One segment of a cycle, with its uniform-acceleration profile σ(τ) = v0 τ + a τ²/2.

    ``kind`` is "line", "arc" or "dwell". ``start`` (m,) is the pose at τ = 0. Lines: ``delta`` (m,)
    is the pose change, ``length`` the path length σ_end. Arcs: ``center`` (2,) m, ``radius`` m,
    ``theta0`` rad, ``direction`` ±1 (counter-clockwise +1), ``length`` = radius·|sweep|.
    """

    kind: str
    start: FloatArray
    duration: float
    v0: float
    accel: float
    length: float
    load: Load
    delta: FloatArray | None = None
    center: FloatArray | None = None
    radius: float = 0.0
    theta0: float = 0.0
    direction: int = 1
    ix: int = 0
    iy: int = 1

    def profile(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """σ, σ̇, σ̈ at local times τ (P,)."""
        sigma = self.v0 * tau + 0.5 * self.accel * tau**2
        return sigma, self.v0 + self.accel * tau, np.full_like(tau, self.accel)

    @property
    def end_speed(self) -> float:
        """σ̇ at the end of the segment (a stop is exactly 0, not a rounding residue)."""
        v = self.v0 + self.accel * self.duration
        return 0.0 if abs(v) <= SPEED_ZERO_TOL * max(abs(self.v0), 1.0) else v

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """X, Ẋ, Ẍ (P, m) at local times τ (P,), analytic."""
        P = tau.shape[0]
        m = self.start.shape[0]
        X = np.broadcast_to(self.start, (P, m)).copy()
        Xd = np.zeros((P, m))
        Xdd = np.zeros((P, m))
        if self.kind == "dwell":
            return X, Xd, Xdd
        s, sd, sdd = self.profile(tau)
        if self.kind == "line":
            assert self.delta is not None  # every line has its delta
            u = self.delta / self.length
            X += s[:, None] * u[None, :]
            Xd += sd[:, None] * u[None, :]
            Xdd += sdd[:, None] * u[None, :]
            return X, Xd, Xdd
        # arc: θ = θ0 + dir σ/R
        R = self.radius
        assert self.center is not None  # every arc has its centre
        th = self.theta0 + self.direction * s / R
        thd = self.direction * sd / R
        thdd = self.direction * sdd / R
        c, sn = np.cos(th), np.sin(th)
        X[:, self.ix] = self.center[0] + R * c
        X[:, self.iy] = self.center[1] + R * sn
        Xd[:, self.ix] = -R * sn * thd
        Xd[:, self.iy] = R * c * thd
        Xdd[:, self.ix] = -R * c * thd**2 - R * sn * thdd
        Xdd[:, self.iy] = -R * sn * thd**2 + R * c * thdd
        return X, Xd, Xdd

    def frame(self, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Unit tangent (direction of motion) and unit normal in the xy plane, each (P, 2).

        Arcs: the normal points toward the centre. Lines: the left normal (tangent turned +90°).
        """
        P = tau.shape[0]
        if self.kind == "arc":
            s, _, _ = self.profile(tau)
            th = self.theta0 + self.direction * s / self.radius
            radial = np.stack([np.cos(th), np.sin(th)], axis=1)
            tangent = self.direction * np.stack([-np.sin(th), np.cos(th)], axis=1)
            return tangent, -radial
        assert self.delta is not None  # dwells and lines have delta (arcs returned above)
        d = np.array([self.delta[self.ix], self.delta[self.iy]])
        tangent = np.broadcast_to(d / np.linalg.norm(d), (P, 2)).copy()
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        return tangent, normal

    def external_load(self, tau: FloatArray) -> FloatArray:
        """F_e (P, m) at local times τ."""
        P = tau.shape[0]
        F = np.broadcast_to(self.load.constant, (P, self.start.shape[0])).copy()
        if self.load.normal or self.load.tangential:
            tangent, normal = self.frame(tau)
            xy = self.load.normal * normal + self.load.tangential * tangent
            F[:, self.ix] += xy[:, 0]
            F[:, self.iy] += xy[:, 1]
        return F


@dataclass(frozen=True)
class CycleDescription:
    """A validated YAML cycle: either timed ``segments`` or a quasi-static ``circle``.

    Attributes
    ----------
    coordinates
        Names of the m coordinates.
    time_step
        s (None for a circle).
    segments
        The timed segments (empty for a circle).
    circle_points, circle_load
        For a circle: points (P, m) and F_e (P, m).
    """

    coordinates: tuple[str, ...]
    time_step: float | None
    segments: tuple[Segment, ...]
    circle_points: FloatArray | None = None
    circle_load: FloatArray | None = None

    @property
    def duration(self) -> float:
        """Total time of the timed cycle, s."""
        return float(sum(seg.duration for seg in self.segments))


# --------------------------------------------------------------------------------------------
# parsing helpers


class _Ctx:
    def __init__(self, path: str, coordinates: Sequence[str], angular: Sequence[bool]) -> None:
        self.path = path
        self.coordinates = tuple(coordinates)
        self.angular = tuple(bool(a) for a in angular)
        self.m = len(self.coordinates)

    def fail(self, key: str, message: str) -> RobotFileError:
        return RobotFileError(self.path, key, message)

    def keys_of_pose(self) -> dict[str, int]:
        return {
            (c + "_deg" if a else c): i
            for i, (c, a) in enumerate(zip(self.coordinates, self.angular, strict=True))
        }


def _number(ctx: _Ctx, value: Any, key: str) -> float:
    value = exponent_number(value)  # 1e-2: a string to YAML 1.1, a number to users
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ctx.fail(key, f"must be a number, got {describe_value(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.fail(key, f"must be finite, got {describe_value(value)}")
    if abs(v) > MAX_MAGNITUDE:
        raise ctx.fail(key, f"must be within ±{MAX_MAGNITUDE:g} (SI units), got {v:g}")
    return v


def _mapping(ctx: _Ctx, value: Any, key: str, allowed: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ctx.fail(key, f"must be a mapping, got {type(value).__name__}")
    unknown = [k for k in value if k not in allowed]
    if unknown:
        raise ctx.fail(
            f"{key}.{unknown[0]}" if key else str(unknown[0]),
            f"unknown key; valid keys: {', '.join(allowed)}",
        )
    return value


def _pose(ctx: _Ctx, value: Any, key: str, base: FloatArray | None) -> FloatArray:
    """Pose from {name: value}; angles from ``_deg`` keys. ``base`` fills omitted coordinates."""
    valid = ctx.keys_of_pose()
    if not isinstance(value, Mapping):
        raise ctx.fail(key, f"must be a mapping of coordinates ({', '.join(valid)})")
    for k in value:
        if k not in valid:
            hint = ""
            if isinstance(k, str) and k + "_deg" in valid:
                hint = f" (angles are given in degrees as {k}_deg)"
            raise ctx.fail(f"{key}.{k}", f"unknown coordinate{hint}; valid: {', '.join(valid)}")
    if base is None:
        missing = [k for k in valid if k not in value]
        if missing:
            raise ctx.fail(key, f"missing coordinate {missing[0]} (give all of {', '.join(valid)})")
        X = np.zeros(ctx.m)
    else:
        X = base.copy()
    for k, i in valid.items():
        if k in value:
            v = _number(ctx, value[k], f"{key}.{k}")
            X[i] = math.radians(v) if ctx.angular[i] else v
    return X


def _center(ctx: _Ctx, value: Any, key: str) -> FloatArray:
    """A circle's or an arc's centre ``{x, y}`` (m) as (2,)."""
    c = _mapping(ctx, value, key, CENTER_KEYS)
    if "x" not in c or "y" not in c:
        raise ctx.fail(key, "needs both x and y (m)")
    return np.array([_number(ctx, c["x"], f"{key}.x"), _number(ctx, c["y"], f"{key}.y")])


def _xy_indices(ctx: _Ctx, key: str) -> tuple[int, int]:
    if "x" not in ctx.coordinates or "y" not in ctx.coordinates:
        raise ctx.fail(
            key, f"needs coordinates x and y; the robot has {', '.join(ctx.coordinates)}"
        )
    return ctx.coordinates.index("x"), ctx.coordinates.index("y")


def _load(ctx: _Ctx, value: Any, key: str) -> Load:
    spec = _mapping(ctx, value, key, LOAD_KEYS)
    constant = np.zeros(ctx.m)
    if "constant" in spec:
        c = spec["constant"]
        if not isinstance(c, Sequence) or isinstance(c, str) or len(c) != ctx.m:
            raise ctx.fail(
                f"{key}.constant",
                f"must be a list of {ctx.m} values ({', '.join(ctx.coordinates)}), got {describe_value(c)}",
            )
        constant = np.array([_number(ctx, v, f"{key}.constant[{i}]") for i, v in enumerate(c)])
    normal = _number(ctx, spec["normal"], f"{key}.normal") if "normal" in spec else 0.0
    tangential = (
        _number(ctx, spec["tangential"], f"{key}.tangential") if "tangential" in spec else 0.0
    )
    return Load(constant=constant, normal=normal, tangential=tangential)


def _positive(ctx: _Ctx, spec: Mapping[str, Any], name: str, key: str) -> float | None:
    if name not in spec:
        return None
    v = _number(ctx, spec[name], f"{key}.{name}")
    if v <= 0:
        raise ctx.fail(f"{key}.{name}", f"must be > 0, got {v:g}")
    return v


def _speed_profile(
    ctx: _Ctx, spec: Mapping[str, Any], key: str, length: float, v_prev: float, inherit: bool
) -> tuple[float, float, float]:
    """(duration, v0, accel) of a line or arc from its profile keys."""
    profile = spec.get("profile", "constant")
    if profile not in PROFILES:
        raise ctx.fail(
            f"{key}.profile", f"must be one of {', '.join(PROFILES)}, got {describe_value(profile)}"
        )
    duration = _positive(ctx, spec, "duration", key)
    if profile == "constant":
        for bad in ("v0", "v1"):
            if bad in spec:
                raise ctx.fail(f"{key}.{bad}", "not used by profile constant (use speed)")
        speed = _positive(ctx, spec, "speed", key)
        if speed is not None and duration is not None:
            raise ctx.fail(f"{key}.speed", "give speed or duration, not both")
        if speed is None:
            if duration is not None:
                speed = length / duration
            elif inherit and v_prev > 0:
                speed = v_prev
            else:
                raise ctx.fail(
                    key,
                    "profile constant needs speed or duration (the previous segment ends at rest)",
                )
        return length / speed, speed, 0.0
    if "speed" in spec:
        raise ctx.fail(f"{key}.speed", f"not used by profile {profile} (use v0, v1, duration)")
    if "v0" in spec:
        v0 = _number(ctx, spec["v0"], f"{key}.v0")
        if v0 < 0:
            raise ctx.fail(f"{key}.v0", f"must be ≥ 0, got {v0:g}")
    else:
        v0 = v_prev if inherit else 0.0
    v1 = None
    if "v1" in spec:
        v1 = _number(ctx, spec["v1"], f"{key}.v1")
        if v1 < 0:
            raise ctx.fail(f"{key}.v1", f"must be ≥ 0, got {v1:g}")
    if v1 is not None and duration is not None:
        raise ctx.fail(f"{key}.duration", "give v1 or duration, not both (v0 is fixed)")
    if v1 is None and duration is None:
        if profile == "decelerate":
            v1 = 0.0
        else:
            raise ctx.fail(key, "profile accelerate needs v1 or duration")
    if v1 is None:
        assert duration is not None  # v1 or duration given (checked above)
        v1 = 2 * length / duration - v0
    if profile == "accelerate" and not v1 > v0:
        raise ctx.fail(
            f"{key}.v1" if "v1" in spec else key,
            f"accelerate needs v1 > v0, got v0 = {v0:g}, v1 = {v1:g}",
        )
    if profile == "decelerate" and not (v1 < v0 and v1 >= 0):
        raise ctx.fail(
            f"{key}.v1" if "v1" in spec else key,
            f"decelerate needs 0 ≤ v1 < v0, got v0 = {v0:g}, v1 = {v1:g}",
        )
    duration = 2 * length / (v0 + v1)
    return duration, v0, (v1 - v0) / duration


SEGMENT_KEYS = {
    "line": ("to", "from", "profile", "duration", "speed", "v0", "v1", "load"),
    "arc": ("center", "angle_deg", "from", "profile", "duration", "speed", "v0", "v1", "load"),
    "dwell": ("duration", "from", "load"),
}
#: The keys each segment kind requires, with what they give.
SEGMENT_REQUIRED = {
    "line": {"to": "the end pose"},
    "arc": {"center": "{x: …, y: …} in m", "angle_deg": "signed sweep in deg (360 = full circle)"},
    "dwell": {"duration": "s"},
}


def _segment(
    ctx: _Ctx, item: Any, i: int, pose: FloatArray, v_prev: float, default_load: Load
) -> Segment:
    key0 = f"segments[{i}]"
    if not isinstance(item, Mapping) or len(item) != 1:
        raise ctx.fail(key0, "must be a mapping with exactly one of: line, arc, dwell")
    kind, spec = next(iter(item.items()))
    if kind not in SEGMENT_KEYS:
        raise ctx.fail(f"{key0}.{kind}", "unknown segment kind; valid: line, arc, dwell")
    key = f"{key0}.{kind}"
    spec = _mapping(ctx, spec, key, SEGMENT_KEYS[kind])
    for req, what in SEGMENT_REQUIRED[kind].items():
        if req not in spec:
            raise ctx.fail(f"{key}.{req}", f"required: {what}")
    if "from" in spec:
        given = _pose(ctx, spec["from"], f"{key}.from", pose)
        gap = float(np.max(np.abs(given - pose)))
        if gap > POSITION_TOL:
            raise ctx.fail(
                f"{key}.from",
                f"does not continue the previous segment: start differs "
                f"from the previous end by {gap:.3g} (m or rad)",
            )
    load = _load(ctx, spec["load"], f"{key}.load") if "load" in spec else default_load
    m = ctx.m
    if kind == "dwell":
        duration = _positive(ctx, spec, "duration", key)
        assert duration is not None  # given (checked above)
        if load.normal or load.tangential:
            raise ctx.fail(f"{key}.load", "a dwell has no path: only a constant load is defined")
        return Segment("dwell", pose.copy(), duration, 0.0, 0.0, 0.0, load, delta=np.zeros(m))
    if kind == "line":
        end = _pose(ctx, spec["to"], f"{key}.to", pose)
        delta = end - pose
        lin = ~np.array(ctx.angular)
        length = float(np.linalg.norm(delta[lin]))
        rotation_only = length == 0.0
        if rotation_only:
            length = float(np.linalg.norm(delta))
            if length == 0.0:
                raise ctx.fail(f"{key}.to", "ends where it starts; use dwell to stand still")
            if "duration" not in spec:
                raise ctx.fail(
                    f"{key}.duration", "required for a line that only rotates the platform"
                )
        duration, v0, accel = _speed_profile(ctx, spec, key, length, v_prev, not rotation_only)
        ix, iy = (
            (ctx.coordinates.index("x"), ctx.coordinates.index("y"))
            if {"x", "y"} <= set(ctx.coordinates)
            else (0, min(1, m - 1))
        )
        if load.normal or load.tangential:
            ix, iy = _xy_indices(ctx, f"{key}.load")
            if delta[ix] == 0 and delta[iy] == 0:
                raise ctx.fail(f"{key}.load", "normal/tangential need motion in the xy plane")
        return Segment(
            "line", pose.copy(), duration, v0, accel, length, load, delta=delta, ix=ix, iy=iy
        )
    # arc
    ix, iy = _xy_indices(ctx, key)
    center = _center(ctx, spec["center"], f"{key}.center")
    sweep = math.radians(_number(ctx, spec["angle_deg"], f"{key}.angle_deg"))
    if sweep == 0:
        raise ctx.fail(f"{key}.angle_deg", "must be non-zero")
    rel = np.array([pose[ix], pose[iy]]) - center
    radius = float(np.hypot(*rel))
    if radius <= POSITION_TOL:
        raise ctx.fail(f"{key}.center", "coincides with the start point: radius 0")
    length = radius * abs(sweep)
    duration, v0, accel = _speed_profile(ctx, spec, key, length, v_prev, True)
    return Segment(
        "arc",
        pose.copy(),
        duration,
        v0,
        accel,
        length,
        load,
        center=center,
        radius=radius,
        theta0=float(np.arctan2(rel[1], rel[0])),
        direction=1 if sweep > 0 else -1,
        ix=ix,
        iy=iy,
    )


def _angular_flags(coordinates: Sequence[str], angular: Sequence[bool] | None) -> tuple[bool, ...]:
    if angular is None:
        return tuple(c in ANGULAR_NAMES for c in coordinates)
    if len(angular) != len(coordinates):
        raise ValueError("angular must have one flag per coordinate")
    return tuple(bool(a) for a in angular)


TOP_KEYS = ("time_step", "start", "load", "segments", "circle", "pose")
#: The top-level keys of a timed cycle, each required (and refused with a circle).
TIMED_KEYS = ("time_step", "start", "segments")


def parse_cycle(
    data: Any,
    coordinates: Sequence[str],
    angular: Sequence[bool] | None = None,
    path: str = "<cycle>",
) -> CycleDescription:
    """Validate a cycle given as parsed YAML (see the module docstring).

    Parameters
    ----------
    data
        The parsed document (a mapping).
    coordinates
        The robot's coordinate names, e.g. ``("x", "y", "psi")``.
    angular
        One flag per coordinate (default: names in :data:`ANGULAR_NAMES`).
    path
        File name used in error messages.
    """
    ctx = _Ctx(path, coordinates, _angular_flags(coordinates, angular))
    top = _mapping(ctx, data, "", TOP_KEYS)
    default_load = _load(ctx, top["load"], "load") if "load" in top else Load(np.zeros(ctx.m))
    if "circle" in top:
        for bad in TIMED_KEYS:
            if bad in top:
                raise ctx.fail(bad, "not used with circle (a quasi-static cycle)")
        return _parse_circle(ctx, top, default_load)
    if "pose" in top:
        raise ctx.fail("pose", "only used with circle")
    for req in TIMED_KEYS:
        if req not in top:
            raise ctx.fail(req, "required (or give a quasi-static circle)")
    time_step = _number(ctx, top["time_step"], "time_step")
    if time_step <= 0:
        raise ctx.fail("time_step", f"must be > 0 s, got {time_step:g}")
    pose = _pose(ctx, top["start"], "start", None)
    items = top["segments"]
    if not isinstance(items, list) or not items:
        raise ctx.fail("segments", "must be a non-empty list")
    segments: list[Segment] = []
    v_prev = 0.0
    Xd_prev: FloatArray | None = None  # the first segment may start in motion
    for i, item in enumerate(items):
        seg = _segment(ctx, item, i, pose, v_prev, default_load)
        X0, Xd0, _ = seg.evaluate(np.zeros(1))
        jump = 0.0 if Xd_prev is None else float(np.linalg.norm(Xd0[0] - Xd_prev))
        if Xd_prev is not None and jump > VELOCITY_TOL * (1 + float(np.linalg.norm(Xd_prev))):
            kind = next(iter(item))
            raise ctx.fail(
                f"segments[{i}].{kind}",
                f"velocity jumps at the start (from {np.round(Xd_prev, 6).tolist()} to "
                f"{np.round(Xd0[0], 6).tolist()}, coordinates {', '.join(ctx.coordinates)}): "
                "match the previous end speed and direction, or stop before a corner",
            )
        X1, Xd1, _ = seg.evaluate(np.array([seg.duration]))
        pose, Xd_prev = X1[0], Xd1[0]
        v_prev = seg.end_speed if seg.kind != "dwell" else 0.0
        segments.append(seg)
    total = sum(s.duration for s in segments)
    if total / time_step > MAX_SAMPLES:
        raise ctx.fail("time_step", f"gives {total / time_step:.3g} samples (> {MAX_SAMPLES})")
    return CycleDescription(ctx.coordinates, time_step, tuple(segments))


def _parse_circle(ctx: _Ctx, top: Mapping[str, Any], load: Load) -> CycleDescription:
    key = "circle"
    spec = _mapping(ctx, top["circle"], key, CIRCLE_KEYS)
    ix, iy = _xy_indices(ctx, key)
    for req in CIRCLE_REQUIRED:
        if req not in spec:
            raise ctx.fail(f"{key}.{req}", "required")
    center = _center(ctx, spec["center"], f"{key}.center")
    radius = _positive(ctx, spec, "radius", key)
    points = spec["points"]
    if isinstance(points, bool) or not isinstance(points, int) or points < 1:
        raise ctx.fail(f"{key}.points", f"must be an integer ≥ 1, got {describe_value(points)}")
    if points > MAX_SAMPLES:
        raise ctx.fail(f"{key}.points", f"must be at most {MAX_SAMPLES}, got {points}")
    phase = math.radians(_number(ctx, spec.get("start_angle_deg", 0), f"{key}.start_angle_deg"))
    base = np.zeros(ctx.m)
    if "pose" in top:
        base = _pose(ctx, top["pose"], "pose", base)
        if any(k in top["pose"] for k in ("x", "y")):
            raise ctx.fail("pose", "x and y come from the circle")
    th = phase + 2 * np.pi * np.arange(points) / points
    X = np.broadcast_to(base, (points, ctx.m)).copy()
    X[:, ix] = center[0] + radius * np.cos(th)
    X[:, iy] = center[1] + radius * np.sin(th)
    F = np.broadcast_to(load.constant, (points, ctx.m)).copy()
    # normal toward the centre, tangent counter-clockwise
    F[:, ix] += -load.normal * np.cos(th) - load.tangential * np.sin(th)
    F[:, iy] += -load.normal * np.sin(th) + load.tangential * np.cos(th)
    return CycleDescription(ctx.coordinates, None, (), circle_points=X, circle_load=F)


def sample_cycle(description: CycleDescription) -> CycleSamples:
    """Sample a cycle at ``time_step`` (t = 0, dt, 2dt, …, and the end time), exact derivatives."""
    m = len(description.coordinates)
    if description.circle_points is not None:
        assert description.circle_load is not None  # a circle has both
        P = description.circle_points.shape[0]
        return CycleSamples(
            t=np.arange(P, dtype=float),
            X=description.circle_points.copy(),
            Xd=np.zeros((P, m)),
            Xdd=np.zeros((P, m)),
            F_e=description.circle_load.copy(),
            segment=np.zeros(P, dtype=np.int64),
            coordinates=description.coordinates,
            quasi_static=True,
        )
    dt = description.time_step
    assert dt is not None  # timed cycles have a step (circles returned above)
    total = description.duration
    n_steps = int(math.floor(total / dt + TIME_TOL))
    t: FloatArray = np.arange(n_steps + 1, dtype=np.float64) * dt
    if total - t[-1] > TIME_TOL * dt:
        t = np.append(t, total)
    else:
        t[-1] = min(t[-1], total)
    starts = np.cumsum([0.0] + [s.duration for s in description.segments[:-1]])
    which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)
    P = t.shape[0]
    X = np.empty((P, m))
    Xd = np.empty((P, m))
    Xdd = np.empty((P, m))
    F = np.empty((P, m))
    for i, seg in enumerate(description.segments):
        sel = which == i
        if not np.any(sel):
            continue
        tau = np.clip(t[sel] - starts[i], 0.0, seg.duration)
        X[sel], Xd[sel], Xdd[sel] = seg.evaluate(tau)
        F[sel] = seg.external_load(tau)
    return CycleSamples(
        t=t,
        X=X,
        Xd=Xd,
        Xdd=Xdd,
        F_e=F,
        segment=which.astype(np.int64),
        coordinates=description.coordinates,
        quasi_static=False,
    )


def read_cycle(
    path: str | Path, coordinates: Sequence[str], angular: Sequence[bool] | None = None
) -> CycleDescription:
    """Read and validate a YAML cycle file (see the module docstring).

    The file is read by :func:`rpmap.inputfile.read_yaml_file`: special files, more than
    1 MiB, non-UTF-8 bytes, alias bombs, deep nesting and duplicate keys are refused.
    """
    data, _ = read_yaml_file(path)
    return parse_cycle(data, coordinates, angular, path=str(path))


def read_cycle_csv(
    path: str | Path, coordinates: Sequence[str], angular: Sequence[bool] | None = None
) -> CycleSamples:
    """Read a sampled cycle from CSV (columns in the module docstring; angles in deg)."""
    p = str(path)
    flags = _angular_flags(coordinates, angular)
    names = [c + "_deg" if a else c for c, a in zip(coordinates, flags, strict=True)]
    groups = {
        "pos": names,
        "vel": ["d" + n for n in names],
        "acc": ["dd" + n for n in names],
        "load": ["Fe_" + c for c in coordinates],
    }
    valid = ["t", *names, *groups["vel"], *groups["acc"], *groups["load"]]
    text = read_text_file(path, MAX_CSV_BYTES)
    rows = []
    for row in csv.reader(io.StringIO(text, newline="")):
        if row and any(c.strip() for c in row):
            rows.append(row)
            if len(rows) > MAX_SAMPLES + 1:
                raise RobotFileError(p, "", f"more than {MAX_SAMPLES} samples")
    if not rows:
        raise RobotFileError(p, "", "empty CSV file")
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h not in valid:
            raise RobotFileError(p, f"column {h}", f"unknown column; valid: {', '.join(valid)}")
    if len(set(header)) != len(header):
        raise RobotFileError(p, "header", "duplicate column names")
    for req in ["t", *names]:
        if req not in header:
            raise RobotFileError(p, f"column {req}", "required")
    for g in ("vel", "acc"):
        present = [c for c in groups[g] if c in header]
        if present and len(present) != len(names):
            missing = [c for c in groups[g] if c not in header]
            raise RobotFileError(p, f"column {missing[0]}", "give all derivative columns or none")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise RobotFileError(
                p, f"row {r + 2}", f"has {len(row)} fields, header has {len(header)}"
            )
        for c, cell in enumerate(row):
            try:
                data[r, c] = float(cell)
            except ValueError as e:
                raise RobotFileError(
                    p, f"row {r + 2}, column {header[c]}", f"not a number: {describe_value(cell)}"
                ) from e
    if data.shape[0] == 0:
        raise RobotFileError(p, "", "no data rows")
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise RobotFileError(p, f"row {r + 2}, column {header[c]}", "must be finite")
    col = {h: data[:, i] for i, h in enumerate(header)}
    t = col["t"]
    if np.any(np.diff(t) <= 0):
        r = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 3
        raise RobotFileError(p, f"row {r}, column t", "times must increase strictly")
    P, m = t.shape[0], len(names)
    scale = np.array([math.pi / 180 if a else 1.0 for a in flags])

    def block(cols: list[str]) -> FloatArray:
        if cols[0] not in col:
            return np.zeros((P, m))
        return np.stack([col[c] for c in cols], axis=1) * scale[None, :]

    X, Xd, Xdd = block(groups["pos"]), block(groups["vel"]), block(groups["acc"])
    F = np.stack([col.get(c, np.zeros(P)) for c in groups["load"]], axis=1)
    quasi = "d" + names[0] not in col and "dd" + names[0] not in col
    return CycleSamples(
        t=t,
        X=X,
        Xd=Xd,
        Xdd=Xdd,
        F_e=F,
        segment=np.zeros(P, dtype=np.int64),
        coordinates=tuple(coordinates),
        quasi_static=quasi,
    )


def load_cycle(
    path: str | Path, coordinates: Sequence[str], angular: Sequence[bool] | None = None
) -> CycleSamples:
    """Read a cycle file (``.csv`` → :func:`read_cycle_csv`, else YAML) and sample it."""
    if str(path).lower().endswith(".csv"):
        return read_cycle_csv(path, coordinates, angular)
    return sample_cycle(read_cycle(path, coordinates, angular))
