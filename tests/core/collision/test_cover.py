"""The certified cover of motions: single-joint edges, the direction-aware measure and
certified paths, on hand-built cases and the real robots."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from core.collision import CollisionWorld
from core.collision._kernels import curvature_bound
from core.collision.apart import apart_pairs
from core.model._kernels import chain_hands
from core.model.kinematics import cartesian_line
from core.model.robot import JointKind, Robot
from core.model.scene import Box, Pose
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.core.collision.helpers import box_at, geometry_points, points_by_geometry
from tests.robots_planar import link, planar_urdf


def test_motion_through_box_is_not_free(arm: Robot) -> None:
    world = CollisionWorld(arm, [box_at(0.25, 0.3)])
    a, b = np.array([-0.5, 0.0, 0.0]), np.array([1.5, 0.0, 0.0])
    assert world.is_free(a) and world.is_free(b)
    assert not world.motion_is_free(a, b, resolution_m=0.01)
    assert world.motion_is_free(a, np.array([-1.5, 0.0, 0.0]), resolution_m=0.01)


def test_a_motion_screen_finds_a_box_across_it(arm: Robot) -> None:
    """The screen's plain checks, 2 cm apart, find a 10 cm box across the motion; a free
    motion passes; a spacing wider than the motion checks nothing inside it."""
    world = CollisionWorld(arm, [box_at(0.25, 0.3)])
    a, b = np.array([-0.5, 0.0, 0.0]), np.array([1.5, 0.0, 0.0])
    assert not world.segment_screen(a, b, 0.02)
    assert world.segment_screen(a, np.array([-1.5, 0.0, 0.0]), 0.02)
    length = float(np.abs(b - a) @ world.motion_radii)
    checks, bounds = world.checks, world.bounds
    assert world.segment_screen(a, b, 2.0 * length)
    assert (world.checks, world.bounds) == (checks, bounds)


def _dyadic_hit(world: CollisionWorld, a: np.ndarray, b: np.ndarray,
                levels: int = 12) -> np.ndarray | None:
    """A point of the motion from ``a`` to ``b`` at a fraction ``k / 2^L`` (``L`` up to
    ``levels``, coarse to fine) that collides, or None: every point the screen checks is
    one of them, to the bit."""
    for level in range(1, levels + 1):
        n = 1 << level
        for k in range(1, n, 2):
            x = a + (k / n) * (b - a)
            if not world.is_free(x):
                return x
    return None


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spacing=st.sampled_from([0.02, 0.08, 0.32]))
def test_a_motion_screen_refuses_only_motions_that_collide(mbm, panda: Robot, seed: int,
                                                           spacing: float) -> None:
    """Among a MotionBenchMaker shelf's obstacles, between free Panda postures: a motion the
    screen refuses really collides at a point of it (its checks are points of the motion),
    and where the cover certified that motion free at 1 cm, that point comes no deeper
    than half the resolution (the guarantee of :meth:`CollisionWorld.motion_is_free`: such
    a graze between the cover's checks is allowed, and the screen may land on it)."""
    world = CollisionWorld(panda, mbm["bookshelf_small"][0].obstacles)
    robot = panda
    rng = np.random.default_rng(seed)
    ends = [x for x in rng.uniform(robot.lower, robot.upper, size=(40, robot.dof))
            if world.is_free(x)]
    for a, b in itertools.pairwise(ends):
        b = a + 0.6 * (b - a) / max(1.0, float(np.linalg.norm(b - a)))
        if not world.is_free(b) or world.segment_screen(a, b, spacing):
            continue
        hit = _dyadic_hit(world, a, b)
        assert hit is not None
        if world.motion_is_free(a, b, resolution_m=0.01):
            assert world.clearance(hit) >= -0.005


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), resolution=st.sampled_from([0.005, 0.01, 0.03]))
def test_motion_samples_bound_cartesian_displacement(panda: Robot, seed: int,
                                                     resolution: float) -> None:
    """No point of the Panda's geometry moves more than the resolution between two samples."""
    world = CollisionWorld(panda)
    rng = np.random.default_rng(seed)
    a = rng.uniform(panda.lower, panda.upper)
    b = np.clip(a + rng.normal(scale=0.3, size=panda.dof), panda.lower, panda.upper)
    samples = world.motion_samples(a, b, resolution_m=resolution)
    np.testing.assert_allclose(samples[0], a)
    np.testing.assert_allclose(samples[-1], b)
    # Check sub-steps too: the bound is on the path between samples, not only at them. (At
    # most some 200 of the intervals, evenly spread: a long motion at 5 mm has thousands,
    # and the mesh points' forward kinematics took minutes of a run on some draws.)
    fine = np.linspace(0.0, 1.0, 5)
    intervals = list(itertools.pairwise(samples))
    for s0, s1 in intervals[::max(1, len(intervals) // 200)]:
        p0 = geometry_points(world, s0)
        for f in fine[1:]:
            p = geometry_points(world, s0 + f * (s1 - s0))
            assert np.max(np.linalg.norm(p - p0, axis=1)) <= resolution + 1e-9


def test_single_joint_motion_check_finds_a_thin_wall(arm: Robot) -> None:
    # A 1 cm wall on the arm's sweep between two free end postures: only inner samples see it.
    wall = Box(name="wall", pose=Pose(position=[0.8 * math.cos(0.25), 0.8 * math.sin(0.25),
                                                0.0],
                                      orientation=[0, 0, math.sin(0.125), math.cos(0.125)]),
               size=[0.3, 0.01, 0.1])
    world = CollisionWorld(arm, [wall])
    x = np.zeros(3)
    assert world.is_free(x) and world.is_free(np.array([0.5, 0.0, 0.0]))
    assert not world.single_joint_motion_is_free(x, 0, 0.5, resolution_m=0.005)
    assert world.single_joint_motion_is_free(x, 0, -0.5, resolution_m=0.005)


def wall_across_the_arc(angle: float) -> Box:
    """A 1 cm wall across the arm tip's arc (0.8 m out) at ``angle`` (rad) from the x axis."""
    return Box(name="wall", pose=Pose(position=[0.8 * math.cos(angle), 0.8 * math.sin(angle),
                                                0.0],
                                      orientation=[0, 0, math.sin(angle / 2),
                                                   math.cos(angle / 2)]),
               size=[0.3, 0.01, 0.1])


@pytest.mark.parametrize("angle", [0.07, 0.25, 0.42])
def test_single_joint_motion_with_clear_ends_finds_a_thin_wall(arm: Robot,
                                                               angle: float) -> None:
    """The ends' clearances (the spheres' bounds) spare only what they cover: a 1 cm wall
    across the turn is still found wherever it stands, and with clearances too large to be
    true the check would not look at all (so the test can see them used)."""
    world = CollisionWorld(arm, [wall_across_the_arc(angle)])
    x, y = np.zeros(3), np.array([0.5, 0.0, 0.0])
    ends = (world.clearance_bound(x, 1.0), world.clearance_bound(y, 1.0))
    assert 0.0 < max(ends) < 1.0  # at least one end clear by the spheres
    assert not world.single_joint_motion_is_free(x, 0, 0.5, resolution_m=0.005,
                                                 clear_ends=ends)
    turn = 0.5 * world.single_joint_radii(x)[0]
    assert world.single_joint_motion_is_free(x, 0, 0.5, resolution_m=0.005,
                                             clear_ends=(0.5 * turn, 0.5 * turn))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), joint=st.integers(0, 2))
