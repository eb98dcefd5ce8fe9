"""Obstacles of a scene, validated when built.

Every obstacle has a pose in the robot's base frame: ``position`` ``[x, y, z]`` (m) and a unit
quaternion ``orientation`` ``[x, y, z, w]`` (ROS order). Sizes follow MoveIt's SolidPrimitive:
box ``size`` is the full edge lengths, cylinder and capsule lie along local z with ``radius``
and ``length`` (the capsule's length is that of its cylindrical part). Validation rejects what
Coal would silently get wrong (NaN, non-positive sizes, out-of-range triangle indices, non-unit
quaternions) before any native call is made.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np

from core.errors import InvalidInputError, ResourceLimitError

__all__ = [
    "QUATERNION_NORM_TOLERANCE",
    "SCENE_LIMITS",
    "Box",
    "Capsule",
    "Cylinder",
    "Mesh",
    "Obstacle",
    "PointCloud",
    "Pose",
    "SceneLimits",
    "Sphere",
    "box_corners",
    "obstacle_to_dict",
]

#: A quaternion whose norm differs from 1 by more than this is refused rather than normalised:
#: it is a sign of a wrong field order or a unit mix-up, not of rounding.
QUATERNION_NORM_TOLERANCE = 1e-3


@dataclass(frozen=True, kw_only=True)
class SceneLimits:
    """Bounds that keep one request's geometry small enough to check quickly."""

    max_obstacles: int = 1000
    max_mesh_vertices: int = 100_000
    max_mesh_triangles: int = 200_000
    max_points: int = 200_000
    max_abs_coordinate_m: float = 100.0
    min_size_m: float = 1e-6
    max_size_m: float = 100.0
    min_resolution_m: float = 1e-3


SCENE_LIMITS = SceneLimits()


def _vector(value: Sequence[float] | np.ndarray, n: int, where: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float, copy=True)
    except (TypeError, ValueError):
        raise InvalidInputError(f"expected {n} numbers", field=where) from None
    if a.shape != (n,):
        raise InvalidInputError(f"expected {n} numbers", field=where)
    if not np.all(np.isfinite(a)):
        raise InvalidInputError("numbers must be finite", field=where)
    a.flags.writeable = False
    return a


def _size(value: float, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError("expected a number", field=where) from None
    if not math.isfinite(v) or not SCENE_LIMITS.min_size_m <= v <= SCENE_LIMITS.max_size_m:
        raise InvalidInputError(f"must lie in [{SCENE_LIMITS.min_size_m}, "
                                f"{SCENE_LIMITS.max_size_m}] m", field=where)
    return v


def box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The eight corners ``(8, 3)`` of the axis-aligned box from ``lo`` to ``hi``."""
    return np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                     for c in (lo[2], hi[2])], dtype=float)


@dataclass(frozen=True, kw_only=True)
class Pose:
    """A rigid placement in the base frame; ``orientation`` is ``[x, y, z, w]``."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        p = _vector(self.position, 3, "position")
        if np.max(np.abs(p)) > SCENE_LIMITS.max_abs_coordinate_m:
            raise InvalidInputError(f"coordinates must be within "
                                    f"{SCENE_LIMITS.max_abs_coordinate_m} m", field="position")
        quat = _vector(self.orientation, 4, "orientation")
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise InvalidInputError(f"quaternion [x, y, z, w] must have unit norm (got {norm:.4g})",
                                    field="orientation")
        quat = quat / norm
        quat.flags.writeable = False
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "orientation", quat)

    @functools.cached_property
    def rotation(self) -> np.ndarray:
        """The ``(3, 3)`` rotation matrix (made once, read-only, like the pose)."""
        x, y, z, w = self.orientation.tolist()
        R = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
        R.flags.writeable = False
        return R


@dataclass(frozen=True, kw_only=True)
class _Shape:
    name: str = ""
    pose: Pose = field(default_factory=Pose)

    # Every shape provides collision_geometry() (its Coal object) and local_bounds() (its
    # axis-aligned bounds in its own frame, (3,) each, m); the solids (box, sphere, cylinder,
    # capsule) and the point cloud also provide contains(points (N, 3) in the local frame)
    # -> flags (N,), the point sweep's membership test. A mesh is a surface: the point sweep
    # builds its membership from the triangles.


