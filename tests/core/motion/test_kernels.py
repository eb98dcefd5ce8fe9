"""The timing's compiled passes against plain Python statements of the same recurrences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.motion._kernels import brake_reach, push_speed


def _plain_reach(gain: np.ndarray, offset: np.ndarray, cap: np.ndarray) -> list[float]:
    reach = [0.0] * (len(cap) + 1)
    for r in range(len(cap) - 1, -1, -1):
        reach[r] = min(cap[r], min(reach[r + 1] * g + o
                                   for g, o in zip(gain[r], offset[r], strict=True)))
    reach[0] = 0.0
    return reach


def _plain_speed(push, lean, still, du, reach) -> list[float]:
    x = [0.0] * (len(du) + 1)
    for i in range(len(du)):
        hi = (-math.inf if x[i] > still[i]
              else min(p + q * x[i] for p, q in zip(push[i], lean[i], strict=True)))
        x[i + 1] = max(0.0, min(reach[i + 1], x[i] + 2.0 * du[i] * hi))
    return x


@pytest.mark.parametrize("seed", range(3))
def test_timing_passes_match_their_plain_statement(seed: int) -> None:
    rng = np.random.default_rng(seed)
    K, dof = 400, 7
    gain = rng.uniform(0.0, 1.2, size=(K, dof))
    offset = rng.uniform(0.0, 5.0, size=(K, dof))
    offset[rng.random((K, dof)) < 0.2] = np.inf  # joints that do not brake there
    cap = rng.uniform(1.0, 50.0, size=K)
    reach = brake_reach(gain, offset, cap)
    np.testing.assert_array_equal(reach, _plain_reach(gain, offset, cap))
    assert reach[0] == reach[-1] == 0.0 and np.all(reach[1:-1] > 0)
    push = rng.uniform(0.5, 10.0, size=(K, dof))
    push[rng.random((K, dof)) < 0.2] = np.inf
    lean = rng.normal(size=(K, dof))
    still = np.where(rng.random(K) < 0.05, rng.uniform(0.0, 5.0, size=K), np.inf)
    du = rng.uniform(0.01, 0.1, size=K)
    x = push_speed(push, lean, still, du, reach)
    np.testing.assert_array_equal(x, _plain_speed(push, lean, still, du, reach))
    assert np.all(x <= np.maximum(reach, 0.0)) and np.any(x > 0)
