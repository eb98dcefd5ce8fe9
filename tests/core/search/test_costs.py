"""The evaluation functions' edge costs: batch and single rows agree to the last bit."""

from __future__ import annotations

import numpy as np

from core.search._kernels import time_costs
from core.search.costs import EnergyCriterion, TimeCriterion


def test_edge_costs_do_not_depend_on_how_many_rows_are_asked_together() -> None:
    # Lattice costs tie exactly, and the search breaks ties by them: an estimate made for one
    # vertex must equal the same estimate made in a batch (a matrix product's does not).
    rng = np.random.default_rng(0)
    DX = rng.normal(size=(300, 7))
    for criterion in (EnergyCriterion(force=np.array([87.0] * 4 + [12.0] * 3), lever_m=1.1),
                      TimeCriterion(velocity=np.array([2.175] * 4 + [2.61] * 3),
                                    ee_speed_mps=3.0)):
        alone = np.array([criterion.edge(dx) for dx in DX])
        for n in (1, 2, 7, 12, 14, 33, 300):
            np.testing.assert_array_equal(criterion.edges(DX[:n]), alone[:n])
        assert np.all(alone > 0)


def test_energy_sums_run_in_joint_order() -> None:
    # The same bits on every machine and in the compiled search: each row summed joint by
    # joint (NumPy's einsum, used before, pairs its terms by the processor's vector width).
    rng = np.random.default_rng(1)
    force = np.array([87.0] * 4 + [12.0] * 3)
    DX = rng.normal(size=(200, 7))
    in_order = []
    for dx in DX:
        s = 0.0
        for k in range(7):
            s += abs(float(dx[k])) * float(force[k])
        in_order.append(s)
    criterion = EnergyCriterion(force=force, lever_m=1.1)
    np.testing.assert_array_equal(criterion.edges(DX), np.array(in_order))


def test_time_costs_compiled_match_the_criterion() -> None:
    # The compiled search estimates with time_costs; the criterion with NumPy: the same bits.
    rng = np.random.default_rng(2)
    velocity = np.array([2.175] * 4 + [2.61] * 3)
    DX = rng.normal(size=(200, 7))
    criterion = TimeCriterion(velocity=velocity, ee_speed_mps=3.0)
    np.testing.assert_array_equal(time_costs(DX, velocity), criterion.edges(DX))
