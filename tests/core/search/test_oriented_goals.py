"""Goals with an orientation: the planner ends where the tool is turned as asked (known
answers on a two-link arm, where the orientation decides the elbow), the cone of an axis goal,
the failure outcomes and determinism on the Panda."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from core.benchmarks import load_mbm_scene
from core.collision import CollisionWorld, PairKind
from core.model.kinematics import tool_rotation
from core.model.orientation import Orientation
from core.model.robot import Robot
from core.model.scene import Box, Pose
from core.pipeline import plan_motion
from core.search.goal_set import GoalSet
from core.search.options import PlannerOptions
from core.search.planner import PlanStatus, plan_path
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.robots_planar import two_link_urdf

MBM = Path(__file__).resolve().parents[3] / "bench" / "mbm"


@pytest.fixture(scope="module")
def arm() -> Robot:
    return build_robot(two_link_urdf(), name="two_link", ee_frame="tip")


def yaw(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


def elbows(x: float, y: float, l1: float = 0.5, l2: float = 0.5) -> list[np.ndarray]:
    """Both joint solutions of the two-link arm for the tip at (x, y): elbow one way, then
    the other."""
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    out = []
    for q2 in (math.acos(c2), -math.acos(c2)):
        q1 = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        out.append(np.array([q1, q2]))
    return out


GOAL = np.array([0.6, 0.3, 0.0])
START = np.array([0.0, 0.4])


@pytest.mark.parametrize("elbow", [0, 1])
def test_the_orientation_decides_the_elbow(arm: Robot, elbow: int) -> None:
    answer = elbows(*GOAL[:2])[elbow]
    heading = float(answer.sum())  # the tip frame's yaw: both joints turn about z
    world = CollisionWorld(arm, [])
    for orientation in (Orientation.pose(yaw(heading), 0.01),
                        Orientation.axis([1, 0, 0], [math.cos(heading), math.sin(heading), 0],
                                         0.01)):
        plan = plan_path(world, GOAL, START, orientation=orientation)
        assert plan.status is PlanStatus.SOLVED, plan.message
        end = plan.waypoints[-1]
        assert np.linalg.norm(arm.ee_position(end) - GOAL) <= 0.01
        assert orientation.error(tool_rotation(arm, end)) <= 0.01
        assert plan.ee_angle_error_rad == pytest.approx(
            orientation.error(tool_rotation(arm, end)), abs=1e-12)
        # The tolerances leave a few hundredths of a radian, not the other elbow.
        np.testing.assert_allclose(end, answer, atol=0.05)
    # Position alone says nothing of the elbow, and reports no angle.
    assert plan_path(world, GOAL, START).ee_angle_error_rad is None


def test_an_axis_goal_ends_inside_its_cone_and_a_wider_cone_costs_less(arm: Robot) -> None:
    world = CollisionWorld(arm, [])
    answer = elbows(*GOAL[:2])[1]
    heading = float(answer.sum())
    direction = [math.cos(heading), math.sin(heading), 0.0]
    costs = []
    for cone in (0.01, 0.4):
        axis = Orientation.axis([1, 0, 0], direction, cone)
        plan = plan_path(world, GOAL, START, orientation=axis)
        assert plan.status is PlanStatus.SOLVED, plan.message
        tool_x = tool_rotation(arm, plan.waypoints[-1])[:, 0]
        assert math.acos(min(1.0, float(tool_x @ direction))) <= cone + 1e-9
        costs.append(plan.cost)
    assert costs[1] <= costs[0]


def test_a_pose_the_arm_cannot_take_is_unreachable_and_says_why(arm: Robot) -> None:
    world = CollisionWorld(arm, [])
    # Tool z tilted into the plane: a planar arm turns only about z.
    tilted = [math.sin(0.25), 0.0, 0.0, math.cos(0.25)]
    plan = plan_path(world, GOAL, START, orientation=Orientation.pose(tilted, 0.01))
    assert plan.status is PlanStatus.GOAL_UNREACHABLE
    assert plan.at_fault == "goal.orientation"
    assert "no configuration within the joint limits" in plan.message
    axis = Orientation.axis([0, 0, 1], [1, 0, 0], 0.05)
    plan = plan_path(world, GOAL, START, orientation=axis)
    assert plan.status is PlanStatus.GOAL_UNREACHABLE and plan.at_fault == "goal.axis"


def test_a_pose_reached_only_in_collision_is_no_path_with_the_contacts(arm: Robot) -> None:
    answer = elbows(*GOAL[:2])[0]
    # A block on the middle of link1 in the asked elbow's posture: the pose's only
    # configuration collides, though the point is free in the other elbow.
    middle = 0.25 * np.array([math.cos(answer[0]), math.sin(answer[0]), 0.0])
    block = Box(name="block", pose=Pose(position=middle), size=[0.06, 0.06, 0.2])
    world = CollisionWorld(arm, [block])
    assert world.is_free(elbows(*GOAL[:2])[1]) and not world.is_free(answer)
    pose = Orientation.pose(yaw(float(answer.sum())), 0.01)
    plan = plan_path(world, GOAL, START, orientation=pose)
    assert plan.status is PlanStatus.NO_PATH, plan.message
    assert plan.at_fault == "goal.orientation"
    assert any(p.kind is PairKind.ENVIRONMENT and p.second_link == "block"
               for p in plan.collisions)
    # The point alone is still reachable, with the other elbow.
    assert plan_path(world, GOAL, START).solved


def mbm_pose(scene: str, index: int):
    problem = load_mbm_scene(MBM, scene)[index]
    raw = json.loads((MBM / f"{scene}.json").read_text())["problems"][index]
    return problem, Orientation.pose(raw["goal_quats_xyzw_panda_hand_tcp"][0], 0.01)


@pytest.mark.parametrize("scene, index", [("box", 1), ("table_pick", 2), ("bookshelf_small", 3)])
def test_the_panda_plans_to_motion_bench_maker_poses_deterministically(scene: str,
                                                                      index: int) -> None:
    panda = load_builtin("panda")
    problem, pose = mbm_pose(scene, index)
    world = CollisionWorld(panda, problem.obstacles)
    first = plan_motion(world, problem.goal_point, problem.start, orientation=pose)
    assert first.solved, first.message
    assert first.verification is not None and first.verification.limits_ok
    q_end = first.timed.q[-1]
    assert np.linalg.norm(panda.ee_position(q_end) - problem.goal_point) <= 0.01
    assert pose.error(tool_rotation(panda, q_end)) <= 0.01
    again = plan_motion(world, problem.goal_point, problem.start, orientation=pose)
    np.testing.assert_array_equal(first.plan.waypoints, again.plan.waypoints)
    np.testing.assert_array_equal(first.timed.q, again.timed.q)



def test_an_oriented_target_retreats_farther_than_a_point_goals() -> None:
    """In free space the first retreat holds: 3 approach_m for an oriented goal (the hand
    turns before it comes near), 1 for a point goal."""

    panda = load_builtin("panda")
    world = CollisionWorld(panda, [])
    start = panda.reference
    goal = np.array([0.5, 0.1, 0.4])
    options = PlannerOptions()
    down = Orientation.axis([0, 0, 1], [0, 0, -1], 0.05)
    for orientation, length in ((None, 0.1), (down, 0.3)):
        goal_set = GoalSet(world, goal, start, options, np.random.default_rng(0),
                           orientation=orientation)
        assert goal_set.ensure(1) >= 1
        end = goal_set.approaches[0][-1]
        assert np.linalg.norm(panda.ee_position(end) - goal) <= options.tolerance_m
        retreat = np.linalg.norm(panda.ee_position(goal_set.targets[0]) - panda.ee_position(end))
        assert retreat == pytest.approx(length, abs=0.005)
        if orientation is not None:
            # The hand keeps the goal's orientation all along the approach.
            assert all(orientation.holds(tool_rotation(panda, x))
                       for x in goal_set.approaches[0])
