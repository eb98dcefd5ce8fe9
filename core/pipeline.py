"""One call from a scene and a goal point to a verified, timed joint table.

``plan_motion`` joins the steps, each its own module: search (``core.search.planner``),
smoothing (``core.motion.smoothing``), timing (``core.motion.timing``), dynamics
(``core.motion.dynamics``) and verification (``core.motion.verification``). A smoothed motion that
fails the dense collision check is smoothed again with a tighter deviation bound where it failed
(half the bound over the piece of the curve that collided, up to ``tighten_steps`` times at any
node; the rest of the path keeps its curve, so a plan that passes one obstacle closely is not
slowed along its whole length; a curve is screened for collisions before it is timed, so a curve
that cuts into an obstacle costs no timing); if it still fails, the discrete plan is timed in
parts from rest to rest, cut at the node nearest where a part's curve collides and each part
smoothed again, down to single straight transitions (each checked by the planner), so that the
arm stops only near where a curve would not hold. A motion is never returned unverified.

Position limits hold for the whole motion like velocity and acceleration limits: the smoother
takes only curves that stay inside them (``position_margin_rad`` inside, where asked; the
planner then keeps to the same narrowed limits), a curve it cannot keep inside is tightened
and then falls back as a colliding one does (parts, down to straight transitions: the straight
lines between nodes stay inside, since the limits are a box), and the verification checks every
row. A table that still breaks a limit is never a success: the answer is ``limits_unmet``.

The search certifies its transitions at ``motion_resolution_m`` (1 cm), the dense check at
``verify_resolution_m`` (5 mm): where even the fall-back's table fails the finer check, the
search runs again at the check's resolution, and where that plan grazes too, once more with the
obstacles kept half that resolution further away (``margin_m``): between two checks no robot
point moves more than the resolution, so every point of such a plan's straight transitions
keeps clear of the obstacles, not only the checked ones. Only then is the answer ``no_path``.

With ``control`` (:mod:`core.control`) the verified table also gets a control law for the
drives and its closed loop simulated under the declared mismatch; where the simulated motion
collides, saturates, leaves the position limits or misses the goal, the plan is timed slower
(half the limits each try) and kept where its loop passes, and the answer says so.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from core.collision import CollisionWorld
from core.control import (
    ControlOptions,
    Gains,
    Reference,
    SafetyReport,
    Simulated,
    assess,
    synthesise,
)
from core.control import simulate as simulate_loop
from core.errors import InvalidInputError, ReachplanError
from core.model.kinematics import Chain
from core.model.orientation import Orientation
from core.model.robot import Robot
from core.motion.dynamics import mechanical_energy, torques
from core.motion.smoothing import LIMIT_TOLERANCE, Piece, SmoothPath, limit_excess, smooth
from core.motion.timing import TimedPath, time_path
from core.motion.verification import Verification, table_clearance, verify
from core.search.planner import PlannerOptions, PlanResult, PlanStatus, plan_path

__all__ = ["ControlOutcome", "MotionLimits", "MotionOptions", "MotionPlan", "Timing",
           "motion_limits", "plan_motion", "time_nodes"]


@dataclass(frozen=True, kw_only=True)
class MotionOptions:
    """Settings of the whole pipeline; limits default to the robot's (URDF velocity, per-robot
    acceleration and jerk), a request may lower or set them. A robot without a jerk limit is
    timed without one unless the request gives it."""

    planner: PlannerOptions = field(default_factory=PlannerOptions)
    velocity_limit: tuple[float, ...] | None = None  # rad/s per joint
    acceleration_limit: tuple[float, ...] | None = None  # rad/s^2 per joint
    jerk_limit: tuple[float, ...] | None = None  # rad/s^3 per joint
    sample_period_s: float = 0.01
    verify_resolution_m: float = 0.005
    # How often the smoothing bound may be halved at a node before the plan is timed in parts
    # (from PARTS_FROM halvings on, a curve that holds is compared with the parts).
    tighten_steps: int = 3
    position_margin_rad: float = 0.0  # rad (m for sliding joints) kept inside every limit
    control: ControlOptions | None = None  # synthesise a control law and simulate the loop

    def __post_init__(self) -> None:
        if not (math.isfinite(self.position_margin_rad) and 0.0 <= self.position_margin_rad <= 1.0):
            raise InvalidInputError("must lie in [0, 1]", field="position_margin_rad")
        if not (math.isfinite(self.sample_period_s) and 1e-3 <= self.sample_period_s <= 1.0):
            raise InvalidInputError("must lie in [0.001, 1] s", field="sample_period_s")
        if not (math.isfinite(self.verify_resolution_m)
                and 1e-3 <= self.verify_resolution_m <= 0.05):
            raise InvalidInputError("must lie in [0.001, 0.05] m", field="verify_resolution_m")
        if not 0 <= self.tighten_steps <= 6:
            raise InvalidInputError("must lie in [0, 6]", field="tighten_steps")


@dataclass(frozen=True)
class ControlOutcome:
    """The control law for the answered table, its simulated closed loop and the loop's safety
    check; ``retimed``: how many times the table was timed slower (each time at half the
    velocity and acceleration limits of the one before) until the loop passed, 0 if it passed
    at once or no slower table did (``tried`` says how many were tried)."""

    gains: Gains
    simulated: Simulated
    report: SafetyReport
    retimed: int
    tried: int
    elapsed_s: float  # wall time of the laws, simulations and checks, retimings included

    @property
    def advice(self) -> str:
        advice = self.report.advice()
        if advice and self.tried:
            advice += (f" (tables down to {100 * 0.5**self.tried:g}% of the velocity and "
                       "acceleration limits did not pass either)")
        return advice


@dataclass(frozen=True, kw_only=True)
class MotionPlan:
    """The answer: the timed table ``t, q, qd, qdd, tau`` (rows per sample), the discrete plan
    and every figure of each step. ``table`` is None unless the plan was solved."""

    status: PlanStatus
    message: str
    plan: PlanResult
    timed: TimedPath | None = None
    tau: np.ndarray | None = None
    smoothed: SmoothPath | None = None
    smoothing_bound: float = 0.0
    tightened: int = 0  # how many times the smoothing bound was halved
    fallback: bool = False  # timed in parts that stop between them, not as one curve
    energy_j: float = 0.0
    verification: Verification | None = None
    control: ControlOutcome | None = None

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED and self.timed is not None


def _limits(given: tuple[float, ...] | None, robot_value: np.ndarray | None, dof: int,
            field_name: str, scaling: float = 1.0) -> np.ndarray:
    """A request's limits, checked against the robot's; without them, the robot's own times
    its default scaling factor."""
    if given is None:
        if robot_value is None:
            raise InvalidInputError(
                "this robot has no default; give one value per joint here, or register the "
                "robot with its limits (joint_limits, as in MoveIt's joint_limits.yaml)",
                field=field_name)
        return np.asarray(robot_value, dtype=float) * scaling
    value = np.asarray(given, dtype=float)
    if value.shape != (dof,) or not np.all(np.isfinite(value)) or not np.all(value > 0):
        raise InvalidInputError(f"expected {dof} positive values", field=field_name)
    if robot_value is not None and np.any(value > robot_value + 1e-9):
        raise InvalidInputError("must not exceed the robot's own limits", field=field_name)
    return value


@dataclass(frozen=True)
class MotionLimits:
    """The limits a motion is timed and verified against, per joint: ``lower``/``upper`` the
    robot's position limits, ``bounds`` what the motion keeps to (less the margin)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None
    lower: np.ndarray
    upper: np.ndarray
    bounds: tuple[np.ndarray, np.ndarray]

    def smooth(self, nodes: np.ndarray, step: float,
               reached: dict[tuple[int, int], int] | None = None,
               halvings: np.ndarray | None = None) -> SmoothPath:
        """The paper's smoother, held inside the position bounds (``reached``, ``halvings``:
        see :func:`core.motion.smoothing.smooth`)."""
        return smooth(nodes, step, lower=self.bounds[0], upper=self.bounds[1], reached=reached,
                      halvings=halvings)

    def time(self, path: SmoothPath, period: float,
             acceleration: np.ndarray | None = None) -> TimedPath:
        return time_path(path, velocity=self.velocity,
                         acceleration=self.acceleration if acceleration is None
                         else acceleration, jerk=self.jerk, sample_period_s=period)