def test_single_joint_motion_with_clear_ends_keeps_clear(arm: Robot, seed: int,
                                                         joint: int) -> None:
    """With each end's clearance from the spheres, a motion the check passes keeps the
    check's promise all along it (400 samples): wherever it
    touches, within a stretch shorter than the resolution between free configurations (the
    cover counts those as free: nothing goes deeper than half the resolution), and the
    verdicts agree with the check that covers the whole turn."""
    rng = np.random.default_rng(seed)
    boxes = [box_at(*rng.uniform(-1.0, 1.0, size=2), side=0.1, name=f"b{i}")
             for i in range(3)]
    world = CollisionWorld(arm, boxes)
    x = rng.uniform(arm.lower, arm.upper)
    delta = float(rng.uniform(-0.6, 0.6))
    y = x.copy()
    y[joint] += delta
    if not (world.is_free(x) and world.is_free(y)):
        return
    ends = (world.clearance_bound(x, 1.0, floor=0.0), world.clearance_bound(y, 1.0, floor=0.0))
    free = world.single_joint_motion_is_free(x, joint, delta, resolution_m=0.01,
                                             clear_ends=ends)
    if free:
        samples = x + np.linspace(0.0, 1.0, 400)[:, None] * (y - x)
        touching = np.flatnonzero(~world.are_free(samples))
        # Each run of touching samples, in the check's measure (the joint's exact radius
        # times the angle): no longer than the resolution.
        step = abs(delta) * world.single_joint_radii(x)[joint] / 399
        for run in np.split(touching, np.flatnonzero(np.diff(touching) > 1) + 1):
            if len(run):
                assert (run[-1] - run[0]) * step < 0.01
    else:
        assert not world.single_joint_motion_is_free(x, joint, delta, resolution_m=0.01)


def _measured_robot(name: str) -> Robot:
    """A built-in arm, the Fetch (its torso slides), or the planar arm with a sliding middle
    joint and turning ones before and after it."""
    if name == "fetch":
        from tests.core.motion.paths import fetch_problem
        return fetch_problem("table_pick", 0)[0].robot
    if name == "slider":
        return build_robot(planar_urdf(joint3="prismatic", extra=_AFTER_THE_SLIDE),
                           name="slider", ee_frame="tip")
    return load_builtin(name)


