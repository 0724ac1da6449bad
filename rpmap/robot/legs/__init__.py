"""Leg (drive chain) kinds, one file each; :data:`LEG_KINDS` maps a YAML ``kind`` to its class.

:mod:`rpmap.robot.legs.base` defines the interface every kind implements. A kind is registered by
its file (``@register_leg_kind``); the built-in kinds are registered by importing their files
here, one line each. See CONTRIBUTING.md, "Adding a leg kind".
"""

from rpmap.robot.legs.base import (
    COMMON_LEG_KEYS,
    DRIVE_KEYS,
    LEG_KINDS,
    LEG_SINGULARITY_TOLERANCE,
    Constraint,
    Leg,
    LegDrawing,
    LinkBody,
    register_leg_kind,
)
from rpmap.robot.legs.cable import CableLeg
from rpmap.robot.legs.rotary import RotaryLeg
from rpmap.robot.legs.rotary_spatial import SpatialRotaryLeg
from rpmap.robot.legs.slider import SliderLeg
from rpmap.robot.legs.telescopic import TelescopicLeg

__all__ = [
    "COMMON_LEG_KEYS",
    "CableLeg",
    "DRIVE_KEYS",
    "LEG_KINDS",
    "LEG_SINGULARITY_TOLERANCE",
    "Constraint",
    "Leg",
    "LegDrawing",
    "LinkBody",
    "RotaryLeg",
    "SliderLeg",
    "SpatialRotaryLeg",
    "TelescopicLeg",
    "register_leg_kind",
]
