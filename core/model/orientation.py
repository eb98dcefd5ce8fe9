"""What a goal may ask of the tool frame's orientation besides its point.

Two kinds, as robotics users state them:

- a full pose: the tool frame's rotation in the base frame (a quaternion ``[x, y, z, w]``),
  reached within ``tolerance_rad`` (the angle of the rotation between the two);
- an axis: a unit axis fixed in the tool frame (``tool``, say its z) points along a unit
  ``direction`` of the base frame within a cone of half-angle ``tolerance_rad``, the turn about
  that axis left free (a top-down grasp, a pour, a camera aimed at a point).

:class:`Orientation` holds either, measures the angle error of a tool rotation, and gives the
arrays the compiled inverse kinematics takes (:func:`core.model.kinematics.solve_oriented_ik`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.errors import InvalidInputError
from core.model.scene import Pose

__all__ = ["ANGLE_TOLERANCE_RANGE", "Orientation", "OrientationKind"]

#: The range of an angle tolerance, rad: from a tenth of a milliradian to a half-turn (which
#: accepts every orientation).
ANGLE_TOLERANCE_RANGE = (1e-4, math.pi)


class OrientationKind(enum.Enum):
    POSE = "pose"  # the whole rotation
    AXIS = "axis"  # one tool axis along a direction, free about it


def _unit(v: Any, field: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InvalidInputError("expected [x, y, z]", field=field)
    n = float(np.linalg.norm(a))
    if n < 1e-9:
        raise InvalidInputError("must not be the zero vector", field=field)
    return a / n


def _tolerance(value: float, field: str) -> float:
    low, high = ANGLE_TOLERANCE_RANGE
    if not (math.isfinite(value) and low <= value <= high):
        raise InvalidInputError(f"must lie in [{low:g}, {high:.6g}] rad", field=field)
    return float(value)


def _frozen(a: np.ndarray) -> np.ndarray:
    # Contiguous floats, left writable: the compiled kernels are typed (and warmed up) for
    # writable arrays, and a read-only one would compile them a second time.
    return np.array(a, dtype=float, order="C")


@dataclass(frozen=True)
class Orientation:
    """An orientation requirement on the tool frame (build it with :meth:`pose` or
    :meth:`axis`, which check their input and name the field at fault).

    ``rotation``: the goal rotation (3 x 3) for a pose; ``tool`` (tool frame) and ``direction``
    (base frame), unit vectors, for an axis. ``tolerance_rad``: the largest angle error a goal
    configuration may have.
    """

    kind: OrientationKind
    tolerance_rad: float
    rotation: np.ndarray  # (3, 3); the identity for an axis (unused)
    tool: np.ndarray  # (3,); unused for a pose
    direction: np.ndarray  # (3,); unused for a pose

    @classmethod
    def pose(cls, quaternion_xyzw: Any, tolerance_rad: float = 0.01, *,
             field: str = "orientation",
             tolerance_field: str = "angle_tolerance_rad") -> Orientation:
        """The tool frame's whole rotation, as a unit quaternion ``[x, y, z, w]`` (its norm
        within :data:`core.model.scene.QUATERNION_NORM_TOLERANCE` of 1, as an obstacle's)."""
        try:
            rotation = Pose(orientation=quaternion_xyzw).rotation
        except InvalidInputError as exc:
            exc.field = field  # the only field a pose of a rotation alone can fault
            raise
        return cls(kind=OrientationKind.POSE,
                   tolerance_rad=_tolerance(tolerance_rad, tolerance_field),
                   rotation=_frozen(rotation), tool=_frozen(np.zeros(3)),
                   direction=_frozen(np.zeros(3)))

    @classmethod
    def axis(cls, tool: Any, direction: Any, tolerance_rad: float = 0.05, *,
             field: str = "axis") -> Orientation:
        """The tool frame's axis ``tool`` along the base frame's ``direction``, within a cone
        of half-angle ``tolerance_rad``; both vectors are normalised (not the zero vector)."""
        return cls(kind=OrientationKind.AXIS,
                   tolerance_rad=_tolerance(tolerance_rad, f"{field}.angle_tolerance_rad"),
                   rotation=_frozen(np.eye(3)), tool=_frozen(_unit(tool, f"{field}.tool")),
                   direction=_frozen(_unit(direction, f"{field}.direction")))

    @property
    def mode(self) -> int:
        """The kind as the compiled kernels take it: 0 a pose, 1 an axis."""
        return 0 if self.kind is OrientationKind.POSE else 1

    def error(self, rotation: np.ndarray) -> float:
        """The angle (rad) by which the tool rotation ``rotation`` misses this requirement:
        the angle of the rotation between it and the goal for a pose, the angle between the
        tool axis and the direction for an axis."""
        R = np.asarray(rotation, dtype=float)
        if self.kind is OrientationKind.POSE:
            # The angle from the trace, clipped against rounding: |log3(R_goal^T R)|.
            c = 0.5 * (float(np.trace(self.rotation.T @ R)) - 1.0)
            return math.acos(min(1.0, max(-1.0, c)))
        a = R @ self.tool
        return math.atan2(float(np.linalg.norm(np.cross(a, self.direction))),
                          float(a @ self.direction))

    def holds(self, rotation: np.ndarray) -> bool:
        return self.error(rotation) <= self.tolerance_rad

    def describe(self) -> str:
        if self.kind is OrientationKind.POSE:
            return f"the goal orientation within {self.tolerance_rad:g} rad"
        return (f"the tool axis {np.round(self.tool, 4).tolist()} along "
                f"{np.round(self.direction, 4).tolist()} within {self.tolerance_rad:g} rad")
