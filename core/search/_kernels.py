"""Compiled kernels of the search (Numba): the hand's distance to the goal and the goal
set's de-duplication, the obstacle-aware distance field (its primitives' voxels, its
first-order Eikonal solution, its cell corners and lookups) and the costs of equations (1)
and (2). The compiled open lists are in :mod:`core.search.lattice_search`, beside their
caller.
"""

from __future__ import annotations

import math

import numpy as np

from core._jit import compiled

__all__ = ["OCCUPY_BOX", "OCCUPY_CAPSULE", "OCCUPY_CYLINDER", "OCCUPY_SPHERE", "eikonal_distance",
           "energy_costs", "field_corners", "field_values", "hand_distance",
           "nearest_node", "nearest_row_distance", "occupy_primitives", "time_costs", "warm_up"]


@compiled
def hand_distance(hx: float, hy: float, hz: float, goal: np.ndarray) -> float:
    """|h - goal| for the point ``h = (hx, hy, hz)``, summed in the order of
    :class:`core.search.heuristics.StraightLine` (so the same to the last bit)."""
    dx, dy, dz = hx - goal[0], hy - goal[1], hz - goal[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@compiled
def nearest_row_distance(rows: np.ndarray, n: int, x: np.ndarray) -> float:
    """The least max-norm distance from ``x`` to the first ``n`` rows (infinite if none)."""
    best = math.inf
    for i in range(n):
        d = 0.0
        for k in range(x.shape[0]):
            d = max(d, abs(rows[i, k] - x[k]))
        best = min(best, d)
    return best


@compiled
def field_values(P: np.ndarray, cells: np.ndarray, origin: np.ndarray, voxel: float,
                 goal: np.ndarray, penalty: float) -> np.ndarray:
    """:class:`core.search.heuristics.ObstacleAwareDistance` at the points ``P`` ``(N, 3)``: the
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


@compiled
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


@compiled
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


@compiled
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


@compiled
def field_corners(field: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """What :class:`core.search.heuristics.ObstacleAwareDistance` keeps of the marched ``field``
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


@compiled
def nearest_node(x: np.ndarray, n: int, q: np.ndarray, scale: np.ndarray) -> int:
    """The first of the first ``n`` rows of ``x`` nearest to ``q`` in the scaled norm,
    ``sum_k ((x_k - q_k) scale_k)^2``, each row summed as NumPy sums a row (pairwise, eight
    at a time: the same bits as ``(((x - q) * scale) ** 2).sum(axis=1)``), so the same node
    as its ``argmin``: a tree of thousands of nodes asks this for every draw, and the NumPy
    arrays it took cost a quarter of the trees' time."""
    dof = q.shape[0]
    terms = np.empty(dof)
    best, where = math.inf, 0
    for i in range(n):
        for k in range(dof):
            t = (x[i, k] - q[k]) * scale[k]
            terms[k] = t * t
        if dof < 8:
            d = 0.0
            for k in range(dof):
                d += terms[k]
        else:
            r0, r1, r2, r3 = terms[0], terms[1], terms[2], terms[3]
            r4, r5, r6, r7 = terms[4], terms[5], terms[6], terms[7]
            k = 8
            while k < dof - dof % 8:
                r0 += terms[k]
                r1 += terms[k + 1]
                r2 += terms[k + 2]
                r3 += terms[k + 3]
                r4 += terms[k + 4]
                r5 += terms[k + 5]
                r6 += terms[k + 6]
                r7 += terms[k + 7]
                k += 8
            d = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
            while k < dof:
                d += terms[k]
                k += 1
        if d < best:
            best, where = d, i
    return where


@compiled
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


@compiled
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
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    nearest_row_distance(np.zeros((2, 1)), 1, np.zeros(1))
    nearest_node(np.zeros((2, 1)), 1, np.zeros(1), np.ones(1))
    field_values(np.zeros((1, 3)), np.zeros((2, 2, 2, 8)), np.zeros(3), 0.1, np.zeros(3), 1.0)
    cell = np.array([1, 1, 1], dtype=np.int64)
    occ = np.zeros((3, 3, 3), dtype=np.bool_)
    occupy_primitives(occ, np.zeros(3), 0.1, np.array([OCCUPY_BOX], dtype=np.int64),
                      np.eye(3)[None], np.zeros((1, 3)), np.ones((1, 3)), np.ones((1, 3)))
    field_corners(eikonal_distance(occ, cell, 0.1))
    weights = np.ones(2)
    weights.flags.writeable = False  # as the criteria keep them
    energy_costs(np.ones((1, 2)), weights)
    time_costs(np.ones((1, 2)), np.ones(2))
