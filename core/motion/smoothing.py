"""The paper's smoother: a table of plan nodes replaced by polynomials of the node index.

Given n nodes ``x_i`` (rows, any dimension d: 3-D points as in the paper, or joint states) on a
grid of step r, each coordinate becomes a polynomial F of degree m in the node index i, with:

- the first and last node kept exactly (6): F(0) = x_0, F(n-1) = x_{n-1};
- the inner nodes fitted by system (9): the residuals F(i) - x_i, i = 1..n-2, orthogonal to
  i^m, ..., i^2 (the paper's first m-1 normal equations), the two end conditions closing the
  system.

The degree starts at m = 1 (the straight line between the ends) and rises until the largest
distance between a node and the polynomial at the same index is below half the grid cell's
diagonal, 0.5 sqrt(d) r (0.5 sqrt(3) r for the paper's 3-D points). One check is added to the
paper's: between nodes the polynomial must also stay near the straight lines joining them
(within twice the bound plus half the largest node spacing), or a high degree fixed by few
nodes could swing away where nothing was checked.

System (9) is solved in a well-conditioned form: the index is scaled to s = i / (n - 1) in
[0, 1], the polynomial is written in Chebyshev polynomials of t = 2 s - 1, and the orthogonality
conditions use an orthonormal basis (QR) of the same space as s^2, ..., s^m on the inner nodes.
The space, and so the solution, is that of system (9); only the arithmetic differs. (Note that
system (9) is not the least-squares optimum under the end constraints: that would also make the
residuals orthogonal to i and 1 up to the constraints' multipliers. The paper's system is kept.)

Where one polynomial would need a degree above ``max_degree``, the nodes are split into pieces
that meet at a node; there both pieces take the same first and second derivative (central
differences of the nodes), so the path is continuous in position, velocity and acceleration
(in the node index).

Position limits (``lower``, ``upper``) are a further condition of acceptance, as the deviation
bound is: a piece whose range (exact, from the real roots of its derivative) leaves the limits
is not taken; a higher degree (which follows the nodes more closely) is tried, then the split.
Nodes inside the limits do not always allow that: where even the smallest pieces leave them,
:attr:`SmoothPath.limit_excess` says by how much, and the caller keeps to the straight lines
between the nodes there (:func:`core.pipeline.plan_motion`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as cheb
from scipy.linalg import null_space
from scipy.optimize import minimize, nnls

from core.errors import InvalidInputError
from core.motion._kernels import chebyshev_values, chebyshev_vander

__all__ = ["LIMIT_TOLERANCE", "MAX_DEGREE", "Piece", "SmoothPath", "fit_piece", "hold_within",
           "limit_excess", "piece_range", "smooth"]

#: Degree cap. Beyond about a dozen, an interpolating polynomial through evenly spaced nodes
#: swings between them (Runge's phenomenon) even while the node deviation shrinks, so the path
#: would leave the checked corridor between nodes; pieces of lower degree are used instead.
MAX_DEGREE = 12


@dataclass(frozen=True)
class Piece:
    """One polynomial piece over node indices [u0, u1]: Chebyshev coefficients ``(m+1, d)`` in
    t = 2 (u - u0) / (u1 - u0) - 1."""

    u0: float
    u1: float
    coef: np.ndarray

    @property
    def degree(self) -> int:
        return self.coef.shape[0] - 1

    def evaluate(self, u: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Values ``(N, d)`` (or derivatives with respect to the node index) at ``u``."""
        t = 2.0 * (np.asarray(u, dtype=float) - self.u0) / (self.u1 - self.u0) - 1.0
        coef = self._coefficients(derivative) if derivative else self.coef
        # NumPy's chebval, compiled (the same bits).
        return chebyshev_values(np.ascontiguousarray(np.atleast_1d(t), dtype=float),
                                np.ascontiguousarray(coef, dtype=float))

    def _coefficients(self, derivative: int) -> np.ndarray:
        """The coefficients of the ``derivative``-th derivative in u, made once per piece
        (the timing asks for the first two some twenty times a plan)."""
        known = self.__dict__.setdefault("_derived", {})
        coef = known.get(derivative)
        if coef is None:
            coef = known[derivative] = (cheb.chebder(self.coef, m=derivative, axis=0)
                                        * (2.0 / (self.u1 - self.u0)) ** derivative)
        return coef


