"""The collision world of one robot in one scene, checked by Coal through Pinocchio: its
construction and the queries at one configuration.

A world joins the robot's collision geometry and the scene's obstacles into one
``pin.GeometryModel`` with two kinds of pairs (:mod:`core.collision.pairs`): the robot's self
pairs (SRDF-filtered) and every moving robot geometry against every obstacle. Geometry fixed to
the base (a Panda's link 0) cannot move, so its pairs with obstacles are checked once, when the
world is built; if one collides, every configuration is in collision and
:attr:`StateQueries.static_collisions` says why.

:class:`StateQueries` answers for single configurations: free or not, which pairs touch, the
clearance (Coal's distances, the spheres' lower bounds), and the margin checks. The certified
checks of motions build on these: :class:`core.collision.cover.CollisionWorld`.

The world owns its ``pin.Data``/``pin.GeometryData``: make one world per request or thread.
"""

from __future__ import annotations

import bisect
import heapq
import math
from collections.abc import Sequence
from typing import Any, Self

import numpy as np
import pinocchio as pin

from core.collision._kernels import (
    chain_clearance_bound,
    chain_clearance_bounds,
    chain_close_pairs,
    chain_single_joint_radii,
    chain_solids_meet,
    solids_workspace,
)
from core.collision.apart import apart_pairs
from core.collision.hulls import (
    distance_model,
    loose_pairs,
    pieces_loose,
    pieces_model,
    robot_check_meshes,
    robot_hulls,
    robot_parts,
    robot_pieces,
)
from core.collision.layout import sphere_layout
from core.collision.pairs import (
    ContactPair,
    contact,
    margin_map,
    obstacle_name,
    plain_geometry_data,
    static_contacts,
)
from core.collision.revolved import RevolvedPair, near_pairs, revolved_pairs
from core.errors import InvalidInputError
from core.model.kinematics import Chain, cross
from core.model.robot import Robot
from core.model.scene import Mesh, Obstacle

__all__ = ["StateQueries"]


