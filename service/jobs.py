"""The work a planning worker does: each job is a frozen dataclass of core values (built and
range-checked by ``service/schemas`` in the server process) with ``run(registry) -> dict``.

Jobs run in worker processes (``service/workers``), never in the server process: they reach
Pinocchio and Coal, whose faults must cost one request only. The answer is a JSON-ready dict
(no NaN or infinity: an unbounded value is None); a failed plan raises ``PlanFailedError`` with its
figures, a bad input raises a ``ReachplanError`` naming the request field.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from core.collision import CollisionWorld, ContactPair
from core.collision.pointsweep import PointSweepChecker
from core.errors import InvalidInputError, ReachplanError, ResourceLimitError
from core.model.kinematics import solve_position_ik
from core.model.orientation import Orientation
from core.model.robot import Robot
from core.model.scene import Obstacle
from core.motion.smoothing import smooth
from core.pipeline import ControlOutcome, MotionOptions, MotionPlan, motion_limits, plan_motion
from core.search.planner import PlanResult, PlanStatus
from core.warmup import warm_up
from robots.registry import CustomRobotSpec, RobotRegistry
from service.drawing import coal_mesh, obstacle_mesh

__all__ = [
    "CollisionJob",
    "DeleteJob",
    "DescribeJob",
    "KinematicsJob",
    "PlanFailedError",
    "PlanJob",
    "RegisterJob",
    "SelfTestJob",
    "SmoothJob",
    "robot_info",
]


#: A plan's table is sent whole: a longer one (a slow motion sampled finely) is refused.
MAX_TABLE_ROWS = 100_000


class PlanFailedError(ReachplanError):
    """A plan that was searched for and not found; ``details`` holds the search's figures."""

    def __init__(self, message: str, *, code: str, field: str | None,
                 details: dict[str, Any]):
        super().__init__(message, field=field, code=code)
        self.details = details


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _rows(a: np.ndarray) -> list[list[float]]:
    return np.asarray(a, dtype=float).tolist()


def _configurations(robot: Robot, X: np.ndarray) -> np.ndarray:
    """``X`` ``(N, dof)`` if its rows fit ``robot``; else the error names the field."""
    if X.shape[1] != robot.dof:
        raise InvalidInputError(f"expected {robot.dof} joint values per row",
                                field="configurations")
    return X


def robot_info(robot: Robot, *, builtin: bool) -> dict[str, Any]:
    """What a client needs to build requests for ``robot``."""
    acc, jerk = robot.acceleration_limit, robot.jerk_limit
    return {
        "name": robot.name,
        "builtin": builtin,
        "description": robot.description,
        "dof": robot.dof,
        "joint_names": list(robot.joint_names),
        "joint_kinds": [k.value for k in robot.joint_kinds],
        "lower": [_finite(v) for v in robot.lower],
        "upper": [_finite(v) for v in robot.upper],
        "velocity_limit": robot.velocity_limit.tolist(),
        "acceleration_limit": None if acc is None else acc.tolist(),
        "jerk_limit": None if jerk is None else jerk.tolist(),
        "effort_limit": robot.effort_limit.tolist(),
        "ee_frame": robot.ee_frame,
        "reference": robot.reference.tolist(),
        "locked_joints": dict(robot.locked_joints),
        "groups": {g: list(joints) for g, joints in robot.groups},
        "default_velocity_scaling_factor": robot.velocity_scaling,
        "default_acceleration_scaling_factor": robot.acceleration_scaling,
        "warnings": [{"field": f, "message": m} for f, m in robot.warnings],
    }


def _pair(p: ContactPair) -> dict[str, str]:
    return {"first": p.first_link, "second": p.second_link, "kind": p.kind.value,
            "first_geometry": p.first, "second_geometry": p.second}


