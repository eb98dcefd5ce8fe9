"""Planning with drives that cannot hold every posture against gravity (Baxter's left arm):
no plan passes a posture that asks more than GRAVITY_SHARE of an effort limit, and a start
that asks more than the limit itself is refused, naming the joint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from bench.general import problems, robot_named
from core.collision import CollisionWorld
from core.model.statics import GRAVITY_SHARE
from core.pipeline import MotionOptions, plan_motion
from core.search.planner import PlannerOptions, PlanStatus, plan_path


@pytest.fixture(scope="module")
def arm():
    return robot_named("baxter")  # acceleration limits of 2 rad/s^2, its URDF has none


def test_a_start_gravity_overloads_is_refused(arm) -> None:
    world = CollisionWorld(arm)
    rng = np.random.default_rng(1)
    start = next(x for x in rng.uniform(arm.lower, arm.upper, (500, 7))
                 if arm.gravity_ratio(x) > 1.0 and world.is_free(x))
    result = plan_path(world, arm.ee_position(arm.reference), start)
    assert result.status is PlanStatus.START_INVALID
    assert "left_s1" in result.message and "gravity" in result.message


@pytest.mark.parametrize("index", [0, 1, 6])
def test_plans_keep_to_postures_the_drives_hold(arm, index: int) -> None:
    """Generated problems whose plans passed postures gravity overloads (up to 1.003 times
    left_s1's limit) and ended ``limits_unmet``: now solved, every node held."""
    problem = problems(arm, 7, 0, held=False)[index]
    assert arm.holds_still(problem.start)
    motion = plan_motion(problem.world, problem.goal_point, problem.start,
                         MotionOptions(planner=PlannerOptions(timeout_s=30.0)))
    assert motion.solved, motion.message
    assert motion.verification.limits_ok
    data = arm.model.createData()
    ratios = [np.max(np.abs(pin.computeGeneralizedGravity(arm.model, data, arm.to_q(x)))
                     / arm.effort_limit) for x in motion.plan.waypoints]
    assert max(ratios) <= GRAVITY_SHARE + 1e-9