def motion_limits(robot: Robot, options: MotionOptions,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None) -> MotionLimits:
    """The limits of ``options`` (or the robot's own) for timing and verifying a motion;
    ``bounds``: the positions it keeps to (default the robot's limits)."""
    bounds = (robot.lower, robot.upper) if bounds is None else bounds
    jerk = None
    if options.jerk_limit is not None or robot.jerk_limit is not None:
        jerk = _limits(options.jerk_limit, robot.jerk_limit, robot.dof, "jerk_limit")
    return MotionLimits(
        velocity=_limits(options.velocity_limit, robot.velocity_limit, robot.dof,
                         "velocity_limit", robot.velocity_scaling),
        acceleration=_limits(options.acceleration_limit, robot.acceleration_limit, robot.dof,
                             "acceleration_limit", robot.acceleration_scaling),
        jerk=jerk, lower=robot.lower, upper=robot.upper, bounds=bounds)


def _verify(world: CollisionWorld, timed: TimedPath, tau: np.ndarray, limits: MotionLimits,
            options: MotionOptions) -> Verification:
    """The dense check and the limits; the clearance (distance queries, the slow part) is
    measured once, on the table that is kept."""
    return verify(world, timed.t, timed.q, timed.qd, timed.qdd, tau, velocity=limits.velocity,
                  acceleration=limits.acceleration, effort=world.robot.effort_limit,
                  jerk=limits.jerk, resolution_m=options.verify_resolution_m, clearance=False,
                  limits=(limits.lower, limits.upper), bounds=limits.bounds)


