"""Two trees from both ends: where the lattice search stalls, they meet; every edge they give is
a certified free motion, the path ends on a goal configuration, and the same seed gives the
same path."""

from __future__ import annotations

import time

import numpy as np
import pytest

import core.search.connect as connect_module
from core.collision import CollisionWorld
from core.errors import InvalidInputError
from core.model.robot import Robot
from core.model.scene import Box, Pose
from core.pipeline import MotionOptions, plan_motion
from core.search.connect import _Tree, connect, shortcut
from core.search.planner import PlannerOptions, PlanStatus, _turned_roots, plan_path
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.core.motion.paths import fetch_problem
from tests.robots_planar import two_link_urdf

RESOLUTION = 0.01


@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_builtin("panda")


def wall_world(panda: Robot) -> tuple[CollisionWorld, np.ndarray, np.ndarray]:
    """A thin wall between two free configurations: the straight motion between them hits
    it, so the trees must go around."""
    wall = Box(name="wall", pose=Pose(position=[0.5, 0.0, 0.45]), size=[0.3, 0.02, 0.5])
    world = CollisionWorld(panda, [wall])
    a = panda.reference.copy()
    a[0] = 1.2
    b = panda.reference.copy()
    b[0] = -1.2
    assert world.is_free(a) and world.is_free(b)
    assert not world.motion_is_free(a, b, resolution_m=RESOLUTION)
    return world, a, b


def grow(world: CollisionWorld, a: np.ndarray, roots: np.ndarray, seed: int = 0,
         range_rad: float = 0.5):
    robot = world.robot
    return connect(world, a, roots, lower=robot.lower, upper=robot.upper, range_rad=range_rad,
                   resolution_m=RESOLUTION, rng=np.random.default_rng(seed),
                   deadline=time.perf_counter() + 30.0, clock=time.perf_counter)


def test_the_trees_meet_around_a_wall_with_certified_edges(panda: Robot) -> None:
    world, a, b = wall_world(panda)
    found = grow(world, a, b[None, :])
    assert found.path is not None and found.root == 0
    np.testing.assert_array_equal(found.path[0], a)
    np.testing.assert_array_equal(found.path[-1], b)
    # Every edge a free motion at the plan's resolution, and no longer than the range.
    scale = world.motion_radii / np.max(world.motion_radii)
    for u, v in zip(found.path[:-1], found.path[1:], strict=True):
        assert world.motion_is_free(u, v, resolution_m=RESOLUTION)
        assert np.linalg.norm((v - u) * scale) <= 0.5 + 1e-9
    assert np.all(found.path >= panda.lower) and np.all(found.path <= panda.upper)


def test_an_edge_the_screen_let_through_is_certified_or_cut(panda: Robot,
                                                            monkeypatch) -> None:
    """With a screen too coarse to look inside any edge, and edges long enough to jump the
    wall, edges through it join the trees; the path they meet on is certified edge by edge,
    the edges that fail are cut with what grew beyond them, and the path given is still free
    at the resolution."""
    world, a, b = wall_world(panda)
    monkeypatch.setattr(connect_module, "SCREEN_M", 10.0)
    cut: list[int] = []
    prune = _Tree.prune

    def counted(tree: _Tree, i: int) -> None:
        cut.append(i)
        prune(tree, i)

    monkeypatch.setattr(_Tree, "prune", counted)
    found = grow(world, a, b[None, :], range_rad=3.0)
    assert cut and found.path is not None
    np.testing.assert_array_equal(found.path[0], a)
    np.testing.assert_array_equal(found.path[-1], b)
    for u, v in zip(found.path[:-1], found.path[1:], strict=True):
        assert world.motion_is_free(u, v, resolution_m=RESOLUTION)


