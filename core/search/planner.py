"""Planning to a goal point: the paper's best-first search over the joint lattice.

``plan_path(world, goal, options)`` searches the lattice of step ``step_rad`` rooted at the
start with the energy (1), time (2) or weighted (3) evaluation function, lazily checking states
and transitions against the collision world and accumulating the forbidden ones. Two additions
make it finish in clutter:

- Goal snapping: when an expanded vertex brings the end effector closer to the goal than any
  before it, a position-only inverse kinematics solution is sought from that vertex and the
  straight joint-space motion to it is checked; if it is free the plan ends there. This is how
  the plan reaches a 1 cm tolerance that a 0.1 rad lattice cannot hit by itself.
- Orientation (``orientation``, optional): the goal may also ask for the tool's whole rotation
  or for one tool axis along a direction (:class:`core.model.orientation.Orientation`). The
  paper's estimate stays the distance to the goal point: the orientation is met by the goal
  configurations (the goal set's and the snap's inverse kinematics solve for it), and a vertex
  ends the plan only when it meets both tolerances. Before searching, at least one free goal
  configuration must be found: none at all within the limits is ``goal_unreachable``, only
  colliding ones ``no_path`` with their contacts (both sampled answers: the goal set's seeds
  spread over the whole joint range).
- Restarts (``refinements``): when the search at one step exhausts its lattice, it starts again
  at half the step; when it runs out of its share of the budget instead, it starts again with
  single steps only (if it had long moves), then at 1.5 times the step with freshly drawn goal
  targets (the forbidden states found so far are not reused: the new lattice has other
  vertices). An attempt's share is counted in expansions (``restart_expansions``, doubling
  from one attempt to the next), so when a search restarts does not depend on the machine's
  speed.

Every transition of the plan, lattice steps and the final snap alike, is checked as a motion:
no robot point moves more than ``motion_resolution_m`` between two checked configurations.
A posture the drives cannot hold against gravity (:mod:`core.model.statics`) is forbidden as
a collision is, and a start beyond the effort limits is refused.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld, ContactPair
from core.errors import InvalidInputError
from core.model._kernels import chain_hands
from core.model.kinematics import (
    ee_levers,
    reach_radius,
    solve_oriented_ik,
    solve_position_ik,
    tool_rotation,
)
from core.model.orientation import Orientation, OrientationKind
from core.model.robot import Robot
from core.model.statics import GRAVITY_SHARE
from core.search.best_first import Queue, SearchBudget, SearchOutcome, SearchStatus, best_first
from core.search.connect import ConnectOutcome, connect, held_along, shortcut
from core.search.costs import Criterion, EnergyCriterion, TimeCriterion
from core.search.goal_set import GoalSet
from core.search.heuristics import ObstacleAwareDistance, StraightLine
from core.search.lattice import Lattice, Vertex, split
from core.search.lattice_search import (
    ENERGY,
    FIELD,
    TARGET,
    TIME,
    FieldArrays,
    OpenList,
    fits,
    lattice_best_first,
)
from core.search.options import Heuristic, PlannerOptions, PlanResult, PlanStatus

__all__ = ["GoalSet", "Heuristic", "PlanResult", "PlanStatus", "PlannerOptions", "plan_path"]


def _criterion(world: CollisionWorld, options: PlannerOptions) -> EnergyCriterion | TimeCriterion:
    robot = world.robot
    levers = ee_levers(robot)
    if options.criterion is Criterion.ENERGY:
        force = np.array(options.force if options.force is not None else robot.effort_limit)
        if force.shape != (robot.dof,):
            raise InvalidInputError(f"expected {robot.dof} values", field="force")
        return EnergyCriterion(force=force, lever_m=float(levers.max()))
    velocity = np.array(options.velocity if options.velocity is not None
                        else robot.velocity_limit)
    if velocity.shape != (robot.dof,):
        raise InvalidInputError(f"expected {robot.dof} values", field="velocity")
    return TimeCriterion(velocity=velocity, ee_speed_mps=float(np.dot(levers, velocity)))


def _start_problems(world: CollisionWorld, x: np.ndarray) -> tuple[str, tuple[ContactPair, ...]]:
    robot = world.robot
    outside = np.flatnonzero(~robot.within_limits(x))
    if outside.size:
        k = int(outside[0])
        return (f"joint {robot.joint_names[k]} is at {x[k]:.4f}, outside "
                f"[{robot.lower[k]:.4f}, {robot.upper[k]:.4f}]"), ()
    if not world.is_free(x):
        pairs = tuple(world.colliding_pairs(x))
        names = ", ".join(f"{p.first_link} with {p.second_link}" for p in pairs[:5])
        return f"the start configuration is in collision: {names}", pairs
    shares = robot.gravity_shares(x)
    k = int(np.argmax(shares))
    if shares[k] > 1.0:
        return (f"holding the start against gravity takes {shares[k]:.3f} times the effort "
                f"limit of joint {robot.joint_names[k]}: no motion from it keeps the limits"), ()
    return "", ()


class _StepSearch:
    """The search at one lattice step: caches, heuristic, checks and goal snapping."""

    def __init__(self, world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
                 options: PlannerOptions, criterion: EnergyCriterion | TimeCriterion,
                 step: float, goal_set: GoalSet, field: Callable[[], Any],
                 long_moves: tuple[int, ...], data: pin.Data | None = None,
                 orientation: Orientation | None = None):
        self.world, self.goal, self.options = world, goal, options
        self.orientation = orientation
        self.criterion = criterion
        self.robot = world.robot
        self.lattice = Lattice(origin=start, step_rad=step, lower=self.robot.lower,
                               upper=self.robot.upper, long_moves=long_moves)
        self.step = step
        self.goal_set = goal_set
        self.data = data if data is not None else self.robot.model.createData()
        self.r1 = StraightLine(goal)
        self._r1: dict[Vertex, float] = {}
        self._radii: dict[Vertex, np.ndarray] = {}
        # Per checked vertex, the spheres' clearance bound (CollisionWorld.clearance_bound),
        # capped at the longest single move's reach: no move needs more.
        self._bounds: dict[Vertex, float] = {}
        self._edge_cap = float(np.max(world.motion_radii)) * step * max((1, *long_moves))
        self._step_cost = {(k, s): criterion.edge(np.eye(self.robot.dof)[k] * step * s)
                           for k, s in self.lattice.moves()}
        self._best_r1_snap = math.inf
        self._best_set_snap: dict[int, float] = {}
        self._field = field  # builds (once) the obstacle-aware distance and its scale
        self._target_costs: dict[Vertex, list[float]] = {}
        self._costs_version = goal_set.version
        self._geo: dict[Vertex, float] = {}
        self._hands: dict[Vertex, np.ndarray] = {}
        # The share of the effort limits gravity may ask at a vertex: GRAVITY_SHARE, or as
        # much as at the start where that asks more (the robot is there, and its
        # neighbours ask about as much).
        self._hold = max(GRAVITY_SHARE, self.robot.gravity_ratio(start, self.data))
        self.overloaded = 0  # vertices free of collision but refused for it

    def _ee(self, v: Vertex) -> np.ndarray:
        hand = self._hands.get(v)
        if hand is None:
            hand = self._hands_of([v])[0]
        return hand

    def _hands_of(self, vertices: list[Vertex]) -> np.ndarray:
        """Hand positions ``(N, 3)`` of vertices not seen before (compiled forward kinematics
        where the robot is a chain, else one by one), kept for the straight-line R1."""
        chain = self.world.chain
        if chain is None:
            hands = np.array([self.robot.ee_position(self.lattice.config(v), self.data)
                              for v in vertices])
        else:
            hands = chain_hands(self.lattice.configs(vertices), *chain.arrays)
        self._hands.update(zip(vertices, hands, strict=True))
        return hands

    # -- the paper's R1 and the heuristics
    def distance(self, v: Vertex) -> float:
        d = self._r1.get(v)
        if d is None:
            d = self._r1[v] = self.r1(self._ee(v))
        return d

    def straight_line(self, v: Vertex) -> float:
        return self.criterion.heuristic(self.distance(v))

    def to_goal_set(self, v: Vertex) -> float:
        x = self.lattice.config(v)
        return float(self.criterion.edges(self.goal_set.target_array() - x).min())

    def around_obstacles(self, v: Vertex) -> float:
        h = self._geo.get(v)
        if h is None:
            distance, scale = self._field()
            h = self._geo[v] = scale * distance(self._ee(v))
        return h

    def around_obstacles_many(self, vertices: list[Vertex]) -> list[float]:
        """``around_obstacles`` of several vertices (the open ones when the list joins, or
        an expansion's new ones), with the hand positions and field values of all at once."""
        fresh = [v for v in vertices if v not in self._geo]
        if fresh:
            distance, scale = self._field()
            values = scale * distance.many(self._hands_of(fresh))
            self._geo.update(zip(fresh, values.tolist(), strict=True))
        geo = self._geo
        return [geo[v] for v in vertices]

    def _fresh_target_costs(self) -> None:
        if self._costs_version != self.goal_set.version:  # a target moved
            self._target_costs.clear()
            self._costs_version = self.goal_set.version

    def to_target(self, i: int) -> Queue[Vertex]:
        """The open list towards target i; its estimate is infinite (the list stays empty)
        if the target cannot be made. The target is made when the list first asks."""

        def many(vertices: list[Vertex]) -> list[float]:
            """The estimates of several vertices: the costs to every target of those not
            known yet, as one array operation (the other lists then read them; a row's cost
            is the same however many are asked together: :meth:`EnergyCriterion.edges`)."""
            self._fresh_target_costs()
            if len(self.goal_set) <= i and self.goal_set.ensure(i + 1) <= i:
                return [math.inf] * len(vertices)
            known = self._target_costs
            todo = [v for v in vertices if len(known.get(v, ())) <= i]
            if todo:
                targets = self.goal_set.target_array()
                X = self.lattice.configs(todo)
                rows = self.criterion.edges(
                    (targets[None, :, :] - X[:, None, :]).reshape(-1, X.shape[1])
                ).reshape(len(todo), len(targets)).tolist()
                known.update(zip(todo, rows, strict=True))
            return [known[v][i] for v in vertices]

        def h(v: Vertex) -> float:
            return many([v])[0]

        return Queue(h, start_after=i * self.options.target_stagger, estimate_many=many)

    def _heuristic(self) -> Heuristic:
        """The estimate this search runs: the requested one, or the obstacle-aware one where
        it would aim at goal targets and no free IK solution was found."""
        kind = self.options.heuristic
        if kind in (Heuristic.GOAL_SET, Heuristic.COMBINED) and not self.goal_set.ensure(1):
            return Heuristic.OBSTACLE_AWARE
        return kind

    def queues(self) -> list[Queue[Vertex]]:
        kind = self._heuristic()
        if kind is Heuristic.STRAIGHT_LINE:
            return [Queue(self.straight_line)]
        if kind is Heuristic.OBSTACLE_AWARE:
            return [Queue(self.around_obstacles, estimate_many=self.around_obstacles_many)]
        if kind is Heuristic.GOAL_SET:
            return [Queue(self.to_goal_set)]
        # One open list per target: the nearest target in joint space is not always the
        # easiest to reach, and each list pursues its own while sharing what is found.
        # Later targets join one by one, so easy problems never pay for them.
        return [*(self.to_target(i) for i in range(self.options.goal_set_size)),
                Queue(self.around_obstacles, start_after=self.options.second_queue_after,
                      estimate_many=self.around_obstacles_many)]

    def run(self, budget: SearchBudget, clock: Callable[[], float]) -> SearchOutcome[Vertex]:
        """The search at this step: compiled (:mod:`core.search.lattice_search`) for the
        obstacle-aware and combined estimates on a chain, else the general search."""
        kind = self._heuristic()
        chain = self.world.chain
        if (not self.options.compiled_search or chain is None or not fits(self.lattice)
                or kind not in (Heuristic.COMBINED, Heuristic.OBSTACLE_AWARE)):
            return best_first(tuple([0] * self.robot.dof), neighbours=self.neighbours,
                              heuristic=self.queues(), weight=self.options.weight,
                              is_goal=self.is_goal, accept_vertex=self.accept_vertex,
                              accept_edge=self.accept_edge, finish=self.finish,
                              budget=budget, clock=clock)
        opts = self.options
        lists = [OpenList(FIELD, 0, 0)] if kind is Heuristic.OBSTACLE_AWARE else [
            *(OpenList(TARGET, i, i * opts.target_stagger) for i in range(opts.goal_set_size)),
            OpenList(FIELD, 0, opts.second_queue_after)]
        crit = self.criterion
        cost_kind, cost_weights = ((ENERGY, crit.force) if isinstance(crit, EnergyCriterion)
                                   else (TIME, crit.velocity))
        dof = self.robot.dof

        def targets(n: int) -> np.ndarray:
            if n:
                self.goal_set.ensure(n)
            return np.ascontiguousarray(self.goal_set.target_array(),
                                        dtype=float).reshape(-1, dof)

        def field() -> FieldArrays:
            distance, scale = self._field()
            return FieldArrays(distance.cells, distance.origin, float(distance.voxel_m),
                               distance.goal, float(distance.penalty), float(scale))

        return lattice_best_first(
            self.lattice, move_cost=[self._step_cost[m] for m in self.lattice.moves()],
            cost_kind=cost_kind, cost_weights=np.asarray(cost_weights, dtype=float),
            lists=lists, weight=opts.weight, targets=targets, field=field,
            chain_arrays=chain.arrays, goal=self.goal, is_goal=self.is_goal_at,
            accept_vertex=self.accept_vertex, accept_edge=self.accept_edge,
            finish=lambda v, _: self.finish(v), budget=budget, clock=clock)

    def neighbours(self, v: Vertex) -> list[tuple[Vertex, float]]:
        return [(n, self._step_cost[(k, s)]) for n, k, s in self.lattice.neighbours(v)]

    # -- lazy checks
    def accept_vertex(self, v: Vertex, parent: Vertex | None = None) -> bool:
        # The spheres' bound first: positive, the vertex is free, and every move into it
        # that no robot point makes longer than the bound is free too (accept_edge).
        # And a posture the drives cannot hold against gravity is forbidden as a collision is
        # (robots that hold every posture skip the check: core.model.statics).
        # From an accepted (free) parent, one joint turned: the self pairs it cannot move
        # keep their verdict (CollisionWorld.is_free_moved).
        x = self.lattice.config(v)
        bound = self._bounds[v] = self.world.clearance_bound(x, self._edge_cap, floor=0.0)
        if bound <= 0.0:
            if parent is None:
                free = self.world.is_free(x, validate=False)
            else:
                free = self.world.is_free_moved(x, _turned(parent, v))
            if not free:
                return False
        if self.robot.gravity_ratio(x, self.data) > self._hold:
            self.overloaded += 1
            return False
        return True

    def accept_edge(self, u: Vertex, v: Vertex) -> bool:
        k = _turned(u, v)
        x = self.lattice.config(u)
        radii = self._radii.get(u)
        if radii is None:
            radii = self._radii[u] = self.world.single_joint_radii(x, validate=False)
        # Joint k alone turns: no point moves farther than radii[k] times the angle from u
        # or from v (a turn about the joint's axis keeps every point's distance to it), so
        # the spheres' clearance at the free u holds the first stretch of the move and that
        # at the free v the last; the motion check covers what is left between them.
        clear_u, clear_v = self._bounds.get(u, 0.0), self._bounds.get(v, 0.0)
        if radii[k] * self.step * abs(v[k] - u[k]) <= max(0.0, clear_u) + max(0.0, clear_v):
            return True
        return self.world.single_joint_motion_is_free(
            x, k, self.step * (v[k] - u[k]), resolution_m=self.options.motion_resolution_m,
            radii=radii, clear_ends=(clear_u, clear_v))

    def _oriented(self, v: Vertex) -> bool:
        """Does vertex ``v`` meet the goal's orientation requirement (if it has one)?"""
        return self.orientation is None or self.orientation.holds(
            tool_rotation(self.robot, self.lattice.config(v), self.data))

    def is_goal(self, v: Vertex) -> bool:
        return self.distance(v) <= self.options.tolerance_m and self._oriented(v)

    def is_goal_at(self, v: Vertex, distance: float) -> bool:
        """:meth:`is_goal` where the compiled search measured the hand's distance (the same
        value :meth:`distance` computes, kept for the snap that follows)."""
        self._r1[v] = distance
        return distance <= self.options.tolerance_m and self._oriented(v)

    # -- goal snapping
    def _connect(self, x: np.ndarray, target: np.ndarray, *, target_free: bool) -> bool:
        """Is the straight motion from the expanded (so free) ``x`` to ``target`` free, and
        held still against gravity at every lattice step of it (:func:`held_along`)?
        ``target_free``: the target is known free (goal targets are checked when made)."""
        if not target_free and not self.world.is_free(target, validate=False):
            return False
        if not held_along(self.robot, x, target, self.step, self.data):
            return False
        return self.world.path_is_free(np.array([x, target]),
                                       resolution_m=self.options.motion_resolution_m,
                                       ends_free=True)

    def finish(self, v: Vertex) -> np.ndarray | None:
        """The rest of the plan from ``v`` as waypoints ``(m, dof)``, or None."""
        x = self.lattice.config(v)
        if len(self.goal_set):
            costs = self.criterion.edges(self.goal_set.target_array() - x).tolist()
            # Per target, try again only after getting markedly closer to it: a failed
            # connection from nearby usually fails for the same obstacle. (A stable sort of
            # a dozen floats: Python's own costs a third of NumPy's call.)
            for i in sorted(range(len(costs)), key=costs.__getitem__):
                if costs[i] < 0.7 * self._best_set_snap.get(i, math.inf):
                    self._best_set_snap[i] = costs[i]
                    target = self.goal_set.targets[i]
                    if self._connect(x, target, target_free=True):
                        if self.goal_set.approach_ok(i):
                            return np.vstack([split(x, target, self.step),
                                              self.goal_set.approaches[i]])
                        self._best_set_snap.pop(i)  # the target moved: try it afresh
        d = self.distance(v)
        if d < self._best_r1_snap - 1e-6 and self.options.snap_ik_iterations > 0:
            self._best_r1_snap = d
            o = self.orientation
            ik = (solve_position_ik(self.robot, self.goal, x,
                                    tolerance_m=0.25 * self.options.tolerance_m,
                                    max_iterations=self.options.snap_ik_iterations,
                                    data=self.data, chain=self.world.chain) if o is None
                  else solve_oriented_ik(self.robot, self.goal, o, x,
                                         tolerance_m=0.25 * self.options.tolerance_m,
                                         angle_tolerance_rad=0.25 * o.tolerance_rad,
                                         max_iterations=self.options.snap_ik_iterations,
                                         data=self.data, chain=self.world.chain))
            if (ik.error_m <= self.options.tolerance_m
                    and (o is None or ik.angle_error_rad <= o.tolerance_rad)
                    and self._connect(x, ik.x, target_free=False)):
                return split(x, ik.x, self.step)
        return None


#: Seeded random shortcuts of a path the two trees found (after the greedy pass).
SHORTCUT_TRIES = 100

#: Tree nodes the two trees may add aiming at the targets alone before their turned twins
#: join as roots (:func:`_turned_roots`). On generated scenes for eight arms the trees met
#: within 700 nodes wherever they met at all without the twins.
TURNED_AFTER = 1000


def _two_trees(world: CollisionWorld, start: np.ndarray, goal_set: GoalSet,
               options: PlannerOptions, step: float, deadline: float, finish_by: float,
               clock: Callable[[], float], max_nodes: int) -> tuple[np.ndarray | None, int]:
    """Plan by two trees (:func:`core.search.connect.connect`) from the start to the goal
    set's targets until ``deadline``, then along the target's approach: the plan's nodes one
    lattice step apart, or None; and how many tree nodes were added (at most ``max_nodes``).
    The path is shortened until ``finish_by`` (the plan's own deadline)."""
    goal_set.ensure(options.goal_set_size)
    # Every root's approach checked first (a target whose approach is blocked moves to its next
    # retreat, at last to the goal configuration itself), so a tree that meets one is done.
    for i in range(len(goal_set)):
        while not goal_set.approach_ok(i):
            pass
    if not len(goal_set):
        return None, 0
    lower, upper = world.robot.limits_around(start)
    roots, approaches = _turned_roots(world.robot, goal_set.targets, goal_set.approaches)
    plain = len(goal_set)

    def grow(n_roots: int, nodes: int) -> ConnectOutcome:
        return connect(world, start, roots[:n_roots], lower=lower, upper=upper,
                       range_rad=options.connect_range_rad,
                       resolution_m=options.motion_resolution_m,
                       rng=np.random.default_rng(options.seed), deadline=deadline, clock=clock,
                       max_nodes=nodes, hold_step=step)

    # The targets as the inverse kinematics found them first, then (where that fails within
    # TURNED_AFTER nodes) their turned twins too, fresh trees: a twin is the same posture
    # reached the other way round a joint, most often the longer way.
    found = grow(plain, max_nodes if len(roots) == plain else min(max_nodes, TURNED_AFTER))
    added = found.nodes
    if found.path is None and len(roots) > plain and added < max_nodes and clock() < deadline:
        found = grow(len(roots), max_nodes - added)
        added += found.nodes
    if found.path is None:
        return None, added
    path = shortcut(world, found.path, resolution_m=options.motion_resolution_m,
                    rng=np.random.default_rng(options.seed + 1), tries=SHORTCUT_TRIES,
                    deadline=finish_by, clock=clock, hold_step=step)
    path = np.vstack([path, approaches[found.root]])
    nodes = np.vstack([path[:1], *(split(a, b, step) for a, b in itertools.pairwise(path))])
    return nodes, added


def _turned_roots(robot: Robot, targets: list[np.ndarray], approaches: list[np.ndarray]
                  ) -> tuple[np.ndarray, list[np.ndarray]]:
    """The goal tree's roots: the goal set's ``targets``, and each with one joint turned
    a whole turn where its range allows (:meth:`Robot.turned_twins`: the same postures,
    reached by turning that joint the other way round), with their approaches (turned alike,
    so the same motions of the links; a twin whose approach leaves the limits is left out).
    The lattice aims at the targets alone; the trees, which cross joint space freely, would
    otherwise find only the way round that the inverse kinematics happened to land on."""
    roots, ways = list(targets), list(approaches)
    for target, approach in zip(targets, approaches, strict=True):
        for twin in robot.turned_twins(target):
            turned = approach + (twin - target)
            if np.all(robot.within_limits(turned)):
                roots.append(twin)
                ways.append(turned)
    return np.array(roots), ways


def _goal_contacts(world: CollisionWorld, x: np.ndarray
                   ) -> tuple[tuple[ContactPair, ...], str]:
    """The contacts at the goal configuration ``x`` (one the goal set found in collision),
    and the first five of them as "link with link" for a message."""
    pairs = tuple(world.colliding_pairs(x))
    return pairs, ", ".join(f"{p.first_link} with {p.second_link}" for p in pairs[:5])


def _turned(u: Vertex, v: Vertex) -> int:
    """The one joint whose coordinate differs between lattice neighbours ``u`` and ``v``."""
    return next(i for i, (a, b) in enumerate(zip(u, v, strict=True)) if a != b)


def _orientation_problem(world: CollisionWorld, goal_set: GoalSet,
                         orientation: Orientation) -> tuple[PlanStatus, str,
                                                            tuple[ContactPair, ...]]:
    """Why the goal set found no free goal configuration for an oriented goal: none within
    the limits at all (``goal_unreachable``), or only colliding ones (``no_path``, with the
    contacts of the first)."""
    asked = orientation.describe()
    if goal_set.colliding is None:
        error_m, angle = goal_set.closest
        return (PlanStatus.GOAL_UNREACHABLE,
                f"no configuration within the joint limits puts the tool on the goal point with "
                f"{asked}: inverse kinematics from {goal_set.seeds_used} seeds came no closer "
                f"than {1000 * error_m:.1f} mm and {angle:.4f} rad", ())
    pairs, names = _goal_contacts(world, goal_set.colliding)
    return (PlanStatus.NO_PATH,
            f"the goal pose is reached only in collision: {goal_set.solutions} goal "
            f"configurations found, none free ({names})", pairs)


def plan_path(world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
              options: PlannerOptions = PlannerOptions(),
              clock: Callable[[], float] = time.perf_counter, *,
              orientation: Orientation | None = None) -> PlanResult:
    """Plan from joint coordinates ``start`` until the end effector is within
    ``options.tolerance_m`` of the point ``goal`` (m, base frame) and, with an
    ``orientation``, turned as it asks within its tolerance."""
    t0 = clock()
    robot = world.robot
    goal = np.asarray(goal, dtype=float)
    start = np.asarray(start, dtype=float)
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise InvalidInputError("expected [x, y, z] in m", field="goal")
    if start.shape != (robot.dof,) or not np.all(np.isfinite(start)):
        raise InvalidInputError(f"expected {robot.dof} finite joint values", field="start")
    empty = np.zeros((0, robot.dof))

    def result(status: PlanStatus, message: str, **kw) -> PlanResult:
        return PlanResult(status=status, message=message,
                          waypoints=kw.pop("waypoints", empty),
                          planning_time_s=clock() - t0, **kw)

    problem, pairs = _start_problems(world, start)
    if problem:
        return result(PlanStatus.START_INVALID, problem, collisions=pairs)
    centre, reach = reach_radius(robot)
    if np.linalg.norm(goal - centre) > reach + options.tolerance_m:
        return result(PlanStatus.GOAL_UNREACHABLE,
                      f"the goal is {np.linalg.norm(goal - centre):.3f} m from the arm's "
                      f"first joint, beyond its reach of {reach:.3f} m")

    criterion = _criterion(world, options)
    data = robot.model.createData()  # for everything this plan computes through Pinocchio
    goal_set = GoalSet(world, goal, start, options, np.random.default_rng(options.seed), data,
                       orientation)
    if options.heuristic is Heuristic.GOAL_SET:
        goal_set.ensure(options.goal_set_size)
    if orientation is not None and not goal_set.ensure(1):
        status, message, pairs = _orientation_problem(world, goal_set, orientation)
        return result(status, message, collisions=pairs, goal_set_size=0,
                      at_fault="goal.orientation" if orientation.kind is OrientationKind.POSE
                      else "goal.axis")
    field_cache: list[tuple[ObstacleAwareDistance, float]] = []

    def field() -> tuple[ObstacleAwareDistance, float]:
        """The obstacle-aware distance and its scale (cost per metre), built on first use.

        In the lever's unit for OBSTACLE_AWARE alone; for COMBINED the scale makes the start's
        estimate equal the goal-set estimate, so both open lists weigh g and h alike.
        """
        if not field_cache:
            # Only the region the hand is likely to cross: the box around its start and the
            # goal, padded (a grid over the whole reach costs ten times more to march).
            hand = robot.ee_position(start, data)
            pad = options.field_pad_m
            bounds = (np.minimum(hand, goal) - pad, np.maximum(hand, goal) + pad)
            distance = ObstacleAwareDistance(goal, world.obstacles, centre=centre,
                                             radius_m=reach,
                                             bounds=bounds if pad > 0 else None)
            scale = criterion.heuristic(1.0)
            if options.heuristic is Heuristic.COMBINED:
                # Cost per metre of hand motion, from the start: to the nearest target if
                # there is one, else the mean lattice step's cost over its hand motion.
                d0 = distance(hand)
                if len(goal_set) and d0 > 1e-3:
                    scale = float(criterion.edges(goal_set.target_array() - start).min()) / d0
                else:
                    steps = np.eye(robot.dof) * options.step_rad
                    moved = [np.linalg.norm(robot.ee_position(start + s, data) - hand)
                             for s in steps]
                    costs = criterion.edges(steps)
                    if sum(moved) > 1e-6:
                        scale = float(np.sum(costs) / np.sum(moved))
            field_cache.append((distance, scale))
        return field_cache[0]

    deadline = t0 + options.timeout_s
    expansions_left = options.max_expansions
    totals = {"expanded": 0, "generated": 0, "forbidden_states": 0, "forbidden_transitions": 0}
    overloaded = 0
    step = options.step_rad
    lattice_size = Lattice(origin=start, step_rad=step, lower=robot.lower,
                           upper=robot.upper).size

    def solved(nodes: np.ndarray, cost: float, message: str, step: float) -> PlanResult:
        # The hand along the plan: compiled on a chain (the same placements as Pinocchio's,
        # to rounding: core.model.kinematics.Chain.of checks them).
        ee = (chain_hands(np.ascontiguousarray(nodes, dtype=float), *world.chain.arrays)
              if world.chain is not None else robot.ee_positions(nodes))
        transitions = len(nodes) - 1
        return result(
            PlanStatus.SOLVED, message, waypoints=nodes, transitions=transitions,
            goal_directedness=transitions / max(1, totals["expanded"]),
            joint_path_length_rad=float(np.sum(np.linalg.norm(np.diff(nodes, axis=0),
                                                              axis=1))),
            ee_path_length_m=float(np.sum(np.linalg.norm(np.diff(ee, axis=0), axis=1))),
            cost=cost, cost_unit=criterion.unit, ee_error_m=float(np.linalg.norm(ee[-1] - goal)),
            ee_angle_error_rad=(None if orientation is None else orientation.error(
                tool_rotation(robot, nodes[-1], data))), step_rad=step,
            lattice_size=lattice_size, goal_set_size=len(goal_set), **totals)

    last_status = SearchStatus.EXHAUSTED
    long_moves = options.long_moves
    for attempt in range(options.refinements + 1):
        search = _StepSearch(world, goal, start, options, criterion, step, goal_set, field,
                             long_moves, data, orientation)
        # Each step gets an equal share of what is left of the budget, and no more than its
        # share of expansions, unless it is the last.
        share = options.refinements + 1 - attempt
        expansions = expansions_left // share
        if options.restart_expansions and share > 1:
            expansions = min(expansions, options.restart_expansions << attempt)
        budget = SearchBudget(max_expansions=max(1, expansions),
                              timeout_s=max(0.0, (deadline - clock()) / share))
        outcome = search.run(budget, clock)
        overloaded += search.overloaded
        totals["expanded"] += outcome.expanded
        totals["generated"] += outcome.generated
        totals["forbidden_states"] += outcome.forbidden_vertices
        totals["forbidden_transitions"] += outcome.forbidden_edges
        expansions_left -= outcome.expanded
        last_status = outcome.status
        if outcome.status is SearchStatus.FOUND:
            configs = search.lattice.configs(outcome.path)
            # Long moves are split into lattice steps too: the smoothing bounds its
            # deviation at the nodes, so they keep one step apart along the whole plan.
            nodes = np.vstack([configs[:1], *(split(a, b, step)
                                              for a, b in itertools.pairwise(configs))])
            cost = outcome.cost
            if outcome.finish is not None:
                tail = np.vstack([nodes[-1:], outcome.finish])
                cost += float(np.sum(criterion.edges(np.diff(tail, axis=0))))
                nodes = np.vstack([nodes, outcome.finish])
            return solved(nodes, cost, f"solved at step {step:g} rad", step)
        if (attempt + 1 == options.connect_after and outcome.status is not SearchStatus.EXHAUSTED
                and clock() < deadline and expansions_left > 0):
            # The trees' nodes count against the expansions: max_expansions bounds them too.
            joined, added = _two_trees(world, start, goal_set, options, step,
                                       clock() + options.connect_share * (deadline - clock()),
                                       deadline, clock, expansions_left)
            totals["generated"] += added
            expansions_left -= added
            if joined is not None:
                cost = float(np.sum(criterion.edges(np.diff(joined, axis=0))))
                return solved(joined, cost, "solved by two trees from the start and the goal "
                              f"set, after {attempt + 1} lattice attempts", step)
        if clock() >= deadline or expansions_left <= 0:
            break
        if outcome.status is SearchStatus.EXHAUSTED:
            step *= 0.5  # no path on this lattice: a finer one may pass where it could not
        elif long_moves:
            # Long moves cross open space quickly but can also carry a greedy search deep
            # into a dead end: the same lattice and targets again, with single steps only.
            long_moves = ()
        else:
            # Out of its share of the budget: the search is stuck in a basin, or aims at
            # targets it cannot reach. A coarser lattice crosses basins in fewer expansions,
            # and new goal targets give other ways in.
            step *= 1.5
            goal_set = GoalSet(world, goal, start, options,
                               np.random.default_rng(options.seed + attempt + 1), data,
                               orientation)
    # Where postures were refused for gravity, the answer says so: the drives, not the
    # obstacles, may be what keeps the goal out of reach.
    why = ""
    if not len(goal_set) and goal_set.overloaded is not None:
        why = (f"; every free goal configuration found asks gravity for more than "
               f"{GRAVITY_SHARE:g} of an effort limit (the first "
               f"{robot.gravity_ratio(goal_set.overloaded, data):.3f} times), so none is a "
               "target")
    if overloaded:
        why += (f"; {overloaded} free postures were refused as asking gravity for more than "
                f"{GRAVITY_SHARE:g} of an effort limit")
    # Where the goal set found no free goal configuration, the search ran without a target:
    # say what inverse kinematics met, which is what a user can act on (a goal point inside
    # an obstacle, or one only reached there). Sampled, so the status stays the search's.
    pairs = ()
    if not len(goal_set) and goal_set.overloaded is None:
        if goal_set.colliding is not None:
            pairs, names = _goal_contacts(world, goal_set.colliding)
            why += (f"; inverse kinematics from {goal_set.seeds_used} seeds reached the goal "
                    f"point only in collision ({goal_set.solutions} goal configurations, none "
                    f"free: {names}): it may lie inside an obstacle or be reached only "
                    "through one")
        elif math.isfinite(goal_set.closest[0]):
            why += (f"; inverse kinematics from {goal_set.seeds_used} seeds came no closer "
                    f"to the goal point than {1000 * goal_set.closest[0]:.1f} mm within the "
                    "joint limits")
    if last_status is SearchStatus.EXHAUSTED:
        return result(PlanStatus.NO_PATH, "the search exhausted the lattice: no path at "
                      f"step {step:g} rad" + why, step_rad=step, lattice_size=lattice_size,
                      goal_set_size=len(goal_set), collisions=pairs, **totals)
    reason = "timeout" if last_status is SearchStatus.TIMEOUT else "expansion limit"
    return result(PlanStatus.BUDGET_EXHAUSTED, f"budget exhausted ({reason}) before a plan "
                  "was found" + why, step_rad=step, lattice_size=lattice_size,
                  goal_set_size=len(goal_set), collisions=pairs, **totals)
