"""Spatial rotary leg (RUS / RSS chain): a drive on the base turning a crank l1 about a fixed axis
in 3-D, a rod l2 on spherical (or universal) joints to the platform point.

YAML keys (besides the common ones): ``l1``, ``l2`` (m, required), ``axis`` (the drive axis, a
3-vector, required; normalised), ``zero`` (the crank's direction at φ = 0, a 3-vector; its part
perpendicular to the axis is used, normalised; default: the base x axis, or y when the axis is
along x), ``branch`` (+1 / -1, default +1). Spatial and point3d platforms only.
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
)
from rpmap.robot.motion import BodyMotion, DriveMotion, PointMotion, fixed_point, rod_motion
from rpmap.robot.platform import PlatformKind
from rpmap.robot.schema import Node, number_schema, vector_schema

#: A zero direction whose part perpendicular to the axis is shorter than this (relative) is
#: refused: the crank's plane would be ill-defined.
MIN_ZERO_PERPENDICULAR = 1e-6


@register_leg_kind
@dataclass(frozen=True)
class SpatialRotaryLeg(Leg):
    """Rotary drive on the base turning a crank (l1) about the unit axis a through the base point
    B; a rod (l2) joins the crank's end (the elbow) to the platform point p.

    φ is the crank angle about a (right hand), rad, from the zero direction u ⟂ a; with
    v = a × u the crank points along ``e(φ) = cos φ u + sin φ v``. ``branch`` = +1 puts the
    crank counter-clockwise (about a) of the projection of p − B on the crank's plane, −1
    clockwise. Closure: ``F = |p − B − l1 e(φ)|² − l2²``; with d = p − B it reads
    ``α cos φ + β sin φ = γ``, α = d·u, β = d·v, γ = (|d|² + l1² − l2²) / (2 l1), solved by
    ``φ = atan2(β, α) + branch · acos(γ / hypot(α, β))``.
    """

    l1: float = 1.0
    l2: float = 1.0
    branch: int = 1
    axis: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    zero: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    kind = "rotary3d"
    yaml_keys = frozenset({"l1", "l2", "branch", "axis", "zero"})
    yaml_required = frozenset({"l1", "l2", "axis"})
    platform_dims = frozenset({3})
    drive_unit = "rad"
    force_unit = "N m"
    link_names = ("crank", "rod")
    link_joints = {"crank": ("base", "elbow"), "rod": ("elbow", "platform")}
    kernel_code = 3

    @classmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> SpatialRotaryLeg:
        cls.require_keys(fields, node)
        axis = fields["axis"].vector(3)
        norm = np.linalg.norm(axis)
        if norm == 0:
            raise fields["axis"].error("must be a non-zero vector")
        axis = axis / norm
        if "zero" in fields:
            zero = fields["zero"].vector(3)
        else:
            zero = np.array([0.0, 1.0, 0.0]) if abs(axis[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        perpendicular = zero - (zero @ axis) * axis
        size = np.linalg.norm(perpendicular)
        if size <= MIN_ZERO_PERPENDICULAR * max(float(np.linalg.norm(zero)), 1.0):
            raise fields["zero" if "zero" in fields else "axis"].error(
                f"the zero direction {zero.tolist()} must not be parallel to the axis "
                f"{axis.tolist()}"
            )
        return cls(
            **common,
            l1=fields["l1"].number("m", positive=True),
            l2=fields["l2"].number("m", positive=True),
            branch=branch_value(fields["branch"]) if "branch" in fields else 1,
            axis=axis,
            zero=perpendicular / size,
        )

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        return {
            "l1": number_schema("m", "crank", positive=True),
            "l2": number_schema("m", "rod", positive=True),
            "branch": branch_schema("+1 (default) or −1: the assembly branch"),
            "axis": vector_schema(3, note="the drive axis (normalised), not zero"),
            "zero": vector_schema(
                3,
                note="the crank's direction at φ = 0, its part perpendicular to the axis (default "
                "the base x axis, y for an axis along x)",
            ),
        }

    @property
    def v(self) -> FloatArray:
        """v = a × u (3,): e(π/2)."""
        return np.cross(self.axis, self.zero)

    def _e(self, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """e(φ) and e'(φ), each (P, 3)."""
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        u, v = self.zero, self.v
        return c * u + s * v, c * v - s * u

    def solve(self, p: FloatArray) -> tuple[FloatArray, BoolArray]:
        d = p - self.base
        alpha = d @ self.zero
        beta = d @ self.v
        rho = np.hypot(alpha, beta)
        gamma = (np.einsum("pi,pi->p", d, d) + self.l1**2 - self.l2**2) / (2 * self.l1)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = gamma / rho
        ok = (rho > 0) & (np.abs(c) <= 1.0)
        phi = np.arctan2(beta, alpha) + self.branch * np.arccos(np.clip(c, -1, 1))
        phi = np.where(ok, np.angle(np.exp(1j * phi)), np.nan)
        return phi, ok

    def constraint(self, phi: FloatArray, p: FloatArray) -> Constraint:
        e, de = self._e(phi)
        w = p - self.base - self.l1 * e
        P = p.shape[0]
        return Constraint(
            F_phi=-2 * self.l1 * np.einsum("pi,pi->p", w, de),
            F_phiphi=2 * self.l1**2 + 2 * self.l1 * np.einsum("pi,pi->p", w, e),
            F_p=2 * w,
            F_phip=-2 * self.l1 * de,
            F_pp=np.broadcast_to(2 * np.eye(3), (P, 3, 3)),
        )

    def scale(self) -> float:
        return self.l1 * self.l2

    def joints(self, phi: FloatArray, p: FloatArray) -> dict[str, FloatArray]:
        """Points of the chain, each (P, 3): drive (base), elbow, platform point."""
        elbow = self.base + self.l1 * self._e(phi)[0]
        return {"base": np.broadcast_to(self.base, p.shape), "elbow": elbow, "platform": p}

    def link_motions(
        self, drive: DriveMotion, platform_point: PointMotion, Xd: FloatArray
    ) -> list[BodyMotion]:
        """The crank is a slender link from the drive to the elbow turning about the drive axis
        (centre of mass at l1/2; ``inertia`` about its centre, about axes perpendicular to the
        crank, which include the drive axis); the rod is a slender link from the elbow to the
        platform point."""
        e, de = self._e(drive.phi)
        elbow = PointMotion(
            self.base + self.l1 * e,
            self.l1 * de[:, :, None] * drive.phi_X[:, None, :],
            self.l1 * (de * drive.bias[:, None] - e * drive.rate[:, None] ** 2),
        )
        bodies = []
        if (crank := self.links.get("crank")) is not None:
            P, m = drive.phi_X.shape
            base = fixed_point(self.base, P, m)
            bodies.append(rod_motion(crank.mass, crank.inertia, base, elbow, Xd))
        if (rod := self.links.get("rod")) is not None:
            bodies.append(rod_motion(rod.mass, rod.inertia, elbow, platform_point, Xd))
        return bodies

    def drawing(self, phi: float, p: FloatArray) -> LegDrawing:
        """The chain drive → elbow → platform point, and the drive axis (length l1) as a guide."""
        joints = self.joints(np.array([phi]), p[None])
        chain = np.array([point[0] for point in joints.values()])
        half = 0.5 * self.l1 * self.axis
        return LegDrawing(chain=chain, guides=np.array([[self.base - half, self.base + half]]))

    def kernel_params(self) -> tuple[float, ...]:
        """The row ``params[k]`` of :func:`rotary3d_kernel`: l1, l2 (m), branch, u (3), v (3)."""
        return (self.l1, self.l2, float(self.branch), *self.zero, *self.v)


