"""Spheres that hold the robot's collision geometry, and the scene's obstacles as primitives:
a cheap, certain lower bound on clearance, computed compiled, in front of Coal.

Each robot geometry is cut into slabs across its longest axis and every slab's piece of the
geometry gets one sphere around it (a link of the Panda: four to six). A piece of a convex
shape is the convex polytope between two parallel planes, whose corners are the shape's corners
between them and the points where the shape's edges cross the planes: a sphere around those
holds the piece, so the spheres together hold the shape. Shapes other than convex ones stand
for the convex hull of their vertices (meshes) or their bounding box (the rest), which hold
them. The distance from a sphere's centre to an obstacle, less its radius, is then at most the
distance from anything inside it to that obstacle.

Obstacles keep their exact shape where the kernel knows it (box, sphere, cylinder, capsule);
meshes and point clouds are replaced by their bounding box in their own frame, which holds them.
:func:`core.collision._kernels.chain_clearance_bound` takes both.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import weakref
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from core.collision._kernels import enclosing_sphere
from core.collision.hulls import edge_keys
from core.model.scene import box_corners

__all__ = ["BOX", "CAPSULE", "CYLINDER", "SPHERE", "ObstaclePrimitives", "RobotSpheres",
           "obstacle_primitives", "robot_spheres", "solid_primitives", "spheres_around"]

#: Obstacle kinds as the compiled bound takes them.
BOX, SPHERE, CYLINDER, CAPSULE = 0, 1, 2, 3

#: At most this many slabs per geometry; each slab about as thick as the geometry is wide.
#: Twice as many, half as thick, changed nothing measurable: the MotionBenchMaker plans' Coal
#: checks fell by 0-7%, the time did not (1.015); where the bound fails, the robot is near.
MAX_SLABS = 6


def _enclosing(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A small sphere around ``points`` ``(n, 3)``: the box centre, then a few hundred steps
    towards the farthest point (Badoiu and Clarkson), radius to the farthest point
    (compiled: :func:`core.collision._kernels.enclosing_sphere`)."""
    centre, radius = enclosing_sphere(np.ascontiguousarray(points, dtype=float), 200)
    return centre, float(radius)


