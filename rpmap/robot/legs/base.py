"""What every leg kind is: the common data, the interface each kind implements, the registry.

A leg (drive chain) joins a drive coordinate φ to its platform point p (base frame) through one
closure equation ``F(φ, p) = 0``. Each kind is one file in this package holding everything about
it: its YAML keys and their checks, the closed-form φ(p), the partial derivatives of F, how its
links move (for the dynamics), what is drawn of it, and optionally the per-pose arithmetic of the
compiled kernel. :mod:`rpmap.kinematics` turns the derivatives into J⁺ and the Hessians by
implicit differentiation, the same way for every kind; the loader, the dynamics and the drawing
call the methods below and never ask which kind a leg is.

Interface of a kind (a frozen dataclass subclass of :class:`Leg`, registered with
:func:`register_leg_kind`); P is the number of poses, d the dimension of the base space (2, 3), m
the number of platform coordinates:

- class attributes ``kind`` (the YAML name), ``yaml_keys`` (its own keys besides
  :data:`COMMON_LEG_KEYS`), ``yaml_required`` (those of them a file must give), ``drive_unit``
  / ``force_unit`` (of φ and of the drive force T), ``link_names`` (the links a file may give a
  mass to), ``link_joints`` (for each link, the one joint of :meth:`Leg.joints` it translates
  with, or the two it spans as a slender link), ``platform_dims`` (the platform dimensions its
  legs work in: 2 planar, 3 spatial; the loader refuses the others);
- :meth:`Leg.from_yaml` — the kind's keys → the leg, or one-line :class:`RobotFileError`;
- :meth:`Leg.yaml_schema` — the JSON Schema of each of its keys on a platform kind of
  ``platform_dims`` (``rpmap robot schema``; the default takes any value);
- :meth:`Leg.solve` — φ (P,) and closes (P,) bool from p (P, d);
- :meth:`Leg.constraint` — the :class:`Constraint` (derivatives of F) at (φ, p);
- :meth:`Leg.scale` — the length scale of F_φ (m², m, 1) for the singular-leg test;
- :meth:`Leg.joints` — the chain's points, each (P, d), base first, platform point last;
- :meth:`Leg.link_motions` — the :class:`~rpmap.robot.motion.BodyMotion` of each link the file
  gives an inertia (required when ``link_names`` is not empty);
- :meth:`Leg.drawing` — the :class:`LegDrawing` of one closed pose (default: the joints' chain);
- optional compiled kernel: ``kernel_code`` (a distinct int, dispatched in
  :mod:`rpmap.kinematics._kernels`) and :meth:`Leg.kernel_params`. Robots with a leg whose
  ``kernel_code`` is None are mapped with the numpy kinematics, same results, slower.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from rpmap._typing import BoolArray, FloatArray
from rpmap.robot.motion import BodyMotion, DriveMotion, PointMotion
from rpmap.robot.platform import PLATFORM_KINDS, PlatformKind
from rpmap.robot.schema import Node, integer_schema, vector_schema

#: A closure with |∂F/∂φ| / (2 · scale) below this is a singular configuration of the leg: rod and
#: crank aligned (the sine of their angle), rod perpendicular to the guide (the cosine).
LEG_SINGULARITY_TOLERANCE = 1e-9

#: Drive keys of a leg (defaults in the file's ``drives`` mapping) and keys every kind accepts.
DRIVE_KEYS = frozenset({"T_min", "T_max", "k_phi", "gear_ratio"})
COMMON_LEG_KEYS = frozenset({"kind", "base", "anchor", "links", "sign"}) | DRIVE_KEYS


@dataclass(frozen=True)
class Constraint:
    """Partial derivatives of the closure F(φ, p) = 0 at P poses.

    F_phi (P,), F_phiphi (P,), F_p (P, d), F_phip (P, d), F_pp (P, d, d); units follow F
    (m² for the kinds shipped) per unit of φ (rad or m) and per m of p.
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
class LegDrawing:
    """What is drawn of a closed leg, base frame, m: ``chain`` (J, d), the joints joined in order
    by the links; ``guides`` (G, 2, d), fixed guide segments drawn thin (G may be 0)."""

    chain: FloatArray
    guides: FloatArray


