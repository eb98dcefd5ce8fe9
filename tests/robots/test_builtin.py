"""Built-in robots from example-robot-data, and the MotionBenchMaker problems under the Panda."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.errors import UnknownRobotError
from core.model.robot import Robot
from core.model.scene import Box
from robots.builtin import BUILTIN_ROBOTS, load_builtin
from robots.registry import RobotRegistry


@pytest.fixture(scope="module")
def registry() -> RobotRegistry:
    return RobotRegistry()


def test_panda_matches_its_urdf_and_srdf(panda: Robot) -> None:
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.ee_frame == "panda_hand_tcp"
    assert dict(panda.locked_joints) == {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
    np.testing.assert_allclose(panda.velocity_limit, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(panda.effort_limit, [87] * 4 + [12] * 3)
    np.testing.assert_allclose(panda.lower[[1, 3]], [-1.7628, -3.0718])
    np.testing.assert_allclose(panda.upper[[1, 3]], [1.7628, -0.0698])
    # The SRDF's "default" state, which is also the MotionBenchMaker start.
    np.testing.assert_allclose(panda.reference, [0, -0.785398, 0, -2.35619, 0, 1.5707, 0.785398])
    # Same self pairs as example-robot-data's own loader gives (44): the SRDF filter holds.
    assert len(panda.self_pairs) == 44
    links = {frozenset((panda.geometry_links[a], panda.geometry_links[b]))
             for a, b in panda.self_pairs}
    assert frozenset(("panda_link0", "panda_link1")) not in links  # SRDF: Adjacent
    assert frozenset(("panda_link0", "panda_hand")) in links


def test_fingers_are_locked_open(panda: Robot) -> None:
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, panda.to_q(panda.reference))
    left = data.oMf[panda.model.getFrameId("panda_leftfinger")].translation
    right = data.oMf[panda.model.getFrameId("panda_rightfinger")].translation
    assert np.linalg.norm(left - right) == pytest.approx(0.08, abs=1e-9)


@pytest.mark.parametrize("name", sorted(BUILTIN_ROBOTS))
def test_every_builtin_robot_is_complete(name: str, registry: RobotRegistry) -> None:
    robot = registry.get(name)
    assert registry.get(name) is robot  # built once
    assert robot.dof == len(robot.joint_names) >= 6
    assert robot.model.existFrame(robot.ee_frame)
    assert np.all(robot.lower < robot.upper)
    assert np.all(robot.velocity_limit > 0) and np.all(robot.effort_limit > 0)
    assert len(robot.self_pairs) > 0
    assert robot.collision_model.ngeoms == len(robot.geometry_links)
    assert CollisionWorld(robot).is_free(robot.reference)
    # Forward kinematics of the end-effector frame agrees with a plain Pinocchio call.
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_q(robot.reference))
    np.testing.assert_allclose(robot.ee_position(robot.reference),
                               data.oMf[robot.ee_frame_id].translation)


def test_ur10_skips_adjacent_links_and_the_pair_its_srdf_disables(
        registry: RobotRegistry) -> None:
    """The UR10's package ships no SRDF; ours disables the base and the upper arm (proved
    apart in test_hulls), and every other pair of links not next to each other is checked."""
    robot = registry.get("ur10")
    chain = ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
             "wrist_2_link", "wrist_3_link", "ee_link"]
    adjacent = {frozenset(p) for p in itertools.pairwise(chain)}
    pairs = {frozenset((robot.geometry_links[a], robot.geometry_links[b]))
             for a, b in robot.self_pairs}
    assert not pairs & adjacent
    assert frozenset(("base_link", "upper_arm_link")) not in pairs
    # Every other pair of the 8 links is checked: 28 pairs less 7 adjacent ones and 1.
    assert len(pairs) == 28 - 7 - 1


def test_unknown_robot_names_the_field(registry: RobotRegistry) -> None:
    with pytest.raises(UnknownRobotError) as err:
        registry.get("kuka")
    assert err.value.field == "robot"
    with pytest.raises(UnknownRobotError):
        load_builtin("../panda")


def test_every_mbm_start_and_goal_is_free(panda: Robot,
                                          mbm: dict[str, list[MbmProblem]]) -> None:
    count = 0
    for problems in mbm.values():
        for problem in problems:
            world = CollisionWorld(panda, problem.obstacles)
            assert not world.static_collisions
            assert world.is_free(problem.start), (problem.scene, problem.index, "start")
            assert world.is_free(problem.goal), (problem.scene, problem.index, "goal")
            np.testing.assert_allclose(panda.ee_position(problem.goal), problem.goal_point,
                                       atol=1e-6)
            count += 1
    assert count == 400


def _push_tcp_into(robot: Robot, x: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Damped least-squares IK on the TCP position, within the joint limits."""
    data = robot.model.createData()
    for _ in range(200):
        q = robot.to_q(x)
        pin.computeJointJacobians(robot.model, data, q)
        pin.framesForwardKinematics(robot.model, data, q)
        err = target - data.oMf[robot.ee_frame_id].translation
        if np.linalg.norm(err) < 1e-3:
            break
        J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)[:3]
        dx = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
        x = np.clip(x + 0.5 * dx, robot.lower, robot.upper)
    return x


def test_configurations_pushed_into_a_shelf_board_collide(
        panda: Robot, mbm: dict[str, list[MbmProblem]]) -> None:
    pushed = 0
    for problem in mbm["bookshelf_small"][:10]:
        world = CollisionWorld(panda, problem.obstacles)
        boards = [o for o in problem.obstacles
                  if isinstance(o, Box) and o.name in ("shelf_bottom", "shelf_top")]
        # The board nearest to the goal point; push the TCP into its middle layer under it.
        board = min(boards, key=lambda b: abs(b.pose.position[2] - problem.goal_point[2]))
        R, p = board.pose.rotation, board.pose.position
        local = R.T @ (problem.goal_point - p)
        local = np.clip(local, -0.4 * board.size, 0.4 * board.size)
        local[2] = 0.0
        target = p + R @ local
        x = _push_tcp_into(panda, problem.goal.copy(), target)
        if np.linalg.norm(panda.ee_position(x) - target) > 5e-3:
            continue  # out of reach from this goal: not a test of the checker
        pushed += 1
        assert not world.is_free(x), problem.index
        assert board.name in {p.second for p in world.colliding_pairs(x)}
    assert pushed >= 5
