"""Request and response bodies of the HTTP API, and their conversion to core values.

Requests forbid unknown fields and non-finite numbers and bound every list, so a body is small
and well-typed before anything else sees it; ranges and geometry are then checked by the core
types themselves (``core.model.scene``, ``core.search.planner``, ``core.pipeline``), whose
errors name the field, here prefixed with its place in the request (``obstacles[2].size``).
Responses are declared for the OpenAPI document; the routes build them as plain dicts in the
workers, and the tests validate the answers against these models.
"""

from __future__ import annotations

import base64
import binascii
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from core.control import ControlLaw, ControlOptions
from core.errors import InvalidInputError, ReachplanError
from core.model.orientation import ANGLE_TOLERANCE_RANGE, Orientation
from core.model.scene import (
    SCENE_LIMITS,
    Box,
    Capsule,
    Cylinder,
    Mesh,
    Obstacle,
    PointCloud,
    Pose,
    Sphere,
)
from core.pipeline import MotionOptions
from core.search.costs import Criterion
from core.search.planner import PlannerOptions
from robots.limits import load_document
from robots.registry import CustomRobotSpec
from service.jobs import CollisionJob, KinematicsJob, PlanJob, RegisterJob, SmoothJob

__all__ = [
    "CollisionRequest",
    "CollisionResponse",
    "ErrorResponse",
    "KinematicsRequest",
    "KinematicsResponse",
    "PlanRequest",
    "PlanResponse",
    "RobotInfo",
    "RobotList",
    "RobotUpload",
    "RobotUploaded",
    "SmoothRequest",
    "SmoothResponse",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
Quaternion = Annotated[list[Finite], Field(min_length=4, max_length=4,
                                           description="unit quaternion [x, y, z, w]")]
Joints = Annotated[list[Finite], Field(min_length=1, max_length=64)]
Positive = Annotated[float, Field(allow_inf_nan=False, gt=0.0)]
Size = Annotated[float, Field(allow_inf_nan=False, ge=SCENE_LIMITS.min_size_m,
                               le=SCENE_LIMITS.max_size_m)]
Limits = Annotated[list[Positive], Field(min_length=1, max_length=64)]
RobotRef = Annotated[str, Field(min_length=1, max_length=100,
                                description="a built-in name (GET /v1/robots) or an uploaded "
                                            "robot's id 'sha256:...'")]
MAX_CONFIGURATIONS = 2000
SAME_LENGTH = "every configuration needs the same number of values"  # a ragged list
DEFAULT_TIMEOUT_S = 30.0  # a plan's whole deadline when a request names none
DEFAULT_SEARCH_S = 10.0  # the search's budget by default (the benchmarks' setting)


class _Request(BaseModel):
    # Strict: JSON true is not the number 1, "3" is not 3 (an integer is still a number).
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class _Shape(_Request):
    name: str = Field("", max_length=128, description="the obstacle's name in contact reports "
                      "(default obstacle_<index>); unique within the scene")
    position: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0],
                           description="m, in the robot's base frame")
    orientation: Quaternion = Field(default_factory=lambda: [0.0, 0.0, 0.0, 1.0])

    def _pose(self) -> Pose:
        return Pose(position=np.array(self.position), orientation=np.array(self.orientation))


class BoxIn(_Shape):
    type: Literal["box"] = Field(description="the shape")
    size: Annotated[list[Size], Field(min_length=3, max_length=3)] = Field(
        description="full edge lengths [x, y, z], m")

    def to_core(self) -> Obstacle:
        return Box(name=self.name, pose=self._pose(), size=np.array(self.size))


class SphereIn(_Shape):
    type: Literal["sphere"] = Field(description="the shape")
    radius: Size = Field(description="m")

    def to_core(self) -> Obstacle:
        return Sphere(name=self.name, pose=self._pose(), radius=self.radius)


class _RoundIn(_Shape):
    radius: Size = Field(description="m")
    length: Size = Field(description="m, along the local z axis (a capsule's: of its "
                                        "cylindrical part)")