@dataclass(frozen=True)
class Leg(ABC):
    """Common data of every leg kind: base point (d,) m in the base frame, anchor (d,) m in the
    platform frame, drive limits T_min, T_max (N or N m), drive stiffness k_phi (N/m or N m/rad),
    gear ratio (motor angle / drive angle), the links' inertias by link name and the drive
    force's fixed sign (+1, −1; 0: free, the default; YAML key ``sign``): a drive with a fixed
    sign only ever produces forces of that sign (a cable only pulls), and the sign vectors
    :mod:`rpmap.signs` enumerates for the robot all have it."""

    base: FloatArray
    anchor: FloatArray
    T_min: float
    T_max: float
    k_phi: float
    gear_ratio: float
    links: dict[str, LinkBody] = field(default_factory=dict)
    fixed_sign: int = 0

    kind: ClassVar[str] = "leg"
    yaml_keys: ClassVar[frozenset[str]] = frozenset()
    yaml_required: ClassVar[frozenset[str]] = frozenset()
    drive_unit: ClassVar[str] = ""  # unit of φ
    force_unit: ClassVar[str] = ""  # unit of T
    link_names: ClassVar[tuple[str, ...]] = ()
    link_joints: ClassVar[dict[str, tuple[str, ...]]] = {}
    kernel_code: ClassVar[int | None] = None
    #: The platform dimensions (``PlatformKind.dim``) this kind's legs work in.
    platform_dims: ClassVar[frozenset[int]] = frozenset({2, 3})

    @property
    def dim(self) -> int:
        return self.base.shape[0]

    @classmethod
    @abstractmethod
    def from_yaml(
        cls,
        fields: Mapping[str, Node],
        node: Node,
        platform: PlatformKind,
        common: dict[str, Any],
    ) -> Leg:
        """The leg from its YAML mapping.

        Parameters
        ----------
        fields
            The leg's keys, already checked to be in ``COMMON_LEG_KEYS | cls.yaml_keys``.
        node
            The leg's own node (for errors about the leg as a whole, e.g. a missing key).
        platform
            The robot's platform kind, one of :attr:`platform_dims` (its ``dim`` is the
            dimension of every vector).
        common
            The parsed common fields: base, anchor, links, T_min, T_max, k_phi, gear_ratio,
            fixed_sign.

        Raises
        ------
        RobotFileError
            One line naming the key and the value.
        """

    @classmethod
    def yaml_schema(cls, platform: PlatformKind) -> dict[str, dict[str, Any]]:
        """The JSON Schema of each of the kind's own keys (``yaml_keys``) in a leg of a
        ``platform`` robot (one of :attr:`platform_dims`), described with units. The schemas of
        :mod:`rpmap.robot.schema` (``number_schema``, ...) and :func:`branch_schema`,
        :func:`stroke_schema` state what their checks accept. This default takes any value of
        every key."""
        return {key: {} for key in sorted(cls.yaml_keys)}

    @classmethod
    def require_keys(cls, fields: Mapping[str, Node], node: Node) -> None:
        """Refuse a leg without one of ``yaml_required`` (for :meth:`from_yaml`, after its
        platform check)."""
        for key in sorted(cls.yaml_required):
            if key not in fields:
                raise node.error(f"missing required key {key} for a {cls.kind} leg")

    @abstractmethod
    def solve(self, p: FloatArray) -> tuple[FloatArray, BoolArray]:
        """Closed-form inverse kinematics: φ (P,) (NaN where the leg does not close) and the
        closing mask (P,) bool, from the platform points p (P, d) m in the base frame."""

    @abstractmethod
    def constraint(self, phi: FloatArray, p: FloatArray) -> Constraint:
        """Partial derivatives of the closure F at φ (P,) and p (P, d)."""

    @abstractmethod
    def scale(self) -> float:
        """The size of |F_φ| / 2 away from singular configurations (l1·l2, the rod length, 1)."""

    @abstractmethod
    def joints(self, phi: FloatArray, p: FloatArray) -> dict[str, FloatArray]:
        """The points of the chain in order, each (P, d) m: ``base`` first, ``platform`` last."""

    def link_motions(
        self, drive: DriveMotion, platform_point: PointMotion, Xd: FloatArray
    ) -> list[BodyMotion]:
        """Motion of every link the file gives an inertia (``links``), from the drive's motion,
        the platform point's motion and Ẋ (P, m); other links are left out. This default serves
        kinds without links (``link_names`` empty)."""
        return []

    def drive_stiffness(self, phi: FloatArray) -> FloatArray:
        """The drive stiffness (P,) (N/m or N m/rad) at the drive coordinates φ (P,): k_phi,
        unless the kind makes it depend on φ (a cable's EA / L)."""
        return np.full(np.shape(phi), self.k_phi)

    def drawing(self, phi: float, p: FloatArray) -> LegDrawing:
        """What to draw at one closed pose: φ (rad or m), p (d,) m."""
        joints = self.joints(np.array([phi]), p[None])
        chain = np.array([point[0] for point in joints.values()])
        return LegDrawing(chain=chain, guides=np.zeros((0, 2, self.dim)))

    def kernel_params(self) -> tuple[float, ...]:
        """The floats the kind's compiled kernel function reads (its row ``params[k]``), when
        ``kernel_code`` is set."""
        return ()


