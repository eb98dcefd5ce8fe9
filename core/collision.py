"""The collision world of one robot in one scene, checked by Coal through Pinocchio.

A :class:`CollisionWorld` joins the robot's collision geometry and the scene's obstacles into one
``pin.GeometryModel`` with two kinds of pairs: the robot's self pairs (SRDF-filtered) and every
moving robot geometry against every obstacle. Geometry fixed to the base (a Panda's link 0)
cannot move, so its pairs with obstacles are checked once, when the world is built; if one
collides, every configuration is in collision and :attr:`CollisionWorld.static_collisions`
says why.

The world owns its ``pin.Data``/``pin.GeometryData``: make one world per request or thread.
"""

from __future__ import annotations

import bisect
import enum
import math
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from core.compiled import (
    chain_arc,
    chain_clearance_bound,
    chain_clearance_bounds,
    chain_close_pairs,
    chain_single_joint_radii,
    chain_speed_bounds,
    pack_clearance,
)
from core.errors import InvalidInputError
from core.kinematics import Chain, cross
from core.robot import JointKind, Robot
from core.scene import Obstacle
from core.spheres import obstacle_primitives, robot_spheres

__all__ = ["CollisionWorld", "ContactPair", "PairKind"]


#: Where a path's plain probes go (:meth:`CollisionWorld._probe`), in eighths of its length.
_PROBES = (4, 2, 6, 1, 3, 5, 7)


def _check_resolution(resolution_m: float) -> None:
    """A motion check's resolution must be a positive length."""
    if not (math.isfinite(resolution_m) and resolution_m > 0.0):
        raise InvalidInputError("must be a positive length in m", field="resolution_m")


class PairKind(enum.Enum):
    SELF = "self"
    ENVIRONMENT = "environment"


@dataclass(frozen=True)
class ContactPair:
    """Two geometries in contact; ``first`` is always the robot's."""

    first: str
    second: str
    kind: PairKind
    first_link: str
    second_link: str


def _obstacle_name(obstacle: Obstacle, index: int) -> str:
    return obstacle.name or f"obstacle_{index}"


