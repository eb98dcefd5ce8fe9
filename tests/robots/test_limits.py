"""MoveIt's joint_limits.yaml at upload: the limits a URDF cannot hold become the robot's."""

from __future__ import annotations

import numpy as np
import pytest

from core.collision import CollisionWorld
from core.errors import InvalidInputError, InvalidRobotError, ResourceLimitError
from core.pipeline import MotionOptions, motion_limits
from robots.build import build_robot
from robots.limits import load_document
from tests.robots_planar import planar_urdf

YAML = """
# as the MoveIt Setup Assistant writes it
default_velocity_scaling_factor: 0.5
default_acceleration_scaling_factor: 0.25
joint_limits:
  j1:
    has_velocity_limits: true
    max_velocity: 1.5
    has_acceleration_limits: true
    max_acceleration: 4.0
  j2:
    has_velocity_limits: false
    max_velocity: 9.0
    has_acceleration_limits: true
    max_acceleration: 3.0
    has_jerk_limits: false
    max_jerk: 10.0
  j3:
    has_acceleration_limits: true
    max_acceleration: 2.0
"""


def planar(joint_limits):  # type: ignore[no-untyped-def]
    return build_robot(planar_urdf(), name="p", ee_frame="tip", joint_limits=joint_limits)


def test_the_yaml_becomes_the_robots_limits_and_defaults() -> None:
    robot = planar(YAML)
    np.testing.assert_array_equal(robot.velocity_limit, [1.5, 2.0, 2.0])  # j2: flag false
    assert robot.acceleration_limit is not None and robot.jerk_limit is None
    np.testing.assert_array_equal(robot.acceleration_limit, [4.0, 3.0, 2.0])
    assert (robot.velocity_scaling, robot.acceleration_scaling) == (0.5, 0.25)
    # A plan without limits of its own uses the scaled ones; it may ask for up to the full.
    limits = motion_limits(robot, MotionOptions())
    np.testing.assert_allclose(limits.velocity, [0.75, 1.0, 1.0])
    np.testing.assert_allclose(limits.acceleration, [1.0, 0.75, 0.5])
    full = motion_limits(robot, MotionOptions(acceleration_limit=(4.0, 3.0, 2.0)))
    np.testing.assert_allclose(full.acceleration, [4.0, 3.0, 2.0])
    with pytest.raises(InvalidInputError) as err:
        motion_limits(robot, MotionOptions(acceleration_limit=(5.0, 3.0, 2.0)))
    assert err.value.field == "acceleration_limit"
    # The JSON form is the same document.
    assert planar(load_document(YAML)).acceleration_limit.tolist() == [4.0, 3.0, 2.0]


def test_a_robot_without_acceleration_limits_is_told_how_to_give_them() -> None:
    robot = build_robot(planar_urdf(), name="p", ee_frame="tip")
    with pytest.raises(InvalidInputError) as err:
        motion_limits(robot, MotionOptions())
    assert err.value.field == "acceleration_limit" and "joint_limits" in str(err.value)


@pytest.mark.parametrize(("document", "field"), [
    ("joint_limits: {j1: {has_acceleration_limits: true, max_acceleration: -1}}",
     "joint_limits.joint_limits.j1.max_acceleration"),
    ("joint_limits: {j1: {has_acceleration_limits: true, max_acceleration: .nan}}",
     "joint_limits.joint_limits.j1.max_acceleration"),
    ("joint_limits: {j1: {has_velocity_limits: true, max_velocity: 2.5}}",
     "joint_limits.joint_limits.j1.max_velocity"),  # the URDF says 2.0
    ("joint_limits: {j2: {has_effort_limits: true, max_effort: 16}}",
     "joint_limits.joint_limits.j2.max_effort"),  # the URDF says 15
    ("joint_limits: {gripper: {has_velocity_limits: true, max_velocity: 1.0}}",
     "joint_limits.joint_limits.gripper"),
    ("joint_limits: {j1: {has_acceleration_limits: true}}",
     "joint_limits.joint_limits.j1.max_acceleration"),
    ("joint_limits: {j1: {has_acceleration_limits: yes please, max_acceleration: 1}}",
     "joint_limits.joint_limits.j1.has_acceleration_limits"),
    ("joint_limits: {j1: {has_acceleration_limits: true, max_acceleration: 1.0}}",
     "joint_limits.joint_limits.j2"),  # others lack one
    ("joint_limits: {j1: {max_speed: 1.0}}", "joint_limits.joint_limits.j1.max_speed"),
    ("default_velocity_scaling_factor: 1.5", "joint_limits.default_velocity_scaling_factor"),
    ("limits: {}", "joint_limits.limits"),
    ("joint_limits: [1, 2]", "joint_limits.joint_limits"),
    ("joint_limits: {j1: {has_velocity_limits: true", "joint_limits"),
    ("a: &x [1, 2]\nb: *x", "joint_limits"),
])
def test_bad_documents_name_the_field(document: str, field: str) -> None:
    with pytest.raises(InvalidRobotError) as err:
        planar(load_document(document))
    assert err.value.field == field, str(err.value)


def test_limits_are_given_once_and_documents_are_bounded() -> None:
    with pytest.raises(InvalidRobotError) as err:
        build_robot(planar_urdf(), name="p", ee_frame="tip", joint_limits=YAML,
                    acceleration_limit=[1.0, 1.0, 1.0])
    assert err.value.field == "joint_limits"
    with pytest.raises(ResourceLimitError):
        load_document("a: " + "x" * 1_100_000)
    with pytest.raises(InvalidRobotError):
        load_document("- just\n- a list")
    robot = planar(YAML)
    assert CollisionWorld(robot).is_free(robot.reference)


def test_a_continuous_joint_without_a_limit_gets_its_rates_from_the_document() -> None:
    """A continuous joint may come without a <limit> (Bravo7, example-robot-data): refused
    with a message that says where to give its velocity and effort, and built when the
    joint_limits document gives them; effort may also only lower the URDF's."""
    urdf = planar_urdf(joint3="continuous").replace('<limit velocity="2.0" effort="10"/>', "")
    with pytest.raises(InvalidRobotError) as err:
        build_robot(urdf, name="p", ee_frame="tip")
    assert err.value.field == "urdf.joint[j3].limit"
    assert "max_velocity" in err.value.message and "max_effort" in err.value.message
    only_velocity = "joint_limits: {j3: {has_velocity_limits: true, max_velocity: 1.2}}"
    with pytest.raises(InvalidRobotError) as err:
        build_robot(urdf, name="p", ee_frame="tip", joint_limits=only_velocity)
    assert err.value.field == "urdf.joint[j3].limit" and "effort" in err.value.message
    assert "velocity" not in err.value.message.split(":")[0]
    document = ("joint_limits: {j3: {has_velocity_limits: true, max_velocity: 1.2, "
                "has_effort_limits: true, max_effort: 4.0}, "
                "j1: {has_effort_limits: true, max_effort: 5.0}}")
    robot = build_robot(urdf, name="p", ee_frame="tip", joint_limits=document)
    np.testing.assert_array_equal(robot.velocity_limit, [2.0, 2.0, 1.2])
    np.testing.assert_array_equal(robot.effort_limit, [5.0, 15.0, 4.0])
    assert CollisionWorld(robot).is_free(robot.reference)