T = TypeVar("T")


def _curve_collision(world: CollisionWorld, path: SmoothPath, per_node: int = 8, *,
                     self_pairs: bool = False) -> float | None:
    """Where the smoothed curve first collides, as its curve parameter (node index), at
    ``per_node`` points per node interval; None where it keeps clear. A quick screen before
    timing, not a certificate: the timed table's own rows are certified by the verification,
    which alone decides; the screen only keeps a curve that cuts into an obstacle from being
    timed, and says where to fit closer. The spheres' bound holds the obstacles off most
    points; Coal checks the rest, every pair. The self pairs elsewhere are left to the
    verification, as a path's probes leave them to its cover: the curve passes within half a
    cell of free nodes, and on arms whose near self pairs the spheres never hold apart (a
    UR5's base and upper arm, the UR10's forearm and wrist) every point would otherwise be a
    full check. Certifying the curve here as well cost as much as the verification itself,
    twice over on every plan, to save a timing on the few curves that collide.
    ``self_pairs``: a full check wherever the spheres do not hold every pair apart, self
    pairs too (once a table of this plan failed its dense check: the tighter curves that
    follow pass the same place)."""
    u = np.linspace(0.0, path.length_u, max(2, per_node * round(path.length_u) + 1))
    X = path.evaluate(u)
    near = np.flatnonzero(
        world.clearance_bounds(X, 1e-6, floor=1e-6, obstacles_only=not self_pairs) < 1e-6)
    return next((float(u[k]) for k in near.tolist() if not world.is_free(X[k], validate=False)),
                None)


def _time_or_none(make: Callable[[], T]) -> T | None:
    """``make()``, or None where the timing refused the path (``timing_failed``)."""
    try:
        return make()
    except ReachplanError as exc:
        if exc.code != "timing_failed":
            raise
        return None


def _concatenate(parts: list[TimedPath], first: np.ndarray) -> TimedPath:
    """Timed parts one after the other, each starting where (and when) the last one stopped."""
    dof = len(first)
    t, q, qd, qdd = [np.zeros(1)], [first[None, :]], [np.zeros((1, dof))], [np.zeros((1, dof))]
    offset = 0.0
    for part in parts:
        t.append(part.t[1:] + offset)
        q.append(part.q[1:])
        qd.append(part.qd[1:])
        qdd.append(part.qdd[1:])
        offset += part.duration_s
    return TimedPath(t=np.concatenate(t), q=np.vstack(q), qd=np.vstack(qd),
                     qdd=np.vstack(qdd), duration_s=offset)