def test_cutting_a_node_drops_what_grew_beyond_it_and_keeps_the_rest() -> None:
    tree = _Tree(np.array([[0.0], [10.0]]))
    parents = [0, 2, 1, 3, 2, 0]  # of nodes 2..7; node 4 hangs on the second root
    for k, p in enumerate(parents):
        tree.add(np.array([float(k + 2)]), p)
    tree.certified[4] = True
    tree.prune(3)  # node 3 and its child 5 go
    assert tree.n == 6
    np.testing.assert_array_equal(tree.x[:6, 0], [0.0, 10.0, 2.0, 4.0, 6.0, 7.0])
    np.testing.assert_array_equal(tree.parent[:6], [-1, -1, 0, 1, 2, 0])
    np.testing.assert_array_equal(tree.root[:6], [0, 1, 0, 1, 0, 0])
    np.testing.assert_array_equal(tree.certified[:6], [True, True, False, True, False, False])
    assert tree.chain(4) == [4, 2, 0]


def test_the_trees_are_seeded(panda: Robot) -> None:
    world, a, b = wall_world(panda)
    first, again = grow(world, a, b[None, :]), grow(world, a, b[None, :])
    assert first.path is not None and again.path is not None
    np.testing.assert_array_equal(first.path, again.path)
    other = grow(world, a, b[None, :], seed=1)
    assert other.path is not None and not np.array_equal(first.path, other.path)


def test_the_goal_tree_may_have_several_roots_and_says_which_it_reached(panda: Robot) -> None:
    world, a, b = wall_world(panda)
    c = b.copy()
    c[3] += 0.3
    found = grow(world, a, np.array([b, c]))
    assert found.path is not None
    np.testing.assert_array_equal(found.path[-1], [b, c][found.root])


def test_a_shortcut_keeps_the_ends_and_is_free_and_no_longer(panda: Robot) -> None:
    world, a, b = wall_world(panda)
    found = grow(world, a, b[None, :])
    assert found.path is not None
    short = shortcut(world, found.path, resolution_m=RESOLUTION, rng=np.random.default_rng(0),
                     tries=50, deadline=time.perf_counter() + 30.0, clock=time.perf_counter)

    def length(p: np.ndarray) -> float:
        return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))

    np.testing.assert_array_equal(short[0], a)
    np.testing.assert_array_equal(short[-1], b)
    assert length(short) <= length(found.path) + 1e-9
    assert len(short) < len(found.path)
    assert world.path_is_free(short, resolution_m=RESOLUTION)


