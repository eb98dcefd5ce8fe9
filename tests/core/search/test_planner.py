"""The planner: known answers on a two-link arm, every outcome, and real Panda problems."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld, PairKind
from core.errors import InvalidInputError
from core.model.robot import Robot
from core.model.scene import Box, Pose
from core.search.costs import Criterion
from core.search.goal_set import GoalSet
from core.search.planner import Heuristic, PlannerOptions, PlanStatus, plan_path
from robots.build import build_robot
from tests.robots_planar import two_link_urdf


@pytest.fixture(scope="module")
def arm() -> Robot:
    return build_robot(two_link_urdf(), name="two_link", ee_frame="tip")


def yaw(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


# A* on the lattice: admissible straight-line estimate, w = 0.5, no goal snapping and no
# trees, so the answer is the cheapest lattice path into the tolerance ball.
ASTAR = dict(heuristic=Heuristic.STRAIGHT_LINE, weight=0.5, snap_ik_iterations=0,
             refinements=0, tolerance_m=0.03, step_rad=0.05, connect_after=-1)


def lattice_optimum(world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
                    options: PlannerOptions) -> float:
    """The cheapest lattice path's energy by plain Dijkstra (no heuristic), for comparison."""
    import heapq

    robot, r = world.robot, options.step_rad
    force = np.asarray(robot.effort_limit)
    lo = np.ceil((robot.lower - start) / r - 1e-9).astype(int)
    hi = np.floor((robot.upper - start) / r + 1e-9).astype(int)
    best = {(0, 0): 0.0}
    heap = [(0.0, (0, 0))]
    done = set()
    while heap:
        g, v = heapq.heappop(heap)
        if v in done:
            continue
        done.add(v)
        x = start + r * np.array(v)
        if np.linalg.norm(robot.ee_position(x) - goal) <= options.tolerance_m:
            return g
        for k in range(2):
            for s in (1, -1):
                n = list(v)
                n[k] += s
                n = tuple(n)
                if not lo[k] <= n[k] <= hi[k] or n in done:
                    continue
                xn = start + r * np.array(n)
                if not world.is_free(xn) or not world.motion_is_free(
                        x, xn, resolution_m=options.motion_resolution_m):
                    continue
                gn = g + r * force[k]
                if gn < best.get(n, math.inf):
                    best[n] = gn
                    heapq.heappush(heap, (gn, n))
    return math.inf


def test_the_arm_goes_the_long_way_around_a_wall(arm: Robot) -> None:
    # Goal straight out at 2.5 rad; a wall along the ray at 1.25 rad blocks every posture of
    # the arm that sweeps past it, so j1 must turn the other way: to 2.5 - 2 pi = -3.78 rad.
    wall = Box(name="wall", pose=Pose(position=0.8 * np.array([math.cos(1.25),
                                                               math.sin(1.25), 0.0]),
                                      orientation=yaw(1.25)),
               size=np.array([1.0, 0.04, 0.2]))
    world = CollisionWorld(arm, [wall])
    goal = np.array([math.cos(2.5), math.sin(2.5), 0.0])
    options = PlannerOptions(**dict(ASTAR, step_rad=0.1, tolerance_m=0.05))
    result = plan_path(world, goal, np.zeros(2), options)
    assert result.status is PlanStatus.SOLVED
    j1 = result.waypoints[:, 0]
    assert np.all(np.diff(j1) <= 0)  # never a step towards the wall
    assert j1[-1] == pytest.approx(2.5 - 2 * math.pi, abs=0.15)
    assert result.ee_error_m <= 0.05
    # A* with the admissible estimate and w = 0.5 finds the lattice optimum.
    assert result.cost == pytest.approx(lattice_optimum(world, goal, np.zeros(2), options))
    assert result.transitions == len(result.waypoints) - 1
    assert result.goal_directedness == pytest.approx(result.transitions / result.expanded)


def test_energy_and_time_criteria_choose_different_elbows(arm: Robot) -> None:
    # From a bent start, the goal has an elbow-up solution that moves j2 a lot and an
    # elbow-down one that moves j1 a lot. Joint 2 is expensive in energy, joint 1 slow.
    world = CollisionWorld(arm)
    start = np.array([0.0, -0.5])
    goal = np.array([0.6, 0.6, 0.0])
    common = dict(ASTAR, force=(1.0, 10.0), velocity=(0.1, 10.0))
    energy = plan_path(world, goal, start, PlannerOptions(criterion=Criterion.ENERGY,
                                                          **common))
    timed = plan_path(world, goal, start, PlannerOptions(criterion=Criterion.TIME, **common))
    assert energy.solved and timed.solved
    assert energy.waypoints[-1, 1] < 0 < timed.waypoints[-1, 1]
    assert energy.cost_unit == "J" and timed.cost_unit == "s"


