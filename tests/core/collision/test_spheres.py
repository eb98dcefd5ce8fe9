"""Spheres around the robot's geometry and the clearance bound built on them: every point of
the geometry inside its spheres, the bound never above Coal's distances, the same verdicts with
and without it."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from core.collision import CollisionWorld
from core.collision._kernels import (
    chain_clearance_bounds,
    chain_close_pairs,
    enclosing_sphere,
    pack_clearance,
)
from core.collision.spheres import BOX, CAPSULE, CYLINDER, SPHERE, robot_spheres, spheres_around
from core.errors import InvalidInputError
from core.model._kernels import sample_chain
from core.model.robot import Robot
from core.model.scene import Box, Capsule, Cylinder, Mesh, PointCloud, Pose, Sphere
from robots.builtin import load_builtin


def _inside_hull(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points of the convex hull of ``points``: random convex combinations, weighted
    towards single vertices and edges so the hull's boundary is sampled too."""
    w = rng.dirichlet(np.full(len(points), 0.05), size=n)
    return w @ points


def _held(centres: np.ndarray, radii: np.ndarray, P: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(P[:, None, :] - centres[None, :, :], axis=2) - radii[None, :]
    return np.min(d, axis=1) <= 1e-12


def test_slab_spheres_hold_an_elongated_hull() -> None:
    """A rod of random points: several spheres, together holding every point of its hull,
    each far smaller than one sphere around the whole."""
    rng = np.random.default_rng(3)
    points = rng.uniform(-1.0, 1.0, size=(60, 3)) * np.array([0.4, 0.05, 0.08])
    centres, radii = spheres_around(points)
    assert len(radii) >= 4
    one = spheres_around(points, max_slabs=1)[1][0]
    assert np.max(radii) < 0.5 * one
    assert np.all(_held(centres, radii, _inside_hull(points, 4000, rng)))
    assert np.all(_held(centres, radii, points))


def test_the_compiled_enclosing_sphere_is_the_plain_statement_bit_for_bit() -> None:
    """Badoiu and Clarkson's steps in NumPy (box centre, 199 steps to the farthest point,
    the radius to the farthest at the end) and the kernel give the same sphere to the bit,
    ties included (a cube's corners); every point lies inside it."""
    rng = np.random.default_rng(7)
    sets = [rng.normal(size=(n, 3)) * rng.uniform(0.01, 2.0, 3) for n in (1, 2, 5, 40, 700)]
    sets.append(np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]))
    for points in sets:
        c = 0.5 * (points.min(axis=0) + points.max(axis=0))
        for i in range(1, 200):
            far = points[int(np.argmax(np.sum((points - c) ** 2, axis=1)))]
            c = c + (far - c) / (i + 1)
        radius = float(np.sqrt(np.max(np.sum((points - c) ** 2, axis=1))))
        centre, r = enclosing_sphere(points, 200)
        assert centre.tolist() == c.tolist() and r == radius
        assert np.all(np.linalg.norm(points - centre, axis=1) <= r)


def test_only_the_hull_counts_and_flat_sets_get_one_sphere() -> None:
    """Points inside the hull change no sphere (only its corners count); a flat set, which
    has no hull, gets one sphere around all of it."""
    rng = np.random.default_rng(5)
    corners = rng.uniform(-1.0, 1.0, size=(40, 3)) * np.array([0.4, 0.05, 0.08])
    inner = _inside_hull(corners, 3000, rng) * 0.9
    a, b = spheres_around(corners), spheres_around(np.vstack([inner, corners]))
    np.testing.assert_allclose(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1])
    flat = np.column_stack([rng.uniform(-0.3, 0.3, size=(50, 2)), np.zeros(50)])
    centres, radii = spheres_around(flat)
    assert len(radii) == 1 and np.all(_held(centres, radii, flat))


def test_the_pandas_spheres_hold_its_geometry(panda: Robot) -> None:
    """Per collision geometry, in its joint's frame: hull vertices and points inside (boxes:
    their corners), all within that geometry's own spheres."""
    spheres = robot_spheres(panda.collision_model)
    rng = np.random.default_rng(0)
    for g, obj in enumerate(panda.collision_model.geometryObjects):
        shape = obj.geometry
        if isinstance(shape, coal.ConvexBase):
            local = np.asarray(shape.points(), dtype=float)
        else:
            h = np.asarray(shape.halfSide)
            local = np.array([[a, b, c] for a in (-h[0], h[0]) for b in (-h[1], h[1])
                              for c in (-h[2], h[2])])
        P = np.vstack([local, _inside_hull(local, 2000, rng)])
        P = P @ np.asarray(obj.placement.rotation).T + np.asarray(obj.placement.translation)
        c = spheres.centres[spheres.first[g]:spheres.first[g + 1]]
        r = spheres.radii[spheres.first[g]:spheres.first[g + 1]]
        assert np.all(_held(c, r, P)), obj.name


