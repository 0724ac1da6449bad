"""The leg-kind registry and its plug-in contract: every kind is found by the generic loader,
kinematics, dynamics and drawing through its own file; a kind without kernel code works
everywhere through the numpy kinematics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from rpmap.errors import RobotFileError
from rpmap.kinematics import evaluate_kinematics
from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics
from rpmap.kinematics.dynamics import reduced_dynamic_force
from rpmap.robot import load_robot, load_robot_text
from rpmap.robot.legs import (
    COMMON_LEG_KEYS,
    LEG_KINDS,
    Leg,
    RotaryLeg,
    SliderLeg,
    TelescopicLeg,
    register_leg_kind,
)
from tests.conftest import ROBOTS
from tests.leg_kinds import KIND_TEST_DATA, NumpyTelescopicLeg, registered

OCTAPOD = (ROBOTS / "octapod.yaml").read_text()


def test_every_registered_leg_kind_has_test_data():
    """A new kind must say how the random robots draw it (tests/leg_kinds.py)."""
    assert set(LEG_KINDS) <= set(KIND_TEST_DATA), set(LEG_KINDS) - set(KIND_TEST_DATA)


def test_registered_kinds_declare_their_interface():
    for name, cls in LEG_KINDS.items():
        assert cls.kind == name and issubclass(cls, Leg)
        assert not cls.yaml_keys & COMMON_LEG_KEYS
        assert set(cls.link_joints) == set(cls.link_names)
    codes = [cls.kernel_code for cls in LEG_KINDS.values() if cls.kernel_code is not None]
    assert len(codes) == len(set(codes))


def test_registry_refuses_a_taken_name_or_code_and_incomplete_kinds():
    before = dict(LEG_KINDS)

    @dataclass(frozen=True)
    class Again(TelescopicLeg):
        kernel_code = None

    @dataclass(frozen=True)
    class SameCode(TelescopicLeg):
        kind = "same_code"

    @dataclass(frozen=True)
    class LinksWithoutMotion(RotaryLeg):
        kind = "links_without_motion"
        kernel_code = None
        link_motions = Leg.link_motions

    @dataclass(frozen=True)
    class CodeWithoutParams(RotaryLeg):
        kind = "code_without_params"
        kernel_code = 99
        kernel_params = Leg.kernel_params

    @dataclass(frozen=True)
    class LinkWithoutJoints(SliderLeg):
        kind = "link_without_joints"
        kernel_code = None
        link_joints = {"rod": ("slider", "platform")}

    @dataclass(frozen=True)
    class CommonKey(SliderLeg):
        kind = "common_key"
        kernel_code = None
        yaml_keys = SliderLeg.yaml_keys | {"base"}

    for cls, message in [
        (Again, "registered already"),
        (SameCode, "kernel code 2"),
        (LinksWithoutMotion, "does not define link_motions"),
        (CodeWithoutParams, "no kernel_params"),
        (LinkWithoutJoints, "link_joints"),
        (CommonKey, "common keys"),
    ]:
        with pytest.raises(ValueError, match=message):
            register_leg_kind(cls)
    assert LEG_KINDS == before


def test_rotary_refuses_a_spatial_platform_in_its_own_parsing():
    text = OCTAPOD.replace(", stroke: [0.3, 0.9]}", ", l1: 0.5, l2: 0.5}", 1).replace(
        "kind: telescopic", "kind: rotary", 1
    )
    with pytest.raises(RobotFileError, match=r"legs\[0\].kind: rotary legs are planar"):
        load_robot_text(text, "octapod")


def test_a_kind_s_keys_are_refused_on_another_kind():
    text = OCTAPOD.replace("stroke: [0.3, 0.9]}", "stroke: [0.3, 0.9], l1: 0.5}", 1)
    with pytest.raises(RobotFileError, match=r"legs\[0\].l1: unknown key \(allowed here: .*stroke"):
        load_robot_text(text, "octapod")


def test_kind_without_kernel_is_loaded_and_evaluated_like_its_parent(rng):
    with registered(NumpyTelescopicLeg):
        robot = load_robot_text(OCTAPOD.replace("kind: telescopic", "kind: telescopic_numpy"))
        reference = load_robot(ROBOTS / "octapod.yaml")
        assert all(type(leg) is NumpyTelescopicLeg for leg in robot.legs)
        lo = np.array([a.values[0] for a in robot.workspace])
        hi = np.array([a.values[-1] for a in robot.workspace])
        poses = rng.uniform(lo - 0.1, hi + 0.1, (500, robot.m))
        ours, theirs = evaluate_kinematics(robot, poses), evaluate_kinematics(reference, poses)
        assert 0 < ours.reachable.sum() < len(poses)
        for what in ("reachable", "phi", "jacobian", "hessian", "conditioning"):
            assert np.array_equal(getattr(ours, what), getattr(theirs, what), equal_nan=True)
        # the compiled evaluation falls back to the numpy kinematics: exactly the reference
        compiled = CompiledRobot.of(robot)
        assert compiled.numpy_robot is robot and CompiledRobot.of(reference).numpy_robot is None
        reachable, jacobian, conditioning = compiled_kinematics(compiled, poses)
        first_order = evaluate_kinematics(reference, poses, hessians=False)
        assert np.array_equal(reachable, first_order.reachable)
        assert np.array_equal(jacobian, first_order.jacobian, equal_nan=True)
        assert np.array_equal(conditioning, first_order.conditioning)
        # and the dynamics, by the inherited link motions
        text = robot.text.replace(
            "stroke: [0.3, 0.9]}", "stroke: [0.3, 0.9], links: {rod: {mass: 0.4, inertia: 0.01}}}"
        )
        X = np.array([[0.0, 0.0, 0.5, 0.05, -0.05, 0.1]])
        Xd, Xdd = np.full((1, 6), 0.3), np.full((1, 6), -0.2)
        F = reduced_dynamic_force(load_robot_text(text), X, Xd, Xdd)
        reference_text = text.replace("kind: telescopic_numpy", "kind: telescopic")
        F_ref = reduced_dynamic_force(load_robot_text(reference_text), X, Xd, Xdd)
        assert np.any(F != 0) and np.array_equal(F, F_ref)


@pytest.mark.parametrize("name", ["crosshead", "sliding_star", "octapod"])
def test_drawing_is_the_chain_and_the_guides(name):
    robot = load_robot(ROBOTS / f"{name}.yaml")
    pose = np.array([0.5 * (a.values[0] + a.values[-1]) for a in robot.workspace])
    kin = evaluate_kinematics(robot, pose[None])
    assert kin.reachable[0]
    for k, leg in enumerate(robot.legs):
        drawing = leg.drawing(kin.phi[0, k], kin.points[0, k])
        joints = leg.joints(kin.phi[:1, k], kin.points[:1, k])
        assert np.array_equal(drawing.chain, np.array([j[0] for j in joints.values()]))
        assert drawing.guides.shape == ((1,) if leg.kind == "slider" else (0,)) + (2, leg.dim)
        for guide in drawing.guides:  # the slider's guide: on its line, through the slider
            offsets = guide - leg.base
            across = offsets - np.outer(offsets @ leg.direction, leg.direction)
            assert np.abs(across).max() < 1e-12
            along = offsets @ leg.direction
            assert along[0] <= kin.phi[0, k] <= along[1]
