"""The search's compiled helpers against plain statements of the same loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.search._kernels import nearest_node, nearest_row_distance


def test_nearest_row_distance_is_the_least_max_norm_distance() -> None:
    rng = np.random.default_rng(6)
    rows, x = rng.normal(size=(40, 7)), rng.normal(size=7)
    for n in (1, 7, 40):
        assert nearest_row_distance(rows, n, x) == np.min(np.max(np.abs(rows[:n] - x), axis=1))
    assert nearest_row_distance(rows, 0, x) == math.inf


@pytest.mark.parametrize("dof", [2, 6, 7, 8, 9, 17])
def test_nearest_node_is_numpys_argmin(dof: int) -> None:
    """The trees' nearest node: the same as NumPy's argmin of the scaled squared distances
    (summed pairwise, as NumPy sums a row), ties to the first, over the first n rows only."""
    rng = np.random.default_rng(dof)
    x = rng.normal(size=(500, dof)) * 10.0 ** rng.uniform(-3, 1, size=dof)
    x[250] = x[100]  # a tie
    scale = rng.uniform(0.01, 1.0, size=dof)
    for n in (1, 137, 400):
        for _ in range(40):
            q = rng.normal(size=dof)
            if _ == 0:
                q = x[100].copy()
            want = int(np.argmin((((x[:n] - q) * scale) ** 2).sum(axis=1)))
            assert nearest_node(x, n, q, scale) == want