class CylinderIn(_RoundIn):
    type: Literal["cylinder"] = Field(description="the shape")

    def to_core(self) -> Obstacle:
        return Cylinder(name=self.name, pose=self._pose(), radius=self.radius,
                        length=self.length)


class CapsuleIn(_RoundIn):
    type: Literal["capsule"] = Field(description="the shape")

    def to_core(self) -> Obstacle:
        return Capsule(name=self.name, pose=self._pose(), radius=self.radius,
                       length=self.length)


class MeshIn(_Shape):
    type: Literal["mesh"] = Field(description="the shape")
    vertices: list[Vec3] = Field(max_length=SCENE_LIMITS.max_mesh_vertices,
                                 description="m, in the obstacle's frame")
    triangles: list[Annotated[list[int], Field(min_length=3, max_length=3)]] = Field(
        max_length=SCENE_LIMITS.max_mesh_triangles, description="vertex indices, from 0")

    def to_core(self) -> Obstacle:
        return Mesh(name=self.name, pose=self._pose(), vertices=np.array(self.vertices),
                    triangles=np.array(self.triangles, dtype=np.int64))


class PointsIn(_Shape):
    type: Literal["points"] = Field(description="the shape")
    points: list[Vec3] = Field(max_length=SCENE_LIMITS.max_points,
                               description="occupied points, m, in the obstacle's frame")
    resolution: Finite = Field(ge=SCENE_LIMITS.min_resolution_m, le=SCENE_LIMITS.max_size_m,
                               description="edge of an occupied cell, m")

    def to_core(self) -> Obstacle:
        return PointCloud(name=self.name, pose=self._pose(), points=np.array(self.points),
                          resolution=self.resolution)


ObstacleIn = Annotated[BoxIn | SphereIn | CylinderIn | CapsuleIn | MeshIn | PointsIn,
                       Field(discriminator="type")]
OBSTACLE_TYPES = ("box", "sphere", "cylinder", "capsule", "mesh", "points")
Obstacles = Annotated[list[ObstacleIn], Field(max_length=SCENE_LIMITS.max_obstacles)]


def _obstacles(items: list[Any]) -> tuple[Obstacle, ...]:
    out = []
    for i, item in enumerate(items):
        try:
            out.append(item.to_core())
        except ReachplanError as exc:
            raise exc.at(f"obstacles[{i}]") from None
    return tuple(out)


def _matrix(rows: list[list[float]], field: str, ragged: str) -> np.ndarray:
    """Rows of one length as an ``(N, d)`` array; a ragged list is refused with ``ragged``."""
    if len({len(r) for r in rows}) != 1:
        raise InvalidInputError(ragged, field=field)
    return np.array(rows, dtype=float)


def _renamed(exc: ReachplanError, names: dict[str, str]) -> ReachplanError:
    if exc.field in names:
        exc.field = names[exc.field]
    return exc


ANGLE_MIN, ANGLE_MAX = ANGLE_TOLERANCE_RANGE


class AxisGoal(_Request):
    tool: Vec3 = Field(description="an axis fixed in the end-effector frame, e.g. [0, 0, 1] "
                       "for its z (normalised; not the zero vector)")
    direction: Vec3 = Field(description="where that axis must point, base frame (normalised; "
                            "not the zero vector)")
    angle_tolerance_rad: Finite = Field(0.05, ge=ANGLE_MIN, le=ANGLE_MAX,
                                        description="half-angle of the cone about direction "
                                        "that the axis must end in, rad")


