"""Where the planner aims: the goal set of free configurations that put the end effector on
the goal point (turned as the goal's orientation requirement asks, where it has one), each
with a straight retreat (its pre-goal posture), made on demand.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld
from core.model._kernels import chain_null_projector, chain_oriented_iks, chain_position_iks
from core.model.kinematics import (
    IK_DAMPING,
    IkResult,
    cartesian_line,
    oriented_null_projector,
    solve_oriented_ik,
    solve_position_ik,
)
from core.model.orientation import Orientation
from core.search._kernels import nearest_row_distance
from core.search.options import PlannerOptions

__all__ = ["GoalSet"]


#: The retreat lengths tried, in units of ``approach_m``, for a point goal and for an oriented
#: one. A point goal's inverse kinematics keeps the hand turned about as at the start, so it
#: arrives turned; an oriented goal fixes the turn, which the hand must make before it enters
#: the clutter around the goal: a longer straight approach moves that turn out of it. (On the
#: first 25 MotionBenchMaker problems of each class with the full pose as goal, a first
#: retreat of 3 approach_m instead of 1 took the median search time from 2.6 to 0.9 times the
#: point goal's on table_under_pick, and changed the other classes by -10% to +8%.)
RETREATS = (1.0, 0.5)
ORIENTED_RETREATS = (3.0, 1.0, 0.5)


def _retreat_lines(world: CollisionWorld, x: np.ndarray, goal: np.ndarray,
                   options: PlannerOptions, data: pin.Data,
                   lengths: tuple[float, ...] = RETREATS) -> Iterator[np.ndarray]:
    """Straight retreats of the hand from goal configuration ``x``, in order of preference:
    back along the tool axis, else straight up, ``options.approach_m`` long (times each of
    ``lengths`` in turn: a grasp between close obstacles may only allow a short way out).
    Each is given as the configurations from the retreated one back to ``x``, made only when
    asked for, and only where the retreated configuration is free; the motion along it is not
    checked here. The hand keeps its orientation along each."""
    robot = world.robot
    pin.framesForwardKinematics(robot.model, data, robot.to_q(x))
    tool_z = data.oMf[robot.ee_frame_id].rotation[:, 2].copy()
    for length in (k * options.approach_m for k in lengths):
        for direction in (-tool_z, np.array([0.0, 0.0, 1.0])):
            line = cartesian_line(robot, x, goal + length * direction, data=data,
                                  chain=world.chain)
            if line is not None and world.is_free(line[-1], validate=False):
                yield line[::-1]


class GoalSet:
    """Where the search aims, built lazily: free configurations that put the end effector on
    the goal point, each with a pre-goal posture.

    Position-only inverse kinematics from the start, then from seeds spreading out around it
    and finally anywhere within the limits; each solution is varied in the Jacobian's null
    space (motions that leave the end-effector point where it is, such as the Panda's last
    joint turning the fingers about the approach axis), since a goal point between obstacles
    is often free only for a few hand orientations. From each solution the hand backs out
    along a straight line (``approach_m``); the search aims at the backed-out posture
    (``targets``), away from the clutter around the goal, and a plan through it ends with the
    straight approach (``approaches``). Targets are made on demand, so an easy problem pays for
    one or two; an approach's motion is checked only when a plan reaches its target
    (:meth:`approach_ok`), since most targets are never reached.

    With an ``orientation`` the inverse kinematics solves for it too (the whole pose, or the
    point and one tool axis) and the variations keep it (the null space of that task); the
    retreats hold the hand's orientation, so every target's approach ends at a goal
    configuration that meets it. ``solutions`` counts the goal configurations found, free or
    not, and ``colliding`` keeps the first one in collision, ``overloaded`` the first free one
    whose posture the drives cannot hold against gravity (not a target either,
    :meth:`core.model.robot.Robot.holds_still`): where no target can be made, they tell a goal
    no configuration reaches from one reached only in collision or only overloaded.
    """

    def __init__(self, world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
                 options: PlannerOptions, rng: np.random.Generator,
                 data: pin.Data | None = None, orientation: Orientation | None = None):
        self.world, self.goal, self.start, self.options, self.rng = (world, goal, start,
                                                                     options, rng)
        self.orientation = orientation
        # The IK's own tolerances: a quarter of the goal's, so a solution keeps room for the
        # retreat's rounding.
        self._angle_tolerance = (0.25 * orientation.tolerance_rad if orientation is not None
                                 else 0.0)
        self.colliding: np.ndarray | None = None
        self.overloaded: np.ndarray | None = None  # the first free one gravity overloads
        self.closest = (np.inf, np.inf)  # the IK's smallest miss (m, rad) where none reached
        robot = world.robot
        # Pinocchio's workspace (a plan's searches share one: making one costs ~35 us).
        self._data = data if data is not None else robot.model.createData()
        self._lower, self._upper = robot.limits_around(start)
        self._goal_array = np.array(goal, dtype=float)  # writable, as the compiled IK takes it
        self._seeds_used = 0
        # The goal configurations found, for de-duplication: the first _n_solutions rows.
        self._solutions = np.empty((16, robot.dof))
        self._n_solutions = 0
        self.targets: list[np.ndarray] = []
        self.approaches: list[np.ndarray] = []
        # Per target: whether its approach is checked, and the retreats not tried yet.
        self._checked: list[bool] = []
        self._lines: list[Iterator[np.ndarray]] = []
        self._array: np.ndarray | None = None
        self._offset_tried = False  # whether the goal configurations in contact were moved off
        self.version = 0  # counts changes to existing targets

    def __len__(self) -> int:
        return len(self.targets)

    @property
    def solutions(self) -> int:
        """How many distinct goal configurations were found, free or not."""
        return self._n_solutions

    @property
    def seeds_used(self) -> int:
        return self._seeds_used

    def target_array(self) -> np.ndarray:
        """The targets as one ``(n, dof)`` array (rebuilt only when the targets changed)."""
        if self._array is None or len(self._array) != len(self.targets):
            self._array = np.array(self.targets)
        return self._array

    def approach_ok(self, i: int) -> bool:
        """Is the approach of target ``i`` a free motion? Checked once. Where it is not, the
        target moves to the next retreat (or, with none left, to the goal configuration
        itself, approached directly) and :attr:`version` changes; the answer is then False,
        since a motion planned to the old target no longer leads anywhere."""
        if self._checked[i]:
            return True
        approach = self.approaches[i]
        # The retreated end and the goal configuration are both known free.
        if self.world.path_is_free(np.vstack([self.targets[i], approach]),
                                   resolution_m=self.options.motion_resolution_m,
                                   ends_free=True):
            self._checked[i] = True
            return True
        line = next(self._lines[i], None)
        if line is None:
            self.targets[i], self.approaches[i] = approach[-1], approach[:0]
            self._checked[i] = True
        else:
            self.targets[i], self.approaches[i] = line[0], line[1:]
        self._array = None
        self.version += 1
        return False

    def ensure(self, n: int) -> int:
        """Make targets until there are ``n`` (at most ``goal_set_size``) or the seeds run
        out; returns how many there are."""
        n = min(n, self.options.goal_set_size)
        seeds = self.options.goal_set_seeds
        # Without any target the search has nothing to aim at: keep looking, four times longer,
        # but first (once the usual seeds are spent) move the colliding ones off contact.
        while len(self.targets) < n and self._seeds_used < seeds * (1 if self.targets else 4):
            self._from_seed(self._seeds_used)
            self._seeds_used += 1
            if (self._seeds_used >= seeds and not self.targets and self._n_solutions
                    and not self._offset_tried):
                self._offset_from_contact()
        return len(self.targets)

    #: Iterations of the goal set's inverse kinematics per seed.
    IK_ITERATIONS = 60

    #: How far off the goal point, as a fraction of the tolerance, the inverse kinematics
    #: aims where every goal configuration collides (:meth:`_offset_from_contact`).
    CONTACT_OFFSET = 0.5

    def _offset_from_contact(self) -> None:
        """Every goal configuration found collides: where the goal point lies on an object
        (a grasp point on a can, say), a hand that reaches the point exactly touches it, and
        the free ones keep the tool a few millimetres off, inside the tolerance. So the
        inverse kinematics runs again from each of them (up to ``goal_set_seeds``) to a point
        :data:`CONTACT_OFFSET` of the tolerance off the goal, in a seeded random direction;
        a free configuration whose tool is within the tolerance of the goal itself (and the
        orientation's) becomes a target. Once per goal set."""
        self._offset_tried = True
        robot, tolerance = self.world.robot, self.options.tolerance_m
        count = min(self._n_solutions, self.options.goal_set_seeds)
        directions = self.rng.standard_normal((count, 3))
        found: list[np.ndarray] = []
        for x, d in zip(self._solutions[:count].copy(), directions, strict=True):
            point = self.goal + self.CONTACT_OFFSET * tolerance * d / max(np.linalg.norm(d),
                                                                           1e-12)
            ik = self._ik(x, point)
            error = float(np.linalg.norm(robot.ee_position(ik.x) - self.goal))
            angle = ik.angle_error_rad if self.orientation is not None else 0.0
            if (not self._reached(error, angle) or not self.world.is_free(ik.x, validate=False)
                    or not robot.holds_still(ik.x, self._data)):
                continue
            if found and min(float(np.linalg.norm(ik.x - y)) for y in found) <= 0.1:
                continue
            found.append(ik.x)
            self._make_target(ik.x)
            if len(self.targets) >= self.options.goal_set_size:
                break

    def _ik(self, seed: np.ndarray, point: np.ndarray | None = None) -> IkResult:
        """The inverse kinematics from ``seed`` to the goal (or to ``point`` instead)."""
        point = self.goal if point is None else point
        if self.orientation is not None:
            return solve_oriented_ik(self.world.robot, point, self.orientation, seed,
                                     tolerance_m=0.25 * self.options.tolerance_m,
                                     angle_tolerance_rad=self._angle_tolerance,
                                     max_iterations=self.IK_ITERATIONS, data=self._data,
                                     chain=self.world.chain)
        return solve_position_ik(self.world.robot, point, seed,
                                 tolerance_m=0.25 * self.options.tolerance_m,
                                 max_iterations=self.IK_ITERATIONS, data=self._data,
                                 chain=self.world.chain)

    def _reached(self, error_m: float, angle_rad: float) -> bool:
        """Does an IK result meet the goal's tolerances? Else the miss is kept if closest."""
        if error_m <= self.options.tolerance_m and angle_rad <= (
                self.orientation.tolerance_rad if self.orientation is not None else 0.0):
            return True
        if (error_m, angle_rad) < self.closest:
            self.closest = (error_m, angle_rad)
        return False

    def _null_projector(self, x: np.ndarray) -> np.ndarray:
        """Joint motions that keep what the goal asks of the hand, to first order."""
        robot, chain = self.world.robot, self.world.chain
        if self.orientation is not None:
            return oriented_null_projector(robot, x, self.orientation, data=self._data,
                                           chain=chain)
        if chain is not None:
            return chain_null_projector(x, *chain.arrays)
        # (6, nv) even for one joint: Pinocchio returns a vector when nv = 1.
        J = np.asarray(pin.computeFrameJacobian(robot.model, self._data, robot.to_q(x),
                                                robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
                       ).reshape(6, -1)[:3]
        return np.eye(robot.dof) - np.linalg.pinv(J) @ J

    def _varied(self, seeds: np.ndarray) -> list[tuple[np.ndarray, float, float]]:
        """The IK from each of ``seeds``: (solution, position error, angle error) per row."""
        chain, robot, tol = self.world.chain, self.world.robot, 0.25 * self.options.tolerance_m
        lower, upper = self._lower, self._upper
        if chain is None or not robot.bounded:
            return [(r.x, r.error_m, r.angle_error_rad) for r in map(self._ik, seeds)]
        # The variations' IK in one compiled call (the same limits around every seed, as the
        # robot has no continuous joint).
        o = self.orientation
        if o is None:
            solutions, errors = chain_position_iks(seeds, self._goal_array, lower, upper, tol,
                                                   self.IK_ITERATIONS, IK_DAMPING,
                                                   *chain.arrays)
            angles = np.zeros(len(seeds))
        else:
            solutions, errors, angles = chain_oriented_iks(
                seeds, self._goal_array, o.rotation, o.tool, o.direction, o.mode, lower, upper,
                tol, self._angle_tolerance, self.IK_ITERATIONS, IK_DAMPING,
                chain.frame_rotation, *chain.arrays)
        return list(zip(solutions, errors.tolist(), angles.tolist(), strict=True))

    def _from_seed(self, i: int) -> None:
        robot, rng = self.world.robot, self.rng
        # Seeds near the start first (the solutions in the start's own branch are the ones a
        # short path reaches), spreading out, then anywhere within the limits.
        # (The draws as rng.uniform(lower, upper) and rng.normal(scale=spread) make them,
        # bit for bit, without their argument checks; np.clip likewise.)
        spread = 0.25 * (1 + i)
        lower, upper = self._lower, self._upper
        seed = (self.start if i == 0
                else lower + (upper - lower) * rng.random(robot.dof) if spread > 2.0
                else np.minimum(np.maximum(
                    self.start + spread * rng.standard_normal(robot.dof), lower), upper))
        ik = self._ik(seed)
        if not self._reached(ik.error_m, ik.angle_error_rad):
            return
        self._keep(ik.x)
        null = self._null_projector(ik.x)
        noise = rng.standard_normal((4, robot.dof))
        seeds = np.minimum(np.maximum(ik.x + np.array([null @ row for row in noise]), lower),
                           upper)
        for x, error, angle in self._varied(seeds):
            if self._reached(error, angle):
                self._keep(x)

    def _keep(self, x: np.ndarray) -> None:
        if len(self.targets) >= self.options.goal_set_size:
            return
        n = self._n_solutions
        if nearest_row_distance(self._solutions, n, x) <= 0.1:
            return
        if n == len(self._solutions):  # room for twice as many
            self._solutions = np.vstack([self._solutions, np.empty_like(self._solutions)])
        self._solutions[n] = x
        self._n_solutions = n + 1
        if not self.world.is_free(x, validate=False):
            if self.colliding is None:
                self.colliding = x
            return
        if not self.world.robot.holds_still(x, self._data):
            if self.overloaded is None:
                self.overloaded = x
            return
        self._make_target(x)

    def _make_target(self, x: np.ndarray) -> None:
        """Goal configuration ``x`` (free) as a target: its first retreat that is free, with
        the others kept for when its approach turns out blocked."""
        lines = (_retreat_lines(self.world, x, self.goal, self.options, self._data,
                                RETREATS if self.orientation is None else ORIENTED_RETREATS)
                 if self.options.approach_m > 0 else iter(()))
        line = next(lines, None)
        if line is None:
            self.targets.append(x)
            self.approaches.append(np.zeros((0, len(x))))
        else:
            self.targets.append(line[0])
            self.approaches.append(line[1:])
        self._checked.append(line is None)
        self._lines.append(lines)
