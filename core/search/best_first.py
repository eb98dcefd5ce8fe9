"""A generic best-first search: neighbours, edge cost, heuristic and checks are parameters.

The search evaluates f(n) = w * g(n) + (1 - w) * h(n) (the paper's equation (3)) and is lazy in
the paper's sense: nothing is known about the environment in advance. A vertex is checked when
it is first taken from the open list (``accept_vertex``), the transition that reached it right
after (``accept_edge``); what fails is forbidden (delta = infinity) and remembered, so it is
never checked twice. Better paths to a vertex already in the open list are re-inserted and the
stale entries skipped (lazy re-insertion).

Tie-break, for determinism: entries are ``(f, h, counter, ...)``; among equal f the vertex
nearer the goal by the heuristic comes first, then the one generated first. The neighbour order
is the caller's, so the same inputs give the same search, step for step.
"""

from __future__ import annotations

import enum
import heapq
import itertools
import math
import time
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

__all__ = ["Queue", "SearchBudget", "SearchOutcome", "SearchStatus", "best_first"]

V = TypeVar("V", bound=Hashable)


class SearchStatus(enum.Enum):
    FOUND = "found"
    EXHAUSTED = "exhausted"  # the open list ran empty: no path on this graph
    MAX_EXPANSIONS = "max_expansions"
    TIMEOUT = "timeout"


@dataclass(frozen=True, kw_only=True)
class SearchBudget:
    max_expansions: int = 100_000
    timeout_s: float = 10.0


@dataclass(kw_only=True)
class SearchOutcome(Generic[V]):
    status: SearchStatus
    path: list[V] = field(default_factory=list)  # start ... last vertex, when found
    cost: float = math.inf  # g of the last vertex (without any finishing move)
    finish: Any = None  # what ``finish`` returned at the last vertex
    expanded: int = 0  # P: vertices taken from the open list and expanded
    generated: int = 0
    forbidden_vertices: int = 0
    forbidden_edges: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class Queue(Generic[V]):
    """One open list of the search: its heuristic, and after how many expansions it joins.

    A heuristic that is expensive to build (a distance field, say) can wait until the cheap
    ones have had their chance: on joining, the queue receives every vertex open so far.
    ``estimate_many``, where given, gives the same values as ``heuristic`` for a list of
    vertices at once (one array operation instead of many calls): for the open vertices when
    the queue joins, and for the vertices each expansion generates.
    """

    heuristic: Callable[[V], float]
    start_after: int = 0
    estimate_many: Callable[[list[V]], list[float]] | None = None