def _in_parts(world: CollisionWorld, nodes: np.ndarray, step: float, limits: MotionLimits,
              acceleration: np.ndarray, options: MotionOptions, *, self_pairs: bool = False,
              curves: dict[tuple[int, int], SmoothPath] | None = None
              ) -> tuple[list[TimedPath], int]:
    """The fallback: the plan ``nodes`` timed from rest to rest in parts, each smoothed on its
    own (bound from ``step``) and kept where it holds. A part whose curve collides at a
    screened point (:func:`_curve_collision`) is cut at the node nearest the first such
    point, one whose table meets a collision in its dense check at the node nearest that,
    one that leaves the position bounds or cannot be timed in the middle; each side is tried
    again, down to single transitions timed straight (each checked by the planner). So the
    arm stops only near where a curve would not hold, not every few nodes. ``curves``: the
    curves made so far, by first and last node (filled in here: a retry at lower
    accelerations smooths nothing again); ``self_pairs``: as for :func:`_curve_collision`.
    Returns the parts in order and how many cuts were made."""
    parts: list[TimedPath] = []
    cuts = 0
    robot = world.robot
    curves = {} if curves is None else curves
    todo = [(0, len(nodes) - 1)]
    while todo:
        a, b = todo.pop()
        sub = nodes[a:b + 1]
        if b - a == 1:
            if not np.allclose(sub[0], sub[1]):
                parts.append(limits.time(smooth(sub, 1.0), options.sample_period_s,
                                         acceleration))
            continue
        curve = curves.get((a, b))
        if curve is None:
            curve = curves[(a, b)] = limits.smooth(sub, step)
        at = (None if curve.limit_excess
              else _curve_collision(world, curve, self_pairs=self_pairs))
        if not curve.limit_excess and at is None:
            timed = _time_or_none(lambda: limits.time(curve, options.sample_period_s,  # noqa: B023 - called at once
                                                      acceleration))
            if timed is not None:
                tau = torques(robot, timed.q, timed.qd, timed.qdd, world.chain)
                check = _verify(world, timed, tau, limits, options)
                if check.collision_free and check.position_ok:
                    parts.append(timed)
                    continue
                at = _collision_node(check, timed, sub)
        cut = (b - a) // 2 if at is None else min(max(1, round(at)), b - a - 1)
        cuts += 1
        todo.extend([(a + cut, b), (a, a + cut)])  # the first side next
    return parts, cuts


def _within_torque(robot: Robot, timer: Callable[[np.ndarray], TimedPath], acceleration: np.ndarray,
                   tries: int = 4, chain: Chain | None = None) -> tuple[TimedPath, np.ndarray]:
    """Time with ``timer(acceleration)``, then lower the acceleration limits while the torques
    (RNEA) exceed the effort limits. The timing knows velocities and accelerations only; the
    torque that acceleration causes shrinks with it (gravity's share does not): each retry
    scales the limits so that, where a torque exceeds its limit, the share above what gravity
    alone needs there would fit (3% to spare), and never by less than the worst ratio. (By
    the ratio alone, a joint that holds most of its limit against gravity took more than the
    tries: 1.002 times the limit after the fourth.)"""
    acc = np.asarray(acceleration, dtype=float)
    effort = robot.effort_limit
    for _ in range(tries):
        timed = timer(acc)
        tau = torques(robot, timed.q, timed.qd, timed.qdd, chain)
        ratio = np.abs(tau) / effort
        worst = float(np.max(ratio))
        if worst <= 1.0:
            break
        rows = np.flatnonzero(np.any(ratio > 1.0, axis=1))
        still = np.zeros((len(rows), robot.dof))
        gravity = torques(robot, timed.q[rows], still, still, chain)
        over = ratio[rows] > 1.0
        moving = np.abs(tau[rows] - gravity)[over]
        room = (effort - np.abs(gravity))[over]
        scale = min(1.0 / worst, float(np.min(room / np.maximum(moving, 1e-12))))
        if scale <= 0.0:
            break  # gravity alone needs more than the limit there: no timing helps
        acc = acc * 0.97 * scale
    return timed, tau


