"""TOPP-RA (benchmark-only dependency) as a second timing of a joint path, sampled like ours."""

from __future__ import annotations

import numpy as np


def toppra_table(s: np.ndarray, waypoints: np.ndarray, velocity: np.ndarray,
                 acceleration: np.ndarray, period: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Time the cubic spline through ``waypoints`` ``(n, dof)`` at path parameters ``s``
    (increasing, any scale) with TOPP-RA under per-joint velocity and acceleration limits;
    ``(t, q, qd, qdd)`` sampled every ``period`` s with the end included, or None where
    TOPP-RA finds no profile."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    spline = toppra.SplineInterpolator(np.asarray(s) / s[-1], waypoints)
    v, a = np.asarray(velocity), np.asarray(acceleration)
    instance = algo.TOPPRA([constraint.JointVelocityConstraint(np.column_stack([-v, v])),
                            constraint.JointAccelerationConstraint(np.column_stack([-a, a]))],
                           spline, parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory()
    if trajectory is None:
        return None
    t = np.arange(0.0, trajectory.duration, period)
    t = np.append(t, trajectory.duration) if t[-1] < trajectory.duration - 1e-9 else t
    return t, trajectory(t), trajectory(t, 1), trajectory(t, 2)