def test_small_weight_expands_fewer_vertices(arm: Robot) -> None:
    world = CollisionWorld(arm)
    start, goal = np.array([0.0, -0.5]), np.array([0.6, 0.6, 0.0])
    greedy = plan_path(world, goal, start, PlannerOptions(**dict(ASTAR, weight=0.05)))
    balanced = plan_path(world, goal, start, PlannerOptions(**ASTAR))
    assert greedy.solved and balanced.solved
    assert greedy.expanded < balanced.expanded
    assert greedy.goal_directedness > balanced.goal_directedness


def test_start_in_collision_names_the_pair(arm: Robot) -> None:
    block = Box(name="block", pose=Pose(position=np.array([0.5, 0.0, 0.0])),
                size=np.array([0.1, 0.1, 0.1]))
    result = plan_path(CollisionWorld(arm, [block]), np.array([0.0, 1.0, 0.0]), np.zeros(2))
    assert result.status is PlanStatus.START_INVALID
    assert "block" in result.message and result.collisions
    assert result.waypoints.shape == (0, 2)


def test_start_outside_limits_names_the_joint(arm: Robot) -> None:
    result = plan_path(CollisionWorld(arm), np.array([0.0, 1.0, 0.0]), np.array([0.0, 2.9]))
    assert result.status is PlanStatus.START_INVALID and "j2" in result.message


def test_goal_out_of_reach(arm: Robot) -> None:
    result = plan_path(CollisionWorld(arm), np.array([3.0, 0.0, 0.0]), np.zeros(2))
    assert result.status is PlanStatus.GOAL_UNREACHABLE and not result.solved


def test_enclosed_goal_exhausts_the_lattice(arm: Robot) -> None:
    # A post through the goal point: the tip can never get there.
    post = Box(name="post", pose=Pose(position=np.array([0.0, 0.8, 0.0])),
               size=np.array([0.2, 0.2, 0.4]))
    options = PlannerOptions(**dict(ASTAR, step_rad=0.2, tolerance_m=0.01))
    result = plan_path(CollisionWorld(arm, [post]), np.array([0.0, 0.8, 0.0]), np.zeros(2),
                       options)
    assert result.status is PlanStatus.NO_PATH
    assert result.forbidden_states > 0 and result.expanded > 0


def test_budget_exhausted(arm: Robot) -> None:
    options = PlannerOptions(**dict(ASTAR, max_expansions=3))
    result = plan_path(CollisionWorld(arm), np.array([math.cos(2.5), math.sin(2.5), 0.0]),
                       np.zeros(2), options)
    assert result.status is PlanStatus.BUDGET_EXHAUSTED and result.expanded == 3


@pytest.mark.parametrize("long_moves, last_step", [((5,), 0.05), ((), 0.075)])
def test_out_of_budget_retries_without_long_moves_before_coarsening(
        arm: Robot, long_moves: tuple[int, ...], last_step: float) -> None:
    # Two attempts of 3 expansions each, too few: after the first, a search with long moves
    # tries the same lattice with single steps; one without them goes 1.5 times coarser.
    options = PlannerOptions(**dict(ASTAR, max_expansions=6, refinements=1,
                                    long_moves=long_moves))
    result = plan_path(CollisionWorld(arm), np.array([math.cos(2.5), math.sin(2.5), 0.0]),
                       np.zeros(2), options)
    assert result.status is PlanStatus.BUDGET_EXHAUSTED and result.expanded == 6
    assert result.step_rad == pytest.approx(last_step)


def test_an_attempt_restarts_after_its_share_of_expansions(arm: Robot) -> None:
    # A* needs some 1300 expansions at step 0.1 here. Without the cap the first of two
    # attempts has half of 10000 and solves at that step; with a first share of 1000 it
    # stops, and the last attempt, 1.5 times coarser, solves with the rest: the same plan
    # every time, whatever the machine's speed.
    goal, start = np.array([math.cos(2.5), math.sin(2.5), 0.0]), np.zeros(2)
    base = dict(ASTAR, step_rad=0.1, refinements=1, max_expansions=10_000)
    world = CollisionWorld(arm)
    uncapped = plan_path(world, goal, start, PlannerOptions(**base, restart_expansions=0))
    assert uncapped.solved and uncapped.step_rad == pytest.approx(0.1)
    assert 1000 < uncapped.expanded <= 5000
    capped = [plan_path(world, goal, start, PlannerOptions(**base, restart_expansions=1000))
              for _ in range(2)]
    assert all(r.solved for r in capped)
    assert capped[0].step_rad == pytest.approx(0.15) and capped[0].expanded > 1000
    np.testing.assert_array_equal(capped[0].waypoints, capped[1].waypoints)