def best_first(
    start: V,
    *,
    neighbours: Callable[[V], Iterable[tuple[V, float]]],
    heuristic: Callable[[V], float] | Sequence[Queue[V]],
    weight: float,
    is_goal: Callable[[V], bool],
    accept_vertex: Callable[[V], bool] = lambda v: True,
    accept_edge: Callable[[V, V], bool] = lambda u, v: True,
    finish: Callable[[V], Any] | None = None,
    budget: SearchBudget = SearchBudget(),
    known_vertices: dict[V, bool] | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> SearchOutcome[V]:
    """Best-first search from ``start``.

    Args:
        neighbours: ``v -> [(u, edge cost), ...]``, in a deterministic order.
        heuristic: estimate of the rest from ``v``, in the edge cost's unit; or several
            :class:`Queue` s, expanded in turn (round robin) and sharing g-values, parents and
            the closed set, so that each heuristic's progress helps the others (shared
            multi-heuristic best-first search).
        weight: w in (0, 1) of f = w g + (1 - w) h.
        is_goal: the search ends at the first expanded vertex for which this holds.
        accept_vertex: is ``v`` allowed (checked once per vertex, when first popped).
        accept_edge: is the transition ``u -> v`` allowed (checked once per pair).
        finish: called on each expanded vertex; a result other than None ends the search
            successfully at that vertex (e.g. a direct move to the goal that was verified).
        budget: at most ``max_expansions`` expansions and ``timeout_s`` seconds.
        known_vertices: vertex checks already made (True = allowed), e.g. by an earlier search
            in the same scene; updated in place, so forbidden states accumulate across calls.
    """
    if not 0.0 < weight < 1.0:
        raise ValueError("weight must lie in (0, 1)")
    queues = [Queue(heuristic)] if callable(heuristic) else list(heuristic)
    if not queues:
        raise ValueError("at least one heuristic is needed")
    t0 = clock()
    counter = itertools.count()
    # Per queue: a heap of (f, h, counter, vertex, parent, g).
    heaps: list[list[tuple[float, float, int, V, V | None, float]]] = [[] for _ in queues]
    active = [False] * len(queues)

    # (heuristic, batch estimate, heap) of the queues that have joined: every generated vertex
    # goes to each.
    joined: list[tuple[Callable[[V], float], Callable[[list[V]], list[float]] | None,
                       list[Any]]] = []

    def push(heap: list[Any], h: float, v: V, u: V | None, g: float) -> None:
        if h != math.inf:  # an infinite estimate marks a dead end for this queue
            heapq.heappush(heap, (weight * g + (1 - weight) * h, h, next(counter), v, u, g))

    def join(i: int) -> None:
        active[i] = True
        joined.append((queues[i].heuristic, queues[i].estimate_many, heaps[i]))

    best_g: dict[V, float] = {start: 0.0}
    parent: dict[V, V | None] = {}
    closed: set[V] = set()
    vertex_ok: dict[V, bool] = known_vertices if known_vertices is not None else {}
    forbidden_before = sum(1 for ok in vertex_ok.values() if not ok)
    bad_edges: set[tuple[V, V]] = set()
    outcome: SearchOutcome[V] = SearchOutcome(status=SearchStatus.EXHAUSTED)
    generated = 0
    open_entries: dict[V, tuple[V | None, float]] = {}  # for queues that join later
    for i, q in enumerate(queues):
        if q.start_after <= 0:
            join(i)
            push(heaps[i], q.heuristic(start), start, None, 0.0)
    open_entries[start] = (None, 0.0)

    def done(status: SearchStatus, v: V | None = None, g: float = math.inf,
             result: Any = None) -> SearchOutcome[V]:
        path: list[V] = []
        while v is not None:
            path.append(v)
            v = parent[v]
        outcome.status, outcome.path, outcome.cost = status, path[::-1], g
        outcome.finish = result
        outcome.generated = generated
        outcome.forbidden_vertices = (sum(1 for ok in vertex_ok.values() if not ok)
                                      - forbidden_before)
        outcome.forbidden_edges = len(bad_edges)
        outcome.seconds = clock() - t0
        return outcome

    turn = 0
    while True:
        for i, q in enumerate(queues):
            if not active[i] and outcome.expanded >= q.start_after:
                join(i)
                waiting = [(v, u, g) for v, (u, g) in open_entries.items()
                           if v not in closed and g <= best_g.get(v, math.inf)]
                vertices = [v for v, _, _ in waiting]
                estimates = (q.estimate_many(vertices) if q.estimate_many is not None
                             else [q.heuristic(v) for v in vertices])
                for (v, u, g), h in zip(waiting, estimates, strict=True):
                    push(heaps[i], h, v, u, g)
        live = [i for i in range(len(queues)) if active[i] and heaps[i]]
        if not live:
            return done(SearchStatus.EXHAUSTED)
        if outcome.expanded >= budget.max_expansions:
            return done(SearchStatus.MAX_EXPANSIONS)
        if clock() - t0 > budget.timeout_s:
            return done(SearchStatus.TIMEOUT)
        i = live[turn % len(live)]
        turn += 1
        _, _, _, v, u, g = heapq.heappop(heaps[i])
        if v in closed or g > best_g.get(v, math.inf):
            continue  # stale entry: a better path to v was found after this one was pushed
        ok = vertex_ok.get(v)
        if ok is None:
            ok = vertex_ok[v] = accept_vertex(v)
        if not ok:
            continue  # forbidden vertex: delta = infinity
        if u is not None and not accept_edge(u, v):
            bad_edges.add((u, v))
            best_g[v] = math.inf  # let another parent reach v
            continue
        closed.add(v)
        open_entries.pop(v, None)
        parent[v] = u
        outcome.expanded += 1
        if is_goal(v):
            return done(SearchStatus.FOUND, v, g)
        if finish is not None:
            result = finish(v)
            if result is not None:
                return done(SearchStatus.FOUND, v, g, result)
        fresh: list[V] = []
        fresh_g: list[float] = []
        for n, cost in neighbours(v):
            if n in closed or vertex_ok.get(n) is False or (v, n) in bad_edges:
                continue
            gn = g + cost
            if gn < best_g.get(n, math.inf):
                best_g[n] = gn
                generated += 1
                open_entries[n] = (v, gn)
                fresh.append(n)
                fresh_g.append(gn)
        if not fresh:
            continue
        # Each queue estimates the new vertices together (one array operation where it
        # can); within a heap the entries keep the generation order, so the search is the
        # same as with one push per vertex. push() inlined: this runs for every generated
        # vertex and every queue.
        for h_of, many, heap in joined:
            estimates = many(fresh) if many is not None else [h_of(n) for n in fresh]
            for n, gn, h in zip(fresh, fresh_g, estimates, strict=True):
                if h != math.inf:
                    heapq.heappush(heap, (weight * gn + (1 - weight) * h, h, next(counter), n,
                                          v, gn))