def _search_metrics(plan: PlanResult) -> dict[str, Any]:
    return {
        "expanded": plan.expanded,
        "generated": plan.generated,
        "forbidden_states": plan.forbidden_states,
        "forbidden_transitions": plan.forbidden_transitions,
        "transitions": plan.transitions,
        "goal_directedness": plan.goal_directedness,
        "joint_path_length_rad": plan.joint_path_length_rad,
        "ee_path_length_m": plan.ee_path_length_m,
        "cost": _finite(plan.cost),
        "cost_unit": plan.cost_unit,
        "planning_time_s": plan.planning_time_s,
        "step_rad": plan.step_rad,
        "lattice_size": plan.lattice_size,
        "goal_set_size": plan.goal_set_size,
        "end_effector_error_m": _finite(plan.ee_error_m),
        "end_effector_angle_error_rad": (None if plan.ee_angle_error_rad is None
                                         else _finite(plan.ee_angle_error_rad)),
    }


# Where a failed plan points in the request.
_FAILED_FIELD = {PlanStatus.START_INVALID: "start", PlanStatus.GOAL_UNREACHABLE: "goal.position"}


def _motion_answer(robot: Robot, motion: MotionPlan, elapsed_s: float) -> dict[str, Any]:
    timed, tau, check = motion.timed, motion.tau, motion.verification
    assert timed is not None and tau is not None and check is not None  # solved
    metrics = _search_metrics(motion.plan)
    metrics.update(energy_j=motion.energy_j, duration_s=timed.duration_s,
                   total_time_s=elapsed_s)
    smoothed = motion.smoothed
    return {
        "robot": robot.name,
        "status": motion.status.value,
        "message": motion.message,
        "base_frame": robot.base_frame,
        "joint_names": list(robot.joint_names),
        "table": {"t": timed.t.tolist(), "q": _rows(timed.q), "qd": _rows(timed.qd),
                  "qdd": _rows(timed.qdd), "tau": _rows(tau)},
        "waypoints": _rows(motion.plan.waypoints),
        "metrics": metrics,
        "smoothing": {
            "degrees": list(smoothed.degrees) if smoothed is not None else [],
            "max_deviation_rad": smoothed.max_deviation if smoothed is not None else None,
            "bound_rad": motion.smoothing_bound,
            "tightened": motion.tightened,
            "fallback": motion.fallback,
        },
        "verification": {
            "collision_free": check.collision_free,
            "samples_checked": check.samples_checked,
            "resolution_m": check.resolution_m,
            "min_clearance_m": _finite(check.min_clearance_m),
            "worst_velocity_ratio": check.worst_velocity.tolist(),
            "worst_acceleration_ratio": check.worst_acceleration.tolist(),
            "worst_torque_ratio": check.worst_torque.tolist(),
            "worst_jerk_ratio": (None if check.worst_jerk is None
                                 else check.worst_jerk.tolist()),
            "worst_position_ratio": ([] if check.worst_position is None
                                     else check.worst_position.tolist()),
            "min_position_margin_rad": _finite(check.min_position_margin_rad),
            "limits_ok": check.limits_ok,
        },
    }


def _control_answer(control: ControlOutcome, period_s: float,
                    include_simulated: bool) -> dict[str, Any]:
    gains, report, sim = control.gains, control.report, control.simulated
    answer: dict[str, Any] = {
        "law": gains.law.value,
        "gains": {"kp": gains.kp.tolist(), "kd": gains.kd.tolist(),
                  "headroom_nm": gains.headroom.tolist(), "bandwidth_hz": gains.bandwidth_hz,
                  "correctable_error_rad": [_finite(v) for v in gains.correctable_error_rad]},
        "simulation": {
            "collision_free": report.collision_free,
            "within_limits": report.within_limits,
            "min_clearance_m": _finite(report.min_clearance_m),
            "max_tracking_error_rad": report.max_tracking_error_rad,
            "max_ee_deviation_m": report.max_ee_deviation_m,
            "end_effector_error_m": report.end_effector_error_m,
            "end_effector_angle_error_rad": report.end_angle_error_rad,
            "goal_held": report.goal_held,
            "worst_torque_ratio": report.worst_torque_ratio,
            "saturated": report.saturated,
            "retimed": control.retimed,
            "safe": report.safe,
            "advice": control.advice,
            "samples_checked": report.samples_checked,
            "elapsed_s": control.elapsed_s,
        },
        "simulated": None,
    }
    if include_simulated:
        rows = sim.rows(period_s)
        answer["simulated"] = {"t": sim.t[rows].tolist(), "q": _rows(sim.q[rows]),
                               "qd": _rows(sim.qd[rows]), "tau": _rows(sim.tau[rows])}
    return answer


