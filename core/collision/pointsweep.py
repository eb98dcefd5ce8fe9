"""The paper's point-sweep collision check, an independent second checker beside Coal.

Every component k_i of the modelled chain (robot link geometry, obstacle) carries a set of
points P_i in its own frame, sampled with spacing ``spacing_m``. For each component i, each of
its points p_ij is carried by the linear transforms into the local frame of every later
component k_h (h > i) and tested for membership in k_h (the paper's steps 1-8). A point found
inside another component is a geometric contradiction: a collision.

The cost is 9 multiplications per point and component (a 3x3 rotation), so at most
``9 |K|^2 |P|max`` multiplications: O(|K|^2 |P|max). Here, as in Coal, only the component pairs
the collision world checks are visited (the SRDF-filtered self pairs and robot-obstacle pairs),
which is a subset of the paper's all-pairs sweep and gives the same answer on it.

What a component's points and membership are follows Coal's semantics, so that the two checkers
answer the same question:
- primitives (box, sphere, cylinder, capsule) are solids: their points fill the volume on a
  grid, membership is the exact analytic test;
- triangle meshes are surfaces, as Coal treats them: their points cover the triangles, and a
  point is "in" the mesh when it falls in a grid cell (edge ``spacing_m``) that the surface
  passes through;
- point clouds are their occupied octree cells: the points are the cell centres, membership is
  "falls in an occupied cell".
The answers can then differ from Coal's only within about one ``spacing_m`` of contact.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from core.collision.cover import CollisionWorld
from core.collision.hulls import mesh_triangles
from core.errors import InvalidInputError, ResourceLimitError
from core.model.scene import Box, Capsule, Cylinder, Mesh, PointCloud, Sphere

__all__ = ["MAX_COMPONENT_POINTS", "Component", "PointSweepChecker", "SweepStats",
           "surface_points"]


@dataclass(frozen=True, eq=False)
class Component:
    """A component: its points ``(P, 3)`` and membership test, both in its own frame."""

    name: str
    points: np.ndarray
    contains: Callable[[np.ndarray], np.ndarray]
    radius: float  # every point of the component lies within this distance of its origin


@dataclass(frozen=True)
class SweepStats:
    """What one check did: pairs visited, points transformed, multiplications, seconds."""

    pairs: int
    points_transformed: int
    multiplications: int
    seconds: float


#: Sample points one component may have. A 2 m box at 1 mm would need 8e9 (a memory
#: exhaustion, not a check); the bound is checked with integers before anything is allocated.
MAX_COMPONENT_POINTS = 4_000_000


def _budget(count: int) -> None:
    if count > MAX_COMPONENT_POINTS:
        raise ResourceLimitError(f"the point sweep would need {count} points for one component "
                                 f"(at most {MAX_COMPONENT_POINTS}): use a coarser spacing",
                                 field="spacing_m")


def _grid_counts(lo: np.ndarray, hi: np.ndarray, spacing: float) -> list[int]:
    """Grid points per axis covering [lo, hi] at most ``spacing`` apart; refused beyond the
    budget."""
    counts = [max(1, math.ceil((b - a) / spacing)) for a, b in zip(lo, hi, strict=True)]
    _budget(math.prod(counts))
    return counts


def _grid(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    """Points of a grid covering the box [lo, hi], centred in it, at most ``spacing`` apart."""
    counts = _grid_counts(lo, hi, spacing)
    axes = []
    for a, b, n in zip(lo, hi, counts, strict=True):
        axes.append(a + (np.arange(n) + 0.5) * (b - a) / n)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([m.ravel() for m in mesh])


def _solid(lo: np.ndarray, hi: np.ndarray, contains: Callable[[np.ndarray], np.ndarray],
           spacing: float, name: str) -> Component:
    points = _grid(lo, hi, spacing)
    points = points[contains(points)]
    if len(points) == 0:  # a shape thinner than the spacing still has its centre
        points = np.zeros((1, 3))
    radius = float(np.max(np.linalg.norm(np.vstack([lo, hi]), axis=1)))
    return Component(name, points, contains, radius)


def _surface_budget(vertices: np.ndarray, triangles: np.ndarray, spacing: float) -> None:
    """Refuse a surface sampling at ``spacing`` that would exceed the budget (integers only)."""
    t = vertices[triangles]  # (T, 3 corners, 3)
    longest = np.max(np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2), axis=1) if len(t) \
        else np.zeros(0)
    per = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    _budget(len(vertices) + int(np.sum((per + 1) * (per + 2) // 2)))


def surface_points(vertices: np.ndarray, triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Points on every triangle, no two neighbours farther apart than ``spacing``."""
    _surface_budget(vertices, triangles, spacing)
    out = [vertices]
    for tri in triangles:
        a, b, c = vertices[tri]
        n = max(1, math.ceil(max(np.linalg.norm(b - a), np.linalg.norm(c - a),
                                 np.linalg.norm(c - b)) / spacing))
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        u, v = i[keep] / n, j[keep] / n
        out.append(a + u[:, None] * (b - a) + v[:, None] * (c - a))
    return np.unique(np.vstack(out), axis=0)


