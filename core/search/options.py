"""The planner's settings and answer: :class:`PlannerOptions` (the paper's step, criterion and
weight, the goal set, the estimates and the budgets), :class:`PlanResult` with the paper's
metrics, and :class:`PlanStatus`. Kept apart from :mod:`core.search.planner` so that the goal
set (:mod:`core.search.goal_set`) and the planner both read them.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from core.collision.pairs import ContactPair
from core.errors import InvalidInputError
from core.search.costs import Criterion

__all__ = ["Heuristic", "PlanResult", "PlanStatus", "PlannerOptions"]


class PlanStatus(enum.Enum):
    SOLVED = "solved"
    START_INVALID = "start_invalid"  # the start collides or is outside the limits
    # The goal point lies outside the arm's reach, or no configuration within the limits
    # meets the goal's orientation requirement.
    GOAL_UNREACHABLE = "goal_unreachable"
    NO_PATH = "no_path"  # the search exhausted the lattice at every step tried
    BUDGET_EXHAUSTED = "budget_exhausted"  # max expansions or timeout
    LIMITS_UNMET = "limits_unmet"  # no timed table held every limit (a motion's status)


class Heuristic(enum.Enum):
    """What estimates the rest of the way (the second part of (1)-(3))."""

    STRAIGHT_LINE = "straight_line"  # the paper's R1, through the criterion's lever
    OBSTACLE_AWARE = "obstacle_aware"  # R1 along the shortest way around the obstacles
    GOAL_SET = "goal_set"  # the criterion's cost to the nearest free IK solution of the goal
    # GOAL_SET first, joined after a while by OBSTACLE_AWARE (scaled to the same unit) in a
    # second open list that shares the search's progress.
    COMBINED = "combined"


@dataclass(frozen=True, kw_only=True)
class PlannerOptions:
    """Search settings; every number has its unit in the name.

    Attributes:
        criterion: energy (1) or time (2).
        weight: w of (3) in (0, 1); below 0.5 the estimate of the rest dominates.
        step_rad: lattice step r (rad for revolute joints, m for prismatic ones).
        tolerance_m: the plan ends with the end effector within this distance of the goal.
        motion_resolution_m: bound on any robot point's displacement between two checks.
        max_expansions, timeout_s: the budget, over all refinements together.
        refinements: how many restarts a failed search may get (finer when the lattice was
            exhausted; when the budget share ran out, first the same lattice without long
            moves, then coarser ones with new goal targets).
        restart_expansions: the first attempt's share of the budget in expansions; each
            restart may expand twice as many as the attempt before, the last one all that is
            left (0: every attempt an equal share of what is left). A search that needs more
            than a few hundred expansions is mostly stuck in a basin or aims at targets it
            cannot reach, and a restart with new targets gets out sooner (measured in
            ``docs/planner-success.md``); with the trees after the first attempt
            (``connect_after``), 250 handed over to them sooner than 500 did, and 150, since
            their shortcuts skip the corner cuts, sooner again, with the same tables or
            shorter ones (``docs/design.md``, restarts).
        snap_ik_iterations: iterations of the inverse kinematics tried for a snap.
        second_queue_after: expansions before the obstacle-aware open list joins (COMBINED).
        long_moves: motion primitives beyond +-1 step, in steps: with (5,), a joint may also
            move +-5 r at once (checked as one motion). Off by default: on the
            MotionBenchMaker problems they saved 0-30% of the planning time but made the
            plans up to 40% longer in joint space (the greedy search overshoots).
        field_pad_m: the obstacle-aware distance covers the box around the hand's start and
            the goal, this much larger on every side (0: the whole reach).
        force: F_k per joint for the energy criterion (default: URDF effort limits).
        velocity: V_k per joint for the time criterion (default: URDF velocity limits).
        connect_after: after this many lattice attempts have spent their share without a
            plan, two trees (:mod:`core.search.connect`) grow from the start and from the goal
            set's targets until they meet, for ``connect_share`` of the time left; the lattice
            attempts then go on if they did not meet (-1: never).
        connect_share: the fraction of the time left that the two trees may take.
        connect_range_rad: the longest edge of the trees, in the lever-scaled joint norm.
        compiled_search: run the search with its open lists compiled
            (:mod:`core.search.lattice_search`) where it can; off, the general search runs, with
            the same result (up to 1.5 times slower on the MotionBenchMaker problems).
    """

    criterion: Criterion = Criterion.ENERGY
    weight: float = 0.1
    step_rad: float = 0.1
    tolerance_m: float = 0.01
    motion_resolution_m: float = 0.01
    max_expansions: int = 20_000
    timeout_s: float = 10.0
    refinements: int = 4
    restart_expansions: int = 150
    snap_ik_iterations: int = 60
    heuristic: Heuristic = Heuristic.COMBINED
    second_queue_after: int = 20
    field_pad_m: float = 0.4
    goal_set_size: int = 12
    goal_set_seeds: int = 120
    target_stagger: int = 10
    approach_m: float = 0.1
    long_moves: tuple[int, ...] = ()
    seed: int = 0
    force: tuple[float, ...] | None = None
    velocity: tuple[float, ...] | None = None
    connect_after: int = 1
    connect_share: float = 0.8
    connect_range_rad: float = 0.5
    compiled_search: bool = True

    def __post_init__(self) -> None:
        checks: list[tuple[str, bool, str]] = [
            ("weight", 0.0 < self.weight < 1.0, "must lie strictly between 0 and 1"),
            ("step_rad", 1e-3 <= self.step_rad <= 1.0, "must lie in [0.001, 1]"),
            ("tolerance_m", 1e-4 <= self.tolerance_m <= 0.5, "must lie in [0.0001, 0.5] m"),
            ("motion_resolution_m", 1e-3 <= self.motion_resolution_m <= 0.1,
             "must lie in [0.001, 0.1] m"),
            ("max_expansions", 1 <= self.max_expansions <= 2_000_000,
             "must lie in [1, 2000000]"),
            ("timeout_s", 0.0 < self.timeout_s <= 600.0, "must lie in (0, 600] s"),
            ("refinements", 0 <= self.refinements <= 4, "must lie in [0, 4]"),
            ("restart_expansions", 0 <= self.restart_expansions <= 2_000_000,
             "must lie in [0, 2000000]"),
            ("snap_ik_iterations", 0 <= self.snap_ik_iterations <= 1000,
             "must lie in [0, 1000]"),
            ("second_queue_after", 0 <= self.second_queue_after <= 2_000_000,
             "must lie in [0, 2000000]"),
            ("field_pad_m", 0.0 <= self.field_pad_m <= 5.0, "must lie in [0, 5] m"),
            ("connect_after", -1 <= self.connect_after <= 5, "must lie in [-1, 5]"),
            ("connect_share", 0.0 < self.connect_share <= 1.0, "must lie in (0, 1]"),
            ("connect_range_rad", 0.01 <= self.connect_range_rad <= 10.0,
             "must lie in [0.01, 10]"),
            ("long_moves", all(isinstance(n, int) and 2 <= n <= 50 for n in self.long_moves),
             "every entry must be an integer in [2, 50]"),
        ]
        for name, ok, message in checks:
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                ok = False
            if not ok:
                raise InvalidInputError(message, field=name)
        if not isinstance(self.criterion, Criterion):
            raise InvalidInputError("must be 'energy' or 'time'", field="criterion")
        if not isinstance(self.heuristic, Heuristic):
            raise InvalidInputError("unknown heuristic", field="heuristic")


@dataclass(frozen=True, kw_only=True)
class PlanResult:
    """The outcome of a search, with the paper's metrics.

    ``waypoints`` is the discrete plan ``(L + 1, dof)`` in joint coordinates, start first; long
    moves and the final snap are split into lattice-sized transitions so the nodes stay evenly
    spaced.
    ``expanded`` is P, ``transitions`` is L, ``goal_directedness`` is L / P.
    ``ee_angle_error_rad``: how far the last node misses the goal's orientation requirement
    (None without one). ``at_fault``: the part of the goal a failure is due to, where it is
    the orientation requirement (``"goal.orientation"`` or ``"goal.axis"``), else empty.
    """

    status: PlanStatus
    message: str
    waypoints: np.ndarray
    expanded: int = 0
    generated: int = 0
    forbidden_states: int = 0
    forbidden_transitions: int = 0
    transitions: int = 0
    goal_directedness: float = 0.0
    joint_path_length_rad: float = 0.0
    ee_path_length_m: float = 0.0
    cost: float = math.inf
    cost_unit: str = ""
    planning_time_s: float = 0.0
    ee_error_m: float = math.inf
    ee_angle_error_rad: float | None = None
    at_fault: str = ""
    step_rad: float = 0.0
    lattice_size: int = 0
    goal_set_size: int = 0
    collisions: tuple[ContactPair, ...] = field(default_factory=tuple)

    @property
    def solved(self) -> bool:
        return self.status is PlanStatus.SOLVED
