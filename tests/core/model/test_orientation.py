"""Orientation requirements: their angle errors, their input checks, and the inverse kinematics
that meets them (compiled and through Pinocchio, the same steps)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from core.errors import InvalidInputError
from core.model.kinematics import (
    Chain,
    oriented_null_projector,
    solve_oriented_ik,
    tool_rotation,
)
from core.model.orientation import Orientation, OrientationKind
from core.model.robot import Robot
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.robots_planar import slider_urdf


@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_builtin("panda")


def quaternion(R: np.ndarray) -> list[float]:
    return pin.Quaternion(R).coeffs().tolist()  # [x, y, z, w]


def turn(axis: list[float], angle: float) -> np.ndarray:
    return pin.AngleAxis(angle, np.array(axis, dtype=float)).toRotationMatrix()


def test_a_pose_error_is_the_angle_of_the_rotation_between() -> None:
    goal = turn([0.3, -0.5, 0.8] / np.linalg.norm([0.3, -0.5, 0.8]), 1.1)
    pose = Orientation.pose(quaternion(goal), 0.05)
    assert pose.kind is OrientationKind.POSE
    assert pose.error(goal) == pytest.approx(0.0, abs=1e-7)
    for angle in (0.01, 0.7, 3.0):
        off = goal @ turn([0.0, 1.0, 0.0], angle)
        assert pose.error(off) == pytest.approx(angle, abs=1e-7)
    assert pose.holds(goal @ turn([1.0, 0.0, 0.0], 0.049))
    assert not pose.holds(goal @ turn([1.0, 0.0, 0.0], 0.051))


def test_an_axis_error_is_the_cone_angle_and_ignores_the_spin_about_it() -> None:
    down = Orientation.axis([0, 0, 2], [0, 0, -1], 0.1)  # normalised
    np.testing.assert_allclose(down.tool, [0, 0, 1])
    flip = turn([1.0, 0.0, 0.0], math.pi)  # tool z straight down
    for spin in (0.0, 1.0, 2.5):  # free about the axis
        assert down.error(flip @ turn([0.0, 0.0, 1.0], spin)) == pytest.approx(0.0, abs=1e-7)
    for tilt in (0.05, 0.099, 0.101, 1.5, math.pi):
        R = turn([0.0, 1.0, 0.0], tilt) @ flip
        assert down.error(R) == pytest.approx(tilt, abs=1e-7)
        assert down.holds(R) == (tilt <= 0.1)


@pytest.mark.parametrize("build, field", [
    (lambda: Orientation.pose([0, 0, 0, 1.002]), "orientation"),
    (lambda: Orientation.pose([0, 0, 1]), "orientation"),
    (lambda: Orientation.pose([0, 0, 0, 1], 0.0), "angle_tolerance_rad"),
    (lambda: Orientation.pose([0, 0, 0, 1], math.nan), "angle_tolerance_rad"),
    (lambda: Orientation.axis([0, 0, 0], [0, 0, 1]), "axis.tool"),
    (lambda: Orientation.axis([0, 0, 1], [0, 0, 1e-12]), "axis.direction"),
    (lambda: Orientation.axis([0, 0, 1], [0, 0, 1], 3.5), "axis.angle_tolerance_rad"),
])
def test_bad_requirements_are_refused_naming_the_field(build, field: str) -> None:
    with pytest.raises(InvalidInputError) as err:
        build()
    assert err.value.field == field


def test_a_nearly_unit_quaternion_is_normalised() -> None:
    q = np.array([0.1, 0.2, 0.3, 0.9])
    q = q / np.linalg.norm(q) * 1.0009
    R = Orientation.pose(q).rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_the_ik_meets_poses_and_axes_and_the_compiled_steps_match(panda: Robot) -> None:
    chain = Chain.of(panda)
    rng = np.random.default_rng(3)
    met = {OrientationKind.POSE: 0, OrientationKind.AXIS: 0}
    for _ in range(12):
        x = panda.lower + (panda.upper - panda.lower) * rng.random(panda.dof)
        R = tool_rotation(panda, x)
        point = panda.ee_position(x)
        seed = np.clip(x + rng.normal(scale=0.4, size=panda.dof), panda.lower, panda.upper)
        for o in (Orientation.pose(quaternion(R), 0.01),
                  Orientation.axis([0, 0, 1], R[:, 2], 0.05)):
            fast = solve_oriented_ik(panda, point, o, seed, tolerance_m=1e-3, chain=chain)
            slow = solve_oriented_ik(panda, point, o, seed, tolerance_m=1e-3)
            np.testing.assert_allclose(fast.x, slow.x, atol=1e-7)
            assert fast.iterations == slow.iterations
            # The reported errors are those of the answer, measured independently.
            assert fast.angle_error_rad == pytest.approx(o.error(tool_rotation(panda, fast.x)),
                                                         abs=1e-9)
            assert fast.error_m == pytest.approx(
                np.linalg.norm(panda.ee_position(fast.x) - point), abs=1e-9)
            if fast.error_m <= 1e-3 and fast.angle_error_rad <= o.tolerance_rad:
                met[o.kind] += 1
                assert np.all(panda.within_limits(fast.x))
    assert met[OrientationKind.POSE] >= 10 and met[OrientationKind.AXIS] >= 10


def test_the_null_space_keeps_the_pose_or_the_axis(panda: Robot) -> None:
    chain = Chain.of(panda)
    x = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])
    R = tool_rotation(panda, x)
    pose = Orientation.pose(quaternion(R))
    axis = Orientation.axis([0, 0, 1], R[:, 2])
    for o, rank in ((pose, 1), (axis, 2)):
        null = oriented_null_projector(panda, x, o, chain=chain)
        np.testing.assert_allclose(null, oriented_null_projector(panda, x, o), atol=1e-8)
        assert np.linalg.matrix_rank(null, tol=1e-6) == rank  # 7 joints, a 6- or 5-D task
        direction = null @ np.ones(panda.dof)
        step = 1e-4 * direction / np.linalg.norm(direction)
        moved = x + step
        # First order: the point and the requirement hold to the square of the step.
        assert np.linalg.norm(panda.ee_position(moved) - panda.ee_position(x)) < 1e-6
        assert o.error(tool_rotation(panda, moved)) < 1e-6


def test_a_sliding_joint_robot_reaches_an_oriented_goal_compiled_and_through_pinocchio(
        ) -> None:
    robot = build_robot(slider_urdf(), name="slider", ee_frame="tip")
    chain = Chain.of(robot)
    assert chain is not None and not chain.turning  # the lift slides, compiled all the same
    x = np.array([0.25, 0.7, -0.9])
    R = tool_rotation(robot, x)
    pose = Orientation.pose(quaternion(R), 1e-3)
    seed = np.array([0.1, 0.2, -0.3])
    ik = solve_oriented_ik(robot, robot.ee_position(x), pose, seed, tolerance_m=1e-4)
    assert ik.error_m <= 1e-4 and ik.angle_error_rad <= 1e-3
    # Planar: the yaw decides the elbow, and the lift the height.
    np.testing.assert_allclose(ik.x, x, atol=1e-3)
    fast = solve_oriented_ik(robot, robot.ee_position(x), pose, seed, tolerance_m=1e-4,
                             chain=chain)
    np.testing.assert_allclose(fast.x, ik.x, atol=1e-9)
    assert fast.iterations == ik.iterations
