"""What a collision world derives once from its geometry for the bounds that certify
motions: each robot geometry's bounding sphere, how far any robot point can move per unit of
joint motion (:func:`displacement_radii`), which joints carry which geometry, how the self
pairs move relative to each other, and the arrays the compiled sphere bounds take.

The world (:mod:`core.collision.state`) builds one :class:`SphereLayout` when it is made; the
certified cover of motions (:mod:`core.collision.cover`) and the clearance bounds read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from core.collision._kernels import pack_clearance
from core.collision.solids import nested_at_reference, robot_inner_spheres
from core.collision.spheres import (
    ObstaclePrimitives,
    obstacle_primitives,
    robot_spheres,
    solid_primitives,
)
from core.model.kinematics import Chain
from core.model.robot import JointKind, Robot

__all__ = ["EXACT_MAX_TRIANGLES", "SphereLayout", "cheap_distance", "displacement_radii",
           "geometry_axis_radii", "self_margin_factor", "self_pair_radii", "sphere_layout"]

#: Triangle meshes up to this size count as cheap to measure (:func:`cheap_distance`).
EXACT_MAX_TRIANGLES = 2000


@dataclass(frozen=True, eq=False)
class SphereLayout:
    """See :func:`sphere_layout`. Columns are the moving robot geometries, in model order."""

    sphere_centres: dict[int, np.ndarray]  # each robot geometry's sphere, own frame
    sphere_radius: dict[int, float]
    motion_radii: np.ndarray  # (dof,) read-only, see displacement_radii
    carried: np.ndarray  # (dof, columns): which joints carry each moving geometry
    sphere_radii: np.ndarray  # (columns,)
    self_cols: np.ndarray  # (self pairs, 2): columns, the more-carried (mover) second
    sphere_joints: list[int]  # the joints that carry moving geometry, sorted
    sphere_slot: np.ndarray  # (columns,): each column's place in sphere_joints
    sphere_local: np.ndarray  # (columns, 3): sphere centres in their joint's frame
    env_robot: np.ndarray  # per robot-obstacle pair: the robot geometry's column
    env_obstacle: np.ndarray  # per robot-obstacle pair: the obstacle's index
    obstacles: ObstaclePrimitives
    self_factor: float  # see self_margin_factor
    pair_radii: np.ndarray | None  # (dof, self pairs), see self_pair_radii; serial chains
    chain: Chain | None
    direction_aware: bool
    radii_arrays: tuple[np.ndarray, ...] | None  # what the single-joint radii take (chains)
    bound_arrays: tuple[np.ndarray, np.ndarray] | None  # what the clearance bounds take
    exact: bool  # Coal's distances stand in for margin checks (see cheap_distance)
    # The spheres inside the robot's closed meshes as the same kernels take them, with the
    # solid obstacles alone (core.collision.solids); None without such meshes (or a chain).
    solid_arrays: tuple[np.ndarray, np.ndarray] | None = None
    solid_pairs: np.ndarray | None = None  # the world's number of each pair they hold


def cheap_distance(shape: Any) -> bool:
    """Does Coal measure distances to ``shape`` about as fast as it checks it? Solids
    (primitives, convex shapes) and small triangle meshes do; a planned motion's midpoint
    then costs a few distances, as a margin check costs one check. Measured: UR5 meshes
    (450-1200 triangles) plan as fast or faster with distances, xArm7 meshes (3700-8000)
    two to three times slower. Octrees keep the margin checks (a distance there walks the
    cloud's cells; not measured)."""
    import coal

    if isinstance(shape, coal.OcTree):
        return False
    triangles = getattr(shape, "num_tris", None)
    return triangles is None or triangles <= EXACT_MAX_TRIANGLES


def self_margin_factor(model: pin.Model, geom: pin.GeometryModel, n_self: int) -> float:
    """How much margin a self pair needs per unit of certified displacement.

    When one geometry of every self pair is carried by all the joints that carry the other
    (a serial chain: the joints between the two move only the farther one), the farther
    one's motion relative to the nearer is bounded like any point's motion: factor 1.
    Otherwise both may move towards each other: factor 2.
    """

    def joints(g: int) -> set[int]:
        out, j = set(), geom.geometryObjects[g].parentJoint
        while j > 0:
            out.add(j)
            j = model.parents[j]
        return out

    for pair in list(geom.collisionPairs)[:n_self]:
        a, b = joints(pair.first), joints(pair.second)
        if not (a <= b or b <= a):
            return 2.0
    return 1.0


def displacement_radii(robot: Robot, sphere_centres: dict[int, np.ndarray],
                       sphere_radius: dict[int, float]) -> np.ndarray:
    """Per joint, a bound on how far any robot point is from that joint's axis (m/rad).

    A robot point moves by at most ``sum_k radii[k] * |dx_k|`` when the joint coordinates
    change by ``dx`` along a straight line (revolute and continuous joints: radius times
    angle; prismatic joints: the displacement itself, so radius 1). The radius bounds the
    distance from the joint origin to every point of the geometries it carries, by the
    triangle inequality over the joint placements down the chain, any configuration: the
    largest of :func:`geometry_axis_radii` over the geometries.
    """
    return _joint_radii(robot, geometry_axis_radii(robot, sphere_centres, sphere_radius))


def _joint_radii(robot: Robot, axis_radii: np.ndarray) -> np.ndarray:
    """:func:`displacement_radii` from :func:`geometry_axis_radii`'s table (read-only)."""
    out = np.array([1.0 if robot.joint_kinds[k] is JointKind.PRISMATIC
                    else float(np.max(axis_radii[k], initial=0.0)) for k in range(robot.dof)])
    out.flags.writeable = False
    return out


def geometry_axis_radii(robot: Robot, sphere_centres: dict[int, np.ndarray],
                        sphere_radius: dict[int, float]) -> np.ndarray:
    """``(dof, geometries)``: per joint and robot geometry, a bound on how far the
    geometry's points are from the joint's axis at any configuration (m/rad; 1 for a
    prismatic joint, 0 where the joint does not carry the geometry): the distance from the
    geometry's own joint to its bounding sphere, plus the lengths of the joint placements up
    the chain (and the travel of prismatic joints on the way), by the triangle inequality."""
    model, geom = robot.model, robot.collision_model
    travel = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        if robot.joint_kinds[j - 1] is JointKind.PRISMATIC:
            travel[j] = max(abs(robot.lower[j - 1]), abs(robot.upper[j - 1]))
    out = np.zeros((robot.dof, geom.ngeoms))
    for g, obj in enumerate(geom.geometryObjects):
        centre = obj.placement.act(sphere_centres[g])
        r = float(np.linalg.norm(centre)) + sphere_radius[g]
        j = obj.parentJoint
        while j > 0:
            out[j - 1, g] = 1.0 if robot.joint_kinds[j - 1] is JointKind.PRISMATIC else r
            r = (float(np.linalg.norm(model.jointPlacements[j].translation)) + travel[j]) + r
            j = model.parents[j]
    return out


def self_pair_radii(robot: Robot, moving: list[int],
                    self_cols: np.ndarray, carried: np.ndarray,
                    axis_radii: np.ndarray) -> np.ndarray:
    """``(dof, self pairs)``: per joint and self pair, how far the pair's mover (the geometry
    more joints carry, the second of ``self_cols``) moves relative to the other geometry per
    unit of that joint's motion, at any configuration: its distance from the joint's axis
    (``axis_radii``, :func:`geometry_axis_radii`) where the joint carries the mover and not
    the other geometry, else 0 (the joint moves both alike, or neither). On a serial chain
    (self margin factor 1) the pair's relative displacement along a straight motion ``dx``
    is at most ``sum_k radii[k, q] * |dx_k|``."""
    fixed = len(moving)
    out = np.zeros((robot.dof, len(self_cols)))
    for q, (a, b) in enumerate(self_cols.tolist()):
        if b == fixed:
            continue
        other = carried[:, a] if a != fixed else np.zeros(robot.dof, dtype=bool)
        between = carried[:, b] & ~other
        out[between, q] = axis_radii[between, moving[b]]
    return out


def _pack_spheres(chain: Chain, geom: pin.GeometryModel, n_robot: int, first: np.ndarray,
                  centres: np.ndarray, radii: np.ndarray, moving: np.ndarray,
                  obstacles: ObstaclePrimitives, self_pairs: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`core.collision._kernels.pack_clearance` of the chain, the robot geometries'
    spheres (``first[g]:first[g + 1]`` of ``centres`` and ``radii``, in their joints'
    frames; a geometry may have none), each geometry's sphere around its own, the
    ``moving`` geometries, the obstacles and the ``self_pairs`` (geometry numbers)."""
    joints = np.array([geom.geometryObjects[g].parentJoint for g in range(n_robot)],
                      dtype=np.int64)
    around = np.zeros((n_robot, 3))
    reach = np.zeros(n_robot)
    for g in range(n_robot):
        c, r = centres[first[g]:first[g + 1]], radii[first[g]:first[g + 1]]
        if len(r):
            around[g] = 0.5 * (np.min(c - r[:, None], axis=0) + np.max(c + r[:, None], axis=0))
            reach[g] = float(np.max(np.linalg.norm(c - around[g], axis=1) + r))
    return pack_clearance(chain.arrays, joints, around, reach, first, centres, radii, moving,
                          obstacles.kind, obstacles.rotation, obstacles.position,
                          obstacles.size, obstacles.centre, obstacles.radius, self_pairs)


def _clearance_arrays(robot: Robot, geom: pin.GeometryModel, chain: Chain, moving: list[int],
                      n_self: int, obstacles: ObstaclePrimitives
                      ) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`core.collision._kernels.chain_clearance_bounds` takes (chains only),
    packed: the chain, the robot's spheres (:func:`core.collision.spheres.robot_spheres`),
    each geometry's sphere around its own, the moving geometries, the obstacles as
    primitives and the self pairs."""
    spheres = robot_spheres(robot.collision_model)
    self_pairs = np.array([[p.first, p.second] for p in list(geom.collisionPairs)[:n_self]],
                          dtype=np.int64).reshape(-1, 2)
    return _pack_spheres(chain, geom, robot.collision_model.ngeoms, spheres.first,
                         spheres.centres, spheres.radii, np.array(moving, dtype=np.int64),
                         obstacles, self_pairs)


def _solid_arrays(robot: Robot, geom: pin.GeometryModel, chain: Chain, moving: list[int],
                  n_self: int, obstacle_ids: list[int]
                  ) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray] | None:
    """What the clearance kernels take to find overlaps of the spheres inside the robot's
    closed meshes (:func:`core.collision.solids.robot_inner_spheres`) with each other and with
    the solid obstacles (:func:`core.collision.spheres.solid_primitives`), packed as
    :func:`_clearance_arrays` packs the spheres around them: only the self pairs whose two
    geometries have such spheres, and the moving geometries that have them against the solid
    obstacles. With it, the world's pair number of each pair the kernels list (the self
    pairs, then the robot-obstacle pairs, in the kernels' order). None where no self pair
    has such spheres in both its geometries. A self pair whose spheres overlap at the
    robot's reference posture, which Coal found free when the robot was built, lies one
    inside the other by design (:func:`core.collision.solids.nested_at_reference`): Coal
    alone decides it, as it would refuse every plan."""
    inner = robot_inner_spheres(robot)
    n_robot = robot.collision_model.ngeoms
    solid, kept = solid_primitives([geom.geometryObjects[o] for o in obstacle_ids])
    nested = nested_at_reference(robot)
    self_pairs = [(k, p.first, p.second) for k, p in enumerate(list(geom.collisionPairs)[:n_self])
                  if p.first in inner and p.second in inner
                  and (p.first, p.second) not in nested]
    carrying = [(a, g) for a, g in enumerate(moving) if g in inner]
    # Only where some self pair is two such meshes: what Coal decides slowly is a deep
    # overlap of two meshes (a robot whose closed meshes meet only obstacles checked
    # 12 -> 15 us a state, the Fetch among generated scenes).
    if not self_pairs:
        return None
    first, centres, radii = [0], [], []
    for g in range(n_robot):
        c, r = inner.get(g, (np.zeros((0, 3)), np.zeros(0)))
        centres.append(c)
        radii.append(r)
        first.append(first[-1] + len(r))
    packed = _pack_spheres(
        chain, geom, n_robot, np.array(first, dtype=np.int64), np.vstack(centres),
        np.concatenate(radii), np.array([g for _, g in carrying], dtype=np.int64), solid,
        np.array([[a, b] for _, a, b in self_pairs], dtype=np.int64).reshape(-1, 2))
    # The kernels number robot-obstacle pairs as obstacle times geometries plus geometry.
    n_moving = len(moving)
    numbers = [k for k, _, _ in self_pairs] + [
        n_self + int(kept[k]) * n_moving + a for k in range(len(kept)) for a, _ in carrying]
    return packed, np.array(numbers, dtype=np.int64)


def sphere_layout(robot: Robot, geom: pin.GeometryModel, moving: list[int], n_self: int,
                  obstacle_ids: list[int], *, sphere_bounds: bool,
                  distance_geom: pin.GeometryModel | None = None,
                  solids: bool = True) -> SphereLayout:
    """The layout of a world whose geometry model ``geom`` holds the robot's geometries, then
    the obstacles (``obstacle_ids``); ``moving``: the robot geometries that some joint
    carries; the first ``n_self`` pairs are the self pairs, the rest robot-obstacle pairs.
    ``sphere_bounds``: make the clearance bounds' arrays (chains only). ``distance_geom``: the
    model the world measures distances in (:mod:`core.collision.hulls`; default ``geom``).
    ``solids``: make the arrays of the spheres inside the robot's closed meshes (chains
    only)."""
    model = robot.model
    n_robot = robot.collision_model.ngeoms
    # Bounding sphere of every robot geometry, centre in the geometry's own frame (oMg
    # places it in the world): both displacement bounds are built on them.
    sphere_centres: dict[int, np.ndarray] = {}
    sphere_radius: dict[int, float] = {}
    for g in range(n_robot):
        shape = geom.geometryObjects[g].geometry
        shape.computeLocalAABB()
        sphere_centres[g] = np.asarray(shape.aabb_center, dtype=float).copy()
        sphere_radius[g] = float(shape.aabb_radius)
    axis_radii = geometry_axis_radii(robot, sphere_centres, sphere_radius)
    motion_radii = _joint_radii(robot, axis_radii)
    # Which joints carry each moving geometry.
    carried = np.zeros((robot.dof, len(moving)), dtype=bool)
    for col, g in enumerate(moving):
        j = geom.geometryObjects[g].parentJoint
        while j > 0:
            carried[j - 1, col] = True
            j = model.parents[j]
    sphere_radii = np.array([sphere_radius[g] for g in moving])
    # Self pairs by column in ``moving`` (base-fixed geometry: one past the last, a row
    # that never moves), for the relative speeds of the direction-aware bound.
    self_pairs = list(geom.collisionPairs)[:n_self]
    fixed_column = len(moving)
    where = {g: c for c, g in enumerate(moving)}
    cols = np.array([[where.get(p.first, fixed_column), where.get(p.second, fixed_column)]
                     for p in self_pairs], dtype=int).reshape(-1, 2)
    # A self pair's relative motion is seen from one side throughout: the geometry that
    # more joints carry moves in the frame of the other (base-fixed geometry: never the
    # mover, since the extra row stands for it).
    depth = np.append(carried.sum(axis=0), -1)
    swap = depth[cols[:, 0]] > depth[cols[:, 1]]
    self_cols = np.where(swap[:, None], cols[:, ::-1], cols)
    # Each moving sphere's centre in its joint's frame, and which joint that is: the world
    # centres then come from one read per joint (Pinocchio placements are slow to read
    # one by one from Python).
    sphere_joints = sorted({geom.geometryObjects[g].parentJoint for g in moving})
    slot = {j: i for i, j in enumerate(sphere_joints)}
    sphere_slot = np.array([slot[geom.geometryObjects[g].parentJoint] for g in moving],
                           dtype=int)
    sphere_local = np.array(
        [geom.geometryObjects[g].placement.act(sphere_centres[g]) for g in moving]
    ).reshape(-1, 3)
    # Per robot-obstacle pair (in pair order): the robot geometry's place in ``moving`` and
    # the obstacle's; the obstacles as primitives, with their bounding spheres in the world
    # (the clearance's pruning and the spheres' bound both read them).
    pairs = list(geom.collisionPairs)[n_self:]
    env_robot = np.array([where[p.first] for p in pairs], dtype=int)
    env_obstacle = np.array([p.second - n_robot for p in pairs], dtype=int)
    obstacles = obstacle_primitives([geom.geometryObjects[o] for o in obstacle_ids])
    self_factor = self_margin_factor(model, geom, n_self)
    pair_radii = (self_pair_radii(robot, moving, self_cols, carried, axis_radii)
                  if self_factor == 1.0 else None)
    chain = Chain.of(robot)
    # The direction-aware measure's curvature bound is derived for chains of turning and
    # sliding joints (core.collision._kernels.curvature_bound: a slide turns no axis, and
    # moves the points it carries and the axes after it alike), and for self pairs whose
    # relative motion is that of the joints between them (a serial chain: factor 1); other
    # robots keep the per-joint bound.
    direction_aware = self_factor == 1.0 and chain is not None
    # The spheres as the compiled single-joint radii take them (chains only).
    radii_arrays = None if chain is None else (
        np.array(np.array(sphere_joints)[sphere_slot], dtype=np.int64),
        np.array(sphere_local, dtype=float), np.array(sphere_radii, dtype=float),
        np.array(carried, dtype=np.bool_))
    # The spheres' clearance bound at a configuration is geometry only (the chain's
    # placements), so it holds for sliding joints as for turning ones.
    bound_arrays = (_clearance_arrays(robot, geom, chain, moving, n_self, obstacles)
                    if sphere_bounds and chain is not None else None)
    # Coal's distances stand in for margin checks in the certified cover wherever the
    # spheres say which pairs to measure (chains) and every shape's distance is cheap.
    exact = bound_arrays is not None and all(
        cheap_distance(obj.geometry)
        for obj in (geom if distance_geom is None else distance_geom).geometryObjects)
    solid = (_solid_arrays(robot, geom, chain, moving, n_self, obstacle_ids)
             if solids and chain is not None else None)
    return SphereLayout(
        sphere_centres=sphere_centres, sphere_radius=sphere_radius, motion_radii=motion_radii,
        carried=carried, sphere_radii=sphere_radii, self_cols=self_cols,
        sphere_joints=sphere_joints, sphere_slot=sphere_slot, sphere_local=sphere_local,
        env_robot=env_robot, env_obstacle=env_obstacle, obstacles=obstacles,
        self_factor=self_factor, pair_radii=pair_radii, chain=chain,
        direction_aware=direction_aware, radii_arrays=radii_arrays, bound_arrays=bound_arrays,
        exact=exact, solid_arrays=None if solid is None else solid[0],
        solid_pairs=None if solid is None else solid[1])
