"""Spheres inside the robot's closed meshes (core.collision.solids) and the state checks that
ask them before Coal: every sphere inside its mesh's solid, the compiled overlap test against
its plain statement, Coal's verdicts kept wherever the solids do not overlap, and a state
whose solids overlap refused even where Coal's surface test calls it free."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from bench.pose import fetch_robot
from core.collision import CollisionWorld
from core.collision._kernels import ray_crossings, winding_numbers
from core.collision.hulls import mesh_triangles
from core.collision.solids import (
    closed_mesh,
    inner_spheres,
    nested_at_reference,
    robot_inner_spheres,
)
from core.collision.spheres import BOX, CAPSULE, CYLINDER, SPHERE, solid_primitives
from core.model.robot import Robot
from core.model.scene import Box, Capsule, Cylinder, Mesh, Pose, Sphere
from robots.build import build_robot
from robots.builtin import load_builtin


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_builtin("ur5")


def _cube() -> tuple[np.ndarray, np.ndarray]:
    """A unit cube's corners and its twelve outward-facing triangles."""
    v = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    t = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                  [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])
    return v, t


def _plain_winding(points: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The winding numbers as the triangles' solid angles (Van Oosterom and Strackee) over
    4 pi, summed with numpy."""
    a, b, c = (v[t[:, i]][None, :, :] - points[:, None, :] for i in range(3))
    la, lb, lc = (np.linalg.norm(e, axis=2) for e in (a, b, c))
    det = np.einsum("ptj,ptj->pt", a, np.cross(b, c))
    dot = lambda e, f: np.einsum("ptj,ptj->pt", e, f)  # noqa: E731
    den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb
    return np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)


def test_winding_numbers_count_the_turns_of_a_closed_surface(ur5: Robot) -> None:
    """Inside a cube the surface winds once around a point (its sign the triangles'
    orientation), outside never; on a UR5 mesh the kernel gives the plain sum."""
    v, t = _cube()
    rng = np.random.default_rng(0)
    inside = rng.uniform(0.05, 0.95, size=(50, 3))
    outside = rng.uniform(1.05, 2.0, size=(50, 3)) * rng.choice([-1.0, 1.0], size=(50, 3))
    w_in = winding_numbers(inside, v, t)
    np.testing.assert_allclose(np.abs(w_in), 1.0, atol=1e-9)
    assert len(set(np.sign(w_in).tolist())) == 1
    np.testing.assert_allclose(winding_numbers(outside, v, t), 0.0, atol=1e-9)
    shape = ur5.collision_model.geometryObjects[2].geometry
    verts, tris = mesh_triangles(shape)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    points = rng.uniform(lo, hi, size=(40, 3))
    np.testing.assert_allclose(winding_numbers(points, np.ascontiguousarray(verts),
                                               np.ascontiguousarray(tris, dtype=np.int64)),
                               _plain_winding(points, verts, tris), atol=1e-9)


def test_ray_crossings_count_the_turns_where_trusted(ur5: Robot) -> None:
    """The +x ray's signed crossings are the winding number wherever the kernel trusts them:
    inside and outside a cube, and at random points in each of the UR5's closed meshes; a
    ray along a cube's face or through its edge is not trusted."""
    v, t = _cube()
    rng = np.random.default_rng(1)
    inside = rng.uniform(0.05, 0.95, size=(50, 3))
    outside = rng.uniform(-1.0, 2.0, size=(200, 3))
    outside = outside[np.any((outside < 0.0) | (outside > 1.0), axis=1)]
    for points in (inside, outside):
        count, unsure = ray_crossings(points, v, t)
        assert not np.any(unsure)
        np.testing.assert_array_equal(count, np.round(winding_numbers(points, v, t)))
    assert np.all(ray_crossings(inside, v, t)[0] != 0)
    grazing = np.array([[0.5, 1.0, 0.5], [-0.5, 0.0, 0.0], [0.5, 0.5, 0.0]])
    assert np.all(ray_crossings(grazing, v, t)[1])
    checked = 0
    for obj in ur5.collision_model.geometryObjects:
        if not isinstance(obj.geometry, coal.BVHModelBase):
            continue
        verts, tris = mesh_triangles(obj.geometry)
        if not closed_mesh(tris):
            continue
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        points = rng.uniform(lo, hi, size=(60, 3))
        count, unsure = ray_crossings(points, verts, tris)
        w = winding_numbers(points, verts, tris)
        np.testing.assert_allclose(w[~unsure], np.round(w[~unsure]), atol=1e-6)
        np.testing.assert_array_equal(count[~unsure], np.round(w[~unsure]))
        checked += int(np.count_nonzero(~unsure))
    assert checked > 300


def test_mesh_triangles_are_read_once_and_handed_out_as_copies(ur5: Robot) -> None:
    shape = ur5.collision_model.geometryObjects[2].geometry
    verts, tris = mesh_triangles(shape)
    assert len(tris) == shape.num_tris and len(verts) == shape.num_vertices
    first = shape.tri_indices(0)
    assert tris[0].tolist() == [first[0], first[1], first[2]]
    verts[:] = 0.0
    tris[:] = 0
    again_verts, again_tris = mesh_triangles(ur5.collision_model.geometryObjects[2].geometry)
    np.testing.assert_array_equal(again_verts, np.asarray(shape.vertices()))
    assert again_tris[0].tolist() == [first[0], first[1], first[2]]


def test_a_mesh_with_a_hole_is_not_closed() -> None:
    v, t = _cube()
    assert closed_mesh(t)
    assert not closed_mesh(t[:-1])
    assert not closed_mesh(np.zeros((0, 3), dtype=np.int64))
    assert not closed_mesh(np.vstack([t, t]))  # every edge shared by four
    assert closed_mesh(np.vstack([t, t + 8]))  # two cubes
    assert not closed_mesh(np.vstack([t, t[:1]]))  # one face twice: an odd count
    hollow = coal.BVHModelOBBRSS()
    hollow.beginModel(len(t) - 1, len(v))
    hollow.addVertices(v)
    hollow.addTriangles(t[:-1])
    hollow.endModel()
    assert inner_spheres(hollow) is None
    assert inner_spheres(coal.Box(1.0, 1.0, 1.0)) is None


def test_every_sphere_lies_inside_its_mesh(ur5: Robot) -> None:
    """Each sphere's centre is inside the solid (the surface winds around it) and no triangle
    comes nearer to it than its radius; the UR5's seven meshes are closed and all get some."""
    spheres = robot_inner_spheres(ur5)
    geom = ur5.collision_model
    meshes = [g for g in range(geom.ngeoms)
              if isinstance(geom.geometryObjects[g].geometry, coal.BVHModelBase)]
    assert sorted(spheres) == meshes
    for g in meshes:
        obj = geom.geometryObjects[g]
        found = inner_spheres(obj.geometry)
        assert found is not None
        centres, radii = found
        assert len(radii) >= 1 and np.all(radii > 0.0)
        # robot_inner_spheres gives the same spheres in the joint's frame.
        np.testing.assert_allclose(spheres[g][0], centres @ np.asarray(obj.placement.rotation).T
                                   + np.asarray(obj.placement.translation), atol=1e-12)
        verts, tris = mesh_triangles(obj.geometry)
        w = winding_numbers(centres, np.ascontiguousarray(verts),
                            np.ascontiguousarray(tris, dtype=np.int64))
        assert np.all(np.abs(w) > 0.5)
        for c, r in zip(centres, radii, strict=True):
            d = coal.distance(obj.geometry, coal.Transform3s(), coal.Sphere(0.0),
                              coal.Transform3s(np.eye(3), c), coal.DistanceRequest(),
                              coal.DistanceResult())
            assert d > r


def test_solid_primitives_keep_the_bare_primitives_only() -> None:
    objects = [pin.GeometryObject(n, 0, 0, pin.SE3(np.eye(3), np.array([1.0, 2.0, 3.0])), s)
               for n, s in (("box", coal.Box(0.2, 0.4, 0.6)), ("ball", coal.Sphere(0.1)),
                            ("mesh", coal.BVHModelOBBRSS()), ("rod", coal.Cylinder(0.1, 0.4)),
                            ("pill", coal.Capsule(0.05, 0.3)))]
    solid, kept = solid_primitives(objects)
    assert kept.tolist() == [0, 1, 3, 4]
    assert solid.kind.tolist() == [BOX, SPHERE, CYLINDER, CAPSULE]
    np.testing.assert_allclose(solid.size[0], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(solid.size[2, :2], [0.1, 0.2])
    np.testing.assert_allclose(solid.position, [[1.0, 2.0, 3.0]] * 4)


def _scene() -> list:
    """Solid obstacles of every kind where a UR5 reaches, and a mesh, which the solids
    leave out."""
    turn = [0.0, 0.0, np.sin(0.3), np.cos(0.3)]
    return [Box(name="table", pose=Pose(position=[0.6, 0.0, 0.2], orientation=turn),
                size=[0.5, 0.8, 0.05]),
            Cylinder(name="post", pose=Pose(position=[0.0, 0.45, 0.4]), radius=0.05,
                     length=0.8),
            Sphere(name="ball", pose=Pose(position=[-0.35, -0.2, 0.5]), radius=0.12),
            Capsule(name="pipe", pose=Pose(position=[0.0, -0.4, 0.6]), radius=0.04,
                    length=0.5),
            Mesh(name="wedge", pose=Pose(position=[-0.4, 0.3, 0.2]),
                 vertices=[[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]],
                 triangles=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])]


def _plain_meet(world: CollisionWorld, x: np.ndarray) -> bool:
    """The solids' overlap at ``x`` stated plainly: Pinocchio's placements, and Coal's
    distance from each sphere to the obstacle it is paired with."""
    robot = world.robot
    spheres = robot_inner_spheres(robot)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_q(x))
    geom = world.geometry_model

    def placed(g: int) -> tuple[np.ndarray, np.ndarray]:
        m = data.oMi[geom.geometryObjects[g].parentJoint]
        c, r = spheres[g]
        return c @ np.asarray(m.rotation).T + np.asarray(m.translation), r

    assert world.layout.solid_pairs is not None
    for k in world.layout.solid_pairs.tolist():
        pair = geom.collisionPairs[k]
        ca, ra = placed(pair.first)
        if pair.second in spheres:
            cb, rb = placed(pair.second)
            gap = np.linalg.norm(ca[:, None] - cb[None], axis=2) - ra[:, None] - rb[None]
            if np.any(gap < 0.0):
                return True
            continue
        other = geom.geometryObjects[pair.second]
        place = coal.Transform3s(other.placement.rotation, other.placement.translation)
        for c, r in zip(ca, ra, strict=True):
            d = coal.distance(coal.Sphere(r), coal.Transform3s(np.eye(3), c), other.geometry,
                              place, coal.DistanceRequest(), coal.DistanceResult())
            if d < world.margin_m:
                return True
    return False