class _CellSet:
    """Membership in a set of grid cells of edge ``spacing`` (sorted keys, binary search)."""

    _BITS = 21  # 2^21 cells per axis: +-10 km at 1 cm

    def __init__(self, cells: np.ndarray, spacing: float):
        self.spacing = spacing
        self.keys = np.unique(self._key(cells))

    def _key(self, cells: np.ndarray) -> np.ndarray:
        off = 1 << (self._BITS - 1)
        c = np.clip(cells + off, 0, (1 << self._BITS) - 1).astype(np.int64)
        return (c[:, 0] << (2 * self._BITS)) | (c[:, 1] << self._BITS) | c[:, 2]

    def contains(self, points: np.ndarray) -> np.ndarray:
        keys = self._key(np.floor(points / self.spacing).astype(np.int64))
        idx = np.searchsorted(self.keys, keys)
        idx = np.minimum(idx, len(self.keys) - 1)
        return self.keys[idx] == keys


def _surface(vertices: np.ndarray, triangles: np.ndarray, spacing: float,
             name: str) -> Component:
    # Cells are marked from a sampling twice as fine, so no cell the surface crosses is missed
    # by more than half a cell.
    fine = surface_points(vertices, triangles, 0.5 * spacing)
    cells = _CellSet(np.floor(fine / spacing).astype(np.int64), spacing)
    points = surface_points(vertices, triangles, spacing)
    # A marked cell reaches up to one cell diagonal beyond the surface.
    radius = float(np.max(np.linalg.norm(vertices, axis=1))) + math.sqrt(3.0) * spacing
    return Component(name, points, cells.contains, radius)


def _from_coal(geometry: coal.CollisionGeometry, spacing: float, name: str) -> Component:
    """A component for a robot geometry, by its Coal type."""
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide)
        return _solid(-h, h, lambda p: np.all(np.abs(p) <= h, axis=1), spacing, name)
    if isinstance(geometry, coal.Sphere):
        r = float(geometry.radius)
        return _solid(np.full(3, -r), np.full(3, r), lambda p: np.sum(p * p, axis=1) <= r * r,
                      spacing, name)
    if isinstance(geometry, coal.Cylinder | coal.Capsule):
        shape_type = Cylinder if isinstance(geometry, coal.Cylinder) else Capsule
        shape = shape_type(radius=float(geometry.radius), length=2 * float(geometry.halfLength))
        return _from_shape(shape, spacing, name)
    if isinstance(geometry, coal.BVHModelBase | coal.ConvexBase):
        return _surface(*mesh_triangles(geometry), spacing, name)
    raise InvalidInputError(f"the point sweep has no sampler for {type(geometry).__name__}",
                            field=name)


def _from_shape(shape: Box | Sphere | Cylinder | Capsule | Mesh | PointCloud, spacing: float,
                name: str) -> Component:
    """A component for a scene obstacle (its points in the obstacle's own frame)."""
    if isinstance(shape, Mesh):
        return _surface(shape.vertices, shape.triangles, spacing, name)
    if isinstance(shape, PointCloud):
        res = shape.resolution
        cells = shape.occupied_cells()
        lookup = _CellSet(cells, res)
        centres = (cells + 0.5) * res
        # A cell wider than the spacing is filled with points, so its volume is swept.
        if res > spacing:
            _budget(len(cells) * max(1, math.ceil(res / spacing)) ** 3)
            offsets = _grid(np.zeros(3), np.full(3, res), spacing)
            centres = (cells[:, None, :] * res + offsets[None, :, :]).reshape(-1, 3)
        radius = float(np.max(np.linalg.norm(np.abs(centres) + res, axis=1)))
        return Component(name, centres, lookup.contains, radius)
    lo, hi = shape.local_bounds()
    return _solid(lo, hi, shape.contains, spacing, name)


