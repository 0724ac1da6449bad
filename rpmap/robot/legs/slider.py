"""Slider leg (PR / PS chain): a linear drive moving a slider along a fixed guide, a rod of fixed
length to the platform point.

YAML keys (besides the common ones): ``direction`` (the guide, any non-zero vector, normalised)
and ``length`` (m, required), ``branch`` (+1 / -1, default -1), ``stroke`` ([min, max] m,
default unlimited). Planar and spatial platforms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rpmap.robot.legs.base import (
    BoolArray,
    Constraint,
    FloatArray,
    Leg,
    LegDrawing,
    branch_schema,
    branch_value,
    register_leg_kind,
    stroke_schema,
    stroke_value,
)
from rpmap.robot.motion import (
    BodyMotion,
    DriveMotion,
    PointMotion,
    rod_motion,
    translating_motion,
)
from rpmap.robot.platform import PlatformKind
from rpmap.robot.schema import Node, number_schema, vector_schema


@register_leg_kind
@dataclass(frozen=True)
class SliderLeg(Leg):
    """Linear drive moving a slider along a fixed guide, a rod of length L to the platform point.

    φ is the slider position along the guide from ``base`` in the unit direction ``direction``, m.
    ``branch`` = +1 puts the slider ahead of the platform point's projection on the guide,
    −1 behind it. Optional ``stroke`` (min, max) limits φ. Closure: ``F = |p − B − φ g|² − L²``.
    """

    direction: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0]))
    length: float = 1.0
    branch: int = -1
    stroke: tuple[float, float] = (-np.inf, np.inf)

    kind = "slider"
    yaml_keys = frozenset({"direction", "length", "branch", "stroke"})
    yaml_required = frozenset({"direction", "length"})
    drive_unit = "m"
    force_unit = "N"
    link_names = ("slider", "rod")
    link_joints = {"slider": ("slider",), "rod": ("slider", "platform")}
    kernel_code = 1

    @classmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> SliderLeg:
        cls.require_keys(fields, node)
        direction = fields["direction"].vector(platform.dim)
        norm = np.linalg.norm(direction)
        if norm == 0:
            raise fields["direction"].error("must be a non-zero vector")
        return cls(
            **common,
            direction=direction / norm,
            length=fields["length"].number("m", positive=True),
            branch=branch_value(fields["branch"]) if "branch" in fields else -1,
            stroke=stroke_value(fields["stroke"]) if "stroke" in fields else (-np.inf, np.inf),
        )

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        return {
            "direction": vector_schema(platform.dim, note="guide direction (normalised), not zero"),
            "length": number_schema("m", "rod", positive=True),
            "branch": branch_schema(
                "+1: slider ahead of the platform point's projection on the guide; −1 (default)"
            ),
            "stroke": stroke_schema("[min, max] along the guide (optional)"),
        }

    def solve(self, p: FloatArray) -> tuple[FloatArray, BoolArray]:
        d = p - self.base
        along = d @ self.direction
        across2 = np.einsum("pi,pi->p", d, d) - along**2
        disc = self.length**2 - across2
        ok = disc >= 0
        phi = along + self.branch * np.sqrt(np.where(ok, disc, 0.0))
        ok &= (phi >= self.stroke[0]) & (phi <= self.stroke[1])
        return np.where(ok, phi, np.nan), ok

    def constraint(self, phi: FloatArray, p: FloatArray) -> Constraint:
        g = self.direction
        u = p - self.base - phi[:, None] * g
        P, d = p.shape
        return Constraint(
            F_phi=-2 * (u @ g),
            F_phiphi=np.full(P, 2.0),
            F_p=2 * u,
            F_phip=np.broadcast_to(-2 * g, (P, d)),
            F_pp=np.broadcast_to(2 * np.eye(d), (P, d, d)),
        )

    def scale(self) -> float:
        return self.length

    def joints(self, phi: FloatArray, p: FloatArray) -> dict[str, FloatArray]:
        slider = self.base + phi[:, None] * self.direction
        return {"base": np.broadcast_to(self.base, p.shape), "slider": slider, "platform": p}

    def link_motions(
        self, drive: DriveMotion, platform_point: PointMotion, Xd: FloatArray
    ) -> list[BodyMotion]:
        """The slider translates along the guide; the rod is a slender link from the slider to
        the platform point."""
        g = self.direction
        slider_point = PointMotion(
            self.base + drive.phi[:, None] * g,
            g[None, :, None] * drive.phi_X[:, None, :],
            g[None, :] * drive.bias[:, None],
        )
        bodies = []
        if (slider := self.links.get("slider")) is not None:
            bodies.append(translating_motion(slider.mass, slider_point))
        if (rod := self.links.get("rod")) is not None:
            bodies.append(rod_motion(rod.mass, rod.inertia, slider_point, platform_point, Xd))
        return bodies

    def drawing(self, phi: float, p: FloatArray) -> LegDrawing:
        """The chain and the guide over the stroke (from 0 to max(1 m, φ) where unlimited)."""
        chain = super().drawing(phi, p).chain
        lo, hi = (
            s if np.isfinite(s) else fallback
            for s, fallback in zip(self.stroke, (0.0, max(1.0, phi)))
        )
        guide = np.array([self.base + lo * self.direction, self.base + hi * self.direction])
        return LegDrawing(chain=chain, guides=guide[None])

    def kernel_params(self) -> tuple[float, ...]:
        """The row ``params[k]`` of :func:`slider_kernel`: direction (3 components, zero-padded),
        length (m), branch, stroke min, max (m)."""
        g = np.zeros(3)
        g[: self.dim] = self.direction
        return (*g, self.length, float(self.branch), *self.stroke)


def slider_kernel(d, dim, params, k, Fp):
    """One pose of leg k, a :class:`SliderLeg`, for the compiled kinematics: ``d`` (3,) = p − B
    m, ``params[k]`` = :meth:`SliderLeg.kernel_params`; writes ∂F/∂p into ``Fp`` (3,) where the
    leg closes and returns (closes, ∂F/∂φ): the arithmetic of ``solve`` and ``constraint``."""
    along = 0.0
    dd = 0.0
    for i in range(dim):
        along += d[i] * params[k, i]
        dd += d[i] * d[i]
    disc = params[k, 3] ** 2 - (dd - along**2)
    ok = disc >= 0.0
    F_phi = 1.0
    phi = 0.0
    if ok:
        phi = along + params[k, 4] * math.sqrt(disc)
        ok = params[k, 5] <= phi <= params[k, 6]
    if ok:
        ug = 0.0
        for i in range(dim):
            ui = d[i] - phi * params[k, i]
            ug += ui * params[k, i]
            Fp[i] = 2 * ui
        F_phi = -2 * ug
    return ok, F_phi
