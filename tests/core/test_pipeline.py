"""The whole pipeline keeps every limit: the MotionBenchMaker problems whose tables used to
leave the position limits, a margin kept inside them, and a motion no timing can hold."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.errors import InvalidInputError
from core.model.robot import Robot
from core.motion.smoothing import LIMIT_TOLERANCE
from core.pipeline import MotionOptions, motion_limits, plan_motion, time_nodes
from core.search import PlannerOptions, PlanStatus, plan_path
from robots.build import build_robot
from tests.core.motion.paths import ROBOTS, fetch_problem, path_into_limits, robot_named
from tests.robots_planar import pendulum_urdf, slider_urdf

#: Problems (the scene file's ``index``) whose tables left the Panda's position limits by up
#: to 0.05 rad before the smoother held its curves inside them.
LEFT_LIMITS = {"bookshelf_small": [5, 9, 18, 20], "table_pick": [9, 11, 20],
               "table_under_pick": [5, 7, 11, 14, 17, 20]}
QUICK = {("bookshelf_small", 9), ("table_pick", 20), ("table_under_pick", 7)}
CASES = [pytest.param(scene, index, marks=() if (scene, index) in QUICK else pytest.mark.slow,
                      id=f"{scene}-{index}")
         for scene, indices in LEFT_LIMITS.items() for index in indices]


def _problem(mbm: dict[str, list[MbmProblem]], scene: str, index: int) -> MbmProblem:
    return next(p for p in mbm[scene] if p.index == index)


def _inside(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    return bool(np.all(q >= lower - LIMIT_TOLERANCE) and np.all(q <= upper + LIMIT_TOLERANCE))


@pytest.mark.parametrize(("scene", "index"), CASES)
def test_tables_that_left_the_limits_now_keep_them(
        panda: Robot, mbm: dict[str, list[MbmProblem]], scene: str, index: int) -> None:
    problem = _problem(mbm, scene, index)
    motion = plan_motion(CollisionWorld(panda, problem.obstacles), problem.goal_point,
                         problem.start)
    assert motion.solved and motion.timed is not None and motion.verification is not None
    check = motion.verification
    assert check.collision_free and check.limits_ok and check.position_ok
    assert check.worst_position is not None and float(np.max(check.worst_position)) <= 1.0
    assert _inside(motion.timed.q, panda.lower, panda.upper)
    # Rows inside a box keep the straight motion between them inside: checked anyway.
    mid = 0.5 * (motion.timed.q[1:] + motion.timed.q[:-1])
    assert _inside(mid, panda.lower, panda.upper)
    np.testing.assert_array_equal(motion.timed.q[0], problem.start)
    if motion.smoothed is not None:
        assert motion.smoothed.max_deviation <= motion.smoothed.bound


def test_the_verification_reports_the_positions(panda: Robot,
                                                mbm: dict[str, list[MbmProblem]]) -> None:
    problem = mbm["box"][0]
    motion = plan_motion(CollisionWorld(panda, problem.obstacles), problem.goal_point,
                         problem.start)
    check = motion.verification
    assert motion.timed is not None and check is not None and check.worst_position is not None
    q = motion.timed.q
    mid, half = 0.5 * (panda.lower + panda.upper), 0.5 * (panda.upper - panda.lower)
    np.testing.assert_allclose(check.worst_position, np.max(np.abs(q - mid), axis=0) / half)
    assert check.min_position_margin_rad == pytest.approx(
        float(np.min(np.minimum(q - panda.lower, panda.upper - q))))


def test_a_margin_is_kept_inside_the_limits(panda: Robot,
                                            mbm: dict[str, list[MbmProblem]]) -> None:
    """table_pick #9 runs into a limit of the Panda; with a margin of 0.05 rad the whole
    table (and the plan) keeps that far from every limit."""
    problem = _problem(mbm, "table_pick", 9)
    world = CollisionWorld(panda, problem.obstacles)
    plain = plan_motion(world, problem.goal_point, problem.start)
    assert plain.verification is not None and plain.verification.min_position_margin_rad < 0.01
    margin = 0.05
    gap = np.minimum(problem.start - panda.lower, panda.upper - problem.start)
    assert np.all(gap > margin)  # the start is inside the band
    motion = plan_motion(world, problem.goal_point, problem.start,
                         MotionOptions(position_margin_rad=margin))
    assert motion.solved and motion.timed is not None and motion.verification is not None
    assert motion.verification.min_position_margin_rad >= margin - 1e-9
    assert _inside(motion.timed.q, panda.lower + margin, panda.upper - margin)
    assert _inside(motion.plan.waypoints, panda.lower + margin, panda.upper - margin)
    assert motion.verification.limits_ok


def test_a_joint_that_starts_inside_the_margin_goes_no_farther_out() -> None:
    slider = build_robot(slider_urdf(), name="slider", ee_frame="tip",
                         acceleration_limit=[1.0, 4.0, 4.0])
    start = np.array([0.01, 0.0, 1.0])  # the lift 1 cm above its lower limit
    goal = slider.ee_position(np.array([0.3, 0.8, -0.6]))
    options = MotionOptions(planner=PlannerOptions(step_rad=0.05), position_margin_rad=0.05)
    motion = plan_motion(CollisionWorld(slider), goal, start, options)
    assert motion.solved and motion.timed is not None
    q = motion.timed.q
    assert np.all(q[:, 0] >= 0.01 - LIMIT_TOLERANCE)  # never lower than it started
    assert np.all(q[:, 0] <= 0.4 - 0.05 + LIMIT_TOLERANCE)
    assert np.all(np.abs(q[:, 1:]) <= 2.0 - 0.05 + LIMIT_TOLERANCE)
    assert motion.verification is not None and motion.verification.limits_ok


def test_a_margin_wider_than_half_a_range_is_refused() -> None:
    slider = build_robot(slider_urdf(), name="slider", ee_frame="tip",
                         acceleration_limit=[1.0, 4.0, 4.0])
    with pytest.raises(InvalidInputError) as err:
        plan_motion(CollisionWorld(slider), np.array([0.5, 0.2, 0.2]), np.array([0.2, 0, 0]),
                    MotionOptions(position_margin_rad=0.2))
    assert err.value.field == "position_margin_rad" and "lift" in str(err.value)
    for bad in (-0.1, math.nan, 2.0):
        with pytest.raises(InvalidInputError) as err:
            MotionOptions(position_margin_rad=bad)
        assert err.value.field == "position_margin_rad"


def test_a_start_gravity_holds_beyond_the_limit_is_refused() -> None:
    """A pendulum whose weight alone needs more torque than its drive has (1.56 times at the
    start): no table from there can keep the limit, and the answer says so."""
    pendulum = build_robot(pendulum_urdf(mass=10.0), name="pendulum", ee_frame="tip",
                           acceleration_limit=[2.0])
    goal = pendulum.ee_position(np.array([0.9]))
    motion = plan_motion(CollisionWorld(pendulum), goal, np.array([0.3]),
                         MotionOptions(planner=PlannerOptions(step_rad=0.05)))
    assert motion.status is PlanStatus.START_INVALID and not motion.solved
    assert "j1" in motion.message and "gravity" in motion.message


def test_a_goal_gravity_holds_beyond_the_limit_is_not_planned_to() -> None:
    """The same drive on a lighter pendulum holds it hanging (the start) but not near the
    horizontal, where the only goal configuration is: the search refuses those postures,
    and the answer names gravity, not a collision."""
    pendulum = build_robot(pendulum_urdf(mass=7.0), name="pendulum", ee_frame="tip",
                           acceleration_limit=[2.0])
    assert pendulum.may_overload and pendulum.holds_still(np.array([1.4]))
    assert not pendulum.holds_still(np.array([0.3]))
    goal = pendulum.ee_position(np.array([0.3]))
    motion = plan_motion(CollisionWorld(pendulum), goal, np.array([1.4]),
                         MotionOptions(planner=PlannerOptions(step_rad=0.05, timeout_s=5.0)))
    assert not motion.solved
    assert motion.status in (PlanStatus.NO_PATH, PlanStatus.BUDGET_EXHAUSTED)
    assert "gravity" in motion.message


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_paths_along_the_limits_give_tables_inside_them(name: str, seed: int) -> None:
    """The whole way from discrete plan to table (smoothing held within the limits, the
    tightening, the fall-back's parts and straight transitions) on random paths pressed into the
    limits: every row inside (so the straight motion between rows too), the ends exact, the
    deviation within its bound."""
    robot = robot_named(name)
    step = 0.1 if name != "slider" else 0.05
    nodes = path_into_limits(robot, np.random.default_rng(seed), step)
    world = CollisionWorld(robot)
    timing = time_nodes(world, nodes, step, motion_limits(robot, MotionOptions()),
                        MotionOptions())
    q = timing.timed.q
    assert _inside(q, robot.lower, robot.upper)
    assert timing.check.position_ok and timing.check.worst_position is not None
    assert float(np.max(timing.check.worst_position)) <= 1.0 + 1e-9
    np.testing.assert_array_equal(q[[0, -1]], nodes[[0, -1]])
    if timing.smoothed is not None:
        assert timing.smoothed.max_deviation <= timing.smoothed.bound


def test_a_plan_that_grazes_under_the_dense_check_is_searched_again_finer(
        panda: Robot, mbm: dict[str, list[MbmProblem]]) -> None:
    """The search certifies its transitions at its own resolution, the dense check at 5 mm,
    each covering the motion its own way: with the search at 4 cm, table_pick #14's first
    plan grazes under the dense check in every table, down to the fall-back's straight
    transitions. The search at the check's resolution finds a plan that holds. (Found so
    among the first 20 problems of each class; at the default 1 cm none of the first 40
    needs it since the dense check measures a table's rows by the direction-aware bound.
    Table_pick #9, with a 0.1 rad position margin and the lattice alone, needed it before,
    and bookshelf_small #88 until the fall-back cut its plan only where a curve would not
    hold.)"""
    problem = _problem(mbm, "table_pick", 14)
    world = CollisionWorld(panda, problem.obstacles)
    coarse = PlannerOptions(motion_resolution_m=0.04)
    motion = plan_motion(world, problem.goal_point, problem.start, MotionOptions(planner=coarse))
    assert motion.solved and motion.verification is not None and motion.timed is not None
    assert motion.verification.collision_free and motion.verification.limits_ok
    # Searched at the check's resolution: the first plan is not it.
    first = plan_path(world, problem.goal_point, problem.start, coarse)
    assert first.solved and not np.array_equal(first.waypoints, motion.plan.waypoints)
    finer = plan_path(world, problem.goal_point, problem.start, dataclasses.replace(
        coarse, motion_resolution_m=MotionOptions().verify_resolution_m))
    assert np.array_equal(finer.waypoints, motion.plan.waypoints)


def test_a_curve_held_only_after_halvings_gives_way_to_the_parts_where_they_are_shorter(
        panda: Robot, mbm: dict[str, list[MbmProblem]], monkeypatch: pytest.MonkeyPatch
        ) -> None:
    """Table_under_pick #9's curve holds only after the bound is halved twice or more; the
    plan timed in parts is then compared with it and the shorter table kept (here the curve:
    the parts stop where the curve halved once collides)."""
    import core.pipeline as pipeline

    problem = _problem(mbm, "table_under_pick", 9)
    world = CollisionWorld(panda, problem.obstacles)
    plan = plan_path(world, problem.goal_point, problem.start, PlannerOptions())
    limits = motion_limits(panda, MotionOptions())

    def timing(options: MotionOptions) -> pipeline.Timing:
        return time_nodes(world, plan.waypoints, plan.step_rad, limits, options)

    kept = timing(MotionOptions())
    parts = timing(MotionOptions(tighten_steps=1))  # the parts after one halving
    monkeypatch.setattr(pipeline, "PARTS_FROM", 99)
    curve = timing(MotionOptions())  # the tightest curve that holds, not compared
    assert parts.fallback and not curve.fallback and curve.tightened >= 2
    for t in (kept, parts, curve):
        assert t.check.collision_free and t.check.limits_ok
    assert kept.timed.duration_s == min(parts.timed.duration_s, curve.timed.duration_s)


def test_a_curve_that_collides_is_fitted_closer_only_around_where_it_collides(
        panda: Robot, mbm: dict[str, list[MbmProblem]]) -> None:
    """Table_under_pick #14's first curve (six pieces) cuts into an obstacle in its first
    piece: the bound is halved around there (and wherever a later curve collides), the
    pieces far from it are kept to the bit, and the table is shorter than the one whose
    bound was halved along the whole path."""
    from core.pipeline import _curve_collision, _within_torque

    problem = _problem(mbm, "table_under_pick", 14)
    world = CollisionWorld(panda, problem.obstacles)
    plan = plan_path(world, problem.goal_point, problem.start, PlannerOptions())
    x = plan.waypoints
    limits = motion_limits(panda, MotionOptions())
    first = limits.smooth(x, plan.step_rad)
    at = _curve_collision(world, first)
    assert at is not None and len(first.pieces) > 3 and at < first.pieces[0].u1
    timing = time_nodes(world, x, plan.step_rad, limits, MotionOptions())
    assert timing.check.collision_free and timing.check.limits_ok
    assert timing.smoothed is not None and timing.tightened == 1 and not timing.fallback
    final = timing.smoothed.pieces
    assert final[0].u1 < first.pieces[0].u1  # refitted closer where it collided
    for old, new in zip(first.pieces[-2:], final[-2:], strict=True):  # far from it: kept
        assert (old.u0, old.u1) == (new.u0, new.u1)
        np.testing.assert_array_equal(old.coef, new.coef)
    halved = limits.smooth(x, 0.5 * plan.step_rad)
    assert _curve_collision(world, halved) is None
    whole, _ = _within_torque(panda, lambda acc: limits.time(halved, 0.01, acc),
                              limits.acceleration)
    assert timing.timed.duration_s < whole.duration_s


def test_the_fetch_reaches_a_goal_its_torso_lift_brings_within_reach() -> None:
    """Fetch table_pick #2 was answered goal_unreachable (1.07 m from the first joint, beyond
    a reach of 1.0 m) though MotionBenchMaker's own goal configuration puts the gripper there:
    the reach left out the travel of the first joint, a prismatic torso lift."""
    world, problem = fetch_problem("table_pick", 1)
    motion = plan_motion(world, problem.goal_point, problem.start)
    assert motion.status is PlanStatus.SOLVED, motion.message
    assert motion.verification is not None and motion.verification.limits_ok


def open_box(centre: np.ndarray, inner: tuple[float, float, float],
             wall: float = 0.01) -> list:
    """Five walls around an inner space of ``inner`` (m) at ``centre``, open towards -x (the
    robot's side)."""
    from core.model.scene import Box, Pose

    (cx, cy, cz), (sx, sy, sz) = centre, inner
    hx, hy, hz = (s / 2 + wall / 2 for s in inner)
    return [Box(name="back", pose=Pose(position=[cx + hx, cy, cz]),
                size=[wall, sy + 2 * wall, sz + 2 * wall]),
            *(Box(name=f"side{s:+d}", pose=Pose(position=[cx, cy + s * hy, cz]),
                  size=[sx + 2 * wall, wall, sz + 2 * wall]) for s in (1, -1)),
            *(Box(name=f"lid{s:+d}", pose=Pose(position=[cx, cy, cz + s * hz]),
                  size=[sx + 2 * wall, sy + 2 * wall, wall]) for s in (1, -1))]


@pytest.mark.parametrize("name", ["panda", "xarm7"])
def test_a_goal_inside_a_box_open_on_one_side(name: str) -> None:
    """A narrow passage: the goal 5 cm behind the middle of a 30 x 25 x 25 cm box open towards
    the robot; the hand must go in through the opening. (A 25 x 20 x 20 cm box still fails
    for the Panda within the default budget: the planner's known weakness in narrow
    passages.)"""
    robot = robot_named(name)
    centre = np.array([0.55, 0.0, 0.35])
    world = CollisionWorld(robot, open_box(centre, (0.3, 0.25, 0.25)))
    goal = centre + np.array([0.05, 0.0, 0.0])
    motion = plan_motion(world, goal, robot.reference)
    assert motion.solved, motion.message
    assert motion.verification is not None and motion.verification.collision_free
    assert np.linalg.norm(robot.ee_position(motion.timed.q[-1]) - goal) <= 0.01


def test_a_plan_that_grazes_between_checks_is_planned_clear_of_the_obstacles() -> None:
    """Fetch table_under_pick #10 with its full goal pose (known feasible: the file's goal
    configuration is free). Its plan, certified at 1 cm, grazes the table between two checks;
    so does the plan of the search again at the dense check's 5 mm. It was answered
    ``no_path``; the search with the obstacles kept 2.5 mm further off plans it clear."""
    from core.model.orientation import Orientation

    world, problem = fetch_problem("table_under_pick", 9)
    assert problem.index == 10
    pose = Orientation.pose(problem.goal_quat, 0.01)
    motion = plan_motion(world, problem.goal_point, problem.start, orientation=pose)
    assert motion.solved, motion.message
    assert motion.verification is not None and motion.verification.collision_free
    hand = world.robot.ee_position(motion.timed.q[-1])
    assert np.linalg.norm(hand - problem.goal_point) <= 0.01


def test_a_goal_on_an_object_is_reached_just_off_it_within_the_tolerance() -> None:
    """Fetch table_under_pick #10 with the tool's x axis pointing down (5 degrees): the goal
    point is on the can, so the 1700-odd goal configurations the seeds find all touch it, and
    the plan was answered ``no_path``. A free one keeps the tool a few millimetres off the
    point, inside the 1 cm tolerance: the goal set aims the inverse kinematics half the
    tolerance off the point from each of them, and the plan reaches the goal."""
    from core.model.orientation import Orientation

    world, problem = fetch_problem("table_under_pick", 9)
    assert problem.index == 10
    down = Orientation.axis([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], math.radians(5.0))
    motion = plan_motion(world, problem.goal_point, problem.start, orientation=down)
    assert motion.solved, motion.message
    assert motion.verification is not None and motion.verification.collision_free
    hand = world.robot.ee_position(motion.timed.q[-1])
    assert np.linalg.norm(hand - problem.goal_point) <= 0.01
    assert motion.plan.ee_angle_error_rad is not None
    assert motion.plan.ee_angle_error_rad <= math.radians(5.0)


def test_the_fetch_plans_deterministically() -> None:
    world, problem = fetch_problem("table_pick", 0)
    first, again = (plan_motion(world, problem.goal_point, problem.start) for _ in range(2))
    assert first.solved and again.solved
    np.testing.assert_array_equal(first.plan.waypoints, again.plan.waypoints)
    np.testing.assert_array_equal(first.timed.q, again.timed.q)
