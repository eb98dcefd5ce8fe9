"""Compiled kernels of the chain's kinematics (Numba): forward kinematics, position IK and IK
to an oriented goal, their null-space projectors and the orientation-holding Cartesian line,
for robots that :class:`core.model.kinematics.Chain` describes. The ``fk_*`` helpers are what
the other packages' kernels build on (the collision world's sphere bounds, the search's
hands).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from core._jit import compiled

__all__ = ["axis_turn", "chain_cartesian_line", "chain_hands", "chain_null_projector",
           "chain_oriented_ik", "chain_oriented_iks", "chain_oriented_null_projector",
           "chain_placements", "chain_position_ik", "chain_position_iks", "fk_axis",
           "fk_carries", "fk_placed", "fk_placements", "fk_sphere_centres", "fk_workspace",
           "log3", "sample_chain", "warm_up"]


@compiled
def fk_workspace(n: int, dof: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Room for a chain's ``n`` joint rotations (the base's the identity) and origins, and
    for an end-effector point's Jacobian."""
    R = np.zeros((n, 3, 3))
    R[0, 0, 0] = R[0, 1, 1] = R[0, 2, 2] = 1.0
    return R, np.zeros((n, 3)), np.zeros((3, dof))


@compiled
def axis_turn(ax: float, ay: float, az: float, th: float) -> tuple[tuple[float, float, float],
                                                                  tuple[float, float, float],
                                                                  tuple[float, float, float]]:
    """The turn by ``th`` about the unit axis ``(ax, ay, az)``, by rows: I + sin K + (1 - cos)
    K K, K v = a x v."""
    s = math.sin(th)
    c = 1.0 - math.cos(th)
    return ((1.0 + c * (ax * ax - 1.0), -s * az + c * ax * ay, s * ay + c * ax * az),
            (s * az + c * ay * ax, 1.0 + c * (ay * ay - 1.0), -s * ax + c * ay * az),
            (-s * ay + c * az * ax, s * ax + c * az * ay, 1.0 + c * (az * az - 1.0)))


@compiled
def fk_placements(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray, R: np.ndarray,
                o: np.ndarray) -> tuple[float, float, float]:
    """Forward kinematics of a chain (see :class:`core.model.kinematics.Chain`): every joint's
    world rotation ``R`` and origin ``o`` (filled in place, joint 0 the base) and the
    end-effector point. ``sliding[j]`` is 1 where joint j slides along its axis (its frame
    then moves by the coordinate times the axis, after its placement); empty: every joint
    turns."""
    n = parents.shape[0]
    any_slides = sliding.shape[0] > 0
    for j in range(1, n):
        p = parents[j]
        slides = any_slides and sliding[j] != 0
        th = 0.0 if slides else x[column[j]]
        (t00, t01, t02), (t10, t11, t12), (t20, t21, t22) = axis_turn(
            axes[j, 0], axes[j, 1], axes[j, 2], th)
        for r in range(3):
            m0 = (R[p, r, 0] * rotation[j, 0, 0] + R[p, r, 1] * rotation[j, 1, 0]
                  + R[p, r, 2] * rotation[j, 2, 0])
            m1 = (R[p, r, 0] * rotation[j, 0, 1] + R[p, r, 1] * rotation[j, 1, 1]
                  + R[p, r, 2] * rotation[j, 2, 1])
            m2 = (R[p, r, 0] * rotation[j, 0, 2] + R[p, r, 1] * rotation[j, 1, 2]
                  + R[p, r, 2] * rotation[j, 2, 2])
            R[j, r, 0] = m0 * t00 + m1 * t10 + m2 * t20
            R[j, r, 1] = m0 * t01 + m1 * t11 + m2 * t21
            R[j, r, 2] = m0 * t02 + m1 * t12 + m2 * t22
            o[j, r] = (o[p, r] + R[p, r, 0] * translation[j, 0] + R[p, r, 1] * translation[j, 1]
                       + R[p, r, 2] * translation[j, 2])
        if slides:
            d = x[column[j]]
            for r in range(3):
                o[j, r] += d * (R[j, r, 0] * axes[j, 0] + R[j, r, 1] * axes[j, 1]
                                + R[j, r, 2] * axes[j, 2])
    f = frame_parent
    hx = (o[f, 0] + R[f, 0, 0] * frame_offset[0] + R[f, 0, 1] * frame_offset[1]
          + R[f, 0, 2] * frame_offset[2])
    hy = (o[f, 1] + R[f, 1, 0] * frame_offset[0] + R[f, 1, 1] * frame_offset[1]
          + R[f, 1, 2] * frame_offset[2])
    hz = (o[f, 2] + R[f, 2, 0] * frame_offset[0] + R[f, 2, 1] * frame_offset[1]
          + R[f, 2, 2] * frame_offset[2])
    return hx, hy, hz


