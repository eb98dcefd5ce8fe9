"""Self pairs that keep apart at every configuration within the limits, proved so: a world
need not check them.

A self pair's relative placement depends only on the joints that carry one of its two
geometries and not the other (those carrying both move them together). Where there are one or
two such joints, the whole box of their values within the limits is covered: a configuration
where the pair is ``d`` apart (a lower bound: Coal's distance between convex pieces that hold
the meshes, :mod:`core.collision.hulls`) certifies every configuration whose joint values
differ by ``delta`` with ``sum_j rho_j |delta_j| < d``, where ``rho_j`` bounds how fast joint j
moves the pair's nearest points: how far the points of the geometry it carries are from its
axis (the joint offsets down the chain to the geometry, then the geometry's bounding sphere),
or, where less, how far the other geometry's are plus ``d`` (up the chain and down the other
side); 1 for a sliding joint. Boxes are halved,
the longest first, until every one is certified; a pair that comes within
:data:`MIN_GAP_M` somewhere, or that needs more than :data:`MAX_EVALUATIONS` distances, is kept;
so is every pair after a robot's first :data:`ROBOT_EVALUATIONS` (a robot of many close pairs
costs its first world a bounded time, about 0.6 s).

MoveIt's setup assistant marks such pairs "Never" from random samples, which may miss a rare
contact; here a pair is dropped only with the cover that proves it. On the UR arms the flange's
geometry (``ee_link``) and the second wrist keep 1.6-2 cm apart through a whole turn of the
last joint, yet their bounding spheres overlap, so before this every configuration's sphere
bound was zero there and each motion check fell to Coal.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from core.collision.hulls import mesh_pieces, per_collision_model, robot_pieces
from core.collision.pairs import plain_geometry_data
from core.model.kinematics import Chain

if TYPE_CHECKING:
    from core.model.robot import Robot

__all__ = ["apart_pairs"]

#: A pair that comes this close (m) anywhere in the box is kept.
MIN_GAP_M = 1e-3
#: Distances measured per pair before it is kept unproved.
MAX_EVALUATIONS = 5000
#: Distances measured per robot, all its pairs together.
ROBOT_EVALUATIONS = 20000
#: Taken off Coal's distances before they certify (m), as in the world's cover.
_SLACK_M = 1e-5

#: Guards the lists of proofs kept per collision model.
_lock = threading.Lock()


def _ancestors(model: pin.Model, joint: int) -> list[int]:
    """``joint`` and the joints above it, nearest first (the universe, 0, left out)."""
    out = []
    while joint > 0:
        out.append(joint)
        joint = model.parents[joint]
    return out


def _travel(robot: Robot, joint: int) -> float:
    """How far ``joint`` can shift what it carries: its stroke if it slides, else 0."""
    if robot.joint_kinds[joint - 1].value != "prismatic":
        return 0.0
    return max(abs(float(robot.lower[joint - 1])), abs(float(robot.upper[joint - 1])))


def _offset(robot: Robot, joint: int) -> float:
    """How far ``joint``'s origin is from its parent joint's."""
    return float(np.linalg.norm(robot.model.jointPlacements[joint].translation))


def _radius(robot: Robot, chain: list[int], n: int, reach: float,
            other: list[int], other_reach: float) -> tuple[float, float]:
    """How fast (m/rad, or 1 where it slides) joint ``chain[n]`` can move one geometry of a
    pair relative to the other, two ways: ``chain``, the joints carrying one and not the
    other (nearest to it first), ``reach`` its reach from its own joint's origin; ``other``
    and ``other_reach``, the same for the other geometry.

    First, how far this side's points can be from the joint's axis: turning the joint moves
    them that fast. Second, the same for the other side's points: seen from this side, they
    turn the opposite way about the same axis, and the pair's nearest points are ``d`` apart,
    so the joint moves this side's nearest point at most that plus ``d`` times the turn.
    A point's distance from the axis is at most its distance from the joint's origin, bounded
    along the chain by the joints' offsets and strokes: down to this side's geometry, or up to
    the joints' common parent and down the other side."""
    joint = chain[n]
    if robot.joint_kinds[joint - 1].value == "prismatic":
        return 1.0, 1.0
    below = reach + sum(_offset(robot, m) + _travel(robot, m) for m in chain[:n])
    # Up: each offset from here to the common parent, and the strokes of the joints above
    # (they carry this joint's origin); then down the other side, every joint of it.
    above = (sum(_offset(robot, m) for m in chain[n:])
             + sum(_travel(robot, m) for m in chain[n + 1:])
             + sum(_offset(robot, m) + _travel(robot, m) for m in other) + other_reach)
    return below, above


