"""The lattice of joint configurations the search runs on.

Vertices are integer index tuples ``v`` (one entry per planning joint); the configuration of a
vertex is ``x = origin + step_rad * v`` (joint coordinates; ``step_rad`` is in m for prismatic
joints). This module is the one place that maps between the two. The origin is the start
configuration, so the start is always a vertex.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from core.errors import InvalidInputError

__all__ = ["Lattice", "Vertex", "split"]

Vertex = tuple[int, ...]


def split(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """Points from a (excluded) to b (included), no joint moving more than ``step`` apart:
    a straight motion as lattice steps."""
    n = max(1, math.ceil(float(np.max(np.abs(b - a))) / step - 1e-9))
    s = np.arange(1, n + 1)[:, None] / n
    return a + s * (b - a)


@dataclass(frozen=True, eq=False)
class Lattice:
    """A lattice of step ``step_rad`` with origin ``origin`` inside ``[lower, upper]``.

    Joints without position limits (continuous) get a window of +-pi around the origin, which
    covers every angle once.
    """

    origin: np.ndarray  # (dof,)
    step_rad: float
    lower: np.ndarray  # (dof,)
    upper: np.ndarray  # (dof,)
    long_moves: tuple[int, ...] = ()  # extra move lengths, in steps (e.g. (3,))
    index_lo: tuple[int, ...] = field(init=False)  # smallest index per joint
    index_hi: tuple[int, ...] = field(init=False)  # largest index per joint

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_rad) and self.step_rad > 0):
            raise InvalidInputError("must be a positive number", field="step_rad")
        origin = np.array(self.origin, dtype=float)
        lower = np.where(np.isfinite(self.lower), self.lower, origin - math.pi)
        upper = np.where(np.isfinite(self.upper), self.upper, origin + math.pi)
        # Index bounds: the vertices whose configuration stays inside the limits.
        lo = np.ceil((lower - origin) / self.step_rad - 1e-9).astype(np.int64)
        hi = np.floor((upper - origin) / self.step_rad + 1e-9).astype(np.int64)
        for name, value in (("origin", origin), ("lower", lower), ("upper", upper)):
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "index_lo", tuple(int(i) for i in lo))
        object.__setattr__(self, "index_hi", tuple(int(i) for i in hi))

    @property
    def dof(self) -> int:
        return len(self.origin)

    @property
    def size(self) -> int:
        """Number of vertices, as an exact Python int (it can exceed 2**63)."""
        return math.prod(h - lo + 1 for lo, h in zip(self.index_lo, self.index_hi, strict=True))

    def config(self, v: Vertex) -> np.ndarray:
        """Joint coordinates ``(dof,)`` of vertex ``v``."""
        return self.origin + self.step_rad * np.asarray(v, dtype=float)

    def configs(self, vertices: Sequence[Vertex]) -> np.ndarray:
        """Joint coordinates ``(N, dof)`` of several vertices at once."""
        return self.origin + self.step_rad * np.array(vertices, dtype=float).reshape(
            len(vertices), self.dof)

    def contains(self, v: Vertex) -> bool:
        return all(lo <= i <= h for i, lo, h in zip(v, self.index_lo, self.index_hi,
                                                    strict=True))

    def moves(self) -> list[tuple[int, int]]:
        """The motion primitives (joint, signed number of steps), in a fixed order (the
        search's tie-break): +-1 step of each joint, then the long moves."""
        short = [(k, s) for k in range(self.dof) for s in (1, -1)]
        return short + [(k, s * n) for n in self.long_moves for k in range(self.dof)
                        for s in (1, -1)]

    def neighbours(self, v: Vertex) -> Iterator[tuple[Vertex, int, int]]:
        """Vertices one move away along one joint and inside the limits:
        (vertex, joint, signed steps)."""
        for k, s in self.moves():
            i = v[k] + s
            if self.index_lo[k] <= i <= self.index_hi[k]:
                yield (*v[:k], i, *v[k + 1:]), k, s