@pytest.mark.parametrize("margin", [0.0, 0.03])
def test_the_overlap_test_is_its_plain_statement_and_keeps_coals_verdicts(
        ur5: Robot, margin: float) -> None:
    """At random configurations among obstacles of every kind: the compiled test says what the
    plain one says; where it finds an overlap, Coal finds a contact too (no solid lies inside
    another here), so the verdicts with and without the solids are the same."""
    obstacles = _scene()
    world = CollisionWorld(ur5, obstacles, margin_m=margin)
    plain = CollisionWorld(ur5, obstacles, margin_m=margin, solids=False)
    assert world.layout.solid_pairs is not None and plain.layout.solid_pairs is None
    n_self = world._n_self
    numbers = world.layout.solid_pairs.tolist()
    assert any(k >= n_self for k in numbers)
    # The mesh obstacle (the last) is in no pair the solids hold.
    wedge = world.geometry_model.ngeoms - 1
    assert all(world.geometry_model.collisionPairs[k].second != wedge for k in numbers)
    rng = np.random.default_rng(4)
    lower, upper = ur5.limits_around(ur5.reference)
    met = 0
    for x in rng.uniform(lower, upper, size=(300, ur5.dof)):
        meet = world._solids_meet(x)
        assert meet == _plain_meet(world, x)
        free = plain.is_free(x)
        assert world.is_free(x) == free
        if meet:
            met += 1
            assert not free
    assert 20 <= met <= 250, met