def test_bad_options_name_the_field() -> None:
    for field, value in (("weight", 0.0), ("weight", 1.0), ("step_rad", 0.0),
                         ("tolerance_m", float("nan")), ("max_expansions", 0),
                         ("timeout_s", -1.0), ("long_moves", (1,)), ("long_moves", (3.5,)),
                         ("field_pad_m", -0.1), ("second_queue_after", -1),
                         ("restart_expansions", -1)):
        with pytest.raises(InvalidInputError) as err:
            PlannerOptions(**{field: value})
        assert err.value.field == field


def check_plan(world: CollisionWorld, problem: MbmProblem, options: PlannerOptions):
    result = plan_path(world, problem.goal_point, problem.start, options)
    assert result.status is PlanStatus.SOLVED, (problem.scene, problem.index, result.message)
    np.testing.assert_array_equal(result.waypoints[0], problem.start)
    assert result.ee_error_m <= options.tolerance_m
    # The reported hand error and path are Pinocchio's, whatever computed them.
    ee = world.robot.ee_positions(result.waypoints)
    assert result.ee_error_m == pytest.approx(np.linalg.norm(ee[-1] - problem.goal_point),
                                              abs=1e-12)
    assert result.ee_path_length_m == pytest.approx(
        np.sum(np.linalg.norm(np.diff(ee, axis=0), axis=1)), abs=1e-10)
    assert np.all(world.robot.within_limits(result.waypoints).all(axis=1))
    # Every transition checked again, independently (plain checks, no margins, the per-joint
    # bound) and four times finer than the planner's resolution r. The planner promises that
    # no robot point comes deeper than r / 2 into anything (a goal grasp between obstacles
    # can graze one by a fraction of a millimetre on its approach): where a sample touches
    # an obstacle, Coal's signed distance must stay within that, and no self pair may touch.
    for a, b in zip(result.waypoints[:-1], result.waypoints[1:], strict=True):
        for x in world.motion_samples(a, b, resolution_m=0.25 * options.motion_resolution_m):
            if not world.is_free(x):
                assert all(p.kind is PairKind.ENVIRONMENT for p in world.colliding_pairs(x))
                assert world.clearance(x) >= -0.5 * options.motion_resolution_m
    # Long moves and the snap are split: no node is more than a step from the next.
    assert np.abs(np.diff(result.waypoints, axis=0)).max() <= result.step_rad + 1e-9
    return result


@pytest.mark.parametrize("scene, index", [("table_pick", 0), ("bookshelf_small", 2),
                                          ("box", 0), ("box", 1)])
def test_real_panda_problems(panda: Robot, mbm: dict[str, list[MbmProblem]], scene: str,
                             index: int) -> None:
    problem = mbm[scene][index]
    world = CollisionWorld(panda, problem.obstacles)
    options = PlannerOptions()
    result = check_plan(world, problem, options)
    assert result.goal_directedness > 0
    # Deterministic: the same request gives the same plan.
    again = plan_path(world, problem.goal_point, problem.start, options)
    np.testing.assert_array_equal(again.waypoints, result.waypoints)
    assert again.expanded == result.expanded


@pytest.mark.parametrize("scene, index", [("table_under_pick", 1), ("box", 4)])
def test_sphere_bounds_change_no_plan(panda: Robot, mbm: dict[str, list[MbmProblem]],
                                      scene: str, index: int) -> None:
    """The spheres' bound only spares Coal checks (the vertices and moves it certifies, the
    stretches of connections it covers): the same plan from the same search, with fewer
    checks."""
    problem = mbm[scene][index]
    plans, checks = [], []
    for spheres in (False, True):
        world = CollisionWorld(panda, problem.obstacles, sphere_bounds=spheres)
        plans.append(plan_path(world, problem.goal_point, problem.start, PlannerOptions()))
        checks.append(world.checks)
        assert (world.bounds > 0) == spheres
    assert plans[0].solved
    np.testing.assert_array_equal(plans[0].waypoints, plans[1].waypoints)
    assert plans[0].expanded == plans[1].expanded
    assert checks[1] < 0.95 * checks[0]


def _fresh_search(panda: Robot, problem: MbmProblem, field: Any):
    """A search at the default step on ``problem``, with nothing estimated yet."""
    from core.search.planner import _criterion, _StepSearch

    world = CollisionWorld(panda, problem.obstacles)
    options = PlannerOptions()
    goal_set = GoalSet(world, problem.goal_point, problem.start, options,
                       np.random.default_rng(0))
    return _StepSearch(world, problem.goal_point, problem.start, options,
                       _criterion(world, options), options.step_rad, goal_set, field=field,
                       long_moves=options.long_moves)