#: The leg kinds by YAML name; :func:`register_leg_kind` fills it.
LEG_KINDS: dict[str, type[Leg]] = {}


def register_leg_kind(cls: type[Leg]) -> type[Leg]:
    """Add a leg kind to :data:`LEG_KINDS` (use as a class decorator); returns ``cls``.

    Raises
    ------
    ValueError
        If the name or the kernel code is taken, the kind redefines a key every leg has, or it
        leaves out what its declarations need (link joints and motions, kernel parameters).
    """
    if cls.kind in LEG_KINDS:
        raise ValueError(f"leg kind {cls.kind!r} is registered already")
    if cls.kernel_code is not None and any(
        other.kernel_code == cls.kernel_code for other in LEG_KINDS.values()
    ):
        raise ValueError(f"kernel code {cls.kernel_code} of leg kind {cls.kind!r} is taken")
    if set(cls.link_joints) != set(cls.link_names):
        raise ValueError(f"leg kind {cls.kind!r}: link_joints must name every link of link_names")
    if cls.link_names and cls.link_motions is Leg.link_motions:
        raise ValueError(f"leg kind {cls.kind!r} has links but does not define link_motions")
    if cls.kernel_code is not None and cls.kernel_params is Leg.kernel_params:
        raise ValueError(f"leg kind {cls.kind!r} has a kernel code but no kernel_params")
    if cls.yaml_keys & COMMON_LEG_KEYS:
        raise ValueError(f"leg kind {cls.kind!r} redefines common keys")
    if not cls.yaml_required <= cls.yaml_keys:
        raise ValueError(f"leg kind {cls.kind!r}: yaml_required must be among its yaml_keys")
    if not cls.platform_dims or not cls.platform_dims <= {2, 3}:
        raise ValueError(f"leg kind {cls.kind!r}: platform_dims must be among 2 and 3")
    for platform in PLATFORM_KINDS.values():
        if platform.dim in cls.platform_dims and set(cls.yaml_schema(platform)) != cls.yaml_keys:
            raise ValueError(f"leg kind {cls.kind!r}: yaml_schema must give every yaml_key")
    LEG_KINDS[cls.kind] = cls
    return cls


def any_leg_keys() -> set[str]:
    """Every key a leg of some registered kind may have (:data:`COMMON_LEG_KEYS` and each kind's
    ``yaml_keys``)."""
    return set(COMMON_LEG_KEYS).union(*(cls.yaml_keys for cls in LEG_KINDS.values()))


def leg_kinds_in(dim: int) -> list[str]:
    """The registered leg kinds that work on a platform of dimension ``dim``, sorted."""
    return [name for name, cls in sorted(LEG_KINDS.items()) if dim in cls.platform_dims]


def branch_value(node: Node) -> int:
    """An assembly branch: +1 or -1."""
    value = node.integer()
    if value not in (1, -1):
        raise node.error(f"must be +1 or -1, got {value}")
    return value


def branch_schema(note: str) -> dict[str, Any]:
    """What :func:`branch_value` accepts."""
    return {**integer_schema(note), "enum": [1, -1]}


def stroke_value(node: Node) -> tuple[float, float]:
    """A stroke ``[min, max]`` of a linear drive, m, min < max."""
    lo, hi = node.vector(2, "m")
    if not lo < hi:
        raise node.error(f"must be [min, max] with min < max (in m), got [{lo:g}, {hi:g}]")
    return float(lo), float(hi)


def stroke_schema(note: str) -> dict[str, Any]:
    """What :func:`stroke_value` accepts (min < max is not stated)."""
    return vector_schema(2, "m", note)
