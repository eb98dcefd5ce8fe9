"""Position limits in the smoother and the timing: exact ranges, fits held within the limits,
and random paths that run along and into the limits of every built-in robot and a sliding
joint."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.collision import CollisionWorld
from core.errors import ReachplanError
from core.model.robot import Robot
from core.motion.smoothing import (
    LIMIT_TOLERANCE,
    Piece,
    fit_piece,
    hold_within,
    least_squares_within,
    limit_excess,
    piece_range,
    smooth,
)
from core.motion.timing import time_path
from core.pipeline import MotionOptions, Timing, motion_limits, time_nodes
from robots.build import build_robot
from tests.core.motion.paths import ROBOTS, path_into_limits, robot_named
from tests.robots_planar import planar_urdf


def _dense(path, per_node: int = 200) -> np.ndarray:
    return path.evaluate(np.linspace(0.0, path.length_u, per_node * int(path.length_u) + 1))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), degree=st.integers(1, 12))
def test_piece_range_is_the_true_range(seed: int, degree: int) -> None:
    rng = np.random.default_rng(seed)
    piece = Piece(0.0, 7.0, rng.normal(size=(degree + 1, 3)))
    lo, hi = piece_range(piece)
    values = piece.evaluate(np.linspace(0.0, 7.0, 20001))
    assert np.all(values.min(axis=0) >= lo - 1e-12)
    assert np.all(values.max(axis=0) <= hi + 1e-12)
    # Fine samples come within their spacing's worth of the extremes.
    assert np.allclose(values.min(axis=0), lo, atol=1e-4 * np.abs(piece.coef).sum())
    assert np.allclose(values.max(axis=0), hi, atol=1e-4 * np.abs(piece.coef).sum())


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), degree=st.integers(0, 13),
       gap=st.sampled_from([0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.1, 1.0]))
def test_the_excess_is_that_of_the_exact_range_even_close_to_the_limits(
        seed: int, degree: int, gap: float) -> None:
    """The limit excess screens coordinates by their samples before it takes their exact
    range: its answer is still the exact one, for limits just inside, on or just outside
    the true range of each coordinate (the samples only spare work)."""
    rng = np.random.default_rng(seed)
    coef = rng.normal(size=(degree + 1, 6)) * rng.uniform(0.0, 1.0, size=(degree + 1, 1)) ** 2
    piece = Piece(0.0, 9.0, coef)
    lo, hi = piece_range(piece)
    side = rng.choice([-1.0, 0.0, 1.0], size=(2, 6))
    lower, upper = lo - side[0] * gap, hi + side[1] * gap
    upper = np.maximum(upper, lower)
    exact = max(0.0, float(np.max(np.maximum(lower - lo, hi - upper))))
    assert limit_excess([piece], lower, upper) == exact


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 10), p=st.integers(1, 40))
def test_the_constrained_least_squares_is_the_optimum(seed: int, m: int, p: int) -> None:
    """Against the optimality conditions: the answer keeps every constraint, and no feasible
    point near it (steps along random directions, cut back into the constraints) does
    better; where the unconstrained optimum is feasible, it is that."""
    rng = np.random.default_rng(seed)
    E, f = rng.normal(size=(m + 3, m)), rng.normal(size=m + 3)
    G = rng.normal(size=(p, m))
    g = G @ rng.normal(size=m) - rng.uniform(0.0, 0.5, size=p)  # feasible by construction
    z = least_squares_within(E, f, G, g)
    assert z is not None
    assert np.all(G @ z >= g - 1e-8)
    cost = float(np.sum((E @ z - f) ** 2))
    free = np.linalg.lstsq(E, f, rcond=None)[0]
    if np.all(G @ free >= g):
        np.testing.assert_allclose(z, free, atol=1e-9)
    for d in rng.normal(size=(200, m)):
        for t in (1e-3, 1e-2, 1e-1):
            y = z + t * d
            if np.all(G @ y >= g):
                assert float(np.sum((E @ y - f) ** 2)) >= cost - 1e-9


def test_constrained_least_squares_that_cannot_hold_say_so() -> None:
    E = np.eye(2)
    # z0 >= 1 and -z0 >= 0 contradict each other.
    G, g = np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([1.0, 0.0])
    assert least_squares_within(E, np.zeros(2), G, g) is None
    # A fit with fewer equations than unknowns, or a column that repeats another, has no
    # unique optimum: left to the general solver.
    assert least_squares_within(np.ones((1, 2)), np.zeros(1), G[:1], g[:1]) is None
    assert least_squares_within(np.array([[1.0, 1.0], [2.0, 2.0], [0.0, 0.0]]), np.zeros(3),
                                G[:1], g[:1]) is None


def test_a_fit_that_overshoots_is_held_within_the_limits() -> None:
    """Nodes that run into a limit and stay there: the paper's fit swings past the limit; held
    within it, the fit keeps its ends, its degree and the deviation bound."""
    n = 13
    x = np.column_stack([np.minimum(np.linspace(0.0, 1.6, n), 1.0), np.linspace(0.0, 0.5, n)])
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    plain = fit_piece(x, 4)
    assert limit_excess([plain], lower, upper) > 1e-3  # the paper's system overshoots
    held = hold_within(plain, x, lower, upper)
    assert held is not None and held.degree == plain.degree
    assert limit_excess([held], lower, upper) <= LIMIT_TOLERANCE
    np.testing.assert_allclose(held.evaluate(np.array([0.0, n - 1.0])), x[[0, -1]],
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(held.coef[:, 1], plain.coef[:, 1])  # inside: untouched
    assert np.max(np.abs(held.evaluate(np.arange(n)) - x)) < 0.5 * math.sqrt(2) * 0.15


def test_smoothing_keeps_the_limits_where_the_plain_fit_leaves_them() -> None:
    n = 13
    x = np.column_stack([np.minimum(np.linspace(0.0, 1.6, n), 1.0), np.linspace(0.0, 0.5, n)])
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    step = 0.15
    assert limit_excess(smooth(x, step).pieces, lower, upper) > 1e-3
    path = smooth(x, step, lower=lower, upper=upper)
    assert path.limit_excess == 0.0
    assert np.all(_dense(path) <= upper + LIMIT_TOLERANCE)
    assert path.max_deviation < path.bound


def test_infinite_limits_change_nothing() -> None:
    """Continuous joints have no position limit and get none."""
    rng = np.random.default_rng(4)
    x = np.cumsum(rng.uniform(-0.1, 0.1, size=(30, 3)), axis=0)
    plain = smooth(x, 0.1)
    free = smooth(x, 0.1, lower=np.full(3, -np.inf), upper=np.full(3, np.inf))
    for a, b in zip(plain.pieces, free.pieces, strict=True):
        np.testing.assert_array_equal(a.coef, b.coef)
    continuous = build_robot(planar_urdf(joint3="continuous"), name="c", ee_frame="tip")
    assert math.isinf(continuous.lower[2]) and math.isinf(continuous.upper[2])
    tight = continuous.within_margin(0.1, np.zeros(3))
    assert math.isinf(tight.lower[2]) and tight.lower[0] == pytest.approx(-3.0)


@pytest.mark.parametrize("name", ROBOTS)
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_paths_along_the_limits_are_smoothed_and_timed_within_them(
        name: str, seed: int) -> None:
    """Every row of the timed table inside the limits (and so the straight motion between
    rows), the ends exact, the deviation within its bound; where the smoother could not hold a
    curve inside (then the motion keeps to the straight lines between nodes), it says so
    truthfully."""
    robot = robot_named(name)
    rng = np.random.default_rng(seed)
    step = 0.1 if name != "slider" else 0.05
    nodes = path_into_limits(robot, rng, step)
    path = smooth(nodes, step, lower=robot.lower, upper=robot.upper)
    np.testing.assert_allclose(path.evaluate(np.array([0.0, path.length_u])), nodes[[0, -1]],
                               rtol=0, atol=1e-9)
    assert path.max_deviation <= path.bound
    dense = _dense(path)
    beyond = float(max(np.max(robot.lower - dense), np.max(dense - robot.upper)))
    if path.limit_excess:
        # The samples fall a little short of the peak (by the curvature times the squared
        # spacing): sampled again finely around the worst one.
        u = np.linspace(0.0, path.length_u, len(dense))
        worst = int(np.argmax(np.maximum(robot.lower - dense, dense - robot.upper).max(axis=1)))
        near = path.evaluate(np.linspace(u[max(0, worst - 1)], u[min(len(u) - 1, worst + 1)],
                                         2001))
        beyond = max(beyond, float(max(np.max(robot.lower - near), np.max(near - robot.upper))))
        assert beyond >= path.limit_excess - 1e-6
        return
    assert beyond <= LIMIT_TOLERANCE
    try:
        timed = time_path(path, velocity=robot.velocity_limit,
                          acceleration=robot.acceleration_limit, sample_period_s=0.01)
    except ReachplanError as exc:
        # A walk that stands still for a while (every joint pressed against a limit; no
        # planner's path repeats a node) may leave a curve the timing refuses: then the
        # pipeline's parts still give a table inside the limits.
        assert exc.code == "timing_failed" and _stands_still(nodes)
        _assert_timed_in_parts_within_limits(robot, nodes, step)
        return
    assert np.all(timed.q >= robot.lower - LIMIT_TOLERANCE)
    assert np.all(timed.q <= robot.upper + LIMIT_TOLERANCE)
    np.testing.assert_array_equal(timed.q[[0, -1]], nodes[[0, -1]])


def _stands_still(nodes: np.ndarray) -> bool:
    """Does the walk repeat a node (every joint still for a step)?"""
    return bool(np.any(np.all(nodes[1:] == nodes[:-1], axis=1)))


def _assert_timed_in_parts_within_limits(robot: Robot, nodes: np.ndarray, step: float
                                         ) -> Timing:
    """The pipeline's table of ``nodes`` keeps every limit and its ends (whether it is free
    of collisions is another matter: a random walk along the limits may run the arm into
    itself)."""
    options = MotionOptions()
    timing = time_nodes(CollisionWorld(robot), nodes, step, motion_limits(robot, options),
                        options)
    assert timing.check.limits_ok
    assert np.all(timing.timed.q >= robot.lower - LIMIT_TOLERANCE)
    assert np.all(timing.timed.q <= robot.upper + LIMIT_TOLERANCE)
    np.testing.assert_array_equal(timing.timed.q[[0, -1]], nodes[[0, -1]])
    return timing


def test_a_walk_that_stands_still_along_the_limits_is_timed_in_parts() -> None:
    """The slider's walk of seed 1225995533 stays at one node, every joint at a limit, for 24
    nodes: the curve through them creeps, and the timing, kept within the limits only at its
    grid, met 7886 times the acceleration limit between grid points and refused it
    (``timing_failed``). The pipeline times the plan in parts instead, within the limits.
    Cutting only the acceleration's share by that excess, the timing once kept the curve in
    a table of 240 s; an excess that large is refused at once, and the parts take 2 s."""
    robot = robot_named("slider")
    nodes = path_into_limits(robot, np.random.default_rng(1225995533), 0.05)
    assert _stands_still(nodes)
    limits = motion_limits(robot, MotionOptions())
    with pytest.raises(ReachplanError, match="times over") as refused:
        limits.time(smooth(nodes, 0.05, lower=robot.lower, upper=robot.upper), 0.01)
    assert refused.value.code == "timing_failed"
    timing = _assert_timed_in_parts_within_limits(robot, nodes, 0.05)
    assert timing.fallback and timing.check.collision_free
    assert timing.timed.duration_s < 5.0


def test_most_paths_along_the_limits_keep_a_smooth_curve(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Holding the fit within the limits, not the straight-line fall-back, does most of the
    work: of random paths pressed into the Panda's limits (harder than planned ones: several
    joints run along a limit at once), the paper's fit keeps one inside, raising the degree
    and splitting keep a few, holding the fits keeps most."""
    from core.motion import smoothing

    robot = robot_named("panda")

    def kept() -> int:
        rng = np.random.default_rng(11)
        paths = [path_into_limits(robot, rng, 0.1) for _ in range(40)]
        return sum(smooth(p, 0.1, lower=robot.lower, upper=robot.upper).limit_excess == 0.0
                   for p in paths)

    held = kept()
    monkeypatch.setattr(smoothing, "hold_within", lambda *args, **kwargs: None)
    raised = kept()
    assert held >= 28 and raised <= 15
