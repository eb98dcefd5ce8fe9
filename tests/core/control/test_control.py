"""Control laws and their simulated closed loop: known answers (a loop without mismatch tracks
the table to what the sampling leaves; a pendulum's response is the analytic second-order one
of the chosen bandwidth and damping), saturation, a graze the check must catch, and the
pipeline's use of them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.benchmarks import load_mbm_scene
from core.collision import CollisionWorld
from core.control import (
    ControlLaw,
    ControlOptions,
    Reference,
    assess,
    simulate,
    synthesise,
)
from core.errors import InvalidInputError
from core.model.robot import Robot
from core.model.scene import Box, Pose
from core.motion.dynamics import torques
from core.motion.smoothing import smooth
from core.motion.timing import time_path
from core.pipeline import MotionOptions, MotionPlan, plan_motion
from core.search.planner import PlannerOptions
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.robots_planar import pendulum_urdf
from tests.service.server import REPO


@pytest.fixture(scope="module")
def panda_motion() -> tuple[CollisionWorld, MotionPlan, np.ndarray]:
    panda = load_builtin("panda")
    problem = load_mbm_scene(REPO / "bench" / "mbm", "box")[0]
    world = CollisionWorld(panda, problem.obstacles)
    motion = plan_motion(world, problem.goal_point, problem.start)
    assert motion.solved
    return world, motion, problem.goal_point


@pytest.fixture(scope="module")
def pendulum() -> Robot:
    return build_robot(pendulum_urdf(), name="pendulum", ee_frame="tip")


def reference_of(motion: MotionPlan) -> Reference:
    timed = motion.timed
    assert timed is not None
    return Reference(timed.t, timed.q, timed.qd, timed.qdd)


def test_the_reference_meets_the_rows_and_is_one_curve(panda_motion) -> None:
    _, motion, _ = panda_motion
    timed = motion.timed
    ref = reference_of(motion)
    for i in (0, 7, len(timed.t) // 2, len(timed.t) - 1):
        q, qd, qdd = ref.at(float(timed.t[i]))
        np.testing.assert_allclose(q, timed.q[i], atol=1e-12)
        np.testing.assert_allclose(qd, timed.qd[i], atol=1e-9)
        np.testing.assert_allclose(qdd, timed.qdd[i], atol=1e-7)
    # Between rows velocity and acceleration are the position's derivatives.
    t, h = 0.5 * (timed.t[3] + timed.t[4]), 1e-6
    (qa, _, _), (qm, vm, am), (qb, _, _) = ref.at(t - h), ref.at(t), ref.at(t + h)
    np.testing.assert_allclose((qb - qa) / (2 * h), vm, atol=1e-6)
    np.testing.assert_allclose((qb - 2 * qm + qa) / h**2, am, atol=1e-2)


def test_without_mismatch_computed_torque_tracks_to_what_sampling_leaves(panda_motion) -> None:
    """The error comes from holding each torque over a control period alone: first order in
    the period (halving it halves the error), and small."""
    world, motion, _ = panda_motion
    ref = reference_of(motion)
    errors = []
    for rate in (1000.0, 2000.0):
        options = ControlOptions(rate_hz=rate)
        gains = synthesise(world.robot, motion.timed.q, motion.tau, options)
        sim = simulate(world.robot, ref, gains, options)
        errors.append(float(np.max(np.abs(sim.q - sim.q_ref))))
        assert sim.saturated == 0
    assert errors[0] < 5e-4
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)


def test_pd_gains_keep_the_sampled_loop_of_aligned_joints_stable(panda_motion) -> None:
    """The Panda's first and third joints nearly aligned make a light combined mode; PD gains
    sized on each joint's own diagonal inertia made the 1 kHz loop unstable (it saturated
    without any mismatch). The gains now keep its sampled damping within the limit."""
    import pinocchio as pin

    from core.control.laws import SAMPLED_DAMPING_LIMIT

    world, motion, _ = panda_motion
    options = ControlOptions(law=ControlLaw.PD_GRAVITY)
    gains = synthesise(world.robot, motion.timed.q, motion.tau, options)
    data = world.robot.model.createData()
    worst = 0.0
    for q in motion.timed.q[::5]:
        M = pin.crba(world.robot.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        worst = max(worst, float(np.max(np.linalg.eigvals(
            np.linalg.solve(M, np.diag(gains.kd))).real)) / options.rate_hz)
    assert worst <= SAMPLED_DAMPING_LIMIT * 1.05
    sim = simulate(world.robot, reference_of(motion), gains, options)
    assert sim.saturated == 0 and np.max(np.abs(sim.q - sim.q_ref)) < 0.2


@pytest.mark.parametrize("law", list(ControlLaw))
@pytest.mark.parametrize("zeta", [1.0, 0.4])
def test_a_pendulum_responds_as_the_analytic_second_order_loop(
        pendulum: Robot, law: ControlLaw, zeta: float) -> None:
    """Held at q = 0 from q = 0.1 rad at rest: with an exact model both laws make
    e'' + 2 zeta w e' + w^2 e = 0, whose response is known in closed form."""
    f = 3.0
    options = ControlOptions(law=law, bandwidth_hz=f, damping_ratio=zeta, rate_hz=2000.0,
                             settle_s=1.5)
    rest = np.zeros((2, 1))
    ref = Reference(np.array([0.0, 0.5]), rest, rest, rest)
    gains = synthesise(pendulum, rest, torques(pendulum, rest, rest, rest), options)
    e0 = 0.1
    sim = simulate(pendulum, ref, gains, options, initial=(np.array([e0]), np.zeros(1)))
    w, t = 2 * math.pi * f, sim.t
    if zeta == 1.0:
        analytic = e0 * (1 + w * t) * np.exp(-w * t)
    else:
        wd = w * math.sqrt(1 - zeta**2)
        analytic = e0 * np.exp(-zeta * w * t) * (np.cos(wd * t)
                                                  + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    # The zero-order hold delays the loop by half a period: an error of about w dt / 2.
    assert np.max(np.abs(sim.q[:, 0] - analytic)) <= e0 * w / options.rate_hz
    assert sim.saturated == 0


def test_a_payload_beyond_the_torque_limits_saturates_and_is_reported(panda_motion) -> None:
    world, motion, goal = panda_motion
    options = ControlOptions(payload_kg=25.0)
    gains = synthesise(world.robot, motion.timed.q, motion.tau, options)
    sim = simulate(world.robot, reference_of(motion), gains, options)
    report = assess(world, sim, goal, 0.01)
    assert sim.saturated > 0 and report.saturated and report.worst_torque_ratio > 1.0
    assert not report.safe and "saturates the drives" in report.advice()
    # Within the limits the same loop does not saturate.
    light = ControlOptions(payload_kg=0.5)
    sim = simulate(world.robot, reference_of(motion),
                   synthesise(world.robot, motion.timed.q, motion.tau, light), light)
    assert sim.saturated == 0


def graze_scene(pendulum: Robot) -> tuple[CollisionWorld, Reference, np.ndarray, np.ndarray]:
    """The pendulum lowered from -0.5 rad to horizontal onto a block that its link clears by
    2 mm at the end: the table is collision-free, a sag of more than 2 mm is not."""
    half = 0.025  # the link's half thickness
    block = Box(name="block", pose=Pose(position=[0.4, 0.0, -half - 0.002 - 0.05]),
                size=[0.1, 0.3, 0.1])
    world = CollisionWorld(pendulum, [block])
    path = smooth(np.array([[-0.5], [0.0]]), 1.0)
    timed = time_path(path, velocity=np.array([1.0]), acceleration=np.array([2.0]))
    assert world.clearance(timed.q[-1]) == pytest.approx(0.002, abs=1e-4)
    assert all(world.is_free(x) for x in timed.q)
    tau = torques(pendulum, timed.q, timed.qd, timed.qdd)
    return world, Reference(timed.t, timed.q, timed.qd, timed.qdd), timed.q, tau


@pytest.mark.parametrize("law", list(ControlLaw))
def test_a_simulated_motion_that_grazes_an_obstacle_is_caught(pendulum: Robot,
                                                              law: ControlLaw) -> None:
    world, ref, q, tau = graze_scene(pendulum)
    tip = pendulum.ee_position(q[-1])
    exact = ControlOptions(law=law)
    report = assess(world, simulate(pendulum, ref, synthesise(pendulum, q, tau, exact), exact),
                    tip, 0.01)
    assert report.collision_free and report.max_ee_deviation_m < 0.002
    # A 1 kg payload at the tip, unknown to the law: it sags by ~5 mm at 5 Hz.
    heavy = ControlOptions(law=law, payload_kg=1.0)
    report = assess(world, simulate(pendulum, ref, synthesise(pendulum, q, tau, heavy), heavy),
                    tip, 0.01)
    assert report.max_ee_deviation_m > 0.002
    assert not report.collision_free and not report.safe
    assert report.min_clearance_m <= 0.0 and "collides" in report.advice()


def test_the_noise_is_seeded(panda_motion) -> None:
    world, motion, _ = panda_motion
    runs = []
    for seed in (1, 1, 2):
        options = ControlOptions(torque_noise_nm=0.5, seed=seed, viscous=0.1, coulomb=0.2)
        gains = synthesise(world.robot, motion.timed.q, motion.tau, options)
        runs.append(simulate(world.robot, reference_of(motion), gains, options).q)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_the_pipeline_adds_the_loop_only_when_asked(panda_motion) -> None:
    world, motion, _ = panda_motion
    problem = load_mbm_scene(REPO / "bench" / "mbm", "box")[0]
    assert motion.control is None
    options = MotionOptions(control=ControlOptions(payload_kg=0.5, model_error=0.05))
    controlled = plan_motion(world, problem.goal_point, problem.start, options)
    assert controlled.control is not None and controlled.control.report.safe
    assert controlled.control.retimed == 0
    # The same table as without control: nothing was retimed.
    np.testing.assert_array_equal(controlled.timed.q, motion.timed.q)


def test_the_pipeline_retimes_a_table_whose_loop_saturates(pendulum: Robot) -> None:
    """A payload that the drives hold only when the motion is slow: the fast table saturates
    (the acceleration's torque on top of gravity's), a slower one passes, and the answer says
    it was retimed."""
    world = CollisionWorld(pendulum, [])
    start, goal = np.array([-0.3]), pendulum.ee_position(np.array([0.3]))
    # 2 kg link + 1.5 kg at 0.5 m, near horizontal: gravity asks 17 of the 30 N m, and
    # accelerating at 20 rad/s^2 another 17 (the law knows of 10: the table holds the limit);
    # the unknown payload sags by 7 mm at rest, inside the goal's 1 cm.
    control = ControlOptions(payload_kg=1.5, settle_s=1.0)
    options = MotionOptions(acceleration_limit=(20.0,), velocity_limit=(2.0,), control=control)
    motion = plan_motion(world, goal, start, options)
    assert motion.solved and motion.control is not None
    assert motion.control.tried >= 1
    assert motion.control.retimed >= 1 and motion.control.report.safe, motion.control.advice
    assert "% of the velocity and acceleration limits" in motion.message
    assert np.max(np.abs(motion.timed.qdd)) <= 20.0 * 0.5**motion.control.retimed + 1e-9


@pytest.mark.parametrize("kwargs, field", [
    ({"bandwidth_hz": 0.0}, "bandwidth_hz"),
    ({"bandwidth_hz": 30.0, "rate_hz": 200.0}, "bandwidth_hz"),
    ({"damping_ratio": 9.0}, "damping_ratio"),
    ({"rate_hz": 50.0}, "rate_hz"),
    ({"payload_kg": -1.0}, "payload_kg"),
    ({"model_error": 2.0}, "model_error"),
    ({"torque_noise_nm": math.nan}, "torque_noise_nm"),
])
def test_bad_control_options_name_their_field(kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidInputError) as err:
        ControlOptions(**kwargs)
    assert err.value.field == field


def test_friction_per_joint_must_match_the_robot() -> None:
    with pytest.raises(InvalidInputError) as err:
        ControlOptions(viscous=(0.1, 0.2)).friction(7)
    assert err.value.field == "friction.viscous"
    viscous, coulomb = ControlOptions(viscous=0.3, coulomb=(1.0, 2.0)).friction(2)
    np.testing.assert_array_equal(viscous, [0.3, 0.3])
    np.testing.assert_array_equal(coulomb, [1.0, 2.0])


def test_a_position_margin_is_room_for_the_loop() -> None:
    """A table that runs along a joint limit leaves the simulated loop no room: its tracking
    error, however small, takes it past. With a margin the table keeps inside, the loop is
    checked against the robot's own limits and passes. (The lattice's plan: the two trees
    plan this problem another way, which stays 1e-5 rad inside.)"""
    panda = load_builtin("panda")
    # Its table reaches joint 5's lower limit on the way (the start is far from it).
    problem = next(p for p in load_mbm_scene(REPO / "bench" / "mbm", "bookshelf_small")
                   if p.index == 5)
    world = CollisionWorld(panda, problem.obstacles)
    control = ControlOptions(retime_tries=0)
    lattice = PlannerOptions(connect_after=-1)
    tight = plan_motion(world, problem.goal_point, problem.start,
                        MotionOptions(planner=lattice, control=control))
    assert tight.solved and tight.verification.min_position_margin_rad < 1e-6
    assert not tight.control.report.within_limits
    assert "position_margin_rad" in tight.control.advice
    roomy = plan_motion(world, problem.goal_point, problem.start,
                        MotionOptions(planner=lattice, control=control,
                                      position_margin_rad=0.01))
    assert roomy.solved and roomy.control.report.within_limits, roomy.control.advice
