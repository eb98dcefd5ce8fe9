"""Independent checks of a timed joint table: dense collision checks and limit ratios."""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from core.collision import CollisionWorld
from core.motion.smoothing import LIMIT_TOLERANCE
from core.motion.timing import table_jerk

__all__ = ["Verification", "position_figures", "table_clearance", "verify"]


@dataclass(frozen=True)
class Verification:
    """``collision_free``: the motion through the table's rows passed the dense check.
    ``samples_checked``: configurations checked. ``min_clearance_m``: smallest distance to an
    obstacle over the table's samples (inf without obstacles). ``worst_*``: largest ratio of
    |qd|, |qdd|, |tau| and, where a jerk limit is given, the jerk (the change of qdd from one
    row to the next over their time step) to its limit, per joint ``(dof,)``; each must be
    <= 1. ``collision_at_s``: the time of a colliding configuration the check met (not
    necessarily the earliest).

    Positions (where limits are given): ``worst_position`` per joint, how far the table went
    from the middle of the joint's range towards a limit, as a fraction of the way there
    (<= 1 when the limit is held; 0 for a joint without limits); ``min_position_margin_rad``,
    the smallest distance of any row to a finite limit (inf where there is none);
    ``position_ok``, every row inside the bounds the motion had to keep (the limits less the
    requested margin)."""

    collision_free: bool
    samples_checked: int
    resolution_m: float
    min_clearance_m: float
    worst_velocity: np.ndarray
    worst_acceleration: np.ndarray
    worst_torque: np.ndarray
    worst_jerk: np.ndarray | None = None
    collision_at_s: float | None = None
    worst_position: np.ndarray | None = None
    min_position_margin_rad: float = math.inf
    position_ok: bool = True

    @property
    def limits_ok(self) -> bool:
        ratios = [self.worst_velocity, self.worst_acceleration, self.worst_torque]
        if self.worst_jerk is not None:
            ratios.append(self.worst_jerk)
        if self.worst_position is not None:
            ratios.append(self.worst_position)
        return self.position_ok and bool(max(float(r.max()) for r in ratios) <= 1.0 + 1e-9)

    def worst_limit(self, joint_names: tuple[str, ...]) -> str:
        """The limit the table breaks most, in words (for an answer that refuses it)."""
        named = [("velocity", self.worst_velocity), ("acceleration", self.worst_acceleration),
                 ("torque", self.worst_torque), ("jerk", self.worst_jerk),
                 ("position", self.worst_position)]
        kind, ratios = max(((k, r) for k, r in named if r is not None),
                           key=lambda kr: float(np.max(kr[1])))
        if kind == "position" and not self.position_ok and float(np.max(ratios)) <= 1.0 + 1e-9:
            return (f"the table comes within {self.min_position_margin_rad:.4f} of a joint "
                    "position limit, closer than the requested margin")
        k = int(np.argmax(ratios))
        return (f"joint {joint_names[k]} reaches {float(ratios[k]):.3f} times its {kind} "
                "limit")


def table_clearance(world: CollisionWorld, q: np.ndarray, every: int = 10,
                    most: int = 100) -> float:
    """Smallest distance to an obstacle over every ``every``-th row and the last, at most
    ``most`` rows evenly spread (inf without obstacles). A figure for the client, not the
    collision guarantee (that is the dense check's): each row costs a distance query per
    robot-obstacle pair, which a table sampled every millisecond would pay thousands of times."""
    if not world.obstacles:
        return math.inf
    count = min(most, math.ceil(len(q) / max(1, every))) + 1
    rows = np.unique(np.linspace(0, len(q) - 1, count).round().astype(int))
    # Best first over the rows, each bound refined in stages: the spheres' (all rows at
    # once), then the hulls' or pieces' (a GJK query a pair), then the meshes' own distance
    # (on some meshes a millisecond or more a row). The row whose bound is least is refined
    # next; once that bound is a distance, no row left can be nearer: the same figure as
    # measuring every row, at a few of their queries.
    bounds = world.obstacle_distance_bounds(q[rows])
    queue = [(b, 0, k) for k, b in enumerate(bounds.tolist())]
    heapq.heapify(queue)
    while queue:
        bound, stage, k = heapq.heappop(queue)
        if stage == 2:
            return bound
        x = q[rows[k]]
        if stage == 0 and world.measures_hulls:
            heapq.heappush(queue, (max(bound, world.clearance(x, exact=False)), 1, k))
        else:
            heapq.heappush(queue, (world.clearance(x), 2, k))
    return math.inf