@pytest.mark.parametrize("kind", ["box", "sphere", "cylinder", "capsule"])
def test_primitive_distances_match_coals(kind: str) -> None:
    """One point-sized sphere on a one-joint arm against each primitive: the bound is Coal's
    distance outside the primitive, and not positive inside it."""
    rng = np.random.default_rng(7)
    shapes = {"box": (BOX, coal.Box(0.4, 0.2, 0.6), [0.2, 0.1, 0.3]),
              "sphere": (SPHERE, coal.Sphere(0.25), [0.25, 0.0, 0.0]),
              "cylinder": (CYLINDER, coal.Cylinder(0.2, 0.5), [0.2, 0.25, 0.0]),
              "capsule": (CAPSULE, coal.Capsule(0.15, 0.4), [0.15, 0.2, 0.0])}
    code, shape, size = shapes[kind]
    q = pin.Quaternion(*rng.normal(size=4)).normalized()
    R, p = q.toRotationMatrix(), np.array([0.3, -0.2, 0.1])
    # The chain: one joint at the origin turning about z (the warm-ups' chain).
    chain = sample_chain()
    point = coal.Sphere(1e-9)
    for _ in range(60):
        c = p + rng.uniform(-0.8, 0.8, size=3)
        ints, floats = pack_clearance(
            chain, np.array([1], dtype=np.int64), c[None, :], np.zeros(1),
            np.array([0, 1], dtype=np.int64), c[None, :], np.zeros(1),
            np.array([0], dtype=np.int64), np.array([code], dtype=np.int64), R[None], p[None],
            np.array([size], dtype=float), p[None], np.array([2.0]),
            np.zeros((0, 2), dtype=np.int64))
        bound = chain_clearance_bounds(np.zeros((1, 1)), np.array([math.inf]), -math.inf,
                                       ints, floats, 0.0, np.ones(0))[0]
        result = coal.DistanceResult()
        exact = coal.distance(point, coal.Transform3s(np.eye(3), c), shape,
                              coal.Transform3s(R, p), coal.DistanceRequest(), result)
        if exact > 1e-6:
            assert bound == pytest.approx(exact, abs=1e-6)
        else:
            assert bound <= 1e-6


