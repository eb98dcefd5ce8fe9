"""The convex pieces of the robots' meshes: they hold every triangle, and the worlds built on
them give the meshes' verdicts."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from core.collision import CollisionWorld
from core.collision.hulls import hulls_loose, mesh_pieces, robot_pieces
from core.model.scene import Box, Cylinder, Pose
from robots.builtin import load_builtin


def _triangles(shape) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    triangles = np.array([[t[0], t[1], t[2]] for t in
                          (shape.tri_indices(i) for i in range(shape.num_tris))])
    return vertices, triangles


def _points(convex) -> np.ndarray:
    return np.asarray(convex.points(), dtype=float).reshape(-1, 3)


def _scene() -> list:
    return [Box(name="table", pose=Pose(position=[0.6, 0.0, 0.2]), size=[0.5, 0.8, 0.04]),
            Cylinder(name="post", pose=Pose(position=[0.0, 0.6, 0.5]), radius=0.05,
                     length=1.0)]


@pytest.mark.parametrize("name", ["ur10", "xarm7"])
def test_every_triangle_lies_in_one_piece(name: str) -> None:
    """The pieces hold the mesh: each triangle's three corners inside one piece (so the
    whole triangle is), for every mesh of the robot."""
    geom = load_builtin(name).collision_model
    meshes = [g for g in range(geom.ngeoms)
              if isinstance(geom.geometryObjects[g].geometry, coal.BVHModelBase)]
    assert meshes
    for g in meshes:
        shape = geom.geometryObjects[g].geometry
        pieces = mesh_pieces(shape)
        assert pieces is not None and 1 < len(pieces) <= 3
        vertices, triangles = _triangles(shape)
        # Inside a piece: no facet's plane has the point outside (qhull's outward normals).
        planes = [ConvexHull(_points(p)).equations for p in pieces]
        inside = np.stack([np.all(e[:, :3] @ vertices.T + e[:, 3:] <= 1e-9, axis=0)
                           for e in planes])  # (pieces, vertices)
        held = np.any(np.all(inside[:, triangles], axis=2), axis=0)
        assert held.all(), f"{geom.geometryObjects[g].name}: {np.sum(~held)} triangles out"


def test_pieces_only_where_the_hulls_are_loose() -> None:
    """The UR10's hulls overlap where its meshes do not (base and upper arm, forearm and
    second wrist), so its meshes get pieces; the UR5's and xArm7's hulls are tight enough,
    and the Panda's links are convex already."""
    assert hulls_loose(load_builtin("ur10"))
    assert robot_pieces(load_builtin("ur10")) is not None
    for name in ("ur5", "xarm7", "panda"):
        assert robot_pieces(load_builtin(name)) is None, name


def test_state_checks_on_the_pieces_give_the_meshes_verdicts() -> None:
    """A UR10 world asks the pieces first: at random configurations, free and colliding alike,
    its verdicts are those of the meshes checked pair by pair."""
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, _scene())
    assert world._pieces is not None
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    rng = np.random.default_rng(2)
    lower, upper = robot.limits_around(robot.reference)
    verdicts = []
    for x in rng.uniform(lower, upper, size=(300, robot.dof)):
        pin.computeCollisions(robot.model, robot.model.createData(), gm, gd, robot.to_q(x),
                              False)
        hit = any(r.isCollision() for r in gd.collisionResults)
        assert world.is_free(x) == (not hit)
        verdicts.append(hit)
    assert 10 < sum(verdicts) < 290