class Goal(_Request):
    position: Vec3 = Field(description="the goal point of the end-effector frame, m, base frame")
    tolerance_m: Finite = Field(0.01, ge=1e-4, le=0.5,
                                description="the plan ends within this distance, m")
    orientation: Quaternion | None = Field(
        None, description="a full pose: the end-effector frame's orientation [x, y, z, w] in "
        "the base frame (norm within 1e-3 of 1). Give this or axis, not both; neither: the "
        "point alone")
    angle_tolerance_rad: Finite | None = Field(
        None, ge=ANGLE_MIN, le=ANGLE_MAX, description="with orientation: the largest angle of the "
        "rotation between the reached and the asked orientation, rad (default 0.01)")
    axis: AxisGoal | None = Field(
        None, description="a partial pose: one tool axis along a direction, free to turn "
        "about it (a top-down grasp: tool [0, 0, 1], direction [0, 0, -1])")

    def to_orientation(self) -> Orientation | None:
        """The orientation requirement, if any; a bad one names its field under ``goal``."""
        if self.angle_tolerance_rad is not None and self.orientation is None:
            raise InvalidInputError("applies to orientation only (an axis has its own)",
                                    field="goal.angle_tolerance_rad")
        if self.orientation is not None and self.axis is not None:
            raise InvalidInputError("give orientation (a full pose) or axis, not both",
                                    field="goal.axis")
        try:
            if self.orientation is not None:
                return Orientation.pose(self.orientation, 0.01 if self.angle_tolerance_rad is None
                                        else self.angle_tolerance_rad)
            if self.axis is not None:
                return Orientation.axis(self.axis.tool, self.axis.direction,
                                        self.axis.angle_tolerance_rad)
        except ReachplanError as exc:
            raise exc.at("goal") from None
        return None


PerJoint = Annotated[list[Finite], Field(min_length=1, max_length=64)]


class FrictionIn(_Request):
    viscous: Finite | PerJoint = Field(0.0, description="N m s/rad (N s/m for sliding "
                                       "joints): one value for every joint, or one per joint")
    coulomb: Finite | PerJoint = Field(0.0, description="N m (N): one value for every joint, "
                                       "or one per joint")


class ControlIn(_Request):
    """A control law for the drives and the closed loop simulated under a declared mismatch."""

    law: Literal["computed_torque", "pd_gravity"] = Field(
        "computed_torque", description="computed torque (the inverse dynamics of the robot's "
        "model with PD on the error), or PD with gravity compensation")
    bandwidth_hz: Finite = Field(5.0, ge=0.1, le=50.0, description="closed-loop bandwidth")
    damping_ratio: Finite = Field(1.0, ge=0.1, le=5.0, description="of the closed loop's "
                                  "error dynamics; 1: critically damped")
    rate_hz: Finite = Field(1000.0, ge=100.0, le=10_000.0,
                            description="control rate; the torque is held over each period")
    payload_kg: Finite = Field(0.0, ge=0.0, le=100.0, description="a mass at the end-effector "
                               "frame that the law does not know of")
    model_error: Finite = Field(0.0, ge=-0.5, le=1.0, description="the plant's link masses "
                                "and inertias are (1 + this) times the law's model")
    friction: FrictionIn | None = Field(None, description="joint friction of the plant: "
                                        "viscous qd + coulomb tanh(qd / 0.01); default none")
    torque_noise_nm: Finite = Field(0.0, ge=0.0, le=100.0, description="standard deviation "
                                    "of a torque noise, drawn each control step")
    seed: int = Field(0, ge=0, le=2**32 - 1, description="the noise's seed: results repeat")
    settle_s: Finite = Field(0.5, ge=0.0, le=5.0, description="how long the last row is held "
                             "after the table ends before the goal is checked")
    retime_tries: int = Field(2, ge=0, le=4, description="slower tables (half the velocity "
                              "and acceleration limits each) tried where the loop fails")

    def to_core(self) -> ControlOptions:
        def values(v: float | list[float]) -> float | tuple[float, ...]:
            return tuple(v) if isinstance(v, list) else v

        friction = self.friction or FrictionIn(viscous=0.0, coulomb=0.0)
        return ControlOptions(law=ControlLaw(self.law), bandwidth_hz=self.bandwidth_hz,
                              damping_ratio=self.damping_ratio, rate_hz=self.rate_hz,
                              payload_kg=self.payload_kg, model_error=self.model_error,
                              viscous=values(friction.viscous),
                              coulomb=values(friction.coulomb),
                              torque_noise_nm=self.torque_noise_nm, seed=self.seed,
                              settle_s=self.settle_s, retime_tries=self.retime_tries)