@compiled
def fk_axis(R: np.ndarray, axes: np.ndarray, j: int) -> tuple[float, float, float]:
    """Joint ``j``'s axis in the world, from its rotation in ``R``."""
    return (R[j, 0, 0] * axes[j, 0] + R[j, 0, 1] * axes[j, 1] + R[j, 0, 2] * axes[j, 2],
            R[j, 1, 0] * axes[j, 0] + R[j, 1, 1] * axes[j, 1] + R[j, 1, 2] * axes[j, 2],
            R[j, 2, 0] * axes[j, 0] + R[j, 2, 1] * axes[j, 1] + R[j, 2, 2] * axes[j, 2])


@compiled
def fk_carries(parents: np.ndarray, joint: int, frame_joint: int) -> bool:
    """Does ``joint`` carry what ``frame_joint`` carries (is it on the way to the base)?"""
    a = frame_joint
    while a > 0 and a != joint:
        a = parents[a]
    return a == joint


@compiled
def fk_sphere_centres(R: np.ndarray, o: np.ndarray, sphere_joint: np.ndarray,
                    sphere_local: np.ndarray, out: np.ndarray) -> None:
    """World centres ``out`` ``(G, 3)`` of spheres placed in their joints' frames."""
    for g in range(sphere_joint.shape[0]):
        out[g, 0], out[g, 1], out[g, 2] = fk_placed(R, o, sphere_joint[g], sphere_local, g)


@compiled
def fk_placed(R: np.ndarray, o: np.ndarray, j: int, local: np.ndarray,
            i: int) -> tuple[float, float, float]:
    """The world position of point ``local[i]``, given in joint ``j``'s frame."""
    return (o[j, 0] + R[j, 0, 0] * local[i, 0] + R[j, 0, 1] * local[i, 1]
            + R[j, 0, 2] * local[i, 2],
            o[j, 1] + R[j, 1, 0] * local[i, 0] + R[j, 1, 1] * local[i, 1]
            + R[j, 1, 2] * local[i, 2],
            o[j, 2] + R[j, 2, 0] * local[i, 0] + R[j, 2, 1] * local[i, 1]
            + R[j, 2, 2] * local[i, 2])


@compiled
def _hand_and_jacobian(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                       frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray,
                       R: np.ndarray, o: np.ndarray, J: np.ndarray
                       ) -> tuple[float, float, float]:
    """:func:`_placements`, and the end-effector point's Jacobian ``J`` ``(3, dof)`` (filled
    in place)."""
    hx, hy, hz = fk_placements(x, parents, rotation, translation, axes, column, frame_parent,
                             frame_offset, sliding, R, o)
    n = parents.shape[0]
    f = frame_parent
    for k in range(J.shape[1]):
        J[0, k] = J[1, k] = J[2, k] = 0.0
    for j in range(1, n):
        if not fk_carries(parents, j, f):  # the point stays where it is
            continue
        zx, zy, zz = fk_axis(R, axes, j)
        k = column[j]
        if sliding.shape[0] > 0 and sliding[j] != 0:  # the point moves along the axis
            J[0, k], J[1, k], J[2, k] = zx, zy, zz
            continue
        dx, dy, dz = hx - o[j, 0], hy - o[j, 1], hz - o[j, 2]
        J[0, k] = zy * dz - zz * dy
        J[1, k] = zz * dx - zx * dz
        J[2, k] = zx * dy - zy * dx
    return hx, hy, hz


@compiled
def _angular_rows(R: np.ndarray, axes: np.ndarray, parents: np.ndarray, column: np.ndarray,
                  f: int, sliding: np.ndarray, J6: np.ndarray) -> None:
    """Rows 3-5 of ``J6``: how each joint turns joint ``f``'s frame, in the world (a joint
    that does not carry the frame does not turn it, nor does a sliding one)."""
    for j in range(1, parents.shape[0]):
        turns = fk_carries(parents, j, f) and not (sliding.shape[0] > 0 and sliding[j] != 0)
        z = fk_axis(R, axes, j) if turns else (0.0, 0.0, 0.0)
        J6[3, column[j]], J6[4, column[j]], J6[5, column[j]] = z


