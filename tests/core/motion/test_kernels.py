"""The timing's compiled kernels against plain NumPy and Python statements of the same
computations, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.motion._kernels import (
    chebyshev_values,
    chebyshev_vander,
    max_speed_curve,
    speed_profile,
)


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


def _plain_profile(d1: np.ndarray, d2: np.ndarray, du: np.ndarray, a: np.ndarray,
                   ramp: np.ndarray, mvc: np.ndarray) -> list[float]:
    """The two passes in NumPy and plain Python: each interval's quantities as arrays,
    then the recurrences step by step."""
    moving = np.abs(d1) > 1e-12
    safe = np.where(moving, d1, 1.0)
    beta = np.where(moving, -d2 / safe, 0.0)
    scaled = a[None, :] * ramp[:, None]
    alpha = np.where(moving[:-1], -scaled / np.abs(safe[:-1]), -np.inf)
    slope = 1.0 + 2.0 * du[:, None] * beta[:-1]
    braking = moving[:-1] & (slope > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(braking, 1.0 / slope, 0.0)
        offset = np.where(braking, -2.0 * du[:, None] * alpha / slope, np.inf)
        stall = np.where(moving[:-1] & (slope < 0), -2.0 * du[:, None] * alpha / -slope,
                         np.inf).min(axis=1)
        push = np.where(moving[:-1], scaled / np.abs(safe[:-1]), np.inf)
        still = np.where(~moving[:-1] & (np.abs(d2[:-1]) > 0), scaled / np.abs(d2[:-1]),
                         np.inf).min(axis=1)
    cap = np.minimum(mvc[:-1], stall)
    lean = np.where(moving[:-1], beta[:-1], 0.0)
    reach = _plain_reach(gain, offset, cap)
    return _plain_speed(push, lean, still, du, reach)


@pytest.mark.parametrize("seed", range(4))
def test_timing_passes_match_their_plain_statement(seed: int) -> None:
    """Bit for bit, on a path with joints standing still, bends sharp enough to stall a
    step, and an acceleration limit ramped at the ends."""
    rng = np.random.default_rng(seed)
    K, dof = 400, 7
    d1 = rng.normal(size=(K + 1, dof))
    d1[rng.random((K + 1, dof)) < 0.1] = 0.0
    d2 = rng.normal(size=(K + 1, dof)) * rng.choice([1.0, 40.0], size=(K + 1, dof))
    d2[rng.random((K + 1, dof)) < 0.1] = 0.0
    du = rng.uniform(0.005, 0.05, size=K)
    a = rng.uniform(1.0, 20.0, size=dof)
    ramp = np.clip(np.minimum(np.arange(K), K - np.arange(K)) / 30.0, 0.0, 1.0) ** (1 / 3)
    mvc = max_speed_curve(d1, d2, rng.uniform(0.5, 3.0, size=dof), a)
    x = speed_profile(d1, d2, du, a, ramp, mvc)
    np.testing.assert_array_equal(x, _plain_profile(d1, d2, du, a, ramp, mvc))
    assert x[0] == x[-1] == 0.0 and np.any(x > 0) and np.all(x <= mvc)


def _plain_max_speed(d1: np.ndarray, d2: np.ndarray, v: np.ndarray,
                     a: np.ndarray) -> np.ndarray:
    """The speed limit curve in NumPy: every pair of joints at every grid point at once."""
    moving = np.abs(d1) > 1e-12
    safe = np.where(moving, d1, 1.0)
    i, j = np.triu_indices(d1.shape[1], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        vel = np.min(np.where(moving, (v / np.abs(safe)) ** 2, np.inf), axis=1)
        c = a / np.abs(safe)
        b = d2 / safe
        spread = np.abs(b[:, i] - b[:, j])
        pair = np.where(moving[:, i] & moving[:, j] & (spread > 0),
                        (c[:, i] + c[:, j]) / spread, np.inf)
        still = np.where(~moving & (np.abs(d2) > 0), a / np.abs(d2), np.inf)
    return np.minimum(np.minimum(vel, 1e12),
                      np.minimum(pair.min(axis=1, initial=np.inf),
                                 still.min(axis=1, initial=np.inf)))


@pytest.mark.parametrize("seed", range(3))
def test_speed_limit_curve_matches_its_plain_statement(seed: int) -> None:
    """Bit for bit, with joints standing still (cusps), joints bending alike (no pair bound)
    and a path at rest (the cap)."""
    rng = np.random.default_rng(seed)
    K, dof = 500, 7
    d1 = rng.normal(size=(K, dof))
    d1[rng.random((K, dof)) < 0.1] = 0.0
    d1[rng.random((K, dof)) < 0.05] = 1e-13  # below the moving threshold
    d2 = rng.normal(size=(K, dof))
    d2[rng.random((K, dof)) < 0.1] = 0.0
    d2[5] = d1[5] * 0.5  # every joint bends alike: no pair bounds the speed
    d1[7] = 0.0  # at rest
    d2[7] = 0.0
    v, a = rng.uniform(0.5, 3.0, size=dof), rng.uniform(1.0, 20.0, size=dof)
    out = max_speed_curve(d1, d2, v, a)
    np.testing.assert_array_equal(out, _plain_max_speed(d1, d2, v, a))
    assert out[7] == 1e12 and np.all(out > 0)


@pytest.mark.parametrize("degree", [0, 1, 2, 5, 12])
def test_chebyshev_values_are_numpys_bit_for_bit(degree: int) -> None:
    from numpy.polynomial import chebyshev as cheb

    rng = np.random.default_rng(degree)
    coef = rng.normal(size=(degree + 1, 7)) * 10.0 ** rng.uniform(-3, 3, size=(degree + 1, 1))
    t = np.concatenate([rng.uniform(-1.0, 1.0, size=300), [-1.0, 1.0, 0.0, 1.5]])
    np.testing.assert_array_equal(chebyshev_values(t, coef), cheb.chebval(t, coef).T)


@pytest.mark.parametrize("degree", [0, 1, 2, 7, 12])
def test_chebyshev_basis_is_numpys_bit_for_bit(degree: int) -> None:
    from numpy.polynomial import chebyshev as cheb

    rng = np.random.default_rng(degree)
    t = np.concatenate([rng.uniform(-1.0, 1.0, size=200), [-1.0, 1.0, 0.0]])
    np.testing.assert_array_equal(chebyshev_vander(t, degree), cheb.chebvander(t, degree))