def rotary3d_kernel(d, dim, params, k, Fp):
    """One pose of leg k, a :class:`SpatialRotaryLeg`, for the compiled kinematics: ``d`` (3,) =
    p − B m, ``params[k]`` = :meth:`SpatialRotaryLeg.kernel_params`; writes ∂F/∂p into ``Fp``
    (3,) where the leg closes and returns (closes, ∂F/∂φ): the arithmetic of ``solve`` and
    ``constraint``."""
    l1 = params[k, 0]
    l2 = params[k, 1]
    alpha = d[0] * params[k, 3] + d[1] * params[k, 4] + d[2] * params[k, 5]
    beta = d[0] * params[k, 6] + d[1] * params[k, 7] + d[2] * params[k, 8]
    rho = math.hypot(alpha, beta)
    ok = rho > 0.0
    F_phi = 1.0
    cc = 0.0
    if ok:
        gamma = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] + l1**2 - l2**2) / (2 * l1)
        cc = gamma / rho
        ok = abs(cc) <= 1.0
    if ok:
        phi = math.atan2(beta, alpha) + params[k, 2] * math.acos(cc)
        phi = math.atan2(math.sin(phi), math.cos(phi))
        c, s = math.cos(phi), math.sin(phi)
        F_phi = 0.0
        for i in range(3):
            e = c * params[k, 3 + i] + s * params[k, 6 + i]
            de = c * params[k, 6 + i] - s * params[k, 3 + i]
            w = d[i] - l1 * e
            F_phi += w * de
            Fp[i] = 2 * w
        F_phi = -2 * l1 * F_phi
    return ok, F_phi
