"""The maps of self pairs two turning joints apart: where a map certifies an angle, the pair's
meshes keep apart unless the turned geometry's rest touches; the worlds that use the maps give
the meshes' verdicts, for states and certified motions alike."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import core.collision.revolved as revolved
from core.collision import CollisionWorld
from core.collision.hulls import loose_pairs
from core.model.kinematics import Chain
from core.model.scene import Box, Cylinder, Pose
from robots.builtin import load_builtin


def _scene() -> list:
    return [Box(name="table", pose=Pose(position=[0.5, 0.0, 0.1]), size=[0.5, 0.8, 0.04]),
            Cylinder(name="post", pose=Pose(position=[0.0, 0.5, 0.4]), radius=0.05,
                     length=0.8)]


def _name(robot, g: int) -> str:
    return robot.collision_model.geometryObjects[g].name


def test_the_ur_arms_close_pairs_are_mapped_and_the_other_arms_are_not() -> None:
    """The UR5's base is swept about its first joint (its cable outlet left out as a rest)
    and mapped over the shoulder's lift; its second wrist about its own joint, over the first
    wrist; the UR10's second wrist too (checked on pieces: a map without a rest). The Panda
    and the xArm7 have no pair near at most postures."""
    robot = load_builtin("ur5")
    maps = revolved.revolved_pairs(robot, loose_pairs(robot))
    turned = {_name(robot, m.turned): m for m in maps.values()}
    assert set(turned) == {"base_link_0", "wrist_2_link_0"}
    base, wrist = turned["base_link_0"], turned["wrist_2_link_0"]
    assert robot.joint_names[base.column] == "shoulder_lift_joint"
    assert robot.joint_names[wrist.column] == "wrist_1_joint"
    assert base.rest is not None and 0 < base.rest.num_tris < 0.1 * 578
    assert base.covered > 0.9 and wrist.covered > 0.5
    world = CollisionWorld(robot)
    assert len(world._revolved) == 2
    ur10 = load_builtin("ur10")
    world = CollisionWorld(ur10)
    assert world._pieces_first
    assert [(_name(ur10, m.turned), ur10.joint_names[m.column], m.rest)
            for _, m in world._revolved] == [("wrist_2_link_0", "wrist_1_joint", None)]
    for name in ("panda", "xarm7"):
        assert CollisionWorld(load_builtin(name))._revolved == (), name


def test_where_a_map_certifies_the_pairs_meshes_touch_only_through_the_rest() -> None:
    """At random postures whose mapped angle lies inside a certified interval, those near
    the intervals' ends among them, the pair's meshes touch only where the rest's triangles
    do (the rest is part of the mesh: then both touch); elsewhere, inside, they keep apart."""
    robot = load_builtin("ur5")
    model, geom = robot.model, robot.collision_model
    data, gdata = model.createData(), pin.GeometryData(geom)
    world = CollisionWorld(robot)
    rng = np.random.default_rng(5)
    lower, upper = robot.limits_around(robot.reference)
    touched = 0
    for k, mapped in world._revolved:
        pair = next(n for n, p in enumerate(geom.collisionPairs)
                    if {p.first, p.second} == {mapped.first, mapped.second})
        ends = np.array(mapped.starts + mapped.ends)
        for n, x in enumerate(rng.uniform(lower, upper, size=(1500, robot.dof))):
            # Half of them within a few thousandths of a radian of an interval's end.
            if n % 2:
                x[mapped.column] = rng.choice(ends) + rng.uniform(-0.003, 0.003)
            if mapped.slack(float(x[mapped.column])) <= 0.0:
                continue
            pin.updateGeometryPlacements(model, data, geom, gdata, robot.to_q(x))
            meshes = pin.computeCollision(geom, gdata, pair)
            if meshes:
                touched += 1
                assert mapped.rest is not None
                q = robot.to_q(x)
                pin.updateGeometryPlacements(model, data, world._mapped_model,
                                             world._mapped_data, q)
                assert pin.computeCollision(world._mapped_model, world._mapped_data,
                                            world._rest_pairs[k])
    # The base's outlet does reach the upper arm inside the map: the rest is needed.
    assert touched > 0


@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_worlds_with_maps_give_the_meshes_verdicts(name: str) -> None:
    """Among obstacles, with and without a safety margin: the same verdicts with the maps as
    without, at random postures (free and colliding) and a lattice step away from free ones
    (:meth:`is_free_moved`), on the meshes (UR5) and on pieces first (UR10)."""
    robot = load_builtin(name)
    rng = np.random.default_rng(11)
    lower, upper = robot.limits_around(robot.reference)
    for margin in (0.0, 0.02):
        mapped = CollisionWorld(robot, _scene(), margin_m=margin)
        plain = CollisionWorld(robot, _scene(), margin_m=margin, revolved=False)
        assert mapped._revolved and not plain._revolved
        verdicts = []
        for x in rng.uniform(lower, upper, size=(800, robot.dof)):
            free = mapped.is_free(x)
            assert free == plain.is_free(x)
            verdicts.append(free)
            if free:
                joint = int(rng.integers(robot.dof))
                y = x.copy()
                y[joint] += rng.choice([-0.1, 0.1])
                assert mapped.is_free_moved(y, joint) == plain.is_free(y)
        assert 80 < sum(verdicts) < 720


@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_certified_motions_with_maps_agree_and_keep_clear(name: str) -> None:
    """Straight motions and polylines: the same verdicts with the maps as without, and every
    motion the mapped world certifies keeps clear at samples 2 mm apart."""
    robot = load_builtin(name)
    mapped = CollisionWorld(robot, _scene())
    plain = CollisionWorld(robot, _scene(), revolved=False)
    rng = np.random.default_rng(3)
    lower, upper = robot.limits_around(robot.reference)
    starts = [x for x in rng.uniform(lower, upper, size=(200, robot.dof))
              if plain.is_free(x)][:60]
    freed = 0
    for a in starts:
        d = rng.standard_normal(robot.dof)
        b = np.clip(a + 0.4 * d / np.linalg.norm(d), lower, upper)
        verdict = mapped.path_is_free(np.array([a, b]), resolution_m=0.01)
        assert verdict == plain.path_is_free(np.array([a, b]), resolution_m=0.01)
        polyline = np.linspace(a, b, 6)
        assert (mapped.path_is_free(polyline, resolution_m=0.005)
                == plain.path_is_free(polyline, resolution_m=0.005))
        if verdict:
            freed += 1
            samples = plain.motion_samples(a, b, resolution_m=0.002)
            assert all(plain.is_free(y) for y in samples)
    assert freed > 10


def test_maps_are_made_once_and_not_reused_for_wider_limits(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A second world reuses the robot's maps; a robot with narrower limits too; one with
    wider limits gets its own."""
    robot = load_builtin("ur5")
    CollisionWorld(robot)
    made = []
    original = revolved._mapped

    def counted(*args):
        made.append(args[2:])
        return original(*args)

    monkeypatch.setattr(revolved, "_mapped", counted)
    CollisionWorld(robot)
    narrow = dataclasses.replace(robot, lower=robot.reference - 0.5,
                                 upper=robot.reference + 0.5)
    CollisionWorld(narrow)
    assert made == []
    kept = revolved.per_collision_model(robot.collision_model, "revolved", list)
    before = list(kept)
    kept.clear()
    try:
        CollisionWorld(narrow)
        assert len(made) == 2
        CollisionWorld(robot)  # the narrow maps do not stand for the whole range
        assert len(made) == 4
    finally:
        kept[:] = before


