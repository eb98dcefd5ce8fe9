"""The paper's evaluation functions (1)-(3): edge costs with the heuristics that bound them.

A criterion is a pair (edge cost, heuristic) in one unit, so that the weight w of (3) means
what the paper says: f(n) = w * g(n) + (1 - w) * h(n); w = 0.5 gives both parts equal say (A*
on g + h), w < 0.5 trusts the estimate of the rest more (greedier, fewer expansions), w > 0.5
favours the cost so far.

The paper's estimate of the rest is R1(n) F_min (energy) or R1(n) / V_min (time), with R1 the
distance from the end effector to the goal point (m). To bring metres into the units of the
joint-space cost, it is divided by a lever ``L`` (m per rad): no joint motion of total size
``s`` rad moves the end effector farther than ``L * s``
(see :func:`core.model.kinematics.ee_levers`).
Both heuristics below are then lower bounds of the true remaining cost (admissible) whenever
R1 is a lower bound of the end effector's remaining path length (true for the straight line).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from core.errors import InvalidInputError
from core.search._kernels import energy_costs

__all__ = ["Criterion", "EnergyCriterion", "TimeCriterion", "weighted_f"]


class Criterion(enum.Enum):
    ENERGY = "energy"  # equation (1)
    TIME = "time"  # equation (2)


def _positive(a: np.ndarray, field: str) -> np.ndarray:
    a = np.array(a, dtype=float)
    if a.ndim != 1 or not np.all(np.isfinite(a)) or not np.all(a > 0):
        raise InvalidInputError("must be positive finite numbers, one per joint", field=field)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class EnergyCriterion:
    """Equation (1): f(n) = A(n-1) + sum_k p_k(n) F_k + R1(n) F_min + delta(n).

    ``force`` F_k is each joint's force or torque per unit displacement (N m per rad, or N for
    a prismatic joint), so a step's work sum_k |dx_k| F_k is in J. ``lever`` converts R1 to rad.
    """

    force: np.ndarray  # (dof,) N m
    lever_m: float  # m per rad

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _positive(self.force, "force"))
        if not (np.isfinite(self.lever_m) and self.lever_m > 0):
            raise InvalidInputError("must be positive", field="lever_m")

    @property
    def unit(self) -> str:
        return "J"

    def edge(self, dx: np.ndarray) -> float:
        """Work of one transition: sum_k |dx_k| F_k (J)."""
        return float(self.edges(np.asarray(dx, dtype=float)[None, :])[0])

    def edges(self, DX: np.ndarray) -> np.ndarray:
        """:meth:`edge` for each row of ``DX`` ``(M, dof)``.

        Each row is summed in joint order (:func:`core.search._kernels.energy_costs`), so its sum
        comes out the same to the last bit however many rows there are, on any machine, and
        in the compiled search (a matrix product's kernel depends on the shape, NumPy's
        einsum on the processor's vector width). Lattice costs tie exactly, so estimates made
        one vertex at a time and many at once must agree, or the search's tie-break would
        depend on how they were batched.
        """
        return energy_costs(np.ascontiguousarray(DX, dtype=float), self.force)

    def heuristic(self, r1_m: float) -> float:
        """R1 F_min / L (J): admissible, since the rest needs at least R1 / L rad of motion."""
        return r1_m * float(self.force.min()) / self.lever_m


@dataclass(frozen=True, eq=False)
class TimeCriterion:
    """Equation (2): f(n) = T(n) + R1(n) / V + delta(n).

    Joints move together, so a transition takes as long as its slowest joint:
    max_k |dx_k| / V_k (s). The paper divides R1 by the minimum linear speed; the bound here
    divides by the largest end-effector speed the joint limits allow, sum_k L_k V_k, which
    keeps the estimate admissible.
    """

    velocity: np.ndarray  # (dof,) rad/s
    ee_speed_mps: float  # largest end-effector speed, m/s

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _positive(self.velocity, "velocity"))
        if not (np.isfinite(self.ee_speed_mps) and self.ee_speed_mps > 0):
            raise InvalidInputError("must be positive", field="ee_speed_mps")

    @property
    def unit(self) -> str:
        return "s"

    def edge(self, dx: np.ndarray) -> float:
        """Duration of one transition at full joint speed: max_k |dx_k| / V_k (s)."""
        return float(np.max(np.abs(dx) / self.velocity))

    def edges(self, DX: np.ndarray) -> np.ndarray:
        """:meth:`edge` for each row of ``DX`` ``(M, dof)``."""
        return np.max(np.abs(DX) / self.velocity, axis=1)

    def heuristic(self, r1_m: float) -> float:
        """R1 / V_ee (s): admissible."""
        return r1_m / self.ee_speed_mps


def weighted_f(g: float, h: float, w: float) -> float:
    """Equation (3): w * (work done) + (1 - w) * (estimate of the rest), w in (0, 1)."""
    return w * g + (1.0 - w) * h
