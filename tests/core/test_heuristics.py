"""The obstacle-aware distance field: free space, a wall to go around, a bounded grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.heuristics import ObstacleAwareDistance
from core.scene import Box, Pose

GOAL = np.array([0.5, 0.0, 0.3])
CENTRE = np.zeros(3)
# A wall in the plane x = 0.3, 0.6 m wide (y) and 0.6 m tall (z from 0 to 0.6).
WALL = Box(pose=Pose(position=[0.3, 0.0, 0.3]), size=[0.02, 0.6, 0.6])


def test_free_space_reads_the_straight_distance() -> None:
    field = ObstacleAwareDistance(GOAL, [], centre=CENTRE, radius_m=1.0)
    for p in ([0.0, 0.0, 0.3], [0.5, 0.5, 0.5], [-0.4, 0.2, 0.0]):
        straight = float(np.linalg.norm(np.array(p) - GOAL))
        # Fast marching on a 6 cm grid: within a few voxels, never shorter than a voxel less.
        assert straight - 0.06 <= field(np.array(p)) <= 1.1 * straight + 0.06


def test_a_wall_is_gone_around() -> None:
    field = ObstacleAwareDistance(GOAL, [WALL], centre=CENTRE, radius_m=1.0)
    behind = np.array([0.1, 0.0, 0.3])
    straight = float(np.linalg.norm(behind - GOAL))
    # Around the nearest edge, 0.3 m to the side (obstacles grow by half a voxel diagonal).
    around = 2 * math.hypot(0.2, 0.3)
    assert field(behind) > straight + 0.2
    assert around <= field(behind) <= around + 0.25


def test_a_bounded_grid_agrees_inside_and_costs_less() -> None:
    full = ObstacleAwareDistance(GOAL, [WALL], centre=CENTRE, radius_m=1.0)
    bounds = (np.array([-0.1, -0.6, -0.2]), np.array([0.9, 0.6, 0.9]))
    part = ObstacleAwareDistance(GOAL, [WALL], centre=CENTRE, radius_m=1.0, bounds=bounds)
    assert np.prod(part.shape) < 0.25 * np.prod(full.shape)
    # Where the way around stays inside the bounds, both read the same, up to the grids'
    # different alignment.
    for p in ([0.1, 0.0, 0.3], [0.7, 0.3, 0.5], [0.1, 0.2, 0.7]):
        assert part(np.array(p)) == pytest.approx(full(np.array(p)), abs=0.08)
    # Off the bounded grid: at least the straight distance, plus the penalty.
    far = np.array([-0.8, 0.0, 0.3])
    assert part(far) >= float(np.linalg.norm(far - GOAL)) + 1.0


def test_many_points_read_as_one_by_one() -> None:
    """The batch lookup gives each point's own value, on the grid, off it and past a wall."""
    bounds = (np.array([-0.1, -0.6, -0.2]), np.array([0.9, 0.6, 0.9]))
    field = ObstacleAwareDistance(GOAL, [WALL], centre=CENTRE, radius_m=1.0, bounds=bounds)
    P = np.random.default_rng(2).uniform(-1.2, 1.2, size=(300, 3))
    values = field.many(P)
    assert np.any(values > field.penalty) and np.any(values < field.penalty)  # both kinds
    np.testing.assert_allclose(values, [field(p) for p in P], rtol=0, atol=1e-12)
