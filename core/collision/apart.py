"""Self pairs that keep apart at every configuration within the limits, proved so: a world
need not check them.

A self pair's relative placement depends only on the joints that carry one of its two
geometries and not the other (those carrying both move them together). Where there are one or
two such joints, the whole box of their values within the limits is covered: a configuration
where the pair is ``d`` apart (a lower bound: Coal's distance between convex pieces that hold
the meshes, :mod:`core.collision.hulls`) certifies every configuration whose joint values
differ by ``delta`` with ``sum_j rho_j |delta_j| < d``, where ``rho_j`` bounds how far any point
of the geometry that joint j carries is from j's axis (the joint offsets down the chain to
the geometry, then the geometry's bounding sphere; 1 for a sliding joint). Boxes are halved,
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

import numpy as np
import pinocchio as pin

from core.collision.hulls import mesh_pieces, per_collision_model
from core.collision.pairs import plain_geometry_data

if TYPE_CHECKING:
    from core.model.robot import Robot

__all__ = ["apart_pairs"]

#: A pair that comes this close (m) anywhere in the box is kept.
MIN_GAP_M = 1e-3
#: Distances measured per pair before it is kept unproved.
MAX_EVALUATIONS = 3000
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


def _radius(robot: Robot, joint: int, below: list[int], reach: float) -> float:
    """How far a point ``reach`` from the origin of the last joint of ``below`` (the chain
    from ``joint``'s child down, nearest first) can be from ``joint``'s axis."""
    if robot.joint_kinds[joint - 1].value == "prismatic":
        return 1.0
    model, total = robot.model, reach
    for m in below:
        total += float(np.linalg.norm(model.jointPlacements[m].translation))
        if robot.joint_kinds[m - 1].value == "prismatic":
            total += max(abs(robot.lower[m - 1]), abs(robot.upper[m - 1]))
    return total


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


def _proved_apart(robot: Robot, i: int, k: int, lower: np.ndarray, upper: np.ndarray,
                  budget: list[int], pieces: dict[int, list[Any]]) -> bool:
    """Does the self pair of geometries ``i``, ``k`` keep apart everywhere in the box?
    ``budget``: the robot's distances left (one item, counted down); ``pieces``: the
    geometries' convex pieces so far."""
    model, geom = robot.model, robot.collision_model
    up_i = _ancestors(model, geom.geometryObjects[i].parentJoint)
    up_k = _ancestors(model, geom.geometryObjects[k].parentJoint)
    only_i = [j for j in up_i if j not in up_k]
    only_k = [j for j in up_k if j not in up_i]
    joints = only_i + only_k
    if not 1 <= len(joints) <= 2:
        return False
    rho = []
    for chain, g in ((only_i, i), (only_k, k)):
        reach = _reach(geom.geometryObjects[g])
        for n, j in enumerate(chain):
            # The joints below j down to the geometry's own: chain[:n], nearest first.
            rho.append(_radius(robot, j, chain[:n], reach))
    columns = [j - 1 for j in joints]
    rho_arr = np.array(rho)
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
    budget, pieces = [ROBOT_EVALUATIONS], dict[int, list[Any]]()
    found = frozenset(
        (p.first, p.second) for p in geom.collisionPairs
        if _proved_apart(robot, p.first, p.second, lower, upper, budget, pieces))
    with _lock:
        proofs.append((lower, upper, found))
    return found


def _proofs(geom: pin.GeometryModel
            ) -> list[tuple[np.ndarray, np.ndarray, frozenset[tuple[int, int]]]]:
    """The proofs kept for the collision model ``geom``: the limits each was made within and
    the pairs it found apart (kept as the model's hulls and pieces are)."""
    return per_collision_model(geom, "apart", list)