@compiled
def chain_position_ik(seed: np.ndarray, target: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, tolerance: float, max_iterations: int, damping: float,
                      parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                      axes: np.ndarray, column: np.ndarray, frame_parent: int,
                      frame_offset: np.ndarray, sliding: np.ndarray
                      ) -> tuple[np.ndarray, float, int]:
    """:func:`core.model.kinematics.solve_position_ik`'s damped least squares for a chain, step for
    step: ``(x, error, iterations)``."""
    n = parents.shape[0]
    dof = seed.shape[0]
    R, o, J = fk_workspace(n, dof)
    x = np.empty(dof)
    for k in range(dof):
        x[k] = min(max(seed[k], lower[k]), upper[k])
    dx = np.empty(dof)
    for it in range(1, max_iterations + 1):
        hx, hy, hz = _hand_and_jacobian(x, parents, rotation, translation, axes, column,
                                        frame_parent, frame_offset, sliding, R, o, J)
        e0, e1, e2 = target[0] - hx, target[1] - hy, target[2] - hz
        error = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if error <= tolerance:
            return x, error, it
        # (J J^T + damping I) y = e by cofactors, then dx = J^T y.
        a, b01, b02, d, e, f = damping, 0.0, 0.0, damping, 0.0, damping
        for k in range(dof):
            a += J[0, k] * J[0, k]
            b01 += J[0, k] * J[1, k]
            b02 += J[0, k] * J[2, k]
            d += J[1, k] * J[1, k]
            e += J[1, k] * J[2, k]
            f += J[2, k] * J[2, k]
        c00, c01, c02 = d * f - e * e, b02 * e - b01 * f, b01 * e - b02 * d
        c11, c12, c22 = a * f - b02 * b02, b01 * b02 - a * e, a * d - b01 * b01
        det = a * c00 + b01 * c01 + b02 * c02
        y0 = (c00 * e0 + c01 * e1 + c02 * e2) / det
        y1 = (c01 * e0 + c11 * e1 + c12 * e2) / det
        y2 = (c02 * e0 + c12 * e1 + c22 * e2) / det
        step = 0.0
        for k in range(dof):
            dx[k] = J[0, k] * y0 + J[1, k] * y1 + J[2, k] * y2
            step = max(step, abs(dx[k]))
        scale = 0.2 / step if step > 0.2 else 1.0  # the linearisation holds for 0.2 rad
        for k in range(dof):
            x[k] = min(max(x[k] + dx[k] * scale, lower[k]), upper[k])
    error = math.inf
    if max_iterations > 0:  # the error of the last step's result, not of the one before
        hx, hy, hz = _hand_and_jacobian(x, parents, rotation, translation, axes, column,
                                        frame_parent, frame_offset, sliding, R, o, J)
        error = math.sqrt((target[0] - hx) ** 2 + (target[1] - hy) ** 2
                          + (target[2] - hz) ** 2)
    return x, error, max_iterations


