"""Telescopic leg (planar RPR, spatial UPS): a linear drive whose length is the distance from its
base point to the platform point.

YAML keys (besides the common ones): ``stroke`` ([min, max] m, default [0, unlimited]). Planar and
spatial platforms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from rpmap.robot.legs.base import (
    BoolArray,
    Constraint,
    FloatArray,
    Leg,
    register_leg_kind,
    stroke_schema,
    stroke_value,
)
from rpmap.robot.motion import BodyMotion, DriveMotion, PointMotion, fixed_point, rod_motion
from rpmap.robot.platform import PlatformKind
from rpmap.robot.schema import Node


@register_leg_kind
@dataclass(frozen=True)
class TelescopicLeg(Leg):
    """Telescopic linear drive: φ is the distance from the base point to the platform point, m
    (planar RPR, spatial UPS). Optional ``stroke`` (min, max). Closure: ``F = φ² − |p − B|²``."""

    stroke: tuple[float, float] = (0.0, np.inf)

    kind = "telescopic"
    yaml_keys = frozenset({"stroke"})
    drive_unit = "m"
    force_unit = "N"
    link_names: ClassVar[tuple[str, ...]] = ("rod",)
    link_joints = {"rod": ("base", "platform")}
    kernel_code = 2

    @classmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> TelescopicLeg:
        return cls(
            **common,
            stroke=stroke_value(fields["stroke"]) if "stroke" in fields else (0.0, np.inf),
        )

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        return {"stroke": stroke_schema("[min, max] leg length (optional)")}

    def solve(self, p: FloatArray) -> tuple[FloatArray, BoolArray]:
        phi = np.linalg.norm(p - self.base, axis=-1)
        ok = (phi > 0) & (phi >= self.stroke[0]) & (phi <= self.stroke[1])
        return np.where(ok, phi, np.nan), ok

    def constraint(self, phi: FloatArray, p: FloatArray) -> Constraint:
        P, d = p.shape
        return Constraint(
            F_phi=2 * phi,
            F_phiphi=np.full(P, 2.0),
            F_p=-2 * (p - self.base),
            F_phip=np.zeros((P, d)),
            F_pp=np.broadcast_to(-2 * np.eye(d), (P, d, d)),
        )

    def scale(self) -> float:
        return 1.0

    def joints(self, phi: FloatArray, p: FloatArray) -> dict[str, FloatArray]:
        return {"base": np.broadcast_to(self.base, p.shape), "platform": p}

    def link_motions(
        self, drive: DriveMotion, platform_point: PointMotion, Xd: FloatArray
    ) -> list[BodyMotion]:
        """The two tubes lumped into one slender rod from the base point to the platform point
        (its inertia held constant as it extends)."""
        if (rod := self.links.get("rod")) is None:
            return []
        P, m = drive.phi_X.shape
        base = fixed_point(self.base, P, m)
        return [rod_motion(rod.mass, rod.inertia, base, platform_point, Xd)]

    def kernel_params(self) -> tuple[float, ...]:
        """The row ``params[k]`` of :func:`telescopic_kernel`: stroke min, max (m)."""
        return self.stroke


def telescopic_kernel(d, dim, params, k, Fp):
    """One pose of leg k, a :class:`TelescopicLeg`, for the compiled kinematics: ``d`` (3,) =
    p − B m, ``params[k]`` = :meth:`TelescopicLeg.kernel_params`; writes ∂F/∂p into ``Fp`` (3,)
    where the leg closes and returns (closes, ∂F/∂φ): the arithmetic of ``solve`` and
    ``constraint``."""
    dd = 0.0
    for i in range(dim):
        dd += d[i] * d[i]
    phi = math.sqrt(dd)
    ok = phi > 0.0 and params[k, 0] <= phi <= params[k, 1]
    F_phi = 1.0
    if ok:
        F_phi = 2 * phi
        for i in range(dim):
            Fp[i] = -2 * d[i]
    return ok, F_phi