def test_a_solid_inside_a_link_collides_though_coal_calls_it_free(ur5: Robot) -> None:
    """A small box wholly inside the UR5's upper arm touches none of its triangles: Coal's
    surface test calls the posture free, the solids refuse it and name the pair, in every
    state query (one at a time, in batches, after a single joint's motion)."""
    g = next(i for i, o in enumerate(ur5.collision_model.geometryObjects)
             if o.name.startswith("upper_arm"))
    centres, radii = robot_inner_spheres(ur5)[g]
    data = ur5.model.createData()
    x = ur5.reference.copy()
    pin.forwardKinematics(ur5.model, data, ur5.to_q(x))
    joint = data.oMi[ur5.collision_model.geometryObjects[g].parentJoint]
    i = int(np.argmax(radii))
    at = joint.act(centres[i])
    side = float(radii[i])  # its half diagonal well inside the sphere
    box = Box(name="inside", pose=Pose(position=at.tolist()), size=[side, side, side])
    coal_only = CollisionWorld(ur5, [box], solids=False)
    world = CollisionWorld(ur5, [box])
    assert coal_only.is_free(x)
    assert not world.is_free(x)
    assert not world.is_free_moved(x, 0)
    pairs = world.colliding_pairs(x)
    assert [(p.first, p.second) for p in pairs] == [
        (ur5.collision_model.geometryObjects[g].name, "inside")]
    assert coal_only.colliding_pairs(x) == []
    batch = np.array([x, x])
    assert not world.are_free(batch).any()
    threaded = CollisionWorld(ur5, [box], n_threads=2)
    assert not threaded.are_free(batch).any()
    assert CollisionWorld(ur5, [box], n_threads=2, solids=False).are_free(batch).all()