def _margin_world(world: CollisionWorld, start: np.ndarray, margin: float) -> CollisionWorld:
    """The world the motion is planned in: ``world`` itself, or with a margin a world whose
    robot has its limits moved that far inwards (a joint that starts closer keeps to where it
    starts, :meth:`Robot.within_margin`)."""
    if margin <= 0.0:
        return world
    robot = world.robot
    finite = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    if np.any(finite):
        k = int(np.argmin(np.where(finite, robot.upper - robot.lower, np.inf)))
        if 2.0 * margin >= robot.upper[k] - robot.lower[k]:
            raise InvalidInputError(
                f"must be less than half of every joint's range; joint {robot.joint_names[k]} "
                f"spans {robot.upper[k] - robot.lower[k]:.4f}", field="position_margin_rad")
    start = np.asarray(start, dtype=float)
    if (start.shape != (robot.dof,) or not np.all(np.isfinite(start))
            or not np.all(robot.within_limits(start))):
        return world  # the search refuses the start, naming the field or the joint
    return world.with_robot(robot.within_margin(margin, start))


@dataclass(frozen=True)
class Timing:
    """A discrete plan timed: the table, its torques and check, the curve it follows (None
    where it was timed in parts), how often the bound was halved, and whether it fell back."""

    timed: TimedPath
    tau: np.ndarray
    check: Verification
    smoothed: SmoothPath | None
    tightened: int
    fallback: bool


def time_nodes(world: CollisionWorld, nodes: np.ndarray, step: float, limits: MotionLimits,
               options: MotionOptions) -> Timing:
    """The discrete plan ``nodes`` (lattice step ``step``) smoothed, timed, given torques and
    checked; tightened and then timed in parts where the curve collides, leaves the position
    bounds or breaks a limit (see the module docstring). The answer's check says whether the
    table holds; the caller decides what a failed one means."""
    robot = world.robot
    n = len(nodes)
    # Per node, how often the smoothing bound was halved there: where a curve collides (or
    # leaves the position bounds), the next one keeps closer to the nodes of the piece that
    # did, and the rest of the path keeps its wider, faster curve.
    halvings = np.zeros(n, dtype=np.int64)
    path: SmoothPath | None = None
    timed: TimedPath | None = None
    ok = False
    # The degrees the fits reached, handed from each smoothing to the tighter next one.
    reached: dict[tuple[int, int], int] = {}
    # Once a table fails its dense check (most often where a self pair of the smoothed
    # curve touches, which the screen leaves out), the screen looks at the self pairs too.
    grazed = False
    rounds = TIGHTEN_ROUNDS * max(1, options.tighten_steps) + 1
    for round_ in range(rounds):
        path = limits.smooth(nodes, step, reached, halvings)
        if not round_:
            curves = {(0, n - 1): path}  # the fallback's first curve

        def timer(acc: np.ndarray, path: SmoothPath = path) -> TimedPath:
            return limits.time(path, options.sample_period_s, acc)

        # The curve's geometry first: timing it under the torque limits costs far more than
        # checking it, and a curve that cuts into an obstacle is tightened whatever its timing.
        timed, where = None, None  # where: the nodes to fit closer (None: all of them)
        if path.limit_excess:
            where = _leaving(path, limits)
        else:
            at = _curve_collision(world, path, self_pairs=grazed)
            if at is not None:
                where = _near(path, at)
            else:
                timed_tau = _time_or_none(
                    lambda: _within_torque(robot, timer, limits.acceleration, chain=world.chain))
                if timed_tau is not None:
                    timed, tau = timed_tau
                    check = _verify(world, timed, tau, limits, options)
                    ok = check.collision_free and check.limits_ok
                    grazed = grazed or not check.collision_free
                    hit = _collision_node(check, timed, nodes)
                    if hit is not None:
                        where = _near(path, hit)
        if ok:
            break
        room = np.ones(n, dtype=bool) if where is None else where
        room &= halvings < options.tighten_steps
        if not np.any(room) or round_ + 1 == rounds:
            break  # (the halvings always those of the last curve made)
        halvings[room] += 1
    tightened = int(halvings.max())

    def in_parts(acc: np.ndarray) -> TimedPath:
        parts, _ = _in_parts(world, nodes, step, limits, acc, options, self_pairs=grazed,
                             curves=curves)
        return _concatenate(parts, nodes[0])

    curve = (Timing(timed=timed, tau=tau, check=check, smoothed=path, tightened=tightened,
                    fallback=False) if ok and timed is not None else None)
    if curve is not None and tightened < PARTS_FROM:
        return curve
    # A curve this tight follows the lattice's corners and is often slower than the plan
    # in parts: the shorter table of the two is kept.
    timed, tau = _within_torque(robot, in_parts, limits.acceleration, chain=world.chain)
    split = Timing(timed=timed, tau=tau, check=_verify(world, timed, tau, limits, options),
                   smoothed=None, tightened=tightened, fallback=True)
    if curve is not None and not (split.check.collision_free and split.check.limits_ok
                                  and split.timed.duration_s < curve.timed.duration_s):
        return curve
    return split


