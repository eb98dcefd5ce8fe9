"""The planner's search on the lattice with its open lists compiled (Numba).

:func:`core.search.best_first` is the search in general form: neighbours, costs and estimates
are Python callables, and each expansion pays a few hundred Python operations to estimate and
push its new vertices into every open list (13 with the planner's default estimates). Here the
same search runs with the bookkeeping compiled, for the case the planner uses most: the lattice
(+-1 step per joint and the long moves), the paper's energy (1) or time (2) cost, open lists
that aim at the goal targets (the cost to target i) or follow the obstacle-aware distance
field, and a robot that is a chain (compiled forward kinematics). What needs the collision
world, the goal targets or the plan's end stays in Python: checking a vertex or a transition,
making targets, the goal test and the finishing move.

It is the same search step for step: the same order of expansions (round robin over the open
lists that have entries), the same tie-break ``(f, h, generation order)``, the same lazy checks
and re-insertions, and the same estimates to the last bit (the costs come from the compiled
:func:`core.search._kernels.energy_costs` / :func:`core.search._kernels.time_costs`, which
:mod:`core.search.costs` uses too), so the same plan. Tests run both on a small lattice and on
MotionBenchMaker problems and compare their plans, expansion and forbidden counts and collision
checks.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import types
from numba.typed import Dict

from core._jit import compiled
from core.model._kernels import chain_hands, fk_placements, fk_workspace
from core.search._kernels import energy_costs, field_values, hand_distance, time_costs
from core.search.best_first import SearchBudget, SearchOutcome, SearchStatus
from core.search.lattice import Lattice, Vertex

__all__ = ["FieldArrays", "OpenList", "fits", "lattice_best_first", "warm_up"]

ENERGY, TIME = 0, 1  # cost kinds
TARGET, FIELD = 0, 1  # open-list kinds

# Vertex flags.
_CLOSED, _CHECKED, _FORBIDDEN, _OPEN = 1, 2, 4, 8
_POPPED = 3  # what _next returns with an entry


# ---------------------------------------------------------------------------- compiled heaps
# One binary heap per open list, as parallel arrays (row q): f, h, generation counter, vertex,
# parent, g. Entries compare by (f, h, counter); the counter is unique, so the order is total
# and the pops are those of Python's heapq on the same tuples.

@compiled
def _before(hf: np.ndarray, hh: np.ndarray, hc: np.ndarray, q: int, a: int, b: int) -> bool:
    if hf[q, a] != hf[q, b]:
        return hf[q, a] < hf[q, b]
    if hh[q, a] != hh[q, b]:
        return hh[q, a] < hh[q, b]
    return hc[q, a] < hc[q, b]


@compiled
def _swap(hf, hh, hc, hv, hu, hg, q, a, b):
    hf[q, a], hf[q, b] = hf[q, b], hf[q, a]
    hh[q, a], hh[q, b] = hh[q, b], hh[q, a]
    hc[q, a], hc[q, b] = hc[q, b], hc[q, a]
    hv[q, a], hv[q, b] = hv[q, b], hv[q, a]
    hu[q, a], hu[q, b] = hu[q, b], hu[q, a]
    hg[q, a], hg[q, b] = hg[q, b], hg[q, a]


@compiled
def _push(hf, hh, hc, hv, hu, hg, hsize, q, f, h, c, v, u, g):
    i = hsize[q]
    hsize[q] = i + 1
    hf[q, i], hh[q, i], hc[q, i], hv[q, i], hu[q, i], hg[q, i] = f, h, c, v, u, g
    while i > 0:
        p = (i - 1) // 2
        if not _before(hf, hh, hc, q, i, p):
            break
        _swap(hf, hh, hc, hv, hu, hg, q, i, p)
        i = p


@compiled
def _pop(hf, hh, hc, hv, hu, hg, hsize, q):
    """Removes the first entry of heap q; returns (vertex, parent, g)."""
    v, u, g = hv[q, 0], hu[q, 0], hg[q, 0]
    n = hsize[q] - 1
    hsize[q] = n
    if n > 0:
        _swap(hf, hh, hc, hv, hu, hg, q, 0, n)
        i = 0
        while True:
            a, b, m = 2 * i + 1, 2 * i + 2, i
            if a < n and _before(hf, hh, hc, q, a, m):
                m = a
            if b < n and _before(hf, hh, hc, q, b, m):
                m = b
            if m == i:
                break
            _swap(hf, hh, hc, hv, hu, hg, q, i, m)
            i = m
    return v, u, g


# ------------------------------------------------------------------------ compiled estimates
@compiled
def _push_estimated(queues, ids, parents_of, g_of, kinds, target_of, weight, coords, origin,
                    step, targets, cost_kind, cost_weights, scale, cells, f_origin, voxel,
                    goal, penalty, parents, rotation, translation, axes, column,
                    frame_parent, frame_offset, sliding, hf, hh, hc, hv, hu, hg, hsize,
                    counters):
    """Pushes vertices ``ids`` (with their parents and g) into each open list of
    ``queues``, in that order, with its estimates: the cost to its goal target (infinite, so
    not pushed, while the target is not made), or ``scale`` times the obstacle-aware
    distance of the hand."""
    n, dof = ids.shape[0], coords.shape[1]
    X = np.empty((n, dof))
    for i in range(n):
        for k in range(dof):
            X[i, k] = origin[k] + step * coords[ids[i], k]
    field_h = np.empty(0)
    D = np.empty((n, dof))
    for q in queues:
        if kinds[q] == FIELD:
            if field_h.shape[0] == 0 and n > 0:
                hands = chain_hands(X, parents, rotation, translation, axes, column,
                                    frame_parent, frame_offset, sliding)
                field_h = scale * field_values(hands, cells, f_origin, voxel, goal, penalty)
            h = field_h
        elif target_of[q] >= targets.shape[0]:
            continue
        else:
            t = target_of[q]
            for i in range(n):
                for k in range(dof):
                    D[i, k] = targets[t, k] - X[i, k]
            h = (energy_costs(D, cost_weights) if cost_kind == ENERGY
                 else time_costs(D, cost_weights))
        for j in range(n):
            if h[j] != math.inf:
                c = counters[1]
                counters[1] += 1
                _push(hf, hh, hc, hv, hu, hg, hsize, q, weight * g_of[j] + (1 - weight) * h[j],
                      h[j], c, ids[j], parents_of[j], g_of[j])


# ----------------------------------------------------------------------- compiled search steps
# Counters: 0 vertices, 1 generation counter, 2 round-robin turn, 3 generated, 4 expanded.

@compiled
def _new_tables(root):
    """Vertex key -> number, with the start's key ``root`` as vertex 0, and the failed
    transitions ((u << 32) + v); made compiled, which is some fifty times quicker than from
    Python."""
    index = Dict.empty(types.int64, types.int64)
    index[root] = 0
    return index, Dict.empty(types.int64, types.int8)


@compiled
def _forbid_edge(bad_edges, key):
    """Records a failed transition. Compiled (and cached) like the rest: the typed table's
    own insert from Python is compiled afresh in every process, a sixth of a second."""
    bad_edges[key] = np.int8(1)


@compiled
def _next(flags, best_g, hf, hh, hc, hv, hu, hg, hsize, active, counters, max_expansions,
          timed_out, coords, origin, step, goal, parents, rotation, translation, axes, column,
          frame_parent, frame_offset, sliding):
    """Pops open lists in turn until an entry that is neither stale nor forbidden; returns
    (status, vertex, parent, g, distance of its hand from ``goal``). Status: 0 every open
    list is empty, 1 the expansions are used up, 2 the time is (as measured before the
    call), 3 popped; the first three are looked at in that order before the first pop, as in
    the general search."""
    nq = hsize.shape[0]
    live = np.empty(nq, dtype=np.int64)
    first = True
    while True:
        n_live = 0
        for q in range(nq):
            if active[q] and hsize[q] > 0:
                live[n_live] = q
                n_live += 1
        if n_live == 0:
            return 0, -1, -1, 0.0, 0.0
        if first:
            if counters[4] >= max_expansions:
                return 1, -1, -1, 0.0, 0.0
            if timed_out:
                return 2, -1, -1, 0.0, 0.0
            first = False
        q = live[counters[2] % n_live]
        counters[2] += 1
        v, u, g = _pop(hf, hh, hc, hv, hu, hg, hsize, q)
        if flags[v] & _CLOSED or g > best_g[v]:
            continue  # stale: a better path to v was found after this entry was pushed
        if flags[v] & _FORBIDDEN:
            continue
        dof = coords.shape[1]
        x = np.empty(dof)
        for k in range(dof):
            x[k] = origin[k] + step * coords[v, k]
        R, o, _ = fk_workspace(parents.shape[0], dof)
        hx, hy, hz = fk_placements(x, parents, rotation, translation, axes, column, frame_parent,
                                 frame_offset, sliding, R, o)
        return _POPPED, v, u, g, hand_distance(hx, hy, hz, goal)


@compiled
def _generate(v, g, index, coords, flags, best_g, open_parent, open_g, bad_edges, move_joint,
              move_steps, move_cost, index_lo, index_hi, strides, counters):
    """Generates the neighbours of the expanded v that improve on what was known (within
    the limits, not closed, forbidden or refused from v): their numbers and g values, in
    move order. New vertices are numbered as they come."""
    dof = coords.shape[1]
    fresh = np.empty(move_joint.shape[0], dtype=np.int64)
    fresh_g = np.empty(move_joint.shape[0])
    n_fresh = 0
    base = np.int64(0)
    for k in range(dof):
        base += (coords[v, k] - index_lo[k]) * strides[k]
    for m in range(move_joint.shape[0]):
        k = move_joint[m]
        i = coords[v, k] + move_steps[m]
        if i < index_lo[k] or i > index_hi[k]:
            continue
        key = base + move_steps[m] * strides[k]
        n = index[key] if key in index else np.int64(-1)
        gn = g + move_cost[m]
        if n >= 0:
            if flags[n] & (_CLOSED | _FORBIDDEN) or ((v << 32) + n) in bad_edges:
                continue
            if not gn < best_g[n]:
                continue
        else:
            n = counters[0]
            counters[0] += 1
            index[key] = n
            for j in range(dof):
                coords[n, j] = coords[v, j]
            coords[n, k] = i
            flags[n] = 0
        best_g[n] = gn
        open_g[n] = gn
        open_parent[n] = v
        flags[n] |= _OPEN
        counters[3] += 1
        fresh[n_fresh] = n
        fresh_g[n_fresh] = gn
        n_fresh += 1
    return fresh[:n_fresh], fresh_g[:n_fresh]


@dataclass(frozen=True)
class OpenList:
    """One open list: aims at goal target ``target`` (``kind`` TARGET) or follows the
    obstacle-aware field (FIELD), joining after ``start_after`` expansions."""

    kind: int
    target: int = 0
    start_after: int = 0


@dataclass(frozen=True)
class FieldArrays:
    """What the compiled estimate reads of an obstacle-aware distance: its cells, origin,
    voxel, goal and off-grid penalty, and the scale that turns metres into the cost's unit."""

    cells: np.ndarray
    origin: np.ndarray
    voxel: float
    goal: np.ndarray
    penalty: float
    scale: float