class PlanRequest(_Request):
    robot: RobotRef = "panda"
    start: Joints | None = Field(None, description="joint angles (rad) or positions (m); "
                                                   "default: the robot's reference posture")
    goal: Goal = Field(description="where the end effector must arrive")
    obstacles: Obstacles = Field(default_factory=list, description="the scene, in the robot's "
                                 "base frame")
    criterion: Literal["energy", "time"] = Field(
        "energy", description="the paper's energy-optimal (1) or time-optimal (2) evaluation")
    weight: Finite = Field(0.1, gt=0.0, lt=1.0,
                           description="w of the weighted evaluation (3)")
    step_rad: Finite = Field(0.1, ge=1e-3, le=1.0, description="lattice step r, rad")
    velocity_limit: Limits | None = Field(None, description="rad/s per joint, at most the "
                                                            "robot's own")
    acceleration_limit: Limits | None = Field(None, description="rad/s^2 per joint")
    jerk_limit: Limits | None = Field(
        None, description="rad/s^3 per joint, as the table's rows meet it (change of qdd "
        "from one row to the next over their time step); default the robot's, if it has one")
    sample_period_s: Finite = Field(0.01, ge=1e-3, le=1.0, description="time between rows, s")
    timeout_s: Positive | None = Field(
        None, description="deadline of the whole job, s: past it the job is stopped (504). "
        f"Default {DEFAULT_TIMEOUT_S:g} s or the service's job limit "
        "(REACHPLAN_JOB_TIMEOUT_S) if lower; at most that limit")
    search_timeout_s: Positive | None = Field(
        None, description="the search's budget, s: past it the answer is 422 "
        f"budget_exhausted. Default half of timeout_s, at most {DEFAULT_SEARCH_S:g} s")
    max_expansions: int = Field(20_000, ge=1, le=2_000_000,
                                description="search budget in expanded vertices")
    position_margin_rad: Finite = Field(
        0.0, ge=0.0, le=1.0, description="keep the whole table this far (rad; m for sliding "
        "joints) inside every joint position limit; a joint that starts closer goes no "
        "farther out than it starts. Must be less than half of every joint's range")
    control: ControlIn | None = Field(
        None, description="synthesise a control law for the drives and simulate the closed "
        "loop; the answer then has control (gains, the simulated motion's safety check)")
    include: list[Literal["simulated"]] = Field(
        default_factory=list, description="\"simulated\": also the simulated motion's table "
        "(with control)")

    def to_job(self, *, job_timeout_s: float) -> PlanJob:
        timeout_s = min(DEFAULT_TIMEOUT_S, job_timeout_s) if self.timeout_s is None \
            else self.timeout_s
        if timeout_s > job_timeout_s:
            raise InvalidInputError(f"must not exceed the service's job limit of "
                                    f"{job_timeout_s:g} s", field="timeout_s")
        search_s = min(DEFAULT_SEARCH_S, 0.5 * timeout_s) if self.search_timeout_s is None \
            else self.search_timeout_s
        if search_s > timeout_s:
            raise InvalidInputError(f"must not exceed timeout_s ({timeout_s:g} s)",
                                    field="search_timeout_s")
        if self.include and self.control is None:
            raise InvalidInputError("\"simulated\" needs a control object", field="include")
        try:
            control = None if self.control is None else self.control.to_core()
        except ReachplanError as exc:
            raise exc.at("control") from None
        try:
            planner = PlannerOptions(criterion=Criterion(self.criterion), weight=self.weight,
                                     step_rad=self.step_rad, tolerance_m=self.goal.tolerance_m,
                                     timeout_s=search_s,
                                     max_expansions=self.max_expansions)
            options = MotionOptions(
                planner=planner, sample_period_s=self.sample_period_s,
                velocity_limit=tuple(self.velocity_limit) if self.velocity_limit else None,
                acceleration_limit=(tuple(self.acceleration_limit)
                                    if self.acceleration_limit else None),
                jerk_limit=tuple(self.jerk_limit) if self.jerk_limit else None,
                position_margin_rad=self.position_margin_rad, control=control)
        except ReachplanError as exc:
            raise _renamed(exc, {"tolerance_m": "goal.tolerance_m"}) from None
        return PlanJob(robot=self.robot, obstacles=_obstacles(self.obstacles),
                       goal=np.array(self.goal.position),
                       orientation=self.goal.to_orientation(),
                       start=None if self.start is None else np.array(self.start),
                       options=options, deadline_s=timeout_s,
                       include_simulated="simulated" in self.include)


