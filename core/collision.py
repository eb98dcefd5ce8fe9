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

import enum
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.errors import InvalidInputError
from core.robot import JointKind, Robot
from core.scene import Obstacle

__all__ = ["CollisionWorld", "ContactPair", "PairKind"]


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


def _bisection_order(n: int) -> list[int]:
    """The inner indices 1..n-1 of n intervals, coarse to fine (n/2, n/4, 3n/4, ...)."""
    order: list[int] = []
    seen = {0, n}
    level = 1
    while len(seen) < n + 1:
        level *= 2
        for j in range(1, level, 2):
            i = round(j * n / level)
            if i not in seen:
                seen.add(i)
                order.append(i)
    return order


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
    """

    def __init__(self, robot: Robot, obstacles: Sequence[Obstacle] = (), *,
                 margin_m: float = 0.0, n_threads: int = 1):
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
        # Broad phase (a dynamic AABB tree, AABBs inflated by the margin) in front of the narrow
        # phase: most of a scene's pairs are far apart, and skipping them in C++ makes a Panda
        # check in a MotionBenchMaker scene about six times cheaper than visiting every pair.
        self._broadphase = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(
            self.model, geom, self.geometry_data)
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

    # ----------------------------------------------------------------- construction helpers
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
        if self.margin_m <= 0.0:
            return
        for k in range(self._n_self, self._n_self + self._n_env):
            gdata.collisionRequests[k].security_margin = self.margin_m
            gdata.collisionRequests[k].distance_upper_bound = self.margin_m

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
    def motion_radii(self) -> np.ndarray:
        """See :meth:`_displacement_radii`: ``(dof,)``, m per unit joint motion."""
        return self._motion_radii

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
        best = math.inf
        for k in range(self._n_self, self._n_self + self._n_env):
            best = min(best, pin.computeDistance(self.geometry_model, self.geometry_data,
                                                 k).min_distance)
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

    def single_joint_radii(self, x: np.ndarray) -> np.ndarray:
        """Per joint k, the largest speed (m/s per rad/s) of any robot point when joint k alone
        moves at configuration ``x``, ``(dof,)``.

        Turning joint k alone turns everything it carries rigidly about its axis, so every
        point keeps its distance to that axis: the value holds along the whole single-joint
        motion, not only at ``x``. Each geometry is bounded by its local bounding sphere.
        """
        robot = self.robot
        q = robot.to_q(self._check_dof(x))
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model,
                                     self.geometry_data)
        J = self.data.J  # (6, nv), world frame: linear part at the world origin, then angular
        centres = np.array([self.geometry_data.oMg[g].act(self._sphere_centres[g])
                            for g in self._moving])
        V, W = J[:3, :robot.dof].T, J[3:, :robot.dof].T  # (dof, 3) each
        # Speed of each sphere centre for each joint alone: |v_k + w_k x c|, (dof, G).
        speed = np.linalg.norm(V[:, None, :] + np.cross(W[:, None, :], centres[None, :, :]),
                               axis=2)
        bound = speed + np.linalg.norm(W, axis=1)[:, None] * self._sphere_radii[None, :]
        return np.max(np.where(self._carried, bound, 0.0), axis=1)

    def single_joint_motion_is_free(self, x: np.ndarray, joint: int, delta: float, *,
                                    resolution_m: float, radii: np.ndarray | None = None
                                    ) -> bool:
        """Is the motion of ``joint`` alone by ``delta`` from the free configuration ``x`` free?
        The end configuration is assumed checked; the inner samples are spaced so that no robot
        point moves more than ``resolution_m`` between two checks (exact per-axis bound)."""
        radius = (radii if radii is not None else self.single_joint_radii(x))[joint]
        n = max(1, math.ceil(radius * abs(delta) / resolution_m))
        if n == 1:
            return True
        order = _bisection_order(n)
        X = np.repeat(np.asarray(x, dtype=float)[None, :], len(order), axis=0)
        X[:, joint] += delta * np.asarray(order, dtype=float) / n
        return self._all_free(X)

    def _all_free(self, X: np.ndarray) -> bool:
        """Are all rows of ``X`` free? In row order (callers put the likely failures first),
        or as one parallel batch where threads are available and the batch is long enough to
        pay for it."""
        if self.n_threads > 1 and len(X) > 4:
            return bool(np.all(self.are_free(X)))
        return all(self.is_free(row, validate=False) for row in X)

    def motion_samples(self, x_from: np.ndarray, x_to: np.ndarray, *,
                       resolution_m: float) -> np.ndarray:
        """Configurations ``(K, dof)`` along the straight joint-space segment, both ends
        included, spaced so that no robot point moves more than ``resolution_m`` between two
        consecutive samples (bound: :attr:`motion_radii`)."""
        if not (math.isfinite(resolution_m) and resolution_m > 0.0):
            raise InvalidInputError("must be a positive length in m", field="resolution_m")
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
        """True when every sample of :meth:`motion_samples` is free.

        Between two samples no robot point moves farther than ``resolution_m``, so at any
        instant every point is within ``resolution_m / 2`` of where it was at a free sample: a
        motion reported free comes no deeper than ``resolution_m / 2`` into anything, and with
        ``margin_m`` at least ``resolution_m / 2`` it touches no obstacle at all.
        """
        samples = self.motion_samples(x_from, x_to, resolution_m=resolution_m)
        # Ends first, then by bisection: a collision is found after few checks.
        order = [len(samples) - 1, 0, *_bisection_order(len(samples) - 1)]
        return self._all_free(samples[order])
