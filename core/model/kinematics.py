"""Kinematic helpers beyond forward kinematics: reach bounds, inverse kinematics to a point
(position only) or to a point with an orientation requirement, and chains of turning joints as
the compiled kernels take them.

All work in joint coordinates (see :mod:`core.model.robot`).
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from core.model._kernels import (
    chain_cartesian_line,
    chain_oriented_ik,
    chain_oriented_null_projector,
    chain_placements,
    chain_position_ik,
)
from core.model.orientation import Orientation, OrientationKind
from core.model.robot import JointKind, Robot

__all__ = ["Chain", "IkResult", "cross", "ee_levers", "oriented_null_projector", "reach_radius",
           "solve_oriented_ik", "solve_position_ik", "tool_rotation"]


_LEVERS: weakref.WeakKeyDictionary[Robot, tuple[np.ndarray, float]] = weakref.WeakKeyDictionary()


def ee_levers(robot: Robot) -> np.ndarray:
    """Per joint, a bound (m per rad, or 1 for prismatic) on how fast the end-effector point
    moves when that joint moves alone, valid in every configuration.

    The bound is the sum of joint-placement lengths from the joint to the end-effector frame
    (triangle inequality), plus the travel of prismatic joints on the way. Computed once per
    robot (every plan asks twice) and kept, read-only, while the robot lives.
    """
    return _levers_and_reach(robot)[0]


def _levers_and_reach(robot: Robot) -> tuple[np.ndarray, float]:
    kept = _LEVERS.get(robot)
    if kept is None:
        levers, reach = _levers(robot)
        levers.flags.writeable = False
        kept = _LEVERS[robot] = (levers, reach)
    return kept


def _levers(robot: Robot) -> tuple[np.ndarray, float]:
    """The levers of :func:`ee_levers`, and the farthest the end-effector point can be from
    the first planning joint's origin (its lever, plus its own travel if it slides)."""
    model = robot.model
    frame = model.frames[robot.ee_frame_id]
    # Distance from each joint's origin to the end-effector point, bounded down the chain.
    tip = float(np.linalg.norm(frame.placement.translation))
    joint = frame.parentJoint
    lever = np.zeros(model.njoints)
    lever[joint] = tip
    travel = np.zeros(model.njoints)
    while joint > 0:
        parent = model.parents[joint]
        extra = float(np.linalg.norm(model.jointPlacements[joint].translation))
        k = joint - 1
        if robot.joint_kinds[k] is JointKind.PRISMATIC:
            travel[joint] = max(abs(robot.lower[k]), abs(robot.upper[k]))
            extra += travel[joint]
        lever[parent] = lever[joint] + extra
        joint = parent
    out = np.array([1.0 if robot.joint_kinds[k] is JointKind.PRISMATIC else lever[k + 1]
                    for k in range(robot.dof)])
    return out, float(lever[1] + travel[1])


def reach_radius(robot: Robot) -> tuple[np.ndarray, float]:
    """A sphere (centre in the base frame, radius in m) that holds every end-effector position.

    The centre is the first planning joint's origin; the radius bounds the chain from there to
    the end-effector point, the travel of every sliding joint on the way included (the first
    joint's own, when it slides: a torso lift). A goal point outside it cannot be reached.
    """
    model = robot.model
    centre = np.asarray(model.jointPlacements[1].translation, dtype=float).copy()
    # Joints fixed above the first planning joint are folded into its placement.
    return centre, _levers_and_reach(robot)[1]


@dataclass(frozen=True)
class IkResult:
    x: np.ndarray  # joint coordinates, (dof,)
    error_m: float  # distance from the end-effector point to the target
    iterations: int
    angle_error_rad: float = 0.0  # how far the orientation requirement is missed, if any


#: The damping of :func:`solve_position_ik`'s least squares, unless a caller gives another.
IK_DAMPING = 1e-3