class CollisionRequest(_Request):
    robot: RobotRef = "panda"
    obstacles: Obstacles = Field(default_factory=list, description="the scene, in the robot's "
                                 "base frame")
    configurations: list[Joints] = Field(min_length=1, max_length=MAX_CONFIGURATIONS,
                                         description="joint values (rad, m for sliding "
                                         "joints), one list per configuration")
    method: Literal["coal", "point_sweep"] = Field(
        "coal", description="Coal's narrow phase, or the paper's point sweep")
    spacing_m: Finite = Field(0.01, ge=1e-3, le=0.1,
                              description="point spacing of the point sweep, m")

    def to_job(self) -> CollisionJob:
        return CollisionJob(robot=self.robot, obstacles=_obstacles(self.obstacles),
                            configurations=_matrix(self.configurations, "configurations",
                                                   SAME_LENGTH),
                            method=self.method, spacing_m=self.spacing_m)


class KinematicsRequest(_Request):
    robot: RobotRef = "panda"
    obstacles: Obstacles = Field(default_factory=list, description="the scene, in the robot's "
                                 "base frame")
    configurations: list[Joints] = Field(min_length=1, max_length=MAX_CONFIGURATIONS,
                                         description="joint values (rad, m for sliding "
                                         "joints), one list per configuration")
    geometry: bool = Field(False, description="also the triangle meshes of the robot's "
                                              "geometries and of the obstacles, to draw them")

    def to_job(self) -> KinematicsJob:
        return KinematicsJob(robot=self.robot, obstacles=_obstacles(self.obstacles),
                             configurations=_matrix(self.configurations, "configurations",
                                                    SAME_LENGTH),
                             geometry=self.geometry)


class SmoothRequest(_Request):
    # Fitting costs about 4 ms a node on a random walk: 2000 nodes stay within seconds.
    points: list[Joints] = Field(min_length=2, max_length=2000,
                                 description="plan nodes as rows (3-D points or joint values)")
    step: Finite = Field(ge=1e-6, le=100.0,
                         description="the grid step the nodes were planned on (m or rad)")
    max_degree: int = Field(12, ge=3, le=30,
                            description="highest polynomial degree of one piece")
    samples: int = Field(101, ge=2, le=100_000, description="curve points returned")

    def to_job(self) -> SmoothJob:
        points = _matrix(self.points, "points",
                         "every point needs the same number of coordinates")
        return SmoothJob(points=points, step=self.step, max_degree=self.max_degree,
                         samples=self.samples)


