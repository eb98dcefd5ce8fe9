"""Control laws for the drives, synthesised from a timed table and the robot's dynamics.

Two tracking laws, both with error ``e = q_ref - q`` and ``e_dot = qd_ref - qd``:

- computed torque: ``tau = M(q) (qdd_ref + Kp e + Kd e_dot) + h(q, qd)``, the inverse dynamics
  of the controller's model (Pinocchio's RNEA gives it in one call). With an exact model each
  joint's error obeys ``e'' + Kd e' + Kp e = 0``: ``Kp = w^2``, ``Kd = 2 zeta w`` (1/s^2, 1/s)
  for the closed-loop bandwidth ``w = 2 pi f`` and damping ratio ``zeta``;
- PD with gravity compensation: ``tau = Kp e + Kd e_dot + g(q)`` (Takegaki and Arimoto's
  law, no feed-forward of the motion). Per joint ``Kp = m w^2``, ``Kd = 2 zeta w m`` (N m/rad,
  N m s/rad) with ``m`` the median along the table of the inertia the joint sees with the
  other joints free, ``1 / (M^-1)_kk``. The sampled loop must stay well inside its stability
  bound: where ``dt max eig(M(q)^-1 Kd)`` exceeds :data:`SAMPLED_DAMPING_LIMIT` at some row,
  the bandwidth is lowered until it does not (and ``Gains.bandwidth_hz`` says so). Sized on the
  largest diagonal inertia ``M_kk`` instead, modes of nearly aligned joints, light together
  though each is heavy, close many times faster than asked: on a MotionBenchMaker box motion
  of the Panda, 5 Hz asked, that figure reached 7 at 1 kHz, and the loop went unstable and
  saturated without any mismatch; with the smallest free inertia instead of the median it
  stayed at 0.12, but the heavy joints' gains were so low that the motion lagged by 12 cm
  (5 cm with the median, where it is 0.5-0.8).

The gains are checked against the torque limits along the table: the headroom each joint keeps
above the table's own torques (RNEA), and the largest error it can correct from there without
saturating (the headroom over its position gain in torque units).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.errors import InvalidInputError
from core.model.robot import Robot

__all__ = ["SAMPLED_DAMPING_LIMIT", "ControlLaw", "ControlOptions", "Gains", "synthesise"]

#: The largest ``dt eig(M^-1 Kd)`` a PD law's gains may reach along the table: a damper
#: sampled with a held torque turns unstable near 2, and oscillates well before.
SAMPLED_DAMPING_LIMIT = 1.0


class ControlLaw(enum.Enum):
    COMPUTED_TORQUE = "computed_torque"
    PD_GRAVITY = "pd_gravity"


def _per_joint(value: float | tuple[float, ...], dof: int, field: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(dof, float(a))
    if a.shape != (dof,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InvalidInputError(f"expected one value >= 0, or {dof} of them", field=field)
    return a


@dataclass(frozen=True, kw_only=True)
class ControlOptions:
    """The law, its gains' design, the control rate and the mismatch the closed loop is
    simulated under (:mod:`core.control.simulation`). Friction and noise values may be one
    number for every joint or one per joint (:meth:`friction`)."""

    law: ControlLaw = ControlLaw.COMPUTED_TORQUE
    bandwidth_hz: float = 5.0
    damping_ratio: float = 1.0
    rate_hz: float = 1000.0
    payload_kg: float = 0.0  # an extra mass at the end-effector frame, unknown to the law
    model_error: float = 0.0  # the plant's link masses and inertias are (1 + this) times the law's
    viscous: float | tuple[float, ...] = 0.0  # N m s/rad (N s/m) per joint
    coulomb: float | tuple[float, ...] = 0.0  # N m (N) per joint
    torque_noise_nm: float = 0.0  # standard deviation of the torque noise, each control step
    seed: int = 0
    settle_s: float = 0.5  # the final reference is held this long after the table ends
    retime_tries: int = 2  # slower tables tried where the simulated motion fails

    def __post_init__(self) -> None:
        checks = [
            ("bandwidth_hz", 0.1 <= self.bandwidth_hz <= 50.0, "must lie in [0.1, 50] Hz"),
            ("damping_ratio", 0.1 <= self.damping_ratio <= 5.0, "must lie in [0.1, 5]"),
            ("rate_hz", 100.0 <= self.rate_hz <= 10_000.0, "must lie in [100, 10000] Hz"),
            ("payload_kg", 0.0 <= self.payload_kg <= 100.0, "must lie in [0, 100] kg"),
            ("model_error", -0.5 <= self.model_error <= 1.0, "must lie in [-0.5, 1]"),
            ("torque_noise_nm", 0.0 <= self.torque_noise_nm <= 100.0,
             "must lie in [0, 100] N m"),
            ("settle_s", 0.0 <= self.settle_s <= 5.0, "must lie in [0, 5] s"),
            ("retime_tries", 0 <= self.retime_tries <= 4, "must lie in [0, 4]"),
        ]
        for name, ok, message in checks:
            value = getattr(self, name)
            if not ok or (isinstance(value, float) and not math.isfinite(value)):
                raise InvalidInputError(message, field=name)
        if not isinstance(self.law, ControlLaw):
            raise InvalidInputError("must be 'computed_torque' or 'pd_gravity'", field="law")
        # The closed loop must be slow against the control rate for the sampled law to
        # behave as the continuous one it is designed as (w dt well below 1).
        if 2 * math.pi * self.bandwidth_hz / self.rate_hz > 0.5:
            raise InvalidInputError(
                f"must be at most {0.5 * self.rate_hz / (2 * math.pi):.1f} Hz at "
                f"rate_hz {self.rate_hz:g} (bandwidth x 2 pi / rate <= 0.5)",
                field="bandwidth_hz")

    def friction(self, dof: int) -> tuple[np.ndarray, np.ndarray]:
        """Viscous and Coulomb coefficients per joint."""
        return (_per_joint(self.viscous, dof, "friction.viscous"),
                _per_joint(self.coulomb, dof, "friction.coulomb"))


@dataclass(frozen=True)
class Gains:
    """A law's gains per joint: ``kp``, ``kd`` (1/s^2 and 1/s for computed torque, N m/rad and
    N m s/rad for PD with gravity), and their check against the torque limits along the
    table: ``headroom`` (N m) each joint keeps above the table's torques, and
    ``correctable_error_rad``, the largest error it can correct from there without
    saturating."""

    law: ControlLaw
    kp: np.ndarray
    kd: np.ndarray
    headroom: np.ndarray
    correctable_error_rad: np.ndarray
    bandwidth_hz: float  # the bandwidth the gains were designed for (PD: lowered if needed)


def synthesise(robot: Robot, q: np.ndarray, tau: np.ndarray,
               options: ControlOptions) -> Gains:
    """The gains of ``options.law`` for the table with rows ``q`` and torques ``tau``."""
    w = 2.0 * math.pi * options.bandwidth_hz
    zeta = options.damping_ratio
    data = robot.model.createData()
    Q = robot.to_q(np.atleast_2d(q))
    # Per joint along the table: the largest diagonal inertia (what it accelerates moved
    # alone, the others held) and the inertia with the others free, 1 / (M^-1)_kk.
    masses = []
    for row in Q:
        M = pin.crba(robot.model, data, row)
        masses.append(np.triu(M) + np.triu(M, 1).T)  # Pinocchio fills the upper triangle
    held = np.max([np.diag(M) for M in masses], axis=0)
    free = np.median([1.0 / np.diag(np.linalg.inv(M)) for M in masses], axis=0)
    headroom = np.asarray(robot.effort_limit, dtype=float) - np.max(np.abs(tau), axis=0)
    if options.law is ControlLaw.COMPUTED_TORQUE:
        kp, kd = np.full(robot.dof, w * w), np.full(robot.dof, 2.0 * zeta * w)
        stiffness = held * kp  # torque per rad of error, through M, at most
    else:
        dt = 1.0 / options.rate_hz
        # The sampled damping at the rows (every few: neighbours differ little).
        worst = max(float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(free))).real))
                    for M in masses[::max(1, len(masses) // 50)]) * 2.0 * zeta * w * dt
        if worst > SAMPLED_DAMPING_LIMIT:
            w *= SAMPLED_DAMPING_LIMIT / worst
        kp, kd = free * w * w, free * 2.0 * zeta * w
        stiffness = kp
    with np.errstate(divide="ignore"):
        correctable = np.where(stiffness > 0, np.maximum(headroom, 0.0) / stiffness, np.inf)
    return Gains(law=options.law, kp=kp, kd=kd, headroom=headroom,
                 correctable_error_rad=correctable, bandwidth_hz=w / (2.0 * math.pi))
