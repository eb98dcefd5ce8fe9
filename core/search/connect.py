"""Searching from both ends when the lattice search stalls: two trees, one rooted at the start
and one at the goal set's free targets, grown towards seeded random configurations and towards
each other until they meet (the connect scheme of RRT-Connect, Kuffner and LaValle 2000).

The paper's best-first search fills the basin it is in before it leaves it; in eight joints
(the Fetch) or through a narrow opening (a goal inside a box) that basin is too large for the
budget, while a tree that grows towards random configurations crosses it. The planner runs
this only after a lattice attempt has spent its share without a plan
(:func:`core.search.planner.plan_path`), so the problems the lattice solves keep its plans.

Every edge is a straight joint-space motion certified by the collision world's cover at the
plan's motion resolution, and every node is free and a posture the drives hold against gravity
(:meth:`core.model.robot.Robot.holds_still`). The path found is shortened (each node joined
to the farthest later one that a free straight motion reaches) and cut into lattice steps, so
the smoothing sees the same node spacing as a lattice plan. The random draws come from the
plan's seed: the same problem gives the same path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld
from core.model.robot import Robot
from core.search._kernels import nearest_node
from core.search.lattice import split

__all__ = ["ConnectOutcome", "connect", "held_along", "shortcut"]


def held_along(robot: Robot, a: np.ndarray, b: np.ndarray, step: float,
               data: pin.Data | None = None) -> bool:
    """Does every posture of the straight motion from ``a`` to ``b``, ``step`` apart in every
    joint and ``b`` included, hold still against gravity (:meth:`Robot.holds_still`)? True at
    once on robots whose every posture does (:attr:`Robot.may_overload`)."""
    if not robot.may_overload:
        return True
    return all(robot.holds_still(x, data) for x in split(a, b, step))


@dataclass(frozen=True)
class ConnectOutcome:
    path: np.ndarray | None  # (K, dof) from the start to a root of the goal tree, or None
    root: int  # which goal root the path ends at (-1 when none)
    nodes: int  # tree nodes added, both trees


class _Tree:
    """Nodes ``(n, dof)`` with their parents, grown in place (capacity doubles)."""

    def __init__(self, roots: np.ndarray):
        self.x = np.array(roots, dtype=float)
        self.n = len(roots)
        self.parent = np.full(len(roots), -1, dtype=np.int64)
        self.root = np.arange(len(roots), dtype=np.int64)

    def nearest(self, q: np.ndarray, scale: np.ndarray) -> int:
        """The node nearest to ``q`` in the scaled norm (compiled: the same node as
        ``argmin`` over ``(((x - q) * scale) ** 2).sum(axis=1)``)."""
        return int(nearest_node(self.x, self.n, q, scale))

    def add(self, x: np.ndarray, parent: int) -> int:
        if self.n == len(self.x):
            self.x = np.vstack([self.x, np.empty_like(self.x)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
            self.root = np.concatenate([self.root, np.empty_like(self.root)])
        i = self.n
        self.x[i], self.parent[i], self.root[i] = x, parent, self.root[parent]
        self.n += 1
        return i

    def branch(self, i: int) -> np.ndarray:
        """The nodes from node ``i`` back to its root, ``i`` first."""
        rows = []
        while i >= 0:
            rows.append(self.x[i])
            i = int(self.parent[i])
        return np.array(rows)


def connect(world: CollisionWorld, start: np.ndarray, roots: np.ndarray, *,
            lower: np.ndarray, upper: np.ndarray, range_rad: float, resolution_m: float,
            rng: np.random.Generator, deadline: float,
            clock: Callable[[], float], max_nodes: int = 100_000,
            hold_step: float = 0.1) -> ConnectOutcome:
    """Grow a tree from ``start`` and one from ``roots`` ``(m, dof)`` (free configurations)
    until they meet, ``deadline`` passes or ``max_nodes`` are added.

    Each round draws a configuration within ``[lower, upper]``, extends one tree by one edge
    of at most ``range_rad`` (in the scaled joint norm, see below) towards it, then the other
    tree edge by edge towards the new node; the trees swap roles every round. Distances weigh
    each joint by its motion radius (the most any robot point moves per unit of it,
    :attr:`CollisionWorld.motion_radii`, scaled to 1 for the largest), so a joint that moves
    the arm far counts for more than a wrist joint. Along every edge the postures
    ``hold_step`` apart must hold still against gravity (:func:`held_along`).
    """
    scale = np.maximum(world.motion_radii, 1e-3)
    scale = scale / float(np.max(scale))
    trees = [_Tree(start[None, :]), _Tree(roots)]
    data = world.robot.model.createData()
    first = 1 + len(roots)

    def added() -> int:
        return trees[0].n + trees[1].n - first

    def edge_free(a: np.ndarray, b: np.ndarray) -> bool:
        return (world.is_free(b, validate=False)
                and held_along(world.robot, a, b, hold_step, data)
                and world.path_is_free(np.array([a, b]), resolution_m=resolution_m,
                                       ends_free=True))

    def toward(tree: _Tree, near: int, q: np.ndarray) -> tuple[np.ndarray, bool]:
        a = tree.x[near]
        gap = float(np.linalg.norm((q - a) * scale))
        if gap <= range_rad:
            return q, True
        return a + (q - a) * (range_rad / gap), False

    def extend(tree: _Tree, q: np.ndarray) -> int | None:
        near = tree.nearest(q, scale)
        b, _ = toward(tree, near, q)
        if not edge_free(tree.x[near], b):
            return None
        return tree.add(b, near)

    def reach(tree: _Tree, q: np.ndarray) -> tuple[int | None, bool]:
        """Extend ``tree`` edge by edge towards ``q``: (last node added, whether it is q)."""
        near, last = tree.nearest(q, scale), None
        while clock() < deadline and added() < max_nodes:
            b, arrived = toward(tree, near, q)
            if not edge_free(tree.x[near], b):
                return last, False
            near = last = tree.add(b, near)
            if arrived:
                return last, True
        return last, False

    a, b = 0, 1
    while clock() < deadline and added() < max_nodes:
        q = lower + (upper - lower) * rng.random(len(start))
        new = extend(trees[a], q)
        if new is not None:
            last, met = reach(trees[b], trees[a].x[new])
            if met and last is not None:
                ends = (new, last) if a == 0 else (last, new)
                forward = trees[0].branch(ends[0])[::-1]
                backward = trees[1].branch(ends[1])
                root = int(trees[1].root[ends[1]])
                # The meeting node is in both branches: keep it once.
                path = np.vstack([forward, backward[1:]])
                return ConnectOutcome(path=path, root=root, nodes=added())
        a, b = b, a
    return ConnectOutcome(path=None, root=-1, nodes=added())


def shortcut(world: CollisionWorld, path: np.ndarray, *, resolution_m: float,
             rng: np.random.Generator, tries: int, deadline: float,
             clock: Callable[[], float], hold_step: float = 0.1) -> np.ndarray:
    """The path made shorter, its ends kept: each node joined straight to the farthest later
    node that a certified free motion reaches (from the far end down, so a clear path becomes
    one segment), then ``tries`` seeded draws of two points along the path, joined straight
    where that motion is free (the points between them dropped). Stops, keeping what it has,
    when ``deadline`` passes. A straight motion replaces nodes only where its postures hold
    still against gravity too (:func:`held_along`, ``hold_step`` apart)."""
    data = world.robot.model.createData()

    def free(a: np.ndarray, b: np.ndarray) -> bool:
        return (clock() < deadline and held_along(world.robot, a, b, hold_step, data)
                and world.path_is_free(np.array([a, b]), resolution_m=resolution_m,
                                       ends_free=True))

    kept = [path[0]]
    i, last = 0, len(path) - 1
    while i < last:
        j = last
        while j > i + 1 and not free(path[i], path[j]):
            j -= 1
        kept.append(path[j])
        i = j
    out = np.array(kept)
    for _ in range(tries):
        if len(out) < 3 or clock() >= deadline:
            break
        # Two points by arc length; both lie on free segments, so they are free.
        seg = np.linalg.norm(np.diff(out, axis=0), axis=1)
        total = np.concatenate([[0.0], np.cumsum(seg)])
        s, t = np.sort(rng.random(2)) * total[-1]
        a, b = (int(np.searchsorted(total, u, side="right")) - 1 for u in (s, t))
        a, b = min(a, len(seg) - 1), min(b, len(seg) - 1)
        if a == b:
            continue
        pa = out[a] + (out[a + 1] - out[a]) * ((s - total[a]) / max(seg[a], 1e-12))
        pb = out[b] + (out[b + 1] - out[b]) * ((t - total[b]) / max(seg[b], 1e-12))
        if free(pa, pb):
            out = np.vstack([out[: a + 1], pa, pb, out[b + 1:]])
    return out