# A fourth link turning after the planar slider's sliding third joint.
_AFTER_THE_SLIDE = (link("link4", 0.3) + '<joint name="j4" type="revolute"><parent link="link3"/>'
                    '<child link="link4"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>'
                    '<limit lower="-3.1" upper="3.1" velocity="2.0" effort="10"/></joint>')


@settings(max_examples=16, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       name=st.sampled_from(["panda", "ur5", "xarm7", "fetch", "slider"]))
def test_direction_aware_measure_bounds_every_point(mbm, seed: int, name: str) -> None:
    """Between any two places on a straight joint motion, no point of an arm's geometry
    moves, and no self pair's moving geometry moves relative to the other, by more than the
    direction-aware measure says; and it is never longer than the per-joint bound. The
    built-in arms turn every joint; the Fetch's torso and the planar slider's third joint
    slide, with turning joints after them (and before, on the slider)."""
    robot = _measured_robot(name)
    world = CollisionWorld(robot, mbm["table_pick"][0].obstacles)
    assert world._direction_aware
    rng = np.random.default_rng(seed)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    a = rng.uniform(lower, upper)
    # (The slides' travel within their range: a torso moves decimetres, not radians.)
    reach = np.where([k is JointKind.PRISMATIC for k in robot.joint_kinds],
                     0.5 * (upper - lower), 1.2)
    b = np.clip(a + rng.uniform(-reach, reach), lower, upper)
    per_joint = float(np.abs(b - a) @ world.motion_radii)
    _, s, rows = world._arc(np.array([a, b]), np.array([per_joint]), np.array([True]))
    assert s[-1] <= per_joint + 1e-12
    f = np.linspace(0.0, 1.0, 97)
    measure = np.interp(f, rows, s)
    samples = [points_by_geometry(world, a + t * (b - a)) for t in f]
    n_robot = robot.collision_model.ngeoms
    moving = world._moving
    movers = [(moving[i] if i < len(moving) else None, moving[j])
              for i, j in world._self_cols]
    # Every self pair the world checks (those proved apart it does not).
    assert len(movers) == len(robot.self_pairs) - len(apart_pairs(robot))

    def relative(k: int) -> list[np.ndarray]:
        points, placements = samples[k]
        out = []
        for other, mover in movers:
            M = pin.SE3.Identity() if other is None else placements[other]
            out.append((points[mover] - np.asarray(M.translation)) @ np.asarray(M.rotation))
        return out

    relatives = [relative(k) for k in range(len(f))]
    for i in range(0, len(f), 12):
        start, start_rel = samples[i][0], relatives[i]
        for j in range(i + 1, len(f)):
            allowed = measure[j] - measure[i] + 1e-9
            moved = max(float(np.max(np.linalg.norm(p - p0, axis=1)))
                        for p, p0 in zip(samples[j][0][:n_robot], start, strict=True))
            assert moved <= allowed
            moved = max(float(np.max(np.linalg.norm(p - p0, axis=1)))
                        for p, p0 in zip(relatives[j], start_rel, strict=True))
            assert moved <= allowed


def test_direction_aware_measure_checks_a_retreat_sparsely(panda: Robot) -> None:
    """A 10 cm straight retreat of the hand turns several joints against each other: the
    per-joint bound adds up every joint's swing, the direction-aware measure follows what the
    points do. The same verdict from fewer than half the checks (Coal's alone: no sphere
    bounds)."""
    world = CollisionWorld(panda, sphere_bounds=False)
    x = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    line = cartesian_line(panda, x, panda.ee_position(x) + np.array([0.0, 0.0, 0.1]))
    assert line is not None
    before = world.checks
    assert world.path_is_free(line, resolution_m=0.005, ends_free=True)
    direction_aware = world.checks - before
    before = world.checks
    assert world.path_is_free(line, resolution_m=0.005, ends_free=True,
                              weights=world.motion_radii)
    per_joint = world.checks - before
    assert direction_aware < per_joint / 2


def test_direction_aware_measure_spans_a_dense_polyline(mbm, panda: Robot) -> None:
    """A timed table's rows lie millimetres apart, each segment far shorter than one ball of
    the cover, yet the balls span many of them: the direction-aware measure is taken over the
    whole polyline, so motions near the goal configurations of MotionBenchMaker table
    problems, sampled as 200 rows each, are certified with no more queries than the same
    motions as one segment each (by the per-joint bound alone, 1.6 times as many), and the
    same verdicts."""
    problems = mbm["table_pick"]
    rng = np.random.default_rng(4)
    lower, upper = panda.limits_around(panda.reference)
    totals, tried = [0, 0], 0
    while tried < 12:
        problem = problems[tried % len(problems)]
        world = CollisionWorld(panda, problem.obstacles)
        a = np.clip(problem.goal + rng.normal(scale=0.1, size=panda.dof), lower, upper)
        d = rng.standard_normal(panda.dof)
        b = np.clip(a + 0.5 * d / np.linalg.norm(d), lower, upper)
        if not (world.is_free(a) and world.is_free(b)):
            continue
        tried += 1
        verdicts = []
        for i, X in enumerate((np.array([a, b]),
                               a + np.linspace(0.0, 1.0, 201)[:, None] * (b - a))):
            before = world.checks + world.bounds + world.distances
            verdicts.append(world.path_is_free(X, resolution_m=0.005, max_margin_m=0.04))
            totals[i] += world.checks + world.bounds + world.distances - before
        assert verdicts[0] == verdicts[1]
    segments, dense = totals
    assert dense <= 1.1 * segments


