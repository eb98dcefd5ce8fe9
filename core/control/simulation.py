"""The closed loop simulated: a control law (:mod:`core.control.laws`) tracking a timed table
on a plant that differs from the law's model, and the safety check of the motion it makes.

- **Reference**: the table's rows joined by quintic Hermite pieces (position, velocity and
  acceleration meet the rows at both ends), so the law reads a reference whose three parts are
  derivatives of one curve at any instant, not only at the rows.
- **Plant**: the robot's model with the declared mismatch: an extra point-like mass at the
  end-effector frame (``payload_kg``), every link's mass and rotational inertia scaled by
  ``1 + model_error``, joint friction ``viscous qd + coulomb tanh(qd / 0.01)`` (Coulomb's
  sign smoothed over 0.01 rad/s, which keeps the integration from chattering at rest),
  Gaussian torque noise (seeded: results repeat), and the commanded torque saturated at the
  effort limits.
- **Integration**: the law runs at ``rate_hz`` and holds its torque over each period (a digital
  drive's zero-order hold); the plant is integrated over each period by classical RK4 on
  Pinocchio's forward dynamics (ABA). RK4 rather than semi-implicit Euler: at 1 kHz its error
  over a period is ~1e-13 rad against Euler's ~1e-7, so a loop without mismatch tracks the
  reference to what the hold itself leaves, and the known-answer tests can tell a real
  deviation from integration error; four ABA calls per period still cost far less than the
  motion lasts.
- **Safety check** (:func:`assess`): the simulated motion through the dense collision check the
  table passed (rows at the table's own period, certified between them at the same
  resolution), its smallest clearance, the largest joint tracking error, the largest
  end-effector deviation from where the table puts it at the same instant, whether the goal
  tolerance holds at the end (after ``settle_s`` holding the last row), and the worst torque
  ratio the law asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld
from core.control.laws import ControlLaw, ControlOptions, Gains
from core.model.kinematics import tool_rotation
from core.model.orientation import Orientation
from core.model.robot import Robot
from core.motion.verification import table_clearance

__all__ = ["Reference", "SafetyReport", "Simulated", "assess", "plant_model", "simulate"]

#: Coulomb friction's sign is smoothed over this speed, rad/s (m/s for sliding joints).
COULOMB_SMOOTHING = 0.01


class Reference:
    """The table's rows ``t`` ``(N,)``, ``q``, ``qd``, ``qdd`` ``(N, dof)`` as one curve:
    a quintic per interval matching position, velocity and acceleration at both rows."""

    def __init__(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray):
        self.t = np.asarray(t, dtype=float)
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        h = np.diff(self.t)[:, None]
        d = q[1:] - q[:-1] - qd[:-1] * h - 0.5 * qdd[:-1] * h * h
        dv = qd[1:] - qd[:-1] - qdd[:-1] * h
        da = qdd[1:] - qdd[:-1]
        # p(s) = sum c_i s^i on each interval, s the time since its first row.
        self._c = np.stack([q[:-1], qd[:-1], 0.5 * qdd[:-1],
                            (10 * d - 4 * dv * h + 0.5 * da * h * h) / h**3,
                            (-15 * d + 7 * dv * h - da * h * h) / h**4,
                            (6 * d - 3 * dv * h + 0.5 * da * h * h) / h**5])
        self._end = (q[-1], qd[-1], qdd[-1])

    def at(self, time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at ``time`` (the last row past the end)."""
        if time >= self.t[-1]:
            q, qd, qdd = self._end
            return q, qd, qdd
        i = max(0, int(np.searchsorted(self.t, time, side="right")) - 1)
        s = time - self.t[i]
        c0, c1, c2, c3, c4, c5 = self._c[:, i]
        q = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        qd = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
        qdd = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
        return q, qd, qdd


