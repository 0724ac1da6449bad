"""The robot: a platform kind, its legs with their drives, inertias and the default workspace grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rpmap.robot.legs import Leg, LinkBody
from rpmap.robot.platform import PlatformKind


@dataclass(frozen=True)
class GridAxis:
    """One coordinate of a grid: its name, its values (m, or rad for angular axes)."""

    name: str
    values: np.ndarray
    angular: bool

    @property
    def unit(self) -> str:
        return "rad" if self.angular else "m"


@dataclass(frozen=True)
class PlatformBody:
    """Platform inertia: mass [kg], centre of mass in the platform frame [m], inertia about the
    centre of mass [kg·m²]: scalar (planar), or (3, 3) in the platform frame (spatial)."""

    mass: float = 0.0
    com: np.ndarray | None = None
    inertia: np.ndarray | float = 0.0


#: Most legs (drives) in a robot file. The sign-vector engines handle fewer
#: (:data:`rpmap.signs.MAX_DRIVES`); kinematics and stiffness take up to this many.
MAX_LEGS = 64


@dataclass(frozen=True)
class Robot:
    """A redundantly actuated parallel robot (n drives > m platform coordinates)."""

    name: str
    platform: PlatformKind
    legs: tuple[Leg, ...]
    workspace: tuple[GridAxis, ...]
    platform_body: PlatformBody
    source: str  # the file it came from
    text: str  # the YAML text it was read from (stored with every result)

    @property
    def n(self) -> int:
        return len(self.legs)

    @property
    def m(self) -> int:
        return self.platform.m

    @property
    def coordinates(self) -> tuple[str, ...]:
        return self.platform.coordinates

    @property
    def angular(self) -> tuple[bool, ...]:
        return self.platform.angular

    @property
    def coordinate_units(self) -> tuple[str, ...]:
        return tuple("rad" if a else "m" for a in self.angular)

    @property
    def load_units(self) -> tuple[str, ...]:
        """Units of the load coordinates F (dual of X): N for lengths, N·m for angles."""
        return tuple("N m" if a else "N" for a in self.angular)

    @property
    def drive_units(self) -> tuple[str, ...]:
        return tuple(leg.drive_unit for leg in self.legs)

    @property
    def force_units(self) -> tuple[str, ...]:
        return tuple(leg.force_unit for leg in self.legs)

    @property
    def T_min(self) -> np.ndarray:
        return np.array([leg.T_min for leg in self.legs])

    @property
    def T_max(self) -> np.ndarray:
        return np.array([leg.T_max for leg in self.legs])

    @property
    def k_phi(self) -> np.ndarray:
        return np.array([leg.k_phi for leg in self.legs])

    def drive_stiffness(self, phi: np.ndarray) -> np.ndarray:
        """(P, n) drive stiffnesses (N/m, N m/rad) at the drive coordinates φ (P, n): k_phi,
        or what a leg kind makes of it (a cable with EA: EA / L)."""
        phi = np.asarray(phi, dtype=float)
        return np.stack([leg.drive_stiffness(phi[:, k]) for k, leg in enumerate(self.legs)], -1)

    @property
    def gear_ratio(self) -> np.ndarray:
        return np.array([leg.gear_ratio for leg in self.legs])

    @property
    def fixed_signs(self) -> np.ndarray:
        """(n,) int8: each drive force's fixed sign, +1 / −1, or 0 where it is free."""
        return np.array([leg.fixed_sign for leg in self.legs], dtype=np.int8)

    @property
    def anchors(self) -> np.ndarray:
        """(n, dim) anchor points in the platform frame, m."""
        return np.array([leg.anchor for leg in self.legs])

    @property
    def bases(self) -> np.ndarray:
        """(n, dim) drive base points, m."""
        return np.array([leg.base for leg in self.legs])

    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(axis.values) for axis in self.workspace)

    def to_file_units(self, poses: np.ndarray) -> np.ndarray:
        """Poses (…, m) from m/rad to the file's units (m/deg)."""
        out = np.array(poses, dtype=float, copy=True)
        out[..., list(self.angular)] = np.degrees(out[..., list(self.angular)])
        return out

    def from_file_units(self, poses: np.ndarray) -> np.ndarray:
        """Poses (…, m) from the file's units (m/deg) to m/rad."""
        out = np.array(poses, dtype=float, copy=True)
        out[..., list(self.angular)] = np.radians(out[..., list(self.angular)])
        return out

    def file_coordinate_names(self) -> tuple[str, ...]:
        """Coordinate names as written in files: angles carry ``_deg``."""
        return self.platform.file_coordinates


__all__ = ["GridAxis", "LinkBody", "PlatformBody", "Robot"]
