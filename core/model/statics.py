"""Holding still against gravity: which postures a robot's drives can hold at all.

A posture where gravity alone asks a joint for more than its effort limit cannot be part of a
motion that keeps the limits, however slowly it is timed (the torque of a slow motion tends to
its gravity torque). Most arms hold every posture with room to spare; some descriptions do not
(Baxter's, at one posture in eleven, needs more than the 50 N m of its shoulder joint
``left_s1``). So a robot is checked once for whether any posture can come near its limits,
by a bound that takes no posture at all, and only robots where it can get their postures
checked (Pinocchio's generalized gravity, a few microseconds).

The bound, per joint: every body the joint carries weighs on it with its weight times its
centre of mass's distance from the joint, at most the lengths of the joint placements between
them plus the centre's offset in its own body (plus the travel of every sliding joint on the
way); a sliding joint bears the whole weight it carries. Where the joint's axis keeps one
direction in the world (no turning joint before it), only the weight's part across the axis
counts: a turn about a vertical axis bears no gravity.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["GRAVITY_SHARE", "gravity_bound", "gravity_shares", "may_overload"]

#: The share of an effort limit a posture of the plan may ask against gravity alone: the
#: motion through it needs some torque on top to accelerate.
GRAVITY_SHARE = 0.95


def _axes(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Per joint (index 1.., one coordinate each): its axis in the world at the neutral
    posture, and whether it slides."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    axes = np.zeros((model.njoints, 3))
    sliding = np.zeros(model.njoints, dtype=bool)
    for j in range(1, model.njoints):
        column = np.asarray(pin.getJointJacobian(model, data, j, pin.WORLD)
                            ).reshape(6, -1)[:, model.joints[j].idx_v]
        linear, angular = column[:3], column[3:]
        sliding[j] = bool(np.linalg.norm(angular) <= 1e-12)
        axes[j] = linear if sliding[j] else angular
    return axes, sliding


def gravity_bound(model: pin.Model, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """An upper bound on the gravity torque (force, for a sliding joint) of each joint over
    every posture within ``lower``/``upper`` (per coordinate, ``(nv,)``), ``(nv,)``; see the
    module docstring. Every joint has one coordinate."""
    gravity = np.asarray(model.gravity.linear, dtype=float)
    weight_per_kg = float(np.linalg.norm(gravity))
    down = gravity / weight_per_kg if weight_per_kg > 0 else np.zeros(3)
    axes, sliding = _axes(model)
    travel = np.where(np.isfinite(lower) & np.isfinite(upper),
                      np.maximum(np.abs(lower), np.abs(upper)), np.inf)
    out = np.zeros(model.nv)
    for j in range(1, model.njoints):
        fixed_axis = True
        i = int(model.parents[j])
        while i > 0:
            fixed_axis &= bool(sliding[i])
            i = int(model.parents[i])
        across = float(np.linalg.norm(np.cross(axes[j], down))) if fixed_axis else 1.0
        total = 0.0
        for b in model.subtrees[j]:
            mass = float(model.inertias[b].mass)
            if sliding[j]:
                total += mass * abs(float(np.dot(axes[j], down))) if fixed_axis else mass
                continue
            reach = float(np.linalg.norm(model.inertias[b].lever))
            i = int(b)
            while i != j:
                reach += float(np.linalg.norm(model.jointPlacements[i].translation))
                if sliding[i]:
                    reach += float(travel[model.joints[i].idx_v])
                i = int(model.parents[i])
            total += mass * reach * across
        out[model.joints[j].idx_v] = weight_per_kg * total
    return out


def may_overload(model: pin.Model, lower: np.ndarray, upper: np.ndarray,
                 effort: np.ndarray) -> bool:
    """Can some posture within the limits ask a joint for more than :data:`GRAVITY_SHARE`
    of its effort limit against gravity? (By the bound: True where it cannot rule it out.)"""
    return bool(np.any(gravity_bound(model, lower, upper) > GRAVITY_SHARE * effort))


def gravity_shares(model: pin.Model, data: pin.Data, q: np.ndarray,
                   effort: np.ndarray) -> np.ndarray:
    """Per joint, the share of its effort limit that gravity asks at the posture ``q``
    (Pinocchio's coordinates) when it holds still, ``(nv,)``."""
    return np.abs(pin.computeGeneralizedGravity(model, data, q)) / effort
