"""Timing, torques, energy and verification of a smoothed path, and the whole pipeline."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.errors import InvalidInputError, ReachplanError
from core.model.robot import Robot
from core.model.scene import Box, Pose
from core.motion.dynamics import mechanical_energy, torques
from core.motion.smoothing import smooth
from core.motion.timing import TimedPath, table_jerk, time_path
from core.motion.verification import verify
from core.pipeline import MotionOptions, plan_motion
from robots.build import build_robot
from tests.robots_planar import pendulum_urdf, two_link_urdf


def check_table(timed, nodes, velocity, acceleration) -> None:
    assert np.all(np.diff(timed.t) > 0) and timed.t[0] == 0.0
    np.testing.assert_allclose(timed.q[0], nodes[0])
    np.testing.assert_allclose(timed.q[-1], nodes[-1])
    for end in (0, -1):  # rest to rest
        assert np.all(timed.qd[end] == 0.0) and np.all(timed.qdd[end] == 0.0)
    assert np.max(np.abs(timed.qd) / velocity) <= 1.0 + 1e-9
    assert np.max(np.abs(timed.qdd) / acceleration) <= 1.0 + 1e-9


def lattice_nodes(rng: np.random.Generator, n: int) -> np.ndarray:
    """A lattice path like the planner's: single-joint steps, never straight back."""
    nodes = [np.zeros(2)]
    last = None
    while len(nodes) < n:
        k, s = int(rng.integers(2)), int(rng.choice([-1, 1]))
        if last == (k, -s):
            continue
        step = np.zeros(2)
        step[k] = 0.1 * s
        nodes.append(nodes[-1] + step)
        last = (k, s)
    return np.array(nodes)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 25))
def test_timed_tables_keep_their_limits(seed: int, n: int) -> None:
    nodes = lattice_nodes(np.random.default_rng(seed), n)
    velocity, acceleration = np.array([1.0, 2.0]), np.array([3.0, 1.5])
    try:
        timed = time_path(smooth(nodes, 0.1), velocity=velocity, acceleration=acceleration)
    except ReachplanError as exc:  # refused (see the next test): never a bad table
        assert exc.code == "timing_failed"
        return
    check_table(timed, nodes, velocity, acceleration)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 20),
       jerk=st.sampled_from([5.0, 30.0, 300.0]), period=st.sampled_from([0.002, 0.01, 0.05]))
def test_jerk_limits_hold_row_to_row(seed: int, n: int, jerk: float, period: float) -> None:
    """Every limit at once, jerk included (from one row to the next), and acceleration exactly
    zero at both ends, reached gradually: the first and last rows' change stays in the jerk
    limit too."""
    nodes = lattice_nodes(np.random.default_rng(seed), n)
    velocity, acceleration = np.array([1.0, 2.0]), np.array([3.0, 1.5])
    limit = np.array([jerk, 2.0 * jerk])
    try:
        timed = time_path(smooth(nodes, 0.1), velocity=velocity, acceleration=acceleration,
                          jerk=limit, sample_period_s=period)
    except ReachplanError as exc:
        assert exc.code == "timing_failed"
        return
    check_table(timed, nodes, velocity, acceleration)
    assert np.all(np.abs(table_jerk(timed.t, timed.qdd)) <= limit * (1 + 1e-9))


def test_a_jerk_limit_costs_time_only_where_it_binds() -> None:
    """A loose jerk limit leaves the motion as it was; a tight one makes it longer, and
    without one the acceleration still starts and ends at exactly zero (the filter's two
    sample periods)."""
    nodes = lattice_nodes(np.random.default_rng(7), 12)
    path = smooth(nodes, 0.1)
    limits = {"velocity": np.array([1.0, 2.0]), "acceleration": np.array([3.0, 1.5])}
    free = time_path(path, **limits)
    loose = time_path(path, **limits, jerk=np.array([1e5, 1e5]))
    tight = time_path(path, **limits, jerk=np.array([3.0, 3.0]))
    assert loose.duration_s == pytest.approx(free.duration_s, rel=1e-6)
    assert tight.duration_s > 1.2 * free.duration_s
    assert np.all(free.qdd[[0, -1]] == 0.0)
    # The unlimited table's largest row-to-row jerk is what bounds the filter, not a jump.
    assert np.max(np.abs(table_jerk(free.t, free.qdd))) < np.max(np.abs(free.qdd)) / 0.01