def test_direction_aware_measure_only_where_its_bound_holds(arm: Robot) -> None:
    """Its curvature bound is derived for turning and sliding joints along a serial chain: a
    branch whose link can meet another branch's keeps the per-joint bound."""
    # The side link ends 5 cm short of link2 at the zero posture (touching it exactly, the
    # reference check's verdict was borderline and depended on which tests ran before).
    side = (link("side", 0.25) + '<joint name="js" type="revolute"><parent link="link1"/>'
            '<child link="side"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-3.1" upper="3.1" velocity="2.0" effort="10"/></joint>')
    robots = {"serial": arm,
              "branch": build_robot(planar_urdf(extra=side), name="branch", ee_frame="tip",
                                    planning_joints=["j1", "j2", "j3", "js"])}
    for name, robot in robots.items():
        world = CollisionWorld(robot)
        # Two joints turning against each other: the far link barely moves.
        a = np.zeros(robot.dof)
        b = a.copy()
        b[1], b[2] = 0.8, -0.8
        per_joint = float(np.abs(b - a) @ world.motion_radii)
        _, s, _ = world._arc(np.array([a, b]), np.array([per_joint]), np.array([True]))
        if name == "serial":
            assert s[-1] < 0.9 * per_joint
        else:
            assert s[-1] == pytest.approx(per_joint)


@pytest.mark.parametrize("name", ["panda", "planar_continuous"])
def test_compiled_speed_bounds_match_pinocchios_twists(panda: Robot, name: str) -> None:
    """The direction-aware measure's speeds, compiled on the chain, against the same bound
    computed from Pinocchio's joint Jacobians and sphere centres (continuous joints
    included): each geometry's twist summed over the joints that carry it, a point of its
    bounding sphere at most |v + w x c| + r |w|, self pairs by the twists' difference."""
    robot = panda if name == "panda" else build_robot(planar_urdf(joint3="continuous"),
                                                      name=name, ee_frame="tip")
    world = CollisionWorld(robot, [Box(name="far", pose=Pose(position=np.array([3.0, 0, 0])),
                                       size=np.array([0.1, 0.1, 0.1]))])
    assert world._chain is not None
    rng = np.random.default_rng(11)
    Y = rng.uniform(-3.0, 3.0, size=(6, robot.dof))
    rates = rng.normal(size=(6, robot.dof))
    got = world._speed_bounds(Y, np.arange(6), rates)
    carried = world._carried.astype(float)
    for k, (y, d) in enumerate(zip(Y, rates, strict=True)):
        J = np.asarray(pin.computeJointJacobians(robot.model, world.data,
                                                 robot.to_q(y))).reshape(6, -1)[:, :robot.dof]
        centres = world._world_sphere_centres()
        v = (carried * d[:, None]).T @ J[:3].T  # (G, 3): each geometry's twist
        w = (carried * d[:, None]).T @ J[3:].T
        r = world._sphere_radii
        best = np.max(np.linalg.norm(v + np.cross(w, centres), axis=1)
                      + r * np.linalg.norm(w, axis=1))
        v, w = np.vstack([v, np.zeros(3)]), np.vstack([w, np.zeros(3)])
        c, r = np.vstack([centres, np.zeros(3)]), np.append(r, 0.0)
        for a, b in world._self_cols:
            dv, dw = v[b] - v[a], w[b] - w[a]
            best = max(best, np.linalg.norm(dv + np.cross(dw, c[b])) + r[b] * np.linalg.norm(dw))
        assert got[k] == pytest.approx(best, rel=1e-12, abs=1e-12)
        assert got[k] > 0
    np.testing.assert_allclose(chain_hands(Y, *world.chain.arrays), robot.ee_positions(Y),
                               atol=1e-12)


def _fine_samples(world: CollisionWorld, X: np.ndarray, spacing_m: float) -> np.ndarray:
    return np.vstack([world.motion_samples(a, b, resolution_m=spacing_m)
                      for a, b in itertools.pairwise(X)])