def _collision_node(check: Verification, timed: TimedPath, nodes: np.ndarray) -> float | None:
    """The index of the node of ``nodes`` nearest the table's row where its dense check met
    a collision, or None where it met none."""
    if check.collision_at_s is None:
        return None
    row = min(int(np.searchsorted(timed.t, check.collision_at_s)), len(timed.t) - 1)
    return float(np.argmin(np.linalg.norm(nodes - timed.q[row], axis=1)))


def _nodes_of(path: SmoothPath, pieces: list[Piece]) -> np.ndarray:
    """The nodes ``pieces`` of ``path`` span, ends included, as a mask."""
    k = np.arange(len(path.nodes))
    out = np.zeros(len(k), dtype=bool)
    for piece in pieces:
        out |= (k >= piece.u0) & (k <= piece.u1)
    return out


def _near(path: SmoothPath, u: float) -> np.ndarray:
    """The nodes of the piece of ``path`` that holds curve parameter ``u`` (node index; both
    pieces on a join), as a mask."""
    return _nodes_of(path, [p for p in path.pieces if p.u0 <= u <= p.u1])


def _leaving(path: SmoothPath, limits: MotionLimits) -> np.ndarray:
    """The nodes of the pieces of ``path`` that leave the position bounds, as a mask."""
    return _nodes_of(path, [p for p in path.pieces
                            if limit_excess([p], *limits.bounds) > LIMIT_TOLERANCE])


#: Smoothings per allowed halving (``tighten_steps``) at most: a plan whose curve meets
#: several obstacles tightens at each in turn.
TIGHTEN_ROUNDS = 3

#: From this many halvings of the smoothing bound on, a curve that holds is compared with the
#: plan timed in parts (:func:`_in_parts`), and the shorter table kept.
PARTS_FROM = 2


def _closed_loop(world: CollisionWorld, timing: Timing, limits: MotionLimits, goal: np.ndarray,
                 orientation: Orientation | None, options: MotionOptions
                 ) -> tuple[Gains, Simulated, SafetyReport]:
    """The law for a timed table, its simulated loop and the loop's safety check (against
    the robot's own position limits: a margin the table kept is room for the loop)."""
    control = options.control
    assert control is not None
    timed = timing.timed
    gains = synthesise(world.robot, timed.q, timing.tau, control)
    simulated = simulate_loop(world.robot, Reference(timed.t, timed.q, timed.qd, timed.qdd),
                              gains, control)
    report = assess(world, simulated, goal, options.planner.tolerance_m,
                    orientation=orientation, period_s=options.sample_period_s,
                    resolution_m=options.verify_resolution_m,
                    limits=(limits.lower, limits.upper))
    return gains, simulated, report


def _controlled(world: CollisionWorld, plan: PlanResult, timing: Timing, limits: MotionLimits,
                goal: np.ndarray, orientation: Orientation | None, options: MotionOptions
                ) -> tuple[Timing, ControlOutcome]:
    """The control law and its simulated loop for the verified ``timing``; where the loop
    collides, saturates, leaves the limits or misses the goal, the same plan timed slower
    (half the velocity and acceleration limits each try, ``retime_tries`` at most), kept
    where its table still holds and its loop passes."""
    control = options.control
    assert control is not None
    t0 = time.perf_counter()
    gains, simulated, report = _closed_loop(world, timing, limits, goal, orientation, options)
    tried = 0
    while not report.safe and tried < control.retime_tries:
        tried += 1
        scale = 0.5**tried
        slower = dataclasses.replace(
            limits, velocity=limits.velocity * scale, acceleration=limits.acceleration * scale,
            jerk=None if limits.jerk is None else limits.jerk * scale)
        retimed = time_nodes(world, plan.waypoints, plan.step_rad, slower, options)
        if not (retimed.check.collision_free and retimed.check.limits_ok):
            continue
        again = _closed_loop(world, retimed, slower, goal, orientation, options)
        if again[2].safe:
            return retimed, ControlOutcome(*again, retimed=tried, tried=tried,
                                           elapsed_s=time.perf_counter() - t0)
    return timing, ControlOutcome(gains, simulated, report, retimed=0, tried=tried,
                                  elapsed_s=time.perf_counter() - t0)


