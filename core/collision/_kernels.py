"""Compiled kernels of the collision world (Numba): the single-joint radii of the lattice's
edges, the direction-aware speed bounds and arc measure of a path, and the spheres'
clearance bound with the pairs it cannot hold apart (:mod:`core.collision.spheres`), and the
winding numbers that find the inside of a closed mesh (:mod:`core.collision.solids`). Each is
tested against its plain statement.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from core._jit import compiled
from core.model._kernels import (
    fk_axis,
    fk_placed,
    fk_placements,
    fk_sphere_centres,
    fk_workspace,
    sample_chain,
)

__all__ = [
    "chain_arc",
    "chain_clearance_bound",
    "chain_clearance_bounds",
    "chain_close_pairs",
    "chain_single_joint_radii",
    "chain_solids_meet",
    "chain_speed_bounds",
    "curvature_bound",
    "enclosing_sphere",
    "kmeans_labels",
    "pack_clearance",
    "pair_weights",
    "ray_crossings",
    "solids_workspace",
    "warm_up",
    "winding_numbers",
]


@compiled
def chain_single_joint_radii(x: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
                             translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
                             frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray,
                             sphere_joint: np.ndarray, sphere_local: np.ndarray,
                             sphere_radius: np.ndarray, carried: np.ndarray) -> np.ndarray:
    """:meth:`core.collision.CollisionWorld.single_joint_radii` for a chain: per turning
    joint k, the largest distance from its axis of any bounding sphere it carries (centre's
    distance plus radius; spheres by joint ``sphere_joint``, centre ``sphere_local`` in that
    joint's frame; ``carried[k, g]``); per sliding joint, 1 where it carries any (every point
    moves with it, as far as it slides), ``(dof,)``."""
    n = parents.shape[0]
    dof = x.shape[0]
    R, o, _ = fk_workspace(n, dof)
    fk_placements(x, parents, rotation, translation, axes, column, frame_parent, frame_offset,
                  sliding, R, o)
    G = sphere_joint.shape[0]
    centres = np.empty((G, 3))
    fk_sphere_centres(R, o, sphere_joint, sphere_local, centres)
    out = np.zeros(dof)
    for j in range(1, n):
        k = j - 1
        zx, zy, zz = fk_axis(R, axes, j)
        turn = math.sqrt(zx * zx + zy * zy + zz * zz)
        for g in range(G):
            if not carried[k, g]:
                continue
            if sliding[j]:
                out[k] = turn
                break
            dx, dy, dz = centres[g, 0] - o[j, 0], centres[g, 1] - o[j, 1], centres[g, 2] - o[j, 2]
            cx, cy, cz = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
            bound = math.sqrt(cx * cx + cy * cy + cz * cz) + turn * sphere_radius[g]
            if bound > out[k]:
                out[k] = bound
    return out


@compiled
def chain_speed_bounds(Y: np.ndarray, at: np.ndarray, rates: np.ndarray, with_env: bool,
                       parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray,
                       axes: np.ndarray, column: np.ndarray, frame_parent: int,
                       frame_offset: np.ndarray, sliding: np.ndarray, sphere_joint: np.ndarray,
                       sphere_local: np.ndarray, sphere_radius: np.ndarray,
                       carried: np.ndarray, self_cols: np.ndarray) -> np.ndarray:
    """:meth:`core.collision.CollisionWorld._speed_bounds` for a chain: at configuration
    ``Y[at[i]]`` with the joints moving at ``rates[i]``, a bound on every robot point's speed
    (``with_env``) and on every self pair's mover relative to the other geometry, ``(N,)``.

    A geometry's twist is the sum over the joints carrying it of rate times (o x z, z) (a
    turn about the axis z through o, linear part at the world origin), or (z, 0) for a joint
    that slides along z; within its bounding
    sphere (centre c, radius r) a point moves at most ``|v + w x c| + r |w|``. Self pairs
    use the difference of the two twists; column G of ``self_cols`` is the base (no twist).
    """
    n = parents.shape[0]
    dof = Y.shape[1]
    G = sphere_joint.shape[0]
    R, o, _ = fk_workspace(n, dof)
    centres = np.zeros((Y.shape[0], G, 3))
    lin = np.zeros((Y.shape[0], dof, 3))  # per joint: o x z, and the axis z
    ang = np.zeros((Y.shape[0], dof, 3))
    for m in range(Y.shape[0]):
        fk_placements(Y[m], parents, rotation, translation, axes, column, frame_parent,
                    frame_offset, sliding, R, o)
        fk_sphere_centres(R, o, sphere_joint, sphere_local, centres[m])
        for j in range(1, n):
            k = j - 1
            zx, zy, zz = fk_axis(R, axes, j)
            if sliding[j]:  # a slide along z: every point it carries moves at its rate
                lin[m, k, 0], lin[m, k, 1], lin[m, k, 2] = zx, zy, zz
                continue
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


@compiled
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


@compiled
def curvature_bound(rates: np.ndarray, motion_radii: np.ndarray) -> float:
    """A bound on how fast any of :func:`chain_speed_bounds`' speeds can change along the
    straight motion at ``rates`` (per unit of its parameter, squared).

    A point p carried by turning joints j (axis z_j through o_j, ``|p - o_j| <= R_j``, the
    world's ``motion_radii``) moves at ``sum_j d_j z_j x (p - o_j)``; differentiating, each
    axis turns with the joints before it and ``p - o_j`` changes with those and the joints
    after, so the acceleration is at most
    ``sum_j |d_j| (2 R_j sum_{i<j} |d_i| + sum_{i>=j} |d_i| R_i)``. A sliding joint k
    (``R_k = 1``; its travel is counted in the radii of the turning joints before it) moves
    p at ``d_k z_k``. Its axis turns with the turning joints before it (at most ``sum_{i<k}
    |d_i|``, within the bound's ``2 R_k sum_{i<k} |d_i|``); for a turning joint j before it,
    it moves p but not o_j, by ``|d_k|`` (the bound's ``|d_k| R_k``); for one after it, it
    moves p and o_j alike, which changes nothing. A self pair's relative motion is that of
    the joints between the two, so no larger. Summed as NumPy would (:func:`_small_sum`), so
    the plain statement in the tests gives the same bits."""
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


@compiled
def chain_arc(X: np.ndarray, loose: np.ndarray, tight: np.ndarray, motion_radii: np.ndarray,
              with_env: bool, parents: np.ndarray, rotation: np.ndarray,
              translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
              frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray,
              sphere_joint: np.ndarray, sphere_local: np.ndarray, sphere_radius: np.ndarray,
              carried: np.ndarray, self_cols: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`core.collision.CollisionWorld._arc` on a chain, operation for operation: the
    rows ``Y``, the displacement bound at each and each row's fractional index in ``X``."""
    n_seg, dof = X.shape[0] - 1, X.shape[1]
    pieces = np.zeros(n_seg, dtype=np.int64)
    curvature = np.zeros(n_seg)
    n_rows, n_at = 1, 0
    for i in range(n_seg):
        if tight[i]:
            curvature[i] = curvature_bound(X[i + 1] - X[i], motion_radii)
            # (A segment that does not move, two equal rows of a table at rest, is one
            # piece of measure zero.)
            pieces[i] = (1 if loose[i] <= 0.0
                         else min(24, max(1, math.ceil(8.0 * curvature[i] / loose[i]))))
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
                           translation, axes, column, frame_parent, frame_offset, sliding,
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


@compiled
def pair_weights(steps: np.ndarray, measure: np.ndarray,
                 radii: np.ndarray) -> tuple[np.ndarray, bool]:
    """The self pairs' weights for a polyline's cover
    (:meth:`core.collision.CollisionWorld._pair_scales`, serial chains, whose plain weights
    are 1): per pair, the least over the segments of ``measure[i] / sum_k radii[k, q]
    |steps[i, k]|``, at least 1 (infinite where no segment moves the pair), and whether any
    is above 1. One compiled
    pass: the NumPy arrays it took cost some 10 us a path, a twentieth of a certified motion
    of the Panda, where it rarely pays."""
    n_seg, dof = steps.shape
    n_pairs = radii.shape[1]
    out = np.empty(n_pairs)
    above = False
    for q in range(n_pairs):
        least = math.inf
        for i in range(n_seg):
            moved = 0.0
            for k in range(dof):
                moved += radii[k, q] * abs(steps[i, k])
            if moved > 0.0:
                least = min(least, measure[i] / moved)
        if least > 1.0:
            above = True
        out[q] = max(least, 1.0)
    return out, above


@compiled
def _primitive_distance(lx: float, ly: float, lz: float, kind: int, s0: float, s1: float,
                        s2: float) -> float:
    """Distance from the point ``(lx, ly, lz)``, in an obstacle primitive's own frame, to the
    primitive (see :class:`core.collision.spheres.ObstaclePrimitives`: kind and sizes); zero or less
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


@compiled
def _obstacle_distance(c0: float, c1: float, c2: float, k: int, ob_kind: np.ndarray,
                       ob_rotation: np.ndarray, ob_position: np.ndarray, ob_size: np.ndarray
                       ) -> float:
    """Distance from the world point ``(c0, c1, c2)`` to obstacle primitive ``k``, measured in
    the shape's frame (``R^T d``): :func:`_primitive_distance`."""
    d0 = c0 - ob_position[k, 0]
    d1 = c1 - ob_position[k, 1]
    d2 = c2 - ob_position[k, 2]
    return _primitive_distance(
        ob_rotation[k, 0, 0] * d0 + ob_rotation[k, 1, 0] * d1 + ob_rotation[k, 2, 0] * d2,
        ob_rotation[k, 0, 1] * d0 + ob_rotation[k, 1, 1] * d1 + ob_rotation[k, 2, 1] * d2,
        ob_rotation[k, 0, 2] * d0 + ob_rotation[k, 1, 2] * d1 + ob_rotation[k, 2, 2] * d2,
        ob_kind[k], ob_size[k, 0], ob_size[k, 1], ob_size[k, 2])


@compiled
def _clearance_bound(x: np.ndarray, R: np.ndarray, o: np.ndarray, gc: np.ndarray,
                     views: Any, margin: float, self_scale: np.ndarray, cap: float,
                     floor: float) -> float:
    """A lower bound on the clearance at ``x``, as
    ``min(cap, env - margin, self_scale[q] * self[q])``: ``env`` the smallest distance from a
    ``moving`` robot geometry to an obstacle, ``self[q]`` the distance within pair ``q`` of
    ``self_pairs`` (geometry numbers), both bounded by spheres that hold the geometries
    (:mod:`core.collision.spheres`); a pair whose weight ``self_scale[q]`` is infinite is left
    out (a motion that cannot move it relative to itself). Returns as soon as the bound is
    below ``floor``. The
    arrays come as :func:`_unpack_clearance`'s ``views`` (a chain's arrays, then the rest in the
    order named here); ``R``, ``o`` and ``gc`` ``(G, 3)``: room for the placements and the
    geometries' centres (:func:`_clearance_workspace`)."""
    return _pair_bounds(x, R, o, gc, views, margin, self_scale, cap, floor,
                        np.empty(0, dtype=np.int64), np.empty(0))[0]


@compiled
def _pair_bounds(x: np.ndarray, R: np.ndarray, o: np.ndarray, gc: np.ndarray, views: Any,
                 margin: float, self_scale: np.ndarray, cap: float, floor: float,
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
     rotation, translation, axes, frame_offset, sliding, geom_local, geom_radius, sphere_local,
     sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius) = views
    fk_placements(x, parents, rotation, translation, axes, column, frame_parent, frame_offset,
                  sliding, R, o)
    fk_sphere_centres(R, o, geom_joint, geom_local, gc)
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
                c0, c1, c2 = fk_placed(R, o, j, sphere_local, s)
                d = _obstacle_distance(c0, c1, c2, k, ob_kind, ob_rotation, ob_position,
                                       ob_size) - sphere_radius[s] - margin
                if d < limit:
                    limit = d
                    if not listing and d < floor:
                        return d, 0
            if listing and limit < cap:
                pair[n], bound[n] = n_self + k * M + a, limit
                n += 1
            best = min(best, limit)
    for q in range(n_self):
        scale = self_scale[q]
        if scale == math.inf:
            continue
        limit = cap if listing else best
        a, b = self_pairs[q, 0], self_pairs[q, 1]
        dx, dy, dz = gc[a, 0] - gc[b, 0], gc[a, 1] - gc[b, 1], gc[a, 2] - gc[b, 2]
        if scale * (math.sqrt(dx * dx + dy * dy + dz * dz) - geom_radius[a]
                    - geom_radius[b]) >= limit:
            continue
        ja, jb = geom_joint[a], geom_joint[b]
        for s in range(geom_first[a], geom_first[a + 1]):
            a0, a1, a2 = fk_placed(R, o, ja, sphere_local, s)
            for t in range(geom_first[b], geom_first[b + 1]):
                b0, b1, b2 = fk_placed(R, o, jb, sphere_local, t)
                d = scale * (math.sqrt((a0 - b0) ** 2 + (a1 - b1) ** 2 + (a2 - b2) ** 2)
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


@compiled
def chain_close_pairs(x: np.ndarray, cap: float, ints: np.ndarray, floats: np.ndarray,
                      margin: float, self_scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs the spheres cannot keep ``cap`` apart at ``x`` (numbered as in
    :func:`_pair_bounds`, which is also how :class:`core.collision.CollisionWorld` orders its
    collision pairs) and their bounds, smallest first: every pair left out is at least
    ``cap`` apart (less ``margin``; self pairs times their ``self_scale``, those of
    infinite weight never listed)."""
    views = _unpack_clearance(ints, floats)
    R, o, gc = _clearance_workspace(views, x.shape[0])
    size = views[7].shape[0] + views[5].shape[0] * views[6].shape[0]
    pair = np.empty(max(size, 1), dtype=np.int64)
    bound = np.empty(max(size, 1))
    _, n = _pair_bounds(x, R, o, gc, views, margin, self_scale, cap, -math.inf, pair, bound)
    order = np.argsort(bound[:n], kind="mergesort")
    return pair[:n][order], bound[:n][order]


@compiled
def _clearance_workspace(views: Any, dof: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Room for :func:`_clearance_bound`: placements and the geometries' centres."""
    R, o, _ = fk_workspace(views[0].shape[0], dof)
    return R, o, np.empty((views[3].shape[0], 3))


@compiled
def chain_clearance_bounds(X: np.ndarray, caps: np.ndarray, floor: float, ints: np.ndarray,
                           floats: np.ndarray, margin: float, self_scale: np.ndarray
                           ) -> np.ndarray:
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


@compiled
def chain_clearance_bound(x: np.ndarray, cap: float, floor: float, ints: np.ndarray,
                          floats: np.ndarray, margin: float, self_scale: np.ndarray) -> float:
    """:func:`chain_clearance_bounds` at the one configuration ``x``, without the arrays
    around it (a call of one costs about half)."""
    views = _unpack_clearance(ints, floats)
    R, o, gc = _clearance_workspace(views, x.shape[0])
    return _clearance_bound(x, R, o, gc, views, margin, self_scale, cap, floor)


@compiled
def chain_solids_meet(x: np.ndarray, ints: np.ndarray, floats: np.ndarray, margin: float,
                      work: np.ndarray) -> bool:
    """Do spheres that lie inside the robot's geometries overlap at ``x``: two of a self pair,
    or one and an obstacle (primitives that lie inside the obstacles) within ``margin``? The
    same arrays as :func:`chain_clearance_bound` (:func:`pack_clearance`, the spheres those
    inside, :mod:`core.collision.solids`); its bound is negative exactly where this is true.
    ``work``: :func:`solids_workspace`'s room for the placements and centres, so that a call
    allocates nothing (one runs before every state check). A geometry's spheres are placed
    only once some pair of it passes the test of the spheres around them."""
    (parents, column, frame_parent, geom_joint, geom_first, moving, ob_kind, self_pairs,
     rotation, translation, axes, frame_offset, sliding, geom_local, geom_radius, sphere_local,
     sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius) = \
        _unpack_clearance(ints, floats)
    n, G, S = parents.shape[0], geom_joint.shape[0], sphere_radius.shape[0]
    R = work[:9 * n].reshape((n, 3, 3))
    o = work[9 * n:12 * n].reshape((n, 3))
    gc = work[12 * n:12 * n + 3 * G].reshape((G, 3))
    sc = work[12 * n + 3 * G:12 * n + 3 * G + 3 * S].reshape((S, 3))
    placed = work[12 * n + 3 * G + 3 * S:12 * n + 4 * G + 3 * S]
    placed[:] = 0.0
    fk_placements(x, parents, rotation, translation, axes, column, frame_parent, frame_offset,
                  sliding, R, o)
    fk_sphere_centres(R, o, geom_joint, geom_local, gc)
    for a in range(moving.shape[0]):
        g = moving[a]
        for k in range(ob_kind.shape[0]):
            dx, dy, dz = gc[g, 0] - ob_centre[k, 0], gc[g, 1] - ob_centre[k, 1], \
                gc[g, 2] - ob_centre[k, 2]
            if math.sqrt(dx * dx + dy * dy + dz * dz) - geom_radius[g] - ob_radius[k] \
                    - margin >= 0.0:
                continue
            _place_spheres(R, o, geom_joint, geom_first, sphere_local, g, sc, placed)
            for t in range(geom_first[g], geom_first[g + 1]):
                if _obstacle_distance(sc[t, 0], sc[t, 1], sc[t, 2], k, ob_kind, ob_rotation,
                                      ob_position, ob_size) - sphere_radius[t] - margin < 0.0:
                    return True
    for q in range(self_pairs.shape[0]):
        a, b = self_pairs[q, 0], self_pairs[q, 1]
        dx, dy, dz = gc[a, 0] - gc[b, 0], gc[a, 1] - gc[b, 1], gc[a, 2] - gc[b, 2]
        if math.sqrt(dx * dx + dy * dy + dz * dz) >= geom_radius[a] + geom_radius[b]:
            continue
        _place_spheres(R, o, geom_joint, geom_first, sphere_local, a, sc, placed)
        _place_spheres(R, o, geom_joint, geom_first, sphere_local, b, sc, placed)
        for s in range(geom_first[a], geom_first[a + 1]):
            # Each sphere of the first against the sphere around the second's, then theirs.
            e0, e1, e2 = sc[s, 0] - gc[b, 0], sc[s, 1] - gc[b, 1], sc[s, 2] - gc[b, 2]
            reach = sphere_radius[s] + geom_radius[b]
            if e0 * e0 + e1 * e1 + e2 * e2 >= reach * reach:
                continue
            for t in range(geom_first[b], geom_first[b + 1]):
                reach = sphere_radius[s] + sphere_radius[t]
                e0, e1, e2 = sc[s, 0] - sc[t, 0], sc[s, 1] - sc[t, 1], sc[s, 2] - sc[t, 2]
                if e0 * e0 + e1 * e1 + e2 * e2 < reach * reach:
                    return True
    return False


@compiled
def _place_spheres(R: np.ndarray, o: np.ndarray, geom_joint: np.ndarray,
                   geom_first: np.ndarray, sphere_local: np.ndarray, g: int, out: np.ndarray,
                   placed: np.ndarray) -> None:
    """The world centres ``out`` of geometry ``g``'s spheres, unless ``placed[g]`` says they
    are there already (then set)."""
    if placed[g] != 0.0:
        return
    placed[g] = 1.0
    j = geom_joint[g]
    for t in range(geom_first[g], geom_first[g + 1]):
        out[t, 0], out[t, 1], out[t, 2] = fk_placed(R, o, j, sphere_local, t)


def solids_workspace(ints: np.ndarray) -> np.ndarray:
    """Room for :func:`chain_solids_meet` over :func:`pack_clearance`'s arrays ``ints``: the
    joints' rotations (the base's the identity) and origins, the geometries' and the
    spheres' centres, and which geometries' spheres are placed."""
    n, G, S = int(ints[0]), int(ints[1]), int(ints[2])
    work = np.zeros(12 * n + 4 * G + 3 * S)
    work[0] = work[4] = work[8] = 1.0
    return work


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
    (a chain's arrays, :attr:`core.model.kinematics.Chain.arrays`, then the spheres and obstacles)
    as one integer and one float array, in the order :func:`_unpack_clearance` reads them."""
    parents, rotation, translation, axes, column, frame_parent, frame_offset, sliding = chain
    counts = [len(parents), len(geom_joint), len(sphere_radius), len(moving), len(ob_kind),
              len(self_pairs), int(frame_parent)]
    ints = np.concatenate([np.array(counts), parents, column, sliding, geom_joint, geom_first,
                           moving, ob_kind, np.asarray(self_pairs).reshape(-1)]
                          ).astype(np.int64)
    floats = np.concatenate([np.ravel(a) for a in (
        rotation, translation, axes, frame_offset, geom_local, geom_radius, sphere_local,
        sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius)]).astype(float)
    return ints, floats


@compiled
def _unpack_clearance(ints: np.ndarray, floats: np.ndarray) -> Any:
    """Views of :func:`pack_clearance`'s two arrays, in :func:`_clearance_bound`'s order
    (integer arrays first)."""
    n, G, S, M, K, P, frame_parent = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], \
        ints[6]
    i = _PACK_HEADER
    parents = ints[i:i + n]
    column = ints[i + n:i + 2 * n]
    sliding = ints[i + 2 * n:i + 3 * n]
    i += 3 * n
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
            rotation, translation, axes, frame_offset, sliding, geom_local, geom_radius,
            sphere_local, sphere_radius, ob_rotation, ob_position, ob_size, ob_centre, ob_radius)


@compiled
def enclosing_sphere(points: np.ndarray, steps: int) -> tuple[np.ndarray, float]:
    """A small sphere around ``points`` ``(n, 3)``: from the box centre, ``steps - 1`` steps
    towards the farthest point (Badoiu and Clarkson), the radius to the farthest point at
    the end. The arithmetic of the plain NumPy statement (each squared distance summed x, y,
    z in order, the first farthest point on ties), so the same sphere to the bit."""
    n = points.shape[0]
    c = np.empty(3)
    for k in range(3):
        lo, hi = points[0, k], points[0, k]
        for i in range(1, n):
            lo = min(lo, points[i, k])
            hi = max(hi, points[i, k])
        c[k] = 0.5 * (lo + hi)
    best = 0.0
    for step in range(1, steps + 1):
        far, best = 0, -1.0
        for i in range(n):
            dx, dy, dz = points[i, 0] - c[0], points[i, 1] - c[1], points[i, 2] - c[2]
            d = dx * dx + dy * dy + dz * dz
            if d > best:
                far, best = i, d
        if step == steps:
            break
        for k in range(3):
            c[k] = c[k] + (points[far, k] - c[k]) / (step + 1)
    return c, math.sqrt(best)


@compiled
def kmeans_labels(points: np.ndarray, centres: np.ndarray, rounds: int) -> np.ndarray:
    """Lloyd's k-means on ``points`` ``(N, 3)`` from ``centres`` ``(k, 3)``: ``rounds`` times
    each point labelled by its nearest centre (the first of equals), then each centre moved
    to its points' mean (kept where it has none); the last labels ``(N,)``. The operations of
    the NumPy statement (:func:`core.collision.hulls._groups`' own, kept in the tests) in
    its order, so the same labels: its arrays of every point against every centre cost a
    second on a fine mesh's tens of thousands of triangles."""
    n, k = points.shape[0], centres.shape[0]
    c = centres.copy()
    label = np.zeros(n, dtype=np.int64)
    sums = np.zeros((k, 3))
    counts = np.zeros(k, dtype=np.int64)
    for _ in range(rounds):
        for i in range(n):
            best, arg = math.inf, 0
            for j in range(k):
                dx = points[i, 0] - c[j, 0]
                dy = points[i, 1] - c[j, 1]
                dz = points[i, 2] - c[j, 2]
                d = dx * dx + dy * dy + dz * dz
                if d < best:
                    best, arg = d, j
            label[i] = arg
        sums[:] = 0.0
        counts[:] = 0
        for i in range(n):
            j = label[i]
            for m in range(3):
                sums[j, m] += points[i, m]
            counts[j] += 1
        for j in range(k):
            if counts[j]:
                for m in range(3):
                    c[j, m] = sums[j, m] / counts[j]
    return label


@compiled
def winding_numbers(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray
                    ) -> np.ndarray:
    """How many times the triangle surface (``vertices`` ``(V, 3)``, ``triangles`` ``(T, 3)``
    vertex indices) winds around each of ``points`` ``(P, 3)``: the triangles' solid angles
    seen from the point (Van Oosterom and Strackee), summed, over 4 pi. A whole number for a
    closed surface, zero outside it."""
    out = np.zeros(points.shape[0])
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        total = 0.0
        for t in range(triangles.shape[0]):
            a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            ax, ay, az = vertices[a, 0] - px, vertices[a, 1] - py, vertices[a, 2] - pz
            bx, by, bz = vertices[b, 0] - px, vertices[b, 1] - py, vertices[b, 2] - pz
            cx, cy, cz = vertices[c, 0] - px, vertices[c, 1] - py, vertices[c, 2] - pz
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            det = (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx)
                   + az * (bx * cy - by * cx))
            den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
                   + (bx * cx + by * cy + bz * cz) * la + (cx * ax + cy * ay + cz * az) * lb)
            total += math.atan2(det, den)
        out[i] = total / (2.0 * math.pi)
    return out


@compiled
def ray_crossings(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per point of ``points`` ``(P, 3)``: the triangles (``vertices`` ``(V, 3)``,
    ``triangles`` ``(T, 3)``) that the ray from it along +x crosses, counted +1 or -1 by
    the side their normal faces, and whether the ray passes too near an edge, a vertex or
    the point itself for the count to be trusted ``(P,)``. Trusted, the count of a closed,
    consistently turned surface is its winding number about the point (the ray leaves the
    solid as often as it enters it, once more for each turn); a triangle is a few
    comparisons where the ray misses its box, against :func:`winding_numbers`' three roots
    and an arc tangent."""
    count = np.zeros(points.shape[0], dtype=np.int64)
    unsure = np.zeros(points.shape[0], dtype=np.bool_)
    eps = 1e-9
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        total = 0
        for t in range(triangles.shape[0]):
            a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
            ay, az = vertices[a, 1], vertices[a, 2]
            by, bz = vertices[b, 1], vertices[b, 2]
            cy, cz = vertices[c, 1], vertices[c, 2]
            if (py < min(ay, by, cy) - eps or py > max(ay, by, cy) + eps
                    or pz < min(az, bz, cz) - eps or pz > max(az, bz, cz) + eps):
                continue
            ax, bx, cx = vertices[a, 0], vertices[b, 0], vertices[c, 0]
            if px > max(ax, bx, cx) + eps:
                continue  # wholly behind the ray's start
            # Which side of each projected edge (y, z) the point lies on, and how far.
            e0 = (by - ay) * (pz - az) - (bz - az) * (py - ay)
            e1 = (cy - by) * (pz - bz) - (cz - bz) * (py - by)
            e2 = (ay - cy) * (pz - cz) - (az - cz) * (py - cy)
            l0 = math.sqrt((by - ay) ** 2 + (bz - az) ** 2)
            l1 = math.sqrt((cy - by) ** 2 + (cz - bz) ** 2)
            l2 = math.sqrt((ay - cy) ** 2 + (az - cz) ** 2)
            if abs(e0) <= eps * l0 or abs(e1) <= eps * l1 or abs(e2) <= eps * l2:
                unsure[i] = True  # on (or along) an edge's line within its box
                continue
            if not ((e0 > 0.0 and e1 > 0.0 and e2 > 0.0)
                    or (e0 < 0.0 and e1 < 0.0 and e2 < 0.0)):
                continue
            # The normal's x part is twice the projected area: along the ray, no crossing.
            nx = (by - ay) * (cz - az) - (bz - az) * (cy - ay)
            ny = (bz - az) * (cx - ax) - (bx - ax) * (cz - az)
            nz = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            if abs(nx) <= eps * (l0 * l2 + eps):
                unsure[i] = True
                continue
            x = ax - (ny * (py - ay) + nz * (pz - az)) / nx
            if abs(x - px) <= eps:
                unsure[i] = True
            elif x > px:
                total += 1 if nx > 0.0 else -1
        count[i] = total
    return count, unsure


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    chain = sample_chain()
    pair_weights(np.ones((1, 1)), np.ones(1), np.ones((1, 1)))
    chain_single_joint_radii(np.array([0.1]), *chain, np.array([1], dtype=np.int64),
                             np.zeros((1, 3)), np.ones(1), np.ones((1, 1), dtype=np.bool_))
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
    scales = np.ones(0)  # a weight per self pair (none here)
    chain_clearance_bounds(np.array([[0.1]]), np.ones(1), 0.0, ints, floats, 0.0, scales)
    chain_clearance_bound(np.array([0.1]), 1.0, 0.0, ints, floats, 0.0, scales)
    chain_close_pairs(np.array([0.1]), 1.0, ints, floats, 0.0, scales)
    chain_solids_meet(np.array([0.1]), ints, floats, 0.0, solids_workspace(ints))
    winding_numbers(np.zeros((1, 3)), np.eye(3), np.array([[0, 1, 2]], dtype=np.int64))
    ray_crossings(np.zeros((1, 3)), np.eye(3), np.array([[0, 1, 2]], dtype=np.int64))
    enclosing_sphere(np.eye(3), 200)
    kmeans_labels(np.eye(3), np.eye(3)[:2].copy(), 2)
