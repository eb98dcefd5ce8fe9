"""The search's compiled helpers against plain statements of the same loops."""

from __future__ import annotations

import math

import numpy as np

from core.search._kernels import nearest_row_distance


def test_nearest_row_distance_is_the_least_max_norm_distance() -> None:
    rng = np.random.default_rng(6)
    rows, x = rng.normal(size=(40, 7)), rng.normal(size=7)
    for n in (1, 7, 40):
        assert nearest_row_distance(rows, n, x) == np.min(np.max(np.abs(rows[:n] - x), axis=1))
    assert nearest_row_distance(rows, 0, x) == math.inf