def _some_vertices(dof: int, count: int) -> list[tuple[int, ...]]:
    rng = np.random.default_rng(0)
    return [tuple(int(i) for i in rng.integers(-5, 6, size=dof)) for _ in range(count)]


def test_target_estimates_at_once_match_one_by_one(panda: Robot,
                                                   mbm: dict[str, list[MbmProblem]]) -> None:
    problem = mbm["table_under_pick"][0]
    vertices = _some_vertices(panda.dof, 50)
    answers = []
    for batch in (True, False):
        search = _fresh_search(panda, problem, field=lambda: None)
        if batch:
            queues = [search.to_target(i) for i in range(3)]
            answers.append([q.estimate_many(vertices) for q in queues])
        else:  # the criterion's cost from each vertex to each target, one at a time
            assert search.goal_set.ensure(3) == 3
            targets = search.goal_set.target_array()
            answers.append([[float(search.criterion.edge(targets[i] - search.lattice.config(v)))
                             for v in vertices] for i in range(3)])
    np.testing.assert_allclose(answers[0], answers[1], rtol=1e-12)
    assert np.all(np.isfinite(answers[0]))


def test_field_estimates_at_once_match_one_by_one(panda: Robot,
                                                  mbm: dict[str, list[MbmProblem]]) -> None:
    """The obstacle-aware list, joining late, estimates every open vertex in one go (hand
    positions and field values of all at once): the values of asking one by one."""
    from core.search.heuristics import ObstacleAwareDistance

    problem = mbm["box"][0]
    distance = ObstacleAwareDistance(problem.goal_point, problem.obstacles,
                                     centre=np.zeros(3), radius_m=1.2)
    vertices = _some_vertices(panda.dof, 80)
    answers = []
    for batch in (True, False):
        queue = _fresh_search(panda, problem, field=lambda: (distance, 2.0)).queues()[-1]
        assert queue.estimate_many is not None
        answers.append(queue.estimate_many(vertices) if batch
                       else [queue.heuristic(v) for v in vertices])
    np.testing.assert_allclose(answers[0], answers[1], rtol=0, atol=1e-9)
    assert len(set(answers[0])) > 40  # the vertices read different values


@pytest.mark.parametrize("name", ["panda", "ur5", "ur10", "xarm7", "slider", "fetch"])
def test_goals_that_free_configurations_reach_are_never_called_unreachable(name: str) -> None:
    """For every robot: the tool's point, and its whole pose, at random free configurations
    within the limits are goals a plan can reach, so the answer is never ``goal_unreachable``
    or ``no_path`` (the Fetch's goal 1.07 m from its first joint was, when the reach left out
    the torso lift's travel). The search budget is small: the answer is all that is asked."""
    from core.model.kinematics import tool_rotation
    from core.model.orientation import Orientation
    from tests.core.motion.paths import fetch_problem, robot_named

    robot = fetch_problem("box", 0)[0].robot if name == "fetch" else robot_named(name)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(11)
    lower, upper = robot.limits_around(robot.reference)
    start = robot.reference
    assert world.is_free(start)
    goals = 0
    options = PlannerOptions(max_expansions=20, connect_after=-1)
    while goals < 20:
        x = rng.uniform(lower, upper)
        if not world.is_free(x):
            continue
        goals += 1
        point = robot.ee_position(x)
        rotation = tool_rotation(robot, x)
        pose = Orientation.pose(pin_quaternion(rotation), 0.01)
        for orientation in (None, pose):
            result = plan_path(world, point, start, options, orientation=orientation)
            assert result.status not in (PlanStatus.GOAL_UNREACHABLE, PlanStatus.NO_PATH), (
                f"{name} at {x.round(3).tolist()}: {result.message}")


def pin_quaternion(rotation: np.ndarray) -> list[float]:
    import pinocchio as pin

    q = pin.Quaternion(rotation)
    return [q.x, q.y, q.z, q.w]


def test_a_goal_inside_an_obstacle_is_named_when_the_budget_runs_out(panda: Robot) -> None:
    """A goal point inside a box: inverse kinematics reaches it only in collision, so the goal
    set stays empty and the search runs out of its budget; the answer says what the goal set
    met, with the contacts, so that the user can move the goal or the box."""
    goal = np.array([0.5, 0.0, 0.4])
    box = Box(name="crate", pose=Pose(position=goal), size=[0.12, 0.12, 0.12])
    world = CollisionWorld(panda, [box])
    result = plan_path(world, goal, panda.reference,
                       PlannerOptions(max_expansions=300, timeout_s=5.0))
    assert result.status is PlanStatus.BUDGET_EXHAUSTED
    assert result.goal_set_size == 0
    assert "reached the goal point only in collision" in result.message
    assert "crate" in result.message
    assert result.collisions and all(p.second == "crate" for p in result.collisions)