def _points(obj: Any) -> np.ndarray:
    """Points ``(P, 3)`` whose hull holds the geometry, in its joint's frame: a mesh's
    vertices, else the corners of its bounding box."""
    shape = obj.geometry
    if isinstance(shape, coal.ConvexBase):
        local = np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    elif isinstance(shape, coal.BVHModelBase):
        local = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    else:
        shape.computeLocalAABB()
        lo, hi = (np.asarray(shape.aabb_local.min_, dtype=float),
                  np.asarray(shape.aabb_local.max_, dtype=float))
        local = np.array([[(lo, hi)[b >> m & 1][m] for m in range(3)] for b in range(8)])
    return local @ np.asarray(obj.placement.rotation).T + np.asarray(obj.placement.translation)


def _from_axis(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    """The largest distance of ``points`` from the line through ``origin`` along the unit
    ``axis``."""
    rel = points - origin
    return float(np.max(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1),
                        initial=0.0))


def _reach(obj: Any) -> float:
    """Distance from the geometry's joint origin to its farthest point, by its bounding
    sphere."""
    shape = obj.geometry
    shape.computeLocalAABB()
    centre = obj.placement.act(np.asarray(shape.aabb_center, dtype=float))
    return float(np.linalg.norm(centre)) + float(shape.aabb_radius)


def _pair_model(geom: pin.GeometryModel, i: int, k: int,
                pieces: dict[int, list[Any]]) -> pin.GeometryModel:
    """Geometries ``i`` and ``k`` alone, meshes as their convex pieces (kept in ``pieces``
    by geometry), every piece of one paired with every piece of the other."""
    out = pin.GeometryModel()
    sides = []
    for g in (i, k):
        obj = geom.geometryObjects[g]
        if g not in pieces:
            pieces[g] = mesh_pieces(obj.geometry) or [obj.geometry]
        shapes = pieces[g]
        sides.append([out.addGeometryObject(pin.GeometryObject(
            f"{obj.name}#{n}", obj.parentJoint, obj.parentFrame, obj.placement, shape))
            for n, shape in enumerate(shapes)])
    for a in sides[0]:
        for b in sides[1]:
            out.addCollisionPair(pin.CollisionPair(a, b))
    return out


def _speeds(robot: Robot, i: int, k: int, axes: np.ndarray | None
            ) -> tuple[list[int], np.ndarray, np.ndarray] | None:
    """For the self pair of geometries ``i``, ``k``: the columns of the joints that move one
    relative to the other, and per joint its two speed bounds (:func:`_radius`); None unless
    there are one or two such joints. ``axes``: per joint its axis in its own frame (the
    robot's :class:`~core.model.kinematics.Chain`), None where unknown."""
    model, geom = robot.model, robot.collision_model
    up_i = _ancestors(model, geom.geometryObjects[i].parentJoint)
    up_k = _ancestors(model, geom.geometryObjects[k].parentJoint)
    only_i = [j for j in up_i if j not in up_k]
    only_k = [j for j in up_k if j not in up_i]
    joints = only_i + only_k
    if not 1 <= len(joints) <= 2:
        return None
    objects = geom.geometryObjects[i], geom.geometryObjects[k]
    reach_i, reach_k = _reach(objects[0]), _reach(objects[1])
    rho = [_radius(robot, only_i, n, reach_i, only_k, reach_k) for n in range(len(only_i))]
    rho += [_radius(robot, only_k, n, reach_k, only_i, reach_i) for n in range(len(only_k))]
    own, other = np.array([r[0] for r in rho]), np.array([r[1] for r in rho])
    if axes is not None:
        # Where a geometry is fixed to the turning joint itself, or to the parent of the top
        # joint on the other side, its points keep their distances from that joint's axis:
        # measured, rather than bounded along the chain.
        slot = 0
        for chain, obj, other_chain, other_obj in ((only_i, objects[0], only_k, objects[1]),
                                                   (only_k, objects[1], only_i, objects[0])):
            for n, j in enumerate(chain):
                if robot.joint_kinds[j - 1].value != "prismatic":
                    if n == 0:
                        own[slot + n] = min(own[slot + n],
                                            _from_axis(_points(obj), np.zeros(3), axes[j]))
                    if n == len(chain) - 1 and not other_chain:
                        placement = model.jointPlacements[j]
                        other[slot + n] = min(other[slot + n], _from_axis(
                            _points(other_obj), np.asarray(placement.translation),
                            np.asarray(placement.rotation) @ axes[j]))
            slot += len(chain)
    return [j - 1 for j in joints], own, other


