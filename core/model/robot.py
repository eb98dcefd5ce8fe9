"""The loaded robot: an immutable bundle of Pinocchio model, collision model and limits.

``robots/`` builds a :class:`Robot` once per process; everything request-scoped (``pin.Data``,
``pin.GeometryData``) is created by the caller. Planning happens in *joint coordinates*: one
number per planning joint (an angle in rad for revolute and continuous joints, a displacement in
m for prismatic ones). Pinocchio stores a continuous joint as a (cos, sin) pair, so its
configuration vector ``q`` can be longer than the joint coordinates; :meth:`Robot.to_q` is the
one place that converts.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from core.errors import InvalidInputError
from core.model.statics import GRAVITY_SHARE, gravity_shares, may_overload

__all__ = ["JointKind", "Robot"]


class JointKind(enum.Enum):
    REVOLUTE = "revolute"
    CONTINUOUS = "continuous"
    PRISMATIC = "prismatic"


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False, kw_only=True)
class Robot:
    """A robot reduced to its planning joints.

    Attributes:
        name: registry name or content id (``sha256:...``).
        model: Pinocchio model whose joints are exactly the planning joints, in order.
        collision_model: Coal geometries attached to ``model`` with the self-collision pairs
            (SRDF-filtered) already set. Never mutate it: copy it to extend it.
        ee_frame: name of the end-effector frame in ``model``.
        joint_names: planning joints, ``(dof,)``.
        joint_kinds: kind of each planning joint.
        lower, upper: position limits in joint coordinates, ``(dof,)``; ``-inf``/``inf`` for
            continuous joints.
        velocity_limit: rad/s or m/s, ``(dof,)``, from the URDF.
        effort_limit: N m or N, ``(dof,)``, from the URDF.
        reference: a collision-free reference posture in joint coordinates, ``(dof,)``.
        acceleration_limit: rad/s^2 (or m/s^2) per joint, ``(dof,)``, or None.
        jerk_limit: rad/s^3 (or m/s^3) per joint, ``(dof,)``, or None (no jerk limit).
        locked_joints: joints removed from the model and the values they were locked at.
        geometry_links: for each collision geometry, the name of the link it belongs to.
        self_pairs: the self-collision pairs as (geometry index, geometry index).
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    ee_frame: str
    joint_names: tuple[str, ...]
    joint_kinds: tuple[JointKind, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    reference: np.ndarray
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    geometry_links: tuple[str, ...] = ()
    description: str = ""
    # URDF carries no acceleration limits: a documented per-robot default, or None (then each
    # request must give them).
    acceleration_limit: np.ndarray | None = None
    # Likewise for jerk; None: the timing keeps no jerk limit unless a request gives one.
    jerk_limit: np.ndarray | None = None
    # What the description's reader skipped, as (field, message): SRDF entries naming links
    # or joints this URDF lacks, say.
    warnings: tuple[tuple[str, str], ...] = ()
    # The share of the velocity and acceleration limits a plan uses when its request gives
    # none (MoveIt's default scaling factors); a request may ask for up to the full limits.
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    # The SRDF's planning groups with their movable joints, for a client to choose from.
    groups: tuple[tuple[str, tuple[str, ...]], ...] = ()
    ee_frame_id: int = field(init=False)
    _q_index: np.ndarray = field(init=False, repr=False)
    _continuous: np.ndarray = field(init=False, repr=False)
    _q_is_x: bool = field(init=False, repr=False)
    _finite_limits: bool = field(init=False, repr=False)
    _overloadable: bool = field(init=False, repr=False)

    def __post_init__(self) -> None:
        dof = len(self.joint_names)
        if self.model.nv != dof or len(self.joint_kinds) != dof:
            raise InvalidInputError("model joints do not match the planning joints")
        for name in ("lower", "upper", "velocity_limit", "effort_limit", "reference"):
            value = _frozen(getattr(self, name))
            if value.shape != (dof,):
                raise InvalidInputError(f"expected shape ({dof},), got {value.shape}", field=name)
            object.__setattr__(self, name, value)
        for name in ("acceleration_limit", "jerk_limit"):
            if getattr(self, name) is None:
                continue
            limit = _frozen(getattr(self, name))
            if limit.shape != (dof,) or not np.all(np.isfinite(limit)) or not np.all(limit > 0):
                raise InvalidInputError(f"expected {dof} positive values", field=name)
            object.__setattr__(self, name, limit)
        for name in ("velocity_scaling", "acceleration_scaling"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise InvalidInputError("must lie in (0, 1]", field=name)
        object.__setattr__(self, "ee_frame_id", _frame_id(self.model, self.ee_frame))
        object.__setattr__(self, "locked_joints", MappingProxyType(dict(self.locked_joints)))
        q_index = np.array([self.model.joints[j + 1].idx_q for j in range(dof)], dtype=int)
        continuous = np.array([k is JointKind.CONTINUOUS for k in self.joint_kinds], dtype=bool)
        q_index.flags.writeable = False
        continuous.flags.writeable = False
        # The common case (no continuous joint, q in planning order) needs no index juggling.
        object.__setattr__(self, "_q_is_x", bool(
            self.model.nq == dof and not continuous.any()
            and np.array_equal(q_index, np.arange(dof))))
        object.__setattr__(self, "_q_index", q_index)
        object.__setattr__(self, "_continuous", continuous)
        object.__setattr__(self, "_finite_limits", bool(
            np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))))
        # Whether some posture within the limits may need more than its share of an effort
        # limit against gravity (core.model.statics): only then are postures checked.
        object.__setattr__(self, "_overloadable", may_overload(self.model, self.lower,
                                                               self.upper, self.effort_limit))

    @property
    def bounded(self) -> bool:
        """Are all position limits finite (no continuous joint)? Then
        :meth:`limits_around` is the same everywhere."""
        return self._finite_limits

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def self_pairs(self) -> tuple[tuple[int, int], ...]:
        return tuple((p.first, p.second) for p in self.collision_model.collisionPairs)

    def to_q(self, x: np.ndarray) -> np.ndarray:
        """Joint coordinates ``(dof,)`` or ``(N, dof)`` to Pinocchio ``q`` ``(nq,)``/``(N, nq)``."""
        x = np.asarray(x, dtype=float)
        if self._q_is_x and x.shape[-1] == self.dof:
            return x.copy()
        batch = x.ndim == 2
        X = np.atleast_2d(x)
        if X.shape[1] != self.dof:
            raise InvalidInputError(f"expected {self.dof} joint values, got {X.shape[1]}")
        Q = np.empty((X.shape[0], self.model.nq))
        plain = ~self._continuous
        Q[:, self._q_index[plain]] = X[:, plain]
        if self._continuous.any():
            idx = self._q_index[self._continuous]
            Q[:, idx] = np.cos(X[:, self._continuous])
            Q[:, idx + 1] = np.sin(X[:, self._continuous])
        return Q if batch else Q[0]

    def from_q(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio ``q`` ``(nq,)`` to joint coordinates ``(dof,)`` (continuous: atan2)."""
        q = np.asarray(q, dtype=float)
        x = q[self._q_index].copy()
        if self._continuous.any():
            idx = self._q_index[self._continuous]
            x[self._continuous] = np.arctan2(q[idx + 1], q[idx])
        return x

    def limits_around(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Finite position limits ``(dof,)`` each: the joint limits, and for continuous joints
        a window of +-pi around ``x``, which holds every angle once."""
        if self.bounded:  # the limits themselves (writable copies: callers may clip)
            return self.lower.copy(), self.upper.copy()
        x = np.asarray(x, dtype=float)
        return (np.where(np.isfinite(self.lower), self.lower, x - math.pi),
                np.where(np.isfinite(self.upper), self.upper, x + math.pi))

    @property
    def base_frame(self) -> str:
        """The description's root link: the frame obstacles, goals and tables refer to."""
        return next(f.name for f in self.model.frames
                    if f.type == pin.FrameType.BODY and f.parentJoint == 0)

    def within_margin(self, margin: float, around: np.ndarray) -> Robot:
        """This robot with its finite position limits moved ``margin`` inwards, but never
        past ``around`` (a start closer to a limit than the margin may stay where it is, and
        go no farther out). Continuous joints keep having none."""
        x = np.clip(np.asarray(around, dtype=float), self.lower, self.upper)
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        lower = np.where(finite, np.minimum(self.lower + margin, x), self.lower)
        upper = np.where(finite, np.maximum(self.upper - margin, x), self.upper)
        return dataclasses.replace(self, lower=lower, upper=upper)

    @property
    def may_overload(self) -> bool:
        """Can some posture within the limits ask more than
        :data:`~core.model.statics.GRAVITY_SHARE` of an effort limit against gravity (by the
        bound of :func:`core.model.statics.may_overload`)?"""
        return self._overloadable

    def gravity_shares(self, x: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Per joint, the share of its effort limit that gravity asks at the posture ``x``
        (:func:`core.model.statics.gravity_shares`), ``(dof,)``; zeros at once on robots whose
        every posture asks less than :data:`~core.model.statics.GRAVITY_SHARE` (most: the
        bound of :func:`core.model.statics.may_overload`)."""
        if not self._overloadable:
            return np.zeros(self.dof)
        return gravity_shares(self.model, data if data is not None else self.model.createData(),
                              self.to_q(x), self.effort_limit)

    def gravity_ratio(self, x: np.ndarray, data: pin.Data | None = None) -> float:
        """The largest of :meth:`gravity_shares` (0 at once on robots that hold every
        posture)."""
        if not self._overloadable:
            return 0.0
        return float(np.max(self.gravity_shares(x, data)))

    def holds_still(self, x: np.ndarray, data: pin.Data | None = None) -> bool:
        """Can the drives hold the posture ``x`` against gravity with room to move (gravity
        asking at most :data:`~core.model.statics.GRAVITY_SHARE` of every effort limit)?"""
        return self.gravity_ratio(x, data) <= GRAVITY_SHARE

    def turned_twins(self, x: np.ndarray) -> np.ndarray:
        """The configurations ``(m, dof)`` that put every link where ``x`` does with one
        revolute joint a whole number of turns (2 pi each) away, inside its limits: on a joint
        whose range passes one turn (a UR arm's +-2 pi), the same posture reached by turning
        the other way. Continuous joints have none (their every angle is one posture); none
        for ``x`` itself."""
        x = np.asarray(x, dtype=float)
        twins = []
        for k, kind in enumerate(self.joint_kinds):
            lo, hi = self.lower[k], self.upper[k]
            if kind is not JointKind.REVOLUTE or not hi - lo > 2.0 * math.pi:
                continue
            for m in range(math.ceil((lo - x[k]) / (2.0 * math.pi)),
                           math.floor((hi - x[k]) / (2.0 * math.pi)) + 1):
                if m:
                    twin = x.copy()
                    twin[k] += 2.0 * math.pi * m
                    twins.append(twin)
        return np.array(twins).reshape(-1, self.dof)

    def within_limits(self, x: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
        """Per-joint flags: is each coordinate inside its position limits (``tol`` in rad/m)?"""
        x = np.asarray(x, dtype=float)
        return (x >= self.lower - tol) & (x <= self.upper + tol)

    def ee_position(self, x: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Position ``(3,)`` in m of the end-effector frame in the base frame at coordinates x."""
        data = data if data is not None else self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.to_q(x))
        return data.oMf[self.ee_frame_id].translation.copy()

    def ee_positions(self, X: np.ndarray) -> np.ndarray:
        """End-effector positions ``(N, 3)`` for a batch of coordinates ``(N, dof)``."""
        data = self.model.createData()
        Q = self.to_q(np.atleast_2d(X))
        out = np.empty((Q.shape[0], 3))
        for i, q in enumerate(Q):
            pin.forwardKinematics(self.model, data, q)
            out[i] = pin.updateFramePlacement(self.model, data, self.ee_frame_id).translation
        return out


#: Which frame a name means where several share it, most wanted first: a link (URDF names
#: a joint and a link alike as often as not, "gripper" for both), then a frame of its own.
_FRAME_PREFERENCE = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT,
                     pin.FrameType.JOINT, pin.FrameType.SENSOR)


def _frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame ``name`` names, a link's before a joint's of the same name
    (Pinocchio's own lookup refuses a name that several frames share)."""
    found = [i for i, frame in enumerate(model.frames) if frame.name == name]
    if not found:
        raise InvalidInputError(f"no frame named {name!r}", field="ee_frame")
    rank = {kind: k for k, kind in enumerate(_FRAME_PREFERENCE)}
    return min(found, key=lambda i: (rank.get(model.frames[i].type, len(rank)), i))