@dataclass(frozen=True, kw_only=True)
class PlanJob:
    """``POST /v1/plans``: plan, smooth, time and verify."""

    robot: str
    obstacles: tuple[Obstacle, ...]
    goal: np.ndarray
    start: np.ndarray | None
    options: MotionOptions
    deadline_s: float  # the whole job's, s; the pool stops the worker past it
    orientation: Orientation | None = None
    include_simulated: bool = False

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        t0 = time.perf_counter()
        robot = registry.get(self.robot)
        start = robot.reference if self.start is None else self.start
        # The request's limits and friction fit this robot: said before the world is built
        # (a robot's first world can take seconds, its meshes' hulls and spheres).
        motion_limits(robot, self.options)
        if self.options.control is not None:
            try:
                self.options.control.friction(robot.dof)
            except ReachplanError as exc:
                raise exc.at("control") from None
        world = CollisionWorld(robot, self.obstacles)
        motion = plan_motion(world, self.goal, start, self.options,
                             orientation=self.orientation)
        if not motion.solved:
            details = _search_metrics(motion.plan)
            details["colliding_pairs"] = [_pair(p) for p in motion.plan.collisions]
            raise PlanFailedError(motion.message, code=motion.status.value,
                                  field=motion.plan.at_fault or _FAILED_FIELD.get(motion.status),
                                  details=details)
        rows = 0 if motion.timed is None else len(motion.timed.t)
        if rows > MAX_TABLE_ROWS:
            raise ResourceLimitError(f"the table would have {rows} rows (at most "
                                     f"{MAX_TABLE_ROWS}): raise sample_period_s",
                                     field="sample_period_s")
        answer = _motion_answer(robot, motion, time.perf_counter() - t0)
        if motion.control is not None:
            answer["control"] = _control_answer(motion.control, self.options.sample_period_s,
                                                self.include_simulated)
        return answer


@dataclass(frozen=True, kw_only=True)
class CollisionJob:
    """``POST /v1/collisions``: each configuration free or not, which pairs touch, clearance."""

    robot: str
    obstacles: tuple[Obstacle, ...]
    configurations: np.ndarray  # (N, dof)
    method: str = "coal"  # or "point_sweep"
    spacing_m: float = 0.01

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        t0 = time.perf_counter()
        robot = registry.get(self.robot)
        X = _configurations(robot, self.configurations)
        world = CollisionWorld(robot, self.obstacles)
        inside: list[bool] = np.all(robot.within_limits(X), axis=1).tolist()
        results: list[dict[str, Any]] = []
        if self.method == "point_sweep":
            sweep = PointSweepChecker(world, spacing_m=self.spacing_m)
            for x, ok in zip(X, inside, strict=True):
                results.append({"free": sweep.is_free(x), "within_limits": bool(ok),
                                "pairs": None, "clearance_m": None})
        else:
            for x, ok in zip(X, inside, strict=True):
                pairs = world.colliding_pairs(x)
                results.append({"free": not pairs, "within_limits": bool(ok),
                                "pairs": [_pair(p) for p in pairs],
                                "clearance_m": None if pairs else _finite(world.clearance(x))})
        return {"robot": robot.name, "method": self.method, "results": results,
                "elapsed_s": time.perf_counter() - t0}


