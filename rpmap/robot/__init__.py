"""Robot descriptions: YAML loading and validation, platform kinds, leg kinds."""

from rpmap.robot.legs import LEG_KINDS, Leg, RotaryLeg, SliderLeg, TelescopicLeg
from rpmap.robot.loader import load_robot, load_robot_text
from rpmap.robot.model import GridAxis, PlatformBody, Robot
from rpmap.robot.platform import PLATFORM_KINDS, PlatformKind

__all__ = [
    "LEG_KINDS",
    "PLATFORM_KINDS",
    "GridAxis",
    "Leg",
    "PlatformBody",
    "PlatformKind",
    "Robot",
    "RotaryLeg",
    "SliderLeg",
    "TelescopicLeg",
    "load_robot",
    "load_robot_text",
]
