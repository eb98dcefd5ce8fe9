"""Obstacle validation: every bad value is refused with the field named, before Coal sees it."""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.errors import InvalidInputError, ResourceLimitError
from core.model.scene import Box, Capsule, Cylinder, Mesh, PointCloud, Pose, Sphere

TET = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TRIS = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]]


def field_of(fn) -> str | None:
    with pytest.raises(InvalidInputError) as err:
        fn()
    return err.value.field


@pytest.mark.parametrize("make, field", [
    (lambda: Pose(position=[0, float("nan"), 0]), "position"),
    (lambda: Pose(position=[0, 0]), "position"),
    (lambda: Pose(position=[1e6, 0, 0]), "position"),
    (lambda: Pose(orientation=[0, 0, 0, 0]), "orientation"),
    (lambda: Pose(orientation=[0, 0, 0, 2]), "orientation"),
    (lambda: Pose(orientation=[0, 0, float("inf"), 1]), "orientation"),
    (lambda: Box(size=[0.1, -0.1, 0.1]), "size[1]"),
    (lambda: Box(size=[0.1, 0.0, 0.1]), "size[1]"),
    (lambda: Box(size=[0.1, float("nan"), 0.1]), "size"),
    (lambda: Sphere(radius=0.0), "radius"),
    (lambda: Sphere(radius=float("nan")), "radius"),
    (lambda: Cylinder(radius=0.1, length=-1.0), "length"),
    (lambda: Capsule(radius=-0.1, length=1.0), "radius"),
    (lambda: Mesh(vertices=TET, triangles=[[0, 1, 4]]), "triangles"),
    (lambda: Mesh(vertices=TET, triangles=[[0, 1, -1]]), "triangles"),
    (lambda: Mesh(vertices=TET, triangles=[[0, 1, 2.5]]), "triangles"),
    (lambda: Mesh(vertices=TET, triangles=[[0, 1, 1]]), "triangles"),
    (lambda: Mesh(vertices=[[0, 0, 0], [1, 0, 0], [2, 0, 0]], triangles=[[0, 1, 2]]),
     "triangles"),
    (lambda: Mesh(vertices=[[0, 0, float("nan")], [1, 0, 0], [0, 1, 0]], triangles=[[0, 1, 2]]),
     "vertices"),
    (lambda: Mesh(vertices=[[0, 0], [1, 0], [0, 1]], triangles=[[0, 1, 2]]), "vertices"),
    (lambda: PointCloud(points=[[0, 0, float("nan")]], resolution=0.01), "points"),
    (lambda: PointCloud(points=[[0, 0, 0]], resolution=0.0), "resolution"),
    (lambda: PointCloud(points=[[0, 0, 0]], resolution=1e-4), "resolution"),
    (lambda: PointCloud(points=np.zeros((0, 3)), resolution=0.01), "points"),
])
def test_bad_values_name_their_field(make, field: str) -> None:
    assert field_of(make) == field


def test_bad_mesh_never_reaches_coal(monkeypatch: pytest.MonkeyPatch) -> None:
    """Out-of-range indices crash Coal: the check happens in NumPy, before any BVH is built."""
    def forbidden(*args, **kwargs):
        raise AssertionError("Coal was called with an invalid mesh")

    monkeypatch.setattr(coal, "BVHModelOBBRSS", forbidden)
    with pytest.raises(InvalidInputError):
        Mesh(vertices=TET, triangles=[[0, 1, 1000]])


def test_size_limits() -> None:
    with pytest.raises(ResourceLimitError):
        PointCloud(points=np.zeros((200_001, 3)), resolution=0.01)
    with pytest.raises(ResourceLimitError):
        PointCloud(points=[[0, 0, 0], [90, 0, 0]], resolution=0.001)


def test_near_unit_quaternion_is_normalised_and_arrays_are_copied() -> None:
    q = np.array([0.0, 0.0, 0.0, 1.0005])
    pose = Pose(orientation=q)
    assert np.linalg.norm(pose.orientation) == pytest.approx(1.0, abs=1e-12)
    q[3] = 5.0  # the caller's array is not kept
    assert pose.orientation[3] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        pose.position[0] = 1.0  # read-only


def test_collision_geometries_have_the_stated_sizes() -> None:
    box = Box(size=[0.2, 0.4, 0.6]).collision_geometry()
    np.testing.assert_allclose(box.halfSide, [0.1, 0.2, 0.3])
    cyl = Cylinder(radius=0.1, length=0.5).collision_geometry()
    assert (cyl.radius, cyl.halfLength) == pytest.approx((0.1, 0.25))
    mesh = Mesh(vertices=TET, triangles=TRIS).collision_geometry()
    assert (mesh.num_vertices, mesh.num_tris) == (4, 4)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3))
def test_rotation_is_proper(v: list[float]) -> None:
    q = np.array(v) / np.linalg.norm(v)
    R = Pose(orientation=q).rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)


def test_rotation_is_made_once_and_cannot_be_changed() -> None:
    pose = Pose(orientation=[0.0, 0.0, math.sin(0.3), math.cos(0.3)])
    R = pose.rotation
    assert pose.rotation is R
    with pytest.raises(ValueError):
        R[0, 0] = 2.0
    np.testing.assert_allclose(R[:2, :2], [[math.cos(0.6), -math.sin(0.6)],
                                           [math.sin(0.6), math.cos(0.6)]], atol=1e-15)
