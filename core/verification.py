"""Independent checks of a timed joint table: dense collision checks and limit ratios."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.collision import CollisionWorld

__all__ = ["Verification", "verify"]


@dataclass(frozen=True)
class Verification:
    """``collision_free``: every motion between consecutive samples passed the dense check.
    ``samples_checked``: configurations checked. ``min_clearance_m``: smallest distance to an
    obstacle over the table's samples (inf without obstacles). ``worst_*``: largest ratio of
    |qd|, |qdd|, |tau| to its limit, per joint ``(dof,)``; each must be <= 1."""

    collision_free: bool
    samples_checked: int
    resolution_m: float
    min_clearance_m: float
    worst_velocity: np.ndarray
    worst_acceleration: np.ndarray
    worst_torque: np.ndarray
    first_collision_s: float | None = None

    @property
    def limits_ok(self) -> bool:
        return bool(max(self.worst_velocity.max(), self.worst_acceleration.max(),
                        self.worst_torque.max()) <= 1.0 + 1e-9)


def verify(world: CollisionWorld, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
           qdd: np.ndarray, tau: np.ndarray, *, velocity: np.ndarray,
           acceleration: np.ndarray, effort: np.ndarray, resolution_m: float = 0.005,
           clearance_every: int = 10) -> Verification:
    """Check the table: between consecutive rows no robot point moves more than
    ``resolution_m`` between two collision checks (``CollisionWorld.motion_samples``)."""
    checked = 0
    first: float | None = None
    for i in range(len(q) - 1):
        samples = world.motion_samples(q[i], q[i + 1], resolution_m=resolution_m)
        body = samples if i == 0 else samples[1:]
        checked += len(body)
        if not np.all(world.are_free(body)):
            first = float(t[i])
            break
    clearance = math.inf
    if world.obstacles:
        rows = [*range(0, len(q), max(1, clearance_every)), len(q) - 1]
        clearance = min(world.clearance(q[i]) for i in rows)
    return Verification(
        collision_free=first is None, samples_checked=checked, resolution_m=resolution_m,
        min_clearance_m=clearance,
        worst_velocity=np.max(np.abs(qd), axis=0) / velocity,
        worst_acceleration=np.max(np.abs(qdd), axis=0) / acceleration,
        worst_torque=np.max(np.abs(tau), axis=0) / effort,
        first_collision_s=first)