@dataclass(frozen=True, kw_only=True)
class Box(_Shape):
    """A box with full edge lengths ``size`` ``[x, y, z]`` (m), centred on its pose."""

    size: np.ndarray

    def __post_init__(self) -> None:
        size = _vector(self.size, 3, "size")
        for i, s in enumerate(size):
            _size(s, f"size[{i}]")
        object.__setattr__(self, "size", size)

    def collision_geometry(self) -> coal.CollisionGeometry:
        return coal.Box(*self.size)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.all(np.abs(points) <= 0.5 * self.size, axis=1)

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return -0.5 * self.size, 0.5 * self.size


@dataclass(frozen=True, kw_only=True)
class Sphere(_Shape):
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _size(self.radius, "radius"))

    def collision_geometry(self) -> coal.CollisionGeometry:
        return coal.Sphere(self.radius)

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", points, points) <= self.radius**2

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        r = np.full(3, self.radius)
        return -r, r


@dataclass(frozen=True, kw_only=True)
class Cylinder(_Shape):
    """A cylinder along local z: ``radius`` and full ``length`` (m), centred on its pose."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _size(self.radius, "radius"))
        object.__setattr__(self, "length", _size(self.length, "length"))

    def collision_geometry(self) -> coal.CollisionGeometry:
        return coal.Cylinder(self.radius, self.length)

    def contains(self, points: np.ndarray) -> np.ndarray:
        radial = points[:, 0] ** 2 + points[:, 1] ** 2 <= self.radius**2
        return radial & (np.abs(points[:, 2]) <= 0.5 * self.length)

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        h = np.array([self.radius, self.radius, 0.5 * self.length])
        return -h, h


@dataclass(frozen=True, kw_only=True)
class Capsule(_Shape):
    """A capsule along local z: ``radius`` and ``length`` of the cylindrical part (m)."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _size(self.radius, "radius"))
        object.__setattr__(self, "length", _size(self.length, "length"))

    def collision_geometry(self) -> coal.CollisionGeometry:
        return coal.Capsule(self.radius, self.length)

    def contains(self, points: np.ndarray) -> np.ndarray:
        z = np.clip(points[:, 2], -0.5 * self.length, 0.5 * self.length)
        d = points - np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        return np.einsum("ij,ij->i", d, d) <= self.radius**2

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        h = np.array([self.radius, self.radius, 0.5 * self.length + self.radius])
        return -h, h


@dataclass(frozen=True, kw_only=True)
class Mesh(_Shape):
    """A triangle mesh: ``vertices`` ``(V, 3)`` in m (local frame) and ``triangles`` ``(T, 3)``
    of vertex indices. Coal treats it as a surface: a body wholly inside a closed mesh does not
    touch it."""

    vertices: np.ndarray
    triangles: np.ndarray

    def __post_init__(self) -> None:
        limits = SCENE_LIMITS
        try:
            v = np.array(self.vertices, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise InvalidInputError("expected a list of [x, y, z]", field="vertices") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3:
            raise InvalidInputError("expected at least 3 vertices [x, y, z]", field="vertices")
        if v.shape[0] > limits.max_mesh_vertices:
            raise ResourceLimitError(f"more than {limits.max_mesh_vertices} vertices",
                                     field="vertices")
        if not np.all(np.isfinite(v)):
            raise InvalidInputError("vertices must be finite", field="vertices")
        if np.max(np.abs(v)) > limits.max_abs_coordinate_m:
            raise InvalidInputError(f"coordinates must be within {limits.max_abs_coordinate_m} m",
                                    field="vertices")
        t = np.asarray(self.triangles)
        if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] < 1:
            raise InvalidInputError("expected at least one triangle [i, j, k]", field="triangles")
        if t.shape[0] > limits.max_mesh_triangles:
            raise ResourceLimitError(f"more than {limits.max_mesh_triangles} triangles",
                                     field="triangles")
        if t.dtype.kind == "f":
            if not np.all(np.isfinite(t)) or not np.all(t == np.round(t)):
                raise InvalidInputError("indices must be integers", field="triangles")
        elif t.dtype.kind not in "iu":
            raise InvalidInputError("indices must be integers", field="triangles")
        # Coal reads out-of-range indices as memory (a crash) and negative ones silently.
        if t.min() < 0 or t.max() >= v.shape[0]:
            raise InvalidInputError(f"indices must lie in [0, {v.shape[0] - 1}]",
                                    field="triangles")
        t = t.astype(np.int64)
        if np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
            raise InvalidInputError("a triangle repeats a vertex", field="triangles")
        area2 = np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
        if np.all(area2 < 1e-12):
            raise InvalidInputError("every triangle is degenerate (zero area)",
                                    field="triangles")
        v.flags.writeable = False
        t.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)

    def collision_geometry(self, *, boxes_only: bool = False) -> coal.CollisionGeometry:
        """The mesh for Coal; ``boxes_only``: bounded by oriented boxes alone, for collision
        checks (no distances), which pair such a mesh with a robot's of the same kind
        (:func:`core.collision.hulls.robot_check_meshes`)."""
        bvh = coal.BVHModelOBB() if boxes_only else coal.BVHModelOBBRSS()
        bvh.beginModel(self.triangles.shape[0], self.vertices.shape[0])
        bvh.addVertices(np.ascontiguousarray(self.vertices))
        bvh.addTriangles(np.ascontiguousarray(self.triangles, dtype=np.int64))
        bvh.endModel()
        return bvh

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


