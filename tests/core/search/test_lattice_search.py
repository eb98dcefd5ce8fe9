"""The compiled lattice search is the general search, step for step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.model._kernels import chain_hands, sample_chain
from core.model.robot import Robot
from core.search._kernels import time_costs
from core.search.best_first import Queue, SearchBudget, SearchStatus, best_first
from core.search.costs import Criterion
from core.search.heuristics import StraightLine
from core.search.lattice import Lattice, Vertex
from core.search.lattice_search import (
    _NO_FIELD,
    FIELD,
    TARGET,
    TIME,
    FieldArrays,
    OpenList,
    lattice_best_first,
)
from core.search.planner import Heuristic, PlannerOptions, plan_path

LATTICE = Lattice(origin=np.zeros(2), step_rad=0.1, lower=np.full(2, -1.0),
                  upper=np.full(2, 1.0))
SPEED = np.array([1.0, 0.5])
TARGETS = np.array([[0.8, 0.0], [0.0, 0.8], [-0.6, 0.7]])
# A wall of forbidden vertices at x0 = 0.3 except near the edge, and refused transitions
# through the gap.
WALL = {(3, j) for j in range(-10, 8)}
REFUSED = {((2, 8), (3, 8)), ((3, 8), (4, 8))}
# A one-joint chain: the target lists never use it.
CHAIN = sample_chain()


def _config(v: Vertex) -> np.ndarray:
    return LATTICE.origin + LATTICE.step_rad * np.asarray(v, dtype=float)


def _general(lists: list[OpenList], weight: float, max_expansions: int, goal: Vertex):
    moves = LATTICE.moves()
    cost = {m: float(time_costs(LATTICE.step_rad * np.array([[m[1] * (k == m[0])
                                                               for k in range(2)]]),
                                SPEED)[0]) for m in moves}

    def queue(lst: OpenList) -> Queue[Vertex]:
        def many(vs: list[Vertex]) -> list[float]:
            if lst.target >= len(TARGETS):
                return [math.inf] * len(vs)
            X = np.array([_config(v) for v in vs])
            return time_costs(TARGETS[lst.target] - X, SPEED).tolist()
        return Queue(lambda v: many([v])[0], start_after=lst.start_after, estimate_many=many)

    return best_first(
        (0, 0), neighbours=lambda v: [(n, cost[(k, s)]) for n, k, s in LATTICE.neighbours(v)],
        heuristic=[queue(lst) for lst in lists], weight=weight, is_goal=lambda v: v == goal,
        accept_vertex=lambda v, _=None: v not in WALL,
        accept_edge=lambda u, v: (u, v) not in REFUSED,
        finish=lambda v: None, budget=SearchBudget(max_expansions=max_expansions))


def _compiled(lists: list[OpenList], weight: float, max_expansions: int, goal: Vertex):
    moves = LATTICE.moves()
    costs = [float(time_costs(LATTICE.step_rad * np.array([[s * (k == j) for j in range(2)]]),
                              SPEED)[0]) for k, s in moves]
    asked: list[int] = []

    def targets(n: int) -> np.ndarray:
        asked.append(n)
        return TARGETS

    unused_field = FieldArrays(np.zeros((1, 1, 1, 8)), np.zeros(3), 1.0, np.zeros(3), 0.0, 1.0)
    return lattice_best_first(
        LATTICE, move_cost=costs, cost_kind=TIME, cost_weights=SPEED, lists=lists,
        weight=weight, targets=targets, field=lambda: unused_field, chain_arrays=CHAIN,
        goal=np.zeros(3), is_goal=lambda v, _: v == goal,
        accept_vertex=lambda v, _=None: v not in WALL,
        accept_edge=lambda u, v: (u, v) not in REFUSED, finish=lambda v, _: None,
        budget=SearchBudget(max_expansions=max_expansions))


@pytest.mark.parametrize("weight", [0.1, 0.5])
@pytest.mark.parametrize("goal, max_expansions, status", [
    ((8, 0), 10_000, SearchStatus.FOUND),  # behind the wall, past the refused transition
    ((8, 0), 15, SearchStatus.MAX_EXPANSIONS),
    ((30, 30), 10_000, SearchStatus.EXHAUSTED),  # off the lattice: every vertex is expanded
])
def test_the_same_search_on_a_small_lattice(weight: float, goal: Vertex, max_expansions: int,
                                            status: SearchStatus) -> None:
    # Three target lists joining at 0, 4 and 8 expansions, and a fourth whose target is never
    # made (it stays empty).
    lists = [OpenList(TARGET, 0, 0), OpenList(TARGET, 1, 4), OpenList(TARGET, 2, 8),
             OpenList(TARGET, 3, 2)]
    general = _general(lists, weight, max_expansions, goal)
    compiled = _compiled(lists, weight, max_expansions, goal)
    assert general.status is compiled.status is status
    assert compiled.path == general.path
    assert (compiled.expanded, compiled.generated) == (general.expanded, general.generated)
    assert compiled.forbidden_vertices == general.forbidden_vertices > 0
    assert compiled.forbidden_edges == general.forbidden_edges
    assert compiled.cost == general.cost
    if status is SearchStatus.FOUND:
        assert compiled.forbidden_edges >= 1 and compiled.path[-1] == goal


def test_the_compiled_search_needs_its_field_only_when_that_list_joins() -> None:
    built: list[int] = []

    def field() -> FieldArrays:
        built.append(1)
        raise AssertionError("the field list never joins")

    lists = [OpenList(TARGET, 0, 0), OpenList(FIELD, 0, 10_000)]
    out = lattice_best_first(
        LATTICE, move_cost=[0.1] * 4, cost_kind=TIME, cost_weights=SPEED, lists=lists,
        weight=0.5, targets=lambda n: TARGETS, field=field, chain_arrays=CHAIN,
        goal=np.zeros(3), is_goal=lambda v, _: v == (8, 0), accept_vertex=lambda v, _=None: True,
        accept_edge=lambda u, v: True, finish=lambda v, _: None,
        budget=SearchBudget(max_expansions=1000))
    assert out.status is SearchStatus.FOUND and not built


def test_the_goal_test_gets_each_expanded_hand_distance_to_the_last_bit() -> None:
    # The chain turns the point (1, 0, 0) about z by the first joint: every column of
    # vertices has its own distance from the goal.
    goal = np.array([0.3, 0.2, 0.1])
    seen: list[tuple[Vertex, float]] = []
    finished: list[tuple[Vertex, float]] = []

    def is_goal(v: Vertex, d: float) -> bool:
        seen.append((v, d))
        return False

    lists = [OpenList(TARGET, 0, 0), OpenList(TARGET, 1, 3)]
    out = lattice_best_first(
        LATTICE, move_cost=[0.1] * 4, cost_kind=TIME, cost_weights=SPEED, lists=lists,
        weight=0.5, targets=lambda n: TARGETS, field=lambda: _NO_FIELD, chain_arrays=CHAIN,
        goal=goal, is_goal=is_goal, accept_vertex=lambda v, _=None: v not in WALL,
        accept_edge=lambda u, v: True, finish=lambda v, d: finished.append((v, d)),
        budget=SearchBudget(max_expansions=40))
    assert out.status is SearchStatus.MAX_EXPANSIONS and len(seen) == 40
    assert finished == seen  # finish gets what the goal test got
    hands = chain_hands(np.array([_config(v) for v, _ in seen]), *CHAIN)
    expected = [StraightLine(goal)(h) for h in hands]
    assert [d for _, d in seen] == expected  # exactly, not approximately
    assert len({round(d, 9) for _, d in seen}) > 3


@pytest.mark.parametrize("scene, index, criterion, heuristic, max_expansions", [
    ("table_pick", 2, Criterion.ENERGY, Heuristic.COMBINED, 20_000),  # refused transitions
    ("table_under_pick", 0, Criterion.ENERGY, Heuristic.COMBINED, 20_000),
    ("box", 1, Criterion.TIME, Heuristic.COMBINED, 20_000),
    # The field alone needs thousands of expansions here: the same 300, then out of budget.
    ("box", 0, Criterion.ENERGY, Heuristic.OBSTACLE_AWARE, 300),
])
def test_the_planner_gets_the_same_plan_either_way(panda: Robot,
                                                   mbm: dict[str, list[MbmProblem]],
                                                   scene: str, index: int,
                                                   criterion: Criterion,
                                                   heuristic: Heuristic,
                                                   max_expansions: int) -> None:
    problem = mbm[scene][index]
    results, checks = [], []
    for compiled in (True, False):
        world = CollisionWorld(panda, problem.obstacles)
        options = PlannerOptions(criterion=criterion, heuristic=heuristic,
                                 max_expansions=max_expansions, compiled_search=compiled,
                                 connect_after=-1)  # the lattice alone: both searches
        results.append(plan_path(world, problem.goal_point, problem.start, options))
        checks.append(world.checks)
    a, b = results
    assert a.status is b.status
    assert a.solved == (max_expansions == 20_000)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert (a.expanded, a.generated, a.forbidden_states, a.forbidden_transitions, a.cost) == (
        b.expanded, b.generated, b.forbidden_states, b.forbidden_transitions, b.cost)
    assert checks[0] == checks[1]  # the same states and transitions were checked