def spheres_around(points: np.ndarray, max_slabs: int = MAX_SLABS
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Spheres ``(k, 3)`` centres and ``(k,)`` radii that together hold the convex hull of
    ``points`` ``(n, 3)``: one per slab across the hull's longest (principal) axis."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    hull = None
    if len(points) >= 4:
        try:
            hull = ConvexHull(points)
        except QhullError:  # flat or degenerate: one sphere around every point holds it
            hull = None
    if hull is not None:
        # Only the hull's corners count (a sphere around them holds the hull), which keeps
        # a mesh of many vertices cheap.
        number = np.full(len(points), -1)
        number[hull.vertices] = np.arange(len(hull.vertices))
        points = points[hull.vertices]
        # The hull's edges, each once as (lower, higher) corner number, in order (a Python
        # set of them took half a second on a few meshes).
        keys = np.unique(edge_keys(number[hull.simplices], len(points)))
        edges = np.stack([keys // len(points), keys % len(points)], axis=1)
    centre, radius = _enclosing(points)
    if hull is None or max_slabs <= 1:
        return centre[None, :], np.array([radius])
    spread = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(spread.T @ spread)
    axis = vectors[:, -1]
    axis = axis * (1.0 if axis[int(np.argmax(np.abs(axis)))] > 0 else -1.0)  # one sign
    t = points @ axis
    widths = np.ptp(points @ vectors[:, :2], axis=0)
    length = float(np.ptp(t))
    slabs = int(min(max_slabs, max(1, math.ceil(length / max(float(widths.max()), 1e-9)))))
    if slabs == 1:
        return centre[None, :], np.array([radius])
    cuts = np.linspace(t.min(), t.max(), slabs + 1)
    centres, radii = [], []
    for lo, hi in itertools.pairwise(cuts):
        inside = points[(t >= lo) & (t <= hi)]
        crossings = []
        for plane in (lo, hi):
            ta, tb = t[edges[:, 0]], t[edges[:, 1]]
            crossing = (ta - plane) * (tb - plane) < 0.0
            f = (plane - ta[crossing]) / (tb[crossing] - ta[crossing])
            pa, pb = points[edges[crossing, 0]], points[edges[crossing, 1]]
            crossings.append(pa + f[:, None] * (pb - pa))
        piece = np.vstack([inside, *crossings])
        c, r = _enclosing(piece)
        centres.append(c)
        radii.append(r)
    return np.array(centres), np.array(radii)


def _swept(shape: coal.CollisionGeometry) -> float:
    """How far Coal inflates ``shape`` (its swept-sphere radius; meshes have none)."""
    get = getattr(shape, "getSweptSphereRadius", None)
    return float(get()) if get is not None else 0.0


def _shape_spheres(shape: coal.CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Spheres (in the shape's own frame) that hold ``shape``."""
    swept = _swept(shape)
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3)), np.array([float(shape.radius) + swept])
    if isinstance(shape, coal.ConvexBase):
        points = np.asarray(shape.points(), dtype=float)
    elif isinstance(shape, coal.BVHModelBase) and shape.num_vertices >= 4:
        points = np.asarray(shape.vertices(), dtype=float)
    else:
        shape.computeLocalAABB()
        box = shape.aabb_local
        points = box_corners(np.asarray(box.min_, dtype=float),
                             np.asarray(box.max_, dtype=float))
    centres, radii = spheres_around(points)
    return centres, radii + swept


@dataclass(frozen=True)
class RobotSpheres:
    """Per robot geometry (in the collision model's order) its spheres, placed in the frame
    of the geometry's joint: ``centres[first[g]:first[g + 1]]`` and the same ``radii``."""

    first: np.ndarray  # (G + 1,)
    centres: np.ndarray  # (S, 3)
    radii: np.ndarray  # (S,)


_ROBOT_SPHERES: weakref.WeakKeyDictionary[pin.GeometryModel, RobotSpheres] = \
    weakref.WeakKeyDictionary()


def robot_spheres(collision_model: pin.GeometryModel) -> RobotSpheres:
    """The spheres of a robot's collision model, computed once per model (a few milliseconds
    per geometry) and kept while the model lives."""
    try:
        return _ROBOT_SPHERES[collision_model]
    except (KeyError, TypeError):
        pass
    first, centres, radii = [0], [], []
    for obj in collision_model.geometryObjects:
        c, r = _shape_spheres(obj.geometry)
        centres.append(c @ np.asarray(obj.placement.rotation).T
                       + np.asarray(obj.placement.translation))
        radii.append(r)
        first.append(first[-1] + len(r))
    out = RobotSpheres(np.array(first, dtype=np.int64), np.vstack(centres).reshape(-1, 3),
                       np.concatenate(radii) if radii else np.zeros(0))
    with contextlib.suppress(TypeError):  # a model that cannot be referenced weakly is not kept
        _ROBOT_SPHERES[collision_model] = out
    return out


@dataclass(frozen=True)
class ObstaclePrimitives:
    """Obstacles as the compiled bound takes them: kind, world rotation ``(O, 3, 3)`` and
    position ``(O, 3)`` of the shape's own frame, sizes ``(O, 3)`` (box: half sides; sphere:
    radius; cylinder and capsule: radius, half length along local z), and a bounding sphere
    (centre ``(O, 3)``, radius ``(O,)``)."""

    kind: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    size: np.ndarray
    centre: np.ndarray
    radius: np.ndarray


def obstacle_primitives(objects: list[pin.GeometryObject]) -> ObstaclePrimitives:
    """The primitives of obstacles placed in the world (parent joint 0)."""
    n = len(objects)
    kind = np.zeros(n, dtype=np.int64)
    rotation = np.tile(np.eye(3), (n, 1, 1))
    position, size = np.zeros((n, 3)), np.zeros((n, 3))
    centre, radius = np.zeros((n, 3)), np.zeros(n)
    for k, obj in enumerate(objects):
        shape, placement = obj.geometry, obj.placement
        shape.computeLocalAABB()
        swept = _swept(shape)
        R, p = np.asarray(placement.rotation, dtype=float), np.asarray(placement.translation)
        centre[k] = placement.act(np.asarray(shape.aabb_center, dtype=float))
        radius[k] = float(shape.aabb_radius) + swept
        rotation[k], position[k] = R, p
        if isinstance(shape, coal.Box):
            kind[k], size[k] = BOX, np.asarray(shape.halfSide) + swept
        elif isinstance(shape, coal.Sphere):
            kind[k], size[k, 0] = SPHERE, float(shape.radius) + swept
        elif isinstance(shape, coal.Cylinder | coal.Capsule):
            kind[k] = CYLINDER if isinstance(shape, coal.Cylinder) else CAPSULE
            size[k, 0], size[k, 1] = float(shape.radius) + swept, float(shape.halfLength)
            if kind[k] == CYLINDER:  # a swept cylinder lies within a thicker, longer one
                size[k, 1] += swept
        else:  # the bounding box in the shape's frame holds it
            box = shape.aabb_local
            lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
            kind[k], size[k] = BOX, 0.5 * (hi - lo) + swept
            position[k] = p + R @ (0.5 * (lo + hi))
    return ObstaclePrimitives(kind, rotation, position, size, centre, radius)


def solid_primitives(objects: list[pin.GeometryObject]
                     ) -> tuple[ObstaclePrimitives, np.ndarray]:
    """The obstacles among ``objects`` (placed in the world) that are boxes, spheres,
    cylinders or capsules, each as its bare primitive, which lies inside the shape (Coal's
    swept-sphere radius only adds to it), and their indices in ``objects``. Meshes and point
    clouds are left out: no primitive is known to lie inside them. (For the spheres inside
    the robot, :mod:`core.collision.solids`: what meets such a primitive meets the shape.)"""
    kept = [k for k, obj in enumerate(objects)
            if isinstance(obj.geometry, coal.Box | coal.Sphere | coal.Cylinder | coal.Capsule)]
    n = len(kept)
    kind = np.zeros(n, dtype=np.int64)
    rotation = np.tile(np.eye(3), (n, 1, 1))
    position, size = np.zeros((n, 3)), np.zeros((n, 3))
    radius = np.zeros(n)
    for i, k in enumerate(kept):
        shape, placement = objects[k].geometry, objects[k].placement
        rotation[i] = np.asarray(placement.rotation, dtype=float)
        position[i] = np.asarray(placement.translation, dtype=float)
        if isinstance(shape, coal.Box):
            kind[i], size[i] = BOX, np.asarray(shape.halfSide, dtype=float)
            radius[i] = float(np.linalg.norm(size[i]))
        elif isinstance(shape, coal.Sphere):
            kind[i], size[i, 0] = SPHERE, float(shape.radius)
            radius[i] = size[i, 0]
        else:
            kind[i] = CYLINDER if isinstance(shape, coal.Cylinder) else CAPSULE
            size[i, 0], size[i, 1] = float(shape.radius), float(shape.halfLength)
            radius[i] = (math.hypot(size[i, 0], size[i, 1]) if kind[i] == CYLINDER
                         else size[i, 0] + size[i, 1])
    return (ObstaclePrimitives(kind, rotation, position, size, position.copy(), radius),
            np.array(kept, dtype=np.int64))
