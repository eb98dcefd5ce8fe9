"""Compiled loops (Numba) for work that runs many times on a few numbers each: iterations
that NumPy cannot batch, where one Python call per step costs far more than its arithmetic.

Every function here has a plain counterpart it is tested against (the same algorithm, the
same results up to rounding). Compiled code is cached on disk beside this file, or where
``NUMBA_CACHE_DIR`` points, so a process pays the compilation (a second or two) only the
first time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numba import njit

#: Numba's decorator, compiled code cached on disk; typed for the checker as what it gives.
_compiled = cast(Callable[[Callable[..., Any]], Callable[..., Any]], njit(cache=True))

__all__ = ["OCCUPY_BOX", "OCCUPY_CAPSULE", "OCCUPY_CYLINDER", "OCCUPY_SPHERE",
           "brake_reach", "chain_arc", "chain_cartesian_line", "chain_clearance_bound",
           "chain_clearance_bounds", "chain_close_pairs", "chain_hands",
           "chain_null_projector", "chain_placements", "chain_position_ik",
           "chain_position_iks", "chain_single_joint_radii", "chain_speed_bounds",
           "curvature_bound", "eikonal_distance", "energy_costs", "field_corners",
           "field_values", "hand_distance", "log3", "nearest_row_distance",
           "occupy_primitives", "pack_clearance", "push_speed", "time_costs", "warm_up"]


@_compiled
def _workspace(n: int, dof: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Room for a chain's ``n`` joint rotations (the base's the identity) and origins, and
    for an end-effector point's Jacobian."""
    R = np.zeros((n, 3, 3))
    R[0, 0, 0] = R[0, 1, 1] = R[0, 2, 2] = 1.0
    return R, np.zeros((n, 3)), np.zeros((3, dof))


@_compiled
def _placements(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                frame_parent: int, frame_offset: np.ndarray, R: np.ndarray,
                o: np.ndarray) -> tuple[float, float, float]:
    """Forward kinematics of a chain of turning joints (see :class:`core.kinematics.Chain`):
    every joint's world rotation ``R`` and origin ``o`` (filled in place, joint 0 the base)
    and the end-effector point."""
    n = parents.shape[0]
    for j in range(1, n):
        p = parents[j]
        th = x[column[j]]
        s = math.sin(th)
        c = 1.0 - math.cos(th)
        ax, ay, az = axes[j, 0], axes[j, 1], axes[j, 2]
        # The turn about a unit axis a: I + sin K + (1 - cos) K K, K v = a x v.
        t00 = 1.0 + c * (ax * ax - 1.0)
        t01 = -s * az + c * ax * ay
        t02 = s * ay + c * ax * az
        t10 = s * az + c * ay * ax
        t11 = 1.0 + c * (ay * ay - 1.0)
        t12 = -s * ax + c * ay * az
        t20 = -s * ay + c * az * ax
        t21 = s * ax + c * az * ay
        t22 = 1.0 + c * (az * az - 1.0)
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
    f = frame_parent
    hx = (o[f, 0] + R[f, 0, 0] * frame_offset[0] + R[f, 0, 1] * frame_offset[1]
          + R[f, 0, 2] * frame_offset[2])
    hy = (o[f, 1] + R[f, 1, 0] * frame_offset[0] + R[f, 1, 1] * frame_offset[1]
          + R[f, 1, 2] * frame_offset[2])
    hz = (o[f, 2] + R[f, 2, 0] * frame_offset[0] + R[f, 2, 1] * frame_offset[1]
          + R[f, 2, 2] * frame_offset[2])
    return hx, hy, hz


@_compiled
def _axis(R: np.ndarray, axes: np.ndarray, j: int) -> tuple[float, float, float]:
    """Joint ``j``'s axis in the world, from its rotation in ``R``."""
    return (R[j, 0, 0] * axes[j, 0] + R[j, 0, 1] * axes[j, 1] + R[j, 0, 2] * axes[j, 2],
            R[j, 1, 0] * axes[j, 0] + R[j, 1, 1] * axes[j, 1] + R[j, 1, 2] * axes[j, 2],
            R[j, 2, 0] * axes[j, 0] + R[j, 2, 1] * axes[j, 1] + R[j, 2, 2] * axes[j, 2])


@_compiled
def _carries(parents: np.ndarray, joint: int, frame_joint: int) -> bool:
    """Does ``joint`` carry what ``frame_joint`` carries (is it on the way to the base)?"""
    a = frame_joint
    while a > 0 and a != joint:
        a = parents[a]
    return a == joint


@_compiled
def _sphere_centres(R: np.ndarray, o: np.ndarray, sphere_joint: np.ndarray,
                    sphere_local: np.ndarray, out: np.ndarray) -> None:
    """World centres ``out`` ``(G, 3)`` of spheres placed in their joints' frames."""
    for g in range(sphere_joint.shape[0]):
        out[g, 0], out[g, 1], out[g, 2] = _placed(R, o, sphere_joint[g], sphere_local, g)


@_compiled
def _placed(R: np.ndarray, o: np.ndarray, j: int, local: np.ndarray,
            i: int) -> tuple[float, float, float]:
    """The world position of point ``local[i]``, given in joint ``j``'s frame."""
    return (o[j, 0] + R[j, 0, 0] * local[i, 0] + R[j, 0, 1] * local[i, 1]
            + R[j, 0, 2] * local[i, 2],
            o[j, 1] + R[j, 1, 0] * local[i, 0] + R[j, 1, 1] * local[i, 1]
            + R[j, 1, 2] * local[i, 2],
            o[j, 2] + R[j, 2, 0] * local[i, 0] + R[j, 2, 1] * local[i, 1]
            + R[j, 2, 2] * local[i, 2])


@_compiled
def _hand_and_jacobian(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                       frame_parent: int, frame_offset: np.ndarray, R: np.ndarray,
                       o: np.ndarray, J: np.ndarray) -> tuple[float, float, float]:
    """:func:`_placements`, and the end-effector point's Jacobian ``J`` ``(3, dof)`` (filled
    in place)."""
    hx, hy, hz = _placements(x, parents, rotation, translation, axes, column, frame_parent,
                             frame_offset, R, o)
    n = parents.shape[0]
    f = frame_parent
    for k in range(J.shape[1]):
        J[0, k] = J[1, k] = J[2, k] = 0.0
    for j in range(1, n):
        if not _carries(parents, j, f):  # the point stays where it is
            continue
        zx, zy, zz = _axis(R, axes, j)
        dx, dy, dz = hx - o[j, 0], hy - o[j, 1], hz - o[j, 2]
        k = column[j]
        J[0, k] = zy * dz - zz * dy
        J[1, k] = zz * dx - zx * dz
        J[2, k] = zx * dy - zy * dx
    return hx, hy, hz


