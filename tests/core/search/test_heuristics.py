"""The obstacle-aware distance field: free space, a wall to go around, a bounded grid; its
compiled parts (the Eikonal solution, the primitives' voxels) against plain statements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.model.scene import Box, Capsule, Cylinder, Pose, Sphere
from core.search._kernels import eikonal_distance
from core.search.heuristics import ObstacleAwareDistance, _inside_padded, occupancy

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


def _fast_marching(blocked: np.ndarray, goal: tuple[int, int, int], h: float) -> np.ndarray:
    """First-order fast marching (scikit-fmm) from the one cell ``goal``, blocked cells masked,
    as the field used it before it was compiled; unreached cells inf, the goal 0."""
    import skfmm

    phi = np.ones(blocked.shape)
    phi[goal] = -1.0
    dist = skfmm.distance(np.ma.MaskedArray(phi, blocked), dx=h, order=1)
    out = np.ma.filled(dist.astype(float), np.inf)
    out[goal] = 0.0
    return out


@pytest.mark.parametrize("seed", range(4))
def test_the_eikonal_solution_is_first_order_fast_marching(seed: int) -> None:
    """The same values as first-order fast marching, around random blocks, with a walled-in
    pocket that no path reaches (inf in both)."""
    rng = np.random.default_rng(seed)
    shape = tuple(int(n) for n in rng.integers(8, 24, size=3))
    blocked = np.zeros(shape, dtype=bool)
    for _ in range(6):
        a = rng.integers(0, shape)
        b = a + rng.integers(1, 7, size=3)
        blocked[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True
    # A hollow cube in one corner: its inside cell is free but enclosed.
    blocked[:3, :3, :3] = True
    blocked[1, 1, 1] = False
    goal = tuple(int(n) // 2 + 1 for n in shape)
    blocked[goal[0] - 1:goal[0] + 2, goal[1] - 1:goal[1] + 2, goal[2] - 1:goal[2] + 2] = False
    h = float(rng.uniform(0.02, 0.1))
    ours = eikonal_distance(blocked, np.array(goal, dtype=np.int64), h)
    plain = _fast_marching(blocked, goal, h)
    assert np.isinf(ours[1, 1, 1]) and np.all(np.isinf(ours[blocked]))
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(plain))
    reached = np.isfinite(plain)
    assert reached.sum() > 0.5 * blocked.size
    np.testing.assert_allclose(ours[reached], plain[reached], rtol=0, atol=1e-9)


def _random_pose(rng: np.random.Generator) -> Pose:
    q = rng.normal(size=4)
    return Pose(position=rng.uniform(-0.3, 0.3, size=3), orientation=q / np.linalg.norm(q))


def test_compiled_voxels_of_primitives_are_those_the_array_test_marks() -> None:
    """Every primitive kind, turned and moved at random: the compiled marking equals the
    array test over every voxel of the grid (so the block it loops over misses none)."""
    rng = np.random.default_rng(5)
    origin, voxel, shape = np.array([-0.5, -0.45, -0.4]), 0.05, (20, 18, 17)
    pad = 0.5 * math.sqrt(3.0) * voxel
    axes = [origin[k] + (np.arange(shape[k]) + 0.5) * voxel for k in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    marked = 0
    for _ in range(10):
        for ob in (Box(pose=_random_pose(rng), size=rng.uniform(0.02, 0.4, size=3)),
                   Sphere(pose=_random_pose(rng), radius=float(rng.uniform(0.02, 0.2))),
                   Cylinder(pose=_random_pose(rng), radius=float(rng.uniform(0.02, 0.15)),
                            length=float(rng.uniform(0.05, 0.5))),
                   Capsule(pose=_random_pose(rng), radius=float(rng.uniform(0.02, 0.15)),
                           length=float(rng.uniform(0.05, 0.5)))):
            local = (centres - ob.pose.position) @ ob.pose.rotation
            plain = _inside_padded(ob, local, pad).reshape(shape)
            ours = occupancy([ob], origin, shape, voxel)
            np.testing.assert_array_equal(ours, plain, err_msg=type(ob).__name__)
            marked += int(plain.sum())
    assert marked > 1000


def test_primitives_marked_together_are_the_union_of_each_alone() -> None:
    """One compiled call marks many primitives: the voxels of each one alone, and no others
    (each primitive keeps its own kind, limits and block)."""
    rng = np.random.default_rng(11)
    origin, voxel, shape = np.array([-0.5, -0.45, -0.4]), 0.05, (20, 18, 17)
    obstacles = [Box(pose=_random_pose(rng), size=rng.uniform(0.02, 0.3, size=3)),
                 Sphere(pose=_random_pose(rng), radius=0.08),
                 Cylinder(pose=_random_pose(rng), radius=0.05, length=0.3),
                 Capsule(pose=_random_pose(rng), radius=0.04, length=0.2),
                 Box(pose=_random_pose(rng), size=[0.3, 0.02, 0.2])]
    alone = [occupancy([ob], origin, shape, voxel) for ob in obstacles]
    together = occupancy(obstacles, origin, shape, voxel)
    np.testing.assert_array_equal(together, np.logical_or.reduce(alone))
    assert all(a.any() for a in alone)


def test_field_keeps_penalty_where_blocked_and_corner_values_of_every_cell() -> None:
    """The kept field reads the penalty (largest finite value plus one metre) where the march
    left inf, and each interpolation cell's corners are its eight voxels, (dx, dy, dz) in
    binary order."""
    field = ObstacleAwareDistance(GOAL, [WALL], centre=CENTRE, radius_m=1.0)
    blocked = occupancy([WALL], field.origin, field.shape, field.voxel_m)
    assert blocked.any()
    assert np.all(field.field[blocked] == field.penalty)
    free = field.field[~blocked]
    assert field.penalty == pytest.approx(free[free < field.penalty].max() + 1.0, abs=0)
    f, (nx, ny, nz) = field.field, field.shape
    corners = np.stack([f[a:nx - 1 + a, b:ny - 1 + b, c:nz - 1 + c]
                        for a in (0, 1) for b in (0, 1) for c in (0, 1)], axis=-1)
    np.testing.assert_array_equal(field.cells, corners)
