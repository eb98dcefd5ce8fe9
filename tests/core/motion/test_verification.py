"""The verification's figures for the client: the table's clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.model.robot import Robot
from core.motion.verification import table_clearance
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


def test_table_clearance_without_obstacles_is_infinite(panda: Robot) -> None:
    world = CollisionWorld(panda, [])
    assert table_clearance(world, np.zeros((5, panda.dof))) == math.inf
    assert np.all(np.isinf(world.obstacle_distance_bounds(np.zeros((2, panda.dof)))))
