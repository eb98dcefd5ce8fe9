"""Searching from both ends when the lattice search stalls: two trees, one rooted at the start
and one at the goal set's free targets, grown towards seeded random configurations and towards
each other until they meet (the connect scheme of RRT-Connect, Kuffner and LaValle 2000).

The paper's best-first search fills the basin it is in before it leaves it; in eight joints
(the Fetch) or through a narrow opening (a goal inside a box) that basin is too large for the
budget, while a tree that grows towards random configurations crosses it. The planner runs
this only after a lattice attempt has spent its share without a plan
(:func:`core.search.planner.plan_path`), so the problems the lattice solves keep its plans.

Every edge of the path given is a straight joint-space motion certified by the collision
world's cover at the plan's motion resolution, and every node is free and a posture the drives
hold against gravity (:meth:`core.model.robot.Robot.holds_still`). The trees grow on a cheaper
screen of their edges and certify only those of the path they meet on (see :func:`connect`).
The path found is shortened (each node joined to the farthest later one that a free straight
motion reaches) and cut into lattice steps, so the smoothing sees the same node spacing as a
lattice plan. The random draws come from the plan's seed: the same problem gives the same
path.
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


#: Spacing (m of robot-point motion, by the per-joint measure) of the plain checks that screen
#: a tree edge before it joins its tree (:meth:`CollisionWorld.segment_screen`); only the
#: edges of a path the trees meet on are certified, at the plan's motion resolution. About a
#: link's width: an edge the screen passes seldom fails its certificate (the first 10
#: problems of the Fetch's five classes the trees plan: 44 of 50 tables the same as where
#: every edge was certified as it was made).
SCREEN_M = 0.16

#: A seeded shortcut try is checked only where joining its two points straight would shorten
#: the path by at least this share of its length (joint-space norm); the others are skipped
#: unchecked. Late tries are mostly such corner cuts, each a whole certified motion check (on a
#: UR5 among pillars 9 ms apiece). The shortcuts of 57 tree paths (the Panda, UR5, UR10, xArm7
#: on generated scenes, the Fetch on five of its classes), replayed each way: 0.34-0.84 of the
#: time (UR5 to Fetch), the paths 0.1-0.3% longer (1.2% at most); 1% skipped more and
#: lengthened them by 0.6-1.1%.
SHORTCUT_GAIN = 0.003


class _Tree:
    """Nodes ``(n, dof)`` with their parents, grown in place (capacity doubles); per node,
    whether the edge from its parent is certified (roots: True)."""

    def __init__(self, roots: np.ndarray):
        self.x = np.array(roots, dtype=float)
        self.n = len(roots)
        self.parent = np.full(len(roots), -1, dtype=np.int64)
        self.root = np.arange(len(roots), dtype=np.int64)
        self.certified = np.ones(len(roots), dtype=bool)

    def nearest(self, q: np.ndarray, scale: np.ndarray) -> int:
        """The node nearest to ``q`` in the scaled norm (compiled: the same node as
        ``argmin`` over ``(((x - q) * scale) ** 2).sum(axis=1)``)."""
        return int(nearest_node(self.x, self.n, q, scale))

    def add(self, x: np.ndarray, parent: int) -> int:
        if self.n == len(self.x):
            self.x = np.vstack([self.x, np.empty_like(self.x)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
            self.root = np.concatenate([self.root, np.empty_like(self.root)])
            self.certified = np.concatenate([self.certified, np.empty_like(self.certified)])
        i = self.n
        self.x[i], self.parent[i], self.root[i] = x, parent, self.root[parent]
        self.certified[i] = False
        self.n += 1
        return i

    def chain(self, i: int) -> list[int]:
        """The nodes from node ``i`` back to its root, ``i`` first."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.parent[i])
        return out

    def prune(self, i: int) -> None:
        """Drop node ``i`` and every node below it (a parent comes before its children)."""
        n = self.n
        dead = np.zeros(n, dtype=bool)
        dead[i] = True
        parent = self.parent[:n]
        for k in range(i + 1, n):
            if parent[k] >= 0 and dead[parent[k]]:
                dead[k] = True
        keep = ~dead
        index = np.cumsum(keep) - 1
        m = int(keep.sum())
        kept_parent = parent[keep]
        self.x[:m] = self.x[:n][keep]
        self.parent[:m] = np.where(kept_parent >= 0, index[kept_parent], -1)
        self.root[:m] = self.root[:n][keep]
        self.certified[:m] = self.certified[:n][keep]
        self.n = m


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

    An edge joins its tree once its end is free and its motion passes the screen
    (:meth:`CollisionWorld.segment_screen`, :data:`SCREEN_M`); most edges never lie on the
    path found, and certifying each as it is made was most of the trees' cost. Where the
    trees meet, every edge of the path is certified at ``resolution_m``; one that fails is
    cut from its tree with everything grown beyond it, and the trees grow on.
    """
    scale = np.maximum(world.motion_radii, 1e-3)
    scale = scale / float(np.max(scale))
    trees = [_Tree(start[None, :]), _Tree(roots)]
    data = world.robot.model.createData()
    grown = 0

    def edge_screened(a: np.ndarray, b: np.ndarray) -> bool:
        return (world.is_free(b, validate=False)
                and held_along(world.robot, a, b, hold_step, data)
                and world.segment_screen(a, b, SCREEN_M))

    def toward(tree: _Tree, near: int, q: np.ndarray) -> tuple[np.ndarray, bool]:
        a = tree.x[near]
        gap = float(np.linalg.norm((q - a) * scale))
        if gap <= range_rad:
            return q, True
        return a + (q - a) * (range_rad / gap), False

    def add(tree: _Tree, b: np.ndarray, near: int) -> int:
        nonlocal grown
        grown += 1
        return tree.add(b, near)

    def extend(tree: _Tree, q: np.ndarray) -> int | None:
        near = tree.nearest(q, scale)
        b, _ = toward(tree, near, q)
        if not edge_screened(tree.x[near], b):
            return None
        return add(tree, b, near)

    def reach(tree: _Tree, q: np.ndarray) -> tuple[int | None, bool]:
        """Extend ``tree`` edge by edge towards ``q``: (last node added, whether it is q)."""
        near, last = tree.nearest(q, scale), None
        while clock() < deadline and grown < max_nodes:
            b, arrived = toward(tree, near, q)
            if not edge_screened(tree.x[near], b):
                return last, False
            near = last = add(tree, b, near)
            if arrived:
                return last, True
        return last, False

    def certify(tree: _Tree, nodes: list[int]) -> bool:
        """Certify the edges into ``nodes`` (a branch, leaf first) from the root down; cut
        the first that fails (and what lies beyond it) from the tree."""
        for i in reversed(nodes):
            if tree.certified[i]:
                continue
            if clock() >= deadline:
                return False
            if not world.path_is_free(np.array([tree.x[int(tree.parent[i])], tree.x[i]]),
                                      resolution_m=resolution_m, ends_free=True):
                tree.prune(i)
                return False
            tree.certified[i] = True
        return True

    a, b = 0, 1
    while clock() < deadline and grown < max_nodes:
        q = lower + (upper - lower) * rng.random(len(start))
        new = extend(trees[a], q)
        if new is not None:
            last, met = reach(trees[b], trees[a].x[new])
            if met and last is not None:
                ends = (new, last) if a == 0 else (last, new)
                forward, backward = trees[0].chain(ends[0]), trees[1].chain(ends[1])
                if certify(trees[0], forward) and certify(trees[1], backward):
                    root = int(trees[1].root[ends[1]])
                    # The meeting node is in both branches: keep it once.
                    path = np.vstack([trees[0].x[forward[::-1]], trees[1].x[backward[1:]]])
                    return ConnectOutcome(path=path, root=root, nodes=grown)
        a, b = b, a
    return ConnectOutcome(path=None, root=-1, nodes=grown)


def shortcut(world: CollisionWorld, path: np.ndarray, *, resolution_m: float,
             rng: np.random.Generator, tries: int, deadline: float,
             clock: Callable[[], float], hold_step: float = 0.1) -> np.ndarray:
    """The path made shorter, its ends kept: each node joined straight to the farthest later
    node that a certified free motion reaches (from the far end down, so a clear path becomes
    one segment), then ``tries`` seeded draws of two points along the path, joined straight
    where that motion is free (the points between them dropped; a draw whose join would
    shorten the path by less than :data:`SHORTCUT_GAIN` of its length is not checked). Stops,
    keeping what it has,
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
        if (t - s) - float(np.linalg.norm(pb - pa)) < SHORTCUT_GAIN * total[-1]:
            continue  # a corner cut too small to pay for its check
        if free(pa, pb):
            out = np.vstack([out[: a + 1], pa, pb, out[b + 1:]])
    return out