class RobotUpload(_Request):
    urdf: str = Field(min_length=1, max_length=8_000_000,
                      description="the robot's URDF text; mesh file names in it are looked up "
                      "among `meshes` (package://pkg/a.stl as pkg/a.stl)")
    srdf: str | None = Field(None, max_length=8_000_000, description="optional SRDF text (as "
                             "the MoveIt Setup Assistant writes it): its disable_collisions "
                             "filter the self-collision pairs, its group_states can name the "
                             "reference. Entries naming links or joints the URDF lacks are "
                             "skipped and listed in the answer's warnings")
    ee_frame: str | None = Field(None, min_length=1, max_length=200, description="the link "
                                 "whose origin is the end-effector point that plans aim at the "
                                 "goal; default, with a group, the parent link of the group's "
                                 "SRDF end effector")
    group: str | None = Field(None, min_length=1, max_length=200, description="an SRDF "
                              "planning group (a chain, joints, links or subgroups): its "
                              "movable joints are the planning joints; the others are locked "
                              "at the group state named by reference, or 0. Not with "
                              "planning_joints")
    meshes: dict[str, str] = Field(default_factory=dict, description="file name -> base64 "
                                   "content; the URDF's package:// names resolve among them")
    planning_joints: list[str] | None = Field(None, max_length=64, description="joints to "
                                              "plan, in tree order; default the movable joints "
                                              "from the root to ee_frame")
    locked_joints: dict[str, Finite] = Field(default_factory=dict, description="values (rad, "
                                             "or m for sliding joints) of joints that are not "
                                             "planned; the others not planned sit at 0")
    reference: Joints | Annotated[str, Field(min_length=1, max_length=200)] | None = Field(
        None, description="a collision-free posture of the planning joints, the default start "
        "of plans, as values or as the name of an SRDF group_state; default all zeros clipped "
        "to the limits, or where that self-collides the first free group_state, else the free "
        "posture found nearest it (a warning says which)")
    joint_limits: str | dict[str, Any] | None = Field(
        None, description="MoveIt's joint_limits.yaml, as its YAML text or the same structure "
        "as JSON: {joint_limits: {<joint>: {has_velocity_limits, max_velocity, "
        "has_acceleration_limits, max_acceleration, has_jerk_limits, max_jerk, "
        "has_effort_limits, max_effort}}, default_velocity_scaling_factor, "
        "default_acceleration_scaling_factor}. Velocities and efforts at most the URDF's, and "
        "given here where its <limit> has none (a continuous joint may have no <limit>); these "
        "become the robot's defaults (times the scaling factors), which a plan request may "
        "lower")

    def to_job(self) -> RegisterJob:
        meshes: dict[str, bytes] = {}
        for name, text in self.meshes.items():
            try:
                meshes[name] = base64.b64decode(text, validate=True)
            except (binascii.Error, ValueError):
                raise InvalidInputError("not valid base64",
                                        field=f"meshes[{name[:64]!r}]") from None
        joint_limits = (None if self.joint_limits is None
                        else load_document(self.joint_limits))
        if self.ee_frame is None and self.group is None:
            raise InvalidInputError("give the end-effector link (or a group whose SRDF end "
                                    "effector names it)", field="ee_frame")
        return RegisterJob(spec=CustomRobotSpec(
            urdf=self.urdf, ee_frame=self.ee_frame, srdf=self.srdf, meshes=meshes,
            planning_joints=self.planning_joints, locked_joints=self.locked_joints,
            reference=self.reference, joint_limits=joint_limits, group=self.group))


# ---- responses ----------------------------------------------------------------------------

class ErrorDetail(BaseModel):
    code: str = Field(description="stable; the list is in the API description")
    message: str
    field: str | None = Field(None, description="the offending field, e.g. obstacles[2].size")
    details: dict[str, Any] | None = Field(None, description="figures of a failed search")


class ErrorResponse(BaseModel):
    error: ErrorDetail


class RobotWarning(BaseModel):
    field: str = Field(description="where in the upload, e.g. srdf.disable_collisions[3]")
    message: str


class RobotInfo(BaseModel):
    name: str
    builtin: bool
    description: str
    dof: int
    joint_names: list[str]
    joint_kinds: list[str]
    lower: list[float | None] = Field(description="null: unbounded (continuous joint)")
    upper: list[float | None]
    velocity_limit: list[float]
    acceleration_limit: list[float] | None
    jerk_limit: list[float] | None = Field(description="null: no jerk limit unless a request "
                                                       "gives one")
    effort_limit: list[float]
    ee_frame: str
    reference: list[float]
    locked_joints: dict[str, float]
    groups: dict[str, list[str]] = Field(
        default_factory=dict, description="the SRDF's planning groups and their movable "
        "joints (upload with group to plan one)")
    default_velocity_scaling_factor: float = Field(
        1.0, description="the share of velocity_limit a plan uses when its request gives none")
    default_acceleration_scaling_factor: float = Field(
        1.0, description="the share of acceleration_limit a plan uses when its request gives "
        "none")
    warnings: list[RobotWarning] = Field(
        default_factory=list, description="what reading the description skipped (SRDF entries "
        "that name links or joints the URDF does not have), as MoveIt skips them")


