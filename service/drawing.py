"""Triangle meshes for drawing: every robot geometry and obstacle as vertices and triangles, so a
page draws all of them one way. Pure NumPy over Coal's shapes and the scene's obstacles; used by
the kinematics job the viewer calls."""

from __future__ import annotations

import math

import coal
import numpy as np

from core.collision.hulls import mesh_triangles
from core.model.scene import Box, Capsule, Cylinder, Mesh, Obstacle, PointCloud, Sphere

__all__ = ["MAX_DRAWN_CELLS", "box_mesh", "coal_mesh", "obstacle_mesh"]

SEGMENTS = 16  # around a round shape: smooth enough to read, cheap to draw
MAX_DRAWN_CELLS = 4000  # a point cloud's cells drawn as cubes, at most


def box_mesh(half: np.ndarray, centre: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A box of half extents ``half`` (3,) around ``centre``: 8 vertices, 12 triangles."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    v = corners * np.asarray(half, dtype=float) + (0.0 if centre is None else centre)
    t = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, t


def _revolved(profile: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """A surface of revolution about z from (radius, z) points, bottom to top."""
    angles = np.linspace(0.0, 2 * math.pi, SEGMENTS, endpoint=False)
    rings = [np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(SEGMENTS, z)])
             for r, z in profile]
    v = np.vstack(rings)
    t = []
    for k in range(len(profile) - 1):
        a, b = k * SEGMENTS, (k + 1) * SEGMENTS
        for i in range(SEGMENTS):
            j = (i + 1) % SEGMENTS
            t += [[a + i, a + j, b + j], [a + i, b + j, b + i]]
    return v, np.array(t)


def _cylinder(radius: float, half_length: float) -> tuple[np.ndarray, np.ndarray]:
    return _revolved([(1e-9, -half_length), (radius, -half_length), (radius, half_length),
                      (1e-9, half_length)])


def _sphere(radius: float, offset: float = 0.0,
            lower: bool = True, upper: bool = True) -> list[tuple[float, float]]:
    steps = np.linspace(-math.pi / 2 if lower else 0.0, math.pi / 2 if upper else 0.0, 7)
    return [(max(1e-9, radius * math.cos(a)), radius * math.sin(a) + offset) for a in steps]


def _capsule(radius: float, half_length: float) -> tuple[np.ndarray, np.ndarray]:
    return _revolved(_sphere(radius, -half_length, upper=False)
                     + _sphere(radius, half_length, lower=False))


def coal_mesh(geometry: coal.CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """A robot geometry (Coal) in its own frame."""
    if isinstance(geometry, coal.BVHModelBase | coal.ConvexBase):
        return mesh_triangles(geometry)
    if isinstance(geometry, coal.Box):
        return box_mesh(np.asarray(geometry.halfSide))
    if isinstance(geometry, coal.Sphere):
        return _revolved(_sphere(float(geometry.radius)))
    if isinstance(geometry, coal.Capsule):
        return _capsule(float(geometry.radius), float(geometry.halfLength))
    if isinstance(geometry, coal.Cylinder):
        return _cylinder(float(geometry.radius), float(geometry.halfLength))
    return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)  # nothing else is built by robots/


def obstacle_mesh(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """An obstacle in the base frame (its pose applied)."""
    if isinstance(obstacle, Box):
        v, t = box_mesh(0.5 * obstacle.size)
    elif isinstance(obstacle, Sphere):
        v, t = _revolved(_sphere(obstacle.radius))
    elif isinstance(obstacle, Cylinder):
        v, t = _cylinder(obstacle.radius, 0.5 * obstacle.length)
    elif isinstance(obstacle, Capsule):
        v, t = _capsule(obstacle.radius, 0.5 * obstacle.length)
    elif isinstance(obstacle, Mesh):
        v, t = obstacle.vertices, obstacle.triangles
    else:
        assert isinstance(obstacle, PointCloud)
        res = obstacle.resolution
        cells = obstacle.occupied_cells()[:MAX_DRAWN_CELLS]
        parts = [box_mesh(np.full(3, 0.5 * res), (c + 0.5) * res) for c in cells]
        v = np.vstack([p[0] for p in parts])
        t = np.vstack([p[1] + 8 * k for k, p in enumerate(parts)])
    world = np.asarray(v, dtype=float) @ obstacle.pose.rotation.T + obstacle.pose.position
    return world, np.asarray(t, dtype=int)
