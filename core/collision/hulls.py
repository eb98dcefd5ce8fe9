"""Convex hulls of the robot's triangle meshes, for distances that bound the meshes' own from
below.

A triangle mesh's convex hull holds the mesh, so a pair's distance with the hull in the mesh's
place is never more than the mesh's: wherever it certifies a stretch of motion (the cover of
:mod:`core.collision.cover`), the mesh's distance would have certified at least as much. Coal
measures a distance to a mesh triangle by triangle (0.2-2.3 ms for a UR10 or xArm7 link
against a box, measured) and to a convex shape by GJK on its support points (6-7 us): with the
hulls the cover may ask for distances on those robots too, where it had to make margin checks
(xArm7) or paid for slow distances (UR). The verdicts stay the meshes': a stretch a hull's
distance cannot certify is covered finer, down to plain checks of the meshes.
"""

from __future__ import annotations

from typing import Any

import coal
import numpy as np
import pinocchio as pin

__all__ = ["distance_model"]


def _solid_hull(shape: Any) -> Any | None:
    """The convex hull of a triangle mesh as a Coal convex shape, its bounding box computed;
    None for other shapes and for meshes with no volume (flat or thinner, on which Coal's qhull
    fails)."""
    if not isinstance(shape, coal.BVHModelBase):
        return None
    vertices = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    if len(vertices) < 4:
        return None
    singular = np.linalg.svd(vertices - vertices.mean(axis=0), compute_uv=False)
    if singular[2] <= 1e-9 * max(singular[0], 1e-300):
        return None
    shape.buildConvexHull(True, "Qt")
    convex = shape.convex
    convex.computeLocalAABB()
    return convex


def distance_model(geom: pin.GeometryModel, n_robot: int) -> pin.GeometryModel:
    """``geom`` itself, or where some of its first ``n_robot`` geometries (the robot's) are
    triangle meshes, a copy (the same objects and pairs) with those as their hulls."""
    hulls = {g: h for g in range(n_robot)
             if (h := _solid_hull(geom.geometryObjects[g].geometry)) is not None}
    if not hulls:
        return geom
    copy = geom.copy()
    for g, hull in hulls.items():
        copy.geometryObjects[g].geometry = hull
    return copy