class CollisionWorld:
    """Collision queries for ``robot`` among ``obstacles``.

    Args:
        robot: the loaded robot; its models are copied, never modified.
        obstacles: the scene's obstacles, in the base frame.
        margin_m: safety margin: a robot geometry closer than this to an obstacle counts as
            colliding. Self pairs are checked without margin, since an arm's adjacent meshes sit
            millimetres apart by design.
        n_threads: threads for batch checks (Pinocchio's OpenMP pool).
        sphere_bounds: let the spheres' clearance bound (:meth:`clearance_bounds`) certify
            what it can in the motion checks before Coal is asked (chains only); off, every
            certified stretch comes from Coal's checks. The verdicts agree either way.

    ``checks`` counts the configurations Coal checked so far (plain and with a margin),
    ``bounds`` those given a clearance bound by spheres (:meth:`clearance_bounds`),
    ``distances`` those whose clearance Coal measured (:meth:`exact_clearance`).
    """

    #: Margins (m) of the certified motion checks, largest first: each halves the one before.
    CERTIFY_MARGINS_M: tuple[float, ...] = (0.16, 0.08, 0.04, 0.02, 0.01, 0.005, 0.0025)
    #: The largest margin a path's cover tries unless told otherwise (see :meth:`path_collision`).
    MAX_MARGIN_M = 0.01

    def __init__(self, robot: Robot, obstacles: Sequence[Obstacle] = (), *,
                 margin_m: float = 0.0, n_threads: int = 1, sphere_bounds: bool = True):
        if not (math.isfinite(margin_m) and 0.0 <= margin_m <= 1.0):
            raise InvalidInputError("must lie in [0, 1] m", field="margin_m")
        if n_threads < 1:
            raise InvalidInputError("must be at least 1", field="n_threads")
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.margin_m = float(margin_m)
        self.n_threads = int(n_threads)
        self.model = robot.model
        geom = robot.collision_model.copy()
        n_robot = geom.ngeoms
        self._links = list(robot.geometry_links) or [""] * n_robot
        names: set[str] = {geom.geometryObjects[i].name for i in range(n_robot)}
        for k, obstacle in enumerate(self.obstacles):
            name = _obstacle_name(obstacle, k)
            if name in names:
                raise InvalidInputError(f"duplicate geometry name {name!r}",
                                        field=f"obstacles[{k}].name")
            names.add(name)
            placement = pin.SE3(obstacle.pose.rotation, obstacle.pose.position)
            obj = pin.GeometryObject(name, 0, 0, placement, obstacle.collision_geometry())
            geom.addGeometryObject(obj)
            self._links.append(name)
        moving = [i for i in range(n_robot) if geom.geometryObjects[i].parentJoint != 0]
        fixed = [i for i in range(n_robot) if geom.geometryObjects[i].parentJoint == 0]
        obstacle_ids = list(range(n_robot, geom.ngeoms))
        self._n_self = len(geom.collisionPairs)
        for o in obstacle_ids:
            for i in moving:
                geom.addCollisionPair(pin.CollisionPair(i, o))
        self._n_env = len(geom.collisionPairs) - self._n_self
        self.geometry_model = geom
        self.data = self.model.createData()
        self.geometry_data = self._make_geometry_data()
        # Broad phase (AABBs inflated by the margin) in front of the narrow phase: most of a
        # scene's pairs are far apart, and skipping them in C++ makes a Panda check in a
        # MotionBenchMaker scene several times cheaper than visiting every pair.
        self._broadphase = self._manager(self.geometry_data)
        self._callback = pin.CollisionCallBackDefault(geom, self.geometry_data, True)
        self._pool: pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager | None = None
        self.static_collisions = self._check_static(fixed, obstacle_ids)
        # Bounding sphere of every robot geometry, centre in the geometry's own frame (oMg
        # places it in the world): both displacement bounds are built on them.
        self._sphere_centres: dict[int, np.ndarray] = {}
        self._sphere_radius: dict[int, float] = {}
        for g in range(n_robot):
            shape = geom.geometryObjects[g].geometry
            shape.computeLocalAABB()
            self._sphere_centres[g] = np.asarray(shape.aabb_center, dtype=float).copy()
            self._sphere_radius[g] = float(shape.aabb_radius)
        self._motion_radii = self._displacement_radii()
        # Which joints carry each moving geometry.
        self._moving = moving
        carried = np.zeros((robot.dof, len(moving)), dtype=bool)
        for col, g in enumerate(moving):
            j = geom.geometryObjects[g].parentJoint
            while j > 0:
                carried[j - 1, col] = True
                j = self.model.parents[j]
        self._sphere_radii = np.array([self._sphere_radius[g] for g in moving])
        self._carried = carried
        # Self pairs by column in ``moving`` (base-fixed geometry: one past the last, a row
        # that never moves), for the relative speeds of the direction-aware bound.
        self_pairs = list(geom.collisionPairs)[: self._n_self]
        fixed_column = len(moving)
        where = {g: c for c, g in enumerate(moving)}
        self._self_cols = np.array([[where.get(p.first, fixed_column),
                                     where.get(p.second, fixed_column)] for p in self_pairs],
                                   dtype=int).reshape(-1, 2)
        # A self pair's relative motion is seen from one side throughout: the geometry that
        # more joints carry moves in the frame of the other (base-fixed geometry: never the
        # mover, since the extra row stands for it).
        depth = np.append(carried.sum(axis=0), -1)
        cols = self._self_cols
        swap = depth[cols[:, 0]] > depth[cols[:, 1]]
        self._self_cols = np.where(swap[:, None], cols[:, ::-1], cols)
        # Each moving sphere's centre in its joint's frame, and which joint that is: the world
        # centres then come from one read per joint (Pinocchio placements are slow to read
        # one by one from Python).
        self._sphere_joints = sorted({geom.geometryObjects[g].parentJoint for g in moving})
        slot = {j: i for i, j in enumerate(self._sphere_joints)}
        self._sphere_slot = np.array([slot[geom.geometryObjects[g].parentJoint] for g in moving],
                                     dtype=int)
        self._sphere_local = np.array(
            [geom.geometryObjects[g].placement.act(self._sphere_centres[g]) for g in moving]
        ).reshape(-1, 3)
        # Per robot-obstacle pair (in pair order): the robot geometry's place in ``moving`` and
        # the obstacle's; the obstacles as primitives, with their bounding spheres in the world
        # (the clearance's pruning and the spheres' bound both read them).
        pairs = list(geom.collisionPairs)[self._n_self:]
        column = {g: c for c, g in enumerate(moving)}
        self._env_robot = np.array([column[p.first] for p in pairs], dtype=int)
        self._env_obstacle = np.array([p.second - n_robot for p in pairs], dtype=int)
        self._obstacles = obstacle_primitives([geom.geometryObjects[o] for o in obstacle_ids])
        self.checks = 0
        self.bounds = 0
        self.distances = 0
        self._levels: dict[float, tuple[pin.GeometryData, Any,
                                        pin.CollisionCallBackDefault]] = {}
        self._self_factor = self._self_margin_factor()
        self._self_scale = 1.0 / self._self_factor  # the bound's weight on self distances
        self._chain = Chain.of(robot)
        # The direction-aware measure's curvature bound is derived for turning joints (a
        # chain: :class:`Chain`), and for self pairs whose relative motion is that of the
        # joints between them (a serial chain: factor 1); other robots keep the per-joint
        # bound.
        self._direction_aware = self._self_factor == 1.0 and self._chain is not None
        # The spheres as the compiled single-joint radii take them (chains only).
        self._radii_arrays = None if self._chain is None else (
            np.array(np.array(self._sphere_joints)[self._sphere_slot], dtype=np.int64),
            np.array(self._sphere_local, dtype=float), np.array(self._sphere_radii, dtype=float),
            np.array(self._carried, dtype=np.bool_))
        self._bound_arrays = self._clearance_arrays(moving) if sphere_bounds else None
        # Coal's distances stand in for margin checks in the certified cover wherever the
        # spheres say which pairs to measure (chains) and every shape's distance is cheap.
        self.exact = self._bound_arrays is not None and all(
            self._cheap_distance(obj.geometry) for obj in geom.geometryObjects)

    #: Triangle meshes up to this size count as cheap to measure (:meth:`_cheap_distance`).
    EXACT_MAX_TRIANGLES = 2000

    @classmethod
    def _cheap_distance(cls, shape: Any) -> bool:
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
        return triangles is None or triangles <= cls.EXACT_MAX_TRIANGLES

    def _clearance_arrays(self, moving: list[int]) -> tuple[np.ndarray, np.ndarray] | None:
        """What :func:`core.compiled.chain_clearance_bounds` takes (chains only), packed:
        the chain, the robot's spheres (:func:`core.spheres.robot_spheres`), each geometry's
        sphere around its own, the moving geometries, the obstacles as primitives and the
        self pairs."""
        if self._chain is None:
            return None
        geom = self.geometry_model
        n_robot = self.robot.collision_model.ngeoms
        spheres = robot_spheres(self.robot.collision_model)
        joints = np.array([geom.geometryObjects[g].parentJoint for g in range(n_robot)],
                          dtype=np.int64)
        around = np.zeros((n_robot, 3))
        reach = np.zeros(n_robot)
        for g in range(n_robot):
            c = spheres.centres[spheres.first[g]:spheres.first[g + 1]]
            r = spheres.radii[spheres.first[g]:spheres.first[g + 1]]
            around[g] = 0.5 * (np.min(c - r[:, None], axis=0) + np.max(c + r[:, None], axis=0))
            reach[g] = float(np.max(np.linalg.norm(c - around[g], axis=1) + r))
        obstacles = self._obstacles
        self_pairs = np.array([[p.first, p.second]
                               for p in list(geom.collisionPairs)[: self._n_self]],
                              dtype=np.int64).reshape(-1, 2)
        return pack_clearance(self._chain.arrays, joints, around, reach, spheres.first,
                              spheres.centres, spheres.radii, np.array(moving, dtype=np.int64),
                              obstacles.kind, obstacles.rotation, obstacles.position,
                              obstacles.size, obstacles.centre, obstacles.radius, self_pairs)

    def clearance_bounds(self, X: np.ndarray, caps: np.ndarray | float = math.inf, *,
                         floor: float = -math.inf) -> np.ndarray:
        """Per configuration of ``X`` ``(N, dof)``, a lower bound (m) on how far the robot
        keeps from collision, by spheres that hold its geometry (:mod:`core.spheres`): no
        robot geometry comes within ``margin_m`` plus the bound of an obstacle, and no self
        pair within the bound times the self pairs' margin factor. At most ``caps``; below
        ``floor`` it may stop early (any value below ``floor`` then). Coal has no part in
        it; ``-inf`` where the bound is not derived (robots that are not chains)."""
        X = np.ascontiguousarray(X, dtype=float).reshape(-1, self.robot.dof)
        if self._bound_arrays is None or self.static_collisions:
            return np.full(len(X), -math.inf)
        caps = (np.full(len(X), float(caps)) if isinstance(caps, int | float)
                else np.ascontiguousarray(caps, dtype=float))
        if caps.shape != (len(X),):  # the kernel reads one per configuration, unchecked
            raise InvalidInputError(f"expected {len(X)} caps, got {caps.shape}")
        self.bounds += len(X)
        return chain_clearance_bounds(X, caps, float(floor), *self._bound_arrays, self.margin_m,
                                      self._self_scale)

    def clearance_bound(self, x: np.ndarray, cap: float = math.inf, *,
                        floor: float = -math.inf) -> float:
        """:meth:`clearance_bounds` at the one configuration ``x`` ``(dof,)`` (half the
        cost of a batch of one)."""
        if self._bound_arrays is None or self.static_collisions:
            return -math.inf
        x = np.asarray(x, dtype=float)
        if x.shape != (self.robot.dof,):  # the kernel reads dof values, unchecked
            raise InvalidInputError(f"expected {self.robot.dof} joint values, got {x.shape}")
        self.bounds += 1
        return chain_clearance_bound(x, float(cap), float(floor), *self._bound_arrays,
                                     self.margin_m, self._self_scale)

    def exact_clearance(self, x: np.ndarray, cap: float) -> float:
        """How far the robot keeps from collision at ``x`` ``(dof,)``, as
        :meth:`clearance_bounds` measures it (obstacles less ``margin_m``, self pairs times
        the self factor), at most ``cap``: Coal's distance for every pair the spheres cannot
        hold ``cap`` apart, the spheres' bound for the rest (so ``cap`` where they hold every
        pair). Zero or less: some pair touches (by Coal's distance; ask :meth:`is_free` for
        the verdict). ``-inf`` where it is not derived (see :attr:`exact`)."""
        if not self.exact or self.static_collisions:
            return -math.inf
        assert self._bound_arrays is not None
        pairs, bounds = chain_close_pairs(x, float(cap), *self._bound_arrays, self.margin_m,
                                          self._self_scale)
        if not len(pairs):
            return float(cap)
        self.distances += 1
        gm, gdata = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gdata, self.robot.to_q(x))
        best = float(cap)
        n_self, scale, margin = self._n_self, self._self_scale, self.margin_m
        slack = self.DISTANCE_SLACK_M
        # Nearest by the spheres first; once a pair's bound reaches the smallest distance
        # found, no later pair can go below it.
        for k, bound in zip(pairs.tolist(), bounds.tolist(), strict=True):
            if bound >= best:
                break
            d = pin.computeDistance(gm, gdata, k).min_distance
            value = (d - margin if k >= n_self else scale * d) - slack
            if value < best:
                best = value
                if best <= 0.0:
                    return best
        return best

    #: Taken off Coal's distances before they certify anything (m): GJK stops within a
    #: relative 1e-6 of the distance, far below this.
    DISTANCE_SLACK_M = 1e-5

    #: Up to this many geometries (robot and obstacles), the broad phase tests every AABB pair;
    #: beyond, it keeps a dynamic AABB tree. Rebuilding the tree after each placement update
    #: costs ~18 us on its own: a Panda check among 10 small boxes took 8.5 us with every pair
    #: tested against 24 us with the tree, among 60 boxes 22 against 29, among 100 41 against
    #: 37, among 200 141 against 55 (quadratic).
    ALL_PAIRS_BROADPHASE_MAX_GEOMETRIES = 80

    # ----------------------------------------------------------------- construction helpers
    def _manager(self, gdata: pin.GeometryData) -> Any:
        """A broad-phase manager over this world's geometries, reading ``gdata``."""
        kind = (pin.BroadPhaseManager_NaiveCollisionManager
                if self.geometry_model.ngeoms <= self.ALL_PAIRS_BROADPHASE_MAX_GEOMETRIES
                else pin.BroadPhaseManager_DynamicAABBTreeCollisionManager)
        return kind(self.model, self.geometry_model, gdata)

    def _configure(self, gdata: pin.GeometryData) -> None:
        """Request settings every geometry data of this world gets.

        Pinocchio turns on Coal's cached GJK guess for every pair. With it, a box-box pair that
        collides was reported free right after a query at a free configuration (a silent wrong
        answer, reproduced in the tests); the default guess costs a few percent, no more.
        """
        with warnings.catch_warnings():  # the flag is deprecated but still read by Coal
            warnings.simplefilter("ignore", DeprecationWarning)
            for request in gdata.collisionRequests:
                request.enable_cached_gjk_guess = False
            for request in gdata.distanceRequests:
                request.enable_cached_gjk_guess = False
        if self.margin_m > 0.0:
            gdata.setSecurityMargins(self.geometry_model, self._margin_map(0.0, 0.0), True, True)

    def _margin_map(self, extra_env: float, extra_self: float) -> np.ndarray:
        """Security margins by geometry pair: robot-obstacle pairs ``margin_m + extra_env``,
        self pairs ``extra_self`` (symmetric, so the order within a pair does not matter)."""
        n = self.geometry_model.ngeoms
        n_robot = self.robot.collision_model.ngeoms
        out = np.zeros((n, n))
        out[:n_robot, n_robot:] = self.margin_m + extra_env
        out[n_robot:, :n_robot] = self.margin_m + extra_env
        out[:n_robot, :n_robot] = extra_self
        return out

    def _make_geometry_data(self) -> pin.GeometryData:
        gdata = pin.GeometryData(self.geometry_model)
        self._configure(gdata)
        return gdata

    def _check_static(self, fixed: list[int], obstacle_ids: list[int]) -> tuple[ContactPair, ...]:
        """Pairs between base-fixed robot geometry and obstacles, checked once."""
        if not fixed or not obstacle_ids:
            return ()
        import coal  # the narrow phase directly: these pairs are not in the model

        hits = []
        for i in fixed:
            gi = self.geometry_model.geometryObjects[i]
            for o in obstacle_ids:
                go = self.geometry_model.geometryObjects[o]
                request = coal.CollisionRequest()
                request.security_margin = self.margin_m
                result = coal.CollisionResult()
                if coal.collide(gi.geometry, coal.Transform3s(gi.placement), go.geometry,
                                coal.Transform3s(go.placement), request, result):
                    hits.append(self._contact(i, o))
        return tuple(hits)

    def _self_margin_factor(self) -> float:
        """How much margin a self pair needs per unit of certified displacement.

        When one geometry of every self pair is carried by all the joints that carry the other
        (a serial chain: the joints between the two move only the farther one), the farther
        one's motion relative to the nearer is bounded like any point's motion: factor 1.
        Otherwise both may move towards each other: factor 2.
        """
        geom = self.geometry_model

        def joints(g: int) -> set[int]:
            out, j = set(), geom.geometryObjects[g].parentJoint
            while j > 0:
                out.add(j)
                j = self.model.parents[j]
            return out

        for pair in list(geom.collisionPairs)[: self._n_self]:
            a, b = joints(pair.first), joints(pair.second)
            if not (a <= b or b <= a):
                return 2.0
        return 1.0

    def _displacement_radii(self) -> np.ndarray:
        """Per joint, a bound on how far any robot point is from that joint's axis (m/rad).

        A robot point moves by at most ``sum_k radii[k] * |dx_k|`` when the joint coordinates
        change by ``dx`` along a straight line (revolute and continuous joints: radius times
        angle; prismatic joints: the displacement itself, so radius 1). The radius bounds the
        distance from the joint origin to every point of the geometries it carries, by the
        triangle inequality over the joint placements down the chain, any configuration.
        """
        model, geom = self.model, self.robot.collision_model
        dof = self.robot.dof
        # Farthest reach of each joint's own geometry from that joint's origin.
        reach = np.zeros(model.njoints)
        for g, obj in enumerate(geom.geometryObjects):
            centre = obj.placement.act(self._sphere_centres[g])
            reach[obj.parentJoint] = max(reach[obj.parentJoint],
                                         float(np.linalg.norm(centre)) + self._sphere_radius[g])
        # Travel of prismatic joints below a joint lengthens the chain.
        travel = np.zeros(model.njoints)
        for j in range(1, model.njoints):
            if self.robot.joint_kinds[j - 1] is JointKind.PRISMATIC:
                travel[j] = max(abs(self.robot.lower[j - 1]), abs(self.robot.upper[j - 1]))
        # Children come after parents in Pinocchio's joint order: sweep leaves to root.
        radius = reach.copy()
        for j in range(model.njoints - 1, 0, -1):
            parent = model.parents[j]
            offset = float(np.linalg.norm(model.jointPlacements[j].translation)) + travel[j]
            radius[parent] = max(radius[parent], offset + radius[j])
        out = np.array([1.0 if self.robot.joint_kinds[k] is JointKind.PRISMATIC
                        else radius[k + 1] for k in range(dof)])
        out.flags.writeable = False
        return out

    # ------------------------------------------------------------------------ queries
    @property
    def n_pairs(self) -> int:
        """Pairs checked per configuration (self + robot-obstacle)."""
        return len(self.geometry_model.collisionPairs)

    @property
    def chain(self) -> Chain | None:
        """The robot's forward kinematics for many configurations at once (:class:`Chain`),
        or None where its joints do not allow it."""
        return self._chain

    @property
    def motion_radii(self) -> np.ndarray:
        """See :meth:`_displacement_radii`: ``(dof,)``, m per unit joint motion."""
        return self._motion_radii

    def _world_sphere_centres(self) -> np.ndarray:
        """Centres ``(G, 3)`` of the moving geometries' bounding spheres, from the joint
        placements in ``self.data`` (forward kinematics must have run)."""
        if not self._moving:
            return np.zeros((0, 3))
        H = np.array([self.data.oMi[j].homogeneous for j in self._sphere_joints])
        H = H[self._sphere_slot]
        return np.einsum("gij,gj->gi", H[:, :3, :3], self._sphere_local) + H[:, :3, 3]

    def _contact(self, i: int, j: int) -> ContactPair:
        gm = self.geometry_model
        n_robot = self.robot.collision_model.ngeoms
        kind = PairKind.ENVIRONMENT if j >= n_robot else PairKind.SELF
        return ContactPair(gm.geometryObjects[i].name, gm.geometryObjects[j].name, kind,
                           self._links[i], self._links[j])

    def _check_dof(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.robot.dof,):
            raise InvalidInputError(f"expected {self.robot.dof} joint values, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise InvalidInputError("joint values must be finite")
        return x

    def is_free(self, x: np.ndarray, *, validate: bool = True) -> bool:
        """True when configuration ``x`` (joint coordinates, ``(dof,)``) touches nothing.

        ``validate=False`` skips the shape and finiteness checks, for callers that made ``x``
        themselves (the planner's lattice, the motion samples).
        """
        if self.static_collisions:
            return False
        q = self.robot.to_q(self._check_dof(x) if validate else x)
        self.checks += 1
        return not pin.computeCollisions(self.model, self.data, self._broadphase,
                                         self._callback, q)

    def colliding_pairs(self, x: np.ndarray) -> list[ContactPair]:
        """Every pair in contact at ``x``, base-fixed ones included, in pair order."""
        q = self.robot.to_q(self._check_dof(x))
        pin.computeCollisions(self.model, self.data, self.geometry_model, self.geometry_data,
                              q, False)
        hits = list(self.static_collisions)
        for k, result in enumerate(self.geometry_data.collisionResults):
            if result.isCollision():
                pair = self.geometry_model.collisionPairs[k]
                hits.append(self._contact(pair.first, pair.second))
        return hits

    def clearance(self, x: np.ndarray) -> float:
        """Smallest distance (m) from the robot to any obstacle at ``x``; ``inf`` without
        obstacles. Zero or negative means contact (Coal's signed distance where it gives one)."""
        if not self._n_env:
            return math.inf
        q = self.robot.to_q(self._check_dof(x))
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model,
                                     self.geometry_data, q)
        # Bounding spheres give each pair a lower bound on its distance; pairs are measured
        # nearest bound first, until the bound reaches the smallest distance found (a scene
        # of a thousand obstacles then costs a few distance queries, not thousands).
        centres = self._world_sphere_centres()
        obstacles = self._obstacles
        gap = (np.linalg.norm(centres[self._env_robot] - obstacles.centre[self._env_obstacle],
                              axis=1)
               - self._sphere_radii[self._env_robot] - obstacles.radius[self._env_obstacle])
        best = math.inf
        for k in np.argsort(gap, kind="stable"):
            if gap[k] >= best:
                break
            best = min(best, pin.computeDistance(self.geometry_model, self.geometry_data,
                                                 self._n_self + int(k)).min_distance)
        return best

    def are_free(self, X: np.ndarray) -> np.ndarray:
        """Flags ``(N,)`` for a batch of configurations ``(N, dof)``.

        With ``n_threads > 1`` the batch runs on Pinocchio's parallel checker (a pool of
        broad-phase managers, created on first use); otherwise configuration by configuration.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.robot.dof:
            raise InvalidInputError(f"expected an (N, {self.robot.dof}) array")
        if not np.all(np.isfinite(X)):
            raise InvalidInputError("joint values must be finite")
        if self.static_collisions:
            return np.zeros(len(X), dtype=bool)
        if len(X) == 0:
            return np.zeros(0, dtype=bool)
        if self.n_threads == 1:
            return np.array([self.is_free(x, validate=False) for x in X], dtype=bool)
        if self._pool is None:
            self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.model, self.geometry_model, self.n_threads)
            # Every pooled data gets this world's request settings (margins, no cached guess).
            self._pool.update(self.geometry_data)
        Q = np.asfortranarray(self.robot.to_q(X).T)
        hits = pin.computeCollisionsInParallel(self.n_threads, self._pool, Q, True)
        return ~np.asarray(hits, dtype=bool)

    def single_joint_radii(self, x: np.ndarray, *, validate: bool = True) -> np.ndarray:
        """Per joint k, the largest speed (m/s per rad/s) of any robot point when joint k alone
        moves at configuration ``x``, ``(dof,)``.

        Turning joint k alone turns everything it carries rigidly about its axis, so every
        point keeps its distance to that axis: the value holds along the whole single-joint
        motion, not only at ``x``. Each geometry is bounded by its local bounding sphere.
        ``validate=False`` skips the shape and finiteness checks (as for :meth:`is_free`).
        """
        robot = self.robot
        x = self._check_dof(x) if validate else x
        if self._radii_arrays is not None and self._chain is not None:
            return chain_single_joint_radii(np.array(x, dtype=float),
                                            *self._chain.arrays, *self._radii_arrays)
        q = robot.to_q(x)
        J = np.asarray(pin.computeJointJacobians(self.model, self.data, q)).reshape(6, -1)
        # (6, nv) (Pinocchio returns a vector when nv = 1), world frame:
        # linear part at the world origin, then angular
        centres = self._world_sphere_centres()
        V, W = J[:3, :robot.dof].T, J[3:, :robot.dof].T  # (dof, 3) each
        # Speed of each sphere centre for each joint alone, |v_k + w_k x c| (dof, G), expanded
        # as |v|^2 + |w|^2 |c|^2 - (w.c)^2 + 2 c.(v x w) so that it is a few matrix products.
        ww = np.einsum("ij,ij->i", W, W)
        wc = W @ centres.T
        vw = cross(V, W) @ centres.T
        squared = (np.einsum("ij,ij->i", V, V)[:, None]
                   + ww[:, None] * np.einsum("ij,ij->i", centres, centres)[None, :]
                   - wc * wc + 2.0 * vw)
        speed = np.sqrt(np.maximum(squared, 0.0))
        bound = speed + np.sqrt(ww)[:, None] * self._sphere_radii[None, :]
        return np.max(np.where(self._carried, bound, 0.0), axis=1)

    def single_joint_motion_is_free(self, x: np.ndarray, joint: int, delta: float, *,
                                    resolution_m: float, radii: np.ndarray | None = None,
                                    clear_ends: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Is the motion of ``joint`` alone by ``delta`` from the free configuration ``x`` free?
        The end configuration is assumed checked; the motion is certified as by
        :meth:`path_is_free` with the exact per-axis bound (``single_joint_radii``) as its
        weight. ``clear_ends``: lower bounds on the clearance at ``x`` and at the end (m, as
        :meth:`clearance_bounds` gives them): no point moves farther than the per-axis bound
        times the angle, so the stretches that near either end need no check."""
        radius = (radii if radii is not None else self.single_joint_radii(x))[joint]
        _check_resolution(resolution_m)
        if self.static_collisions:
            return False
        # The one weighted segment of path_is_free, straight to its cover: the same measure
        # (the other joints' terms are zero) and the same checks, without the polyline's
        # layers, which cost a third of a lattice edge's check.
        a = np.asarray(x, dtype=float)
        y = a.copy()
        y[joint] += delta
        d = y - a
        return self._segment_cover(a, d, abs(float(d[joint])) * float(radius), resolution_m,
                                   self.MAX_MARGIN_M, clear_ends) is None

    # ------------------------------------------------------------ certified motion checks
    def _speed_bounds(self, Y: np.ndarray, at: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """At configurations ``Y[at[n]]`` (``Y``: ``(M, dof)``), with the joints moving at
        ``rates[n]``: a bound on the speed of every robot point (if there are obstacles) and
        of every self pair's mover relative to the other geometry, ``(N,)``.

        A geometry's link moves with a twist ``(v, w)`` (world frame, linear part at the world
        origin: the joints carrying it, summed), so a point p of it at ``v + w x p``, at most
        ``|v + w x c| + r |w|`` within its bounding sphere (centre c, radius r); for a self
        pair the same with the difference of the two links' twists. Joints moving against
        each other cancel here, which the per-joint bound (:attr:`motion_radii`) cannot see.
        Compiled on the chain (:func:`core.compiled.chain_speed_bounds`).
        """
        assert self._chain is not None and self._radii_arrays is not None
        return chain_speed_bounds(np.ascontiguousarray(Y, dtype=float),
                                  np.asarray(at, dtype=np.int64),
                                  np.ascontiguousarray(rates, dtype=float), bool(self._n_env),
                                  *self._chain.arrays, *self._radii_arrays,
                                  np.ascontiguousarray(self._self_cols, dtype=np.int64))

    def _arc(self, X: np.ndarray, loose: np.ndarray, tight: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The polyline ``X`` as rows ``Y``, a displacement bound ``s`` at each (m, from the
        first row) and each row's fractional index in ``X``: between two rows of ``Y`` no
        robot point moves, and no self pair's mover moves relative to the other geometry,
        by more than the difference in ``s``.

        Per segment the bound is the smaller of the per-joint one (:attr:`motion_radii`) and
        the direction-aware one: speeds from :meth:`_speed_bounds` at a few points of the
        segment, each holding within the curvature bound A
        (:func:`core.compiled.curvature_bound`) times the distance to the point (between two
        points at speeds u0, u1, the speed is at most ``(u0 + u1 + A h) / 2`` over the
        interval h), on the segments flagged ``tight``; the
        others keep the per-joint bound ``loose`` (per segment), as every segment does on a
        robot the direction-aware bound is not derived for. Compiled on the chain
        (:func:`core.compiled.chain_arc`, tested against the plain statement).
        """
        rows = np.arange(len(X), dtype=float)
        if not self._direction_aware:
            return X, np.concatenate([[0.0], np.cumsum(loose)]), rows
        assert self._chain is not None and self._radii_arrays is not None
        return chain_arc(np.ascontiguousarray(X, dtype=float),
                         np.ascontiguousarray(loose, dtype=float),
                         np.ascontiguousarray(tight, dtype=np.bool_), self._motion_radii,
                         bool(self._n_env), *self._chain.arrays, *self._radii_arrays,
                         np.ascontiguousarray(self._self_cols, dtype=np.int64))

    def _probe(self, X: np.ndarray, loose: np.ndarray, resolution_m: float) -> float | None:
        """Plain checks of the polyline ``X`` at its middle, quarters and eighths (by the
        per-joint measure ``loose`` at its rows), in that order: the fractional row index of
        the first one in collision, or None. Paths shorter than eight resolutions get none."""
        length = float(loose[-1])
        if length <= 8.0 * resolution_m:
            return None
        if len(X) == 2:
            # One segment (a connection): each probe made only when the one before it is
            # free, as np.interp and the general case below would place it, to the last bit.
            slope, a, d = 1.0 / length, X[0], X[1] - X[0]
            probes: Iterable[tuple[float, np.ndarray]] = (
                (row, a + row * d) for row in (slope * (k / 8.0 * length) for k in _PROBES))
        else:
            rows = np.arange(len(X), dtype=float)
            at = np.interp(np.array(_PROBES) / 8.0 * length, loose, rows)
            i = np.minimum(at.astype(int), len(X) - 2)
            probes = zip(at.tolist(), X[i] + (at - i)[:, None] * (X[i + 1] - X[i]),
                         strict=True)
        # Those the spheres certify free need no check (a tiny cap: only the sign matters;
        # the kernel straight, as these configurations are made here). One at a time: most
        # refused paths are found by the first or second probe, and the bound of one
        # configuration costs about a fifth of the batch of seven.
        arrays = self._bound_arrays
        for row, x in probes:
            if arrays is not None:
                self.bounds += 1
                if chain_clearance_bound(x, 1e-6, 1e-6, *arrays, self.margin_m,
                                         self._self_scale) >= 1e-6:
                    continue
            if not self.is_free(x, validate=False):
                return row
        return None

    def _free_with_margin(self, x: np.ndarray, margin: float) -> bool:
        """Is ``x`` free with every pair held ``margin`` apart (on top of ``margin_m``)?"""
        checker = self._levels.get(margin)
        if checker is None:
            gdata = self.geometry_data.copy()  # the plain settings (no cached guess), then:
            gdata.setSecurityMargins(self.geometry_model,
                                     self._margin_map(margin, margin * self._self_factor),
                                     True, True)
            # The data is kept beside the manager and callback that point into it.
            checker = self._levels[margin] = (
                gdata,
                self._manager(gdata),
                pin.CollisionCallBackDefault(self.geometry_model, gdata, True))
        self.checks += 1
        return not pin.computeCollisions(self.model, self.data, checker[1], checker[2],
                                         self.robot.to_q(x))

    def path_is_free(self, X: np.ndarray, *, resolution_m: float,
                     weights: np.ndarray | None = None, ends_free: bool = False,
                     max_margin_m: float = MAX_MARGIN_M) -> bool:
        """Is the joint-space polyline through the rows of ``X`` ``(K, dof)`` free?
        See :meth:`path_collision`."""
        return self.path_collision(X, resolution_m=resolution_m, weights=weights,
                                   ends_free=ends_free, max_margin_m=max_margin_m) is None

    def path_collision(self, X: np.ndarray, *, resolution_m: float,
                       weights: np.ndarray | None = None, ends_free: bool = False,
                       max_margin_m: float = MAX_MARGIN_M) -> float | None:
        """Where the joint-space polyline through the rows of ``X`` ``(K, dof)`` collides, as
        a fractional row index (``2.5``: halfway between rows 2 and 3), or None when free.
        The collision returned is the first one the check met, not necessarily the earliest.

        The path is measured by a bound ``s`` on robot-point displacement along it: with
        ``weights``, ``s = sum_k w_k |dx_k|`` (a single-joint move may pass that joint's exact
        radius); by default the direction-aware bound of :meth:`_arc`, never looser than the
        per-joint one (:attr:`motion_radii`, valid for any motion). A configuration that is free
        with every pair held ``m`` apart certifies the whole stretch within ``m`` of it in
        ``s``: no point there has moved by more than ``m`` (for a self pair, relative to the
        other geometry: the joints between the two carry the moved one). So the check covers
        the path with such balls, coarse to fine (a midpoint with the margin that would cover
        its whole interval, else the largest one of :attr:`CERTIFY_MARGINS_M` up to
        ``max_margin_m``, and the rest recursively). Where a margin check fails, the same
        point is checked without margin (a collision ends the check) and the interval is
        halved. An interval no longer than ``resolution_m`` between free configurations counts
        as free, as in :meth:`motion_is_free`: every point of the motion is then within
        ``resolution_m / 2`` of where it was at a free configuration, and elsewhere the motion
        keeps clear of everything. ``ends_free``: the first and last rows are known free (not
        re-checked).

        Large margins pay in open space, where they hold, and cost a wasted check near
        obstacles, where they fail: the planner's motions run close to the goal's clutter
        (default 0.01 m), a timed table's rows mostly through open space (0.04 m there).
        Where the world measures distances (:attr:`exact`, chains) there are no margin
        checks: a midpoint's clearance as Coal measures it (:meth:`exact_clearance`, up to
        half its interval) certifies its stretch, however near or far the obstacles are, and
        ``max_margin_m`` has no part.
        """
        _check_resolution(resolution_m)
        X = np.asarray(X, dtype=float)
        if self.static_collisions:
            return 0.0
        if not ends_free:
            for k in (len(X) - 1, 0):
                if not self.is_free(X[k], validate=False):
                    return float(k)
        if len(X) < 2:
            return None
        if weights is not None and len(X) == 2:
            d = X[1] - X[0]
            return self._segment_cover(X[0], d, float(np.abs(d) @ np.asarray(weights, dtype=float)),
                                       resolution_m, max_margin_m)
        w = self._motion_radii if weights is None else np.asarray(weights, dtype=float)
        # (Row differences as np.diff makes them, without its call's overhead: a refused
        # connection costs little more than its bookkeeping.)
        per_segment = np.abs(X[1:] - X[:-1]) @ w
        # (One segment, a connection: its measure without cumsum's and concatenate's calls,
        # the same numbers.)
        s = (np.array([0.0, float(per_segment[0])]) if len(per_segment) == 1
             else np.concatenate([[0.0], np.cumsum(per_segment)]))
        # The direction-aware measure costs a few Jacobians per segment, which only pays where
        # the per-joint bound would need checks inside it: on segments longer than one ball
        # of the largest margin by that bound. And before it is computed, a path that
        # collides in the middle (most refused ones) is looked for by plain checks.
        tight = per_segment > max(resolution_m, 2.0 * max_margin_m)
        if weights is None and self._direction_aware and bool(np.any(tight)):
            hit = self._probe(X, s, resolution_m)
            if hit is not None:
                return hit
            X, s, rows = self._arc(X, per_segment, tight)
        else:
            rows = np.arange(len(X), dtype=float)
        if s[-1] <= resolution_m:
            return None

        # Plain floats and the row differences up front: this runs once per check.
        marks, places, steps = s.tolist(), rows.tolist(), X[1:] - X[:-1]
        last = len(marks) - 2

        def at(u: float) -> tuple[float, np.ndarray]:
            i = max(0, min(bisect.bisect_right(marks, u) - 1, last))
            span = marks[i + 1] - marks[i]
            f = 0.0 if span <= 0.0 else min(1.0, max(0.0, (u - marks[i]) / span))
            return places[i] + f * (places[i + 1] - places[i]), X[i] + f * steps[i]

        return self._cover(float(s[-1]), at, resolution_m, max_margin_m)

    def _segment_cover(self, a: np.ndarray, d: np.ndarray, total: float, resolution_m: float,
                       max_margin_m: float, clear_ends: tuple[float, float] = (0.0, 0.0)
                       ) -> float | None:
        """:meth:`path_collision` of one weighted segment from ``a`` along ``d``, measured
        ``total``, with free ends (the lattice's edges): the same checks in the same order,
        without the polyline's bookkeeping, which costs as much as a check on a segment this
        short. ``clear_ends``: the measure that each end's known clearance covers."""
        lo, hi = max(0.0, clear_ends[0]), total - max(0.0, clear_ends[1])
        if total <= resolution_m or hi <= lo:
            return None

        def at(u: float) -> tuple[float, np.ndarray]:
            f = min(1.0, max(0.0, u / total))
            return f, a + f * d

        return self._cover(total, at, resolution_m, max_margin_m, lo, hi)

    def _cover(self, length: float, at: Callable[[float], tuple[float, np.ndarray]],
               resolution_m: float, max_margin_m: float, lo: float = 0.0,
               hi: float | None = None) -> float | None:
        """The covering of :meth:`path_collision`: ``at(u)`` gives the fractional row index
        and the configuration at measure ``u`` in ``[0, length]``; only ``[lo, hi]`` needs
        covering (the rest is known clear; by default the whole path).

        Level by level (breadth first: the whole path coarse to fine, so a hit comes early),
        each level's midpoints first get the spheres' clearance bound
        (:meth:`clearance_bounds`, one call for the level): a midpoint with a positive bound
        is free, and the bound itself certifies the stretch within it, so in open space one
        bound covers as much as many margin checks. Where it does not cover the interval,
        Coal's distances for the pairs it could not hold apart (:meth:`exact_clearance`), or
        without them a margin check, may still cover more; where that is not positive either,
        the plain check decides."""
        # The margin checks' levels, where the world does not measure distances (an edge's
        # cover runs a hundred times a plan: no need to make them otherwise).
        margins = () if self.exact else (
            tuple(m for m in self.CERTIFY_MARGINS_M if m <= max_margin_m + 1e-12)
            or self.CERTIFY_MARGINS_M[-1:])
        level = [(lo, length if hi is None else hi)]
        while level:
            level = [(a, b) for a, b in level if b - a > resolution_m]
            if not level:
                break
            points = [at(0.5 * (a + b)) for a, b in level]
            if len(level) == 1:  # a call of one costs half as much without the arrays
                bounds = [self.clearance_bound(points[0][1], 0.5 * (level[0][1] - level[0][0]),
                                               floor=0.0)]
            else:
                bounds = self.clearance_bounds(np.array([x for _, x in points]),
                                               np.array([0.5 * (b - a) for a, b in level]),
                                               floor=0.0).tolist()
            following: list[tuple[float, float]] = []
            for (a, b), (row, x), bound in zip(level, points, bounds, strict=True):
                c = 0.5 * (a + b)
                need = 0.5 * (b - a) - 0.5 * resolution_m  # leftovers this short count as free
                cover = bound if bound > 0.0 else 0.0
                if cover < need and need > 0.5 * resolution_m:
                    if self.exact:
                        # Coal's distances where the spheres fell short: they cover as far as
                        # the robot really keeps clear, up to the whole interval.
                        cover = max(cover, self.exact_clearance(x, need))
                    else:
                        # The smallest margin that covers the interval, else the largest
                        # there is.
                        m = next((v for v in reversed(margins) if v >= need), margins[0])
                        if m > cover and self._free_with_margin(x, m):
                            cover = m
                if cover <= 0.0 and not self.is_free(x, validate=False):
                    return row
                if cover >= need:
                    continue
                cover *= 1.0 - 1e-9
                if c - cover > a:
                    following.append((a, c - cover))
                if c + cover < b:
                    following.append((c + cover, b))
            level = following
        return None

    def motion_samples(self, x_from: np.ndarray, x_to: np.ndarray, *,
                       resolution_m: float) -> np.ndarray:
        """Configurations ``(K, dof)`` along the straight joint-space segment, both ends
        included, spaced so that no robot point moves more than ``resolution_m`` between two
        consecutive samples (bound: :attr:`motion_radii`)."""
        _check_resolution(resolution_m)
        a, b = self._check_dof(x_from), self._check_dof(x_to)
        sweep = float(np.dot(self._motion_radii, np.abs(b - a)))
        n = max(1, math.ceil(sweep / resolution_m))
        if n > 1_000_000:
            raise InvalidInputError("segment needs more than a million checks at this resolution",
                                    field="resolution_m")
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        return a + s * (b - a)

    def motion_is_free(self, x_from: np.ndarray, x_to: np.ndarray, *,
                       resolution_m: float) -> bool:
        """True when the straight joint-space motion from ``x_from`` to ``x_to`` (both ends
        included) is certified free by :meth:`path_is_free`.

        Every robot point stays within ``resolution_m / 2`` of where it was at a free
        configuration (and where margin checks certified the motion, clear of everything): a
        motion reported free comes no deeper than ``resolution_m / 2`` into anything, and with
        ``margin_m`` at least ``resolution_m / 2`` it touches no obstacle at all.
        """
        a, b = self._check_dof(x_from), self._check_dof(x_to)
        return self.path_is_free(np.array([a, b]), resolution_m=resolution_m)