def test_a_table_that_breaks_one_limit_is_retimed_under_that_one_only(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A staircase of single-joint steps, timed near its velocity limits: its first table
    breaks the acceleration limits between grid points (the filter averages the path speed's
    changes over a stretch whose bend changes faster) and keeps the velocity limits. The
    retimed table takes a smaller share of the accelerations alone, and still reaches its
    velocity limit's share (a velocity share cut with it would leave it at 0.94)."""
    from core.motion import timing

    rng = np.random.default_rng(0)
    steps = []
    for i in range(40):
        k = 0 if i % 3 else int(rng.integers(1, 3))
        step = np.zeros(3)
        step[k] = 0.1 * (1 if k == 0 else rng.choice([-1, 1]))
        steps.append(step)
    nodes = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    velocity, acceleration = np.full(3, 2.0), np.full(3, 10.0)
    tables: list[TimedPath] = []
    sample = timing._sample

    def kept(*args, **kwargs) -> TimedPath:
        tables.append(sample(*args, **kwargs))
        return tables[-1]

    monkeypatch.setattr(timing, "_sample", kept)
    timed = time_path(smooth(nodes, 0.1), velocity=velocity, acceleration=acceleration)
    check_table(timed, nodes, velocity, acceleration)
    first = tables[0]
    assert len(tables) >= 2
    assert np.max(np.abs(first.qdd) / acceleration) > 1.0
    assert np.max(np.abs(first.qd) / velocity) <= 1.0
    assert np.max(np.abs(timed.qd) / velocity) >= 0.975


@pytest.mark.parametrize(("distance", "jerk"), [(1.0, 10.0), (2.0, 1.0), (0.5, 100.0)])
def test_a_jerk_bound_straight_line_is_near_the_jerk_optimum(distance: float,
                                                            jerk: float) -> None:
    """Where only jerk binds, the fastest rest-to-rest motion has four jerk phases of
    (d / 2J)^(1/3) each; the filtered profile gets within 30% of it."""
    nodes = np.array([[0.0], [distance / 2], [distance]])
    timed = time_path(smooth(nodes, 0.1), velocity=np.array([100.0]),
                      acceleration=np.array([1000.0]), jerk=np.array([jerk]))
    optimum = 4.0 * (distance / (2.0 * jerk)) ** (1.0 / 3.0)
    assert optimum <= timed.duration_s <= 1.3 * optimum
    assert np.max(np.abs(table_jerk(timed.t, timed.qdd))) <= jerk * (1 + 1e-9)


def test_refusals_are_rare_on_lattice_paths() -> None:
    """The profile may stall where the path bends sharply for its speed; the grid is refined
    there, so refusals (the pipeline then times the plan node to node) stay rare."""
    refused = 0
    for seed in range(100):
        nodes = lattice_nodes(np.random.default_rng(seed), 22)
        try:
            time_path(smooth(nodes, 0.1), velocity=np.array([1.0, 2.0]),
                      acceleration=np.array([3.0, 1.5]))
        except ReachplanError:
            refused += 1
    assert refused <= 2


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 20))
def test_paths_that_turn_back_are_timed_within_limits_or_refused(seed: int, n: int) -> None:
    """Node tables that go straight back make cusps where the smooth path stops; the timing
    either keeps every limit or says it cannot, never a table that breaks them."""
    rng = np.random.default_rng(seed)
    nodes = np.vstack([np.zeros(2), np.cumsum(rng.choice([-1, 0, 1], size=(n - 1, 2)) * 0.1,
                                              axis=0)])
    if np.allclose(nodes[0], nodes[-1]):
        nodes[-1] += 0.1
    velocity, acceleration = np.array([1.0, 2.0]), np.array([3.0, 1.5])
    try:
        timed = time_path(smooth(nodes, 0.1), velocity=velocity, acceleration=acceleration)
    except ReachplanError as exc:
        assert exc.code == "timing_failed"
        return
    check_table(timed, nodes, velocity, acceleration)