def test_a_motion_the_map_holds_is_still_refused_where_the_rest_touches() -> None:
    """The base's outlet swept into the upper arm by the first joint alone: the shoulder's
    lift does not move, so the map holds the whole motion, and its rest's cover finds the
    contact (as the world without maps does)."""
    robot = load_builtin("ur5")
    mapped = CollisionWorld(robot)
    plain = CollisionWorld(robot, revolved=False)
    base = next(m for _, m in mapped._revolved if _name(robot, m.turned) == "base_link_0")
    rng = np.random.default_rng(8)
    lower, upper = robot.limits_around(robot.reference)
    found = 0
    for x in rng.uniform(lower, upper, size=(4000, robot.dof)):
        if base.slack(float(x[base.column])) <= 0.0 or mapped.is_free(x):
            continue
        if [p.second for p in plain.colliding_pairs(x)] != [_name(robot, base.other)]:
            continue  # only the base and the upper arm touch
        # Free postures on either side, the first joint turned alone.
        sides = []
        for sign in (-1.0, 1.0):
            for turn in np.arange(0.05, 1.5, 0.05):
                y = x.copy()
                y[0] += sign * turn
                if plain.is_free(y):
                    sides.append(y)
                    break
        if len(sides) < 2:
            continue
        motion = np.array(sides)
        assert not plain.path_is_free(motion, resolution_m=0.01)
        assert not mapped.path_is_free(motion, resolution_m=0.01)
        found += 1
        if found == 3:
            break
    assert found == 3


