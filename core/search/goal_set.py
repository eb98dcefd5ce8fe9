"""Where the planner aims: the goal set of free configurations that put the end effector on
the goal point, each with a straight retreat (its pre-goal posture), made on demand.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld
from core.model._kernels import chain_null_projector, chain_position_iks
from core.model.kinematics import IK_DAMPING, cartesian_line, solve_position_ik
from core.search._kernels import nearest_row_distance
from core.search.options import PlannerOptions

__all__ = ["GoalSet"]


def _retreat_lines(world: CollisionWorld, x: np.ndarray, goal: np.ndarray,
                   options: PlannerOptions, data: pin.Data) -> Iterator[np.ndarray]:
    """Straight retreats of the hand from goal configuration ``x``, in order of preference:
    back along the tool axis, else straight up, ``options.approach_m`` long, then half that
    (a grasp between close obstacles may only allow a short way out). Each is given as the
    configurations from the retreated one back to ``x``, made only when asked for, and only
    where the retreated configuration is free; the motion along it is not checked here."""
    robot = world.robot
    pin.framesForwardKinematics(robot.model, data, robot.to_q(x))
    tool_z = data.oMf[robot.ee_frame_id].rotation[:, 2].copy()
    for length in (options.approach_m, 0.5 * options.approach_m):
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
    """

    def __init__(self, world: CollisionWorld, goal: np.ndarray, start: np.ndarray,
                 options: PlannerOptions, rng: np.random.Generator,
                 data: pin.Data | None = None):
        self.world, self.goal, self.start, self.options, self.rng = (world, goal, start,
                                                                     options, rng)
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
        self.version = 0  # counts changes to existing targets

    def __len__(self) -> int:
        return len(self.targets)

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
        # Without any target the search has nothing to aim at: keep looking, four times longer.
        limit = self.options.goal_set_seeds * (1 if self.targets else 4)
        while len(self.targets) < n and self._seeds_used < limit:
            self._from_seed(self._seeds_used)
            self._seeds_used += 1
            if not self.targets:
                limit = self.options.goal_set_seeds * 4
        return len(self.targets)

    #: Iterations of the goal set's inverse kinematics per seed.
    IK_ITERATIONS = 60

    def _ik(self, seed: np.ndarray):
        return solve_position_ik(self.world.robot, self.goal, seed,
                                 tolerance_m=0.25 * self.options.tolerance_m,
                                 max_iterations=self.IK_ITERATIONS, data=self._data,
                                 chain=self.world.chain)

    def _from_seed(self, i: int) -> None:
        robot, rng, tol = self.world.robot, self.rng, self.options.tolerance_m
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
        if ik.error_m > tol:
            return
        self._keep(ik.x)
        chain = self.world.chain
        if chain is not None:
            null = chain_null_projector(ik.x, *chain.arrays)
        else:
            # (6, nv) even for one joint: Pinocchio returns a vector when nv = 1.
            J = np.asarray(pin.computeFrameJacobian(robot.model, self._data, robot.to_q(ik.x),
                                                    robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
                           ).reshape(6, -1)[:3]
            null = np.eye(robot.dof) - np.linalg.pinv(J) @ J
        noise = rng.standard_normal((4, robot.dof))
        seeds = np.minimum(np.maximum(ik.x + np.array([null @ row for row in noise]), lower),
                           upper)
        if chain is not None and robot.bounded:
            # The four variations' IK in one compiled call (the same limits around every
            # seed, as the robot has no continuous joint).
            solutions, errors = chain_position_iks(
                seeds, self._goal_array, lower, upper, 0.25 * self.options.tolerance_m,
                self.IK_ITERATIONS, IK_DAMPING, *chain.arrays)
            varied = list(zip(solutions, errors.tolist(), strict=True))
        else:
            varied = [(r.x, r.error_m) for r in map(self._ik, seeds)]
        for x, error in varied:
            if error <= tol:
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
            return
        lines = (_retreat_lines(self.world, x, self.goal, self.options, self._data)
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