class RobotList(BaseModel):
    robots: list[RobotInfo]
    uploaded: list[str] = Field(description="ids of uploaded robots in the data folder")


class RobotUploaded(BaseModel):
    id: str
    robot: RobotInfo
    warnings: list[RobotWarning] = Field(default_factory=list,
                                         description="the same as robot.warnings")


class Table(BaseModel):
    t: list[float] = Field(description="s, from 0, strictly increasing")
    q: list[list[float]] = Field(description="rows per sample, rad (m for prismatic joints)")
    qd: list[list[float]]
    qdd: list[list[float]]
    tau: list[list[float]] = Field(description="N m (RNEA, gravity included)")


class PlanMetrics(BaseModel):
    expanded: int
    generated: int
    forbidden_states: int
    forbidden_transitions: int
    transitions: int
    goal_directedness: float = Field(description="L/P: transitions over expanded vertices")
    joint_path_length_rad: float
    ee_path_length_m: float
    cost: float | None
    cost_unit: str
    planning_time_s: float
    step_rad: float
    lattice_size: int
    goal_set_size: int
    end_effector_error_m: float | None
    end_effector_angle_error_rad: float | None = Field(
        description="how far the end orientation is from the goal's (the angle of the rotation "
        "between them, or of the tool axis from the direction), rad; null for a point goal")
    energy_j: float
    duration_s: float
    total_time_s: float


class Smoothing(BaseModel):
    degrees: list[int] = Field(description="per polynomial piece; empty for the fallback")
    max_deviation_rad: float | None
    bound_rad: float = Field(description="half the lattice cell's diagonal (after tightening)")
    tightened: int
    fallback: bool = Field(description="timed in parts that stop between them, cut where a "
                           "curve would not hold")


class PlanVerification(BaseModel):
    collision_free: bool
    samples_checked: int
    resolution_m: float
    min_clearance_m: float | None
    worst_velocity_ratio: list[float]
    worst_acceleration_ratio: list[float]
    worst_torque_ratio: list[float]
    worst_jerk_ratio: list[float] | None = Field(description="null: no jerk limit applied")
    worst_position_ratio: list[float] = Field(
        description="per joint, how far the table went from the middle of the joint's range "
        "towards a position limit, as a fraction of the way (<= 1 when held; 0 for a joint "
        "without limits)")
    min_position_margin_rad: float | None = Field(
        description="smallest distance of any row to a joint position limit (rad; m for "
        "sliding joints); null: no joint has limits")
    limits_ok: bool = Field(description="every limit held: velocity, acceleration, torque, "
                            "jerk where given, and position (with the requested margin)")


class ControlGains(BaseModel):
    kp: list[float] = Field(description="per joint: 1/s^2 for computed torque (it acts "
                            "through the mass matrix), N m/rad for PD with gravity")
    kd: list[float] = Field(description="per joint: 1/s, or N m s/rad")
    headroom_nm: list[float] = Field(description="per joint, the effort limit less the "
                                     "table's largest torque")
    bandwidth_hz: float = Field(description="the bandwidth the gains are designed for: the "
                                "requested one, or lower where a PD law's sampled loop needed "
                                "it")
    correctable_error_rad: list[float | None] = Field(
        description="per joint, the largest error the law corrects from the table's torques "
        "without saturating (null: unbounded)")


class SimulationReport(BaseModel):
    collision_free: bool = Field(description="the simulated motion passed the dense check")
    within_limits: bool = Field(description="every simulated row inside the position limits")
    min_clearance_m: float | None
    max_tracking_error_rad: float
    max_ee_deviation_m: float = Field(description="largest distance of the end effector from "
                                      "where the table puts it at the same instant")
    end_effector_error_m: float = Field(description="from the goal point, after settle_s")
    end_effector_angle_error_rad: float | None
    goal_held: bool
    worst_torque_ratio: float = Field(description="largest |command| over an effort limit the "
                                      "law asked for, before saturation")
    saturated: bool
    retimed: int = Field(description="how many times the table was timed at half the limits "
                         "before the loop passed (0: the first table, or none passed)")
    safe: bool = Field(description="collision-free, within the limits, not saturated, the "
                       "goal held")
    advice: str = Field(description="what failed and what would fix it; empty when safe")
    samples_checked: int
    elapsed_s: float = Field(description="the simulation's and checks' wall time")