def test_a_shortcut_checks_no_join_that_would_gain_less_than_its_share(
        panda: Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    """Along a path that is straight but for kinks too small to pay for a check, the seeded
    tries check nothing (each would shorten it by less than SHORTCUT_GAIN of its length);
    with the share at zero the same tries are checked. The greedy pass's checks (each node
    to every later one but the next, all refused here) are the same both ways."""
    world = CollisionWorld(panda)
    t = np.linspace(0.0, 1.0, 12)[:, None]
    path = panda.reference + t * np.full(panda.dof, 0.3)
    path[1:-1:2, 0] += 1e-4  # kinks far below the share of the length
    calls: list[np.ndarray] = []

    def checked(X: np.ndarray, **_: object) -> bool:
        calls.append(X)
        return False

    monkeypatch.setattr(world, "path_is_free", checked)

    def run() -> int:
        calls.clear()
        shortcut(world, path, resolution_m=RESOLUTION, rng=np.random.default_rng(0),
                 tries=40, deadline=time.perf_counter() + 30.0, clock=time.perf_counter)
        return len(calls)

    greedy = sum(range(1, len(path) - 1))  # from node i, every j down to i + 2
    assert run() == greedy
    monkeypatch.setattr(connect_module, "SHORTCUT_GAIN", 0.0)
    assert run() > greedy


def test_the_trees_give_up_at_the_deadline() -> None:
    """A two-link arm between two posts its first link cannot pass: the start (pointing
    between them) and the target (pointing away) lie in parts of the space no motion joins,
    so the trees never meet, and the call ends at its deadline."""
    arm = build_robot(two_link_urdf(), name="two_link", ee_frame="tip")
    posts = [Box(name=f"post{s:+d}", pose=Pose(position=[0.3, 0.3 * s, 0.0]),
                 size=[0.05, 0.05, 0.5]) for s in (1, -1)]
    world = CollisionWorld(arm, posts)
    start, target = np.array([0.0, 0.0]), np.array([3.0, 0.5])
    assert world.is_free(start) and world.is_free(target)
    t0 = time.perf_counter()
    found = connect(world, start, target[None, :], lower=arm.lower, upper=arm.upper,
                    range_rad=0.5, resolution_m=RESOLUTION, rng=np.random.default_rng(0),
                    deadline=t0 + 0.5, clock=time.perf_counter)
    assert found.path is None and found.root == -1 and found.nodes > 0
    assert time.perf_counter() - t0 < 2.0


def test_the_fetch_into_a_box_is_planned_by_the_trees_where_the_lattice_stalls() -> None:
    """Fetch box #1: the goal inside a box open on one side. The lattice alone spends 3000
    expansions without a plan; with the trees after its first attempt the plan is found, and
    the whole motion is verified collision-free and within the limits."""
    world, problem = fetch_problem("box", 0)
    budget = dict(max_expansions=3000, timeout_s=30.0)
    alone = plan_path(world, problem.goal_point, problem.start,
                      PlannerOptions(connect_after=-1, **budget))
    assert alone.status is PlanStatus.BUDGET_EXHAUSTED
    motion = plan_motion(world, problem.goal_point, problem.start,
                         MotionOptions(planner=PlannerOptions(**budget)))
    assert motion.solved, motion.message
    assert "two trees" in motion.plan.message
    assert motion.verification is not None
    assert motion.verification.collision_free and motion.verification.limits_ok
    assert np.linalg.norm(world.robot.ee_position(motion.timed.q[-1])
                          - problem.goal_point) <= 0.01
    # The nodes keep the lattice's spacing for the smoothing.
    assert np.max(np.abs(np.diff(motion.plan.waypoints, axis=0))) <= 0.1 + 1e-9


def test_a_turned_twin_lets_the_trees_go_the_other_way_round() -> None:
    """A two-link arm whose first joint turns +-6.2 rad, a wall at 0.5 rad that its first
    link cannot pass: a target at 1.0 rad is out of reach of a start at 0 (no motion turns
    the joint through the wall), its twin a turn lower is reached the other way round. The
    goal tree's roots hold both (with the approach turned alike); with the target alone the
    trees never meet, with its twin they do, on a certified path that ends at the twin."""
    arm = build_robot(two_link_urdf(j1_limit=6.2), name="two_link", ee_frame="tip")
    angle = 0.5
    wall = Box(name="wall", pose=Pose(position=[0.65 * np.cos(angle), 0.65 * np.sin(angle), 0.0],
                                      orientation=[0.0, 0.0, np.sin(angle / 2),
                                                   np.cos(angle / 2)]),
               size=[1.1, 0.02, 0.5])
    world = CollisionWorld(arm, [wall])
    start, target = np.array([0.0, 0.0]), np.array([1.0, 0.3])
    approach = np.array([[1.02, 0.3], [1.04, 0.3]])
    assert world.is_free(start) and world.is_free(target)
    roots, ways = _turned_roots(arm, [target], [approach])
    np.testing.assert_allclose(roots, [target, target - [2 * np.pi, 0.0]])
    np.testing.assert_allclose(ways[1], approach - [2 * np.pi, 0.0])
    np.testing.assert_allclose(arm.ee_position(ways[1][-1]), arm.ee_position(approach[-1]),
                               atol=1e-12)

    def meet(roots: np.ndarray, seconds: float):
        return connect(world, start, roots, lower=arm.lower, upper=arm.upper, range_rad=0.5,
                       resolution_m=RESOLUTION, rng=np.random.default_rng(0),
                       deadline=time.perf_counter() + seconds, clock=time.perf_counter)

    assert meet(roots[:1], 0.5).path is None
    found = meet(roots, 30.0)
    assert found.path is not None and found.root == 1
    np.testing.assert_allclose(found.path[-1], roots[1])
    assert world.path_is_free(found.path, resolution_m=RESOLUTION)


@pytest.mark.parametrize(("name", "value"), [("connect_after", 6), ("connect_after", -2),
                                             ("connect_share", 0.0),
                                             ("connect_range_rad", 0.0)])
def test_the_trees_options_are_checked(name: str, value: float) -> None:
    with pytest.raises(InvalidInputError) as error:
        PlannerOptions(**{name: value})
    assert error.value.field == name