def _proved_apart(robot: Robot, i: int, k: int, lower: np.ndarray, upper: np.ndarray,
                  budget: list[int], pieces: dict[int, list[Any]],
                  axes: np.ndarray | None) -> bool:
    """Does the self pair of geometries ``i``, ``k`` keep apart everywhere in the box?
    ``budget``: the robot's distances left (one item, counted down); ``pieces``: the
    geometries' convex pieces so far; ``axes``: as for :func:`_speeds`."""
    speeds = _speeds(robot, i, k, axes)
    if speeds is None:
        return False
    columns, own, other = speeds
    model, geom = robot.model, robot.collision_model
    pair = _pair_model(geom, i, k, pieces)
    data, gdata = model.createData(), plain_geometry_data(pair)
    x = np.array(robot.reference, dtype=float)

    def distance(values: np.ndarray) -> float:
        x[columns] = values
        pin.updateGeometryPlacements(model, data, pair, gdata, robot.to_q(x))
        return min(pin.computeDistance(pair, gdata, p).min_distance
                   for p in range(len(pair.collisionPairs))) - _SLACK_M

    lo, hi = lower[columns], upper[columns]
    boxes = [(0.5 * (lo + hi), 0.5 * (hi - lo))]
    evaluations = 0
    while boxes:
        centre, half = boxes.pop()
        evaluations += 1
        budget[0] -= 1
        if evaluations > MAX_EVALUATIONS or budget[0] < 0:
            return False
        d = distance(centre)
        if d <= MIN_GAP_M:
            return False
        # While the pair is nearer than d, each joint moves it apart or together at most
        # at the lesser of its two speeds; to touch, it must close all of d.
        rho_arr = np.minimum(own, other + d)
        if float(rho_arr @ half) < d:
            continue
        axis = int(np.argmax(rho_arr * half))
        step = np.zeros_like(half)
        step[axis] = 0.5 * half[axis]
        smaller = half.copy()
        smaller[axis] *= 0.5
        boxes.append((centre - step, smaller))
        boxes.append((centre + step, smaller))
    return True


def apart_pairs(robot: Robot) -> frozenset[tuple[int, int]]:
    """The self pairs ``(first, second)`` of the robot's collision model proved to keep apart
    at every configuration within its limits (one turn for continuous joints). Found once per
    collision model and limits (a robot whose limits lie within those already proved reuses
    them)."""
    geom = robot.collision_model
    lower, upper = robot.limits_around(robot.reference)
    proofs = _proofs(geom)
    with _lock:
        for lo, hi, found in proofs:
            if np.all(lower >= lo) and np.all(upper <= hi):
                return found
    # The pieces the robot's worlds use where it has them (the same split), made once.
    own = robot_pieces(robot) or ()
    budget = [ROBOT_EVALUATIONS]
    pieces = {g: list(p) for g, p in enumerate(own) if p is not None}
    chain = Chain.of(robot)
    axes = None if chain is None else chain.axes
    found = frozenset(
        (p.first, p.second) for p in geom.collisionPairs
        if _proved_apart(robot, p.first, p.second, lower, upper, budget, pieces, axes))
    with _lock:
        proofs.append((lower, upper, found))
    return found


def _proofs(geom: pin.GeometryModel
            ) -> list[tuple[np.ndarray, np.ndarray, frozenset[tuple[int, int]]]]:
    """The proofs kept for the collision model ``geom``: the limits each was made within and
    the pairs it found apart (kept as the model's hulls and pieces are)."""
    return per_collision_model(geom, "apart", list)
