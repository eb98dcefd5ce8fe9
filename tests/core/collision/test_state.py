"""Collision world at single configurations: hand-built cases with answers worked out on
paper, then the real Panda."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.collision import CollisionWorld, PairKind
from core.collision.pairs import plain_geometry_data
from core.errors import InvalidInputError
from core.model.robot import Robot
from core.model.scene import Box, Mesh, PointCloud, Pose, Sphere
from robots.builtin import load_builtin
from tests.core.collision.helpers import box_at, geometry_points
from tests.robots_planar import THICK


class TestPlanarArm:
    def test_self_pairs_skip_adjacent_links(self, arm: Robot) -> None:
        names = {frozenset((arm.geometry_links[a], arm.geometry_links[b]))
                 for a, b in arm.self_pairs}
        assert frozenset(("link1", "link3")) in names
        assert frozenset(("link1", "link2")) not in names
        assert frozenset(("link2", "link3")) not in names

    def test_box_missed_and_hit(self, arm: Robot) -> None:
        # Box centred at (0.25, 0.3): the stretched arm (y within +-0.025) passes 0.225 below it;
        # turning j1 towards the box's centre puts link1 through it.
        world = CollisionWorld(arm, [box_at(0.25, 0.3)])
        assert world.is_free(np.zeros(3))
        hit = np.array([math.atan2(0.3, 0.25), 0.0, 0.0])
        assert not world.is_free(hit)
        pairs = world.colliding_pairs(hit)
        assert [(p.first_link, p.second, p.kind) for p in pairs] == [
            ("link1", "box", PairKind.ENVIRONMENT)]

    def test_self_collision_posture(self, arm: Robot) -> None:
        # The free check first, on the same world: with Pinocchio's default cached GJK guess
        # the colliding posture after it was reported free.
        world = CollisionWorld(arm)
        # j2 = j3 = pi/2: link3 runs back parallel to link1 at y = 0.1, a 0.05 m gap.
        assert world.is_free(np.array([0.0, math.pi / 2, math.pi / 2]))
        # j2 = j3 = 2: link3 points down-left from (0.458, 0.091) and crosses link1 at x ~ 0.38.
        folded = np.array([0.0, 2.0, 2.0])
        assert not world.is_free(folded)
        pairs = world.colliding_pairs(folded)
        assert {(p.first_link, p.second_link) for p in pairs} == {("link1", "link3")}
        assert pairs[0].kind is PairKind.SELF

    def test_clearance_matches_geometry(self, arm: Robot) -> None:
        sphere = Sphere(name="ball", pose=Pose(position=[0.5, 0.5, 0.0]), radius=0.1)
        world = CollisionWorld(arm, [sphere])
        expected = 0.5 - 0.1 - THICK / 2  # from the arm's top face at y = 0.025
        assert world.clearance(np.zeros(3)) == pytest.approx(expected, abs=1e-4)
        assert math.isinf(CollisionWorld(arm).clearance(np.zeros(3)))

    def test_margin_turns_near_into_collision(self, arm: Robot) -> None:
        sphere = Sphere(name="ball", pose=Pose(position=[0.5, 0.5, 0.0]), radius=0.1)
        gap = 0.5 - 0.1 - THICK / 2
        x = np.zeros((1, 3))
        for threads in (1, 2):
            near = CollisionWorld(arm, [sphere], margin_m=gap - 0.01, n_threads=threads)
            far = CollisionWorld(arm, [sphere], margin_m=gap + 0.01, n_threads=threads)
            assert near.is_free(x[0]) and near.are_free(x).all()
            assert not far.is_free(x[0]) and not far.are_free(x).any()

    def test_a_world_with_another_margin_keeps_the_rest(self, arm: Robot) -> None:
        sphere = Sphere(name="ball", pose=Pose(position=[0.5, 0.5, 0.0]), radius=0.1)
        gap = 0.5 - 0.1 - THICK / 2
        near = CollisionWorld(arm, [sphere], margin_m=gap - 0.01, sphere_bounds=False)
        far = near.with_margin(gap + 0.01)
        assert near.is_free(np.zeros(3)) and not far.is_free(np.zeros(3))
        assert far.margin_m == gap + 0.01 and far.obstacles == near.obstacles
        assert far.robot is near.robot and not far.sphere_bounds

    def test_mesh_obstacle(self, arm: Robot) -> None:
        # A tetrahedron standing across the arm's line at x = 0.8 (on link3), and one moved away.
        tet = np.array([[0.0, -0.1, -0.1], [0.0, 0.1, -0.1], [0.0, 0.0, 0.1], [0.05, 0.0, 0.0]])
        tris = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]]
        hit = Mesh(name="tet", pose=Pose(position=[0.8, 0.0, 0.0]), vertices=tet, triangles=tris)
        miss = Mesh(name="tet", pose=Pose(position=[0.8, 0.5, 0.0]), vertices=tet,
                    triangles=tris)
        assert not CollisionWorld(arm, [hit]).is_free(np.zeros(3))
        assert CollisionWorld(arm, [miss]).is_free(np.zeros(3))

    def test_point_cloud_obstacle(self, arm: Robot) -> None:
        rng = np.random.default_rng(3)
        cloud = rng.uniform(-0.05, 0.05, size=(300, 3))
        on_arm = PointCloud(name="cloud", pose=Pose(position=[0.3, 0.0, 0.0]), points=cloud,
                            resolution=0.01)
        beside = PointCloud(name="cloud", pose=Pose(position=[0.3, 0.4, 0.0]), points=cloud,
                            resolution=0.01)
        assert not CollisionWorld(arm, [on_arm]).is_free(np.zeros(3))
        world = CollisionWorld(arm, [beside])
        assert world.is_free(np.zeros(3))
        # The nearest cell face is at y = 0.4 - 0.05 (rounded to the 1 cm grid) above the arm.
        assert 0.3 <= world.clearance(np.zeros(3)) <= 0.34

    def test_batch_matches_single(self, arm: Robot) -> None:
        world = CollisionWorld(arm, [box_at(0.25, 0.3), box_at(0.7, -0.4, name="b2")],
                               n_threads=2)
        rng = np.random.default_rng(0)
        X = rng.uniform(arm.lower, arm.upper, size=(200, 3))
        single = np.array([world.is_free(x) for x in X])
        assert 0 < single.sum() < len(X)  # the sample has both answers
        np.testing.assert_array_equal(world.are_free(X), single)

    def test_base_fixed_geometry_is_checked_once(self, panda: Robot) -> None:
        on_base = Box(name="crate", pose=Pose(position=[0.0, 0.0, 0.05]), size=[0.3, 0.3, 0.1])
        world = CollisionWorld(panda, [on_base])
        assert [(p.first_link, p.second) for p in world.static_collisions] == [
            ("panda_link0", "crate")]
        assert not world.is_free(panda.reference)
        assert not world.are_free(panda.reference[None, :]).any()
        assert ("panda_link0", "crate") in {(p.first_link, p.second)
                                            for p in world.colliding_pairs(panda.reference)}

    def test_bad_inputs_name_the_field(self, arm: Robot) -> None:
        with pytest.raises(InvalidInputError) as err:
            CollisionWorld(arm, margin_m=float("nan"))
        assert err.value.field == "margin_m"
        with pytest.raises(InvalidInputError) as err:
            CollisionWorld(arm, [box_at(0.25, 0.3, name="dup"), box_at(1.0, 1.0, name="dup")])
        assert err.value.field == "obstacles[1].name"
        world = CollisionWorld(arm)
        with pytest.raises(InvalidInputError):
            world.is_free(np.array([0.0, np.nan, 0.0]))
        with pytest.raises(InvalidInputError):
            world.is_free(np.zeros(4))
        with pytest.raises(InvalidInputError) as err:
            world.motion_samples(np.zeros(3), np.ones(3), resolution_m=0.0)
        assert err.value.field == "resolution_m"


def test_a_finger_folded_into_link5_collides(panda: Robot) -> None:
    """With joint 6 near 0 the hand folds back onto link 5 and a finger can lie wholly inside
    the link's mesh, where no triangles cross: the link is checked as the convex solid its
    mesh bounds, so this is a collision."""
    x = np.array([-2.533, -1.143, 0.874, -2.467, -0.731, 0.009, 2.391])
    world = CollisionWorld(panda)
    assert not world.is_free(x)
    pairs = {(p.first_link, p.second_link) for p in world.colliding_pairs(x)}
    assert ("panda_link5", "panda_leftfinger") in pairs
    # A little further out the finger is clear of the link again.
    assert world.is_free(x + np.array([0, 0, 0, 0, 0, 0.5, 0]))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), joint=st.integers(0, 6))
def test_single_joint_radius_bounds_every_point(panda: Robot, seed: int, joint: int) -> None:
    """Turning one joint alone moves no geometry point faster than the stated radius."""
    world = CollisionWorld(panda)
    rng = np.random.default_rng(seed)
    x = rng.uniform(panda.lower, panda.upper)
    radii = world.single_joint_radii(x)
    delta = 0.05
    y = x.copy()
    y[joint] += delta
    p0, p1 = geometry_points(world, x), geometry_points(world, y)
    # A chord is shorter than its arc: |p1 - p0| <= radius * delta.
    assert np.max(np.linalg.norm(p1 - p0, axis=1)) <= radii[joint] * delta + 1e-9
    # And the bound is not vacuous: it is at most the configuration-free one.
    assert radii[joint] <= world.motion_radii[joint] + 1e-9


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7", "fetch"])
def test_compiled_single_joint_radii_match_pinocchios(name: str) -> None:
    """Chains get the radii from compiled code, the Fetch's sliding torso included; the
    Pinocchio path (kept for other robots) gives the same figures."""
    from tests.core.motion.paths import fetch_problem

    robot = fetch_problem("box", 0)[0].robot if name == "fetch" else load_builtin(name)
    fast, plain = CollisionWorld(robot), CollisionWorld(robot)
    assert fast._radii_arrays is not None
    plain._radii_arrays = None
    rng = np.random.default_rng(4)
    for x in rng.uniform(robot.lower, robot.upper, size=(20, robot.dof)):
        expected = plain.single_joint_radii(x)
        # The two compose the placements in different orders: the Fetch's eight joints
        # part by about 1e-12 m, far below any resolution.
        np.testing.assert_allclose(fast.single_joint_radii(x), expected, rtol=0, atol=1e-10)
        assert np.all(expected > 0)


@pytest.mark.parametrize("name", ["panda", "xarm7", "ur10"])
def test_clearance_is_the_smallest_pair_distance(name: str, panda: Robot, mbm) -> None:
    """Neither the bounding spheres nor the hulls (xArm7) or pieces (UR10) that bound a pair
    from below ever skip the nearest pair: the same figure as measuring every robot-obstacle
    pair's meshes, in clutter and in collision alike."""
    robot = panda if name == "panda" else load_builtin(name)
    rng = np.random.default_rng(5)
    for scene in ("table_pick", "box"):
        world = CollisionWorld(robot, mbm[scene][0].obstacles)
        assert (world._distance_model is world.geometry_model) == (name == "panda")
        gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
        env = [k for k, p in enumerate(gm.collisionPairs)
               if p.second >= robot.collision_model.ngeoms]
        lower, upper = robot.limits_around(robot.reference)
        for _ in range(15):
            x = rng.uniform(lower, upper)
            pin.updateGeometryPlacements(robot.model, robot.model.createData(), gm, gd,
                                         robot.to_q(x))
            brute = min(pin.computeDistance(gm, gd, k).min_distance for k in env)
            assert world.clearance(x) == pytest.approx(brute, abs=1e-12)