_NO_FIELD = FieldArrays(np.zeros((1, 1, 1, 8)), np.zeros(3), 1.0, np.zeros(3), 0.0, 1.0)


#: The room the search's vertex tables and heaps start with (entries).
_VERTEX_ROOM, _HEAP_ROOM = 1024, 1024


def fits(lattice: Lattice) -> bool:
    """Can the compiled search number this lattice's vertices (int64 keys)?"""
    return lattice.size < 2**62


def lattice_best_first(
    lattice: Lattice,
    *,
    move_cost: Sequence[float],
    cost_kind: int,
    cost_weights: np.ndarray,
    lists: Sequence[OpenList],
    weight: float,
    targets: Callable[[int], np.ndarray],
    field: Callable[[], FieldArrays],
    chain_arrays: tuple[Any, ...],
    goal: np.ndarray,
    is_goal: Callable[[Vertex, float], bool],
    accept_vertex: Callable[[Vertex, Vertex | None], bool],
    accept_edge: Callable[[Vertex, Vertex], bool],
    finish: Callable[[Vertex, float], Any],
    budget: SearchBudget,
    clock: Callable[[], float] = time.perf_counter,
) -> SearchOutcome[Vertex]:
    """:func:`core.search.best_first` from the lattice's origin with the open lists
    ``lists``, compiled (the lattice must :func:`fit`).

    Args:
        move_cost: the cost of each of ``lattice.moves()``, in that order.
        cost_kind, cost_weights: ENERGY with the forces F_k, or TIME with the speeds V_k.
        targets: ``targets(n)`` makes goal targets until there are ``n`` (as far as it can;
            0: none) and returns them all ``(m, dof)``. A target list asks for its target
            whenever it estimates and the target is missing, as in the planner's estimates.
        field: builds (once) the obstacle-aware distance; asked when a FIELD list joins.
        chain_arrays: the robot's :attr:`core.model.kinematics.Chain.arrays`.
        goal: a point ``(3,)``: ``is_goal`` and ``finish`` get each expanded vertex with its
            hand's distance from it (:func:`core.search._kernels.hand_distance`, computed as the
            vertex is popped: in Python its forward kinematics cost more than the pop).
        accept_vertex: as for best_first, with the expanded vertex it is first reached
            from (one joint apart; None for the origin) as its second argument.
        accept_edge, budget, clock: as for best_first.
    """
    if not 0.0 < weight < 1.0:
        raise ValueError("weight must lie in (0, 1)")
    t0 = clock()
    dof, moves = lattice.dof, lattice.moves()
    move_joint = np.array([k for k, _ in moves], dtype=np.int64)
    move_steps = np.array([s for _, s in moves], dtype=np.int64)
    move_costs = np.asarray(move_cost, dtype=float)
    cost_weights = np.array(cost_weights, dtype=float)  # writable: one compiled signature
    index_lo = np.array(lattice.index_lo, dtype=np.int64)
    index_hi = np.array(lattice.index_hi, dtype=np.int64)
    nq, n_moves = len(lists), len(moves)
    origin, step = np.asarray(lattice.origin, dtype=float), float(lattice.step_rad)
    goal_point = np.array(goal, dtype=float).reshape(3)  # writable: one compiled signature

    # Per vertex (numbered as first generated; the start is 0): lattice index, flags, best
    # g, and the open entry (parent and g of the last improvement; kept when a transition to
    # it fails, as the general search keeps it); the parent it was closed with.
    # Room grows by doubling. It starts with room for about a hundred expansions, which most
    # searches need no more than (growing it costs more than the untouched room).
    coords = np.zeros((_VERTEX_ROOM, dof), dtype=np.int64)
    flags = np.zeros(_VERTEX_ROOM, dtype=np.int8)
    best_g = np.full(_VERTEX_ROOM, math.inf)
    open_parent = np.full(_VERTEX_ROOM, -1, dtype=np.int64)
    open_g = np.full(_VERTEX_ROOM, math.inf)
    parent = np.full(_VERTEX_ROOM, -1, dtype=np.int64)
    hf, hh, hg = (np.zeros((nq, _HEAP_ROOM)) for _ in range(3))
    hc, hv, hu = (np.zeros((nq, _HEAP_ROOM), dtype=np.int64) for _ in range(3))
    hsize = np.zeros(nq, dtype=np.int64)
    active = np.zeros(nq, dtype=np.bool_)
    counters = np.zeros(5, dtype=np.int64)
    joined = np.zeros(0, dtype=np.int64)  # the lists that have joined, in that order
    spans = index_hi - index_lo + 1
    strides = np.append(np.cumprod(spans[::-1])[::-1][1:], 1)
    index, bad_edges = _new_tables(int(np.dot(-index_lo, strides)))
    counters[0] = 1
    best_g[0] = open_g[0] = 0.0
    flags[0] = _OPEN
    target_array = np.zeros((0, dof))
    field_arrays = _NO_FIELD

    def grow_vertices(need: int) -> None:
        nonlocal coords, flags, best_g, open_parent, open_g, parent
        size = len(flags)
        if need > size:
            extra = max(size, need - size)
            coords = np.vstack([coords, np.zeros((extra, dof), dtype=np.int64)])
            flags = np.concatenate([flags, np.zeros(extra, dtype=np.int8)])
            best_g, open_g = (np.concatenate([a, np.full(extra, math.inf)])
                              for a in (best_g, open_g))
            open_parent, parent = (np.concatenate([a, np.full(extra, -1, dtype=np.int64)])
                                   for a in (open_parent, parent))

    def grow_heaps(need: int) -> None:
        nonlocal hf, hh, hc, hv, hu, hg
        size = hf.shape[1]
        if need > size:
            extra = max(size, need - size)
            hf, hh, hg = (np.hstack([a, np.zeros((nq, extra))]) for a in (hf, hh, hg))
            hc, hv, hu = (np.hstack([a, np.zeros((nq, extra), dtype=np.int64)])
                          for a in (hc, hv, hu))

    kinds = np.array([lst.kind for lst in lists], dtype=np.int64)
    target_of = np.array([lst.target for lst in lists], dtype=np.int64)

    # What each list aims at, as plain ints for the Python side (TARGET lists: the target's
    # number; FIELD lists: -1).
    aims = [lst.target if lst.kind == TARGET else -1 for lst in lists]

    def push(queues: np.ndarray, ids: np.ndarray, parents_of: np.ndarray,
             g_of: np.ndarray) -> None:
        nonlocal target_array
        # A target list asks for its target whenever it is missing, in the lists' order, as
        # in the general search; a target may also have moved since the last expansion.
        for q in queues.tolist():
            if aims[q] >= len(target_array):
                target_array = targets(aims[q] + 1)
        target_array = targets(0)
        grow_heaps(int(hsize.max()) + len(ids))
        fa = field_arrays
        _push_estimated(queues, ids, parents_of, g_of, kinds,
                        target_of, weight, coords, origin, step, target_array, cost_kind,
                        cost_weights, fa.scale, fa.cells, fa.origin, fa.voxel, fa.goal,
                        fa.penalty, *chain_arrays, hf, hh, hc, hv, hu, hg, hsize, counters)

    def join(q: int) -> None:
        """The list joins with every open vertex (in the order they were first opened)."""
        nonlocal field_arrays, joined
        active[q] = True
        joined = np.append(joined, q)
        if lists[q].kind == FIELD and field_arrays is _NO_FIELD:
            field_arrays = field()
        n = int(counters[0])
        ids = np.flatnonzero(flags[:n] & _OPEN).astype(np.int64)
        push(np.array([q], dtype=np.int64), ids, open_parent[ids], open_g[ids])

    def vertex(i: int) -> Vertex:
        return tuple(coords[i].tolist())

    outcome: SearchOutcome[Vertex] = SearchOutcome(status=SearchStatus.EXHAUSTED)

    def done(status: SearchStatus, v: int = -1, g: float = math.inf,
             result: Any = None) -> SearchOutcome[Vertex]:
        path: list[Vertex] = []
        while v >= 0:
            path.append(vertex(v))
            v = int(parent[v])
        n = int(counters[0])
        outcome.status, outcome.path, outcome.cost = status, path[::-1], g
        outcome.finish = result
        outcome.expanded, outcome.generated = int(counters[4]), int(counters[3])
        outcome.forbidden_vertices = int(np.count_nonzero(flags[:n] & _FORBIDDEN))
        outcome.forbidden_edges = len(bad_edges)
        outcome.seconds = clock() - t0
        return outcome

    for q, lst in enumerate(lists):
        if lst.start_after <= 0:
            join(q)
    # The lists still to join, by when (in the lists' order among those due together).
    waiting = sorted((lst.start_after, q) for q, lst in enumerate(lists) if lst.start_after > 0)

    while True:
        expanded = int(counters[4])
        while waiting and expanded >= waiting[0][0]:
            join(waiting.pop(0)[1])
        status, v, u, g, d = _next(flags, best_g, hf, hh, hc, hv, hu, hg, hsize, active,
                                   counters, budget.max_expansions,
                                   clock() - t0 > budget.timeout_s, coords, origin, step,
                                   goal_point, *chain_arrays)
        if status != _POPPED:
            return done((SearchStatus.EXHAUSTED, SearchStatus.MAX_EXPANSIONS,
                         SearchStatus.TIMEOUT)[status])
        vt = vertex(v)
        if not flags[v] & _CHECKED:
            flags[v] |= _CHECKED
            if not accept_vertex(vt, vertex(u) if u >= 0 else None):
                flags[v] |= _FORBIDDEN
                continue
        if u >= 0 and not accept_edge(vertex(u), vt):
            _forbid_edge(bad_edges, (u << 32) + v)
            best_g[v] = math.inf  # let another parent reach v
            continue
        flags[v] = (flags[v] | _CLOSED) & ~_OPEN
        parent[v] = u
        counters[4] += 1
        if is_goal(vt, d):
            return done(SearchStatus.FOUND, v, g)
        result = finish(vt, d)
        if result is not None:
            return done(SearchStatus.FOUND, v, g, result)
        grow_vertices(int(counters[0]) + n_moves)
        fresh, fresh_g = _generate(v, g, index, coords, flags, best_g, open_parent, open_g,
                                   bad_edges, move_joint, move_steps, move_costs, index_lo,
                                   index_hi, strides, counters)
        if len(fresh):
            push(joined, fresh, np.full(len(fresh), v, dtype=np.int64), fresh_g)


def warm_up(chain_arrays: tuple[Any, ...]) -> None:
    """Compile (or load) the search's kernels: a few expansions on a one-joint lattice with
    both kinds of open list, both costs, a forbidden vertex and a refused move
    (``chain_arrays``: any one-joint chain)."""
    lattice = Lattice(origin=np.zeros(1), step_rad=0.5, lower=np.array([-1.0]),
                      upper=np.array([1.0]))
    field = FieldArrays(np.zeros((2, 2, 2, 8)), np.zeros(3), 0.1, np.zeros(3), 1.0, 1.0)
    for kind in (ENERGY, TIME):
        lattice_best_first(
            lattice, move_cost=[1.0, 1.0], cost_kind=kind, cost_weights=np.ones(1),
            lists=[OpenList(TARGET, 0, 0), OpenList(FIELD, 0, 1)], weight=0.5,
            targets=lambda n: np.array([[1.0]]), field=lambda: field,
            chain_arrays=chain_arrays, goal=np.zeros(3), is_goal=lambda v, d: False,
            accept_vertex=lambda v, _: v != (2,), accept_edge=lambda u, v: v != (-1,),
            finish=lambda v, d: None, budget=SearchBudget(max_expansions=10))
