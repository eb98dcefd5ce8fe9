"""Joint torques and mechanical energy of a timed motion (Pinocchio RNEA, gravity included)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from core.model.kinematics import Chain
from core.model.robot import Robot
from core.motion._kernels import chain_rnea

__all__ = ["mechanical_energy", "torques"]


#: The bodies of the models seen lately, by the model's id, each kept with its model (so the
#: id stays its own while here); a model is never changed once its robot is built.
_BODIES: dict[int, tuple[pin.Model, tuple[np.ndarray, ...]]] = {}
_BODIES_KEPT = 32


def _bodies(robot: Robot) -> tuple[np.ndarray, ...]:
    """The robot's bodies as :func:`core.motion._kernels.chain_rnea` takes them: per joint
    mass, centre of mass and rotational inertia about it, per coordinate the armature, and
    the gravity (read once per model: some 45 us, a third of the kernel's time on a table)."""
    model = robot.model
    kept = _BODIES.get(id(model))
    if kept is not None and kept[0] is model:
        return kept[1]
    inertias = [model.inertias[j] for j in range(model.njoints)]
    bodies = (np.array([i.mass for i in inertias], dtype=float),
              np.array([i.lever for i in inertias], dtype=float).reshape(-1, 3),
              np.array([i.inertia for i in inertias], dtype=float).reshape(-1, 3, 3),
              np.array(model.armature, dtype=float).reshape(-1),
              np.array(model.gravity.linear, dtype=float))
    if len(_BODIES) >= _BODIES_KEPT:
        _BODIES.pop(next(iter(_BODIES)))
    _BODIES[id(model)] = (model, bodies)
    return bodies


def torques(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
            chain: Chain | None = None) -> np.ndarray:
    """Inverse dynamics tau ``(N, dof)`` (N m or N) for joint-coordinate rows ``(N, dof)``.

    Locked joints (the Panda's fingers) are part of the bodies they were merged into, so
    their masses count; gravity is the model's (-9.81 m/s^2 along the base z axis). With the
    robot's ``chain`` (:attr:`core.collision.CollisionWorld.chain`) every row in one compiled
    call (:func:`core.motion._kernels.chain_rnea`: Pinocchio's algorithm, the same torques to
    rounding), else Pinocchio's ``rnea`` row by row (a timed table's few hundred rows cost
    about a millisecond so).
    """
    if chain is not None:
        # (Writeable and contiguous, as the warm-up compiled it: a read-only table would
        # compile the kernel again for its type.)
        rows = [np.require(np.atleast_2d(a), dtype=float, requirements=["C", "W"])
                for a in (q, qd, qdd)]
        return chain_rnea(*rows, *_bodies(robot), *chain.arrays)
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