def _sphere_mesh(n: int) -> dict:
    """A closed triangle mesh of a 5 cm ball, about 2 n^2 triangles."""
    theta = np.linspace(0.0, math.pi, n + 1)[1:-1]
    phi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = [[0.05 * math.sin(t) * math.cos(p), 0.05 * math.sin(t) * math.sin(p),
             0.05 * math.cos(t)] for t in theta for p in phi]
    vertices = [[0.0, 0.0, 0.05], *ring, [0.0, 0.0, -0.05]]
    top, bottom = 0, len(vertices) - 1

    def at(i: int, j: int) -> int:
        return 1 + i * n + j % n

    triangles = [[top, at(0, j), at(0, j + 1)] for j in range(n)]
    for i in range(len(theta) - 1):
        for j in range(n):
            triangles += [[at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                          [at(i, j), at(i + 1, j + 1), at(i, j + 1)]]
    triangles += [[bottom, at(len(theta) - 1, j + 1), at(len(theta) - 1, j)] for j in range(n)]
    return {"vertices": vertices, "triangles": triangles}


def _scene() -> list:
    """Obstacles of every kind around the Panda's usual workspace."""
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return [
        Box(name="table", pose=Pose(position=[0.5, 0.0, -0.05]), size=[0.8, 1.2, 0.1]),
        Sphere(name="ball", pose=Pose(position=[0.45, 0.3, 0.35]), radius=0.08),
        Cylinder(name="can", pose=Pose(position=[0.55, -0.25, 0.15],
                                       orientation=[0.3, 0.0, 0.0, 0.954]),
                 radius=0.05, length=0.3),
        Capsule(name="bar", pose=Pose(position=[0.3, 0.0, 0.6],
                                      orientation=[0.0, 0.707, 0.0, 0.707]),
                radius=0.03, length=0.5),
        Mesh(name="crate", pose=Pose(position=[0.35, -0.45, 0.2]),
             vertices=(0.15 * cube).tolist(), triangles=faces.tolist()),
    ]


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_the_bound_never_exceeds_coals_clearance(panda: Robot, margin: float) -> None:
    """Random postures among obstacles of every kind: the bound is at most Coal's smallest
    robot-obstacle distance less the margin (not positive in contact); where it is positive
    Coal finds no contact (self pairs included), and it is positive at most free postures."""
    world = CollisionWorld(panda, _scene(), margin_m=margin)
    rng = np.random.default_rng(11)
    X = rng.uniform(panda.lower, panda.upper, size=(600, panda.dof))
    bounds = world.clearance_bounds(X)
    free = world.are_free(X)
    for x, bound in zip(X, bounds, strict=True):
        clearance = world.clearance(x)  # in contact: Coal's (negative) depth, not comparable
        assert bound <= (clearance - margin if clearance > 0 else 0.0) + 1e-9
    assert not np.any((bounds > 0) & ~free)
    assert np.mean(bounds[free] > 0) > 0.5
    assert np.any(~free)


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_the_measured_clearance_is_coals_smallest_pair_distance(panda: Robot,
                                                                margin: float) -> None:
    """``exact_clearance`` against Coal's distance for every pair (obstacles less the
    margin, self pairs as they are), among obstacles of every kind: the same up to the cap
    where free, never below the spheres' bound, and not positive where Coal finds contact."""
    world = CollisionWorld(panda, _scene(), margin_m=margin)
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    n_robot = panda.collision_model.ngeoms
    rng = np.random.default_rng(12)
    X = rng.uniform(panda.lower, panda.upper, size=(300, panda.dof))
    near = 0
    for x in X:
        pin.updateGeometryPlacements(panda.model, panda.model.createData(), gm, gd,
                                     panda.to_q(x))
        brute = min(pin.computeDistance(gm, gd, k).min_distance
                    - (margin if p.second >= n_robot else 0.0)
                    for k, p in enumerate(gm.collisionPairs))
        cap = 0.1
        measured = world.exact_clearance(x, cap)
        if not world.is_free(x):
            assert measured <= 0.0
            continue
        assert measured > 0.0
        # (GJK stops at slightly different points from different starting guesses: a few
        # tenths of a micrometre, far below the slack.)
        assert measured == pytest.approx(min(brute - world.DISTANCE_SLACK_M, cap), abs=2e-6)
        assert measured >= world.clearance_bound(x, cap) - 1e-12
        near += brute < cap
    assert near > 30  # the distances, not the cap, decided often


def test_distances_replace_margin_checks_only_where_they_are_cheap(panda: Robot) -> None:
    """Convex robots among solids and small meshes measure distances; large meshes and point
    clouds keep the margin checks, and so does a world told not to use the spheres. Either
    way a free motion past an obstacle is certified with the same verdict."""
    assert CollisionWorld(panda, _scene()).exact
    assert not CollisionWorld(panda, _scene(), sphere_bounds=False).exact
    cloud = PointCloud(name="cloud", pose=Pose(position=[0.5, 0.3, 0.3]),
                       points=np.random.default_rng(0).uniform(-0.1, 0.1, (50, 3)),
                       resolution=0.04)
    assert not CollisionWorld(panda, [cloud]).exact
    assert CollisionWorld(load_builtin("ur5")).exact  # meshes of 450-1200 triangles
    assert CollisionWorld(load_builtin("xarm7")).exact  # 3700-8000, measured as their hulls
    big = Mesh(name="big", pose=Pose(position=[0.5, -0.3, 0.3]), **_sphere_mesh(80))
    assert not CollisionWorld(panda, [big]).exact  # an obstacle's large mesh stays a mesh
    measured, margins = CollisionWorld(panda, _scene()), CollisionWorld(panda, _scene())
    margins.exact = False
    rng = np.random.default_rng(8)
    verdicts = []
    for _ in range(30):
        a = rng.uniform(panda.lower, panda.upper)
        X = np.array([a, np.clip(a + rng.normal(scale=0.3, size=panda.dof), panda.lower,
                                 panda.upper)])
        verdict = measured.path_collision(X, resolution_m=0.01) is None
        assert verdict == (margins.path_collision(X, resolution_m=0.01) is None)
        verdicts.append(verdict)
    assert 0 < sum(verdicts) < len(verdicts)
    assert measured.distances > 0 and margins.distances == 0
    assert measured.checks < margins.checks


def test_the_close_pairs_are_those_the_bound_cannot_hold_apart(panda: Robot) -> None:
    """The pairs listed are exactly those whose own spheres' bound is below the cap (the
    smallest of them is the clearance bound), nearest first, numbered as the world's
    collision pairs: Coal's distance of each is at least its bound."""
    world = CollisionWorld(panda, _scene())
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    n_robot = panda.collision_model.ngeoms
    rng = np.random.default_rng(3)
    listed = 0
    for x in rng.uniform(panda.lower, panda.upper, size=(100, panda.dof)):
        pairs, bounds = chain_close_pairs(x, 0.05, *world._bound_arrays, 0.0,
                                          np.ones(world._n_self))
        assert np.all(np.diff(bounds) >= 0) and np.all(bounds < 0.05)
        assert len(set(pairs.tolist())) == len(pairs)
        bound = world.clearance_bound(x, 0.05)
        assert (bounds[0] if len(bounds) else 0.05) == bound
        pin.updateGeometryPlacements(panda.model, panda.model.createData(), gm, gd,
                                     panda.to_q(x))
        distances = [pin.computeDistance(gm, gd, k).min_distance for k in pairs.tolist()]
        for k, b, d in zip(pairs.tolist(), bounds.tolist(), distances, strict=True):
            pair = gm.collisionPairs[k]
            assert (pair.second >= n_robot) == (k >= world._n_self)
            if d > 0:
                assert b <= d + 1e-9
        # Every pair left out is at least the cap apart.
        others = set(range(len(gm.collisionPairs))) - set(pairs.tolist())
        assert all(pin.computeDistance(gm, gd, k).min_distance >= 0.05 - 1e-9
                   for k in others)
        listed += len(pairs)
    assert listed > 50


def test_the_bound_stops_at_its_cap_and_floor(panda: Robot, mbm) -> None:
    """A cap is never exceeded; a floor may cut the search short, but only below it; one
    configuration at a time gives the same as a batch."""
    world = CollisionWorld(panda, mbm["bookshelf_small"][0].obstacles)
    rng = np.random.default_rng(2)
    X = rng.uniform(panda.lower, panda.upper, size=(200, panda.dof))
    full = world.clearance_bounds(X)
    capped = world.clearance_bounds(X, 0.05)
    assert np.allclose(capped, np.minimum(full, 0.05))
    floored = world.clearance_bounds(X, floor=0.02)
    assert np.all((floored == full) | ((floored < 0.02) & (full < 0.02)))
    one = [world.clearance_bound(x, 0.05, floor=0.02) for x in X]  # one at a time
    np.testing.assert_array_equal(one, world.clearance_bounds(X, 0.05, floor=0.02))
    with pytest.raises(InvalidInputError):  # the kernels read what they are told to
        world.clearance_bound(X[0][:3])
    with pytest.raises(InvalidInputError):
        world.clearance_bounds(X, np.ones(3))


def test_the_obstacles_only_bound_leaves_every_self_pair_out(mbm) -> None:
    """With ``obstacles_only`` the bound is the spheres' distance to the obstacles less the
    margin (:meth:`obstacle_distance_bounds`), never below the full bound and positive where
    only a self pair kept the full one at zero: on the UR5, whose base and upper arm the
    spheres never hold apart, at every posture."""
    robot = load_builtin("ur5")
    world = CollisionWorld(robot, mbm["bookshelf_small"][0].obstacles, margin_m=0.01)
    rng = np.random.default_rng(4)
    X = rng.uniform(robot.lower, robot.upper, size=(200, robot.dof))
    full = world.clearance_bounds(X)
    alone = world.clearance_bounds(X, obstacles_only=True)
    np.testing.assert_allclose(alone, world.obstacle_distance_bounds(X) - 0.01, atol=1e-12)
    assert np.all(alone >= full - 1e-12)
    assert np.all(full <= 0.0)
    assert np.mean(alone > 0.0) > 0.3


def test_motion_verdicts_are_the_same_without_spheres(panda: Robot, mbm) -> None:
    """Straight motions between random postures of a shelf scene: certified free or not,
    the same with the spheres' bound as with Coal alone, and with fewer Coal checks."""
    obstacles = mbm["bookshelf_small"][3].obstacles
    fast = CollisionWorld(panda, obstacles)
    plain = CollisionWorld(panda, obstacles, sphere_bounds=False)
    rng = np.random.default_rng(4)
    start = np.array(mbm["bookshelf_small"][3].start)
    verdicts = []
    for _ in range(40):
        a = np.clip(start + rng.normal(scale=0.6, size=panda.dof), panda.lower, panda.upper)
        b = np.clip(a + rng.normal(scale=0.6, size=panda.dof), panda.lower, panda.upper)
        X = np.array([a, b])
        verdict = fast.path_collision(X, resolution_m=0.01) is None
        assert verdict == (plain.path_collision(X, resolution_m=0.01) is None)
        verdicts.append(verdict)
    assert 0 < sum(verdicts) < len(verdicts)
    assert fast.checks < 0.7 * plain.checks


def test_the_fetchs_bound_with_its_sliding_torso_never_exceeds_coals_clearance() -> None:
    """A chain with a sliding joint (the Fetch's torso lift) gets the spheres' bound too, as
    it is geometry at one configuration: random postures in a benchmark scene, the bound at
    most Coal's clearance, positive only where Coal finds no contact, and positive at most
    free postures; the direction-aware measure too (tested in test_cover)."""
    from tests.core.motion.paths import fetch_problem

    world, _ = fetch_problem("bookshelf_tall", 0)
    robot = world.robot
    assert world.chain is not None and not world.chain.turning
    assert world._bound_arrays is not None and world._direction_aware
    rng = np.random.default_rng(5)
    X = rng.uniform(robot.lower, robot.upper, size=(300, robot.dof))
    bounds = world.clearance_bounds(X)
    free = world.are_free(X)
    for x, bound in zip(X, bounds, strict=True):
        clearance = world.clearance(x)
        assert bound <= (clearance if clearance > 0 else 0.0) + 1e-9
    assert not np.any((bounds > 0) & ~free)
    assert np.mean(bounds[free] > 0) > 0.3
    assert np.any(~free)


def test_the_fetchs_motion_verdicts_are_the_same_without_spheres() -> None:
    """Straight motions from the Fetch's start in a shelf scene, the torso moving too:
    certified free or not, the same with the spheres' bound as with Coal alone."""
    from tests.core.motion.paths import fetch_problem

    world, problem = fetch_problem("bookshelf_tall", 0)
    robot = world.robot
    plain = CollisionWorld(robot, problem.obstacles, sphere_bounds=False)
    rng = np.random.default_rng(6)
    verdicts = []
    for _ in range(60):
        a = np.clip(problem.start + rng.normal(scale=0.1, size=robot.dof), robot.lower,
                    robot.upper)
        b = np.clip(a + rng.normal(scale=0.5, size=robot.dof), robot.lower, robot.upper)
        if not (world.is_free(a) and world.is_free(b)):
            continue
        verdict = world.path_collision(np.array([a, b]), resolution_m=0.01) is None
        assert verdict == (plain.path_collision(np.array([a, b]), resolution_m=0.01) is None)
        verdicts.append(verdict)
    assert 0 < sum(verdicts) < len(verdicts)


@pytest.mark.parametrize("name", ["ur10", "xarm7"])
def test_distances_with_the_meshes_hulls_never_exceed_the_meshes_own(name: str) -> None:
    """Robots whose links are triangle meshes measure distances with the hulls in their place
    (a mesh's distance costs 0.2-2.3 ms, a hull's some 7 us): never more than the meshes'
    distance, so whatever they certify the meshes would have; not positive where the meshes
    touch; and positive at most free configurations, where they certify something.
    (The hulls fill an arm's concave bends, so near its own links they fall short: measuring
    those pairs again on the meshes cost the UR10's motion checks twice the time it saved.)"""
    from robots.builtin import load_builtin

    robot = load_builtin(name)
    world = CollisionWorld(robot, _scene())
    assert world.exact
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    rng = np.random.default_rng(5)
    lower, upper = robot.limits_around(robot.reference)
    positive, free = 0, 0
    for x in rng.uniform(lower, upper, size=(120, robot.dof)):
        pin.updateGeometryPlacements(robot.model, robot.model.createData(), gm, gd,
                                     robot.to_q(x))
        brute = min(pin.computeDistance(gm, gd, k).min_distance
                    for k in range(len(gm.collisionPairs)))
        cap = 0.1
        measured = world.exact_clearance(x, cap)
        if not world.is_free(x):
            assert measured <= 0.0
            continue
        free += 1
        assert measured <= min(brute - world.DISTANCE_SLACK_M, cap) + 2e-6
        positive += measured > 0.0
    assert free > 40 and positive > 0.6 * free