@dataclass(frozen=True, kw_only=True)
class PointCloud(_Shape):
    """Occupied points ``(N, 3)`` (m, local frame), stored by Coal as an octree whose leaf
    cells have edge ``resolution`` (m): each point occupies the cell that contains it."""

    points: np.ndarray
    resolution: float

    def __post_init__(self) -> None:
        limits = SCENE_LIMITS
        try:
            p = np.array(self.points, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise InvalidInputError("expected a list of [x, y, z]", field="points") from None
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1:
            raise InvalidInputError("expected at least one point [x, y, z]", field="points")
        if p.shape[0] > limits.max_points:
            raise ResourceLimitError(f"more than {limits.max_points} points", field="points")
        if not np.all(np.isfinite(p)):
            raise InvalidInputError("points must be finite", field="points")
        if np.max(np.abs(p)) > limits.max_abs_coordinate_m:
            raise InvalidInputError(f"coordinates must be within {limits.max_abs_coordinate_m} m",
                                    field="points")
        res = _size(self.resolution, "resolution")
        if res < limits.min_resolution_m:
            raise InvalidInputError(f"must be at least {limits.min_resolution_m} m",
                                    field="resolution")
        extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
        if extent / res > 2**16:  # octree depth above 16 levels
            raise ResourceLimitError("point cloud extent over resolution exceeds 65536",
                                     field="resolution")
        p.flags.writeable = False
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "resolution", res)

    def collision_geometry(self) -> coal.CollisionGeometry:
        return coal.makeOctree(self.points, self.resolution)

    def occupied_cells(self) -> np.ndarray:
        """Integer cell indices ``(M, 3)`` of the occupied cells (edge ``resolution``)."""
        return np.unique(np.floor(self.points / self.resolution).astype(np.int64), axis=0)

    def contains(self, points: np.ndarray) -> np.ndarray:
        cells = {tuple(c) for c in self.occupied_cells()}
        idx = np.floor(points / self.resolution).astype(np.int64)
        return np.array([tuple(c) in cells for c in idx], dtype=bool)

    def local_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.points.min(axis=0), self.points.max(axis=0)


Obstacle = Box | Sphere | Cylinder | Capsule | Mesh | PointCloud

# The JSON form of each obstacle (the HTTP API's ``obstacles`` items): its ``type`` and the
# fields it is built from.
_KINDS: dict[type, tuple[str, tuple[str, ...]]] = {
    Box: ("box", ("size",)),
    Sphere: ("sphere", ("radius",)),
    Cylinder: ("cylinder", ("radius", "length")),
    Capsule: ("capsule", ("radius", "length")),
    Mesh: ("mesh", ("vertices", "triangles")),
    PointCloud: ("points", ("points", "resolution")),
}


def obstacle_to_dict(obstacle: Obstacle) -> dict:
    """The obstacle as JSON-ready values: ``type``, ``name``, ``position``, ``orientation``
    ``[x, y, z, w]`` and its shape's fields."""
    kind, fields = _KINDS[type(obstacle)]
    out: dict = {"type": kind, "name": obstacle.name,
                 "position": obstacle.pose.position.tolist(),
                 "orientation": obstacle.pose.orientation.tolist()}
    for name in fields:
        value = getattr(obstacle, name)
        out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return out
