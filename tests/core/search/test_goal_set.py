"""The goal set: lazily made targets, their approaches and the batched variations, on real
Panda problems."""

from __future__ import annotations

import numpy as np
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.model.robot import Robot
from core.search.goal_set import GoalSet
from core.search.planner import PlannerOptions


def test_a_blocked_approach_moves_its_target(panda: Robot,
                                             mbm: dict[str, list[MbmProblem]]) -> None:
    """Approaches are checked only when a plan reaches their target; one found blocked then
    gives way to the next retreat, and the answer tells the plan not to use it."""
    problem = mbm["table_pick"][1]  # its first target has an approach
    world = CollisionWorld(panda, problem.obstacles)
    goal_set = GoalSet(world, problem.goal_point, problem.start, PlannerOptions(),
                       np.random.default_rng(0))
    assert goal_set.ensure(1) >= 1
    target, approach = goal_set.targets[0], goal_set.approaches[0]
    assert len(approach) > 1
    checks = world.checks
    assert goal_set.approach_ok(0) and world.checks > checks
    checks = world.checks
    assert goal_set.approach_ok(0) and world.checks == checks  # checked once
    # A second target whose approach runs through the table.
    rng = np.random.default_rng(3)
    inside = next(x for x in (rng.uniform(panda.lower, panda.upper) for _ in range(1000))
                  if not world.is_free(x))
    goal_set.targets.append(target)
    goal_set.approaches.append(np.vstack([inside, approach[-1:]]))
    goal_set._checked.append(False)
    goal_set._lines.append(iter([np.vstack([target, approach])]))
    version = goal_set.version
    assert not goal_set.approach_ok(1)
    assert goal_set.version == version + 1
    np.testing.assert_array_equal(goal_set.approaches[1], approach)
    assert goal_set.approach_ok(1)
    # With no retreat left, the target is the goal configuration itself, approached directly.
    goal_set.approaches[1] = np.vstack([inside, approach[-1:]])
    goal_set._checked[1] = False
    assert not goal_set.approach_ok(1)
    np.testing.assert_array_equal(goal_set.targets[1], approach[-1])
    assert len(goal_set.approaches[1]) == 0 and goal_set.approach_ok(1)


def test_batched_goal_variations_find_the_same_targets(
        panda: Robot, mbm: dict[str, list[MbmProblem]], monkeypatch: pytest.MonkeyPatch) -> None:
    """A seed's four null-space variations run their IK in one compiled call on robots with
    finite limits; one by one (as for robots with continuous joints) they give the same
    targets from the same random draws."""
    problem = mbm["table_under_pick"][2]
    world = CollisionWorld(panda, problem.obstacles)

    def targets() -> np.ndarray:
        goal_set = GoalSet(world, problem.goal_point, problem.start, PlannerOptions(),
                           np.random.default_rng(3))
        assert goal_set.ensure(6) == 6
        return goal_set.target_array()

    batched = targets()
    monkeypatch.setattr(Robot, "bounded", property(lambda self: False))
    assert not panda.bounded
    np.testing.assert_array_equal(targets(), batched)