def solve_position_ik(robot: Robot, target: np.ndarray, seed: np.ndarray, *,
                      tolerance_m: float = 1e-3, max_iterations: int = 60,
                      damping: float = IK_DAMPING, data: pin.Data | None = None,
                      chain: Chain | None = None) -> IkResult:
    """Move the end-effector point onto ``target`` from ``seed`` (damped least squares).

    Position only: the remaining freedom keeps the solution close to the seed, since each step
    is the smallest joint motion that reduces the error. Joint limits are enforced by clipping.
    Continuous joints are kept within pi of the seed. With the robot's ``chain``
    (:meth:`Chain.of`) the same iterations run compiled (:mod:`core.model._kernels`), some thirty
    times faster than through Pinocchio from Python.
    """
    lower, upper = robot.limits_around(seed)
    if chain is not None:
        # Writable float copies: the compiled code is typed (and cached) per array kind.
        x, error, iterations = chain_position_ik(
            np.array(seed, dtype=float), np.array(target, dtype=float), lower, upper,
            float(tolerance_m), int(max_iterations), float(damping), *chain.arrays)
        return IkResult(x, float(error), int(iterations))
    data = data if data is not None else robot.model.createData()
    x = np.minimum(np.maximum(np.asarray(seed, dtype=float), lower), upper)
    model, fid = robot.model, robot.ee_frame_id
    error = math.inf
    for it in range(1, max_iterations + 1):
        # One call places the joints and gives the Jacobian; the frame follows from them.
        # (6, nv) even for one joint: Pinocchio returns a vector when nv = 1.
        J = np.asarray(pin.computeFrameJacobian(model, data, robot.to_q(x), fid,
                                                pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)[:3]
        err = target - pin.updateFramePlacement(model, data, fid).translation
        error = math.sqrt(float(err @ err))
        if error <= tolerance_m:
            return IkResult(x, error, it)
        dx = J.T @ _solve_spd3(J @ J.T, damping, err)
        # Limit the step so the linearisation holds (at most 0.2 rad per iteration).
        step = float(np.abs(dx).max())
        if step > 0.2:
            dx *= 0.2 / step
        x = np.minimum(np.maximum(x + dx, lower), upper)
    if max_iterations > 0:  # the error of the last step's result, not of the one before
        error = float(np.linalg.norm(target - robot.ee_position(x, data)))
    return IkResult(x, error, max_iterations)


def tool_rotation(robot: Robot, x: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """The end-effector frame's rotation ``(3, 3)`` in the base frame at coordinates ``x``."""
    data = data if data is not None else robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.to_q(x))
    return data.oMf[robot.ee_frame_id].rotation.copy()


def _oriented_task(robot: Robot, x: np.ndarray, target: np.ndarray, orientation: Orientation,
                   data: pin.Data) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Through Pinocchio, what ``chain_oriented_task`` computes compiled: the task's error
    ``(6,)`` and Jacobian ``(6, dof)`` in the world frame, the position and the angle error."""
    # (6, nv) even for one joint: Pinocchio returns a vector when nv = 1.
    J = np.array(pin.computeFrameJacobian(robot.model, data, robot.to_q(x), robot.ee_frame_id,
                                          pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)
    M = pin.updateFramePlacement(robot.model, data, robot.ee_frame_id)
    err = np.empty(6)
    err[:3] = target - M.translation
    if orientation.kind is OrientationKind.POSE:
        err[3:] = pin.log3(orientation.rotation @ M.rotation.T)
        angle = float(np.linalg.norm(err[3:]))
    else:
        a = M.rotation @ orientation.tool
        w = np.cross(a, orientation.direction)
        s = float(np.linalg.norm(w))
        angle = math.atan2(s, float(a @ orientation.direction))
        if s > 1e-12:
            err[3:] = w * (angle / s)
        elif angle > 1.0:  # pointing the opposite way: turn about any axis square to it
            p = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
            err[3:] = angle * p / np.linalg.norm(p)
        else:
            err[3:] = 0.0
        J[3:] -= np.outer(a, a @ J[3:])  # what turns the axis, not what spins about it
    return err, J, float(np.linalg.norm(err[:3])), angle


def solve_oriented_ik(robot: Robot, target: np.ndarray, orientation: Orientation,
                      seed: np.ndarray, *, tolerance_m: float = 1e-3,
                      angle_tolerance_rad: float | None = None, max_iterations: int = 60,
                      damping: float = IK_DAMPING, data: pin.Data | None = None,
                      chain: Chain | None = None) -> IkResult:
    """Move the end-effector point onto ``target`` and its orientation within
    ``angle_tolerance_rad`` (default the requirement's own tolerance) of ``orientation``, from
    ``seed``: damped least squares on the 6-D error (position, then the rotation vector in the
    world frame), as :func:`solve_position_ik` does on the 3-D one. For an axis requirement the
    angular rows leave out the turn about the axis, which stays free.

    Joint limits are enforced by clipping, continuous joints kept within pi of the seed; with
    the robot's ``chain`` the iterations run compiled.
    """
    angle_tol = orientation.tolerance_rad if angle_tolerance_rad is None else angle_tolerance_rad
    lower, upper = robot.limits_around(seed)
    if chain is not None:
        x, error, angle, iterations = chain_oriented_ik(
            np.array(seed, dtype=float), np.array(target, dtype=float), orientation.rotation,
            orientation.tool, orientation.direction, orientation.mode, lower, upper,
            float(tolerance_m), float(angle_tol), int(max_iterations), float(damping),
            chain.frame_rotation, *chain.arrays)
        return IkResult(x, float(error), int(iterations), float(angle))
    data = data if data is not None else robot.model.createData()
    target = np.asarray(target, dtype=float)
    x = np.minimum(np.maximum(np.asarray(seed, dtype=float), lower), upper)
    error = angle = math.inf
    for it in range(1, max_iterations + 1):
        err, J, error, angle = _oriented_task(robot, x, target, orientation, data)
        if error <= tolerance_m and angle <= angle_tol:
            return IkResult(x, error, it, angle)
        dx = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
        step = float(np.abs(dx).max())
        if step > 0.2:  # the linearisation holds for 0.2 rad
            dx *= 0.2 / step
        x = np.minimum(np.maximum(x + dx, lower), upper)
    if max_iterations > 0:  # the errors of the last step's result, not of the one before
        _, _, error, angle = _oriented_task(robot, x, target, orientation, data)
    return IkResult(x, error, max_iterations, angle)


def oriented_null_projector(robot: Robot, x: np.ndarray, orientation: Orientation, *,
                            data: pin.Data | None = None,
                            chain: Chain | None = None) -> np.ndarray:
    """``I - J+ J`` ``(dof, dof)`` at ``x``, J the oriented task's Jacobian: the joint
    motions that, to first order, keep the tool's point and its required orientation (a
    7-joint arm keeps one for a pose, its elbow; two for an axis)."""
    if chain is not None:
        return chain_oriented_null_projector(
            np.asarray(x, dtype=float), orientation.rotation, orientation.tool,
            orientation.direction, orientation.mode, chain.frame_rotation, *chain.arrays)
    data = data if data is not None else robot.model.createData()
    _, J, _, _ = _oriented_task(robot, np.asarray(x, dtype=float), np.zeros(3), orientation,
                                data)
    return np.eye(robot.dof) - np.linalg.pinv(J) @ J


def _solve_spd3(A: np.ndarray, damping: float, b: np.ndarray) -> np.ndarray:
    """``(A + damping I)^-1 b`` for a symmetric positive semi-definite 3 x 3 ``A`` (damping
    > 0), by cofactors: the inverse kinematics solves one such system per iteration, and a
    general solver's call costs more than the arithmetic."""
    (a, b01, b02), (_, d, e), (_, _, f) = A.tolist()
    a, d, f = a + damping, d + damping, f + damping
    c00, c01, c02 = d * f - e * e, b02 * e - b01 * f, b01 * e - b02 * d
    c11, c12, c22 = a * f - b02 * b02, b01 * b02 - a * e, a * d - b01 * b01
    det = a * c00 + b01 * c01 + b02 * c02
    r0, r1, r2 = b.tolist()
    return np.array([c00 * r0 + c01 * r1 + c02 * r2, c01 * r0 + c11 * r1 + c12 * r2,
                     c02 * r0 + c12 * r1 + c22 * r2]) / det


def cartesian_line(robot: Robot, x0: np.ndarray, target: np.ndarray, *, step_m: float = 0.01,
                   tolerance_m: float = 2e-3, iterations: int = 8,
                   data: pin.Data | None = None, chain: Chain | None = None
                   ) -> np.ndarray | None:
    """Configurations ``(m + 1, dof)`` that move the end effector from its place at ``x0`` along
    the straight line to ``target`` (m) with its orientation held, ``step_m`` apart; ``None``
    when the arm cannot follow the line (joint limits, singularity) within ``tolerance_m``.

    Each point of the line is reached by damped least squares on the 6-D error (position and
    orientation), seeded with the previous configuration. With the robot's ``chain`` the same
    iterations run compiled (:mod:`core.model._kernels`).
    """
    lower, upper = robot.limits_around(x0)
    if chain is not None:
        path, ok = chain_cartesian_line(
            np.array(x0, dtype=float), np.array(target, dtype=float), lower, upper,
            float(step_m), float(tolerance_m), int(iterations), chain.frame_rotation,
            *chain.arrays)
        return path if ok else None
    data = data if data is not None else robot.model.createData()
    model, fid = robot.model, robot.ee_frame_id
    x = np.asarray(x0, dtype=float).copy()
    pin.framesForwardKinematics(model, data, robot.to_q(x))
    start = data.oMf[fid].copy()
    p0, R0 = start.translation.copy(), start.rotation.copy()
    length = float(np.linalg.norm(target - p0))
    m = max(1, math.ceil(length / step_m))
    path = [x.copy()]
    damping = 1e-4 * np.eye(6)
    for i in range(1, m + 1):
        p_i = p0 + (i / m) * (target - p0)
        for it in range(iterations + 1):
            # One call places the joints and gives the Jacobian (unused on the last pass,
            # which only measures where the last step ended).
            J = np.asarray(pin.computeFrameJacobian(model, data, robot.to_q(x), fid,
                                                    pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)
            M = pin.updateFramePlacement(model, data, fid)
            position_error = p_i - M.translation
            if it == iterations:
                break
            err = np.concatenate([position_error, pin.log3(R0 @ M.rotation.T)])
            if np.linalg.norm(err[:3]) < 0.25 * tolerance_m and np.linalg.norm(err[3:]) < 1e-3:
                break
            dx = J.T @ np.linalg.solve(J @ J.T + damping, err)
            x = np.minimum(np.maximum(x + dx, lower), upper)
        if np.linalg.norm(position_error) > tolerance_m:
            return None
        path.append(x.copy())
    return np.array(path)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` over the last axis, written out: several times faster on small arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


@dataclass(frozen=True)
class Chain:
    """A robot whose every joint has one coordinate and turns about (revolute, continuous) or
    slides along (prismatic) one axis, as arrays: the compiled kernels
    (:mod:`core.model._kernels`) run its kinematics (:attr:`arrays`).

    Per joint: its parent, placement in the parent (rotation, translation), axis in its own
    frame, coordinate and whether it slides. Built by :meth:`of`, which checks the kernels'
    placements against Pinocchio.
    """

    parents: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    axes: np.ndarray
    column: np.ndarray
    frame_parent: int  # the end-effector frame's joint, and its placement in that joint's frame
    frame_offset: np.ndarray
    frame_rotation: np.ndarray
    sliding: np.ndarray  # per joint, 1 where it slides (joint 0, the base, 0)

    @property
    def turning(self) -> bool:
        """Does every joint turn? The collision bounds are derived for turning joints only."""
        return not bool(np.any(self.sliding))

    @classmethod
    def of(cls, robot: Robot) -> Chain | None:
        """The robot's chain, or None where a joint has more than one coordinate or the
        compiled placements differ from Pinocchio's (checked at two configurations)."""
        model = robot.model
        n = model.njoints
        if n - 1 != robot.dof or model.nv != robot.dof:
            return None
        axes = np.zeros((n, 3))
        column = np.zeros(n, dtype=int)
        sliding = np.zeros(n, dtype=np.int64)
        data = model.createData()
        q = robot.to_q(np.zeros(robot.dof))
        for j in range(1, n):
            if model.joints[j].nv != 1:
                return None
            column[j] = model.joints[j].idx_v
            # The joint's own column of its local Jacobian: a turning joint's has no linear
            # part and the axis as its angular one, a sliding joint's the reverse.
            local = np.asarray(pin.computeJointJacobian(model, data, q, j)).reshape(6, -1)
            linear, angular = local[:3, column[j]], local[3:, column[j]]
            if np.linalg.norm(linear) <= 1e-12 and abs(np.linalg.norm(angular) - 1) <= 1e-9:
                axes[j] = angular
            elif np.linalg.norm(angular) <= 1e-12 and abs(np.linalg.norm(linear) - 1) <= 1e-9:
                axes[j], sliding[j] = linear, 1
            else:
                return None
        frame = model.frames[robot.ee_frame_id]
        chain = cls(parents=np.array(model.parents, dtype=int),
                    rotation=np.array([model.jointPlacements[j].rotation for j in range(n)]),
                    translation=np.array([model.jointPlacements[j].translation
                                          for j in range(n)]),
                    axes=axes, column=column, frame_parent=int(frame.parentJoint),
                    frame_offset=np.array(frame.placement.translation, dtype=float),
                    frame_rotation=np.ascontiguousarray(frame.placement.rotation, dtype=float),
                    sliding=sliding)
        X = np.random.default_rng(0).uniform(-math.pi, math.pi, size=(2, robot.dof))
        for x in X:
            R, o, hand = chain_placements(x, *chain.arrays)
            pin.forwardKinematics(model, data, robot.to_q(x))
            pin.updateFramePlacement(model, data, robot.ee_frame_id)
            placed = data.oMf[robot.ee_frame_id]
            if not (np.allclose(hand, placed.translation, atol=1e-9)
                    and np.allclose(R[chain.frame_parent] @ chain.frame_rotation,
                                    placed.rotation, atol=1e-9)):
                return None
            for j in range(1, n):
                if not (np.allclose(R[j], data.oMi[j].rotation, atol=1e-9)
                        and np.allclose(o[j], data.oMi[j].translation, atol=1e-9)):
                    return None
        return chain

    @functools.cached_property
    def arrays(self) -> tuple[Any, ...]:
        """The chain as the compiled kernels take it (:mod:`core.model._kernels`): parents,
        placements, axes, columns, the end-effector frame's joint and offset, which joints
        slide."""
        return (np.array(self.parents, dtype=np.int64), np.array(self.rotation, dtype=float),
                np.array(self.translation, dtype=float), np.array(self.axes, dtype=float),
                np.array(self.column, dtype=np.int64), int(self.frame_parent),
                np.array(self.frame_offset, dtype=float),
                np.array(self.sliding, dtype=np.int64))
