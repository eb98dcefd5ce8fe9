"""Spheres inside the robot's closed triangle meshes: a cheap, certain sign of collision, asked
before Coal's narrow phase.

Coal checks a triangle mesh as its surface: two meshes collide where some triangle of one
meets some triangle of the other. Where two non-convex meshes overlap deeply (an arm folded
onto itself, a link through a table), that answer is costly to find: their bounding volumes
overlap everywhere, their triangles meet only along the rim of the overlap, and a UR5 state
check that collides costs three to four times one that is free.

A closed mesh (every edge shared by exactly two triangles) bounds a solid: the points the
surface winds around (winding number not zero). A ball around such a point that reaches no
triangle lies in that solid. Where balls inside two geometries overlap, or a ball inside one
meets a solid obstacle, the two solids overlap, so either their surfaces cross (Coal's verdict
is a collision) or one lies wholly inside the other: Coal calls that free, and no real robot
can be there. A state is therefore colliding where such balls overlap, whatever Coal says,
and free only where they do not and Coal finds no contact. Motions lose nothing by it: two
solids apart at a free configuration can only come to overlap through a contact of their
surfaces, which the certified checks exclude as before.

The balls come from a grid over each mesh's box: the points inside (by winding number) keep
their distance to the surface as radius (less 1%), and the largest are taken greedily, each
one's centre outside those taken before, up to :data:`PER_MESH`. Meshes that are not closed
get none; other shapes (primitives, convex meshes) get none, since Coal decides those cheaply.
"""

from __future__ import annotations

import contextlib
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from core.collision._kernels import ray_crossings, winding_numbers
from core.collision.hulls import edge_keys, mesh_triangles, per_collision_model
from core.model.robot import Robot

__all__ = ["GRID", "PER_MESH", "closed_mesh", "inner_spheres", "nested_at_reference",
           "robot_inner_spheres"]

#: At most this many spheres inside one mesh.
PER_MESH = 8
#: Grid points per axis of a mesh's box where the spheres' centres are looked for.
GRID = 12
#: Spheres are kept down to this share of the mesh's largest one (smaller ones catch little).
SMALLEST_SHARE = 0.2
#: Each radius is the centre's distance to the surface times this, less :data:`SLACK_M`:
#: Coal's distance is exact far below either.
SHRINK = 0.99
SLACK_M = 1e-5
#: Grid points whose winding numbers are asked at a time: at most this many, and about
#: :data:`_BATCH_WORK` point-triangle pairs.
_BATCH = 64
_BATCH_WORK = 1 << 17
#: Grid points tested against the hull's facets at a time.
_HULL_ROWS = 64