def test_straight_line_duration_is_near_the_bang_coast_bang_optimum() -> None:
    nodes = np.array([[0.0], [1.0], [2.0]])  # 2 rad on one joint
    v, a = 1.0, 2.0
    timed = time_path(smooth(nodes, 0.1), velocity=np.array([v]), acceleration=np.array([a]))
    optimum = 2.0 / v + v / a  # accelerate 0.5 s, cruise, brake 0.5 s
    assert optimum <= timed.duration_s <= 1.2 * optimum
    assert np.max(np.abs(timed.qd)) == pytest.approx(v, rel=0.03)


def test_torques_and_energy_of_a_pendulum() -> None:
    m, length, g = 2.0, 0.5, 9.81
    robot = build_robot(pendulum_urdf(mass=m, length=length), name="p", ee_frame="tip")
    q = np.array([[0.0], [0.4], [-1.0]])
    qdd = np.array([[0.0], [1.5], [-2.0]])
    tau = torques(robot, q, np.zeros_like(q), qdd)
    # Turning about +y takes the mass to z = -L sin(q): holding it needs -m g L cos(q).
    expected = m * length**2 * qdd[:, 0] - m * g * length * np.cos(q[:, 0])
    np.testing.assert_allclose(tau[:, 0], expected, rtol=1e-5)
    t = np.linspace(0.0, 2.0, 21)
    const_tau, const_qd = np.full((21, 1), 3.0), np.full((21, 1), -0.5)
    assert mechanical_energy(t, const_qd, const_tau) == pytest.approx(3.0 * 0.5 * 2.0)