def test_a_deep_box_overlap_coal_missed_is_found() -> None:
    """Two boxes turned about z, overlapping by 7 cm (met on a planar arm with a cover over
    its second joint): Coal 3.0.3 reported no collision when asked without contacts, as
    Pinocchio's default request asks (about one box-box or box-convex pair in 20000 random
    ones). The worlds' geometry data ask for contacts."""
    import coal

    model = pin.Model()
    geom = pin.GeometryModel()
    placements = [
        ([[0.9439464123651259, 0.3300987285389142, 0.0],
          [-0.3300987285389142, 0.9439464123651259, 0.0], [0.0, 0.0, 1.0]],
         [0.47197320618256294, -0.1650493642694571, 0.0], coal.Box(0.12, 0.12, 0.12)),
        ([[0.15924231848919468, 0.9872395271676402, 0.0],
          [-0.9872395271676402, 0.15924231848919468, 0.0], [0.0, 0.0, 1.0]],
         [0.47993532210702267, -0.21441134062783912, 0.0], coal.Box(0.1, 0.05, 0.05))]
    for k, (rotation, position, shape) in enumerate(placements):
        geom.addGeometryObject(pin.GeometryObject(f"box{k}", 0, 0,
                                                  pin.SE3(np.array(rotation),
                                                          np.array(position)), shape))
    geom.addCollisionPair(pin.CollisionPair(0, 1))
    data = model.createData()
    default = pin.GeometryData(geom)
    with warnings.catch_warnings():  # the flag is deprecated but still read by Coal
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in default.collisionRequests:
            request.enable_cached_gjk_guess = False
    pin.updateGeometryPlacements(model, data, geom, default)
    assert pin.computeDistance(geom, default, 0).min_distance < -0.07
    assert not pin.computeCollision(geom, default, 0)  # Coal's miss, as it was
    ours = plain_geometry_data(geom)
    pin.updateGeometryPlacements(model, data, geom, ours)
    assert pin.computeCollision(geom, ours, 0)

