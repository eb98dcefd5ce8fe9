"""The chain's compiled kinematics against Pinocchio and plain statements of the same loops."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from core.model._kernels import (
    chain_hands,
    chain_null_projector,
    chain_placements,
    chain_position_ik,
    chain_position_iks,
    log3,
)
from core.model.kinematics import Chain, cartesian_line, solve_position_ik
from core.model.robot import Robot
from robots.builtin import load_builtin

ARMS = ["panda", "ur5", "xarm7"]


def _arm(name: str) -> tuple[Robot, Chain]:
    robot = load_builtin(name)
    chain = Chain.of(robot)
    assert chain is not None
    return robot, chain


def test_log3_matches_pinocchio_small_large_and_near_half_turns() -> None:
    import pinocchio as pin

    rng = np.random.default_rng(2)
    angles = [1e-9, 1e-5, 1e-3, 0.3, 1.5, 3.0, math.pi - 1e-4, math.pi - 1e-7, math.pi]
    for angle in angles:
        for _ in range(5):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R = pin.exp3(angle * axis)
            expected = pin.log3(R)
            got = log3(np.ascontiguousarray(R))
            if angle > math.pi - 1e-3:  # axis and -axis are the same turn at pi
                assert np.linalg.norm(got) == pytest.approx(np.linalg.norm(expected), abs=1e-6)
                np.testing.assert_allclose(pin.exp3(got), R, atol=1e-6)
            else:
                np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ARMS)
def test_compiled_cartesian_line_takes_the_same_steps(name: str) -> None:
    robot, chain = _arm(name)
    rng = np.random.default_rng(9)
    followed = 0
    for _ in range(25):
        x = rng.uniform(robot.lower, robot.upper)
        target = robot.ee_position(x) + rng.normal(scale=0.06, size=3)
        plain = cartesian_line(robot, x, target)
        fast = cartesian_line(robot, x, target, chain=chain)
        assert (plain is None) == (fast is None)
        if plain is not None and fast is not None:
            followed += 1
            np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-8)
    assert followed >= 10


@pytest.mark.parametrize("name", ARMS)
def test_compiled_ik_takes_the_same_steps_as_the_pinocchio_loop(name: str) -> None:
    robot, chain = _arm(name)
    rng = np.random.default_rng(7)
    data = robot.model.createData()
    reached = 0
    for _ in range(20):
        target = robot.ee_position(rng.uniform(robot.lower, robot.upper))
        seed = rng.uniform(robot.lower, robot.upper)
        for iterations in (3, 60):
            plain = solve_position_ik(robot, target, seed, tolerance_m=1e-3,
                                      max_iterations=iterations, data=data)
            fast = solve_position_ik(robot, target, seed, tolerance_m=1e-3,
                                     max_iterations=iterations, chain=chain)
            assert fast.iterations == plain.iterations
            np.testing.assert_allclose(fast.x, plain.x, rtol=0, atol=1e-9)
            assert fast.error_m == pytest.approx(plain.error_m, abs=1e-9)
            assert fast.error_m == pytest.approx(np.linalg.norm(robot.ee_position(fast.x)
                                                                - target), abs=1e-12)
        reached += fast.error_m <= 1e-3
    assert reached >= 12  # most random reachable points are reached


@pytest.mark.parametrize("name", ARMS)
def test_compiled_hands_match_forward_kinematics(name: str) -> None:
    robot, chain = _arm(name)
    X = np.random.default_rng(3).uniform(robot.lower, robot.upper, size=(30, robot.dof))
    np.testing.assert_allclose(chain_hands(X, *chain.arrays), robot.ee_positions(X),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ARMS)
def test_compiled_placements_match_pinocchio(name: str) -> None:
    robot, chain = _arm(name)
    data = robot.model.createData()
    for x in np.random.default_rng(4).uniform(robot.lower, robot.upper, size=(10, robot.dof)):
        R, o, hand = chain_placements(x, *chain.arrays)
        pin.framesForwardKinematics(robot.model, data, robot.to_q(x))
        for j in range(1, robot.model.njoints):
            np.testing.assert_allclose(R[j], data.oMi[j].rotation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(o[j], data.oMi[j].translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(hand, data.oMf[robot.ee_frame_id].translation, rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize("name", ARMS)
def test_compiled_null_projector_matches_pinocchio_and_pinv(name: str) -> None:
    robot, chain = _arm(name)
    data = robot.model.createData()
    for x in np.random.default_rng(5).uniform(robot.lower, robot.upper, size=(10, robot.dof)):
        J = np.asarray(pin.computeFrameJacobian(robot.model, data, robot.to_q(x),
                                                robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
                       ).reshape(6, -1)[:3]
        P = chain_null_projector(x, *chain.arrays)
        np.testing.assert_allclose(P, np.eye(robot.dof) - np.linalg.pinv(J) @ J, atol=1e-12)
        np.testing.assert_allclose(J @ P, 0.0, atol=1e-12)  # the hand point does not move


@pytest.mark.parametrize("name", ARMS)
def test_batched_ik_is_the_single_ik_row_by_row(name: str) -> None:
    robot, chain = _arm(name)
    rng = np.random.default_rng(8)
    lower, upper = robot.limits_around(robot.reference)
    seeds = rng.uniform(lower, upper, size=(5, robot.dof))
    target = robot.ee_position(robot.reference) + np.array([0.05, -0.03, 0.02])
    X, errors = chain_position_iks(seeds, target, lower, upper, 1e-4, 60, 1e-3,
                                   *chain.arrays)
    for seed, x, error in zip(seeds, X, errors, strict=True):
        one, one_error, _ = chain_position_ik(seed.copy(), target, lower, upper, 1e-4, 60,
                                              1e-3, *chain.arrays)
        np.testing.assert_array_equal(x, one)
        assert error == one_error
    assert np.sum(errors <= 1e-4) >= 3  # most seeds reach the point
