"""The paper's smoother: system (9), degree raising, pieces, and its invariants."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from core.errors import InvalidInputError
from core.motion.smoothing import MAX_DEGREE, fit_piece, smooth


def paper_system_9(x: np.ndarray, m: int) -> np.ndarray:
    """System (9) as printed, in raw monomials i^(m-j): coefficients a_0..a_m of one
    coordinate, F(i) = sum_j a_j i^(m-j)."""
    n = len(x)
    i = np.arange(n, dtype=float)
    V = np.column_stack([i ** (m - j) for j in range(m + 1)])  # F(i) = V @ a
    rows, rhs = [], []
    inner = slice(1, n - 1)
    for j in range(m - 1):  # sum_{i=1}^{n-2} (F(i) - x_i) i^(m-j) = 0
        w = i[inner] ** (m - j)
        rows.append(w @ V[inner])
        rhs.append(w @ x[inner])
    rows.append(V[n - 1])  # F(n-1) = x_{n-1}
    rhs.append(x[n - 1])
    rows.append(V[0])  # F(0) = x_0
    rhs.append(x[0])
    return np.linalg.solve(np.array(rows), np.array(rhs))


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5])
def test_solves_the_same_problem_as_system_9(m: int) -> None:
    rng = np.random.default_rng(m)
    x = np.cumsum(rng.normal(size=(12, 2)), axis=0)
    piece = fit_piece(x, m)
    i = np.arange(len(x), dtype=float)
    for k in range(x.shape[1]):
        a = paper_system_9(x[:, k], m)
        literal = np.column_stack([i ** (m - j) for j in range(m + 1)]) @ a
        np.testing.assert_allclose(piece.evaluate(i)[:, k], literal, atol=1e-8)


def test_a_polynomial_path_is_recovered_exactly() -> None:
    i = np.arange(15, dtype=float)
    x = np.column_stack([0.5 - 0.2 * i + 0.03 * i**2 - 0.001 * i**3,
                         1.0 + 0.01 * i**2, 0.1 * i])
    path = smooth(x, step=1e-7)  # a bound so tight that only the exact degree passes
    assert path.degrees == (3,)
    u = np.linspace(0.0, 14.0, 57)
    expected = np.column_stack([0.5 - 0.2 * u + 0.03 * u**2 - 0.001 * u**3,
                                1.0 + 0.01 * u**2, 0.1 * u])
    np.testing.assert_allclose(path.evaluate(u), expected, atol=1e-9)


def test_the_degree_rises_until_the_bound_holds() -> None:
    # An L-shaped grid path (3-D, step 0.1): a straight line between the ends misses the
    # corner by far more than 0.5 sqrt(3) r.
    r = 0.1
    x = np.array([[k * r, 0.0, 0.0] for k in range(6)]
                 + [[5 * r, k * r, 0.0] for k in range(1, 6)])
    path = smooth(x, step=r)
    (m,) = path.degrees
    assert m > 1
    assert path.max_deviation < path.bound == pytest.approx(0.5 * math.sqrt(3) * r)
    dev_below = np.max(np.linalg.norm(fit_piece(x, m - 1).evaluate(np.arange(11.0)) - x,
                                      axis=1))
    assert dev_below >= path.bound  # the degree below did not do


def test_long_paths_are_split_into_c2_pieces() -> None:
    u = np.arange(120, dtype=float)
    x = np.column_stack([np.sin(u / 4.0), np.cos(u / 7.0), 0.01 * u])
    path = smooth(x, step=0.02)
    assert len(path.pieces) > 1
    assert max(path.degrees) <= MAX_DEGREE
    assert path.max_deviation < path.bound
    for a, b in zip(path.pieces[:-1], path.pieces[1:], strict=True):
        assert a.u1 == b.u0
        joint = np.array([a.u1])
        for d in (0, 1, 2):
            np.testing.assert_allclose(a.evaluate(joint, d), b.evaluate(joint, d),
                                       atol=1e-7, rtol=1e-6)



def test_a_point_is_evaluated_by_its_own_piece_in_any_order() -> None:
    """Points sorted, shuffled, on the pieces' joins, before the start and past the end: each
    gets what its own piece gives it alone ([u0, u1), the last piece's end included, the
    first piece below its start, the last past its end), to the bit, for every derivative."""
    u = np.arange(120, dtype=float)
    path = smooth(np.column_stack([np.sin(u / 4.0), np.cos(u / 7.0), 0.01 * u]), step=0.02)
    pieces = path.pieces
    assert len(pieces) > 2
    joins = [p.u0 for p in pieces[1:]]
    points = np.concatenate([np.linspace(-1.0, path.length_u + 1.0, 777), joins,
                             [0.0, path.length_u]])
    shuffled = np.random.default_rng(0).permutation(points)

    def own(v: float) -> int:
        return next((k for k, p in enumerate(pieces) if v < p.u1), len(pieces) - 1)

    for d in (0, 1, 2):
        for where in (points, shuffled):
            alone = np.vstack([pieces[own(v)].evaluate(np.array([v]), d) for v in where])
            np.testing.assert_array_equal(path.evaluate(where, d), alone)

@pytest.mark.parametrize("limited", [False, True])
def test_a_tightened_smoothing_starts_at_the_degrees_reached_with_the_same_result(
        monkeypatch: pytest.MonkeyPatch, limited: bool) -> None:
    """Smoothing the same nodes with half the step, from the degrees the looser smoothing
    reached per range of nodes, gives the same pieces as from degree 1, with fewer fits
    (every lower degree failed the looser bound); also where limits hold the curve in."""
    import core.motion.smoothing as smoothing

    rng = np.random.default_rng(3)
    steps = rng.choice([-1, 0, 1], size=(60, 4)) * 0.1
    x = np.vstack([np.zeros(4), np.cumsum(steps, axis=0)])
    bounds = ({"lower": x.min(axis=0), "upper": x.max(axis=0)} if limited else {})
    fits = []
    real = smoothing.fit_piece

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        fits.append(args[1])
        return real(*args, **kwargs)

    monkeypatch.setattr(smoothing, "fit_piece", counted)
    reached: dict[tuple[int, int], int] = {}
    smooth(x, 0.1, reached=reached, **bounds)
    assert reached and max(reached.values()) > 2
    for step in (0.05, 0.025):
        fits.clear()
        cold = smooth(x, step, **bounds)
        cold_fits = len(fits)
        fits.clear()
        warm = smooth(x, step, reached=reached, **bounds)
        assert len(fits) < cold_fits
        assert len(warm.pieces) == len(cold.pieces)
        for a, b in zip(warm.pieces, cold.pieces, strict=True):
            assert (a.u0, a.u1) == (b.u0, b.u1)
            np.testing.assert_array_equal(a.coef, b.coef)
        assert warm.limit_excess == cold.limit_excess


def test_halvings_tighten_the_pieces_at_their_nodes_and_leave_the_others() -> None:
    """The bound halved at a few nodes: the pieces over them keep within half the bound
    there, every other piece is the one the plain smoothing made (to the bit), and the
    pieces still meet with the same derivatives."""
    rng = np.random.default_rng(5)
    steps = rng.choice([-1, 0, 1], size=(80, 4)) * 0.1
    x = np.vstack([np.zeros(4), np.cumsum(steps, axis=0)])
    plain = smooth(x, 0.1)
    assert len(plain.pieces) > 2
    # Halved around the middle of a piece that uses more than half the bound.
    wide = next(p for p in plain.pieces if p.u1 - p.u0 >= 4 and np.max(np.linalg.norm(
        p.evaluate(np.arange(p.u0, p.u1 + 1)) - x[int(p.u0):int(p.u1) + 1], axis=1))
        >= 0.5 * plain.bound)
    halvings = np.zeros(len(x), dtype=int)
    middle = int(wide.u0 + wide.u1) // 2
    halvings[middle - 1:middle + 2] = 1
    tight = smooth(x, 0.1, halvings=halvings)
    assert tight.bound == plain.bound
    touched = 0
    for piece in tight.pieces:
        nodes = np.arange(math.ceil(piece.u0), math.floor(piece.u1) + 1)
        deviation = np.max(np.linalg.norm(piece.evaluate(nodes) - x[nodes], axis=1))
        if np.any(halvings[nodes]):
            touched += 1
            assert deviation < 0.5 * plain.bound
        else:
            same = [p for p in plain.pieces if (p.u0, p.u1) == (piece.u0, piece.u1)]
            assert same, (piece.u0, piece.u1)
            np.testing.assert_array_equal(same[0].coef, piece.coef)
    assert touched
    assert tight.degrees != plain.degrees
    for a, b in itertools.pairwise(tight.pieces):
        for d in (0, 1, 2):
            np.testing.assert_allclose(a.evaluate(np.array([a.u1]), d),
                                       b.evaluate(np.array([b.u0]), d), atol=1e-7, rtol=1e-6)
    with pytest.raises(InvalidInputError) as err:
        smooth(x, 0.1, halvings=halvings[:-1])
    assert err.value.field == "halvings"
    with pytest.raises(InvalidInputError) as err:
        smooth(x, 0.1, halvings=-halvings)
    assert err.value.field == "halvings"


def test_joint_tables_use_the_joint_space_bound() -> None:
    rng = np.random.default_rng(1)
    steps = rng.choice([-1, 0, 1], size=(30, 7)) * 0.1
    x = np.vstack([np.zeros(7), np.cumsum(steps, axis=0)])
    path = smooth(x, step=0.1)
    assert path.bound == pytest.approx(0.5 * math.sqrt(7) * 0.1)
    assert path.max_deviation < path.bound


def test_bad_input() -> None:
    with pytest.raises(InvalidInputError) as err:
        smooth(np.zeros((1, 3)), step=0.1)
    assert err.value.field == "nodes"
    with pytest.raises(InvalidInputError) as err:
        smooth(np.array([[0.0, 0.0], [np.nan, 1.0]]), step=0.1)
    assert err.value.field == "nodes"
    with pytest.raises(InvalidInputError) as err:
        smooth(np.zeros((3, 3)), step=0.0)
    assert err.value.field == "step"


node_tables = st.integers(2, 40).flatmap(lambda n: st.integers(1, 7).flatmap(
    lambda d: arrays(np.float64, (n, d), elements=st.floats(-3, 3))))


@settings(max_examples=150, deadline=None)
@given(x=node_tables, step=st.sampled_from([0.01, 0.05, 0.1, 0.3]))
def test_endpoints_exact_and_deviation_bounded(x: np.ndarray, step: float) -> None:
    path = smooth(x, step=step)
    ends = path.evaluate(np.array([0.0, len(x) - 1.0]))
    np.testing.assert_allclose(ends, x[[0, -1]], atol=1e-7)
    u = np.arange(len(x), dtype=float)
    deviation = np.max(np.linalg.norm(path.evaluate(u) - x, axis=1))
    assert deviation == pytest.approx(path.max_deviation)
    assert deviation < path.bound or deviation < 1e-7