@dataclass(frozen=True, kw_only=True)
class KinematicsJob:
    """``POST /v1/kinematics``: where each robot geometry and the end effector are at each
    configuration; with ``geometry`` also every mesh to draw (robot: own frame; obstacles:
    base frame)."""

    robot: str
    obstacles: tuple[Obstacle, ...]
    configurations: np.ndarray  # (N, dof)
    geometry: bool = False

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        robot = registry.get(self.robot)
        X = _configurations(robot, self.configurations)
        gm = robot.collision_model
        model, data, gdata = robot.model, robot.model.createData(), pin.GeometryData(gm)
        placements = []
        for q in robot.to_q(X):
            pin.updateGeometryPlacements(model, data, gm, gdata, q)
            placements.append([[*m.translation.tolist(), *pin.Quaternion(m.rotation).coeffs()
                                .tolist()] for m in gdata.oMg])
        answer: dict[str, Any] = {
            "robot": robot.name,
            "geometries": [g.name for g in gm.geometryObjects],
            "links": list(robot.geometry_links),
            "placements": placements,
            "ee": _rows(robot.ee_positions(X)),
        }
        if self.geometry:
            meshes = [coal_mesh(g.geometry) for g in gm.geometryObjects]
            answer["robot_meshes"] = [{"vertices": _rows(v), "triangles": t.tolist()}
                                      for v, t in meshes]
            answer["obstacle_meshes"] = [
                {"name": ob.name, "vertices": _rows(v), "triangles": t.tolist()}
                for ob, (v, t) in ((ob, obstacle_mesh(ob)) for ob in self.obstacles)]
        return answer


@dataclass(frozen=True, kw_only=True)
class SmoothJob:
    """``POST /v1/smooth``: the paper's smoother on posted nodes ``(n, d)`` with grid step."""

    points: np.ndarray
    step: float
    max_degree: int
    samples: int

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        path = smooth(self.points, self.step, max_degree=self.max_degree)
        u = np.linspace(0.0, path.length_u, self.samples)
        return {
            "degrees": list(path.degrees),
            "max_deviation": path.max_deviation,
            "bound": path.bound,
            "pieces": [{"u0": p.u0, "u1": p.u1, "degree": p.degree,
                        "chebyshev": _rows(p.coef)} for p in path.pieces],
            "u": u.tolist(),
            "curve": _rows(path.evaluate(u)),
        }


@dataclass(frozen=True, kw_only=True)
class DescribeJob:
    """``GET /v1/robots/{name}``."""

    robot: str

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        robot = registry.get(self.robot)
        return robot_info(robot, builtin=self.robot in registry.builtin_names)


@dataclass(frozen=True, kw_only=True)
class DeleteJob:
    """``DELETE /v1/robots/{id}``: remove an uploaded robot from the store."""

    robot: str

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        registry.delete(self.robot)
        return {"id": self.robot}


@dataclass(frozen=True, kw_only=True)
class RegisterJob:
    """``POST /v1/robots``: validate, build and store an upload; answers its id and info."""

    spec: CustomRobotSpec

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        robot_id = registry.register(self.spec)
        info = robot_info(registry.get(robot_id), builtin=False)
        return {"id": robot_id, "robot": info, "warnings": info["warnings"]}


@dataclass(frozen=True, kw_only=True)
class SelfTestJob:
    """What ``/readyz`` stands for: every compiled kernel compiled or loaded (so no request
    pays for it), then load a robot, one forward kinematics, one collision check, one
    inverse kinematics."""

    robot: str = "panda"

    def run(self, registry: RobotRegistry) -> dict[str, Any]:
        warm_up()
        robot = registry.get(self.robot)
        ee = robot.ee_position(robot.reference)
        world = CollisionWorld(robot)
        if not (np.all(np.isfinite(ee)) and world.is_free(robot.reference)):
            raise ReachplanError("self-test failed: the reference posture is not free")
        ik = solve_position_ik(robot, ee, robot.reference, chain=world.chain)
        if not ik.error_m <= 1e-3:
            raise ReachplanError("self-test failed: inverse kinematics missed the reference")
        return {"robot": robot.name, "ee": ee.tolist()}
