"""Compiled kernels of the timing (Numba): the speed limit curve, and the backward pass's
braking reach and the forward pass's push with what they read of each grid interval
(:mod:`core.motion.timing`), each tested against the plain statement in NumPy; and the
inverse dynamics of a chain (:mod:`core.motion.dynamics`), tested against Pinocchio's.
"""

from __future__ import annotations

import math

import numpy as np

from core._jit import compiled
from core.model._kernels import axis_turn, sample_chain

__all__ = [
    "chain_rnea",
    "chebyshev_values",
    "chebyshev_vander",
    "max_speed_curve",
    "speed_profile",
    "warm_up",
]


@compiled
def chebyshev_vander(t: np.ndarray, degree: int) -> np.ndarray:
    """The Chebyshev polynomials T_0 .. T_degree at ``t`` ``(N,)``, as columns ``(N, degree +
    1)``, by the recurrence in the order NumPy's ``chebvander`` takes it, so the same bits (the
    smoothing builds such a basis for every degree it tries, and NumPy's call costs some
    thirty times the arithmetic on a plan's few dozen nodes). Laid out as NumPy's is (the
    transpose of a ``(degree + 1, N)`` array), so that products with it round alike too."""
    out = np.empty((degree + 1, t.shape[0]))
    for i in range(t.shape[0]):
        x = t[i]
        out[0, i] = x * 0.0 + 1.0
        if degree > 0:
            x2 = 2.0 * x
            out[1, i] = x
            for k in range(2, degree + 1):
                out[k, i] = out[k - 1, i] * x2 - out[k - 2, i]
    return out.T


