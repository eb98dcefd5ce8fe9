"""The verification's figures for the client: the table's clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.model.robot import Robot
from core.model.scene import Cylinder, Pose
from core.motion.verification import table_clearance
from robots.builtin import load_builtin
from tests.core.motion.paths import fetch_problem


def _rows(robot: Robot, world: CollisionWorld, rng: np.random.Generator) -> np.ndarray:
    """A table's rows: a random walk from a free configuration, within the limits."""
    lower, upper = robot.limits_around(robot.reference)
    x = next(x for x in (rng.uniform(lower, upper) for _ in range(500)) if world.is_free(x))
    steps = rng.normal(scale=0.02, size=(300, robot.dof))
    return np.clip(x + np.cumsum(steps, axis=0), lower, upper)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_table_clearance_is_the_least_over_its_rows(panda: Robot,
                                                    mbm: dict[str, list[MbmProblem]],
                                                    seed: int, margin: float) -> None:
    """The pruned figure is the least distance over every row it samples, measured one by
    one (with and without a safety margin, which the distance does not take off), and the
    spheres' bound it prunes by never exceeds a row's distance."""
    rng = np.random.default_rng(seed)
    problem = mbm[["table_pick", "bookshelf_small", "box"][seed]][0]
    world = CollisionWorld(panda, problem.obstacles, margin_m=margin)
    q = _rows(panda, world, rng)
    every = 10
    rows = np.unique(np.linspace(0, len(q) - 1, math.ceil(len(q) / every) + 1)
                     .round().astype(int))
    measured = [world.clearance(q[i]) for i in rows]
    assert table_clearance(world, q, every) == min(measured)
    bounds = world.obstacle_distance_bounds(q[rows])
    assert np.all(bounds <= np.array(measured) + 1e-12)


def test_table_clearance_on_a_mesh_robot() -> None:
    """The Fetch (meshes, a sliding torso) among its box scene: the same least distance."""
    world, _ = fetch_problem("box", 1)
    rng = np.random.default_rng(7)
    q = _rows(world.robot, world, rng)
    rows = np.unique(np.linspace(0, len(q) - 1, math.ceil(len(q) / 10) + 1)
                     .round().astype(int))
    assert table_clearance(world, q) == min(world.clearance(q[i]) for i in rows)


def test_the_hulls_bound_is_below_the_distance_and_spares_the_meshes(monkeypatch) -> None:
    """A UR10 (pieces) among pillars (cylinders, whose distance to a mesh goes triangle by
    triangle): at every sampled row the hulls' bound is at most the distance, the figure is
    still the least distance, and the meshes are measured at few of the rows."""
    robot = load_builtin("ur10")
    pillars = [Cylinder(name=f"pillar{i}", pose=Pose(position=[0.5 * math.cos(a),
                                                               0.5 * math.sin(a), 0.4]),
                        radius=0.04, length=0.8)
               for i, a in enumerate(np.linspace(0.0, 2 * math.pi, 5)[:-1])]
    world = CollisionWorld(robot, pillars)
    assert world.measures_hulls
    q = _rows(robot, world, np.random.default_rng(8))
    rows = np.unique(np.linspace(0, len(q) - 1, math.ceil(len(q) / 10) + 1)
                     .round().astype(int))
    measured = [world.clearance(q[i]) for i in rows]
    bounds = [world.clearance(q[i], exact=False) for i in rows]
    assert all(b <= m + 1e-12 for b, m in zip(bounds, measured, strict=True))
    assert any(b < m for b, m in zip(bounds, measured, strict=True))  # a bound, not the same
    asked: list[bool] = []  # per query, whether it measured the meshes
    plain = CollisionWorld.clearance

    def counted(self: CollisionWorld, x: np.ndarray, *, exact: bool = True) -> float:
        asked.append(exact)
        return plain(self, x, exact=exact)

    monkeypatch.setattr(CollisionWorld, "clearance", counted)
    assert table_clearance(world, q) == min(measured)
    assert sum(asked) <= 3 < len(rows)


def test_table_clearance_without_obstacles_is_infinite(panda: Robot) -> None:
    world = CollisionWorld(panda, [])
    assert table_clearance(world, np.zeros((5, panda.dof))) == math.inf
    assert np.all(np.isinf(world.obstacle_distance_bounds(np.zeros((2, panda.dof)))))