def test_robots_without_closed_meshes_have_no_solids() -> None:
    """The Panda's meshes are convex shapes: Coal decides them cheaply, and no solids are
    made."""
    panda = load_builtin("panda")
    assert robot_inner_spheres(panda) == {}
    assert CollisionWorld(panda, []).layout.solid_arrays is None


def test_closed_meshes_get_spheres_only_where_a_self_pair_has_two() -> None:
    """The Fetch's base and torso meshes are closed, but no self pair holds two closed
    meshes: none get spheres, and its worlds ask no solids (the UR5's seven closed meshes
    pair with each other and all get theirs, above)."""
    fetch = fetch_robot()
    geom = fetch.collision_model
    closed = [g for g, o in enumerate(geom.geometryObjects)
              if isinstance(o.geometry, coal.BVHModelBase)
              and closed_mesh(mesh_triangles(o.geometry)[1])]
    assert len(closed) >= 2
    assert all(inner_spheres(geom.geometryObjects[g].geometry) is not None for g in closed)
    assert robot_inner_spheres(fetch) == {}
    assert CollisionWorld(fetch, []).layout.solid_arrays is None


def test_motions_are_certified_alike_with_and_without_the_solids(ur5: Robot) -> None:
    """Random motions from free configurations: the same verdict either way (a motion's
    checks between free configurations are Coal's alone)."""
    obstacles = _scene()[:2]
    world = CollisionWorld(ur5, obstacles)
    plain = CollisionWorld(ur5, obstacles, solids=False)
    rng = np.random.default_rng(8)
    lower, upper = ur5.limits_around(ur5.reference)
    starts = [x for x in rng.uniform(lower, upper, size=(80, ur5.dof)) if plain.is_free(x)]
    verdicts = []
    for a in starts[:30]:
        b = np.clip(a + rng.normal(0.0, 0.4, size=ur5.dof), lower, upper)
        verdict = plain.path_is_free(np.array([a, b]), resolution_m=0.01)
        assert world.path_is_free(np.array([a, b]), resolution_m=0.01) == verdict
        verdicts.append(verdict)
    assert any(verdicts) and not all(verdicts)


def test_meshes_nested_at_the_reference_are_left_to_coal() -> None:
    """A robot file whose third link's mesh (the UR5's first wrist, scaled down) sits inside
    its first link's (the UR5's upper arm) at the reference posture, which Coal calls free
    (no triangles meet): the pair is nested by design, the solids leave it out, and the
    reference stays free; a link between them keeps the pair from being adjacent."""
    import example_robot_data

    meshes = Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf")) \
        / "ur_description" / "meshes" / "ur5" / "collision"
    upper, wrist = "upperarm.stl", "wrist1.stl"

    def urdf(at: np.ndarray) -> str:
        def link(name: str, geometry: str, xyz: str = "0 0 0") -> str:
            return (f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" '
                    'ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision>'
                    f'<origin xyz="{xyz}"/><geometry>{geometry}</geometry></collision></link>')

        def joint(name: str, parent: str, child: str, xyz: str) -> str:
            return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
                    f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="0 1 0"/>'
                    '<limit lower="-1" upper="1" effort="100" velocity="1"/></joint>')

        return ('<robot name="nest"><link name="base"/>'
                + link("one", f'<mesh filename="{upper}"/>')
                + link("two", '<box size="0.01 0.01 0.01"/>', "0 0 1.5")
                + link("three", f'<mesh filename="{wrist}" scale="0.2 0.2 0.2"/>')
                + joint("j1", "base", "one", "0 0 0")
                + joint("j2", "one", "two", " ".join(f"{v:.6f}" for v in at))
                + joint("j3", "two", "three", "0 0 0") + "</robot>")

    def build(at: np.ndarray) -> Robot:
        return build_robot(urdf(at), name="nest", ee_frame="three",
                           mesh_resolver=lambda n: str(meshes / n))

    first = build(np.array([0.0, 0.0, 1.0]))  # the wrist far out of the arm
    names = [o.name for o in first.collision_model.geometryObjects]
    one = next(i for i, n in enumerate(names) if n.startswith("one"))
    three = next(i for i, n in enumerate(names) if n.startswith("three"))
    centres, radii = robot_inner_spheres(first)[one]
    assert nested_at_reference(first) == frozenset()
    # The wrist moved to the arm's roomiest sphere: inside it, at the reference.
    robot = build(centres[int(np.argmax(radii))])
    assert set(robot_inner_spheres(robot)) == {one, three}
    assert nested_at_reference(robot) == {(min(one, three), max(one, three))}
    world = CollisionWorld(robot, [])
    assert world.layout.solid_arrays is None
    assert world.is_free(robot.reference)