@compiled
def chebyshev_values(t: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """The Chebyshev series of coefficients ``coef`` ``(m + 1, d)`` at ``t`` ``(N,)``:
    ``(N, d)``, by Clenshaw's recurrence in the order NumPy's ``chebval`` takes it, so the
    same bits (a smoothed path is evaluated at thousands of points a plan, and NumPy's
    arrays per step of the recurrence cost more than its arithmetic)."""
    n, d = coef.shape
    out = np.empty((t.shape[0], d))
    for i in range(t.shape[0]):
        x = t[i]
        x2 = 2.0 * x
        for k in range(d):
            if n == 1:
                c0, c1 = coef[0, k], 0.0
            elif n == 2:
                c0, c1 = coef[0, k], coef[1, k]
            else:
                c0, c1 = coef[n - 2, k], coef[n - 1, k]
                for j in range(3, n + 1):
                    tmp = c0
                    c0 = coef[n - j, k] - c1
                    c1 = tmp + c1 * x2
            out[i, k] = c0 + c1 * x
    return out


@compiled
def max_speed_curve(d1: np.ndarray, d2: np.ndarray, v: np.ndarray, a: np.ndarray
                    ) -> np.ndarray:
    """:func:`core.motion.timing._max_speed_curve` per grid point (``d1``, ``d2``: the path's
    first and second derivatives ``(K, dof)``; ``v``, ``a``: the limits ``(dof,)``): the
    largest square speed the velocity limits allow and the acceleration limits leave room
    for, the same operations in the same order as the plain statement, so the same bits."""
    K, dof = d1.shape
    out = np.empty(K)
    c = np.empty(dof)
    b = np.empty(dof)
    moving = np.empty(dof, dtype=np.bool_)
    for r in range(K):
        vel = math.inf
        still = math.inf
        for k in range(dof):
            moving[k] = abs(d1[r, k]) > 1e-12
            if moving[k]:
                q = v[k] / abs(d1[r, k])
                vel = min(vel, q * q)
                c[k] = a[k] / abs(d1[r, k])
                b[k] = d2[r, k] / d1[r, k]
            elif abs(d2[r, k]) > 0.0:
                still = min(still, a[k] / abs(d2[r, k]))
        pair = math.inf
        for i in range(dof):
            if not moving[i]:
                continue
            for j in range(i + 1, dof):
                if moving[j]:
                    spread = abs(b[i] - b[j])
                    if spread > 0.0:
                        pair = min(pair, (c[i] + c[j]) / spread)
        out[r] = min(min(vel, 1e12), min(pair, still))
    return out


@compiled
def speed_profile(d1: np.ndarray, d2: np.ndarray, du: np.ndarray, a: np.ndarray,
                  ramp: np.ndarray, mvc: np.ndarray) -> np.ndarray:
    """The timing's two passes (:func:`core.motion.timing._profile`) on a grid of ``K``
    intervals: the path's derivatives ``d1``, ``d2`` ``(K + 1, dof)`` at the grid points,
    the intervals' lengths ``du`` ``(K,)``, the acceleration limits ``a`` ``(dof,)`` and
    their ramp ``ramp`` ``(K,)`` per interval, the speed limit curve ``mvc`` ``(K + 1,)``.
    Returns the square speed ``x`` ``(K + 1,)``, at rest at both ends.

    Backward, from rest at the end: the largest square speed at each grid point from which
    the motion can still brake, ``reach[r] = min(cap[r], min_k(gain[r, k] reach[r + 1] +
    offset[r, k]))``, with ``gain``, ``offset`` and ``cap`` (the speed limit curve, and the
    square speed at which the hardest allowed acceleration would stall within the step) from
    each interval's first grid point. Forward, from rest: accelerating as hard as allowed,
    ``u'' <= min_k(push[i, k] + lean[i, k] x)`` (none past ``still[i]``), within ``reach``.
    Each quantity is the same operations in the same order as their statement in NumPy (kept
    in the tests), so the same bits."""
    K, dof = du.shape[0], d1.shape[1]
    gain = np.empty((K, dof))
    offset = np.empty((K, dof))
    push = np.empty((K, dof))
    lean = np.empty((K, dof))
    cap = np.empty(K)
    still = np.empty(K)
    for r in range(K):
        stall = math.inf
        stop = math.inf
        for k in range(dof):
            scaled = a[k] * ramp[r]
            if abs(d1[r, k]) > 1e-12:
                beta = -d2[r, k] / d1[r, k]
                alpha = -scaled / abs(d1[r, k])
                slope = 1.0 + 2.0 * du[r] * beta
                if slope > 0.0:
                    gain[r, k] = 1.0 / slope
                    offset[r, k] = -2.0 * du[r] * alpha / slope
                else:
                    gain[r, k] = 0.0
                    offset[r, k] = math.inf
                    if slope < 0.0:
                        stall = min(stall, -2.0 * du[r] * alpha / -slope)
                push[r, k] = scaled / abs(d1[r, k])
                lean[r, k] = beta
            else:
                gain[r, k] = 0.0
                offset[r, k] = math.inf
                push[r, k] = math.inf
                lean[r, k] = 0.0
                if abs(d2[r, k]) > 0.0:
                    stop = min(stop, scaled / abs(d2[r, k]))
        cap[r] = min(mvc[r], stall)
        still[r] = stop
    reach = np.zeros(K + 1)
    after = 0.0
    for r in range(K - 1, -1, -1):
        best = cap[r]
        for k in range(dof):
            value = after * gain[r, k] + offset[r, k]
            if value < best:
                best = value
        reach[r] = after = best
    reach[0] = 0.0
    x = np.zeros(K + 1)
    xi = 0.0
    for i in range(K):
        if xi > still[i]:
            hi = -math.inf
        else:
            hi = math.inf
            for k in range(dof):
                value = push[i, k] + lean[i, k] * xi
                if value < hi:
                    hi = value
        xi = max(0.0, min(reach[i + 1], xi + 2.0 * du[i] * hi))
        x[i + 1] = xi
    return x


@compiled
def _inertia_times(m: float, c: np.ndarray, inertia: np.ndarray, v: np.ndarray,
                   w: np.ndarray) -> tuple[tuple[float, float, float],
                                           tuple[float, float, float]]:
    """A body's spatial inertia (mass ``m``, centre of mass ``c`` ``(3,)``, rotational
    ``inertia`` ``(3, 3)`` about it) times the motion ``(v, w)`` (linear, angular): the force
    ``(m (v + w x c), Ic w + c x m (v + w x c))``, linear part and moment."""
    c0, c1, c2 = c[0], c[1], c[2]
    lin = (m * (v[0] + w[1] * c2 - w[2] * c1), m * (v[1] + w[2] * c0 - w[0] * c2),
           m * (v[2] + w[0] * c1 - w[1] * c0))
    mom = (inertia[0, 0] * w[0] + inertia[0, 1] * w[1] + inertia[0, 2] * w[2]
           + c1 * lin[2] - c2 * lin[1],
           inertia[1, 0] * w[0] + inertia[1, 1] * w[1] + inertia[1, 2] * w[2]
           + c2 * lin[0] - c0 * lin[2],
           inertia[2, 0] * w[0] + inertia[2, 1] * w[1] + inertia[2, 2] * w[2]
           + c0 * lin[1] - c1 * lin[0])
    return lin, mom


@compiled
def chain_rnea(X: np.ndarray, XD: np.ndarray, XDD: np.ndarray, mass: np.ndarray,
               lever: np.ndarray, inertia: np.ndarray, armature: np.ndarray,
               gravity: np.ndarray, parents: np.ndarray, rotation: np.ndarray,
               translation: np.ndarray, axes: np.ndarray, column: np.ndarray,
               frame_parent: int, frame_offset: np.ndarray, sliding: np.ndarray) -> np.ndarray:
    """Joint torques (forces, for joints that slide) ``(N, dof)`` of a chain
    (:class:`core.model.kinematics.Chain`, its arrays after the bodies') at the rows of
    coordinates ``X``, velocities ``XD`` and accelerations ``XDD`` ``(N, dof)``: the
    recursive Newton-Euler algorithm as Pinocchio's ``rnea`` runs it, every motion and force
    in its joint's own frame, the base accelerating against ``gravity`` ``(3,)``. Per joint:
    the body's ``mass``, centre of mass ``lever`` ``(njoints, 3)`` and rotational
    ``inertia`` about it ``(njoints, 3, 3)``, and ``armature`` per coordinate (added times
    the acceleration, as Pinocchio adds it)."""
    n, rows, dof = parents.shape[0], X.shape[0], X.shape[1]
    any_slides = sliding.shape[0] > 0
    out = np.zeros((rows, dof))
    Rl = np.zeros((n, 3, 3))  # each joint's frame in its parent's, at this row
    tl = np.zeros((n, 3))
    w, v = np.zeros((n, 3)), np.zeros((n, 3))  # velocity: angular, linear
    aw, av = np.zeros((n, 3)), np.zeros((n, 3))  # acceleration
    fl, fn = np.zeros((n, 3)), np.zeros((n, 3))  # force: linear, moment
    for r in range(rows):
        av[0, 0], av[0, 1], av[0, 2] = -gravity[0], -gravity[1], -gravity[2]
        for j in range(1, n):
            p = parents[j]
            k = column[j]
            slides = any_slides and sliding[j] != 0
            ax, ay, az = axes[j, 0], axes[j, 1], axes[j, 2]
            t = axis_turn(ax, ay, az, 0.0 if slides else X[r, k])
            for i in range(3):
                for m in range(3):
                    Rl[j, i, m] = (rotation[j, i, 0] * t[0][m] + rotation[j, i, 1] * t[1][m]
                                   + rotation[j, i, 2] * t[2][m])
                tl[j, i] = translation[j, i]
            if slides:
                d = X[r, k]
                for i in range(3):
                    tl[j, i] += d * (rotation[j, i, 0] * ax + rotation[j, i, 1] * ay
                                     + rotation[j, i, 2] * az)
            qd, qdd = XD[r, k], XDD[r, k]
            # The parent's velocity and acceleration seen in this frame: w' = R^T w,
            # v' = R^T (v + w x t); then the joint's own motion S qd (S qdd).
            pw, pv, paw, pav = w[p], v[p], aw[p], av[p]
            t0, t1, t2 = tl[j, 0], tl[j, 1], tl[j, 2]
            cv = (pv[0] + pw[1] * t2 - pw[2] * t1, pv[1] + pw[2] * t0 - pw[0] * t2,
                  pv[2] + pw[0] * t1 - pw[1] * t0)
            ca = (pav[0] + paw[1] * t2 - paw[2] * t1, pav[1] + paw[2] * t0 - paw[0] * t2,
                  pav[2] + paw[0] * t1 - paw[1] * t0)
            for i in range(3):
                w[j, i] = Rl[j, 0, i] * pw[0] + Rl[j, 1, i] * pw[1] + Rl[j, 2, i] * pw[2]
                v[j, i] = Rl[j, 0, i] * cv[0] + Rl[j, 1, i] * cv[1] + Rl[j, 2, i] * cv[2]
                aw[j, i] = Rl[j, 0, i] * paw[0] + Rl[j, 1, i] * paw[1] + Rl[j, 2, i] * paw[2]
                av[j, i] = Rl[j, 0, i] * ca[0] + Rl[j, 1, i] * ca[1] + Rl[j, 2, i] * ca[2]
            # a += S qdd + v x (S qd), the motion cross product.
            sx, sy, sz = ax * qd, ay * qd, az * qd
            if slides:
                av[j, 0] += ax * qdd + w[j, 1] * sz - w[j, 2] * sy
                av[j, 1] += ay * qdd + w[j, 2] * sx - w[j, 0] * sz
                av[j, 2] += az * qdd + w[j, 0] * sy - w[j, 1] * sx
                v[j, 0] += sx
                v[j, 1] += sy
                v[j, 2] += sz
            else:
                w[j, 0] += sx
                w[j, 1] += sy
                w[j, 2] += sz
                av[j, 0] += v[j, 1] * sz - v[j, 2] * sy
                av[j, 1] += v[j, 2] * sx - v[j, 0] * sz
                av[j, 2] += v[j, 0] * sy - v[j, 1] * sx
                aw[j, 0] += ax * qdd + w[j, 1] * sz - w[j, 2] * sy
                aw[j, 1] += ay * qdd + w[j, 2] * sx - w[j, 0] * sz
                aw[j, 2] += az * qdd + w[j, 0] * sy - w[j, 1] * sx
            # The body's force f = I a + v x* (I v).
            wj, vj = w[j], v[j]
            hl, hn = _inertia_times(mass[j], lever[j], inertia[j], vj, wj)
            gl, gn = _inertia_times(mass[j], lever[j], inertia[j], av[j], aw[j])
            # (v, w) x* (f, n) = (w x f, w x n + v x f).
            fl[j, 0] = gl[0] + wj[1] * hl[2] - wj[2] * hl[1]
            fl[j, 1] = gl[1] + wj[2] * hl[0] - wj[0] * hl[2]
            fl[j, 2] = gl[2] + wj[0] * hl[1] - wj[1] * hl[0]
            fn[j, 0] = (gn[0] + wj[1] * hn[2] - wj[2] * hn[1] + vj[1] * hl[2]
                        - vj[2] * hl[1])
            fn[j, 1] = (gn[1] + wj[2] * hn[0] - wj[0] * hn[2] + vj[2] * hl[0]
                        - vj[0] * hl[2])
            fn[j, 2] = (gn[2] + wj[0] * hn[1] - wj[1] * hn[0] + vj[0] * hl[1]
                        - vj[1] * hl[0])
        # Backward: each joint's torque is its axis on its force; the force passes to the
        # parent as f' = R f, n' = R n + t x R f.
        for j in range(n - 1, 0, -1):
            k = column[j]
            slides = any_slides and sliding[j] != 0
            if slides:
                tau = axes[j, 0] * fl[j, 0] + axes[j, 1] * fl[j, 1] + axes[j, 2] * fl[j, 2]
            else:
                tau = axes[j, 0] * fn[j, 0] + axes[j, 1] * fn[j, 1] + axes[j, 2] * fn[j, 2]
            out[r, k] = tau + armature[k] * XDD[r, k]
            p = parents[j]
            if p > 0:
                rf0 = Rl[j, 0, 0] * fl[j, 0] + Rl[j, 0, 1] * fl[j, 1] + Rl[j, 0, 2] * fl[j, 2]
                rf1 = Rl[j, 1, 0] * fl[j, 0] + Rl[j, 1, 1] * fl[j, 1] + Rl[j, 1, 2] * fl[j, 2]
                rf2 = Rl[j, 2, 0] * fl[j, 0] + Rl[j, 2, 1] * fl[j, 1] + Rl[j, 2, 2] * fl[j, 2]
                t0, t1, t2 = tl[j, 0], tl[j, 1], tl[j, 2]
                fl[p, 0] += rf0
                fl[p, 1] += rf1
                fl[p, 2] += rf2
                for i in range(3):
                    fn[p, i] += (Rl[j, i, 0] * fn[j, 0] + Rl[j, i, 1] * fn[j, 1]
                                 + Rl[j, i, 2] * fn[j, 2])
                fn[p, 0] += t1 * rf2 - t2 * rf1
                fn[p, 1] += t2 * rf0 - t0 * rf2
                fn[p, 2] += t0 * rf1 - t1 * rf0
    return out


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    grid = np.ones((2, 1))
    chebyshev_values(np.ones(2), grid)
    chebyshev_vander(np.ones(2), 3)
    mvc = max_speed_curve(grid, grid, np.ones(1), np.ones(1))
    speed_profile(grid, grid, np.ones(1), np.ones(1), np.ones(1), mvc)
    one = np.ones((1, 1))
    chain_rnea(one, one, one, np.ones(2), np.zeros((2, 3)), np.tile(np.eye(3), (2, 1, 1)),
               np.zeros(1), np.array([0.0, 0.0, -9.81]), *sample_chain())
