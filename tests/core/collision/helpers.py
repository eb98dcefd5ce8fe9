"""Shared by the collision world's tests: boxes on the planar arm's plane and the points of
every robot geometry at a configuration."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld
from core.collision.hulls import mesh_triangles
from core.model.scene import Box, Pose


def box_at(x: float, y: float, side: float = 0.1, name: str = "box") -> Box:
    return Box(name=name, pose=Pose(position=[x, y, 0.0]), size=[side, side, side])


#: Each geometry's own points, read once per collision model and geometry index: reading a
#: mesh from Coal costs more than the rest of a call, and the property tests ask for thousands
#: of postures. (Keyed by the model, kept alive here, not by the geometry: Pinocchio hands out
#: a new Python object for a geometry at every access.)
_LOCAL: dict[tuple[int, int], tuple[object, np.ndarray]] = {}


def _local_points(model: pin.GeometryModel, k: int) -> np.ndarray:
    kept = _LOCAL.get((id(model), k))
    if kept is None or kept[0] is not model:
        g = model.geometryObjects[k].geometry
        if isinstance(g, coal.BVHModelBase | coal.ConvexBase):
            local = mesh_triangles(g)[0]
        elif isinstance(g, coal.Sphere):  # its surface at the 26 grid directions
            grid = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1)
                             for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)], dtype=float)
            local = g.radius * grid / np.linalg.norm(grid, axis=1)[:, None]
        else:
            h = np.asarray(g.halfSide)
            local = np.array([[a, b, c] for a in (-h[0], h[0]) for b in (-h[1], h[1])
                              for c in (-h[2], h[2])])
        kept = _LOCAL[(id(model), k)] = (model, local)
    return kept[1]


def points_by_geometry(world: CollisionWorld, x: np.ndarray) -> tuple[list[np.ndarray],
                                                                         list[pin.SE3]]:
    """Per robot geometry at x: points of it in the world (mesh vertices, box corners, points
    on a sphere's surface; the Panda's other geometries are boxes), and its placement."""
    robot = world.robot
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, robot.to_q(x))
    points = []
    for k in range(robot.collision_model.ngeoms):
        local = _local_points(robot.collision_model, k)
        M = gdata.oMg[k]
        points.append(local @ np.asarray(M.rotation).T + np.asarray(M.translation))
    return points, [gdata.oMg[k].copy() for k in range(robot.collision_model.ngeoms)]


def geometry_points(world: CollisionWorld, x: np.ndarray) -> np.ndarray:
    """World positions of points of every robot geometry at x: mesh vertices, box corners."""
    return np.vstack(points_by_geometry(world, x)[0])
