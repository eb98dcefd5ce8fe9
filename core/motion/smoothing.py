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
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as cheb

from core.errors import InvalidInputError

__all__ = ["MAX_DEGREE", "Piece", "SmoothPath", "fit_piece", "smooth"]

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
        coef = self.coef
        if derivative:
            coef = (cheb.chebder(coef, m=derivative, axis=0)
                    * (2.0 / (self.u1 - self.u0)) ** derivative)
        return np.asarray(cheb.chebval(np.atleast_1d(t), coef)).T.reshape(-1, self.coef.shape[1])


@dataclass(frozen=True)
class SmoothPath:
    """The smoothed path over node index u in [0, n-1], with the fit's figures."""

    pieces: tuple[Piece, ...]
    nodes: np.ndarray  # (n, d), the original nodes
    bound: float  # 0.5 sqrt(d) r
    max_deviation: float  # largest node-to-polynomial distance at the node indices

    @property
    def degrees(self) -> tuple[int, ...]:
        return tuple(p.degree for p in self.pieces)

    @property
    def length_u(self) -> float:
        return float(len(self.nodes) - 1)

    def evaluate(self, u: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``(N, d)`` values (or derivatives in u) at node indices ``u`` in [0, n-1]."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        out = np.empty((len(u), self.nodes.shape[1]))
        for k, piece in enumerate(self.pieces):
            last = k == len(self.pieces) - 1
            mask = (u >= piece.u0) & ((u <= piece.u1) if last else (u < piece.u1))
            if k == 0:
                mask |= u < piece.u0
            if last:
                mask |= u > piece.u1
            if mask.any():
                out[mask] = piece.evaluate(u[mask], derivative)
        return out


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
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if not derivative:
        out = cheb.chebvander(tt, degree)
    elif derivative > degree:
        out = np.zeros((len(tt), degree + 1))
    else:
        out = (cheb.chebvander(tt, degree - derivative) @ _derivative_matrix(degree, derivative)
               * scale**derivative)
    return out if np.ndim(t) else out[0]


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
    u1 = u0 + n - 1
    scale = 2.0 / (u1 - u0)  # dt/du
    s = np.arange(n) / (n - 1)
    t = 2.0 * s - 1.0
    rows = [_basis(-1.0, degree), _basis(1.0, degree)]
    rhs = [x[0], x[-1]]
    for j, value in enumerate(starts):
        rows.append(_basis(-1.0, degree, derivative=j + 1, scale=scale))
        rhs.append(value)
    for j, value in enumerate(ends):
        rows.append(_basis(1.0, degree, derivative=j + 1, scale=scale))
        rhs.append(value)
    n_orth = degree + 1 - n_cond
    if n_orth > 0:
        inner = slice(1, n - 1)
        B = _basis(t[inner], degree)
        # Orthonormal basis of span{s^c, ..., s^m} on the inner nodes.
        powers = np.column_stack([s[inner] ** p for p in range(n_cond, degree + 1)])
        Q, _ = np.linalg.qr(powers)
        rows.extend(Q.T @ B)
        rhs.extend(Q.T @ x[inner])
    coef = np.linalg.solve(np.array(rows), np.array(rhs))
    return Piece(u0, u1, coef)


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


def _fit_raising(x: np.ndarray, bound: float, *, u0: float, max_degree: int,
                 starts: np.ndarray | None, ends: np.ndarray | None) -> Piece | None:
    """The lowest degree whose fit keeps every node within ``bound`` (and the curve near the
    lines between nodes), or None."""
    k = sum(0 if d is None else len(d) for d in (starts, ends))
    spacing = float(np.max(np.linalg.norm(np.diff(x, axis=0), axis=1))) if len(x) > 1 else 0.0
    swing = 2.0 * bound + 0.5 * spacing
    lowest = max(1, 1 + k)
    highest = min(max_degree, len(x) - 1 + k)
    for m in range(lowest, highest + 1):
        piece = fit_piece(x, m, u0=u0, start_derivatives=starts, end_derivatives=ends)
        if _deviation(piece, x) < bound and _between_deviation(piece, x) < swing:
            return piece
    return None


def _node_derivatives(x: np.ndarray, i: int) -> np.ndarray:
    """First and second derivative in u at inner node i, by central differences ``(2, d)``."""
    return np.array([0.5 * (x[i + 1] - x[i - 1]), x[i + 1] - 2.0 * x[i] + x[i - 1]])


def smooth(nodes: np.ndarray, step: float, *, max_degree: int = MAX_DEGREE) -> SmoothPath:
    """The paper's smoothing algorithm for nodes ``(n, d)`` planned on a grid of step ``step``.

    Degree raised from 1 until the node deviation is below 0.5 sqrt(d) step; above
    ``max_degree``, the nodes are split in halves (recursively) into pieces that meet at a
    node with the same first and second derivative there (central differences of the nodes),
    so the path is continuous in position, velocity and acceleration.
    """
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

    def joint(i: int) -> np.ndarray | None:
        return None if i in (0, n - 1) else _node_derivatives(x, i)

    def fit(a: int, b: int) -> list[Piece]:
        """Pieces over nodes a..b (inclusive), left to right."""
        starts, ends = joint(a), joint(b)
        piece = _fit_raising(x[a:b + 1], bound, u0=float(a), max_degree=max_degree,
                             starts=starts, ends=ends)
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
    return SmoothPath(pieces=pieces, nodes=x, bound=bound, max_deviation=deviation)