class SimulatedTable(BaseModel):
    t: list[float]
    q: list[list[float]]
    qd: list[list[float]]
    tau: list[list[float]] = Field(description="the law's command after saturation")


class ControlAnswer(BaseModel):
    law: Literal["computed_torque", "pd_gravity"]
    gains: ControlGains
    simulation: SimulationReport
    simulated: SimulatedTable | None = Field(None, description="with include: [\"simulated\"]"
                                             ", at the table's sample period")


class PlanResponse(BaseModel):
    robot: str
    status: Literal["solved"]
    message: str
    base_frame: str = Field(description="the robot's root link: the frame of the goal, the "
                            "obstacles and the end-effector figures")
    joint_names: list[str]
    table: Table
    waypoints: list[list[float]] = Field(description="the discrete plan, start first")
    metrics: PlanMetrics
    smoothing: Smoothing
    verification: PlanVerification
    control: ControlAnswer | None = None


class RosTime(BaseModel):
    """builtin_interfaces/Time and Duration (ROS 2)."""

    sec: int
    nanosec: int = Field(ge=0, lt=1_000_000_000)


class RosHeader(BaseModel):
    """std_msgs/Header."""

    stamp: RosTime
    frame_id: str


class JointTrajectoryPoint(BaseModel):
    """trajectory_msgs/JointTrajectoryPoint."""

    positions: list[float]
    velocities: list[float]
    accelerations: list[float]
    effort: list[float]
    time_from_start: RosTime


class JointTrajectory(BaseModel):
    """trajectory_msgs/JointTrajectory as ROS 2 tools and rosbridge write it in JSON: the plan's
    table, a point per row (stamp zero: start the motion when it arrives)."""

    header: RosHeader
    joint_names: list[str]
    points: list[JointTrajectoryPoint]


class Contact(BaseModel):
    first: str = Field(description="the robot's link")
    second: str = Field(description="another link or the obstacle's name")
    kind: Literal["self", "environment"]
    first_geometry: str
    second_geometry: str


class CollisionResult(BaseModel):
    free: bool
    within_limits: bool
    pairs: list[Contact] | None = Field(description="null for the point sweep")
    clearance_m: float | None = Field(description="null when colliding, without obstacles or "
                                                  "for the point sweep")


class CollisionResponse(BaseModel):
    robot: str
    method: Literal["coal", "point_sweep"]
    results: list[CollisionResult]
    elapsed_s: float


class MeshOut(BaseModel):
    name: str = ""
    vertices: list[list[float]]
    triangles: list[list[int]]


class KinematicsResponse(BaseModel):
    robot: str
    geometries: list[str] = Field(description="the robot's collision geometries, in order")
    links: list[str] = Field(description="the link each geometry belongs to")
    placements: list[list[list[float]]] = Field(
        description="per configuration, per geometry: [x, y, z, qx, qy, qz, qw] in the base "
                    "frame")
    ee: list[list[float]] = Field(description="end-effector position per configuration, m")
    robot_meshes: list[MeshOut] | None = Field(None, description="each geometry in its own "
                                                                 "frame (with geometry: true)")
    obstacle_meshes: list[MeshOut] | None = Field(None, description="in the base frame")


class PieceOut(BaseModel):
    u0: float
    u1: float
    degree: int
    chebyshev: list[list[float]] = Field(description="coefficients (degree+1, d) in "
                                                     "t = 2 (u - u0) / (u1 - u0) - 1")


class SmoothResponse(BaseModel):
    degrees: list[int]
    max_deviation: float
    bound: float = Field(description="0.5 sqrt(d) step")
    pieces: list[PieceOut]
    u: list[float] = Field(description="node index of each curve point, 0 .. n-1")
    curve: list[list[float]]
