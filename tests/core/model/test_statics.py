"""Holding still against gravity: the bound that spares most robots the check holds, and
the robots that need the check get it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from bench.general import robot_named
from core.model.statics import GRAVITY_SHARE, gravity_bound
from robots.builtin import load_builtin
from tests.core.motion.paths import fetch_problem


@pytest.mark.parametrize("name", ["panda", "ur10", "xarm7", "baxter"])
def test_the_bound_holds_at_every_posture_drawn(name: str) -> None:
    robot = robot_named(name)
    bound = gravity_bound(robot.model, robot.lower, robot.upper)
    data = robot.model.createData()
    rng = np.random.default_rng(2)
    for x in rng.uniform(*robot.limits_around(robot.reference), size=(400, robot.dof)):
        tau = np.abs(pin.computeGeneralizedGravity(robot.model, data, robot.to_q(x)))
        assert np.all(tau <= bound + 1e-9)


def test_a_vertical_first_axis_after_a_slide_bears_no_gravity() -> None:
    """The Fetch's shoulder pan turns about the vertical its torso slides along: no gravity
    torque at all, which the bound sees (else the Fetch would pay for a check per posture)."""
    fetch_robot = fetch_problem("box", 0)[0].robot
    bound = gravity_bound(fetch_robot.model, fetch_robot.lower, fetch_robot.upper)
    assert bound[1] == pytest.approx(0.0, abs=1e-9)
    assert bound[0] > 100.0  # the torso bears the whole upper body
    assert not fetch_robot.may_overload


def test_only_robots_that_may_overload_are_checked() -> None:
    for name in ("panda", "ur5", "ur10", "xarm7"):
        robot = load_builtin(name)
        assert not robot.may_overload
        assert robot.gravity_ratio(robot.reference) == 0.0  # not computed
    arm = robot_named("baxter")
    assert arm.may_overload
    X = np.random.default_rng(0).uniform(arm.lower, arm.upper, (300, 7))
    ratios = np.array([arm.gravity_ratio(x) for x in X])
    assert 0.0 < np.mean(ratios > 1.0) < 0.3
    data = arm.model.createData()
    for x, r in zip(X, ratios, strict=True):
        tau = np.abs(pin.computeGeneralizedGravity(arm.model, data, arm.to_q(x)))
        assert r == pytest.approx(float(np.max(tau / arm.effort_limit)))
        assert arm.holds_still(x) == (r <= GRAVITY_SHARE)


def test_a_default_reference_the_drives_hold() -> None:
    """Baxter's zero posture (the arm stretched out) asks 1.13 times left_s1's limit: given
    no reference, the robot gets the nearest posture it holds, and says so."""
    arm = robot_named("baxter")
    assert arm.holds_still(arm.reference)
    assert any(f == "reference" and "asks gravity" in m for f, m in arm.warnings)
