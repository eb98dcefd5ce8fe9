"""Compiled kernels of the timing (Numba): the speed limit curve, and the backward pass's
braking reach and the forward pass's push with what they read of each grid interval
(:mod:`core.motion.timing`), each tested against the plain statement in NumPy.
"""

from __future__ import annotations

import math

import numpy as np

from core._jit import compiled

__all__ = [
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


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    grid = np.ones((2, 1))
    chebyshev_values(np.ones(2), grid)
    chebyshev_vander(np.ones(2), 3)
    mvc = max_speed_curve(grid, grid, np.ones(1), np.ones(1))
    speed_profile(grid, grid, np.ones(1), np.ones(1), np.ones(1), mvc)