class PointSweepChecker:
    """The point-sweep checker over the same geometry and pairs as a :class:`CollisionWorld`.

    Args:
        world: the collision world whose robot, obstacles and pairs are checked.
        spacing_m: distance between neighbouring sample points of a component (m).
        broad_phase: skip a pair when the two components' bounding spheres are apart. It never
            changes the answer, only the work; ``False`` runs the paper's literal sweep.
    """

    def __init__(self, world: CollisionWorld, *, spacing_m: float = 0.01,
                 broad_phase: bool = True):
        if not (math.isfinite(spacing_m) and 1e-3 <= spacing_m <= 0.1):
            raise InvalidInputError("must lie in [0.001, 0.1] m", field="spacing_m")
        if world.margin_m > 0.0:
            raise InvalidInputError("the point sweep checks contact only (margin 0)",
                                    field="margin_m")
        self.world = world
        self.spacing_m = spacing_m
        self.broad_phase = broad_phase
        gm = world.geometry_model
        n_robot = world.robot.collision_model.ngeoms
        # Every mesh's finest sampling is checked against the budget before any is sampled:
        # sampling the meshes that fit costs seconds, which a refusal should not.
        for i in range(n_robot):
            geometry = gm.geometryObjects[i].geometry
            if isinstance(geometry, coal.BVHModelBase | coal.ConvexBase):
                _surface_budget(*mesh_triangles(geometry), 0.5 * spacing_m)
        for ob in world.obstacles:
            if isinstance(ob, Mesh):
                _surface_budget(ob.vertices, ob.triangles, 0.5 * spacing_m)
            elif not isinstance(ob, PointCloud):
                _grid_counts(*ob.local_bounds(), spacing_m)
        components = [_from_coal(gm.geometryObjects[i].geometry, spacing_m,
                                 gm.geometryObjects[i].name) for i in range(n_robot)]
        components += [_from_shape(ob, spacing_m, gm.geometryObjects[n_robot + k].name)
                       for k, ob in enumerate(world.obstacles)]
        self.components = tuple(components)
        fixed = [i for i in range(n_robot) if gm.geometryObjects[i].parentJoint == 0]
        pairs = [(p.first, p.second) for p in gm.collisionPairs]
        pairs += [(i, o) for i in fixed for o in range(n_robot, gm.ngeoms)]
        # Steps 1-7 visit (i, h) with h > i: the earlier component gives the points.
        self.pairs = tuple(sorted((min(a, b), max(a, b)) for a, b in pairs))
        self._data = world.model.createData()
        self._gdata = pin.GeometryData(gm)

    @property
    def max_points(self) -> int:
        """|P|max: the largest number of points of one component."""
        return max(len(c.points) for c in self.components)

    def _placements(self, x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        w = self.world
        pin.updateGeometryPlacements(w.model, self._data, w.geometry_model, self._gdata,
                                     w.robot.to_q(x))
        return [(np.asarray(m.rotation), np.asarray(m.translation)) for m in self._gdata.oMg]

    def check(self, x: np.ndarray) -> tuple[bool, SweepStats]:
        """(collision found, statistics) at joint coordinates ``x``; stops at the first hit."""
        start = time.perf_counter()
        placements = self._placements(np.asarray(x, dtype=float))
        transformed = pairs = 0
        hit = False
        for i, h in self.pairs:
            ci, ch = self.components[i], self.components[h]
            Ri, ti = placements[i]
            Rh, th = placements[h]
            if self.broad_phase and (np.linalg.norm(ti - th) > ci.radius + ch.radius):
                continue
            pairs += 1
            # Step 4: p in k_h's frame = Rh^T (Ri p + ti - th) = (Rh^T Ri) p + Rh^T (ti - th).
            R = Rh.T @ Ri
            local = ci.points @ R.T + Rh.T @ (ti - th)
            transformed += len(local)
            if self.broad_phase:
                near = np.einsum("ij,ij->i", local, local) <= ch.radius**2
                local = local[near]
            # Step 5: membership.
            if len(local) and bool(np.any(ch.contains(local))):
                hit = True
                break
        stats = SweepStats(pairs=pairs, points_transformed=transformed,
                           multiplications=9 * transformed,
                           seconds=time.perf_counter() - start)
        return hit, stats

    def is_free(self, x: np.ndarray) -> bool:
        return not self.check(x)[0]