@compiled
def chain_position_iks(seeds: np.ndarray, target: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray, tolerance: float, max_iterations: int,
                       damping: float, parents: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                       frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`chain_position_ik` from each row of ``seeds`` ``(m, dof)``, in one call: the
    solutions ``(m, dof)`` and their errors ``(m,)``."""
    out = np.empty_like(seeds)
    errors = np.empty(seeds.shape[0])
    for i in range(seeds.shape[0]):
        x, error, _ = chain_position_ik(seeds[i], target, lower, upper, tolerance,
                                        max_iterations, damping, parents, rotation,
                                        translation, axes, column, frame_parent, frame_offset,
                                        sliding)
        out[i] = x
        errors[i] = error
    return out, errors


@compiled
def chain_null_projector(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                         translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                         frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                         ) -> np.ndarray:
    """``I - J+ J`` ``(dof, dof)`` at ``x``, J the end-effector point's Jacobian: joint
    motions that, to first order, leave the point where it is."""
    R, o, J = fk_workspace(parents.shape[0], x.shape[0])
    _hand_and_jacobian(x, parents, rotation, translation, axes, column, frame_parent,
                       frame_offset, sliding, R, o, J)
    return np.eye(x.shape[0]) - np.linalg.pinv(J) @ J



@compiled
def log3(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis times angle, ``(3,)``) of the rotation matrix ``R``, as
    Pinocchio's ``log3``: series near 0, the diagonal near pi."""
    c = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    theta = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-4:
        return (0.5 + theta * theta / 12.0) * v  # theta / (2 sin theta) by its series
    if theta < math.pi - 1e-3:
        return theta / (2.0 * math.sin(theta)) * v
    # Near pi, sin theta is too small to divide by: the axis from the diagonal,
    # R = c I + (1 - c) a a^T + sin K, its signs from the largest component.
    a = np.empty(3)
    for i in range(3):
        a[i] = math.sqrt(max(0.0, (R[i, i] - c) / (1.0 - c)))
    k = 0
    for i in range(1, 3):
        if a[i] > a[k]:
            k = i
    for i in range(3):
        if i != k:
            a[i] = math.copysign(a[i], R[k, i] + R[i, k])
    if v[k] < 0.0:
        a = -a
    return theta * a


@compiled
def chain_cartesian_line(x0: np.ndarray, target: np.ndarray, lower: np.ndarray,
                         upper: np.ndarray, step_m: float, tolerance: float, iterations: int,
                         frame_rotation: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                         translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                         frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                         ) -> tuple[np.ndarray, bool]:
    """:func:`core.model.kinematics.cartesian_line` for a chain, step for step: the configurations
    ``(m + 1, dof)`` and whether the arm followed the whole line (the rows are then valid)."""
    n = parents.shape[0]
    dof = x0.shape[0]
    R, o, J = fk_workspace(n, dof)
    x = x0.copy()
    f = frame_parent
    hx, hy, hz = fk_placements(x, parents, rotation, translation, axes, column, f,
                             frame_offset, sliding, R, o)
    R0 = R[f] @ frame_rotation
    p0 = np.array([hx, hy, hz])
    length = math.sqrt(np.sum((target - p0) ** 2))
    m = max(1, math.ceil(length / step_m))
    path = np.empty((m + 1, dof))
    path[0] = x
    J6 = np.zeros((6, dof))
    err = np.zeros(6)
    A = np.zeros((6, 6))
    for i in range(1, m + 1):
        p_i = p0 + (i / m) * (target - p0)
        position_error = 0.0
        for it in range(iterations + 1):
            hx, hy, hz = _hand_and_jacobian(x, parents, rotation, translation, axes, column, f,
                                            frame_offset, sliding, R, o, J)
            err[0], err[1], err[2] = p_i[0] - hx, p_i[1] - hy, p_i[2] - hz
            position_error = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
            if it == iterations:
                break
            turn = log3(R0 @ (R[f] @ frame_rotation).T)
            err[3], err[4], err[5] = turn[0], turn[1], turn[2]
            if (position_error < 0.25 * tolerance
                    and math.sqrt(turn[0] ** 2 + turn[1] ** 2 + turn[2] ** 2) < 1e-3):
                break
            # The frame's Jacobian in the world frame at its origin: J (linear), axes.
            J6[:3] = J
            _angular_rows(R, axes, parents, column, f, sliding, J6)
            A[:, :] = J6 @ J6.T
            for r in range(6):
                A[r, r] += 1e-4
            x = np.minimum(np.maximum(x + J6.T @ np.linalg.solve(A, err), lower), upper)
        if position_error > tolerance:
            return path, False
        path[i] = x
    return path, True


@compiled
def _oriented_task(x: np.ndarray, target: np.ndarray, goal_rotation: np.ndarray,
                   tool_axis: np.ndarray, direction: np.ndarray, mode: int,
                   frame_rotation: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                   translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                   frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray,
                   R: np.ndarray, o: np.ndarray, J: np.ndarray, J6: np.ndarray,
                   err: np.ndarray) -> tuple[float, float]:
    """The oriented goal's task at ``x``: its error ``err`` ``(6,)`` (the point's, then the
    rotation vector that turns the tool onto the goal) and Jacobian ``J6`` ``(6, dof)``, both
    in the world frame and filled in place; returns the position error (m) and the angle
    error (rad). ``mode`` 0: the whole rotation ``goal_rotation``; 1: the tool frame's
    ``tool_axis`` along ``direction``, the turn about that axis left out of the task (the
    angular rows are projected off the axis, so the least squares leaves it free)."""
    f = frame_parent
    hx, hy, hz = _hand_and_jacobian(x, parents, rotation, translation, axes, column, f,
                                    frame_offset, sliding, R, o, J)
    err[0], err[1], err[2] = target[0] - hx, target[1] - hy, target[2] - hz
    position_error = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
    tool = R[f] @ frame_rotation
    J6[:3] = J
    _angular_rows(R, axes, parents, column, f, sliding, J6)
    if mode == 0:
        turn = log3(goal_rotation @ tool.T)
        err[3], err[4], err[5] = turn[0], turn[1], turn[2]
        return position_error, math.sqrt(turn[0] ** 2 + turn[1] ** 2 + turn[2] ** 2)
    a = tool @ tool_axis
    c = a[0] * direction[0] + a[1] * direction[1] + a[2] * direction[2]
    w0 = a[1] * direction[2] - a[2] * direction[1]
    w1 = a[2] * direction[0] - a[0] * direction[2]
    w2 = a[0] * direction[1] - a[1] * direction[0]
    s = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    angle = math.atan2(s, c)
    if s > 1e-12:
        scale = angle / s
        err[3], err[4], err[5] = w0 * scale, w1 * scale, w2 * scale
    elif c < 0.0:
        # Pointing the opposite way: turn about any axis square to the tool's.
        px, py, pz = (0.0, -a[2], a[1]) if abs(a[0]) < 0.9 else (-a[2], 0.0, a[0])
        p = math.sqrt(px * px + py * py + pz * pz)
        err[3], err[4], err[5] = angle * px / p, angle * py / p, angle * pz / p
    else:
        err[3] = err[4] = err[5] = 0.0
    # Angular rows (I - a a^T) z: what turns the axis, not what spins about it.
    for k in range(J6.shape[1]):
        along = a[0] * J6[3, k] + a[1] * J6[4, k] + a[2] * J6[5, k]
        J6[3, k] -= along * a[0]
        J6[4, k] -= along * a[1]
        J6[5, k] -= along * a[2]
    return position_error, angle


@compiled
def chain_oriented_ik(seed: np.ndarray, target: np.ndarray, goal_rotation: np.ndarray,
                      tool_axis: np.ndarray, direction: np.ndarray, mode: int,
                      lower: np.ndarray, upper: np.ndarray, tolerance: float,
                      angle_tolerance: float, max_iterations: int, damping: float,
                      frame_rotation: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                      translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                      frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                      ) -> tuple[np.ndarray, float, float, int]:
    """:func:`core.model.kinematics.solve_oriented_ik`'s damped least squares for a chain,
    step for step: ``(x, position error, angle error, iterations)``."""
    n = parents.shape[0]
    dof = seed.shape[0]
    R, o, J = fk_workspace(n, dof)
    J6 = np.zeros((6, dof))
    err = np.zeros(6)
    A = np.zeros((6, 6))
    x = np.empty(dof)
    for k in range(dof):
        x[k] = min(max(seed[k], lower[k]), upper[k])
    for it in range(1, max_iterations + 1):
        error, angle = _oriented_task(x, target, goal_rotation, tool_axis, direction, mode,
                                      frame_rotation, parents, rotation, translation, axes,
                                      column, frame_parent, frame_offset, sliding, R, o, J, J6, err)
        if error <= tolerance and angle <= angle_tolerance:
            return x, error, angle, it
        A[:, :] = J6 @ J6.T
        for r in range(6):
            A[r, r] += damping
        dx = J6.T @ np.linalg.solve(A, err)
        step = 0.0
        for k in range(dof):
            step = max(step, abs(dx[k]))
        scale = 0.2 / step if step > 0.2 else 1.0  # the linearisation holds for 0.2 rad
        for k in range(dof):
            x[k] = min(max(x[k] + dx[k] * scale, lower[k]), upper[k])
    error, angle = math.inf, math.inf
    if max_iterations > 0:  # the errors of the last step's result, not of the one before
        error, angle = _oriented_task(x, target, goal_rotation, tool_axis, direction, mode,
                                      frame_rotation, parents, rotation, translation, axes,
                                      column, frame_parent, frame_offset, sliding, R, o, J, J6, err)
    return x, error, angle, max_iterations


@compiled
def chain_oriented_iks(seeds: np.ndarray, target: np.ndarray, goal_rotation: np.ndarray,
                       tool_axis: np.ndarray, direction: np.ndarray, mode: int,
                       lower: np.ndarray, upper: np.ndarray, tolerance: float,
                       angle_tolerance: float, max_iterations: int, damping: float,
                       frame_rotation: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                       frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`chain_oriented_ik` from each row of ``seeds`` ``(m, dof)``, in one call: the
    solutions ``(m, dof)``, their position errors and angle errors ``(m,)``."""
    out = np.empty_like(seeds)
    errors = np.empty(seeds.shape[0])
    angles = np.empty(seeds.shape[0])
    for i in range(seeds.shape[0]):
        x, error, angle, _ = chain_oriented_ik(
            seeds[i], target, goal_rotation, tool_axis, direction, mode, lower, upper,
            tolerance, angle_tolerance, max_iterations, damping, frame_rotation, parents,
            rotation, translation, axes, column, frame_parent, frame_offset, sliding)
        out[i] = x
        errors[i] = error
        angles[i] = angle
    return out, errors, angles


@compiled
def chain_oriented_null_projector(x: np.ndarray, goal_rotation: np.ndarray,
                                  tool_axis: np.ndarray, direction: np.ndarray, mode: int,
                                  frame_rotation: np.ndarray, parents: np.ndarray,
                                  rotation: np.ndarray, translation: np.ndarray,
                                  axes: np.ndarray, column: np.ndarray, frame_parent: int,
                                  frame_offset: np.ndarray, sliding: np.ndarray) -> np.ndarray:
    """``I - J+ J`` ``(dof, dof)`` at ``x``, J the oriented goal's task Jacobian
    (:func:`_oriented_task`): joint motions that, to first order, keep the tool's point and
    what the goal asks of its orientation."""
    dof = x.shape[0]
    R, o, J = fk_workspace(parents.shape[0], dof)
    J6 = np.zeros((6, dof))
    _oriented_task(x, np.zeros(3), goal_rotation, tool_axis, direction, mode, frame_rotation,
                   parents, rotation, translation, axes, column, frame_parent, frame_offset,
                   sliding, R, o, J, J6, np.zeros(6))
    return np.eye(dof) - np.linalg.pinv(J6) @ J6


@compiled
def chain_hands(X: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray) -> np.ndarray:
    """End-effector positions ``(N, 3)`` at the configurations ``X`` ``(N, dof)``."""
    n = parents.shape[0]
    R, o, _ = fk_workspace(n, X.shape[1])
    out = np.empty((X.shape[0], 3))
    for i in range(X.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = fk_placements(
            X[i], parents, rotation, translation, axes, column, frame_parent, frame_offset,
            sliding, R, o)
    return out


@compiled
def chain_placements(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                     translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                     frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every joint's world rotation ``(njoints, 3, 3)`` and origin ``(njoints, 3)`` at the
    configuration ``x``, and the end-effector point ``(3,)``: what every kernel here builds
    on, for :meth:`core.model.kinematics.Chain.of` to check against Pinocchio."""
    R, o, _ = fk_workspace(parents.shape[0], x.shape[0])
    hx, hy, hz = fk_placements(x, parents, rotation, translation, axes, column, frame_parent,
                             frame_offset, sliding, R, o)
    return R, o, np.array([hx, hy, hz])


def sample_chain() -> tuple[Any, ...]:
    """A one-joint chain in the form :attr:`core.model.kinematics.Chain.arrays` gives, for
    the warm-ups: the argument types the callers use."""
    return (np.array([0, 0], dtype=np.int64), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)),
            np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([0, 0], dtype=np.int64),
            1, np.array([1.0, 0.0, 0.0]), np.array([0, 0], dtype=np.int64))


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    chain = sample_chain()
    chain_position_ik(np.array([0.1]), np.array([0.0, 1.0, 0.0]), np.array([-3.0]),
                      np.array([3.0]), 1e-6, 60, 1e-3, *chain)
    chain_position_iks(np.array([[0.1]]), np.array([0.0, 1.0, 0.0]), np.array([-3.0]),
                       np.array([3.0]), 1e-6, 60, 1e-3, *chain)
    chain_hands(np.array([[0.1]]), *chain)
    chain_null_projector(np.array([0.1]), *chain)
    chain_placements(np.array([0.1]), *chain)
    chain_cartesian_line(np.array([0.1]), np.array([1.0, 0.1, 0.0]), np.array([-3.0]),
                         np.array([3.0]), 0.01, 2e-3, 8, np.eye(3), *chain)
    for mode in (0, 1):
        oriented = (np.eye(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), mode)
        chain_oriented_ik(np.array([0.1]), np.array([0.0, 1.0, 0.0]), *oriented,
                          np.array([-3.0]), np.array([3.0]), 1e-6, 1e-6, 60, 1e-3, np.eye(3),
                          *chain)
        chain_oriented_iks(np.array([[0.1]]), np.array([0.0, 1.0, 0.0]), *oriented,
                           np.array([-3.0]), np.array([3.0]), 1e-6, 1e-6, 60, 1e-3, np.eye(3),
                           *chain)
        chain_oriented_null_projector(np.array([0.1]), *oriented, np.eye(3), *chain)
