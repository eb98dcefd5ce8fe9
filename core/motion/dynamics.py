"""Joint torques and mechanical energy of a timed motion (Pinocchio RNEA, gravity included)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from core.model.robot import Robot

__all__ = ["mechanical_energy", "torques"]


def torques(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Inverse dynamics tau ``(N, dof)`` (N m or N) for joint-coordinate rows ``(N, dof)``.

    Locked joints (the Panda's fingers) are part of the bodies they were merged into, so
    their masses count; gravity is the model's (-9.81 m/s^2 along the base z axis).
    """
    data = robot.model.createData()
    Q = robot.to_q(np.atleast_2d(q))
    out = np.empty((len(Q), robot.dof))
    for i in range(len(Q)):
        out[i] = pin.rnea(robot.model, data, Q[i], np.asarray(qd[i], dtype=float),
                          np.asarray(qdd[i], dtype=float))
    return out


def mechanical_energy(t: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> float:
    """Work the actuators deliver, J: the time integral of sum_k |tau_k qd_k| (trapezoid rule).

    Absolute power: braking a joint is counted as work too, as a motor without energy recovery
    spends it.
    """
    power = np.sum(np.abs(tau * qd), axis=1)
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))
