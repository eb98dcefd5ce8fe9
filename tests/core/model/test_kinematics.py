"""Inverse kinematics on the real Panda, and the small solver inside it."""

from __future__ import annotations

import numpy as np
import pytest

from core.model.kinematics import _solve_spd3, ee_levers, solve_position_ik
from core.model.robot import Robot


@pytest.mark.parametrize("seed", range(5))
def test_spd3_solve_matches_a_general_solver(seed: int) -> None:
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3, 7)) * rng.uniform(0.01, 2.0)
    if seed == 0:
        J[2] = J[0] + J[1]  # singular J J^T: the damping alone keeps it solvable
    A = J @ J.T
    b = rng.normal(size=3)
    damping = 10.0 ** -rng.uniform(1, 4)
    np.testing.assert_allclose(_solve_spd3(A, damping, b),
                               np.linalg.solve(A + damping * np.eye(3), b), rtol=1e-7,
                               atol=1e-9 * np.abs(b).max() / damping)


def test_ik_reaches_points_the_arm_can_reach(panda: Robot) -> None:
    rng = np.random.default_rng(1)
    data = panda.model.createData()
    reached = 0
    for _ in range(10):
        x = rng.uniform(panda.lower, panda.upper)
        target = panda.ee_position(x)
        ik = solve_position_ik(panda, target, panda.reference, tolerance_m=1e-3, data=data)
        # The reported error is the true distance, whatever the outcome.
        assert ik.error_m == pytest.approx(np.linalg.norm(panda.ee_position(ik.x) - target),
                                           abs=1e-12)
        assert np.all(panda.within_limits(ik.x))
        reached += ik.error_m <= 1e-3
        again = solve_position_ik(panda, target, panda.reference, tolerance_m=1e-3, data=data)
        np.testing.assert_array_equal(again.x, ik.x)
    assert reached >= 8


def test_ik_reports_the_error_it_ends_with_when_the_point_is_out_of_reach(panda: Robot
                                                                          ) -> None:
    target = np.array([3.0, 0.0, 0.5])
    for iterations in (1, 5, 60):
        ik = solve_position_ik(panda, target, panda.reference, max_iterations=iterations)
        assert ik.iterations == iterations
        assert ik.error_m == pytest.approx(np.linalg.norm(panda.ee_position(ik.x) - target),
                                           abs=1e-12)
        assert ik.error_m > 1.5


def test_levers_are_computed_once_per_robot_and_read_only(panda: Robot) -> None:
    levers = ee_levers(panda)
    assert ee_levers(panda) is levers
    with pytest.raises(ValueError):
        levers[0] = 0.0
    # Each bounds the hand's speed per unit of its joint's speed, here and anywhere.
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(panda.lower, panda.upper)
        for k in range(panda.dof):
            dx = np.zeros(panda.dof)
            dx[k] = 1e-6
            moved = np.linalg.norm(panda.ee_position(x + dx) - panda.ee_position(x))
            assert moved <= levers[k] * 1e-6 * (1 + 1e-6)


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7", "slider", "fetch"])
def test_the_reach_sphere_holds_every_end_effector_position(name: str) -> None:
    """Random configurations within the limits put the end-effector point inside the reach
    sphere, sliding joints included; the lift's first joint slides, so its reach counts its own
    travel (the Fetch's goal at 1.07 m from its first joint was refused as beyond 1.0 m)."""
    from core.model.kinematics import reach_radius
    from tests.core.motion.paths import robot_named

    if name == "fetch":
        from pathlib import Path

        from robots.build import build_robot

        root = Path(__file__).resolve().parents[3] / "bench" / "fetch" / "robot"
        robot = build_robot((root / "fetch.urdf").read_text(), name="fetch",
                            ee_frame="gripper_link", srdf=(root / "fetch.srdf").read_text(),
                            mesh_resolver=lambda n: str(root / n))
    else:
        robot = robot_named(name)
    centre, radius = reach_radius(robot)
    rng = np.random.default_rng(3)
    lower, upper = robot.limits_around(robot.reference)
    far = max(float(np.linalg.norm(robot.ee_position(x) - centre))
              for x in rng.uniform(lower, upper, size=(300, robot.dof)))
    assert far <= radius
    if robot.joint_kinds[0].value == "prismatic":
        travel = max(abs(robot.lower[0]), abs(robot.upper[0]))
        assert radius > float(ee_levers(robot)[1]) + 0.9 * travel  # its own travel counts


@pytest.mark.parametrize("name", ["ur5", "panda", "fetch"])
def test_turned_twins_are_the_same_posture_a_whole_turn_away_inside_the_limits(
        name: str) -> None:
    """Every twin differs from the configuration in one revolute joint by a whole number of
    turns, stays inside the limits and puts every frame where the configuration does; a UR5
    (five joints +-2 pi) has one twin for each, the Panda (every range
    under a turn) and the Fetch (its rolls one turn, its torso sliding) none."""
    import pinocchio as pin

    from robots.builtin import load_builtin
    from tests.core.motion.paths import fetch_problem

    robot = fetch_problem("box", 0)[0].robot if name == "fetch" else load_builtin(name)
    rng = np.random.default_rng(3)
    data, twin_data = robot.model.createData(), robot.model.createData()
    for x in rng.uniform(*robot.limits_around(robot.reference), size=(20, robot.dof)):
        twins = robot.turned_twins(x)
        assert twins.shape[1] == robot.dof
        if name != "ur5":
            assert len(twins) == 0
            continue
        # Every joint but the elbow (+-pi, one turn in all): |x_k| < 2 pi, one other turn fits.
        assert len(twins) == 5 and 2 not in np.flatnonzero(twins != x) % robot.dof
        pin.framesForwardKinematics(robot.model, data, robot.to_q(x))
        for twin in twins:
            moved = np.flatnonzero(twin != x)
            assert len(moved) == 1
            turns = (twin - x)[moved[0]] / (2 * np.pi)
            assert abs(turns - round(turns)) < 1e-12 and round(turns) != 0
            assert np.all(robot.within_limits(twin))
            pin.framesForwardKinematics(robot.model, twin_data, robot.to_q(twin))
            for a, b in zip(data.oMf, twin_data.oMf, strict=True):
                np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=1e-12)
