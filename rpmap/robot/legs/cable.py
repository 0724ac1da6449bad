"""Cable leg: a straight cable from a base exit point (``base``, A) to its platform anchor
(``anchor``, b), wound by a winch; the drive coordinate is the cable's length, the drive force its
tension, and a cable can only pull.

YAML keys (besides the common ones): ``EA`` (N, optional): the cable's axial stiffness, giving the
drive stiffness k_φ = EA / L at length L (in place of ``k_phi``). ``sign`` may only be +1 (the
default for a cable). Planar and spatial platforms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rpmap.robot.legs.base import FloatArray, register_leg_kind
from rpmap.robot.legs.telescopic import TelescopicLeg
from rpmap.robot.platform import PlatformKind
from rpmap.robot.schema import Node, number_schema


@register_leg_kind
@dataclass(frozen=True)
class CableLeg(TelescopicLeg):
    """Straight massless cable: φ = L = |p − A| (m), p = r + R b the anchor in the base frame;
    closure ``F = φ² − |p − A|²`` as a telescopic leg's.

    Sign convention (rpmap's statics ``J⁺ᵀ T = F_e``, F_e the load the environment puts on the
    platform): the drive's force on the platform is ``−J⁺ᵀ T``, and for this leg
    ``J⁺ᵀ = ∂L/∂X`` points the way that lengthens the cable, so a positive T pulls the platform
    towards the exit point. Example: a point mass m hanging from a cable straight above it,
    F_e = (0, 0, −m g), J⁺ = ∂L/∂p = (0, 0, −1), hence T = m g > 0. The tension is T and the
    sign of a cable is fixed to +1 (``fixed_sign``): T_min ≤ T ≤ T_max with T_min > 0.
    """

    EA: float = 0.0  # N; 0: not given (the drive stiffness is k_phi)

    kind = "cable"
    yaml_keys = frozenset({"EA"})
    link_names = ()
    link_joints = {}
    kernel_code = 4

    @classmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> CableLeg:
        if common["fixed_sign"] == -1:
            raise fields["sign"].error("a cable can only pull: its sign is +1")
        return cls(
            **{**common, "fixed_sign": 1},
            EA=fields["EA"].number("N", positive=True) if "EA" in fields else 0.0,
        )

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        return {
            "EA": number_schema(
                "N", "axial stiffness: k_phi = EA / L at length L (optional)", positive=True
            )
        }

    def drive_stiffness(self, phi: FloatArray) -> FloatArray:
        """EA / L (N/m) at the lengths φ (P,) when EA is given, else k_phi."""
        if self.EA > 0:
            return self.EA / phi
        return super().drive_stiffness(phi)

    def kernel_params(self) -> tuple[float, ...]:
        """The row ``params[k]`` of the telescopic kernel: no length limits (0, ∞)."""
        return (0.0, math.inf)


__all__ = ["CableLeg"]
