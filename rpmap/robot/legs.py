"""Leg (drive chain) kinds: closed-form inverse kinematics and the closure constraint.

Each leg joins a drive coordinate φ to its platform point p (base frame) through one closure
equation ``F(φ, p) = 0``. The leg supplies the closed-form solution φ(p) and the partial
derivatives of F; :mod:`rpmap.kinematics` turns them into J⁺ and the Hessians by implicit
differentiation, the same way for every kind.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FloatArray = np.ndarray

#: A closure with |∂F/∂φ| / (2 · scale) below this is a singular configuration of the leg: rod and
#: crank aligned (the sine of their angle), rod perpendicular to the guide (the cosine).
LEG_SINGULARITY_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Constraint:
    """Partial derivatives of the closure F(φ, p) = 0 at P poses.

    F_phi (P,), F_phiphi (P,), F_p (P, d), F_phip (P, d), F_pp (P, d, d).
    """

    F_phi: FloatArray
    F_phiphi: FloatArray
    F_p: FloatArray
    F_phip: FloatArray
    F_pp: FloatArray


@dataclass(frozen=True)
class LinkBody:
    """Inertia of one moving link: mass [kg], inertia about its centre of mass [kg·m²]
    (planar: scalar about z; spatial: about the link's own axis ignored, i.e. a slender rod)."""

    mass: float = 0.0
    inertia: float = 0.0


@dataclass(frozen=True)
class Leg:
    """Common data of every leg kind."""

    base: FloatArray  # (d,) m, base frame
    anchor: FloatArray  # (d,) m, platform frame
    T_min: float
    T_max: float
    k_phi: float
    gear_ratio: float
    links: dict[str, LinkBody] = field(default_factory=dict)

    kind = "leg"
    drive_unit = ""  # unit of φ
    force_unit = ""  # unit of T
    link_names: tuple[str, ...] = ()

    @property
    def dim(self) -> int:
        return self.base.shape[0]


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
    drive_unit = "rad"
    force_unit = "N m"
    link_names = ("crank", "rod")

    def solve(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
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
    drive_unit = "m"
    force_unit = "N"
    link_names = ("slider", "rod")

    def solve(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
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


@dataclass(frozen=True)
class TelescopicLeg(Leg):
    """Telescopic linear drive: φ is the distance from the base point to the platform point, m
    (planar RPR, spatial UPS). Optional ``stroke`` (min, max). Closure: ``F = φ² − |p − B|²``."""

    stroke: tuple[float, float] = (0.0, np.inf)

    kind = "telescopic"
    drive_unit = "m"
    force_unit = "N"
    link_names = ("rod",)

    def solve(self, p: FloatArray) -> tuple[FloatArray, FloatArray]:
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


LEG_KINDS: dict[str, type[Leg]] = {
    "rotary": RotaryLeg,
    "slider": SliderLeg,
    "telescopic": TelescopicLeg,
}