def position_figures(q: np.ndarray, lower: np.ndarray, upper: np.ndarray
                     ) -> tuple[np.ndarray, float]:
    """Per joint, the used fraction of the way from the middle of ``[lower, upper]`` to a
    limit over the rows of ``q`` ``(N, dof)`` (0 where the joint has no limit), and the
    smallest distance of any row to a finite limit (inf where there is none)."""
    finite = np.isfinite(lower) & np.isfinite(upper)
    lo, hi = np.where(finite, lower, 0.0), np.where(finite, upper, 0.0)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    reach = np.max(np.abs(q - mid), axis=0) if len(q) else np.zeros(len(lower))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(half > 0.0, reach / np.where(half > 0.0, half, 1.0),
                         np.where(reach > 0.0, math.inf, 0.0))
    ratio = np.where(finite, ratio, 0.0)
    if not np.any(finite) or not len(q):
        return ratio, math.inf
    gaps = np.minimum(q[:, finite] - lo[finite], hi[finite] - q[:, finite])
    return ratio, float(np.min(gaps))


def verify(world: CollisionWorld, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
           qdd: np.ndarray, tau: np.ndarray, *, velocity: np.ndarray,
           acceleration: np.ndarray, effort: np.ndarray, jerk: np.ndarray | None = None,
           resolution_m: float = 0.005, clearance_every: int = 10,
           clearance: bool = True, limits: tuple[np.ndarray, np.ndarray] | None = None,
           bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Verification:
    """Check the table: the motion through its rows (straight in joint space between them)
    by :meth:`CollisionWorld.path_collision`, so that no robot point is ever farther than
    ``resolution_m / 2`` from where it was at a free configuration; and every limit.
    ``clearance=False`` skips the distance queries (``min_clearance_m`` is then NaN): a
    caller trying several tables measures the one it keeps (:func:`table_clearance`).

    ``limits``: the robot's position limits ``(lower, upper)``, reported against; ``bounds``:
    what the rows must keep to (the limits less a margin; by default the limits). Rows inside
    them keep the straight motion between rows inside too (the bounds are a box)."""
    before = world.checks
    hit = world.path_collision(q, resolution_m=resolution_m, max_margin_m=0.04)
    at: float | None = None
    if hit is not None:
        at = float(np.interp(hit, np.arange(len(t)), t))
    worst_jerk = None
    if jerk is not None:
        worst_jerk = (np.max(np.abs(table_jerk(t, qdd)), axis=0) / jerk if len(t) > 1
                      else np.zeros(len(jerk)))
    worst_position, margin, position_ok = None, math.inf, True
    if limits is not None:
        worst_position, margin = position_figures(q, *limits)
        lo, hi = limits if bounds is None else bounds
        position_ok = bool(np.all(q >= lo - LIMIT_TOLERANCE) and np.all(q <= hi + LIMIT_TOLERANCE))
    return Verification(
        worst_position=worst_position, min_position_margin_rad=margin, position_ok=position_ok,
        collision_free=hit is None, samples_checked=world.checks - before,
        resolution_m=resolution_m,
        min_clearance_m=table_clearance(world, q, clearance_every) if clearance else math.nan,
        worst_velocity=np.max(np.abs(qd), axis=0) / velocity,
        worst_acceleration=np.max(np.abs(qdd), axis=0) / acceleration,
        worst_torque=np.max(np.abs(tau), axis=0) / effort,
        worst_jerk=worst_jerk, collision_at_s=at)