def plant_model(robot: Robot, options: ControlOptions) -> pin.Model:
    """The robot's model as the simulated plant has it: every body's mass and rotational
    inertia times ``1 + model_error``, and the payload as a 2 cm ball at the end-effector
    frame (its joint's body carries it)."""
    model = robot.model.copy()
    scale = 1.0 + options.model_error
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        model.inertias[j] = pin.Inertia(Y.mass * scale, Y.lever, Y.inertia * scale)
    if options.payload_kg > 0:
        frame = model.frames[robot.ee_frame_id]
        ball = pin.Inertia.FromSphere(options.payload_kg, 0.02)
        model.inertias[frame.parentJoint] = (model.inertias[frame.parentJoint]
                                             + frame.placement.act(ball))
    return model


@dataclass(frozen=True)
class Simulated:
    """The simulated closed loop at the control rate: times ``t`` ``(M,)``, the plant's
    ``q``, ``qd`` and the torque it received from the law ``tau`` (saturated, before friction
    and noise), the reference ``q_ref`` at the same instants ``(M, dof)``; ``saturated``:
    control steps whose command was clipped; ``worst_torque_ratio``: the largest
    ``|command| / effort limit`` the law asked for, clipping aside."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_ref: np.ndarray
    saturated: int
    worst_torque_ratio: float

    def rows(self, period_s: float) -> np.ndarray:
        """Indices of the rows ``period_s`` apart (a table's own period), and the last."""
        every = max(1, round(period_s / float(self.t[1] - self.t[0])))
        return np.unique(np.r_[np.arange(0, len(self.t), every), len(self.t) - 1])


def simulate(robot: Robot, reference: Reference, gains: Gains, options: ControlOptions, *,
             initial: tuple[np.ndarray, np.ndarray] | None = None) -> Simulated:
    """Run the law ``gains`` on the plant of ``options`` from the reference's first row (or
    from ``initial`` = (q, qd)) until ``settle_s`` after its last."""
    dof = robot.dof
    law_model, plant = robot.model, plant_model(robot, options)
    law_data, plant_data = law_model.createData(), plant.createData()
    effort = np.asarray(robot.effort_limit, dtype=float)
    viscous, coulomb = options.friction(dof)
    rng = np.random.default_rng(options.seed)
    dt = 1.0 / options.rate_hz
    steps = math.ceil((reference.t[-1] + options.settle_s) / dt - 1e-9)
    to_q = robot.to_q
    x, v = (reference.at(0.0)[0].copy(), reference.at(0.0)[1].copy()) if initial is None \
        else (np.array(initial[0], dtype=float), np.array(initial[1], dtype=float))
    T = np.arange(steps + 1) * dt
    Xs, Vs, taus, refs = (np.empty((steps + 1, dof)) for _ in range(4))
    saturated, worst = 0, 0.0
    kp, kd = gains.kp, gains.kd
    computed = gains.law is ControlLaw.COMPUTED_TORQUE

    def accel(x: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        friction = viscous * v + coulomb * np.tanh(v / COULOMB_SMOOTHING)
        return pin.aba(plant, plant_data, to_q(x), v, tau - friction)

    for k in range(steps + 1):
        q_r, qd_r, qdd_r = reference.at(T[k])
        e, e_dot = q_r - x, qd_r - v
        if computed:
            command = pin.rnea(law_model, law_data, to_q(x), v, qdd_r + kp * e + kd * e_dot)
        else:
            command = kp * e + kd * e_dot + pin.computeGeneralizedGravity(law_model, law_data,
                                                                          to_q(x))
        ratio = float(np.max(np.abs(command) / effort))
        worst = max(worst, ratio)
        if ratio > 1.0:
            saturated += 1
            command = np.clip(command, -effort, effort)
        Xs[k], Vs[k], taus[k], refs[k] = x, v, command, q_r
        if k == steps:
            break
        applied = command + (rng.normal(0.0, options.torque_noise_nm, dof)
                             if options.torque_noise_nm > 0 else 0.0)
        # RK4 over one control period, the torque held.
        a1 = accel(x, v, applied)
        a2 = accel(x + 0.5 * dt * v, v + 0.5 * dt * a1, applied)
        v2 = v + 0.5 * dt * a1
        a3 = accel(x + 0.5 * dt * v2, v + 0.5 * dt * a2, applied)
        v3 = v + 0.5 * dt * a2
        a4 = accel(x + dt * v3, v + dt * a3, applied)
        v4 = v + dt * a3
        x = x + dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
    return Simulated(t=T, q=Xs, qd=Vs, tau=taus, q_ref=refs, saturated=saturated,
                     worst_torque_ratio=worst)


@dataclass(frozen=True)
class SafetyReport:
    """What the simulated motion did: see the module docstring. ``end_angle_error_rad`` is
    None without an orientation requirement."""

    collision_free: bool
    within_limits: bool  # every simulated row inside the joint position limits
    min_clearance_m: float
    max_tracking_error_rad: float
    max_ee_deviation_m: float
    end_effector_error_m: float
    end_angle_error_rad: float | None
    goal_held: bool
    worst_torque_ratio: float
    saturated: bool
    samples_checked: int

    @property
    def safe(self) -> bool:
        return (self.collision_free and self.within_limits and not self.saturated
                and self.goal_held)

    def advice(self) -> str:
        """What went wrong and what would fix it; empty when safe."""
        problems, fixes = [], []
        if not self.collision_free:
            problems.append(f"collides (clearance {1000 * self.min_clearance_m:.1f} mm, the "
                            f"end effector up to {1000 * self.max_ee_deviation_m:.1f} mm off "
                            "the table)")
            fixes.append("more clearance (obstacles farther, or a padded scene)")
        if not self.within_limits:
            problems.append("leaves the joint position limits")
            fixes.append("a position margin (position_margin_rad)")
        if self.saturated:
            problems.append(f"saturates the drives (the law asked for "
                            f"{self.worst_torque_ratio:.2f} times an effort limit)")
            fixes.append("a slower table (lower velocity and acceleration limits) or a smaller "
                         "payload")
        if not self.goal_held:
            problems.append(f"ends {1000 * self.end_effector_error_m:.1f} mm from the goal")
            fixes.append("a higher bandwidth, or a law that compensates the payload")
        if not problems:
            return ""
        return ("the simulated motion " + " and ".join(problems) + "; it would take "
                + " or ".join(fixes))


def assess(world: CollisionWorld, simulated: Simulated, goal: np.ndarray, tolerance_m: float,
           *, orientation: Orientation | None = None, period_s: float = 0.01,
           resolution_m: float = 0.005,
           limits: tuple[np.ndarray, np.ndarray] | None = None) -> SafetyReport:
    """The safety check of a simulated motion (see the module docstring): rows every
    ``period_s`` (and the last) through the dense check at ``resolution_m``; every row inside
    ``limits`` (lower, upper; default the world's robot's)."""
    robot = world.robot
    lower, upper = (robot.lower, robot.upper) if limits is None else limits
    rows = simulated.rows(period_s)
    q = simulated.q[rows]
    within_limits = bool(np.all((simulated.q >= lower - 1e-9) & (simulated.q <= upper + 1e-9)))
    collision_free = world.path_is_free(q, resolution_m=resolution_m)
    hands = robot.ee_positions(q)
    deviation = float(np.max(np.linalg.norm(hands - robot.ee_positions(simulated.q_ref[rows]),
                                            axis=1)))
    end_error = float(np.linalg.norm(hands[-1] - goal))
    angle = (None if orientation is None
             else orientation.error(tool_rotation(robot, simulated.q[-1])))
    goal_held = end_error <= tolerance_m and (
        orientation is None or orientation.error(tool_rotation(robot, simulated.q[-1]))
        <= orientation.tolerance_rad)
    return SafetyReport(
        collision_free=bool(collision_free), within_limits=within_limits,
        min_clearance_m=table_clearance(world, q),
        max_tracking_error_rad=float(np.max(np.abs(simulated.q - simulated.q_ref))),
        max_ee_deviation_m=deviation, end_effector_error_m=end_error, end_angle_error_rad=angle,
        goal_held=bool(goal_held), worst_torque_ratio=simulated.worst_torque_ratio,
        saturated=simulated.saturated > 0, samples_checked=len(rows))
