"""Compiled kernels of the timing (Numba): the backward pass's braking reach and the forward
pass's push, per grid interval (:mod:`core.motion.timing`), each tested against the plain
statement of its recurrence.
"""

from __future__ import annotations

import math

import numpy as np

from core._jit import compiled

__all__ = ["brake_reach", "push_speed", "warm_up"]


@compiled
def brake_reach(gain: np.ndarray, offset: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """The timing's backward pass (:func:`core.motion.timing._profile`): from rest at the end, the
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


@compiled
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


def warm_up() -> None:
    """Compile (or load from the cache) every kernel here, with the callers' argument types."""
    grid = np.ones((2, 1))
    reach = brake_reach(grid, grid, np.ones(2))
    push_speed(grid, grid, np.ones(2), np.ones(2), reach)