class StateQueries:
    """Collision queries at single configurations of ``robot`` among ``obstacles``.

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
        revolved: let the maps of :mod:`core.collision.revolved` stand in for the meshes of
            the self pairs they certify (chains whose states are checked on the meshes);
            off, those pairs' meshes are checked everywhere. The verdicts agree either way.
        solids: a state where spheres inside the robot's closed meshes overlap each other or
            meet a solid obstacle collides, before Coal is asked (:mod:`core.collision.solids`;
            chains). Off, Coal alone decides: the verdicts differ only where one solid lies
            wholly inside another, which Coal's surface test calls free.

    ``checks`` counts the configurations Coal checked so far (plain and with a margin),
    ``bounds`` those given a clearance bound by spheres (:meth:`clearance_bounds`),
    ``distances`` those whose clearance Coal measured (:meth:`exact_clearance`).
    """

    def __init__(self, robot: Robot, obstacles: Sequence[Obstacle] = (), *,
                 margin_m: float = 0.0, n_threads: int = 1, sphere_bounds: bool = True,
                 revolved: bool = True, solids: bool = True):
        if not (math.isfinite(margin_m) and 0.0 <= margin_m <= 1.0):
            raise InvalidInputError("must lie in [0, 1] m", field="margin_m")
        if n_threads < 1:
            raise InvalidInputError("must be at least 1", field="n_threads")
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.margin_m = float(margin_m)
        self.n_threads = int(n_threads)
        self.sphere_bounds = bool(sphere_bounds)
        self.revolved = bool(revolved)
        self.solids = bool(solids)
        self.model = robot.model
        geom = robot.collision_model.copy()
        # Self pairs proved to keep apart everywhere within the limits are not checked
        # (:mod:`core.collision.apart`): no configuration or motion can bring them together.
        for first, second in apart_pairs(robot):
            geom.removeCollisionPair(pin.CollisionPair(first, second))
        n_robot = geom.ngeoms
        self._links = list(robot.geometry_links) or [""] * n_robot
        names: set[str] = {geom.geometryObjects[i].name for i in range(n_robot)}
        for k, obstacle in enumerate(self.obstacles):
            name = obstacle_name(obstacle, k)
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
        # The state and margin checks' own copy, the robot's meshes bounded by oriented boxes
        # alone (core.collision.hulls.robot_check_meshes: the same verdicts, cheaper); the
        # distances stay on the world's model.
        # (Coal checks no OBB mesh against an OBBRSS one: the scene's meshes get such a copy
        # too, where the robot has some.)
        checked = robot_check_meshes(robot)
        if checked:
            checked = checked | {n_robot + k: o.collision_geometry(boxes_only=True)
                                 for k, o in enumerate(self.obstacles) if isinstance(o, Mesh)}
        self._check_model = distance_model(geom, checked)
        self._check_data = (self.geometry_data if self._check_model is geom
                            else self._make_geometry_data(self._check_model))
        # Broad phase (AABBs inflated by the margin) in front of the narrow phase: most of a
        # scene's pairs are far apart, and skipping them in C++ makes a Panda check in a
        # MotionBenchMaker scene several times cheaper than visiting every pair.
        self._broadphase = self._manager(self._check_data, self._check_model)
        self._callback = pin.CollisionCallBackDefault(self._check_model, self._check_data,
                                                      True)
        self._pool: pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager | None = None
        self.static_collisions = tuple(
            self._contact(i, o) for i, o in static_contacts(geom, fixed, obstacle_ids,
                                                            self.margin_m))
        # The spheres, the joints that carry them and the arrays of the compiled bounds
        # (:mod:`core.collision.layout`); kept as attributes, read on every check.
        # Distances are measured with the robot's meshes as their hulls: never more than the
        # meshes' own, so what they certify holds, at a fraction of the cost.
        # Where the robot's meshes are split into convex pieces that hold them (robots whose
        # hulls are loose, :mod:`core.collision.hulls`), a state check asks the pieces first
        # and the meshes only where a piece touches, and distances are measured on the pieces.
        self._pieces = pieces_model(geom, n_robot, robot_pieces(robot), robot_parts(robot),
                                    self._check_model)
        # States are checked on the pieces first unless they too touch often where the
        # meshes keep apart (:func:`core.collision.hulls.pieces_loose`); distances always are.
        self._pieces_first = self._pieces is not None and not pieces_loose(robot)
        if self._pieces is not None:
            self._distance_model = self._pieces.model
            self._distance_data = self._make_geometry_data(self._pieces.model,
                                                           self._pieces.n_robot)
            self._parts_data = self._make_geometry_data(self._pieces.parts,
                                                        self._pieces.n_robot)
            self._pieces_broadphase = self._manager(self._distance_data, self._pieces.model)
            self._pieces_callback = pin.CollisionCallBackDefault(
                self._pieces.model, self._distance_data, True)
            # The whole meshes' hulls too: one cheap query that bounds a pair's pieces from
            # below (the hull holds them), so a pair it holds apart skips their nine.
            self._hull_model: pin.GeometryModel | None = distance_model(geom,
                                                                        robot_hulls(robot))
            self._hull_data = self._make_geometry_data(self._hull_model)
        else:
            self._distance_model = distance_model(geom, robot_hulls(robot))
            self._distance_data = (self.geometry_data if self._distance_model is geom
                                   else self._make_geometry_data(self._distance_model))
            self._hull_model = None
        layout = sphere_layout(robot, geom, moving, self._n_self, obstacle_ids,
                               sphere_bounds=sphere_bounds, distance_geom=self._distance_model,
                               solids=solids)
        self.layout = layout
        # The spheres inside the robot's closed meshes (core.collision.solids), every self
        # pair they hold weighed alike; None where there are none.
        self._solids = layout.solid_arrays
        self._solid_scales = np.ones(0 if layout.solid_pairs is None else
                                     int(np.sum(layout.solid_pairs < self._n_self)))
        self._solid_work = (None if self._solids is None
                            else solids_workspace(self._solids[0]))
        self._motion_radii = layout.motion_radii
        self._moving = moving
        self._carried = layout.carried
        self._sphere_radii = layout.sphere_radii
        self._self_cols = layout.self_cols
        self._sphere_joints = layout.sphere_joints
        self._sphere_slot = layout.sphere_slot
        self._sphere_local = layout.sphere_local
        self._env_robot = layout.env_robot
        self._env_obstacle = layout.env_obstacle
        self._obstacles = layout.obstacles
        self.checks = 0
        self.bounds = 0
        self.distances = 0
        self._levels: dict[float, tuple[pin.GeometryData, Any,
                                        pin.CollisionCallBackDefault]] = {}
        self._self_factor = layout.self_factor
        # The bounds' weight on each self pair's distance (see clearance_bounds).
        # (Writeable, as every weight array the kernels are warmed up with: a read-only one
        # is another type to Numba, compiled again inside some request.)
        self._self_scales = np.full(self._n_self, 1.0 / self._self_factor)
        self._pair_radii = layout.pair_radii
        # Its inverse, infinite where a joint does not move a pair's geometries relative to
        # each other (the single-joint motions' weights).
        self._inverse_pair_radii = None
        if self._pair_radii is not None:
            with np.errstate(divide="ignore"):
                self._inverse_pair_radii = np.where(self._pair_radii > 0.0,
                                                    1.0 / self._pair_radii, np.inf)
        # Weights that leave every self pair out: bounds on the obstacles alone (the motion
        # checks' probes, obstacle_distance_bounds).
        self._obstacles_only = np.full(self._n_self, np.inf)
        # The self pairs a motion's cover certifies on their own (core.collision.cover): those
        # whose distance geometry often touches while their meshes keep apart
        # (core.collision.hulls.loose_pairs). Serial chains: their pair radii weigh them.
        own = loose_pairs(robot) if self._pair_radii is not None else frozenset()
        self._own_pairs = tuple(
            k for k in range(self._n_self)
            if (geom.collisionPairs[k].first, geom.collisionPairs[k].second) in own)
        # Their columns of the pair radii (each certified motion of a polyline reads them).
        self._own_radii = (None if self._pair_radii is None
                           else self._pair_radii[:, list(self._own_pairs)])
        # Those of them, and the self pairs near at most postures (core.collision.revolved:
        # near_pairs), two turning joints apart, mapped over one joint where a proof says
        # their meshes keep apart (core.collision.revolved): the state checks skip their
        # meshes there (checking the rest of the turned geometry instead, where the meshes
        # are checked; on pieces, only maps without a rest are taken).
        self._revolved: tuple[tuple[int, RevolvedPair], ...] = ()
        self._revolved_of: dict[int, RevolvedPair] = {}
        if self.revolved and layout.chain is not None and self._n_self:
            candidates = own | near_pairs(robot)
            wanted = {k: (pair.first, pair.second)
                      for k, pair in enumerate(geom.collisionPairs[:self._n_self])
                      if (pair.first, pair.second) in candidates}
            maps = revolved_pairs(robot, wanted.values()) if wanted else {}
            self._revolved = tuple(
                (k, maps[p]) for k, p in wanted.items()
                if p in maps and not (self._pieces_first and maps[p].rest is not None))
            self._revolved_of = dict(self._revolved)
        if self._revolved:
            self._make_mapped_checks(n_robot)
        # Per joint, the state check that leaves out the self pairs it cannot move
        # (is_free_moved), made when first asked; None where no pair is certified on its own.
        self._moved: dict[int, tuple[pin.GeometryData, Any,
                                     pin.CollisionCallBackDefault] | None] | None = (
            {} if self._own_pairs else None)
        self._chain = layout.chain
        self._direction_aware = layout.direction_aware
        self._radii_arrays = layout.radii_arrays
        self._bound_arrays = layout.bound_arrays
        self.exact = layout.exact

    def with_robot(self, robot: Robot) -> Self:
        """A world of the same kind, obstacles and settings for ``robot`` (the same robot with
        other limits, say): its own data and counters."""
        return self._like(robot, self.margin_m)

    def with_margin(self, margin_m: float) -> Self:
        """A world of the same kind, robot, obstacles and settings with another safety margin
        (``margin_m``): its own data and counters."""
        return self._like(self.robot, margin_m)

    def _like(self, robot: Robot, margin_m: float) -> Self:
        return type(self)(robot, self.obstacles, margin_m=margin_m, n_threads=self.n_threads,
                          sphere_bounds=self.sphere_bounds, revolved=self.revolved,
                          solids=self.solids)

    def clearance_bounds(self, X: np.ndarray, caps: np.ndarray | float = math.inf, *,
                         floor: float = -math.inf, self_scales: np.ndarray | None = None,
                         obstacles_only: bool = False) -> np.ndarray:
        """Per configuration of ``X`` ``(N, dof)``, a lower bound (m) on how far the robot
        keeps from collision, by spheres that hold its geometry (:mod:`core.collision.spheres`): no
        robot geometry comes within ``margin_m`` plus the bound of an obstacle, and no self
        pair within the bound times the self pairs' margin factor. At most ``caps``; below
        ``floor`` it may stop early (any value below ``floor`` then). Coal has no part in
        it; ``-inf`` where the bound is not derived (robots that are not chains).

        ``self_scales`` ``(self pairs,)``: each self pair's distance counts times its weight
        instead of over the margin factor (a motion's cover, :meth:`_pair_scales`: a pair the
        motion moves less than the measure counts farther; infinite: a pair it cannot move,
        left out). ``obstacles_only``: every self pair left out, the bound then holds the
        robot clear of the obstacles alone."""
        X = np.ascontiguousarray(X, dtype=float).reshape(-1, self.robot.dof)
        if self._bound_arrays is None or self.static_collisions:
            return np.full(len(X), -math.inf)
        caps = (np.full(len(X), float(caps)) if isinstance(caps, int | float)
                else np.ascontiguousarray(caps, dtype=float))
        if caps.shape != (len(X),):  # the kernel reads one per configuration, unchecked
            raise InvalidInputError(f"expected {len(X)} caps, got {caps.shape}")
        self.bounds += len(X)
        return chain_clearance_bounds(X, caps, float(floor), *self._bound_arrays, self.margin_m,
                                      self._obstacles_only if obstacles_only
                                      else self._scales(self_scales))

    def obstacle_distance_bounds(self, X: np.ndarray) -> np.ndarray:
        """Per configuration of ``X`` ``(N, dof)``, a lower bound (m) on the smallest
        distance from the robot to an obstacle, as :meth:`clearance` measures it, by the
        spheres alone (self pairs left out, no margin taken off); ``inf`` without obstacles,
        ``-inf`` where the bound is not derived (robots that are not chains)."""
        X = np.ascontiguousarray(X, dtype=float).reshape(-1, self.robot.dof)
        if not self._n_env:
            return np.full(len(X), math.inf)
        if self._bound_arrays is None:
            return np.full(len(X), -math.inf)
        self.bounds += len(X)
        return chain_clearance_bounds(X, np.full(len(X), math.inf), -math.inf,
                                      *self._bound_arrays, self.margin_m,
                                      self._obstacles_only) + self.margin_m

    def _scales(self, self_scales: np.ndarray | None) -> np.ndarray:
        """The self pairs' weights the kernels take: ``self_scales``, by default the plain
        ones (one over the margin factor)."""
        if self_scales is None:
            return self._self_scales
        if np.shape(self_scales) != (self._n_self,):  # the kernels read one per pair, unchecked
            raise InvalidInputError(f"expected {self._n_self} self-pair weights, "
                                    f"got {np.shape(self_scales)}")
        out = np.ascontiguousarray(self_scales, dtype=float)
        return out if out.flags.writeable else out.copy()

    def clearance_bound(self, x: np.ndarray, cap: float = math.inf, *,
                        floor: float = -math.inf, self_scales: np.ndarray | None = None
                        ) -> float:
        """:meth:`clearance_bounds` at the one configuration ``x`` ``(dof,)`` (half the
        cost of a batch of one)."""
        if self._bound_arrays is None or self.static_collisions:
            return -math.inf
        x = np.asarray(x, dtype=float)
        if x.shape != (self.robot.dof,):  # the kernel reads dof values, unchecked
            raise InvalidInputError(f"expected {self.robot.dof} joint values, got {x.shape}")
        self.bounds += 1
        return chain_clearance_bound(x, float(cap), float(floor), *self._bound_arrays,
                                     self.margin_m, self._scales(self_scales))

    def exact_clearance(self, x: np.ndarray, cap: float, *,
                        self_scales: np.ndarray | None = None) -> float:
        """How far the robot keeps from collision at ``x`` ``(dof,)``, as
        :meth:`clearance_bounds` measures it (obstacles less ``margin_m``, self pairs by
        their weights), at most ``cap``: Coal's distance for every pair the spheres cannot
        hold ``cap`` apart, the spheres' bound for the rest (so ``cap`` where they hold every
        pair). The robot's triangle meshes are measured as their hulls
        (:mod:`core.collision.hulls`): never more than the meshes' distance. Zero or less: some
        pair touches, or its hulls do (ask :meth:`is_free` for the verdict). ``-inf`` where
        it is not derived (see :attr:`exact`). ``self_scales``: the self pairs' weights, as
        for :meth:`clearance_bounds`."""
        if not self.exact or self.static_collisions:
            return -math.inf
        assert self._bound_arrays is not None
        scales = self._scales(self_scales)
        pairs, bounds = chain_close_pairs(x, float(cap), *self._bound_arrays, self.margin_m,
                                          scales)
        if not len(pairs):
            return float(cap)
        self.distances += 1
        gm, gdata = self._distance_model, self._distance_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gdata, self.robot.to_q(x))
        best = float(cap)
        n_self, margin, slack = self._n_self, self.margin_m, self.DISTANCE_SLACK_M
        weights = scales.tolist()

        def weighed(k: int, d: float) -> float:
            # The slack is taken off the distance itself: a self pair of weight w > 1 counts
            # w times its distance, and its slack too.
            if k >= n_self:
                return d - margin - slack
            return weights[k] * d - max(1.0, weights[k]) * slack
        # Nearest by the spheres first; once a pair's bound reaches the smallest distance
        # found, no later pair can go below it.
        hulls, placed = self._hull_model, False
        for k, bound in zip(pairs.tolist(), bounds.tolist(), strict=True):
            if bound >= best:
                break
            if hulls is not None:  # the whole hulls first, unless they keep the pair apart
                if not placed:
                    pin.updateGeometryPlacements(self.model, self.data, hulls,
                                                 self._hull_data)
                    placed = True
                h = pin.computeDistance(hulls, self._hull_data, k).min_distance
                if weighed(k, h) >= best:
                    continue
            value = weighed(k, self._bounding_distance(k))
            if value < best:
                best = value
                if best <= 0.0:
                    return best
        return best

    def _bounding_distance(self, pair: int) -> float:
        """Pair ``pair``'s distance as the distance model measures it (placements updated):
        with the robot's meshes as their hulls, or the least over their pieces' pairs; never
        more than the meshes' own."""
        gm, gdata = self._distance_model, self._distance_data
        if self._pieces is None:
            return pin.computeDistance(gm, gdata, pair).min_distance
        return min(pin.computeDistance(gm, gdata, p).min_distance
                   for p in self._pieces.pairs[pair])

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
    def _manager(self, gdata: pin.GeometryData, geom: pin.GeometryModel | None = None) -> Any:
        """A broad-phase manager over this world's geometries (or those of ``geom``), reading
        ``gdata``."""
        geom = self.geometry_model if geom is None else geom
        kind = (pin.BroadPhaseManager_NaiveCollisionManager
                if geom.ngeoms <= self.ALL_PAIRS_BROADPHASE_MAX_GEOMETRIES
                else pin.BroadPhaseManager_DynamicAABBTreeCollisionManager)
        return kind(self.model, geom, gdata)

    def _margin_map(self, extra_env: float, extra_self: float,
                    geom: pin.GeometryModel | None = None, n_robot: int | None = None
                    ) -> np.ndarray:
        """Security margins by geometry pair of this world's model (or of ``geom``, whose
        first ``n_robot`` geometries are the robot's): robot-obstacle pairs
        ``margin_m + extra_env``, self pairs ``extra_self``."""
        geom = self.geometry_model if geom is None else geom
        return margin_map(geom.ngeoms,
                          self.robot.collision_model.ngeoms if n_robot is None else n_robot,
                          self.margin_m + extra_env, extra_self)

    def _make_geometry_data(self, geom: pin.GeometryModel | None = None,
                            n_robot: int | None = None) -> pin.GeometryData:
        """Geometry data for this world's model (or ``geom``, whose first ``n_robot``
        geometries are the robot's) with the settings every one of this world's gets: no
        cached GJK guess (:func:`core.collision.pairs.plain_geometry_data`), and the safety
        margin on the robot-obstacle pairs."""
        geom = self.geometry_model if geom is None else geom
        gdata = plain_geometry_data(geom)
        if self.margin_m > 0.0:
            gdata.setSecurityMargins(geom, self._margin_map(0.0, 0.0, geom, n_robot),
                                     True, True)
        return gdata

    def _make_mapped_checks(self, n_robot: int) -> None:
        """The state check of a world with mapped pairs (:attr:`_revolved`): the checks'
        model with each map's rest (the turned geometry's triangles outside its stack) as a
        geometry of its own, paired with the other geometry; the mapped pairs left out of
        its broad phase (:meth:`_free_mapped` asks their meshes where the map does not
        certify). Self pairs keep no margin, the rests' included. Where states are checked on
        pieces first, the mapped pairs' pieces are left out of the pieces' check instead
        (those maps have no rest)."""
        # Per mapped pair: its index, the joint of its map, the map's intervals and per joint
        # whether it moves the pair (all joints where the pair radii are not derived).
        self._map_checks = tuple(
            (k, mapped.column, mapped.starts, mapped.ends,
             tuple(True for _ in range(self.robot.dof)) if self._pair_radii is None
             else tuple(bool(v > 0.0) for v in self._pair_radii[:, k].tolist()))
            for k, mapped in self._revolved)
        self._rest_pairs: dict[int, int] = {}
        self._rest_distance: dict[int, tuple[pin.GeometryModel, pin.GeometryData]] = {}
        if self._pieces_first:
            assert self._pieces is not None
            for k, _ in self._revolved:
                for n in self._pieces.pairs[k]:
                    self._distance_data.deactivateCollisionPair(n)
            return
        model = self._check_model.copy()
        rests = []
        for k, mapped in self._revolved:
            if mapped.rest is None:
                continue
            turned = model.geometryObjects[mapped.turned]
            rest = model.addGeometryObject(pin.GeometryObject(
                f"{turned.name}#rest", turned.parentJoint, turned.parentFrame,
                turned.placement, mapped.rest))
            rests.append(rest)
            model.addCollisionPair(pin.CollisionPair(mapped.other, rest))
            self._rest_pairs[k] = len(model.collisionPairs) - 1
        gdata = plain_geometry_data(model)
        if self.margin_m > 0.0:
            margins = margin_map(model.ngeoms, n_robot, self.margin_m, 0.0)
            margins[rests, :] = 0.0
            margins[:, rests] = 0.0
            gdata.setSecurityMargins(model, margins, True, True)
        for k, _ in self._revolved:
            gdata.deactivateCollisionPair(k)
        self._mapped_model, self._mapped_data = model, gdata
        # Per mapped pair with a rest that has a hull: that hull and the other geometry's
        # hull (or the geometry itself, a primitive), a model of their own (its two
        # placements cost a fraction of the whole distance model's).
        hulls = robot_hulls(self.robot)
        for k, mapped in self._revolved:
            if mapped.rest_hull is None:
                continue
            pair = pin.GeometryModel()
            other = hulls.get(mapped.other,
                              self.geometry_model.geometryObjects[mapped.other].geometry)
            for g, shape in ((mapped.turned, mapped.rest_hull), (mapped.other, other)):
                obj = self.geometry_model.geometryObjects[g]
                pair.addGeometryObject(pin.GeometryObject(
                    obj.name, obj.parentJoint, obj.parentFrame, obj.placement, shape))
            pair.addCollisionPair(pin.CollisionPair(0, 1))
            self._rest_distance[k] = (pair, plain_geometry_data(pair))
        self._mapped_broadphase = self._manager(gdata, model)
        self._mapped_callback = pin.CollisionCallBackDefault(model, gdata, True)

    def _mapped_pairs_free(self, x: np.ndarray, moved: int | None,
                           model: pin.GeometryModel, gdata: pin.GeometryData,
                           placed: bool) -> bool:
        """Are the mapped pairs free at ``x``: each certified by its map (its angle inside an
        interval), else its meshes checked on ``model``/``gdata`` (placed there first unless
        ``placed``: the joints' placements are the check's just made)? With ``moved``
        (:meth:`_free_mapped`), only the pairs that joint moves. (RevolvedPair.interval's
        test, unrolled: this runs on every check.)"""
        for k, column, starts, ends, movers in self._map_checks:
            if moved is not None and not movers[moved]:
                continue
            angle = x[column]
            i = bisect.bisect_right(starts, angle) - 1
            if i >= 0 and starts[i] < angle < ends[i]:
                continue
            if not placed:
                pin.updateGeometryPlacements(self.model, self.data, model, gdata)
                placed = True
            if pin.computeCollision(model, gdata, k):
                return False
        return True

    def _mapped_free_on_pieces(self, x: np.ndarray, moved: int | None = None) -> bool:
        """After the pieces' check (placements made at ``x``) found every other pair free:
        are the mapped pairs free, each certified by its map or its meshes checked?
        ``moved``: as for :meth:`_free_mapped`."""
        return self._mapped_pairs_free(x, moved, self._check_model, self._check_data, False)

    def _free_mapped(self, x: np.ndarray, q: np.ndarray, gdata: pin.GeometryData,
                     broadphase: Any, callback: pin.CollisionCallBackDefault,
                     moved: int | None = None) -> bool:
        """:meth:`is_free` of a world with mapped pairs, at ``x`` (``q`` Pinocchio's): the
        broad phase over every pair but the mapped ones (their rests in), then each mapped
        pair's meshes where its angle lies outside the map's intervals. ``moved``: the one
        joint turned from a free configuration (:meth:`is_free_moved`): pairs it does not
        move keep their verdict."""
        if pin.computeCollisions(self.model, self.data, broadphase, callback, q):
            return False
        return self._mapped_pairs_free(x, moved, self._mapped_model, gdata, True)

    # ------------------------------------------------------------------------ queries
    @property
    def n_pairs(self) -> int:
        """Pairs checked per configuration (self + robot-obstacle)."""
        return len(self.geometry_model.collisionPairs)

    @property
    def measures_hulls(self) -> bool:
        """Whether the robot's distances are bounded on its hulls or pieces first: then
        :meth:`clearance` with ``exact=False`` costs less than the distance itself."""
        return self._distance_model is not self.geometry_model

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
        return contact(self.geometry_model, self._links, self.robot.collision_model.ngeoms,
                       i, j)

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

        Where spheres inside the robot's closed meshes overlap (:meth:`_solids_meet`), ``x``
        collides before Coal is asked; else Coal decides (:meth:`_coal_free`).
        """
        if self.static_collisions:
            return False
        x = self._check_dof(x) if validate else x
        if self._solids is not None and self._solids_meet(x):
            return False
        return self._coal_free(x)

    def _coal_free(self, x: np.ndarray) -> bool:
        """:meth:`is_free` as Coal decides it alone, without the solids: what a certified
        motion checks between free configurations (:mod:`core.collision.cover`). From a
        configuration whose solids keep apart, they can come to overlap only through a contact
        of their surfaces, which the cover excludes to its resolution (a geometry thinner than
        that aside, as for any contact): there the solids would cost a check each and add no
        verdict. ``x`` is not validated."""
        if self.static_collisions:
            return False
        q = self.robot.to_q(x)
        self.checks += 1
        if self._pieces_first:
            return self._free_on_pieces(q) and (not self._revolved
                                                or self._mapped_free_on_pieces(x))
        if self._revolved:
            return self._free_mapped(x, q, self._mapped_data, self._mapped_broadphase,
                                     self._mapped_callback)
        return not pin.computeCollisions(self.model, self.data, self._broadphase,
                                         self._callback, q)

    def is_free_moved(self, x: np.ndarray, joint: int) -> bool:
        """:meth:`is_free` at ``x`` ``(dof,)``, reached from a free configuration by moving
        ``joint`` alone (a lattice neighbour, a point of a single-joint edge): the self pairs
        that joint does not move relative to each other (no joint between their geometries
        turned) stand as they stood there, free, and need no check again; the others and
        every robot-obstacle pair are checked. The same verdict as :meth:`is_free`, without
        the pairs that cannot have changed where that pays (:meth:`_moved_checker`): on a
        UR5 its base and upper arm wherever the elbow or a wrist turns, its forearm and second
        wrist wherever the shoulder, the elbow or the last wrist does. ``x`` is not
        validated. The solids first, as for :meth:`is_free`."""
        if self.static_collisions:
            return False
        if self._solids is not None and self._solids_meet(x):
            return False
        return self._coal_free_moved(x, joint)

    def _coal_free_moved(self, x: np.ndarray, joint: int) -> bool:
        """:meth:`is_free_moved` as Coal decides it alone (see :meth:`_coal_free`)."""
        if self._moved is None or self.static_collisions:
            return self._coal_free(x)
        checker = (self._moved[joint] if joint in self._moved
                   else self._moved_checker(joint))
        if checker is None:
            return self._coal_free(x)
        q = self.robot.to_q(x)
        self.checks += 1
        if self._pieces_first:
            return self._free_on_pieces(q, *checker) and (
                not self._revolved or self._mapped_free_on_pieces(x, joint))
        if self._revolved:
            return self._free_mapped(x, q, *checker, moved=joint)
        return not pin.computeCollisions(self.model, self.data, checker[1], checker[2], q)

    def _moved_checker(self, joint: int) -> tuple[pin.GeometryData, Any,
                                                   pin.CollisionCallBackDefault] | None:
        """The state check of :meth:`is_free_moved` for ``joint``: the check's data (the
        pieces' where the robot's states are checked on them first) with the self pairs the
        joint does not move deactivated, its broad phase and callback; None (kept) where the
        joint moves every pair certified on its own (:func:`core.collision.hulls.loose_pairs`).
        Those pairs' meshes sit millimetres apart, and their narrow phase is much of a check
        (the UR5's: 36 us a check with them, 19 us without, in a MotionBenchMaker scene);
        the other pairs' rarely pays for the data (a Panda's: 1 us of 11 saved, for 0.3-1 ms
        of a copy of the check's data per joint, much of a short plan)."""
        assert self._moved is not None and self._pair_radii is not None
        still = np.flatnonzero(self._pair_radii[joint] == 0.0).tolist()
        checker = None
        if set(still) & set(self._own_pairs):
            if self._pieces_first:
                assert self._pieces is not None
                geom, gdata = self._pieces.model, self._distance_data.copy()
                off = [n for k in still for n in self._pieces.pairs[k]]
            elif self._revolved:
                # (The rests of the mapped pairs the joint does not move go too.)
                geom, gdata = self._mapped_model, self._mapped_data.copy()
                off = still + [self._rest_pairs[k] for k in still if k in self._rest_pairs]
            else:
                geom, gdata, off = self._check_model, self._check_data.copy(), still
            for n in off:
                gdata.deactivateCollisionPair(n)
            # The data is kept beside the manager and callback that point into it.
            checker = (gdata, self._manager(gdata, geom),
                       pin.CollisionCallBackDefault(geom, gdata, True))
        self._moved[joint] = checker
        return checker

    def _free_on_pieces(self, q: np.ndarray, gdata: pin.GeometryData | None = None,
                        broadphase: Any = None,
                        callback: pin.CollisionCallBackDefault | None = None) -> bool:
        """:meth:`is_free` on a robot with pieces, at ``q`` (Pinocchio's coordinates).

        The pieces hold the meshes: where none touches anything, the meshes touch nothing.
        Where two do, their own triangles are asked (each piece's part of its mesh): the
        parts split the mesh's triangles, so the meshes touch exactly where some pair of
        parts does, and a pair of parts only where its pieces do. A pair of pieces whose
        parts keep apart is left out and the pieces asked again (their placements kept),
        until none touches or a pair of parts does; the pairs left out are put back before
        the answer. (Asking the whole meshes once a pair of parts kept apart cost a UR10
        check 2-4% more.)"""
        pieces = self._pieces
        assert pieces is not None
        if gdata is None:
            gdata, broadphase = self._distance_data, self._pieces_broadphase
            callback = self._pieces_callback
        assert callback is not None
        parts = pieces.parts
        apart: list[int] = []
        try:
            touching = pin.computeCollisions(self.model, self.data, broadphase, callback, q)
            if touching:  # the parts' placements at q, made once
                pin.updateGeometryPlacements(self.model, self.data, parts, self._parts_data)
            while touching:
                hit = callback.collisionPairIndex
                if pin.computeCollision(parts, self._parts_data, hit):
                    return False
                apart.append(hit)
                gdata.deactivateCollisionPair(hit)
                touching = pin.computeCollisions(broadphase, callback)
            return True
        finally:
            for n in apart:
                gdata.activateCollisionPair(n)

    def colliding_pairs(self, x: np.ndarray) -> list[ContactPair]:
        """Every pair in contact at ``x``, base-fixed ones included, in pair order: those Coal
        finds in contact and those whose solids overlap (:meth:`_solid_pairs`)."""
        x = self._check_dof(x)
        q = self.robot.to_q(x)
        pin.computeCollisions(self.model, self.data, self.geometry_model, self.geometry_data,
                              q, False)
        hits = list(self.static_collisions)
        overlapping = self._solid_pairs(x)
        for k, result in enumerate(self.geometry_data.collisionResults):
            if result.isCollision() or k in overlapping:
                pair = self.geometry_model.collisionPairs[k]
                hits.append(self._contact(pair.first, pair.second))
        return hits

    def _solids_meet(self, x: np.ndarray) -> bool:
        """Do spheres inside the robot's closed meshes overlap each other or meet a solid
        obstacle (within ``margin_m``) at ``x``? Then ``x`` collides
        (:mod:`core.collision.solids`). Only for worlds that have such spheres."""
        assert self._solids is not None
        if not (x.flags.writeable and x.flags.c_contiguous):
            x = np.array(x, dtype=float)  # (another array type would be compiled anew)
        return chain_solids_meet(x, *self._solids, self.margin_m, self._solid_work)

    def _solid_pairs(self, x: np.ndarray) -> set[int]:
        """The world's pairs (indices into its collision pairs) whose solids overlap at ``x``
        (:meth:`_solids_meet`)."""
        if self._solids is None:
            return set()
        found, _ = chain_close_pairs(x, 0.0, *self._solids, self.margin_m, self._solid_scales)
        numbers = self.layout.solid_pairs
        assert numbers is not None
        out = {int(numbers[n]) for n in found.tolist()}
        return out

    def clearance(self, x: np.ndarray, *, exact: bool = True) -> float:
        """Smallest distance (m) from the robot to any obstacle at ``x``; ``inf`` without
        obstacles. Zero or negative means contact (Coal's signed distance where it gives one).
        ``exact=False``: a lower bound instead, as the robot's hulls or pieces measure it where
        it has them, less :data:`DISTANCE_SLACK_M` (the meshes' own distance is left out,
        often most of the cost), else the distance itself."""
        if not self._n_env:
            return math.inf
        x = np.ascontiguousarray(self._check_dof(x))
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model,
                                     self.geometry_data, self.robot.to_q(x))
        # Each pair's distance is bounded from below by its bounding spheres (free), then by
        # its hulls or pieces where the robot has them (:mod:`core.collision.hulls`: a GJK
        # query, where a mesh's own distance goes triangle by triangle and costs a hundred
        # times more). The pair of least bound is refined next, its bound by the hulls, then
        # by the meshes' own distance, until the least bound is a measured distance: the
        # smallest. A scene of a thousand obstacles costs a few queries, and a mesh robot
        # mostly one mesh distance.
        hulls = self._distance_model is not self.geometry_model
        if hulls:
            pin.updateGeometryPlacements(self.model, self.data, self._distance_model,
                                         self._distance_data)
        # The spheres' bounds, smallest first: on a chain, every pair's own spheres
        # (compiled, the self pairs left out, no margin); else each geometry's one sphere.
        # Spheres that overlap bound no signed distance (a pair's depth may pass theirs):
        # such a pair is measured before any answer (-inf).
        if self._bound_arrays is not None:
            pairs, bounds = chain_close_pairs(x, math.inf, *self._bound_arrays, 0.0,
                                              self._obstacles_only)
            pairs = pairs - self._n_self
        else:
            centres = self._world_sphere_centres()
            obstacles = self._obstacles
            gap = (np.linalg.norm(centres[self._env_robot]
                                  - obstacles.centre[self._env_obstacle], axis=1)
                   - self._sphere_radii[self._env_robot]
                   - obstacles.radius[self._env_obstacle])
            pairs = np.argsort(gap, kind="stable")
            bounds = gap[pairs]
        ordered = list(zip(np.where(bounds > 0.0, bounds, -math.inf).tolist(), pairs.tolist(),
                           strict=True))
        # The pairs refined so far: (bound, stage, pair), stage 1 the hulls', 2 the distance
        # itself; the spheres' bounds are taken in their order beside them.
        refined: list[tuple[float, int, int]] = []
        i = 0
        while True:
            if refined and (i == len(ordered) or refined[0][0] <= ordered[i][0]):
                bound, stage, k = heapq.heappop(refined)
            else:
                (bound, k), stage = ordered[i], 0
                i += 1
            if stage == 2:
                return bound
            if stage == 1 and not exact:
                # GJK on the hulls stops within a relative 1e-6 of their distance, which
                # may then pass the meshes' by as much: the slack keeps it below.
                return bound - self.DISTANCE_SLACK_M
            pair = self._n_self + k
            if stage == 0 and hulls:
                # (Overlapping hulls bound no depth either: measured before an exact answer.)
                hull = self._bounding_distance(pair)
                heapq.heappush(refined, (max(bound, hull) if hull > 0.0 or not exact
                                         else -math.inf, 1, k))
            else:
                d = pin.computeDistance(self.geometry_model, self.geometry_data,
                                        pair).min_distance
                heapq.heappush(refined, (d, 2, k))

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
        meet = (np.zeros(len(X), dtype=bool) if self._solids is None
                else chain_clearance_bounds(X, np.zeros(len(X)), 0.0, *self._solids,
                                            self.margin_m, self._solid_scales) < 0.0)
        if self._pool is None:
            self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.model, self._check_model, self.n_threads)
            # Every pooled data gets this world's request settings (margins, no cached guess)
            # and its placements, made first: a data no check has placed yet holds whatever
            # its memory held, and the pool's dynamic tree refused such a placement now and
            # then ("the bounding volume has a negative volume").
            pin.updateGeometryPlacements(self.model, self.data, self._check_model,
                                         self._check_data, self.robot.to_q(self.robot.reference))
            self._pool.update(self._check_data)
        Q = np.asfortranarray(self.robot.to_q(X).T)
        hits = pin.computeCollisionsInParallel(self.n_threads, self._pool, Q, True)
        return ~(np.asarray(hits, dtype=bool) | meet)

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


    def _free_with_margin(self, x: np.ndarray, margin: float) -> bool:
        """Is ``x`` free with every pair held ``margin`` apart (on top of ``margin_m``)? As
        Coal decides it: a certified motion's check (see :meth:`_coal_free`)."""
        checker = self._levels.get(margin)
        if checker is None:
            gdata = self._check_data.copy()  # the plain settings (no cached guess), then:
            gdata.setSecurityMargins(self._check_model,
                                     self._margin_map(margin, margin * self._self_factor),
                                     True, True)
            # The data is kept beside the manager and callback that point into it.
            checker = self._levels[margin] = (
                gdata,
                self._manager(gdata, self._check_model),
                pin.CollisionCallBackDefault(self._check_model, gdata, True))
        self.checks += 1
        return not pin.computeCollisions(self.model, self.data, checker[1], checker[2],
                                         self.robot.to_q(x))