def plan_motion(world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
                options: MotionOptions = MotionOptions(), *,
                orientation: Orientation | None = None) -> MotionPlan:
    """Search, smooth, time, compute torques and verify; see the module docstring. With an
    ``orientation`` the goal is the point turned as it asks (:func:`plan_path`); the table
    ends at the plan's last node, which meets it."""
    robot = world.robot
    world = _margin_world(world, start, options.position_margin_rad)
    limits = motion_limits(robot, options, (world.robot.lower, world.robot.upper))
    plan = plan_path(world, goal, start, options.planner, orientation=orientation)
    if not plan.solved:
        return MotionPlan(status=plan.status, message=plan.message, plan=plan)
    timing = time_nodes(world, plan.waypoints, plan.step_rad, limits, options)
    if (not timing.check.collision_free
            and options.planner.motion_resolution_m > options.verify_resolution_m):
        # The search certified its transitions at its own resolution; the dense check is
        # finer and found a graze between nodes even the node-to-node table keeps. Search
        # again at the check's resolution (only then: it costs a second search).
        finer = dataclasses.replace(options.planner,
                                    motion_resolution_m=options.verify_resolution_m)
        again = plan_path(world, goal, start, finer, orientation=orientation)
        if again.solved:
            plan = again
            timing = time_nodes(world, plan.waypoints, plan.step_rad, limits, options)
        if not timing.check.collision_free:
            # A graze thinner than the resolution between two checks, again: plan with the
            # obstacles half a resolution further off (a start or goal that close to one is
            # refused there, and the answer stays the graze's), and verify in the real world.
            apart = world.with_margin(world.margin_m + 0.5 * options.verify_resolution_m)
            padded = plan_path(apart, goal, start, finer, orientation=orientation)
            if padded.solved:
                plan = padded
                timing = time_nodes(world, plan.waypoints, plan.step_rad, limits, options)
    check = timing.check
    if not check.collision_free:  # not even the search at the check's resolution holds
        return MotionPlan(status=PlanStatus.NO_PATH, plan=plan, verification=check,
                          message="no timed motion passed the dense collision check")
    if not check.limits_ok:  # torques that the slower timing could not bring down
        return MotionPlan(status=PlanStatus.LIMITS_UNMET, plan=plan, verification=check,
                          message="no timed motion held every limit: "
                          + check.worst_limit(robot.joint_names))
    control = None
    if options.control is not None:
        timing, control = _controlled(world, plan, timing, limits, np.asarray(goal, dtype=float),
                                      orientation, options)
    timed, tau, check = timing.timed, timing.tau, timing.check
    tightened, fallback = timing.tightened, timing.fallback
    check = dataclasses.replace(check, min_clearance_m=table_clearance(world, timed.q))
    energy = mechanical_energy(timed.t, timed.qd, tau)
    message = plan.message + ("; no smoothed path passed the collision check: the plan is "
                              "timed in parts that stop between them, cut where a part's "
                              "curve collides" if fallback else "")
    if control is not None and control.retimed:
        message += (f"; timed at {100 * 0.5**control.retimed:g}% of the velocity and "
                    "acceleration limits, where the simulated control loop passed")
    elif control is not None and not control.report.safe:
        message += "; " + control.advice
    return MotionPlan(status=PlanStatus.SOLVED, message=message, plan=plan, timed=timed,
                      tau=tau, smoothed=timing.smoothed,
                      smoothing_bound=0.5 * math.sqrt(robot.dof) * plan.step_rad * 0.5**tightened,
                      tightened=tightened, fallback=fallback, energy_j=energy,
                      verification=check, control=control)