def _deepest(world: CollisionWorld, X: np.ndarray) -> tuple[bool, float]:
    """Over the configurations ``X``: does any robot geometry touch an obstacle, and how
    deep do the self pairs come into each other at most (Coal's signed distance; 0 where
    they keep apart)?"""
    gm, gd = world.geometry_model, pin.GeometryData(world.geometry_model)
    n_robot = world.robot.collision_model.ngeoms
    env = [k for k, p in enumerate(gm.collisionPairs) if p.second >= n_robot]
    own = [k for k, p in enumerate(gm.collisionPairs) if p.second < n_robot]
    data = world.model.createData()
    touched, depth = False, 0.0
    for x in X:
        pin.updateGeometryPlacements(world.model, data, gm, gd, world.robot.to_q(x))
        touched = touched or any(pin.computeCollision(gm, gd, k) for k in env)
        depth = max([depth] + [-pin.computeDistance(gm, gd, k).min_distance for k in own])
    return touched, depth


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), resolution=st.sampled_from([0.01, 0.04]),
       rows=st.integers(2, 5))
# A path whose first and third links come 1.3 mm into each other between two checks: the
# self pairs' cover measures their own motion, so at 4 cm such a graze may pass.
@example(seed=221, resolution=0.04, rows=3)
def test_certified_path_keeps_clear_with_half_the_resolution(arm: Robot, seed: int,
                                                            resolution: float,
                                                            rows: int) -> None:
    """With a margin of half the resolution, a polyline the certified check passes touches
    no obstacle anywhere along it (checked at a twentieth of the resolution without margin),
    and its self pairs, which keep no margin, come no deeper into each other than half the
    resolution (the guarantee of :meth:`CollisionWorld.motion_is_free`); one it refuses
    really comes within that margin of an obstacle, or into itself, at the place it names."""
    rng = np.random.default_rng(seed)
    boxes = [box_at(*rng.uniform(-1.0, 1.0, size=2), side=0.1, name=f"b{i}")
             for i in range(2)]
    strict = CollisionWorld(arm, boxes, margin_m=0.5 * resolution)
    plain = CollisionWorld(arm, boxes)
    # Rows around one posture: about a third of such paths are free.
    centre = rng.uniform(arm.lower, arm.upper)
    X = np.clip(centre + rng.uniform(-0.6, 0.6, size=(rows, arm.dof)), arm.lower, arm.upper)
    where = strict.path_collision(X, resolution_m=resolution, max_margin_m=0.08)
    if where is None:
        touched, depth = _deepest(plain, _fine_samples(plain, X, resolution / 20))
        assert not touched
        assert depth <= 0.5 * resolution
    else:
        i = min(int(where), rows - 2)
        x = X[i] + (where - i) * (X[i + 1] - X[i])
        assert not strict.is_free(x)


@pytest.mark.parametrize("weight", [1.0, 2.5])
def test_a_self_pairs_cover_finds_any_contact_longer_than_the_resolution(arm: Robot,
                                                                        weight: float) -> None:
    """A self pair's own cover leaves no stretch of more than the resolution (in the pair's
    own motion: ``weight`` times that in the path's measure) between two checked points, so
    a contact just longer than that is found wherever it lies, with a distance that bounds the
    gap to it exactly and with none that certifies anything. (Random motions meet such a
    graze on the UR5 about once in 4 500: too rarely to test this way.)"""
    world = CollisionWorld(arm)
    resolution = 0.01
    width = 1.02 * resolution * weight

    def at(u: float) -> tuple[float, np.ndarray]:
        return u, np.array([u, 0.0, 0.0])

    for start in np.linspace(0.05, 0.35, 97):
        def touches(q: np.ndarray, start: float = float(start)) -> bool:
            return start <= q[0] <= start + width

        def gap(q: np.ndarray, start: float = float(start)) -> float:
            return max(start - q[0], q[0] - start - width, 0.0) / weight

        for distance in (gap, lambda q: 0.0):
            hit = world._stretch_cover(weight, at, resolution, 0.0, 0.5, distance, touches)
            assert hit is not None and start <= hit <= start + width


@pytest.mark.parametrize("spheres", [False, True])
def test_certified_path_checks_open_space_sparsely(panda: Robot, spheres: bool) -> None:
    """Far from everything, margins (and the spheres' bound, where it is used) cover long
    stretches: far fewer checks than samples at the resolution, and the same verdict."""
    world = CollisionWorld(panda, sphere_bounds=spheres)
    a = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    b = a + np.array([1.0, 0.3, 0.0, 0.3, 0.0, 0.0, 0.0])
    samples = len(world.motion_samples(a, b, resolution_m=0.005))
    assert world.path_is_free(np.array([a, b]), resolution_m=0.005, max_margin_m=0.04)
    assert 0 < world.checks + world.bounds < samples / 3
    assert (world.bounds > 0) == spheres
    assert world.motion_is_free(a, b, resolution_m=0.005)