@dataclass(frozen=True)
class SmoothPath:
    """The smoothed path over node index u in [0, n-1], with the fit's figures."""

    pieces: tuple[Piece, ...]
    nodes: np.ndarray  # (n, d), the original nodes
    bound: float  # 0.5 sqrt(d) r
    max_deviation: float  # largest node-to-polynomial distance at the node indices
    # How far the curve leaves the position limits it was fitted within (0: it stays inside,
    # or none were given).
    limit_excess: float = 0.0

    @property
    def degrees(self) -> tuple[int, ...]:
        return tuple(p.degree for p in self.pieces)

    @property
    def length_u(self) -> float:
        return float(len(self.nodes) - 1)

    def evaluate(self, u: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``(N, d)`` values (or derivatives in u) at node indices ``u`` in [0, n-1]: each
        point by the piece whose ``[u0, u1)`` holds it (the last piece's end included, the
        first piece below its start, the last above its end)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        out = np.empty((len(u), self.nodes.shape[1]))
        pieces = self.pieces
        if len(pieces) == 1:
            out[:] = pieces[0].evaluate(u, derivative)
            return out
        which = np.searchsorted(self._starts, u, side="right")
        # The points grouped by piece (in their order where they come sorted, as the timing's
        # grids and samples do): one slice each, not a mask over all points per piece.
        order = None if np.all(which[1:] >= which[:-1]) else np.argsort(which, kind="stable")
        grouped = which if order is None else which[order]
        cuts = np.searchsorted(grouped, np.arange(len(pieces) + 1))
        for k, piece in enumerate(pieces):
            a, b = int(cuts[k]), int(cuts[k + 1])
            if a < b:
                rows = slice(a, b) if order is None else order[a:b]
                out[rows] = piece.evaluate(u[rows], derivative)
        return out

    @functools.cached_property
    def _starts(self) -> np.ndarray:
        """Where every piece but the first starts (the point goes to the piece after each
        start it reaches)."""
        return np.array([piece.u0 for piece in self.pieces[1:]])


@functools.lru_cache(maxsize=256)
def _derivative_matrix(degree: int, derivative: int) -> np.ndarray:
    """Column k: the Chebyshev coefficients of the ``derivative``-th derivative of T_k."""
    out = cheb.chebder(np.eye(degree + 1), m=derivative, axis=0)
    out.flags.writeable = False
    return out


def _basis(t: np.ndarray | float, degree: int, derivative: int = 0,
           scale: float = 1.0) -> np.ndarray:
    """Chebyshev basis columns T_0..T_m (or their derivatives in u, with dt/du = scale):
    ``(N, m + 1)`` at points ``t`` ``(N,)``, a row ``(m + 1,)`` at a single ``t``."""
    tt = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    if not derivative:
        out = chebyshev_vander(tt, degree)
    elif derivative > degree:
        out = np.zeros((len(tt), degree + 1))
    else:
        out = (chebyshev_vander(tt, degree - derivative) @ _derivative_matrix(degree, derivative)
               * scale**derivative)
    return out if np.ndim(t) else out[0]


def _conditions(degree: int, scale: float, n_starts: int, n_ends: int) -> np.ndarray:
    """The rows of the end conditions in the Chebyshev coefficients: the value at each end,
    then the first ``n_starts`` derivatives at the first node and ``n_ends`` at the last."""
    rows, powers = _end_rows(degree, n_starts, n_ends)
    return rows * scale**powers[:, None]


@functools.lru_cache(maxsize=256)
def _end_rows(degree: int, n_starts: int, n_ends: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_conditions` in t (before the scale dt/du): integers, each row an end value
    of T_0..T_m or of a derivative (made once per degree and count: a plan asks for the same
    few hundreds of times), and per row the derivative's order."""
    rows = [_basis(-1.0, degree), _basis(1.0, degree)]
    rows.extend(_basis(-1.0, degree, derivative=j + 1) for j in range(n_starts))
    rows.extend(_basis(1.0, degree, derivative=j + 1) for j in range(n_ends))
    out = np.array(rows)
    powers = np.array([0.0, 0.0, *range(1, n_starts + 1), *range(1, n_ends + 1)])
    out.flags.writeable = False
    powers.flags.writeable = False
    return out, powers


def fit_piece(x: np.ndarray, degree: int, *, u0: float = 0.0,
              start_derivatives: np.ndarray | None = None,
              end_derivatives: np.ndarray | None = None) -> Piece:
    """System (9) for nodes ``x`` ``(n, d)`` at indices u0 .. u0 + n - 1.

    Conditions: F(first) = x[0], F(last) = x[-1], plus, when given, the first derivatives in u
    at the first node (``start_derivatives`` ``(k, d)``) and at the last node
    (``end_derivatives``); the remaining conditions make the inner residuals orthogonal to
    s^c, ..., s^m, c the number of conditions (c = 2 is the paper's system).
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    zero = np.zeros((0, x.shape[1]))
    starts = zero if start_derivatives is None else np.asarray(start_derivatives, dtype=float)
    ends = zero if end_derivatives is None else np.asarray(end_derivatives, dtype=float)
    n_cond = 2 + len(starts) + len(ends)
    if degree < n_cond - 1:
        raise InvalidInputError(f"degree must be at least {n_cond - 1}", field="degree")
    if degree - n_cond + 1 > max(0, n - 2):
        raise InvalidInputError("degree too high for the number of nodes", field="degree")
    matrix, project = _system(n, degree, len(starts), len(ends))
    rhs = [x[0], x[-1], *starts, *ends]
    if project is not None:
        rhs.extend(project @ x[1:n - 1])
    coef = np.linalg.solve(matrix, np.array(rhs))
    return Piece(u0, u0 + n - 1, coef)


@functools.lru_cache(maxsize=1024)
def _system(n: int, degree: int, n_starts: int, n_ends: int
            ) -> tuple[np.ndarray, np.ndarray | None]:
    """System (9) for ``n`` nodes at ``degree`` with ``n_starts`` and ``n_ends`` derivative
    conditions at the ends: its matrix, and the map ``Q^T`` (None without orthogonality
    conditions) that takes the inner nodes to their part of the right side. It depends on
    these counts alone, and a plan fits the same few many times over (read-only, kept)."""
    scale = 2.0 / (n - 1)  # dt/du
    s = np.arange(n) / (n - 1)
    t = 2.0 * s - 1.0
    rows = list(_conditions(degree, scale, n_starts, n_ends))
    project = None
    n_cond = 2 + n_starts + n_ends
    if degree + 1 - n_cond > 0:
        inner = slice(1, n - 1)
        B = chebyshev_vander(np.ascontiguousarray(t[inner]), degree)
        # Orthonormal basis of span{s^c, ..., s^m} on the inner nodes.
        powers = np.column_stack([s[inner] ** p for p in range(n_cond, degree + 1)])
        Q, _ = np.linalg.qr(powers)
        rows.extend(Q.T @ B)
        project = Q.T
        project.flags.writeable = False
    matrix = np.array(rows)
    matrix.flags.writeable = False
    return matrix, project


#: Samples per node interval at which a fit held within position limits is constrained.
LIMIT_SAMPLES = 6


def least_squares_within(E: np.ndarray, f: np.ndarray, G: np.ndarray,
                         g: np.ndarray) -> np.ndarray | None:
    """The z that minimises ``|E z - f|`` subject to ``G z >= g``, exactly (Lawson and
    Hanson's least squares with inequality constraints, chapter 23): with ``E = Q R``, the
    shift ``y = R z - Q^T f`` turns it into the least distance programme ``min |y|`` subject
    to ``G R^-1 y >= g - G R^-1 Q^T f``, whose solution comes from one non-negative least
    squares problem. None where ``E`` has not full column rank or the constraints admit no
    z.

    Most constraints (samples of a curve against its limits) are far from binding, so the
    programme is solved on the ones the last answer breaks, adding those the new answer
    breaks until it keeps them all: each answer is the optimum of fewer constraints, so one
    that keeps every constraint is the optimum of all of them."""
    m = E.shape[1]
    if E.shape[0] < m:
        return None
    Q, R = np.linalg.qr(E)
    diagonal = np.abs(np.diag(R))
    if diagonal.size == 0 or float(np.min(diagonal)) <= 1e-10 * float(np.max(diagonal)):
        return None
    free = np.linalg.solve(R, Q.T @ f)  # the unconstrained least squares
    H = np.linalg.solve(R.T, G.T).T  # G R^-1
    h = g - G @ free
    e = np.zeros(m + 1)
    e[-1] = 1.0
    z, taken = free, np.zeros(len(g), dtype=bool)
    for _ in range(len(g) + 1):
        broken = (G @ z < g - 1e-12) & ~taken
        if not np.any(broken):
            return z
        taken |= broken
        M = np.vstack([H[taken].T, h[taken][None, :]])
        u, _ = nnls(M, e, maxiter=50 * M.shape[1])
        r = M @ u - e
        if abs(float(r[-1])) <= 1e-12:
            return None  # the constraints contradict each other
        z = free + np.linalg.solve(R, -r[:m] / r[-1])
    return None


def hold_within(piece: Piece, x: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
                start_derivatives: np.ndarray | None = None,
                end_derivatives: np.ndarray | None = None) -> Piece | None:
    """``piece`` (fitted to nodes ``x``) with each coordinate that leaves ``[lower, upper]``
    refitted within them: the same degree and end conditions (kept exactly), the least
    squares of the node deviations, the limits as constraints at :data:`LIMIT_SAMPLES` points
    per node interval (a small quadratic programme, solved exactly by
    :func:`least_squares_within`; by SLSQP from the fit itself where that does not apply). The range
    is then taken exactly; where it still leaves the limits between samples, the constraints
    move inwards by what is missing (twice at most). None where no such fit is found."""
    x = np.asarray(x, dtype=float)
    n, degree = len(x), piece.degree
    zero = np.zeros((0, x.shape[1]))
    starts = zero if start_derivatives is None else np.asarray(start_derivatives, dtype=float)
    ends = zero if end_derivatives is None else np.asarray(end_derivatives, dtype=float)
    A = _conditions(degree, 2.0 / (piece.u1 - piece.u0), len(starts), len(ends))
    N = null_space(A)
    if N.shape[1] == 0:
        return None
    B = _basis(np.linspace(-1.0, 1.0, n), degree)
    V = _basis(np.linspace(-1.0, 1.0, LIMIT_SAMPLES * (n - 1) + 1)[1:-1], degree)
    coef = piece.coef.copy()
    for k in [k for k, lo, hi in _ranges_near(piece.coef, lower, upper)
              if lo < lower[k] - LIMIT_TOLERANCE or hi > upper[k] + LIMIT_TOLERANCE]:
        b = np.concatenate([[x[0, k], x[-1, k]], starts[:, k], ends[:, k]])
        particular = np.linalg.lstsq(A, b, rcond=None)[0]
        base, target = B @ particular, x[:, k]
        BN, VN, Vp = B @ N, V @ N, V @ particular
        shift = 0.0
        for _ in range(3):
            rows, bounds = [], []
            if math.isfinite(lower[k]):
                rows.append(VN)
                bounds.append(lower[k] + shift - Vp)
            if math.isfinite(upper[k]):
                rows.append(-VN)
                bounds.append(Vp - upper[k] + shift)
            G, g = np.vstack(rows), np.concatenate(bounds)
            z = least_squares_within(BN, target - base, G, g)
            if z is not None:
                coef[:, k] = particular + N @ z
            else:
                coef[:, k] = particular + N @ _slsqp(BN, base, target, G, g,
                                                     N.T @ (piece.coef[:, k] - particular))
            one = Piece(piece.u0, piece.u1, coef[:, k:k + 1])
            excess = limit_excess([one], lower[k:k + 1], upper[k:k + 1])
            if excess <= LIMIT_TOLERANCE:
                break
            shift += 2.0 * excess
        else:
            return None
    return Piece(piece.u0, piece.u1, coef)


def _slsqp(BN: np.ndarray, base: np.ndarray, target: np.ndarray, G: np.ndarray, g: np.ndarray,
           start: np.ndarray) -> np.ndarray:
    """:func:`least_squares_within` by SLSQP from ``start``, where the exact way does not apply
    (a rank-deficient fit)."""
    result = minimize(
        lambda z: float(np.sum((base + BN @ z - target) ** 2)), start,
        jac=lambda z: 2.0 * BN.T @ (base + BN @ z - target),
        constraints=[{"type": "ineq", "fun": lambda z: G @ z - g, "jac": lambda z: G}],
        method="SLSQP", options={"maxiter": 200, "ftol": 1e-14})
    return np.asarray(result.x, dtype=float)


def _deviation(piece: Piece, x: np.ndarray) -> float:
    """The paper's criterion: the largest node-to-polynomial distance at the node indices."""
    u = piece.u0 + np.arange(len(x))
    return float(np.max(np.linalg.norm(piece.evaluate(u) - x, axis=1)))


#: Points per node interval where the fit is also compared with the straight lines between
#: nodes. The paper checks the nodes only; a polynomial that meets every node can still swing
#: far away between them (most of all when few nodes fix a high degree), and the planner only
#: verified the straight lines.
BETWEEN_NODE_SAMPLES = 4


def _between_deviation(piece: Piece, x: np.ndarray) -> float:
    """The largest distance between the polynomial and the node-to-node lines, between nodes."""
    if len(x) < 2:
        return 0.0
    f = np.linspace(0.0, 1.0, BETWEEN_NODE_SAMPLES + 1)[1:-1]
    i = np.arange(len(x) - 1)
    u = (i[:, None] + f[None, :]).ravel()
    lines = (x[:-1, None, :] * (1 - f)[None, :, None]
             + x[1:, None, :] * f[None, :, None]).reshape(-1, x.shape[1])
    return float(np.max(np.linalg.norm(piece.evaluate(piece.u0 + u) - lines, axis=1)))


#: How far (rad or m) a curve may pass a position limit and still count as within it: the
#: rounding of the fit's solve at an end node that lies on a limit.
LIMIT_TOLERANCE = 1e-9


def _coordinate_range(c: np.ndarray) -> tuple[float, float]:
    """The smallest and largest value over t in [-1, 1] of the Chebyshev series ``c``: at
    the ends or where its derivative has a real root inside."""
    t = [-1.0, 1.0]
    if len(c) > 2:
        roots = cheb.chebroots(cheb.chebder(c))
        t.extend(float(r.real) for r in roots if abs(r.imag) <= 1e-9 and -1.0 < r.real < 1.0)
    values = cheb.chebval(np.array(t), c)
    return float(np.min(values)), float(np.max(values))


def piece_range(piece: Piece) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest value ``(d,)`` of each coordinate over the whole piece: at
    its ends or where its derivative has a real root inside (exact up to rounding)."""
    lo, hi = np.empty(piece.coef.shape[1]), np.empty(piece.coef.shape[1])
    for k in range(piece.coef.shape[1]):
        lo[k], hi[k] = _coordinate_range(piece.coef[:, k])
    return lo, hi


#: Where :func:`limit_excess` samples a coordinate before it takes the exact range: t in
#: [-1, 1], evenly, and what the curve can rise above the higher of two neighbouring samples
#: per unit of its curvature (the straight line's error, h^2 / 8).
_RANGE_SAMPLES = np.linspace(-1.0, 1.0, 65)
_BETWEEN_SAMPLES = (2.0 / 64) ** 2 / 8.0


@functools.lru_cache(maxsize=64)
def _curvature_weights(n: int) -> np.ndarray:
    """|T_k''| at most over [-1, 1], k < n: k^2 (k^2 - 1) / 3, its value at t = 1."""
    k = np.arange(n, dtype=float)
    out = k**2 * (k**2 - 1.0) / 3.0
    out.flags.writeable = False
    return out


def limit_excess(pieces: tuple[Piece, ...] | list[Piece], lower: np.ndarray,
                 upper: np.ndarray) -> float:
    """How far the curve of ``pieces`` leaves ``[lower, upper]`` at most (0 if it does not);
    infinite limits never bind. Since |T_k| <= 1, a coordinate stays within c_0 +- sum
    |c_k|; where that interval reaches a limit, the coordinate is sampled (65 points), and
    where the samples keep farther inside than the curve can bend between two of them
    (h^2 / 8 times the largest |f''|, at most sum |c_k| k^2 (k^2 - 1) / 3), it is inside too.
    Only the rest take the exact range (the real roots of the derivative, an eigenvalue
    problem each): the same answer, a few sampled curves in place of most of those."""
    worst = 0.0
    for piece in pieces:
        for k, lo, hi in _ranges_near(piece.coef, lower, upper):
            worst = max(worst, float(lower[k] - lo), float(hi - upper[k]))
    return worst


def _ranges_near(coef: np.ndarray, lower: np.ndarray, upper: np.ndarray
                 ) -> list[tuple[int, float, float]]:
    """``(k, lo, hi)``, the exact range of each coordinate k of the Chebyshev series
    ``coef`` ``(m + 1, d)`` that neither the coefficients' sum nor the samples keep strictly
    inside ``(lower, upper)`` over [-1, 1] (see :func:`limit_excess`); every other
    coordinate is inside."""
    return [(int(k), *_coordinate_range(coef[:, k])) for k in _unsure(coef, lower, upper)]


def _unsure(coef: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The coordinates of :func:`_ranges_near`: only their exact range can tell."""
    spread = np.sum(np.abs(coef[1:]), axis=0)
    near = np.flatnonzero((coef[0] - spread < lower) | (coef[0] + spread > upper))
    if not near.size:
        return near
    sub = np.ascontiguousarray(coef[:, near])
    values = chebyshev_values(_RANGE_SAMPLES, sub)
    # The bend between samples, and the recurrence's rounding (a few ulps of the sum).
    slack = (_BETWEEN_SAMPLES * (_curvature_weights(len(coef)) @ np.abs(sub))
             + 1e-12 * (np.abs(sub[0]) + spread[near]))
    inside = ((values.min(axis=0) - slack > lower[near])
              & (values.max(axis=0) + slack < upper[near]))
    return near[~inside]


def _within(piece: Piece, limits: tuple[np.ndarray, np.ndarray] | None) -> bool:
    return limits is None or limit_excess([piece], *limits) <= LIMIT_TOLERANCE


def _fit_raising(x: np.ndarray, bound: float, *, u0: float, max_degree: int,
                 starts: np.ndarray | None, ends: np.ndarray | None,
                 limits: tuple[np.ndarray, np.ndarray] | None = None,
                 from_degree: int = 0) -> tuple[Piece | None, int]:
    """The lowest degree whose fit keeps every node within ``bound`` (and the curve near the
    lines between nodes, and within ``limits`` where given), or None; and that degree (one
    above the highest tried where none). Degrees below ``from_degree`` are not tried."""
    k = sum(0 if d is None else len(d) for d in (starts, ends))
    spacing = float(np.max(np.linalg.norm(np.diff(x, axis=0), axis=1))) if len(x) > 1 else 0.0
    swing = 2.0 * bound + 0.5 * spacing
    lowest = max(1, 1 + k, from_degree)
    highest = min(max_degree, len(x) - 1 + k)
    for m in range(lowest, highest + 1):
        piece = fit_piece(x, m, u0=u0, start_derivatives=starts, end_derivatives=ends)
        if not (_deviation(piece, x) < bound and _between_deviation(piece, x) < swing):
            continue
        if _within(piece, limits):
            return piece, m
        assert limits is not None
        # The fit leaves the limits: held within them at this degree, if that keeps the
        # deviation bound; else a higher degree (which follows the nodes more closely).
        held = hold_within(piece, x, *limits, start_derivatives=starts, end_derivatives=ends)
        if (held is not None and _deviation(held, x) < bound
                and _between_deviation(held, x) < swing):
            return held, m
    return None, max(lowest, highest + 1)


def _node_derivatives(x: np.ndarray, i: int) -> np.ndarray:
    """First and second derivative in u at inner node i, by central differences ``(2, d)``."""
    return np.array([0.5 * (x[i + 1] - x[i - 1]), x[i + 1] - 2.0 * x[i] + x[i - 1]])


def smooth(nodes: np.ndarray, step: float, *, max_degree: int = MAX_DEGREE,
           lower: np.ndarray | None = None, upper: np.ndarray | None = None,
           reached: dict[tuple[int, int], int] | None = None,
           halvings: np.ndarray | None = None) -> SmoothPath:
    """The paper's smoothing algorithm for nodes ``(n, d)`` planned on a grid of step ``step``.

    Degree raised from 1 until the node deviation is below 0.5 sqrt(d) step; above
    ``max_degree``, the nodes are split in halves (recursively) into pieces that meet at a
    node with the same first and second derivative there (central differences of the nodes),
    so the path is continuous in position, velocity and acceleration. With position limits
    ``lower`` and ``upper`` ``(d,)`` (``-inf``/``inf`` where there is none), a piece must also
    stay within them; :attr:`SmoothPath.limit_excess` reports what could not be held.

    ``reached``: per range of nodes ``(a, b)``, the degree its fit reached when these same
    nodes were smoothed with a larger ``step`` (and the same limits), filled in here as the
    fits go. Every lower degree failed that looser bound, so it fails this one too (each test
    is a bound the fit's deviation must stay under; holding within the limits does not
    depend on it): the raising starts there, with the same result, at less cost.

    ``halvings``: per node, how many times the bound is halved there ``(n,)`` (a curve that
    collided near those nodes is fitted closer to them, the rest of the path as before): a
    piece keeps within the bound of its tightest node, its end nodes included (so where the
    nodes of one piece are halved, the fits that meet it at its ends are tightened too).
    :attr:`SmoothPath.bound` is the bound without halvings. ``reached`` stays valid from
    one call to the next while no node's halvings decrease (every piece's bound then only
    tightens)."""
    x = np.asarray(nodes, dtype=float)
    if x.ndim != 2 or len(x) < 2 or x.shape[1] < 1:
        raise InvalidInputError("expected at least 2 nodes as rows", field="nodes")
    if not np.all(np.isfinite(x)):
        raise InvalidInputError("nodes must be finite", field="nodes")
    if not (math.isfinite(step) and step > 0):
        raise InvalidInputError("must be positive", field="step")
    if not 3 <= max_degree <= 30:
        raise InvalidInputError("must lie in [3, 30]", field="max_degree")
    bound = 0.5 * math.sqrt(x.shape[1]) * step
    n = len(x)
    tight = np.zeros(n, dtype=np.int64) if halvings is None else np.asarray(halvings)
    if tight.shape != (n,) or np.any(tight < 0):
        raise InvalidInputError(f"expected {n} non-negative counts", field="halvings")
    limits = None
    if lower is not None or upper is not None:
        lo = np.full(x.shape[1], -math.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(x.shape[1], math.inf) if upper is None else np.asarray(upper, dtype=float)
        if lo.shape != (x.shape[1],) or hi.shape != (x.shape[1],) or np.any(np.isnan(lo)) \
                or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise InvalidInputError(f"expected {x.shape[1]} ordered limits", field="limits")
        limits = (lo, hi)

    def joint(i: int) -> np.ndarray | None:
        if i in (0, n - 1):
            return None
        d = _node_derivatives(x, i)
        if limits is not None:
            # A curve that meets a limit at a node must not cross it there: no velocity out
            # of the range, and then no acceleration out of it either.
            for sign, limit in ((1.0, limits[1]), (-1.0, limits[0])):
                at = np.abs(x[i] - limit) <= LIMIT_TOLERANCE
                out = at & (sign * d[0] > 0.0)
                d[0, out] = 0.0
                still = at & (d[0] == 0.0) & (sign * d[1] > 0.0)
                d[1, still] = 0.0
        return d

    def fit(a: int, b: int) -> list[Piece]:
        """Pieces over nodes a..b (inclusive), left to right."""
        starts, ends = joint(a), joint(b)
        piece, degree = _fit_raising(x[a:b + 1], bound * 0.5 ** int(tight[a:b + 1].max()),
                                     u0=float(a), max_degree=max_degree,
                                     starts=starts, ends=ends, limits=limits,
                                     from_degree=0 if reached is None else reached.get((a, b), 0))
        if reached is not None:
            reached[(a, b)] = degree
        if piece is not None:
            return [piece]
        if b - a < 4:
            # Too few nodes to split further: the lowest degree that meets every condition
            # and interpolates the inner nodes.
            k = sum(0 if d is None else len(d) for d in (starts, ends))
            return [fit_piece(x[a:b + 1], b - a + k, u0=float(a), start_derivatives=starts,
                              end_derivatives=ends)]
        mid = (a + b) // 2
        return fit(a, mid) + fit(mid, b)

    pieces = tuple(fit(0, n - 1))
    path = SmoothPath(pieces=pieces, nodes=x, bound=bound, max_deviation=0.0)
    u = np.arange(n, dtype=float)
    deviation = float(np.max(np.linalg.norm(path.evaluate(u) - x, axis=1)))
    excess = 0.0 if limits is None else limit_excess(pieces, *limits)
    return SmoothPath(pieces=pieces, nodes=x, bound=bound, max_deviation=deviation,
                      limit_excess=excess if excess > LIMIT_TOLERANCE else 0.0)