@pytest.mark.parametrize("name", ["ur5", "ur10"])
def test_outside_its_intervals_a_mapped_pair_is_still_checked(name: str) -> None:
    """Postures where a mapped pair touches, its angle outside the map's intervals: refused.
    The UR10's forearm never touches its second wrist without touching its third too, so
    the robot is taken with the pairs that touch with the mapped one left unchecked (as an
    SRDF may leave them): the mapped pair's own check decides, as a state and a lattice step
    into it (on the meshes for the UR5, after the pieces for the UR10)."""
    robot = load_builtin(name)
    rng = np.random.default_rng(4)
    lower, upper = robot.limits_around(robot.reference)
    model, geom = robot.model, robot.collision_model
    data, gdata = model.createData(), pin.GeometryData(geom)
    for _, mapped in CollisionWorld(robot)._revolved:
        pair = next(n for n, p in enumerate(geom.collisionPairs)
                    if {p.first, p.second} == {mapped.first, mapped.second})
        gaps = [(a, b) for a, b in zip((lower[mapped.column], *mapped.ends),
                                       (*mapped.starts, upper[mapped.column]), strict=True)
                if b > a]
        if not gaps:
            continue  # (the UR5's base: its whole range certified)
        touching = []
        for x in rng.uniform(lower, upper, size=(20000, robot.dof)):
            a, b = gaps[int(rng.integers(len(gaps)))]
            x[mapped.column] = rng.uniform(a, b)
            pin.computeCollisions(model, data, geom, gdata, robot.to_q(x), False)
            if gdata.collisionResults[pair].isCollision():
                touching.append((x, [n for n, r in enumerate(gdata.collisionResults)
                                     if r.isCollision() and n != pair]))
            if len(touching) == 5:
                break
        assert len(touching) == 5
        alone = geom.copy()
        for n in sorted({n for _, others in touching for n in others}, reverse=True):
            alone.removeCollisionPair(geom.collisionPairs[n])
        world = CollisionWorld(dataclasses.replace(robot, collision_model=alone))
        k = next(k for k, m in world._revolved if m.column == mapped.column)
        moving = next(j for j in range(robot.dof)
                      if j != mapped.column and world._pair_radii[j, k] > 0.0)
        for x, _ in touching:
            assert not world.is_free(x)
            assert not world.is_free_moved(x, moving)


def _inside_stack(stack, points: np.ndarray) -> np.ndarray:
    """Per point (joint frame): inside some cylinder of the stack."""
    inside = np.zeros(len(points), dtype=bool)
    for shape, placement in stack:
        local = (points - np.asarray(placement.translation)) @ np.asarray(placement.rotation)
        inside |= ((np.abs(local[:, 2]) <= shape.halfLength + 1e-12)
                   & (np.hypot(local[:, 0], local[:, 1]) <= shape.radius + 1e-12))
    return inside


def test_the_stack_holds_every_triangle_it_takes() -> None:
    """Points drawn on the triangles a stack takes (within its core radius), corners and
    edges included, lie inside its cylinders, for every way the UR5's near pairs are swept
    and every core radius tried; the triangles left out are the rest's."""
    robot = load_builtin("ur5")
    chain = Chain.of(robot)
    rng = np.random.default_rng(6)
    swept = 0
    for first, second in revolved.near_pairs(robot) | loose_pairs(robot):
        for sweep in revolved._sweeps(robot, chain, first, second):
            obj = robot.collision_model.geometryObjects[sweep.geometry]
            placed = (sweep.local @ np.asarray(obj.placement.rotation).T
                      + np.asarray(obj.placement.translation))
            for q in revolved.CORE_QUANTILES:
                core = float(np.quantile(sweep.radius, q))
                taken = sweep.triangles[sweep.radius <= core]
                weights = rng.dirichlet([0.3, 0.3, 0.3], size=len(taken))  # near edges too
                corners = placed[taken]
                points = np.concatenate([np.einsum("tk,tkd->td", weights, corners),
                                         corners.reshape(-1, 3)])
                assert _inside_stack(sweep.stack(core), points).all()
                swept += 1
    assert swept >= 6


def test_a_flat_mesh_gets_slabs_and_one_on_the_axis_none() -> None:
    """A mesh flat across the axis (every corner at one height) still gets cylinders of
    some thickness that hold it; a mesh on the axis itself sweeps nothing (no stack, no
    map), rather than a zero-radius shape."""
    z = np.array([0.0, 0.0, 1.0])
    flat = np.array([[0.1, 0.0, 0.2], [0.0, 0.1, 0.2], [-0.1, 0.0, 0.2], [0.0, -0.1, 0.2]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    sweep = revolved._Sweep.around(0, 1, 2, np.zeros(3), z, flat, flat, triangles)
    stack = sweep.stack(float(sweep.radius.max()))
    assert stack and all(shape.halfLength > 0.0 for shape, _ in stack)
    assert _inside_stack(stack, flat).all()
    line = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.1], [0.0, 0.0, 0.2]])
    sweep = revolved._Sweep.around(0, 1, 2, np.zeros(3), z, line, line, np.array([[0, 1, 2]]))
    assert sweep.stack(float(sweep.radius.max())) == []
