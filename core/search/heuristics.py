"""Workspace distances R1(n) from the end effector to the goal point.

- :class:`StraightLine`: the paper's R1, the straight-line distance (a lower bound of the end
  effector's remaining path: admissible).
- :class:`ObstacleAwareDistance`: the length of the shortest path for a point from the goal
  around the obstacles, on a voxel grid (a 3-D distance field computed once per plan). It is
  what keeps a greedy search from pushing the hand into a shelf board above the goal. On the
  grid it is admissible up to the discretisation (one voxel diagonal), since the hand's point
  must go around the same obstacles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from core.collision.pointsweep import surface_points
from core.errors import InvalidInputError
from core.model.scene import Box, Capsule, Cylinder, Mesh, Obstacle, PointCloud, Sphere, box_corners
from core.search._kernels import (
    OCCUPY_BOX,
    OCCUPY_CAPSULE,
    OCCUPY_CYLINDER,
    OCCUPY_SPHERE,
    eikonal_distance,
    field_corners,
    field_values,
    occupy_primitives,
)

__all__ = ["ObstacleAwareDistance", "StraightLine", "occupancy"]


@dataclass(frozen=True)
class StraightLine:
    """R1(p) = |p - goal| (m)."""

    goal: np.ndarray

    def __call__(self, p: np.ndarray) -> float:
        # Summed in this order, as the compiled search's goal test does
        # (core.search._kernels.hand_distance): both give the same distance to the last bit.
        dx, dy, dz = (p - self.goal).tolist()
        return math.sqrt(dx * dx + dy * dy + dz * dz)


def occupancy(obstacles: Sequence[Obstacle], origin: np.ndarray, shape: tuple[int, int, int],
              voxel_m: float) -> np.ndarray:
    """Boolean grid ``shape``: which voxels (centres ``origin + (i + 0.5) voxel_m``) touch an
    obstacle. Each obstacle is dilated by half a voxel diagonal so that thin boards are never
    missed between two voxel centres. Boxes, spheres, cylinders and capsules are marked by
    one compiled loop over each one's block of voxels, the other shapes through
    :func:`_inside_padded` (the same test, as array operations)."""
    occ = np.zeros(shape, dtype=bool)
    pad = 0.5 * math.sqrt(3.0) * voxel_m
    origin = np.array(origin, dtype=float)  # a fresh writable copy: one compiled signature
    kinds: list[int] = []
    rotations: list[np.ndarray] = []
    positions: list[np.ndarray] = []
    limits: list[list[float]] = []
    reaches: list[np.ndarray] = []
    for ob in obstacles:
        R, t = ob.pose.rotation, ob.pose.position
        primitive = _padded_limits(ob, pad)
        if primitive is not None:
            # Centred on its position: its world box is t +- |R| (half sides + pad).
            kind, lim = primitive
            kinds.append(kind)
            rotations.append(R)
            positions.append(t)
            limits.append(lim)
            reaches.append(np.abs(R) @ (ob.local_bounds()[1] + pad))
            continue
        lo, hi = ob.local_bounds()
        corners = box_corners(lo, hi) @ R.T + t
        i0 = np.maximum(np.floor((corners.min(axis=0) - pad - origin) / voxel_m), 0).astype(int)
        i1 = np.minimum(np.ceil((corners.max(axis=0) + pad - origin) / voxel_m),
                        np.array(shape)).astype(int)
        if np.any(i1 <= i0):
            continue
        axes = [origin[k] + (np.arange(i0[k], i1[k]) + 0.5) * voxel_m for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        local = (grid - t) @ R  # into the obstacle's frame
        inside = _inside_padded(ob, local, pad)
        block = occ[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]]
        block |= inside.reshape(block.shape)
    if kinds:
        occupy_primitives(occ, origin, float(voxel_m), np.array(kinds, dtype=np.int64),
                          np.array(rotations, dtype=float).reshape(-1, 3, 3),
                          np.array(positions, dtype=float).reshape(-1, 3),
                          np.array(limits, dtype=float).reshape(-1, 3),
                          np.array(reaches, dtype=float).reshape(-1, 3))
    return occ


def _padded_limits(ob: Obstacle, pad: float) -> tuple[int, list[float]] | None:
    """The kind and the three limits :func:`core.search._kernels.occupy_primitives` tests a
    primitive grown by ``pad`` with (the same numbers :func:`_inside_padded` compares with; unused
    ones zero), or None for shapes it does not know."""
    if isinstance(ob, Box):
        return OCCUPY_BOX, (0.5 * np.asarray(ob.size, dtype=float) + pad).tolist()
    if isinstance(ob, Sphere):
        return OCCUPY_SPHERE, [(ob.radius + pad) ** 2, 0.0, 0.0]
    if isinstance(ob, Cylinder):
        return OCCUPY_CYLINDER, [(ob.radius + pad) ** 2, 0.5 * ob.length + pad, 0.0]
    if isinstance(ob, Capsule):
        return OCCUPY_CAPSULE, [(ob.radius + pad) ** 2, 0.5 * ob.length, 0.0]
    return None


def _inside_padded(ob: Obstacle, p: np.ndarray, pad: float) -> np.ndarray:
    if isinstance(ob, Box):
        return np.all(np.abs(p) <= 0.5 * ob.size + pad, axis=1)
    if isinstance(ob, Sphere):
        return np.einsum("ij,ij->i", p, p) <= (ob.radius + pad) ** 2
    if isinstance(ob, Cylinder):
        return ((p[:, 0] ** 2 + p[:, 1] ** 2 <= (ob.radius + pad) ** 2)
                & (np.abs(p[:, 2]) <= 0.5 * ob.length + pad))
    if isinstance(ob, Capsule):
        z = np.clip(p[:, 2], -0.5 * ob.length, 0.5 * ob.length)
        d = p.copy()
        d[:, 2] -= z
        return np.einsum("ij,ij->i", d, d) <= (ob.radius + pad) ** 2
    if isinstance(ob, PointCloud | Mesh):
        # Cells within a pad of any point (cloud) or vertex/sampled surface point (mesh).
        if isinstance(ob, PointCloud):
            pts = (ob.occupied_cells() + 0.5) * ob.resolution
            reach = pad + 0.5 * math.sqrt(3.0) * ob.resolution
        else:
            pts = surface_points(ob.vertices, ob.triangles, pad)
            reach = pad * 1.5
        dist, _ = cKDTree(pts).query(p, distance_upper_bound=reach)
        return np.isfinite(dist)
    raise InvalidInputError(f"no occupancy for {type(ob).__name__}")


class ObstacleAwareDistance:
    """Shortest-path distance (m) from the goal to any point, around the obstacles.

    Computed once on a voxel grid of edge ``voxel_m`` covering the cube around a sphere of
    ``radius_m`` about ``centre`` (the arm's reach), as the first-order solution of the Eikonal
    equation with unit speed, obstacles masked (:func:`core.search._kernels.eikonal_distance`: the
    values of first-order fast marching, without its heap). Values between voxel centres are
    interpolated trilinearly; blocked voxels read as the farthest free distance plus one
    metre, so the field still slopes away from obstacles; points off the grid read as the
    straight-line distance plus that same penalty.
    """

    def __init__(self, goal: np.ndarray, obstacles: Sequence[Obstacle], *, centre: np.ndarray,
                 radius_m: float, voxel_m: float = 0.06,
                 bounds: tuple[np.ndarray, np.ndarray] | None = None):
        self.goal = np.asarray(goal, dtype=float)
        self.voxel_m = voxel_m
        half = radius_m + 2 * voxel_m
        lo = np.asarray(centre, dtype=float) - half
        hi = np.asarray(centre, dtype=float) + half
        if bounds is not None:  # a smaller box of interest, within the reach cube
            lo = np.clip(np.asarray(bounds[0], dtype=float), lo, hi)
            hi = np.clip(np.asarray(bounds[1], dtype=float), lo, hi)
        self.origin = lo
        shape = np.maximum(np.ceil((hi - lo) / voxel_m).astype(int), 3)
        self.shape = (int(shape[0]), int(shape[1]), int(shape[2]))
        occ = occupancy(obstacles, self.origin, self.shape, voxel_m)
        gi = np.floor((self.goal - self.origin) / voxel_m).astype(int)
        if np.all((gi >= 1) & (gi < shape - 1)):
            # The goal's neighbourhood is free by definition: the hand has to get there, and a
            # grasp point between obstacles is often inside their dilated voxels.
            occ[gi[0] - 1:gi[0] + 2, gi[1] - 1:gi[1] + 2, gi[2] - 1:gi[2] + 2] = False
            field = eikonal_distance(occ, gi.astype(np.int64), float(voxel_m))
        else:
            field = np.full(self.shape, np.inf)
        # Blocked and unreached voxels read the penalty; the corner values of every
        # interpolation cell, in (dx, dy, dz) binary order, for the compiled reads.
        penalty, self.field, self._cells = field_corners(field)
        self.penalty = float(penalty)

    @property
    def cells(self) -> np.ndarray:
        """Corner values of every interpolation cell ``(nx - 1, ny - 1, nz - 1, 8)``."""
        return self._cells

    def many(self, P: np.ndarray) -> np.ndarray:
        """The distance at each point of ``P`` ``(N, 3)`` (compiled:
        :mod:`core.search._kernels`)."""
        P = np.ascontiguousarray(np.asarray(P, dtype=float).reshape(-1, 3))
        return field_values(P, self._cells, self.origin, float(self.voxel_m), self.goal,
                            float(self.penalty))

    def __call__(self, p: np.ndarray) -> float:
        return float(self.many(np.asarray(p, dtype=float).reshape(1, 3))[0])
