"""Rotary leg (planar RR chain): a drive on the base turning a crank l1, a rod l2 to the platform.

YAML keys (besides the common ones): ``l1``, ``l2`` (m, required), ``branch`` (+1 / -1, default
+1). Planar platforms only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rpmap.robot.legs.base import (
    BoolArray,
    Constraint,
    FloatArray,
    Leg,
    branch_schema,
    branch_value,
    register_leg_kind,
)
from rpmap.robot.motion import BodyMotion, DriveMotion, PointMotion, rod_motion
from rpmap.robot.platform import PlatformKind
from rpmap.robot.schema import Node, number_schema


@register_leg_kind
@dataclass(frozen=True)
class RotaryLeg(Leg):
    """Rotary drive on the base turning a crank (l1) joined by a rod (l2) to the platform point.

    φ is the crank angle from the base x axis, counter-clockwise, rad. ``branch`` = +1 puts the
    crank counter-clockwise of the line from the drive to the platform point, −1 clockwise.
    Closure: ``F = |p − B − l1 e(φ)|² − l2²`` with ``e(φ) = (cos φ, sin φ)``.
    """

    l1: float = 1.0
    l2: float = 1.0
    branch: int = 1

    kind = "rotary"
    yaml_keys = frozenset({"l1", "l2", "branch"})
    yaml_required = frozenset({"l1", "l2"})
    drive_unit = "rad"
    force_unit = "N m"
    link_names = ("crank", "rod")
    link_joints = {"crank": ("base", "elbow"), "rod": ("elbow", "platform")}
    kernel_code = 0
    platform_dims = frozenset({2})

    @classmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> RotaryLeg:
        cls.require_keys(fields, node)
        return cls(
            **common,
            l1=fields["l1"].number("m", positive=True),
            l2=fields["l2"].number("m", positive=True),
            branch=branch_value(fields["branch"]) if "branch" in fields else 1,
        )

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        return {
            "l1": number_schema("m", "crank", positive=True),
            "l2": number_schema("m", "rod", positive=True),
            "branch": branch_schema(
                "+1 (default): crank counter-clockwise of the drive → platform line; −1"
            ),
        }

    def solve(self, p: FloatArray) -> tuple[FloatArray, BoolArray]:
        d = p - self.base
        rho = np.hypot(d[:, 0], d[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            c = (rho**2 + self.l1**2 - self.l2**2) / (2 * self.l1 * rho)
        ok = (rho > 0) & (np.abs(c) <= 1.0)
        phi = np.arctan2(d[:, 1], d[:, 0]) + self.branch * np.arccos(np.clip(c, -1, 1))
        phi = np.where(ok, np.angle(np.exp(1j * phi)), np.nan)
        return phi, ok

    def constraint(self, phi: FloatArray, p: FloatArray) -> Constraint:
        e = np.stack([np.cos(phi), np.sin(phi)], -1)
        de = np.stack([-np.sin(phi), np.cos(phi)], -1)
        u = p - self.base - self.l1 * e
        P = p.shape[0]
        return Constraint(
            F_phi=-2 * self.l1 * np.einsum("pi,pi->p", u, de),
            F_phiphi=2 * self.l1**2 + 2 * self.l1 * np.einsum("pi,pi->p", u, e),
            F_p=2 * u,
            F_phip=-2 * self.l1 * de,
            F_pp=np.broadcast_to(2 * np.eye(2), (P, 2, 2)),
        )

    def scale(self) -> float:
        return self.l1 * self.l2

    def joints(self, phi: FloatArray, p: FloatArray) -> dict[str, FloatArray]:
        """Points of the chain, each (P, 2): drive (base), elbow, platform point."""
        elbow = self.base + self.l1 * np.stack([np.cos(phi), np.sin(phi)], -1)
        return {"base": np.broadcast_to(self.base, p.shape), "elbow": elbow, "platform": p}

    def link_motions(
        self, drive: DriveMotion, platform_point: PointMotion, Xd: FloatArray
    ) -> list[BodyMotion]:
        """The crank turns with φ about the drive, centre of mass at l1/2, ``inertia`` about it;
        the rod is a slender link from the elbow to the platform point."""
        phi = drive.phi
        e = np.stack([np.cos(phi), np.sin(phi)], -1)
        de = np.stack([-np.sin(phi), np.cos(phi)], -1)
        bodies = []
        if (crank := self.links.get("crank")) is not None:
            centre = self._on_crank(0.5 * self.l1, e, de, drive)
            bodies.append(
                BodyMotion(
                    crank.mass,
                    np.full(phi.shape[0], crank.inertia),
                    centre.A,
                    centre.alpha,
                    drive.phi_X[:, None, :],
                    drive.bias[:, None],
                )
            )
        if (rod := self.links.get("rod")) is not None:
            elbow = self._on_crank(self.l1, e, de, drive)
            bodies.append(rod_motion(rod.mass, rod.inertia, elbow, platform_point, Xd))
        return bodies

    def _on_crank(self, r: float, e, de, drive: DriveMotion) -> PointMotion:
        """The point at distance r (m) along the crank: e, de = e(φ), e'(φ) (P, 2)."""
        return PointMotion(
            self.base + r * e,
            r * de[:, :, None] * drive.phi_X[:, None, :],
            r * (de * drive.bias[:, None] - e * drive.rate[:, None] ** 2),
        )

    def kernel_params(self) -> tuple[float, ...]:
        """The row ``params[k]`` of :func:`rotary_kernel`: l1, l2 (m), branch."""
        return (self.l1, self.l2, float(self.branch))


def rotary_kernel(d, dim, params, k, Fp):
    """One pose of leg k, a :class:`RotaryLeg`, for the compiled kinematics: ``d`` (3,) = p − B
    m, ``params[k]`` = :meth:`RotaryLeg.kernel_params`; writes ∂F/∂p into ``Fp`` (3,) where the
    leg closes and returns (closes, ∂F/∂φ): the arithmetic of ``solve`` and ``constraint``."""
    l1 = params[k, 0]
    l2 = params[k, 1]
    rho = math.hypot(d[0], d[1])
    ok = rho > 0.0
    F_phi = 1.0
    cc = 0.0
    if ok:
        cc = (rho**2 + l1**2 - l2**2) / (2 * l1 * rho)
        ok = abs(cc) <= 1.0
    if ok:
        phi = math.atan2(d[1], d[0]) + params[k, 2] * math.acos(cc)
        phi = math.atan2(math.sin(phi), math.cos(phi))
        e0, e1 = math.cos(phi), math.sin(phi)
        u0 = d[0] - l1 * e0
        u1 = d[1] - l1 * e1
        F_phi = -2 * l1 * (u0 * -e1 + u1 * e0)
        Fp[0] = 2 * u0
        Fp[1] = 2 * u1
    return ok, F_phi