def closed_mesh(triangles: np.ndarray) -> bool:
    """Is every edge of ``triangles`` ``(T, 3)`` (vertex indices) shared by exactly two of
    them? Then the surface bounds a solid."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if not len(t) or t.min() < 0:
        return False
    # Closed where the sorted edge keys come in equal pairs, each pair unlike the next.
    keys = np.sort(edge_keys(t, int(t.max()) + 1))
    if len(keys) % 2:
        return False
    return bool(np.all(keys[0::2] == keys[1::2]) and np.all(keys[2::2] != keys[1:-1:2]))


def inner_spheres(shape: Any, per_mesh: int = PER_MESH, grid: int = GRID
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """Up to ``per_mesh`` spheres (centres ``(k, 3)`` in the shape's frame, radii ``(k,)``)
    inside the solid that the closed triangle mesh ``shape`` bounds; None for other shapes,
    meshes that are not closed, and meshes with no room for a sphere."""
    if not isinstance(shape, coal.BVHModelBase) or not shape.num_tris:
        return None
    vertices, triangles = mesh_triangles(shape)
    if not closed_mesh(triangles):
        return None
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    axes = [np.linspace(lo[i], hi[i], grid + 2)[1:-1] for i in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    # Points outside the vertices' hull are outside the solid. (A few dozen points at a time:
    # against the thousands of facets of a fine mesh's hull, all the points at once made
    # arrays of a hundred megabytes, and the time went on memory.)
    with contextlib.suppress(QhullError, ValueError):
        planes = ConvexHull(vertices).equations
        normals, offsets = planes[:, :3].T, planes[:, 3]
        points = points[np.concatenate([
            np.all(points[k:k + _HULL_ROWS] @ normals + offsets < 0.0, axis=1)
            for k in range(0, len(points), _HULL_ROWS)])]
    here, point, turn = coal.Transform3s(), coal.Sphere(0.0), np.eye(3)
    request = coal.DistanceRequest()
    room = SHRINK * np.array([
        coal.distance(shape, here, point, coal.Transform3s(turn, p), request,
                      coal.DistanceResult()) for p in points]) - SLACK_M
    # Roomiest first; the winding numbers (the costly part, every triangle per point) are
    # asked a batch at a time, only until the spheres are found.
    order = [int(i) for i in np.argsort(-room, kind="stable") if room[i] > 0.0]
    vertices = np.ascontiguousarray(vertices, dtype=float)
    triangles = np.ascontiguousarray(triangles, dtype=np.int64)
    centres: list[np.ndarray] = []
    radii: list[float] = []

    def covered(i: int) -> bool:  # inside a sphere taken already
        return any(np.linalg.norm(points[i] - c) <= r
                   for c, r in zip(centres, radii, strict=True))

    # A batch holds about the same work whatever the mesh (a few points of a mesh of 50000
    # triangles, where each point's winding number takes a millisecond): points that a sphere
    # found in the batch covers were asked for nothing.
    size = max(1, min(_BATCH, _BATCH_WORK // len(triangles)))
    cursor = 0
    while cursor < len(order) and len(centres) < per_mesh:
        batch: list[int] = []
        while cursor < len(order) and len(batch) < size:
            if not covered(order[cursor]):
                batch.append(order[cursor])
            cursor += 1
        if not batch or (radii and room[batch[0]] < SMALLEST_SHARE * radii[0]):
            break
        # The rays' crossings first: a point whose ray crosses the surface as often inwards
        # as outwards, no edge near, is outside (the winding number would be zero), and the
        # solid-angle sum is made for the rest alone (hollow parts, such as the shells of an
        # SO-101, had 93% of their roomy points in the cavity).
        crossings, unsure = ray_crossings(points[batch], vertices, triangles)
        maybe = [i for i, k, u in zip(batch, crossings.tolist(), unsure.tolist(), strict=True)
                 if k or u]
        winding = dict(zip(maybe, winding_numbers(points[maybe], vertices, triangles).tolist(),
                           strict=True)) if maybe else {}
        for i, value in ((i, winding.get(i, 0.0)) for i in batch):
            turns = round(value)
            # Inside: the surface winds around the point a whole number of times, not zero.
            if turns == 0 or abs(value - turns) >= 1e-3:
                continue
            if covered(i):
                continue
            if radii and room[i] < SMALLEST_SHARE * radii[0]:
                break
            centres.append(points[i])
            radii.append(float(room[i]))
            if len(centres) == per_mesh:
                break
    if not centres:
        return None
    return np.array(centres), np.array(radii)


def robot_inner_spheres(robot: Robot) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per geometry of the robot's collision model that has them, :func:`inner_spheres`
    with the centres in the frame of the geometry's joint: only for the closed meshes of
    self pairs whose two geometries are closed meshes (a world asks the spheres only where
    such a pair is; where none is, none are made: their cost, up to a second for a mesh of
    20000 triangles, would buy nothing). Found once per collision model (the last few are
    kept)."""
    geom = robot.collision_model

    def make() -> dict[int, tuple[np.ndarray, np.ndarray]]:
        closed = {g for g, obj in enumerate(geom.geometryObjects)
                  if isinstance(obj.geometry, coal.BVHModelBase) and obj.geometry.num_tris
                  and closed_mesh(mesh_triangles(obj.geometry)[1])}
        wanted = {g for p in geom.collisionPairs for g in (p.first, p.second)
                  if p.first in closed and p.second in closed}
        out = {}
        for g, obj in enumerate(geom.geometryObjects):
            if g not in wanted:
                continue
            found = inner_spheres(obj.geometry)
            if found is None:
                continue
            centres, radii = found
            placement: pin.SE3 = obj.placement
            out[g] = (centres @ np.asarray(placement.rotation).T
                      + np.asarray(placement.translation), radii)
        return out

    return per_collision_model(geom, "inner spheres", make)


def nested_at_reference(robot: Robot) -> frozenset[tuple[int, int]]:
    """The robot's self pairs (geometry indices, as its collision model pairs them) whose
    spheres (:func:`robot_inner_spheres`) overlap at its reference posture. The reference is
    free of self-collision by Coal's test (the robot's build refuses it otherwise), so such a
    pair's solids lie one inside the other there: a robot file whose meshes nest by design
    (a housing modelled inside a link) would have every posture refused. Found once per
    collision model and reference (the last few are kept)."""
    geom = robot.collision_model
    spheres = robot_inner_spheres(robot)
    reference = np.array(robot.reference, dtype=float)

    def make() -> frozenset[tuple[int, int]]:
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.to_q(reference))
        placed = {}
        for g, (centres, radii) in spheres.items():
            joint = data.oMi[geom.geometryObjects[g].parentJoint]
            placed[g] = (centres @ np.asarray(joint.rotation).T
                         + np.asarray(joint.translation), radii)
        out = set()
        for pair in geom.collisionPairs:
            a, b = pair.first, pair.second
            if a in placed and b in placed:
                gap = (np.linalg.norm(placed[a][0][:, None] - placed[b][0][None], axis=2)
                       - placed[a][1][:, None] - placed[b][1][None])
                if np.any(gap < 0.0):
                    out.add((a, b))
        return frozenset(out)

    return per_collision_model(geom, f"nested at {reference.tobytes().hex()}", make)
