"""The convex pieces of the robots' meshes and the self pairs proved to keep apart: the pieces
hold every triangle, the worlds built on them give the meshes' verdicts, and a dropped pair
never touches."""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

import core.collision.apart as apart
import core.collision.hulls as hulls
from bench.pose import fetch_robot
from core.collision import CollisionWorld
from core.collision.hulls import (
    hulls_loose,
    mesh_hull,
    mesh_parts,
    mesh_pieces,
    mesh_triangles,
    pieces_loose,
    robot_pieces,
)
from core.model.kinematics import Chain
from core.model.robot import Robot
from core.model.scene import Box, Cylinder, Pose
from robots.builtin import load_builtin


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
        vertices, triangles = mesh_triangles(shape)
        # Inside a piece: no facet's plane has the point outside (qhull's outward normals).
        planes = [ConvexHull(_points(p)).equations for p in pieces]
        inside = np.stack([np.all(e[:, :3] @ vertices.T + e[:, 3:] <= 1e-9, axis=0)
                           for e in planes])  # (pieces, vertices)
        held = np.any(np.all(inside[:, triangles], axis=2), axis=0)
        assert held.all(), f"{geom.geometryObjects[g].name}: {np.sum(~held)} triangles out"


def _plain_kmeans(points: np.ndarray, centres: np.ndarray, rounds: int) -> np.ndarray:
    """Lloyd's rounds as NumPy states them: every point against every centre, the nearest
    (the first of equals), then each centre its points' mean (kept where it has none)."""
    label = np.zeros(len(points), dtype=np.int64)
    for _ in range(rounds):
        label = np.argmin(((points[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
        centres = np.array([points[label == j].mean(axis=0) if np.any(label == j)
                            else centres[j] for j in range(len(centres))])
    return label


@pytest.mark.parametrize("name", ["ur5", "xarm7"])
def test_the_compiled_kmeans_labels_as_numpy_does(name: str) -> None:
    """The triangles' centroids of every mesh (and random clouds with ties and an empty
    group), from the farthest-point seeds and from random ones: the same labels."""
    from core.collision._kernels import kmeans_labels

    geom = load_builtin(name).collision_model
    rng = np.random.default_rng(5)
    clouds = [rng.integers(0, 4, size=(60, 3)).astype(float), rng.normal(size=(500, 3))]
    for obj in geom.geometryObjects:
        if isinstance(obj.geometry, coal.BVHModelBase) and obj.geometry.num_tris:
            vertices, triangles = mesh_triangles(obj.geometry)
            clouds.append(vertices[triangles].mean(axis=1))
    for cloud in clouds:
        for k in (2, 3):
            seeds = cloud[rng.choice(len(cloud), size=k, replace=False)]
            np.testing.assert_array_equal(kmeans_labels(cloud, seeds.copy(), hulls._ROUNDS),
                                          _plain_kmeans(cloud, seeds, hulls._ROUNDS))
    far = np.array([[100.0, 100.0, 100.0], [0.0, 0.0, 0.0]])  # the first centre gets none
    np.testing.assert_array_equal(kmeans_labels(clouds[1], far.copy(), 3),
                                  _plain_kmeans(clouds[1], far, 3))


def test_the_parts_split_the_triangles_as_the_pieces_do() -> None:
    """Each UR10 mesh's parts hold its triangles once each, every part's inside the piece of
    its index: a state check asks the parts of the two pieces that touched."""
    geom = load_builtin("ur10").collision_model
    checked = 0
    for g in range(geom.ngeoms):
        shape = geom.geometryObjects[g].geometry
        if not isinstance(shape, coal.BVHModelBase):
            continue
        pieces, parts = mesh_pieces(shape), mesh_parts(shape)
        assert pieces is not None and parts is not None and len(parts) == len(pieces)
        vertices, triangles = mesh_triangles(shape)
        own = [mesh_triangles(part)[1] for part in parts]
        assert sorted(map(tuple, np.concatenate(own).tolist())) == sorted(
            map(tuple, triangles.tolist()))
        for piece, tri in zip(pieces, own, strict=True):
            planes = ConvexHull(_points(piece)).equations
            corners = vertices[np.unique(tri)]
            assert np.all(planes[:, :3] @ corners.T + planes[:, 3:] <= 1e-9)
        checked += 1
    assert checked >= 5


def test_pieces_only_where_the_hulls_are_loose() -> None:
    """The UR arms' hulls overlap where their meshes do not (base and upper arm, forearm and
    second wrist), so their meshes get pieces; the xArm7's hulls are tight enough, and the
    Panda's links are convex already. The UR10's pieces rarely touch where its meshes keep
    apart, and its states are checked on them first; the UR5's base and upper arm pieces
    often do, and its states are checked on the meshes."""
    for name in ("ur5", "ur10"):
        assert hulls_loose(load_builtin(name))
        assert robot_pieces(load_builtin(name)) is not None
    for name in ("xarm7", "panda"):
        assert robot_pieces(load_builtin(name)) is None, name
        assert not pieces_loose(load_builtin(name))
    assert not pieces_loose(load_builtin("ur10"))
    assert pieces_loose(load_builtin("ur5"))
    assert CollisionWorld(load_builtin("ur10"))._pieces_first
    assert not CollisionWorld(load_builtin("ur5"))._pieces_first


def test_state_checks_on_the_pieces_give_the_meshes_verdicts() -> None:
    """A UR10 world asks the pieces first: at random configurations, free and colliding alike,
    its verdicts are those of the meshes checked pair by pair."""
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, _scene())
    assert world._pieces is not None and world._pieces_first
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


def test_pairs_left_out_of_a_check_are_put_back() -> None:
    """Where a pair's pieces touch but its meshes keep apart, the check leaves that pair out
    and asks the pieces again; afterwards every pair of the pieces is checked again (the
    next configuration's verdict is still the meshes'). (The pieces of the pairs mapped over
    a joint, :mod:`core.collision.revolved`, stay out: their own check follows.)"""
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, _scene())
    pieces = world._pieces
    assert pieces is not None
    gdata = world._distance_data
    mapped = sorted(n for k, _ in world._revolved for n in pieces.pairs[k])
    assert mapped
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    rng = np.random.default_rng(9)
    lower, upper = robot.limits_around(robot.reference)
    passed = 0
    for x in rng.uniform(lower, upper, size=(3000, robot.dof)):
        q = robot.to_q(x)
        touching = pin.computeCollisions(robot.model, world.data, world._pieces_broadphase,
                                         world._pieces_callback, q)
        free = world.is_free(x)
        assert [n for n, on in enumerate(gdata.activeCollisionPairs) if not on] == mapped
        pin.computeCollisions(robot.model, robot.model.createData(), gm, gd, q, False)
        assert free == (not any(r.isCollision() for r in gd.collisionResults))
        passed += touching and free  # the pieces touched, the meshes did not
    assert passed > 0


def test_the_pieces_keep_the_safety_margin() -> None:
    """With a safety margin the pieces carry it too: the verdicts of a UR10 world asking the
    pieces first are those of the same world asking the meshes only (without the maps of
    :mod:`core.collision.revolved`, which differ between the two)."""
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, _scene(), margin_m=0.03, revolved=False)
    pieces = world._pieces
    assert pieces is not None
    X = np.random.default_rng(3).uniform(*robot.limits_around(robot.reference),
                                         size=(300, robot.dof))
    assert world._pieces_first
    first = [world.is_free(x) for x in X]
    world._pieces_first = False
    meshes = [world.is_free(x) for x in X]
    assert first == meshes
    assert 10 < meshes.count(False) < 290


@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_pairs_proved_apart_never_touch(name: str) -> None:
    """The UR arms' flange geometry and second wrist are proved apart (their bounding spheres
    overlap); at random configurations their meshes never come within the proof's gap, and a
    world of the robot does not check them."""
    robot = load_builtin(name)
    geom = robot.collision_model
    names = {(geom.geometryObjects[i].name, geom.geometryObjects[k].name)
             for i, k in apart.apart_pairs(robot)}
    assert ("wrist_2_link_0", "ee_link_0") in names
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    index = {(p.first, p.second): n for n, p in enumerate(geom.collisionPairs)}
    rng = np.random.default_rng(4)
    lower, upper = robot.limits_around(robot.reference)
    for x in rng.uniform(lower, upper, size=(500, robot.dof)):
        pin.updateGeometryPlacements(robot.model, data, geom, gdata, robot.to_q(x))
        for pair in apart.apart_pairs(robot):
            assert pin.computeDistance(geom, gdata, index[pair]).min_distance > apart.MIN_GAP_M
    assert CollisionWorld(robot).n_pairs == len(geom.collisionPairs) - len(names)


def _robot(name: str) -> Robot:
    return fetch_robot() if name == "fetch" else load_builtin(name)


@pytest.mark.parametrize("name", ["ur10", "fetch"])
def test_a_pairs_distance_falls_no_faster_than_its_speed_bounds(name: str) -> None:
    """For every self pair that one or two joints move relative to each other (the Fetch's
    torso slides), from a random configuration c to one x nearby: where the pair's distance
    falls, it falls by at most ``sum_j min(own_j, other_j + d(c)) |x_j - c_j|``, the bound
    the proofs rest on (each joint's speed measured on either side of the pair)."""
    robot = _robot(name)
    geom = robot.collision_model
    chain = Chain.of(robot)
    assert chain is not None
    lower, upper = robot.limits_around(robot.reference)
    rng = np.random.default_rng(5)
    pieces: dict = {}
    checked = 0
    for p in geom.collisionPairs:
        speeds = apart._speeds(robot, p.first, p.second, chain.axes)
        if speeds is None:
            continue
        columns, own, other = speeds
        assert np.all(own > 0) and np.all(other > 0)
        model = apart._pair_model(geom, p.first, p.second, pieces)
        data, gdata = robot.model.createData(), pin.GeometryData(model)

        def distance(x: np.ndarray, model: pin.GeometryModel = model,
                     data: pin.Data = data, gdata: pin.GeometryData = gdata) -> float:
            pin.updateGeometryPlacements(robot.model, data, model, gdata, robot.to_q(x))
            return min(pin.computeDistance(model, gdata, n).min_distance
                       for n in range(len(model.collisionPairs)))

        for _ in range(40):
            c = rng.uniform(lower, upper)
            x = c.copy()
            x[columns] = np.clip(c[columns] + rng.uniform(-0.3, 0.3, len(columns)),
                                 lower[columns], upper[columns])
            d_c, d_x = distance(c), distance(x)
            if d_c <= 0.0:
                continue
            fall = float(np.minimum(own, other + d_c) @ np.abs(x[columns] - c[columns]))
            assert d_x >= d_c - fall - 1e-6
            checked += 1
    assert checked >= 60


@pytest.mark.parametrize(("name", "first", "second"),
                         [("ur10", "base_link_0", "upper_arm_link_0"),
                          ("ur5", "wrist_1_link_0", "wrist_3_link_0")])
def test_the_pair_our_ur_srdfs_disable_is_proved_apart(monkeypatch, name: str, first: str,
                                                       second: str) -> None:
    """The built-in UR arms' SRDFs (ours) each disable one pair beyond the adjacent links:
    the UR10's base and upper arm, the UR5's first and third wrists. The cover proves each
    apart through its joints' whole range, given the distances a load does not spend."""
    robot = load_builtin(name)
    geom = robot.collision_model
    names = [geom.geometryObjects[g].name for g in range(geom.ngeoms)]
    i, k = names.index(first), names.index(second)
    assert all({p.first, p.second} != {i, k} for p in geom.collisionPairs)
    chain = Chain.of(robot)
    assert chain is not None
    monkeypatch.setattr(apart, "MAX_EVALUATIONS", 10**6)
    lower, upper = robot.limits_around(robot.reference)
    assert apart._proved_apart(robot, i, k, lower, upper, [10**6], {}, chain.axes)


def test_the_ur5_checks_the_pairs_its_package_srdf_disabled() -> None:
    """example-robot-data's UR5 SRDF disables pairs that its meshes bring into contact
    within the limits; the built-in UR5 checks them: at random postures each of them is
    found touching, and the world's verdict there is a collision."""
    robot = load_builtin("ur5")
    world = CollisionWorld(robot)
    links = robot.geometry_links
    checked = {frozenset((links[a], links[b])) for a, b in robot.self_pairs}
    wanted = [frozenset(p) for p in (("forearm_link", "wrist_2_link"),
                                     ("forearm_link", "wrist_3_link"),
                                     ("base_link", "upper_arm_link"))]
    assert all(p in checked for p in wanted)
    rng = np.random.default_rng(0)
    lower, upper = robot.limits_around(robot.reference)
    seen: set[frozenset] = set()
    for x in rng.uniform(lower, upper, size=(600, robot.dof)):
        touching = {frozenset((c.first_link, c.second_link)) for c in world.colliding_pairs(x)}
        if touching & set(wanted):
            assert not world.is_free(x)
            seen |= touching & set(wanted)
    assert seen == set(wanted)


def test_a_pair_that_can_touch_is_kept() -> None:
    """The UR10's forearm and second wrist collide at some configurations: never dropped."""
    robot = load_builtin("ur10")
    geom = robot.collision_model
    k = next(n for n, p in enumerate(geom.collisionPairs)
             if {geom.geometryObjects[p.first].name, geom.geometryObjects[p.second].name}
             == {"forearm_link_0", "wrist_2_link_0"})
    pair = geom.collisionPairs[k]
    data, gdata = robot.model.createData(), pin.GeometryData(geom)
    rng = np.random.default_rng(0)
    lower, upper = robot.limits_around(robot.reference)
    touching = 0
    for x in rng.uniform(lower, upper, size=(600, robot.dof)):
        pin.updateGeometryPlacements(robot.model, data, geom, gdata, robot.to_q(x))
        touching += pin.computeCollision(geom, gdata, k)
    assert touching > 0
    assert (pair.first, pair.second) not in apart.apart_pairs(robot)


def test_narrower_limits_are_not_reused_for_wider_ones() -> None:
    """What was proved within narrower limits is not taken for a robot with wider ones."""
    robot = load_builtin("ur5")
    apart._proofs(robot.collision_model).clear()
    fresh = apart.apart_pairs(robot)
    apart._proofs(robot.collision_model).clear()
    narrow = dataclasses.replace(robot, lower=robot.reference - 0.05,
                                 upper=robot.reference + 0.05)
    proved_narrow = apart.apart_pairs(narrow)
    assert proved_narrow >= fresh  # a small box keeps more pairs apart
    assert len(proved_narrow) > len(fresh)
    assert apart.apart_pairs(robot) == fresh


def test_a_robot_s_proofs_stop_at_its_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past the robot's budget of distances every remaining pair is kept: with room for a
    few distances only, the UR5 proves none of the pairs it proves with the full budget."""
    robot = load_builtin("ur5")
    apart._proofs(robot.collision_model).clear()
    assert apart.apart_pairs(robot)
    apart._proofs(robot.collision_model).clear()
    monkeypatch.setattr(apart, "ROBOT_EVALUATIONS", 3)
    assert apart.apart_pairs(robot) == frozenset()
    apart._proofs(robot.collision_model).clear()


def test_a_nearly_flat_mesh_keeps_its_triangles() -> None:
    """A mesh a hundred millionth as thick as it is wide (Coal's qhull crashed the process on
    such points) gets neither a hull nor pieces: it is checked as it is."""
    rng = np.random.default_rng(0)
    points = rng.uniform(size=(40, 3)) * np.array([0.3, 0.2, 3e-9])
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(38, 40)
    for i in range(1, 39):
        mesh.addTriangle(points[0], points[i], points[i + 1])
    mesh.endModel()
    assert mesh.num_tris == 38
    assert mesh_pieces(mesh) is None
    assert mesh_hull(mesh) is None


def _cone(fan: int) -> coal.BVHModelOBBRSS:
    """A closed cone whose apex and base centre each have ``fan`` neighbours."""
    angles = np.linspace(0.0, 2 * np.pi, fan, endpoint=False)
    rim = np.stack([0.05 * np.cos(angles), 0.05 * np.sin(angles), np.zeros(fan)], axis=1)
    vertices = np.vstack([[0.0, 0.0, 0.1], [0.0, 0.0, 0.0], rim])
    triangles = np.array([[0, 2 + i, 2 + (i + 1) % fan] for i in range(fan)]
                         + [[1, 2 + (i + 1) % fan, 2 + i] for i in range(fan)])
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(triangles), len(vertices))
    mesh.addVertices(vertices)
    mesh.addTriangles(triangles)
    mesh.endModel()
    return mesh


def test_a_hull_coal_refuses_leaves_the_mesh_its_triangles() -> None:
    """Coal refuses a hull whose vertex has more than 255 neighbours (a RuntimeError, which
    failed the upload of a robot from example-robot-data): the mesh gets no hull and stays
    a mesh, and a finer cone still gets one."""
    assert mesh_hull(_cone(300)) is None
    assert mesh_hull(_cone(100)) is not None
    # For distances a box's hull stands in: it holds every vertex.
    box = hulls._distance_hull(_cone(300))
    assert box is not None and box.num_points == 8
    vertices, _ = mesh_triangles(_cone(300))
    facets = ConvexHull(_points(box)).equations
    assert np.all(vertices @ facets[:, :3].T + facets[:, 3] <= 1e-12)
    pieces, parts = mesh_pieces(_cone(300)), mesh_parts(_cone(300))
    assert (pieces is None) == (parts is None)


@pytest.mark.parametrize(("name", "margin"), [("xarm7", 0.01), ("ur5", 0.0)])
def test_checks_on_the_oriented_box_meshes_give_the_meshes_verdicts(name: str,
                                                                   margin: float) -> None:
    """State and margin checks run on copies of the robot's meshes bounded by oriented boxes
    alone: at random configurations their verdicts are those of the world's own meshes (the
    same triangles with their usual bounding volumes), margins included."""
    robot = load_builtin(name)
    world = CollisionWorld(robot, _scene(), margin_m=margin)
    assert world._check_model is not world.geometry_model
    assert any(isinstance(o.geometry, coal.BVHModelOBB)
               for o in world._check_model.geometryObjects)
    gm = world.geometry_model
    X = np.random.default_rng(4).uniform(*robot.limits_around(robot.reference),
                                         size=(300, robot.dof))
    for extra in (0.0, 0.005):
        gd = world._make_geometry_data()
        if extra:
            gd.setSecurityMargins(gm, world._margin_map(extra, extra * world._self_factor),
                                  True, True)
        verdicts = []
        for x in X:
            hit = pin.computeCollisions(robot.model, robot.model.createData(), gm, gd,
                                        robot.to_q(x), True)
            ours = world._free_with_margin(x, extra) if extra else world.is_free(x)
            assert ours == (not hit)
            verdicts.append(hit)
        assert 10 < sum(verdicts) < 290


def test_mesh_obstacles_are_checked_with_oriented_box_meshes_too() -> None:
    """Coal pairs no OBB mesh with an OBBRSS one: beside a robot checked on such meshes (and
    pieces, the UR10) a scene's mesh gets its own copy, with the same verdicts."""
    from core.model.scene import Mesh

    corners = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1)
                        for z in (-0.1, 0.1)])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    block = Mesh(name="block", pose=Pose(position=[0.5, 0.2, 0.4]), vertices=corners,
                 triangles=triangles)
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, [*_scene(), block], margin_m=0.01)
    assert isinstance(world._check_model.geometryObjects[-1].geometry, coal.BVHModelOBB)
    gm, gd = world.geometry_model, world._make_geometry_data()
    X = np.random.default_rng(6).uniform(*robot.limits_around(robot.reference),
                                         size=(300, robot.dof))
    hits = 0
    for x in X:
        hit = pin.computeCollisions(robot.model, robot.model.createData(), gm, gd,
                                    robot.to_q(x), True)
        assert world.is_free(x) == (not hit)
        hits += hit
    assert 10 < hits < 290
