"""The generic best-first search on small graphs with known answers."""

from __future__ import annotations

import math

import pytest

from core.search.best_first import Queue, SearchBudget, SearchStatus, best_first

WALL = {(3, y) for y in range(-1, 6)}  # a wall at x = 3 from y = -1 to 5


def grid_neighbours(v):
    x, y = v
    return [((x + dx, y + dy), 1.0) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if -10 <= x + dx <= 10 and -10 <= y + dy <= 10]


def manhattan(goal):
    return lambda v: float(abs(v[0] - goal[0]) + abs(v[1] - goal[1]))


def run(weight: float, goal=(6, 0), **kw):
    return best_first((0, 0), neighbours=grid_neighbours, heuristic=manhattan(goal),
                      weight=weight, is_goal=lambda v: v == goal,
                      accept_vertex=lambda v: v not in WALL, **kw)


def test_a_star_finds_the_shortest_way_around_the_wall() -> None:
    out = run(0.5)
    assert out.status is SearchStatus.FOUND
    # Around the wall's lower end (y = -2): 6 across plus 2 down and 2 back up.
    assert out.cost == pytest.approx(10.0)
    assert len(out.path) == 11 and out.path[0] == (0, 0) and out.path[-1] == (6, 0)
    assert not set(out.path) & WALL
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(out.path, out.path[1:],
                                                                        strict=False))
    assert out.forbidden_vertices > 0


def test_small_weight_expands_fewer_vertices() -> None:
    greedy, balanced = run(0.05), run(0.5)
    assert greedy.status is balanced.status is SearchStatus.FOUND
    assert greedy.expanded < balanced.expanded
    assert greedy.cost >= balanced.cost  # and never finds a cheaper path than A*


def test_deterministic() -> None:
    a, b = run(0.3), run(0.3)
    assert a.path == b.path and a.expanded == b.expanded and a.generated == b.generated


def test_budget_and_exhaustion() -> None:
    assert run(0.5, budget=SearchBudget(max_expansions=5)).status is SearchStatus.MAX_EXPANSIONS
    ticks = iter(range(1000))
    out = run(0.5, budget=SearchBudget(timeout_s=3.0), clock=lambda: float(next(ticks)))
    assert out.status is SearchStatus.TIMEOUT
    boxed = best_first((0, 0), neighbours=grid_neighbours, heuristic=manhattan((6, 0)),
                       weight=0.5, is_goal=lambda v: v == (6, 0),
                       accept_vertex=lambda v: max(abs(v[0]), abs(v[1])) != 2)
    assert boxed.status is SearchStatus.EXHAUSTED and boxed.expanded == 9


def test_forbidden_edges_are_avoided() -> None:
    blocked = {((2, 0), (3, 0)), ((2, 1), (3, 1))}
    out = best_first((0, 0), neighbours=grid_neighbours, heuristic=manhattan((6, 0)),
                     weight=0.5, is_goal=lambda v: v == (6, 0),
                     accept_edge=lambda u, v: (u, v) not in blocked)
    # Crossing x = 2 -> 3 at y = -1 (one step down, one back up): 8 steps.
    assert out.status is SearchStatus.FOUND and out.cost == pytest.approx(8.0)
    pairs = set(zip(out.path, out.path[1:], strict=False))
    assert not pairs & blocked


def test_forbidden_states_accumulate_across_searches() -> None:
    known: dict = {}
    first = run(0.5, known_vertices=known)
    assert sum(1 for ok in known.values() if not ok) == first.forbidden_vertices > 0
    checks = []
    second = best_first((0, 0), neighbours=grid_neighbours, heuristic=manhattan((6, 0)),
                        weight=0.5, is_goal=lambda v: v == (6, 0),
                        accept_vertex=lambda v: checks.append(v) or v not in WALL,
                        known_vertices=known)
    assert second.path == first.path
    assert not checks  # every vertex on the way was already known


def test_finish_ends_early() -> None:
    out = run(0.5, finish=lambda v: "jump" if v == (1, 0) else None)
    assert out.status is SearchStatus.FOUND and out.finish == "jump"
    assert out.path == [(0, 0), (1, 0)]


def test_second_queue_joins_later_and_still_finds_the_goal() -> None:
    zero = Queue(lambda v: 0.0)  # uniform cost alone
    guided = Queue(manhattan((6, 0)), start_after=10)
    out = best_first((0, 0), neighbours=grid_neighbours, heuristic=[zero, guided],
                     weight=0.5, is_goal=lambda v: v == (6, 0),
                     accept_vertex=lambda v: v not in WALL)
    alone = best_first((0, 0), neighbours=grid_neighbours, heuristic=lambda v: 0.0,
                       weight=0.5, is_goal=lambda v: v == (6, 0),
                       accept_vertex=lambda v: v not in WALL)
    assert out.status is SearchStatus.FOUND and out.path[-1] == (6, 0)
    assert out.expanded < alone.expanded
    assert math.isfinite(out.cost)


def test_a_joining_queue_estimates_the_open_vertices_at_once() -> None:
    h = manhattan((6, 0))
    batches: list[int] = []

    def many(vertices):
        batches.append(len(vertices))
        return [h(v) for v in vertices]

    def search(guided: Queue):
        return best_first((0, 0), neighbours=grid_neighbours,
                          heuristic=[Queue(lambda v: 0.0), guided], weight=0.5,
                          is_goal=lambda v: v == (6, 0), accept_vertex=lambda v: v not in WALL)

    one_by_one = search(Queue(h, start_after=10))
    at_once = search(Queue(h, start_after=10, estimate_many=many))
    # Called on joining with the open vertices, then once per expansion with its new ones
    # (at most four on this grid); the search is the same step for step.
    assert batches[0] > 5 and len(batches) > 1 and max(batches[1:]) <= 4
    assert at_once.path == one_by_one.path and at_once.expanded == one_by_one.expanded
    assert at_once.generated == one_by_one.generated


def test_weight_must_be_inside_the_open_interval() -> None:
    for w in (0.0, 1.0):
        with pytest.raises(ValueError):
            run(w)