@_compiled
def chain_position_ik(seed: np.ndarray, target: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, tolerance: float, max_iterations: int, damping: float,
                      parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                      axes: np.ndarray, column: np.ndarray, frame_parent: int,
                      frame_offset: np.ndarray) -> tuple[np.ndarray, float, int]:
    """:func:`core.kinematics.solve_position_ik`'s damped least squares for a chain, step for
    step: ``(x, error, iterations)``."""
    n = parents.shape[0]
    dof = seed.shape[0]
    R, o, J = _workspace(n, dof)
    x = np.empty(dof)
    for k in range(dof):
        x[k] = min(max(seed[k], lower[k]), upper[k])
    dx = np.empty(dof)
    for it in range(1, max_iterations + 1):
        hx, hy, hz = _hand_and_jacobian(x, parents, rotation, translation, axes, column,
                                        frame_parent, frame_offset, R, o, J)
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
                                        frame_parent, frame_offset, R, o, J)
        error = math.sqrt((target[0] - hx) ** 2 + (target[1] - hy) ** 2
                          + (target[2] - hz) ** 2)
    return x, error, max_iterations


@_compiled
def chain_position_iks(seeds: np.ndarray, target: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray, tolerance: float, max_iterations: int,
                       damping: float, parents: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                       frame_parent: int, frame_offset: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`chain_position_ik` from each row of ``seeds`` ``(m, dof)``, in one call: the
    solutions ``(m, dof)`` and their errors ``(m,)``."""
    out = np.empty_like(seeds)
    errors = np.empty(seeds.shape[0])
    for i in range(seeds.shape[0]):
        x, error, _ = chain_position_ik(seeds[i], target, lower, upper, tolerance,
                                        max_iterations, damping, parents, rotation,
                                        translation, axes, column, frame_parent, frame_offset)
        out[i] = x
        errors[i] = error
    return out, errors


@_compiled
def chain_null_projector(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                         translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                         frame_parent: int, frame_offset: np.ndarray) -> np.ndarray:
    """``I - J+ J`` ``(dof, dof)`` at ``x``, J the end-effector point's Jacobian: joint
    motions that, to first order, leave the point where it is."""
    R, o, J = _workspace(parents.shape[0], x.shape[0])
    _hand_and_jacobian(x, parents, rotation, translation, axes, column, frame_parent,
                       frame_offset, R, o, J)
    return np.eye(x.shape[0]) - np.linalg.pinv(J) @ J


@_compiled
def hand_distance(hx: float, hy: float, hz: float, goal: np.ndarray) -> float:
    """|h - goal| for the point ``h = (hx, hy, hz)``, summed in the order of
    :class:`core.heuristics.StraightLine` (so the same to the last bit)."""
    dx, dy, dz = hx - goal[0], hy - goal[1], hz - goal[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@_compiled
def nearest_row_distance(rows: np.ndarray, n: int, x: np.ndarray) -> float:
    """The least max-norm distance from ``x`` to the first ``n`` rows (infinite if none)."""
    best = math.inf
    for i in range(n):
        d = 0.0
        for k in range(x.shape[0]):
            d = max(d, abs(rows[i, k] - x[k]))
        best = min(best, d)
    return best


@_compiled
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


@_compiled
def chain_cartesian_line(x0: np.ndarray, target: np.ndarray, lower: np.ndarray,
                         upper: np.ndarray, step_m: float, tolerance: float, iterations: int,
                         frame_rotation: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                         translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                         frame_parent: int, frame_offset: np.ndarray
                         ) -> tuple[np.ndarray, bool]:
    """:func:`core.kinematics.cartesian_line` for a chain, step for step: the configurations
    ``(m + 1, dof)`` and whether the arm followed the whole line (the rows are then valid)."""
    n = parents.shape[0]
    dof = x0.shape[0]
    R, o, J = _workspace(n, dof)
    x = x0.copy()
    f = frame_parent
    hx, hy, hz = _placements(x, parents, rotation, translation, axes, column, f,
                             frame_offset, R, o)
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
                                            frame_offset, R, o, J)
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
            for j in range(1, n):
                k = column[j]
                # Joints that do not carry the frame do not turn it.
                z = _axis(R, axes, j) if _carries(parents, j, f) else (0.0, 0.0, 0.0)
                J6[3, k], J6[4, k], J6[5, k] = z
            A[:, :] = J6 @ J6.T
            for r in range(6):
                A[r, r] += 1e-4
            x = np.minimum(np.maximum(x + J6.T @ np.linalg.solve(A, err), lower), upper)
        if position_error > tolerance:
            return path, False
        path[i] = x
    return path, True


@_compiled
def chain_hands(X: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                frame_parent: int, frame_offset: np.ndarray) -> np.ndarray:
    """End-effector positions ``(N, 3)`` at the configurations ``X`` ``(N, dof)``."""
    n = parents.shape[0]
    R, o, _ = _workspace(n, X.shape[1])
    out = np.empty((X.shape[0], 3))
    for i in range(X.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _placements(
            X[i], parents, rotation, translation, axes, column, frame_parent, frame_offset, R, o)
    return out


@_compiled
def chain_placements(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                     translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                     frame_parent: int, frame_offset: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every joint's world rotation ``(njoints, 3, 3)`` and origin ``(njoints, 3)`` at the
    configuration ``x``, and the end-effector point ``(3,)``: what every kernel here builds
    on, for :meth:`core.kinematics.Chain.of` to check against Pinocchio."""
    R, o, _ = _workspace(parents.shape[0], x.shape[0])
    hx, hy, hz = _placements(x, parents, rotation, translation, axes, column, frame_parent,
                             frame_offset, R, o)
    return R, o, np.array([hx, hy, hz])


@_compiled
def field_values(P: np.ndarray, cells: np.ndarray, origin: np.ndarray, voxel: float,
                 goal: np.ndarray, penalty: float) -> np.ndarray:
    """:class:`core.heuristics.ObstacleAwareDistance` at the points ``P`` ``(N, 3)``: the
    trilinear blend of the corner values ``cells`` ``(nx - 1, ny - 1, nz - 1, 8)`` (in (dx,
    dy, dz) binary order) of the voxel-centred grid from ``origin``; off the grid, the
    straight distance to ``goal`` plus ``penalty``."""
    out = np.empty(P.shape[0])
    for i in range(P.shape[0]):
        ux = (P[i, 0] - origin[0]) / voxel - 0.5
        uy = (P[i, 1] - origin[1]) / voxel - 0.5
        uz = (P[i, 2] - origin[2]) / voxel - 0.5
        ix, iy, iz = math.floor(ux), math.floor(uy), math.floor(uz)
        if not (0 <= ix < cells.shape[0] and 0 <= iy < cells.shape[1]
                and 0 <= iz < cells.shape[2]):
            dx, dy, dz = P[i, 0] - goal[0], P[i, 1] - goal[1], P[i, 2] - goal[2]
            out[i] = math.sqrt(dx * dx + dy * dy + dz * dz) + penalty
            continue
        c = cells[ix, iy, iz]
        fx, fy, fz = ux - ix, uy - iy, uz - iz
        c00 = c[0] * (1 - fx) + c[4] * fx
        c01 = c[1] * (1 - fx) + c[5] * fx
        c10 = c[2] * (1 - fx) + c[6] * fx
        c11 = c[3] * (1 - fx) + c[7] * fx
        c0 = c00 * (1 - fy) + c10 * fy
        c1 = c01 * (1 - fy) + c11 * fy
        out[i] = c0 * (1 - fz) + c1 * fz
    return out


@_compiled
def _eikonal_update(ax: float, ay: float, az: float, h: float) -> float:
    """The first-order upwind solution u of |grad u| = 1 at a cell whose smallest neighbour
    values along x, y and z are ``ax``, ``ay``, ``az`` (inf: none), cell edge ``h``."""
    if ax > ay:
        ax, ay = ay, ax
    if ay > az:
        ay, az = az, ay
    if ax > ay:
        ax, ay = ay, ax
    u = ax + h
    if u > ay:  # two axes: (u - ax)^2 + (u - ay)^2 = h^2
        s = ax + ay
        u = 0.5 * (s + math.sqrt(2.0 * h * h - (ax - ay) * (ax - ay)))
        if u > az:  # all three
            s += az
            q = ax * ax + ay * ay + az * az - h * h
            u = (s + math.sqrt(max(0.0, s * s - 3.0 * q))) / 3.0
    return u


@_compiled
def eikonal_distance(blocked: np.ndarray, goal: np.ndarray, h: float) -> np.ndarray:
    """Shortest-path distance over the voxel grid ``blocked`` ``(nx, ny, nz)`` (True: an
    obstacle) from the cell ``goal`` (3 indices), edge ``h``: the first-order upwind
    discretisation of the Eikonal equation, solved by the fast iterative method (a list of
    active cells updated until each agrees with its neighbours; a cell whose value drops
    wakes its neighbours). It reaches the same values as first-order fast marching (scikit-fmm
    with ``order=1``, the goal the only cell with phi < 0: its free face neighbours start at
    h / 2) without a heap, whose mispredicted branches cost most of fast marching's time here.
    The goal reads 0; blocked cells and cells no free path reaches read inf."""
    nx, ny, nz = blocked.shape
    Y, Z = ny + 2, nz + 2
    n = (nx + 2) * Y * Z
    # A border of inf around the grid, so no neighbour needs a bounds check.
    d = np.full(n, np.inf)
    fixed = np.ones(n, dtype=np.bool_)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                fixed[((i + 1) * Y + j + 1) * Z + k + 1] = blocked[i, j, k]
    sx, sy = Y * Z, Z
    g = ((goal[0] + 1) * Y + goal[1] + 1) * Z + goal[2] + 1
    d[g] = 0.0
    fixed[g] = True
    steps = np.array([sx, -sx, sy, -sy, 1, -1])
    first = np.zeros(6, dtype=np.int64)
    m = 0
    for a in range(6):
        c = g + steps[a]
        if not fixed[c]:
            d[c] = 0.5 * h
            fixed[c] = True
            first[m] = c
            m += 1
    active = np.zeros(n, dtype=np.bool_)
    current = np.empty(n, dtype=np.int64)
    following = np.empty(n, dtype=np.int64)
    count = 0
    for t in range(m):
        for a in range(6):
            e = first[t] + steps[a]
            if not fixed[e] and not active[e]:
                active[e] = True
                current[count] = e
                count += 1
    while count > 0:
        kept = 0
        for t in range(count):
            c = current[t]
            old = d[c]
            u = _eikonal_update(min(d[c - sx], d[c + sx]), min(d[c - sy], d[c + sy]),
                                min(d[c - 1], d[c + 1]), h)
            if u < old:
                d[c] = u
            if old - u > 1e-13 * (1.0 + u):  # still dropping: update it again
                following[kept] = c
                kept += 1
                continue
            active[c] = False
            for a in range(6):
                e = c + steps[a]
                if fixed[e] or active[e]:
                    continue
                v = _eikonal_update(min(d[e - sx], d[e + sx]), min(d[e - sy], d[e + sy]),
                                    min(d[e - 1], d[e + 1]), h)
                if v < d[e]:
                    d[e] = v
                    active[e] = True
                    following[kept] = e
                    kept += 1
        current, following = following, current
        count = kept
    out = np.empty((nx, ny, nz))
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                out[i, j, k] = d[((i + 1) * Y + j + 1) * Z + k + 1]
    return out


#: Primitive kinds of :func:`occupy_primitives`.
OCCUPY_BOX, OCCUPY_SPHERE, OCCUPY_CYLINDER, OCCUPY_CAPSULE = 0, 1, 2, 3


@_compiled
def occupy_primitives(occ: np.ndarray, origin: np.ndarray, voxel: float, kind: np.ndarray,
                      R: np.ndarray, t: np.ndarray, limits: np.ndarray,
                      reach: np.ndarray) -> None:
    """Marks in ``occ`` the voxels whose centres (``origin + (i + 0.5) voxel``) lie in any of
    the primitives ``kind`` ``(K,)`` at rotations ``R`` ``(K, 3, 3)`` and positions ``t``
    ``(K, 3)``, already grown by the padding: ``limits[p]`` holds a box's three half sides, or
    a sphere's, cylinder's or capsule's squared radius (then a cylinder's or capsule's half
    length). Each is tested over the block of voxels within ``reach[p]`` ``(3,)`` of its
    position along each axis (the half sides of its world box, padding included), one voxel
    more on every side: the test itself decides, so rounding in the block cannot drop a
    voxel."""
    n = occ.shape
    for p in range(kind.shape[0]):
        lo = np.empty(3, dtype=np.int64)
        hi = np.empty(3, dtype=np.int64)
        for a in range(3):
            lo[a] = max(math.floor((t[p, a] - reach[p, a] - origin[a]) / voxel) - 1, 0)
            hi[a] = min(math.ceil((t[p, a] + reach[p, a] - origin[a]) / voxel) + 1, n[a])
        for i in range(lo[0], hi[0]):
            gx = origin[0] + (i + 0.5) * voxel - t[p, 0]
            for j in range(lo[1], hi[1]):
                gy = origin[1] + (j + 0.5) * voxel - t[p, 1]
                for k in range(lo[2], hi[2]):
                    gz = origin[2] + (k + 0.5) * voxel - t[p, 2]
                    # Into the primitive's frame: the rows of R^T.
                    px = gx * R[p, 0, 0] + gy * R[p, 1, 0] + gz * R[p, 2, 0]
                    py = gx * R[p, 0, 1] + gy * R[p, 1, 1] + gz * R[p, 2, 1]
                    pz = gx * R[p, 0, 2] + gy * R[p, 1, 2] + gz * R[p, 2, 2]
                    c = kind[p]
                    if c == 0:
                        inside = (abs(px) <= limits[p, 0] and abs(py) <= limits[p, 1]
                                  and abs(pz) <= limits[p, 2])
                    elif c == 1:
                        inside = px * px + py * py + pz * pz <= limits[p, 0]
                    elif c == 2:
                        inside = px * px + py * py <= limits[p, 0] and abs(pz) <= limits[p, 1]
                    else:
                        z = min(max(pz, -limits[p, 1]), limits[p, 1])
                        inside = px * px + py * py + (pz - z) * (pz - z) <= limits[p, 0]
                    if inside:
                        occ[i, j, k] = True


@_compiled
def field_corners(field: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """What :class:`core.heuristics.ObstacleAwareDistance` keeps of the marched ``field``
    ``(nx, ny, nz)`` (inf where blocked or unreached): the penalty (the largest finite value
    plus one metre; one metre with none), the field with that penalty where it was inf, and
    the corner values of every interpolation cell ``(nx - 1, ny - 1, nz - 1, 8)``, in (dx,
    dy, dz) binary order."""
    nx, ny, nz = field.shape
    largest = -math.inf
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                v = field[i, j, k]
                if v != math.inf and v > largest:
                    largest = v
    penalty = (largest if largest > -math.inf else 0.0) + 1.0
    filled = np.empty((nx, ny, nz))
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                v = field[i, j, k]
                filled[i, j, k] = v if v != math.inf else penalty
    cells = np.empty((max(nx - 1, 0), max(ny - 1, 0), max(nz - 1, 0), 8))
    for i in range(nx - 1):
        for j in range(ny - 1):
            for k in range(nz - 1):
                for c in range(8):
                    cells[i, j, k, c] = filled[i + (c >> 2), j + ((c >> 1) & 1), k + (c & 1)]
    return penalty, filled, cells


@_compiled
def chain_single_joint_radii(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                             translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                             frame_parent: int, frame_offset: np.ndarray,
                             sphere_joint: np.ndarray, sphere_local: np.ndarray,
                             sphere_radius: np.ndarray, carried: np.ndarray) -> np.ndarray:
    """:meth:`core.collision.CollisionWorld.single_joint_radii` for a chain: per joint k,
    the largest distance from its axis of any bounding sphere it carries (centre's distance
    plus radius; spheres by joint ``sphere_joint``, centre ``sphere_local`` in that joint's
    frame; ``carried[k, g]``), ``(dof,)``."""
    n = parents.shape[0]
    dof = x.shape[0]
    R, o, _ = _workspace(n, dof)
    _placements(x, parents, rotation, translation, axes, column, frame_parent, frame_offset,
                R, o)
    G = sphere_joint.shape[0]
    centres = np.empty((G, 3))
    _sphere_centres(R, o, sphere_joint, sphere_local, centres)
    out = np.zeros(dof)
    for j in range(1, n):
        k = j - 1
        zx, zy, zz = _axis(R, axes, j)
        turn = math.sqrt(zx * zx + zy * zy + zz * zz)
        for g in range(G):
            if not carried[k, g]:
                continue
            dx, dy, dz = centres[g, 0] - o[j, 0], centres[g, 1] - o[j, 1], centres[g, 2] - o[j, 2]
            cx, cy, cz = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
            bound = math.sqrt(cx * cx + cy * cy + cz * cz) + turn * sphere_radius[g]
            if bound > out[k]:
                out[k] = bound
    return out


@_compiled
def chain_speed_bounds(Y: np.ndarray, at: np.ndarray, rates: np.ndarray, with_env: bool,
                       parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                       axes: np.ndarray, column: np.ndarray, frame_parent: int,
                       frame_offset: np.ndarray, sphere_joint: np.ndarray,
                       sphere_local: np.ndarray, sphere_radius: np.ndarray,
                       carried: np.ndarray, self_cols: np.ndarray) -> np.ndarray:
    """:meth:`core.collision.CollisionWorld._speed_bounds` for a chain: at configuration
    ``Y[at[i]]`` with the joints moving at ``rates[i]``, a bound on every robot point's speed
    (``with_env``) and on every self pair's mover relative to the other geometry, ``(N,)``.

    A geometry's twist is the sum over the joints carrying it of rate times (o x z, z) (a
    turn about the axis z through o, linear part at the world origin); within its bounding
    sphere (centre c, radius r) a point moves at most ``|v + w x c| + r |w|``. Self pairs
    use the difference of the two twists; column G of ``self_cols`` is the base (no twist).
    """
    n = parents.shape[0]
    dof = Y.shape[1]
    G = sphere_joint.shape[0]
    R, o, _ = _workspace(n, dof)
    centres = np.zeros((Y.shape[0], G, 3))
    lin = np.zeros((Y.shape[0], dof, 3))  # per joint: o x z, and the axis z
    ang = np.zeros((Y.shape[0], dof, 3))
    for m in range(Y.shape[0]):
        _placements(Y[m], parents, rotation, translation, axes, column, frame_parent,
                    frame_offset, R, o)
        _sphere_centres(R, o, sphere_joint, sphere_local, centres[m])
        for j in range(1, n):
            k = j - 1
            zx, zy, zz = _axis(R, axes, j)
            ang[m, k, 0], ang[m, k, 1], ang[m, k, 2] = zx, zy, zz
            lin[m, k, 0] = o[j, 1] * zz - o[j, 2] * zy
            lin[m, k, 1] = o[j, 2] * zx - o[j, 0] * zz
            lin[m, k, 2] = o[j, 0] * zy - o[j, 1] * zx
    out = np.zeros(at.shape[0])
    v = np.zeros((G + 1, 3))
    w = np.zeros((G + 1, 3))
    for i in range(at.shape[0]):
        m = at[i]
        v[:, :] = 0.0
        w[:, :] = 0.0
        for g in range(G):
            for k in range(dof):
                if carried[k, g]:
                    d = rates[i, k]
                    for r in range(3):
                        v[g, r] += d * lin[m, k, r]
                        w[g, r] += d * ang[m, k, r]
        best = 0.0
        if with_env:
            for g in range(G):
                c = centres[m, g]
                px = v[g, 0] + w[g, 1] * c[2] - w[g, 2] * c[1]
                py = v[g, 1] + w[g, 2] * c[0] - w[g, 0] * c[2]
                pz = v[g, 2] + w[g, 0] * c[1] - w[g, 1] * c[0]
                speed = (math.sqrt(px * px + py * py + pz * pz) + sphere_radius[g]
                         * math.sqrt(w[g, 0] ** 2 + w[g, 1] ** 2 + w[g, 2] ** 2))
                if speed > best:
                    best = speed
        for q in range(self_cols.shape[0]):
            a, b = self_cols[q, 0], self_cols[q, 1]
            dvx, dvy, dvz = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1], v[b, 2] - v[a, 2]
            dwx, dwy, dwz = w[b, 0] - w[a, 0], w[b, 1] - w[a, 1], w[b, 2] - w[a, 2]
            cx = cy = cz = rb = 0.0
            if b < G:
                cx, cy, cz = centres[m, b, 0], centres[m, b, 1], centres[m, b, 2]
                rb = sphere_radius[b]
            px = dvx + dwy * cz - dwz * cy
            py = dvy + dwz * cx - dwx * cz
            pz = dvz + dwx * cy - dwy * cx
            speed = (math.sqrt(px * px + py * py + pz * pz)
                     + rb * math.sqrt(dwx * dwx + dwy * dwy + dwz * dwz))
            if speed > best:
                best = speed
        out[i] = best
    return out


@_compiled
def _small_sum(a: np.ndarray) -> float:
    """``np.sum`` of a short vector (up to 128 entries), term for term as NumPy adds them:
    in order below 8 entries, else in eight interleaved partial sums paired at the end."""
    n = a.shape[0]
    if n < 8:
        total = 0.0
        for i in range(n):
            total += a[i]
        return total
    r = a[:8].copy()
    i = 8
    while i + 8 <= n:
        for k in range(8):
            r[k] += a[i + k]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += a[i]
        i += 1
    return total


@_compiled
def curvature_bound(rates: np.ndarray, motion_radii: np.ndarray) -> float:
    """A bound on how fast any of :func:`chain_speed_bounds`' speeds can change along the
    straight motion at ``rates`` (per unit of its parameter, squared).

    A point p carried by turning joints j (axis z_j through o_j, ``|p - o_j| <= R_j``, the
    world's ``motion_radii``) moves at ``sum_j d_j z_j x (p - o_j)``; differentiating, each
    axis turns with the joints before it and ``p - o_j`` changes with those and the joints
    after, so the acceleration is at most
    ``sum_j |d_j| (2 R_j sum_{i<j} |d_i| + sum_{i>=j} |d_i| R_i)``. A self pair's relative
    motion is that of the joints between the two, so no larger. Summed as NumPy would
    (:func:`_small_sum`), so the plain statement in the tests gives the same bits."""
    dof = rates.shape[0]
    a = np.abs(rates)
    before = np.empty(dof)
    running = 0.0
    for j in range(dof):
        running += a[j]
        before[j] = running - a[j]
    after = np.empty(dof)
    running = 0.0
    for j in range(dof - 1, -1, -1):
        running += a[j] * motion_radii[j]
        after[j] = running
    terms = np.empty(dof)
    for j in range(dof):
        terms[j] = a[j] * (2.0 * motion_radii[j] * before[j] + after[j])
    return _small_sum(terms)


@_compiled
def chain_arc(X: np.ndarray, loose: np.ndarray, tight: np.ndarray, motion_radii: np.ndarray,
              with_env: bool, parents: np.ndarray, rotation: np.ndarray,
              translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
              frame_parent: int, frame_offset: np.ndarray, sphere_joint: np.ndarray,
              sphere_local: np.ndarray, sphere_radius: np.ndarray, carried: np.ndarray,
              self_cols: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`core.collision.CollisionWorld._arc` on a chain, operation for operation: the
    rows ``Y``, the displacement bound at each and each row's fractional index in ``X``."""
    n_seg, dof = X.shape[0] - 1, X.shape[1]
    pieces = np.zeros(n_seg, dtype=np.int64)
    curvature = np.zeros(n_seg)
    n_rows, n_at = 1, 0
    for i in range(n_seg):
        if tight[i]:
            curvature[i] = curvature_bound(X[i + 1] - X[i], motion_radii)
            pieces[i] = min(24, max(1, math.ceil(8.0 * curvature[i] / loose[i])))
            n_rows += pieces[i]
            n_at += pieces[i] + 1
        else:
            n_rows += 1
    # The speeds' places: the rows of X (each once) and the points inside tight segments.
    configs = np.empty((n_at, dof))
    known = np.full(n_seg + 1, -1, dtype=np.int64)
    at = np.empty(n_at, dtype=np.int64)
    rates = np.empty((n_at, dof))
    first = np.zeros(n_seg, dtype=np.int64)
    n_conf, m = 0, 0
    for i in range(n_seg):
        if not tight[i]:
            continue
        d = X[i + 1] - X[i]
        p = pieces[i]
        first[i] = m
        for j in range(p + 1):
            if j == 0 or j == p:
                row = i if j == 0 else i + 1
                if known[row] < 0:
                    known[row] = n_conf
                    configs[n_conf] = X[row]
                    n_conf += 1
                at[m] = known[row]
            else:
                configs[n_conf] = X[i] + (j / p) * d
                at[m] = n_conf
                n_conf += 1
            rates[m] = d
            m += 1
    u = chain_speed_bounds(configs[:n_conf], at, rates, with_env, parents, rotation,
                           translation, axes, column, frame_parent, frame_offset,
                           sphere_joint, sphere_local, sphere_radius, carried, self_cols)
    Y = np.empty((n_rows, dof))
    arc = np.empty(n_rows)
    where = np.empty(n_rows)
    Y[0] = X[0]
    arc[0] = 0.0
    where[0] = 0.0
    total = 0.0
    r = 1
    for i in range(n_seg):
        if not tight[i]:
            total += loose[i]
            Y[r] = X[i + 1]
            where[r] = i + 1
            arc[r] = total
            r += 1
            continue
        p = pieces[i]
        d = X[i + 1] - X[i]
        running = 0.0
        for j in range(p):
            speed0, speed1 = u[first[i] + j], u[first[i] + j + 1]
            running += min(loose[i], 0.5 * (speed0 + speed1 + curvature[i] / p))
            f = (j + 1) / p
            Y[r] = X[i] + f * d
            where[r] = i + f
            arc[r] = total + running / p
            r += 1
        total = arc[r - 1]
    return Y, arc, where


@_compiled
def _primitive_distance(lx: float, ly: float, lz: float, kind: int, s0: float, s1: float,
                        s2: float) -> float:
    """Distance from the point ``(lx, ly, lz)``, in an obstacle primitive's own frame, to the
    primitive (see :class:`core.spheres.ObstaclePrimitives`: kind and sizes); zero or less
    inside it."""
    if kind == 0:  # box
        qx, qy, qz = abs(lx) - s0, abs(ly) - s1, abs(lz) - s2
        if qx <= 0.0 and qy <= 0.0 and qz <= 0.0:
            return max(qx, max(qy, qz))
        qx, qy, qz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        return math.sqrt(qx * qx + qy * qy + qz * qz)
    if kind == 1:  # sphere
        return math.sqrt(lx * lx + ly * ly + lz * lz) - s0
    if kind == 2:  # cylinder along local z
        radial = math.sqrt(lx * lx + ly * ly) - s0
        axial = abs(lz) - s1
        if radial <= 0.0 and axial <= 0.0:
            return max(radial, axial)
        radial, axial = max(radial, 0.0), max(axial, 0.0)
        return math.sqrt(radial * radial + axial * axial)
    # capsule along local z
    z = max(-s1, min(s1, lz))
    return math.sqrt(lx * lx + ly * ly + (lz - z) * (lz - z)) - s0


@_compiled
def _clearance_bound(x: np.ndarray, R: np.ndarray, o: np.ndarray, gc: np.ndarray,
                     views: Any, margin: float, self_scale: float, cap: float,
                     floor: float) -> float:
    """A lower bound on the clearance at ``x``, as
    ``min(cap, env - margin, self_scale * self)``: ``env`` the smallest distance from a
    ``moving`` robot geometry to an obstacle, ``self`` the smallest distance within a pair of
    ``self_pairs`` (geometry numbers), both bounded by spheres that hold the geometries
    (:mod:`core.spheres`). Returns as soon as the bound is below ``floor``. The arrays come
    as :func:`_unpack_clearance`'s ``views`` (a chain's arrays, then the rest in the order
    named here); ``R``, ``o`` and ``gc`` ``(G, 3)``: room for the placements and the
    geometries' centres (:func:`_clearance_workspace`)."""
    return _pair_bounds(x, R, o, gc, views, margin, self_scale, cap, floor,
                        np.empty(0, dtype=np.int64), np.empty(0))[0]


@_compiled
def _pair_bounds(x: np.ndarray, R: np.ndarray, o: np.ndarray, gc: np.ndarray, views: Any,
                 margin: float, self_scale: float, cap: float, floor: float,
                 pair: np.ndarray, bound: np.ndarray) -> tuple[float, int]:
    """The spheres' bounds at ``x``, per pair of geometries: with ``pair`` empty, their
    smallest, at most ``cap`` (:func:`_clearance_bound`), stopping once below ``floor``; else
    every pair whose bound is below ``cap`` goes into ``pair`` (its number: the self pairs
    first, in ``self_pairs`` order, then moving geometry ``a`` against obstacle ``k`` as
    ``n_self + k * M + a``) and its bound into ``bound``. Returns the smallest bound (or
    ``cap``) and how many pairs went in.

    Each geometry has a sphere around all of its own (joint ``geom_joint``, centre
    ``geom_local`` in that joint's frame, radius ``geom_radius``), which skips pairs that
    cannot go below the smallest bound so far (or ``cap``, when listing); its own spheres are
    ``geom_first[g]:geom_first[g + 1]`` of ``sphere_local`` and ``sphere_radius``. (One loop
    for both uses: a call per pair would cost more than the pair's bound.)"""
    (parents, column, frame_parent, geom_joint, geom_first, moving, ob_kind, self_pairs,
     rotation, translation, axes, frame_offset, geom_local, geom_radius, sphere_local,
     sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius) = views
    _placements(x, parents, rotation, translation, axes, column, frame_parent, frame_offset,
                R, o)
    _sphere_centres(R, o, geom_joint, geom_local, gc)
    listing = pair.shape[0] > 0
    n_self, M = self_pairs.shape[0], moving.shape[0]
    best = cap
    n = 0
    for a in range(M):
        g = moving[a]
        j = geom_joint[g]
        for k in range(ob_kind.shape[0]):
            limit = cap if listing else best
            dx, dy, dz = gc[g, 0] - ob_centre[k, 0], gc[g, 1] - ob_centre[k, 1], \
                gc[g, 2] - ob_centre[k, 2]
            if math.sqrt(dx * dx + dy * dy + dz * dz) - geom_radius[g] - ob_radius[k] \
                    - margin >= limit:
                continue
            for s in range(geom_first[g], geom_first[g + 1]):
                c0, c1, c2 = _placed(R, o, j, sphere_local, s)
                d0 = c0 - ob_position[k, 0]
                d1 = c1 - ob_position[k, 1]
                d2 = c2 - ob_position[k, 2]
                d = _primitive_distance(  # in the shape's frame: R^T d
                    ob_rotation[k, 0, 0] * d0 + ob_rotation[k, 1, 0] * d1
                    + ob_rotation[k, 2, 0] * d2,
                    ob_rotation[k, 0, 1] * d0 + ob_rotation[k, 1, 1] * d1
                    + ob_rotation[k, 2, 1] * d2,
                    ob_rotation[k, 0, 2] * d0 + ob_rotation[k, 1, 2] * d1
                    + ob_rotation[k, 2, 2] * d2,
                    ob_kind[k], ob_size[k, 0], ob_size[k, 1], ob_size[k, 2]
                ) - sphere_radius[s] - margin
                if d < limit:
                    limit = d
                    if not listing and d < floor:
                        return d, 0
            if listing and limit < cap:
                pair[n], bound[n] = n_self + k * M + a, limit
                n += 1
            best = min(best, limit)
    for q in range(n_self):
        limit = cap if listing else best
        a, b = self_pairs[q, 0], self_pairs[q, 1]
        dx, dy, dz = gc[a, 0] - gc[b, 0], gc[a, 1] - gc[b, 1], gc[a, 2] - gc[b, 2]
        if self_scale * (math.sqrt(dx * dx + dy * dy + dz * dz) - geom_radius[a]
                         - geom_radius[b]) >= limit:
            continue
        ja, jb = geom_joint[a], geom_joint[b]
        for s in range(geom_first[a], geom_first[a + 1]):
            a0, a1, a2 = _placed(R, o, ja, sphere_local, s)
            for t in range(geom_first[b], geom_first[b + 1]):
                b0, b1, b2 = _placed(R, o, jb, sphere_local, t)
                d = self_scale * (math.sqrt((a0 - b0) ** 2 + (a1 - b1) ** 2 + (a2 - b2) ** 2)
                                  - sphere_radius[s] - sphere_radius[t])
                if d < limit:
                    limit = d
                    if not listing and d < floor:
                        return d, 0
        if listing and limit < cap:
            pair[n], bound[n] = q, limit
            n += 1
        best = min(best, limit)
    return best, n


@_compiled
def chain_close_pairs(x: np.ndarray, cap: float, ints: np.ndarray, floats: np.ndarray,
                      margin: float, self_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The pairs the spheres cannot keep ``cap`` apart at ``x`` (numbered as in
    :func:`_pair_bounds`, which is also how :class:`core.collision.CollisionWorld` orders its
    collision pairs) and their bounds, smallest first: every pair left out is at least
    ``cap`` apart (less ``margin``; self pairs times ``self_scale``)."""
    views = _unpack_clearance(ints, floats)
    R, o, gc = _clearance_workspace(views, x.shape[0])
    size = views[7].shape[0] + views[5].shape[0] * views[6].shape[0]
    pair = np.empty(max(size, 1), dtype=np.int64)
    bound = np.empty(max(size, 1))
    _, n = _pair_bounds(x, R, o, gc, views, margin, self_scale, cap, -math.inf, pair, bound)
    order = np.argsort(bound[:n], kind="mergesort")
    return pair[:n][order], bound[:n][order]


@_compiled
def _clearance_workspace(views: Any, dof: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Room for :func:`_clearance_bound`: placements and the geometries' centres."""
    R, o, _ = _workspace(views[0].shape[0], dof)
    return R, o, np.empty((views[3].shape[0], 3))


@_compiled
def chain_clearance_bounds(X: np.ndarray, caps: np.ndarray, floor: float, ints: np.ndarray,
                           floats: np.ndarray, margin: float, self_scale: float) -> np.ndarray:
    """:func:`_clearance_bound` at each configuration of ``X`` ``(N, dof)``, at most
    ``caps[i]``: one call for many. The chain and the spheres come packed in two flat arrays
    (:func:`pack_clearance`): a call from Python pays for every argument it passes, and two
    arrays cost a tenth of the twenty they hold."""
    views = _unpack_clearance(ints, floats)
    R, o, gc = _clearance_workspace(views, X.shape[1])
    out = np.empty(X.shape[0])
    for i in range(X.shape[0]):
        out[i] = _clearance_bound(X[i], R, o, gc, views, margin, self_scale, caps[i], floor)
    return out


@_compiled
def chain_clearance_bound(x: np.ndarray, cap: float, floor: float, ints: np.ndarray,
                          floats: np.ndarray, margin: float, self_scale: float) -> float:
    """:func:`chain_clearance_bounds` at the one configuration ``x``, without the arrays
    around it (a call of one costs about half)."""
    views = _unpack_clearance(ints, floats)
    R, o, gc = _clearance_workspace(views, x.shape[0])
    return _clearance_bound(x, R, o, gc, views, margin, self_scale, cap, floor)


#: The counts that open :func:`pack_clearance`'s integer array: joints, geometries, spheres,
#: moving geometries, obstacles, self pairs; then the end-effector frame's joint.
_PACK_HEADER = 7


def pack_clearance(chain: tuple[Any, ...], geom_joint: np.ndarray, geom_local: np.ndarray,
                   geom_radius: np.ndarray, geom_first: np.ndarray, sphere_local: np.ndarray,
                   sphere_radius: np.ndarray, moving: np.ndarray, ob_kind: np.ndarray,
                   ob_rotation: np.ndarray, ob_position: np.ndarray, ob_size: np.ndarray,
                   ob_centre: np.ndarray, ob_radius: np.ndarray, self_pairs: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The arguments of :func:`_clearance_bound` after the workspace and before the margins
    (a chain's arrays, :attr:`core.kinematics.Chain.arrays`, then the spheres and obstacles)
    as one integer and one float array, in the order :func:`_unpack_clearance` reads them."""
    parents, rotation, translation, axes, column, frame_parent, frame_offset = chain
    counts = [len(parents), len(geom_joint), len(sphere_radius), len(moving), len(ob_kind),
              len(self_pairs), int(frame_parent)]
    ints = np.concatenate([np.array(counts), parents, column, geom_joint, geom_first, moving,
                           ob_kind, np.asarray(self_pairs).reshape(-1)]).astype(np.int64)
    floats = np.concatenate([np.ravel(a) for a in (
        rotation, translation, axes, frame_offset, geom_local, geom_radius, sphere_local,
        sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius)]).astype(float)
    return ints, floats


@_compiled
def _unpack_clearance(ints: np.ndarray, floats: np.ndarray) -> Any:
    """Views of :func:`pack_clearance`'s two arrays, in :func:`_clearance_bound`'s order
    (integer arrays first)."""
    n, G, S, M, K, P, frame_parent = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], \
        ints[6]
    i = _PACK_HEADER
    parents = ints[i:i + n]
    column = ints[i + n:i + 2 * n]
    i += 2 * n
    geom_joint = ints[i:i + G]
    geom_first = ints[i + G:i + 2 * G + 1]
    i += 2 * G + 1
    moving = ints[i:i + M]
    ob_kind = ints[i + M:i + M + K]
    i += M + K
    self_pairs = ints[i:i + 2 * P].reshape((P, 2))
    f = 0
    rotation = floats[f:f + 9 * n].reshape((n, 3, 3))
    f += 9 * n
    translation = floats[f:f + 3 * n].reshape((n, 3))
    axes = floats[f + 3 * n:f + 6 * n].reshape((n, 3))
    frame_offset = floats[f + 6 * n:f + 6 * n + 3]
    f += 6 * n + 3
    geom_local = floats[f:f + 3 * G].reshape((G, 3))
    geom_radius = floats[f + 3 * G:f + 4 * G]
    f += 4 * G
    sphere_local = floats[f:f + 3 * S].reshape((S, 3))
    sphere_radius = floats[f + 3 * S:f + 4 * S]
    f += 4 * S
    ob_rotation = floats[f:f + 9 * K].reshape((K, 3, 3))
    f += 9 * K
    ob_position = floats[f:f + 3 * K].reshape((K, 3))
    ob_size = floats[f + 3 * K:f + 6 * K].reshape((K, 3))
    ob_centre = floats[f + 6 * K:f + 9 * K].reshape((K, 3))
    ob_radius = floats[f + 9 * K:f + 10 * K]
    return (parents, column, frame_parent, geom_joint, geom_first, moving, ob_kind, self_pairs,
            rotation, translation, axes, frame_offset, geom_local, geom_radius, sphere_local,
            sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius)


@_compiled
def brake_reach(gain: np.ndarray, offset: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """The timing's backward pass (:func:`core.timing._profile`): from rest at the end, the
    largest square speed at each grid point from which the motion can still brake,
    ``reach[r] = min(cap[r], min_k(gain[r, k] reach[r + 1] + offset[r, k]))``, ``(K + 1,)``
    (``reach[0]`` and ``reach[K]`` zero: rest at both ends)."""
    K = cap.shape[0]
    reach = np.zeros(K + 1)
    after = 0.0
    for r in range(K - 1, -1, -1):
        best = cap[r]
        for k in range(gain.shape[1]):
            value = after * gain[r, k] + offset[r, k]
            if value < best:
                best = value
        reach[r] = after = best
    reach[0] = 0.0
    return reach


@_compiled
def push_speed(push: np.ndarray, lean: np.ndarray, still: np.ndarray, du: np.ndarray,
               reach: np.ndarray) -> np.ndarray:
    """The timing's forward pass: from rest, the square speed x accelerating as hard as
    allowed, ``u'' <= min_k(push[i, k] + lean[i, k] x)`` (none at all past ``still[i]``),
    within ``reach``: ``(K + 1,)``."""
    K = du.shape[0]
    x = np.zeros(K + 1)
    xi = 0.0
    for i in range(K):
        if xi > still[i]:
            hi = -math.inf
        else:
            hi = math.inf
            for k in range(push.shape[1]):
                value = push[i, k] + lean[i, k] * xi
                if value < hi:
                    hi = value
        xi = max(0.0, min(reach[i + 1], xi + 2.0 * du[i] * hi))
        x[i + 1] = xi
    return x


@_compiled
def energy_costs(DX: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Equation (1)'s cost of each row of ``DX`` ``(M, dof)``: sum_k |dx_k| F_k, summed in
    joint order (so every row's sum has the same bits wherever and however it is asked)."""
    out = np.empty(DX.shape[0])
    for i in range(DX.shape[0]):
        s = 0.0
        for k in range(DX.shape[1]):
            s += abs(DX[i, k]) * force[k]
        out[i] = s
    return out


@_compiled
def time_costs(DX: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Equation (2)'s cost of each row of ``DX`` ``(M, dof)``: max_k |dx_k| / V_k."""
    out = np.empty(DX.shape[0])
    for i in range(DX.shape[0]):
        s = 0.0
        for k in range(DX.shape[1]):
            s = max(s, abs(DX[i, k]) / velocity[k])
        out[i] = s
    return out


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the argument types the
    callers use: an install step or a worker's start pays for it, not the first request."""
    chain = (np.array([0, 0], dtype=np.int64), np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3)),
             np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), np.array([0, 0], dtype=np.int64),
             1, np.array([1.0, 0.0, 0.0]))
    chain_position_ik(np.array([0.1]), np.array([0.0, 1.0, 0.0]), np.array([-3.0]),
                      np.array([3.0]), 1e-6, 60, 1e-3, *chain)
    chain_position_iks(np.array([[0.1]]), np.array([0.0, 1.0, 0.0]), np.array([-3.0]),
                       np.array([3.0]), 1e-6, 60, 1e-3, *chain)
    chain_single_joint_radii(np.array([0.1]), *chain, np.array([1], dtype=np.int64),
                             np.zeros((1, 3)), np.ones(1), np.ones((1, 1), dtype=np.bool_))
    chain_hands(np.array([[0.1]]), *chain)
    chain_null_projector(np.array([0.1]), *chain)
    nearest_row_distance(np.zeros((2, 1)), 1, np.zeros(1))
    chain_placements(np.array([0.1]), *chain)
    chain_cartesian_line(np.array([0.1]), np.array([1.0, 0.1, 0.0]), np.array([-3.0]),
                         np.array([3.0]), 0.01, 2e-3, 8, np.eye(3), *chain)
    field_values(np.zeros((1, 3)), np.zeros((2, 2, 2, 8)), np.zeros(3), 0.1, np.zeros(3), 1.0)
    cell = np.array([1, 1, 1], dtype=np.int64)
    occ = np.zeros((3, 3, 3), dtype=np.bool_)
    occupy_primitives(occ, np.zeros(3), 0.1, np.array([OCCUPY_BOX], dtype=np.int64),
                      np.eye(3)[None], np.zeros((1, 3)), np.ones((1, 3)), np.ones((1, 3)))
    field_corners(eikonal_distance(occ, cell, 0.1))
    spheres = (np.array([1], dtype=np.int64), np.zeros((1, 3)), np.ones(1),
               np.ones((1, 1), dtype=np.bool_))
    chain_speed_bounds(np.array([[0.1]]), np.array([0], dtype=np.int64), np.array([[1.0]]),
                       True, *chain, *spheres, np.array([[0, 1]], dtype=np.int64))
    radii = np.ones(1)
    radii.flags.writeable = False  # as the collision world keeps its motion radii
    chain_arc(np.array([[0.1], [0.5], [0.6]]), np.array([0.4, 0.1]),
              np.array([True, False]), radii, True, *chain, *spheres,
              np.array([[0, 1]], dtype=np.int64))
    curvature_bound(np.ones(1), radii)
    one, no = np.array([1], dtype=np.int64), np.zeros(0, dtype=np.int64)
    ints, floats = pack_clearance(chain, one, np.zeros((1, 3)), np.ones(1),
                                  np.array([0, 1], dtype=np.int64), np.zeros((1, 3)),
                                  np.ones(1), np.array([0], dtype=np.int64), no,
                                  np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                                  np.zeros((0, 3)), np.zeros(0), np.zeros((0, 2)))
    chain_clearance_bounds(np.array([[0.1]]), np.ones(1), 0.0, ints, floats, 0.0, 1.0)
    chain_clearance_bound(np.array([0.1]), 1.0, 0.0, ints, floats, 0.0, 1.0)
    chain_close_pairs(np.array([0.1]), 1.0, ints, floats, 0.0, 1.0)
    grid = np.ones((2, 1))
    reach = brake_reach(grid, grid, np.ones(2))
    push_speed(grid, grid, np.ones(2), np.ones(2), reach)
    weights = np.ones(2)
    weights.flags.writeable = False  # as the criteria keep them
    energy_costs(np.ones((1, 2)), weights)
    time_costs(np.ones((1, 2)), np.ones(2))
    from core.lattice_search import warm_up as search_warm_up  # it builds on these kernels

    search_warm_up(chain)