@pytest.mark.parametrize("name", ["panda", "ur10", "xarm7", "fetch"])
def test_the_compiled_inverse_dynamics_is_pinocchios(name: str) -> None:
    """The chain's compiled RNEA gives Pinocchio's torques at random rows (the Fetch's torso
    slides; the Panda's fingers are locked into its hand), with an armature on every joint
    too, and for a single row; the pendulum's too."""
    import dataclasses

    from bench.pose import fetch_robot
    from robots.builtin import load_builtin

    robot = fetch_robot() if name == "fetch" else load_builtin(name)
    chain = CollisionWorld(robot).chain
    assert chain is not None
    rng = np.random.default_rng(4)
    lower, upper = robot.limits_around(robot.reference)
    X = rng.uniform(lower, upper, size=(40, robot.dof))
    XD, XDD = rng.normal(size=X.shape), 3.0 * rng.normal(size=X.shape)
    plain = torques(robot, X, XD, XDD)
    np.testing.assert_allclose(torques(robot, X, XD, XDD, chain), plain, rtol=1e-10,
                               atol=1e-10)
    np.testing.assert_allclose(torques(robot, X[:1], XD[:1], XDD[:1], chain), plain[:1],
                               rtol=1e-10, atol=1e-10)
    model = robot.model.copy()
    model.armature = np.linspace(0.1, 0.5, robot.dof)
    heavier = dataclasses.replace(robot, model=model)
    np.testing.assert_allclose(torques(heavier, X, XD, XDD, chain),
                               plain + model.armature * XDD, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(torques(heavier, X, XD, XDD), torques(heavier, X, XD, XDD, chain),
                               rtol=1e-10, atol=1e-10)
    pendulum = build_robot(pendulum_urdf(mass=2.0, length=0.5), name="p", ee_frame="tip")
    q = np.array([[0.0], [0.4], [-1.0]])
    np.testing.assert_allclose(
        torques(pendulum, q, np.ones_like(q), q, CollisionWorld(pendulum).chain),
        torques(pendulum, q, np.ones_like(q), q), rtol=1e-10, atol=1e-12)


def test_the_verifier_catches_a_smoothed_corner_cut() -> None:
    arm = build_robot(two_link_urdf(), name="two_link", ee_frame="tip")
    # Around a post: j2 bends, then j1 turns, each leg checked free; the smoothed curve of the
    # same nodes at a coarse bound cuts the corner through the post.
    nodes = np.array([[0.0, 0.0], [0.0, 0.6], [0.0, 1.2], [0.6, 1.2], [1.2, 1.2]])
    post = Box(name="post", pose=Pose(position=np.array([0.0, 0.9, 0.0])),
               size=np.array([0.06, 0.06, 0.3]))
    world = CollisionWorld(arm, [post])
    assert all(world.motion_is_free(a, b, resolution_m=0.01)
               for a, b in itertools.pairwise(nodes))
    assert not world.motion_is_free(nodes[0], nodes[-1], resolution_m=0.01)
    curve = smooth(nodes, 2.0)  # a bound so loose that the straight line is accepted
    assert curve.degrees == (1,)
    velocity, acceleration = arm.velocity_limit, np.array([4.0, 4.0])
    timed = time_path(curve, velocity=velocity, acceleration=acceleration)
    tau = torques(arm, timed.q, timed.qd, timed.qdd)
    check = verify(world, timed.t, timed.q, timed.qd, timed.qdd, tau, velocity=velocity,
                   acceleration=acceleration, effort=arm.effort_limit)
    assert not check.collision_free and check.collision_at_s is not None
    # The same nodes timed with the fine bound pass.
    fine = time_path(smooth(nodes, 0.02), velocity=velocity, acceleration=acceleration)
    tau = torques(arm, fine.q, fine.qd, fine.qdd)
    assert verify(world, fine.t, fine.q, fine.qd, fine.qdd, tau, velocity=velocity,
                  acceleration=acceleration, effort=arm.effort_limit).collision_free


def test_plan_motion_on_a_panda_problem(panda: Robot, mbm: dict[str, list[MbmProblem]]) -> None:
    problem = mbm["bookshelf_small"][0]
    world = CollisionWorld(panda, problem.obstacles)
    motion = plan_motion(world, problem.goal_point, problem.start, MotionOptions())
    assert motion.solved, motion.message
    timed = motion.timed
    check_table(timed, np.array([problem.start, timed.q[-1]]), panda.velocity_limit,
                panda.acceleration_limit)
    assert np.linalg.norm(panda.ee_position(timed.q[-1]) - problem.goal_point) <= 0.01
    assert motion.verification.collision_free and motion.verification.limits_ok
    # The Panda's own jerk limits applied by default, as the rows meet them.
    assert motion.verification.worst_jerk is not None
    assert np.max(motion.verification.worst_jerk) <= 1.0
    assert np.all(np.abs(table_jerk(timed.t, timed.qdd)) <= panda.jerk_limit * (1 + 1e-9))
    assert motion.smoothed is not None and motion.smoothed.max_deviation < motion.smoothed.bound
    assert motion.energy_j > 0 and timed.duration_s > 0
    # Rows every 10 ms, the last on the end.
    assert np.allclose(np.diff(timed.t)[:-1], 0.01)
    # An independent re-check of the table, finer than the pipeline's.
    for a, b in itertools.pairwise(timed.q):
        assert world.motion_is_free(a, b, resolution_m=0.003)


def test_torque_limits_hold_by_lowering_the_acceleration() -> None:
    # 2 kg at 0.5 m, 30 N m: at 100 rad/s^2 the inertia alone would need 50 N m.
    robot = build_robot(pendulum_urdf(mass=2.0, length=0.5), name="p", ee_frame="tip")
    world = CollisionWorld(robot)
    goal = robot.ee_position(np.array([-1.0]))
    fast = time_path(smooth(np.array([[0.0], [-0.5], [-1.0]]), 0.1),
                     velocity=robot.velocity_limit, acceleration=np.array([100.0]))
    assert np.max(np.abs(torques(robot, fast.q, fast.qd, fast.qdd)) / 30.0) > 1.0  # premise
    motion = plan_motion(world, goal, np.zeros(1),
                         MotionOptions(acceleration_limit=(100.0,)))
    assert motion.solved, motion.message
    assert motion.verification.limits_ok
    assert np.max(motion.verification.worst_torque) <= 1.0


def test_torque_limits_hold_where_gravity_takes_most_of_the_drive() -> None:
    """5.5 kg at 0.5 m held near horizontal: gravity needs 27 of the drive's 30 N m, so only
    the share above it shrinks with the acceleration; the lowered limits must make room for
    that share within the tries (by the worst ratio alone they did not)."""
    from core.pipeline import _within_torque

    robot = build_robot(pendulum_urdf(mass=5.5, length=0.5), name="p", ee_frame="tip")
    curve = smooth(np.array([[0.0], [-0.15], [-0.3]]), 0.1)

    def timer(acc: np.ndarray) -> TimedPath:
        return time_path(curve, velocity=robot.velocity_limit, acceleration=acc)

    fast = timer(np.array([100.0]))
    tau = torques(robot, fast.q, fast.qd, fast.qdd)
    assert np.max(np.abs(tau)) / 30.0 > 4.0  # premise: far above the limit at first
    timed, tau = _within_torque(robot, timer, np.array([100.0]))
    assert np.max(np.abs(tau)) <= 30.0
    np.testing.assert_allclose(tau, torques(robot, timed.q, timed.qd, timed.qdd))


def test_a_robot_without_acceleration_limits_needs_them_in_the_request() -> None:
    robot = build_robot(pendulum_urdf(), name="p", ee_frame="tip")
    with pytest.raises(InvalidInputError) as err:
        plan_motion(CollisionWorld(robot), robot.ee_position(np.array([-1.0])), np.zeros(1))
    assert err.value.field == "acceleration_limit"


@pytest.mark.parametrize("per_leg", [3, 9])
def test_the_fallback_cuts_the_plan_where_its_curve_collides_and_nowhere_else(
        per_leg: int) -> None:
    """The two-link arm turns its second joint, then its first, round a post that the
    straight line between the plan's ends runs into. Timed in parts, the table keeps clear
    of the post, stops only at nodes (each part from rest to rest), and in fewer parts than
    the plan has transitions: node to node only where a curve would not hold."""
    from core.pipeline import MotionLimits, _concatenate, _curve_collision, _in_parts

    arm = build_robot(two_link_urdf(), name="two_link", ee_frame="tip")
    leg = np.linspace(0.0, 1.2, per_leg)
    nodes = np.vstack([np.c_[np.zeros(per_leg), leg], np.c_[leg[1:], np.full(per_leg - 1, 1.2)]])
    post = Box(name="post", pose=Pose(position=np.array([0.0, 0.9, 0.0])),
               size=np.array([0.06, 0.06, 0.3]))
    world = CollisionWorld(arm, [post])
    assert world.path_is_free(nodes, resolution_m=0.005)  # the plan itself keeps clear
    velocity, acceleration = arm.velocity_limit, np.array([4.0, 4.0])
    # A bound so loose that each part's curve is the straight line between its ends.
    limits = MotionLimits(velocity=velocity, acceleration=acceleration, jerk=None,
                          lower=arm.lower, upper=arm.upper, bounds=(arm.lower, arm.upper))
    assert _curve_collision(world, limits.smooth(nodes, 2.0)) is not None
    parts, cuts = _in_parts(world, nodes, 2.0, limits, acceleration, MotionOptions())
    assert cuts >= 1 and len(parts) == cuts + 1 <= len(nodes) - 2
    ends = [p.q[0] for p in parts] + [parts[-1].q[-1]]
    for end in ends:  # every part starts and ends at a node, at rest
        assert np.min(np.linalg.norm(nodes - end, axis=1)) < 1e-9
    for part in parts:
        assert np.allclose(part.qd[0], 0.0) and np.allclose(part.qd[-1], 0.0)
    timed = _concatenate(parts, nodes[0])
    check_table(timed, nodes, velocity, acceleration)
    tau = torques(arm, timed.q, timed.qd, timed.qdd)
    assert verify(world, timed.t, timed.q, timed.qd, timed.qdd, tau, velocity=velocity,
                  acceleration=acceleration, effort=arm.effort_limit).collision_free


def test_the_curve_screen_agrees_with_the_verifier_on_a_corner_cut() -> None:
    """The pipeline checks a smoothed curve's geometry before timing it (timing under the
    torque limits costs far more); the screen must flag what the verifier would."""
    from core.pipeline import _curve_collision

    arm = build_robot(two_link_urdf(), name="two_link", ee_frame="tip")
    nodes = np.array([[0.0, 0.0], [0.0, 0.6], [0.0, 1.2], [0.6, 1.2], [1.2, 1.2]])
    post = Box(name="post", pose=Pose(position=np.array([0.0, 0.9, 0.0])),
               size=np.array([0.06, 0.06, 0.3]))
    world = CollisionWorld(arm, [post])
    loose = smooth(nodes, 2.0)
    at = _curve_collision(world, loose)
    # Where it says: a posture of the curve that collides (the pipeline fits closer there).
    assert at is not None and 0.0 < at < 4.0
    assert not world.is_free(loose.evaluate(np.array([at]))[0])
    assert _curve_collision(world, smooth(nodes, 0.02)) is None
    assert _curve_collision(CollisionWorld(arm), loose) is None


def test_a_joint_standing_still_bounds_the_speed_whatever_the_sign_of_its_rounding() -> None:
    """At a cusp q' is zero up to rounding, of either sign; q'' x must stay within the limit
    all the same (a tiny positive q' once let the speed pass unbounded)."""
    from core.motion.timing import _max_speed_curve

    for still in (2.8e-17, -2.8e-17, 0.0):
        d1 = np.array([[0.5, still]])
        d2 = np.array([[0.0, 0.2]])
        v, a = np.array([100.0, 100.0]), np.array([3.0, 1.5])
        assert _max_speed_curve(d1, d2, v, a)[0] == pytest.approx(7.5)  # 0.2 x <= 1.5


def _room_for_acceleration(d1: np.ndarray, d2: np.ndarray, x: float, a: np.ndarray) -> bool:
    """The definition: some u'' with |q'_k u'' + q''_k x| <= a_k for every joint k."""
    lo, hi = -math.inf, math.inf
    for q1, q2, limit in zip(d1, d2, a, strict=True):
        if abs(q1) <= 1e-12:
            if abs(q2 * x) > limit:
                return False
            continue
        ends = sorted(((-limit - q2 * x) / q1, (limit - q2 * x) / q1))
        lo, hi = max(lo, ends[0]), min(hi, ends[1])
    return lo <= hi


@pytest.mark.parametrize("seed", range(4))
def test_the_speed_bound_is_the_largest_the_limits_leave_room_for(seed: int) -> None:
    """The closed form: just below it every joint's acceleration range overlaps the others'
    (and the velocity limits hold), just above it they do not."""
    from core.motion.timing import _max_speed_curve

    rng = np.random.default_rng(seed)
    d1 = rng.normal(size=(200, 7)) * rng.uniform(0.01, 1.0, size=(200, 1))
    d1[::17, 3] = 0.0  # cusps of one joint
    d2 = rng.normal(size=(200, 7)) * 3.0
    v, a = rng.uniform(1.0, 3.0, size=7), rng.uniform(5.0, 15.0, size=7)
    x = _max_speed_curve(d1, d2, v, a)
    for k in range(len(x)):
        moving = np.abs(d1[k]) > 1e-12
        velocity_bound = float(np.min((v[moving] / np.abs(d1[k][moving])) ** 2))
        assert x[k] <= velocity_bound * (1 + 1e-12)
        assert _room_for_acceleration(d1[k], d2[k], x[k] * (1 - 1e-9), a)
        if x[k] < velocity_bound * (1 - 1e-6):
            assert not _room_for_acceleration(d1[k], d2[k], x[k] * (1 + 1e-6), a)


def test_the_curve_screen_looks_at_the_self_pairs_only_when_asked(panda: Robot) -> None:
    """The screen leaves the self pairs to the verification unless asked (once a table of the
    plan failed its dense check): a curve through a posture where the Panda touches itself
    passes the plain screen among no obstacles and fails the one that looks."""
    from core.pipeline import _curve_collision

    world = CollisionWorld(panda)
    rng = np.random.default_rng(3)
    lo, hi = panda.lower, panda.upper
    touching = next(x for x in rng.uniform(lo, hi, size=(500, panda.dof))
                    if not world.is_free(x))
    assert world.colliding_pairs(touching)  # a self pair: there is nothing else
    nodes = np.array([touching - 1e-3, touching, touching + 1e-3])
    nodes = np.clip(nodes, lo, hi)
    curve = smooth(nodes, 1e-3)
    assert _curve_collision(world, curve) is None
    assert _curve_collision(world, curve, self_pairs=True) is not None