@pytest.mark.parametrize("angle", [0.07, 0.13, 0.31, 0.42])
@pytest.mark.parametrize("max_margin", [0.01, 0.08])
def test_certified_motion_finds_a_thin_wall_anywhere(arm: Robot, angle: float,
                                                     max_margin: float) -> None:
    """A 1 cm wall across the tip's arc, wherever it stands along the turn: the margins'
    balls never reach past what they certified."""
    world = CollisionWorld(arm, [wall_across_the_arc(angle)])
    x, y = np.zeros(3), np.array([0.5, 0.0, 0.0])
    assert world.is_free(x) and world.is_free(y)
    weights = np.zeros(3)
    weights[0] = world.single_joint_radii(x)[0]
    assert world.path_collision(np.array([x, y]), resolution_m=0.005, weights=weights,
                                ends_free=True, max_margin_m=max_margin) is not None
    assert world.path_collision(np.array([x, y]), resolution_m=0.005,
                                max_margin_m=max_margin) is not None


def _plain_curvature(rates: np.ndarray, radii: np.ndarray) -> float:
    a = np.abs(rates)
    before = np.cumsum(a) - a
    after = np.cumsum((a * radii)[::-1])[::-1]
    return float(np.sum(a * (2.0 * radii * before + after)))


def _plain_arc(world: CollisionWorld, X: np.ndarray, loose: np.ndarray, tight: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The direction-aware measure of a polyline, stated plainly: per tight segment its
    curvature bound, pieces enough for it (up to 24), the speeds at the pieces' ends, each
    piece's rate the smaller of the per-joint one and the speeds' mean plus the curvature's
    share; loose segments keep the per-joint measure."""
    configs: list[np.ndarray] = []
    known: dict[int, int] = {}

    def row_config(i: int) -> int:
        if i not in known:
            known[i] = len(configs)
            configs.append(X[i])
        return known[i]

    at: list[int] = []
    rates: list[np.ndarray] = []
    plans: list[tuple[np.ndarray, float, int] | None] = []
    for i in range(len(X) - 1):
        if not tight[i]:
            plans.append(None)
            continue
        d = X[i + 1] - X[i]
        curvature = _plain_curvature(d, world.motion_radii)
        pieces = (1 if loose[i] <= 0.0
                  else min(24, max(1, math.ceil(8.0 * curvature / loose[i]))))
        f = np.arange(pieces + 1) / pieces
        plans.append((f, curvature, len(at)))
        at.append(row_config(i))
        for g in f[1:-1]:
            at.append(len(configs))
            configs.append(X[i] + g * d)
        at.append(row_config(i + 1))
        rates.extend([d] * len(f))
    u = world._speed_bounds(np.array(configs), np.array(at), np.array(rates))
    rows = np.arange(len(X), dtype=float)
    out, where, arc = [X[:1]], [rows[:1]], [np.zeros(1)]
    total = 0.0
    for i, plan in enumerate(plans):
        if plan is None:
            total += loose[i]
            out.append(X[i + 1:i + 2])
            where.append(rows[i + 1:i + 2])
            arc.append(np.array([total]))
            continue
        f, curvature, first = plan
        pieces = len(f) - 1
        speed = u[first:first + pieces + 1]
        rate = np.minimum(loose[i], 0.5 * (speed[:-1] + speed[1:] + curvature / pieces))
        out.append(X[i] + f[1:, None] * (X[i + 1] - X[i]))
        where.append(i + f[1:])
        arc.append(total + np.cumsum(rate) / pieces)
        total = float(arc[-1][-1])
    return np.vstack(out), np.concatenate(arc), np.concatenate(where)


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7"])
def test_compiled_arc_is_the_plain_statement_bit_for_bit(mbm, name: str) -> None:
    """Polylines of tight and loose segments (a Cartesian line's rows, random joint paths):
    the compiled measure gives the plain statement's rows, measure and places exactly, so
    the checks land on the same configurations."""
    robot = load_builtin(name)
    world = CollisionWorld(robot, mbm["table_pick"][0].obstacles)
    rng = np.random.default_rng(12)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    for _ in range(6):
        X = np.clip(rng.uniform(lower, upper) + np.cumsum(
            rng.normal(scale=0.3, size=(int(rng.integers(2, 9)), robot.dof)), axis=0),
            lower, upper)
        loose = np.abs(np.diff(X, axis=0)) @ world.motion_radii
        tight = rng.random(len(loose)) < 0.7
        tight[0] = True
        got = world._arc(X, loose, tight)
        want = _plain_arc(world, X, loose, tight)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
    for k in (1, 5, 9, 16, 23):  # the curvature's sum, as NumPy adds 1 to 23 terms
        rates, radii = rng.normal(size=k), rng.uniform(0.1, 1.0, size=k)
        assert curvature_bound(rates, radii) == _plain_curvature(rates, radii)


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_a_polyline_that_stands_still_between_rows_keeps_its_verdict(mbm, name: str) -> None:
    """Rows repeated (a table at rest for a few samples: segments that do not move) are
    measured as standing still: the same verdict as the polyline without them, free or not,
    and the measure gains nothing on them (a repeated row once divided by a zero length)."""
    robot = load_builtin(name)
    world = CollisionWorld(robot, mbm["table_pick"][0].obstacles)
    rng = np.random.default_rng(3)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    verdicts = set()
    for _ in range(40):
        X = np.clip(rng.uniform(lower, upper) + np.cumsum(
            rng.normal(scale=0.6, size=(4, robot.dof)), axis=0), lower, upper)
        if not (world.is_free(X[0]) and world.is_free(X[-1])):
            continue
        still = np.repeat(X, [3, 1, 2, 3], axis=0)
        want = world.path_is_free(X, resolution_m=0.01)
        assert world.path_is_free(still, resolution_m=0.01) == want
        verdicts.add(want)
        loose = np.abs(np.diff(still, axis=0)) @ world.motion_radii
        _, arc, _ = world._arc(still, loose, np.ones(len(loose), dtype=bool))
        _, plain, _ = world._arc(X, np.abs(np.diff(X, axis=0)) @ world.motion_radii,
                                 np.ones(len(X) - 1, dtype=bool))
        assert arc[-1] == pytest.approx(plain[-1], rel=1e-12)
    assert verdicts == {True, False}

def _relative_points(world: CollisionWorld, x: np.ndarray) -> list[np.ndarray]:
    """Per self pair the world checks: the mover's points in the other geometry's frame."""
    points, placements = points_by_geometry(world, x)
    moving = world._moving
    out = []
    for i, j in world._self_cols:
        M = placements[moving[i]] if i < len(moving) else pin.SE3.Identity()
        out.append((points[moving[j]] - np.asarray(M.translation)) @ np.asarray(M.rotation))
    return out


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(["panda", "ur10", "ur5"]),
       single=st.booleans())
def test_self_pair_weights_bound_each_pairs_relative_motion(mbm, seed: int, name: str,
                                                            single: bool) -> None:
    """A self pair weighted w in a motion's cover moves relative to itself by at most the
    motion's measure over w between any two places of the motion (a straight motion of all
    joints measured as the cover measures it, or one joint alone by its exact radius); a pair
    of infinite weight does not move at all."""
    robot = load_builtin(name)
    world = CollisionWorld(robot, mbm["table_pick"][0].obstacles)
    rng = np.random.default_rng(seed)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    a = rng.uniform(lower, upper)
    if single:
        joint = int(rng.integers(robot.dof))
        b = a.copy()
        b[joint] = np.clip(a[joint] + rng.uniform(-0.8, 0.8), lower[joint], upper[joint])
        radius = float(world.single_joint_radii(a)[joint])
        scales = world._self_scales * np.maximum(
            1.0, radius * world._inverse_pair_radii[joint])
        f = np.linspace(0.0, 1.0, 41)
        measure = f * abs(b[joint] - a[joint]) * radius
    else:
        b = np.clip(a + rng.uniform(-1.0, 1.0, size=robot.dof), lower, upper)
        per_joint = float(np.abs(b - a) @ world.motion_radii)
        Y, s, rows = world._arc(np.array([a, b]), np.array([per_joint]), np.array([True]))
        scales = world._pair_scales(Y[1:] - Y[:-1], np.diff(s))
        if scales is None:
            scales = world._self_scales
        f = np.linspace(0.0, 1.0, 41)
        measure = np.interp(f, rows, s)
    assert np.all(scales >= world._self_scales)
    samples = [_relative_points(world, a + t * (b - a)) for t in f]
    for i in range(0, len(f), 8):
        for j in range(i + 1, len(f)):
            for q, (p, p0) in enumerate(zip(samples[j], samples[i], strict=True)):
                moved = float(np.max(np.linalg.norm(p - p0, axis=1)))
                if scales[q] == math.inf:
                    assert moved <= 1e-9
                else:
                    assert moved <= (measure[j] - measure[i]) / scales[q] + 1e-9


def test_self_pair_weights_leave_out_pairs_a_joint_does_not_move() -> None:
    """UR10's wrist pairs keep their distance while the shoulder turns: their weight for its
    single-joint motions is infinite, and a joint between a pair's geometries weighs it by
    the ratio of the joint's radius to the mover's own."""
    robot = load_builtin("ur10")
    world = CollisionWorld(robot, [])
    gm = world.geometry_model
    names = [(gm.geometryObjects[p.first].name, gm.geometryObjects[p.second].name)
             for p in list(gm.collisionPairs)[:world._n_self]]
    wrist = names.index(("forearm_link_0", "wrist_2_link_0"))
    inverse = world._inverse_pair_radii
    assert np.all(np.isinf(inverse[:3, wrist]))  # shoulder pan, lift, elbow
    assert np.all(np.isfinite(inverse[3:5, wrist]))  # wrist 1 and 2 are between
    assert np.isinf(inverse[5, wrist])  # wrist 3 carries both
    # A straight motion of the whole arm weighs the wrist pair by far more than 1.
    d = np.full((1, robot.dof), 0.1)
    scales = world._pair_scales(d, np.abs(d) @ world.motion_radii)
    assert scales is not None and scales[wrist] > 3.0


def _ur5_pair_names(world: CollisionWorld, pairs) -> set[tuple[str, str]]:
    gm = world.geometry_model
    return {(gm.geometryObjects[gm.collisionPairs[k].first].name,
             gm.geometryObjects[gm.collisionPairs[k].second].name) for k in pairs}


def test_pairs_covered_on_their_own_keep_the_verdicts() -> None:
    """The UR5's base and upper arm, and its forearm and second wrist, have pieces that
    overlap where their meshes keep millimetres apart: a motion's cover certifies each of them
    on its own. Polylines around random postures get the verdicts of the whole robot's cover
    (a refused one touches at the place named, a passed one at none of its samples at a
    twentieth of the resolution), for fewer checks."""
    robot = load_builtin("ur5")
    world = CollisionWorld(robot)
    plain = CollisionWorld(robot)
    plain._own_pairs = ()
    assert {("base_link_0", "upper_arm_link_0"),
            ("forearm_link_0", "wrist_2_link_0")} <= _ur5_pair_names(world, world._own_pairs)
    rng = np.random.default_rng(5)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    refused = passed = own_checks = plain_checks = 0
    while refused + passed < 12:
        centre = rng.uniform(lower, upper)
        X = np.clip(centre + rng.uniform(-1.0, 1.0, size=(3, robot.dof)), lower, upper)
        if not (world.is_free(X[0]) and world.is_free(X[-1])):
            continue
        before = world.checks, plain.checks
        where = world.path_collision(X, resolution_m=0.005, max_margin_m=0.04)
        assert (where is None) == (plain.path_collision(X, resolution_m=0.005,
                                                        max_margin_m=0.04) is None)
        own_checks += world.checks - before[0]
        plain_checks += plain.checks - before[1]
        if where is None:
            passed += 1
            assert np.all(world.are_free(_fine_samples(world, X, 0.005 / 20)))
        else:
            refused += 1
            i = min(int(where), len(X) - 2)
            assert not world.is_free(X[i] + (where - i) * (X[i + 1] - X[i]))
    assert refused and passed
    assert own_checks < plain_checks


def test_a_pair_covered_on_its_own_finds_its_collision() -> None:
    """A turn of the UR5's shoulder through a posture where its upper arm and base touch and
    nothing else does, both ends free: refused, as a single-joint edge and as a polyline,
    though the rest of the robot's cover leaves that pair to its own."""
    robot = load_builtin("ur5")
    world = CollisionWorld(robot)
    pair = world._own_pairs[0]
    names = _ur5_pair_names(world, [pair])
    assert names == {("base_link_0", "upper_arm_link_0")}
    rng = np.random.default_rng(0)
    touching = lambda x: {(c.first, c.second) for c in world.colliding_pairs(x)}  # noqa: E731
    c = next(x for x in rng.uniform(robot.lower, robot.upper, size=(2000, robot.dof))
             if touching(x) == names)
    ends = []
    for sign in (-1.0, 1.0):  # the lift turned each way until the pair parts, and a bit more
        x = c.copy()
        while touching(x):
            x[1] += sign * 0.01
        x[1] += sign * 0.05
        assert world.is_free(x)
        ends.append(x)
    a, b = ends
    assert world.path_collision(np.array([a, b]), resolution_m=0.005) is not None
    assert not world.single_joint_motion_is_free(a, 1, float(b[1] - a[1]),
                                                 resolution_m=0.005)
    assert world.path_collision(np.array([a, c + 1e-3, b]), resolution_m=0.005) is not None


@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_a_state_after_one_joint_turned_gets_the_full_verdict(mbm, name: str) -> None:
    """A configuration reached from a free one by turning one joint: the check that leaves
    out the self pairs that joint cannot move gives is_free's verdict, free or not, on the
    UR5 (its meshes checked) and on the UR10 made to take the same path (its pieces checked
    first)."""
    robot = load_builtin(name)
    world = CollisionWorld(robot, mbm["bookshelf_small"][0].obstacles)
    if name == "ur10":  # no pair of its own: give it one, so that its checkers are made
        assert world._pieces_first and not world._own_pairs
        world._own_pairs, world._moved = (0,), {}
    rng = np.random.default_rng(2)
    lower, upper = np.maximum(robot.lower, -math.pi), np.minimum(robot.upper, math.pi)
    verdicts = set()
    for x in rng.uniform(lower, upper, size=(400, robot.dof)):
        if not world.is_free(x):
            continue
        joint = int(rng.integers(robot.dof))
        y = x.copy()
        y[joint] = np.clip(x[joint] + rng.uniform(-0.6, 0.6), lower[joint], upper[joint])
        full = world.is_free(y)
        assert world.is_free_moved(y, joint) == full
        verdicts.add(full)
    assert verdicts == {True, False}
    assert any(checker is not None for checker in world._moved.values())
