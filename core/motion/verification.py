"""Independent checks of a timed joint table: dense collision checks and limit ratios."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.collision import CollisionWorld
from core.motion.timing import table_jerk

__all__ = ["Verification", "table_clearance", "verify"]


@dataclass(frozen=True)
class Verification:
    """``collision_free``: the motion through the table's rows passed the dense check.
    ``samples_checked``: configurations checked. ``min_clearance_m``: smallest distance to an
    obstacle over the table's samples (inf without obstacles). ``worst_*``: largest ratio of
    |qd|, |qdd|, |tau| and, where a jerk limit is given, the jerk (the change of qdd from one
    row to the next over their time step) to its limit, per joint ``(dof,)``; each must be
    <= 1. ``collision_at_s``: the time of a colliding configuration the check met (not
    necessarily the earliest)."""

    collision_free: bool
    samples_checked: int
    resolution_m: float
    min_clearance_m: float
    worst_velocity: np.ndarray
    worst_acceleration: np.ndarray
    worst_torque: np.ndarray
    worst_jerk: np.ndarray | None = None
    collision_at_s: float | None = None

    @property
    def limits_ok(self) -> bool:
        ratios = [self.worst_velocity, self.worst_acceleration, self.worst_torque]
        if self.worst_jerk is not None:
            ratios.append(self.worst_jerk)
        return bool(max(float(r.max()) for r in ratios) <= 1.0 + 1e-9)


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
    return min(world.clearance(q[i]) for i in rows)


def verify(world: CollisionWorld, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
           qdd: np.ndarray, tau: np.ndarray, *, velocity: np.ndarray,
           acceleration: np.ndarray, effort: np.ndarray, jerk: np.ndarray | None = None,
           resolution_m: float = 0.005, clearance_every: int = 10,
           clearance: bool = True) -> Verification:
    """Check the table: the motion through its rows (straight in joint space between them)
    by :meth:`CollisionWorld.path_collision`, so that no robot point is ever farther than
    ``resolution_m / 2`` from where it was at a free configuration; and every limit.
    ``clearance=False`` skips the distance queries (``min_clearance_m`` is then NaN): a
    caller trying several tables measures the one it keeps (:func:`table_clearance`)."""
    before = world.checks
    hit = world.path_collision(q, resolution_m=resolution_m, max_margin_m=0.04)
    at: float | None = None
    if hit is not None:
        at = float(np.interp(hit, np.arange(len(t)), t))
    worst_jerk = None
    if jerk is not None:
        worst_jerk = (np.max(np.abs(table_jerk(t, qdd)), axis=0) / jerk if len(t) > 1
                      else np.zeros(len(jerk)))
    return Verification(
        collision_free=hit is None, samples_checked=world.checks - before,
        resolution_m=resolution_m,
        min_clearance_m=table_clearance(world, q, clearance_every) if clearance else math.nan,
        worst_velocity=np.max(np.abs(qd), axis=0) / velocity,
        worst_acceleration=np.max(np.abs(qdd), axis=0) / acceleration,
        worst_torque=np.max(np.abs(tau), axis=0) / effort,
        worst_jerk=worst_jerk, collision_at_s=at)
