"""End to end: a real server (``reachplan serve``) on 127.0.0.1, a real HTTP client, every
endpoint, and the answers checked independently of the service's own verification."""

from __future__ import annotations

import base64
import csv
import io
import json
import math
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from core.benchmarks import MbmProblem, obstacle_from_dict
from core.collision import CollisionWorld
from core.model.kinematics import tool_rotation
from core.model.orientation import Orientation
from core.model.robot import Robot
from core.model.scene import Pose, Sphere, obstacle_to_dict
from service.app import ROS_TRAJECTORY
from service.schemas import (
    CollisionResponse,
    ErrorResponse,
    PlanResponse,
    RobotInfo,
    RobotList,
    RobotUploaded,
    SmoothResponse,
)
from tests.robots.test_custom import panda_mesh_bytes
from tests.robots_planar import planar_urdf, two_link_urdf
from tests.service.server import REPO, Server

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    with Server(tmp_path_factory.mktemp("data"), REACHPLAN_WORKERS="2") as s:
        yield s


def obstacle_json(problem: MbmProblem) -> list[dict]:
    return [obstacle_to_dict(ob) for ob in problem.obstacles]


# The message definitions (ROS 2), field by field: type and name.
ROS_MESSAGES = {
    "trajectory_msgs/JointTrajectory": """
        std_msgs/Header header
        string[] joint_names
        trajectory_msgs/JointTrajectoryPoint[] points""",
    "trajectory_msgs/JointTrajectoryPoint": """
        float64[] positions
        float64[] velocities
        float64[] accelerations
        float64[] effort
        builtin_interfaces/Duration time_from_start""",
    "std_msgs/Header": """
        builtin_interfaces/Time stamp
        string frame_id""",
    "builtin_interfaces/Time": """
        int32 sec
        uint32 nanosec""",
    "builtin_interfaces/Duration": """
        int32 sec
        uint32 nanosec""",
}


def check_message(value: object, kind: str) -> None:
    """``value`` is the JSON of a message of type ``kind``: exactly its fields, each of its
    type (arrays element by element, nested messages recursively)."""
    if kind.endswith("[]"):
        assert isinstance(value, list), (kind, value)
        for item in value:
            check_message(item, kind[:-2])
        return
    scalar = {"float64": (float, int), "string": (str,), "int32": (int,), "uint32": (int,)}
    if kind in scalar:
        assert isinstance(value, scalar[kind]) and not isinstance(value, bool), (kind, value)
        if kind == "int32":
            assert -2**31 <= value < 2**31  # type: ignore[operator]
        if kind == "uint32":
            assert 0 <= value < 2**32  # type: ignore[operator]
        return
    fields = [line.split() for line in ROS_MESSAGES[kind].strip().splitlines()]
    assert isinstance(value, dict) and set(value) == {name for _, name in fields}, (kind, value)
    for field_type, name in fields:
        check_message(value[name], field_type)


FETCH = REPO / "bench" / "fetch"


def fetch_upload() -> dict:
    """The Fetch's URDF, SRDF and collision meshes as its authors wrote them, as an upload."""
    root = FETCH / "robot"
    return {"urdf": (root / "fetch.urdf").read_text(), "srdf": (root / "fetch.srdf").read_text(),
            "meshes": {f"meshes/{p.name}": base64.b64encode(p.read_bytes()).decode()
                       for p in sorted((root / "meshes").iterdir())}}


def plan_body(problem: MbmProblem, **extra) -> dict:
    return {"robot": "panda", "start": problem.start.tolist(),
            "goal": {"position": problem.goal_point.tolist(), "tolerance_m": 0.01},
            "obstacles": obstacle_json(problem), **extra}


def error_of(response, status: int, code: str, field: str | None = "<any>") -> dict:
    assert response.status_code == status, response.text
    error = ErrorResponse.model_validate(response.json()).error
    assert error.code == code, response.text
    if field != "<any>":
        assert error.field == field, response.text
    return response.json()["error"]


class TestOperations:
    def test_health_and_readiness(self, server: Server) -> None:
        assert server.client.get("/healthz").json() == {"status": "alive"}
        ready = server.client.get("/readyz")
        assert ready.status_code == 200 and ready.json()["workers"] == 2

    def test_docs_and_openapi_are_served_without_internet(self, server: Server) -> None:
        for page in ("/docs", "/redoc"):
            html = server.client.get(page)
            assert html.status_code == 200
            assert "cdn" not in html.text.lower() and "https://" not in html.text
        for asset in re.findall(r'(?:src|href)="(/[^"]+)"', server.client.get("/docs").text):
            assert server.client.get(asset).status_code == 200, asset
        spec = server.client.get("/openapi.json").json()
        assert "/v1/plans" in spec["paths"]

    def test_unknown_route_and_method(self, server: Server) -> None:
        error_of(server.client.get("/v1/nothing"), 404, "not_found")
        error_of(server.client.delete("/v1/plans"), 405, "method_not_allowed")


class TestRobots:
    def test_list_has_the_builtin_arms(self, server: Server, panda: Robot) -> None:
        answer = RobotList.model_validate(server.client.get("/v1/robots").json())
        names = [r.name for r in answer.robots]
        assert names == ["panda", "ur10", "ur5", "xarm7"]
        info = answer.robots[0]
        assert info.joint_names == list(panda.joint_names) and info.ee_frame == "panda_hand_tcp"
        assert np.allclose(info.reference, panda.reference)
        assert np.allclose(info.velocity_limit, panda.velocity_limit)
        assert info.jerk_limit is not None and np.allclose(info.jerk_limit, panda.jerk_limit)
        assert answer.robots[2].jerk_limit is None  # no published figure for the UR5

    def test_one_robot_and_an_unknown_one(self, server: Server) -> None:
        info = RobotInfo.model_validate(server.client.get("/v1/robots/ur5").json())
        assert info.dof == 6 and info.ee_frame == "tool0"
        error_of(server.client.get("/v1/robots/r2d2"), 404, "unknown_robot", "robot")

    def test_upload_with_a_mesh_then_plan_and_check_with_it(self, server: Server) -> None:
        base = '<mesh filename="package://planar/meshes/link.stl"/>'
        body = {"urdf": planar_urdf(base_geometry=base), "ee_frame": "tip",
                "meshes": {"meshes/link.stl": base64.b64encode(panda_mesh_bytes()).decode()}}
        first = server.client.post("/v1/robots", json=body)
        assert first.status_code == 201, first.text
        uploaded = RobotUploaded.model_validate(first.json())
        assert uploaded.id.startswith("sha256:") and uploaded.robot.dof == 3
        # Content-addressed: the same upload, the same id; listed and described by id.
        assert server.client.post("/v1/robots", json=body).json()["id"] == uploaded.id
        assert uploaded.id in server.client.get("/v1/robots").json()["uploaded"]
        assert server.client.get(f"/v1/robots/{uploaded.id}").json()["joint_names"] == [
            "j1", "j2", "j3"]
        # Usable wherever a robot name is (a worker that never saw the upload finds it on
        # disk): two plans so both workers serve one.
        for goal in ([0.3, 0.7, 0.0], [0.2, -0.7, 0.0]):
            plan = server.client.post("/v1/plans", json={
                "robot": uploaded.id, "goal": {"position": goal},
                "acceleration_limit": [2.0, 2.0, 2.0]})
            assert plan.status_code == 200, plan.text
            answer = PlanResponse.model_validate(plan.json())
            assert answer.metrics.end_effector_error_m <= 0.01
        check = server.client.post("/v1/collisions", json={
            "robot": uploaded.id, "configurations": [[0.0, 0.0, 0.0], [0.0, 3.0, 3.0]]})
        assert [r["free"] for r in check.json()["results"]] == [True, False]

    def test_the_fetch_as_its_authors_wrote_it_uploads_with_warnings_and_plans(
            self, server: Server) -> None:
        """The Fetch's URDF, meshes and SRDF untouched: its SRDF names 87 links this URDF
        lacks, which are skipped (as MoveIt skips them) and listed; with its acceleration
        limits given once, in a joint_limits.yaml, the robot then plans without them."""
        joints = json.loads((FETCH / "table_pick.json").read_text())["joints"]
        limits = "joint_limits:\n" + "".join(
            f"  {j}:\n    has_acceleration_limits: true\n"
            f"    max_acceleration: {0.5 if j.startswith('torso') else 2.0}\n" for j in joints)
        response = server.client.post("/v1/robots", json=fetch_upload() | {
            "ee_frame": "gripper_link", "joint_limits": limits})
        assert response.status_code == 201, response.text
        uploaded = RobotUploaded.model_validate(response.json())
        assert len(uploaded.warnings) == 87 == len(uploaded.robot.warnings)
        first = uploaded.warnings[0]
        assert first.field == "srdf.disable_collisions[1]" and "bellows_link2" in first.message
        described = server.client.get(f"/v1/robots/{uploaded.id}").json()
        assert described["warnings"] == [w.model_dump() for w in uploaded.warnings]
        assert described["dof"] == 8 and described["joint_kinds"][0] == "prismatic"
        assert described["acceleration_limit"] == [0.5] + [2.0] * 7
        problem = json.loads((FETCH / "table_pick.json").read_text())["problems"][0]
        body = {"robot": uploaded.id, "start": problem["start"],
                "goal": {"position": problem["goal_points"][0]},
                "obstacles": [obstacle_to_dict(obstacle_from_dict(o))
                              for o in problem["obstacles"]]}
        plan = server.client.post("/v1/plans", json=body)
        assert plan.status_code == 200, plan.text
        assert plan.json()["verification"]["limits_ok"]
        ros = server.client.post("/v1/plans", json=body, headers={"Accept": ROS_TRAJECTORY})
        assert ros.status_code == 200, ros.text
        message = ros.json()
        check_message(message, "trajectory_msgs/JointTrajectory")
        assert message["header"]["frame_id"] == "base_link"
        assert message["joint_names"] == described["joint_names"]
        assert message["points"][-1]["positions"] == plan.json()["table"]["q"][-1]

    def test_an_srdf_group_picks_the_planning_joints_and_the_end_effector(
            self, server: Server) -> None:
        body = fetch_upload()
        response = server.client.post("/v1/robots", json=body | {"group": "arm_with_torso"})
        assert response.status_code == 201, response.text
        robot = response.json()["robot"]
        assert robot["joint_names"][0] == "torso_lift_joint" and robot["dof"] == 8
        assert robot["ee_frame"] == "wrist_roll_link"  # the SRDF end effector's parent link
        assert robot["groups"]["arm"] == robot["joint_names"][1:]
        arm = server.client.post("/v1/robots", json=body | {"group": "arm",
                                                            "ee_frame": "gripper_link"})
        assert arm.json()["robot"]["dof"] == 7 and arm.json()["robot"]["ee_frame"] == (
            "gripper_link")
        for group in ("nope", "gripper"):  # unknown; no movable joint in this URDF
            error = error_of(server.client.post("/v1/robots", json=body | {"group": group}),
                             422, "invalid_robot", "group")
            assert group in error["message"]
        error_of(server.client.post("/v1/robots", json=body | {
            "group": "arm", "planning_joints": ["shoulder_pan_joint"], "ee_frame": "gripper_link"}),
            422, "invalid_robot", "group")
        error_of(server.client.post("/v1/robots", json=body), 422, "invalid_input", "ee_frame")

    def test_a_bad_joint_limits_document_names_the_field(self, server: Server) -> None:
        for limits, field in (
                ("joint_limits: {j1: {has_velocity_limits: true, max_velocity: 3.0}}",
                 "joint_limits.joint_limits.j1.max_velocity"),
                ({"joint_limits": {"jx": {"has_acceleration_limits": True,
                                          "max_acceleration": 1.0}}},
                 "joint_limits.joint_limits.jx"),
                ("joint_limits: {j1: [", "joint_limits")):
            error_of(server.client.post("/v1/robots", json={
                "urdf": planar_urdf(), "ee_frame": "tip", "joint_limits": limits}),
                422, "invalid_robot", field)

    def test_a_continuous_joint_without_a_limit_takes_its_rates_from_joint_limits(
            self, server: Server) -> None:
        """Over HTTP: refused naming the joint's limit while nothing gives its velocity and
        effort, registered and planned with once joint_limits gives them."""
        urdf = planar_urdf(joint3="continuous").replace(
            '<limit velocity="2.0" effort="10"/>', "")
        error = error_of(server.client.post("/v1/robots", json={
            "urdf": urdf, "ee_frame": "tip"}), 422, "invalid_robot", "urdf.joint[j3].limit")
        assert "max_effort" in error["message"]
        limits = ("joint_limits:\n"
                  "  j3: {has_velocity_limits: true, max_velocity: 1.5, "
                  "has_effort_limits: true, max_effort: 8.0}\n"
                  + "".join(f"  j{k}: {{has_acceleration_limits: true, max_acceleration: 3.0}}\n"
                            for k in (1, 2)))
        limits = limits.replace("  j3: {", "  j3: {has_acceleration_limits: true, "
                                "max_acceleration: 3.0, ")
        response = server.client.post("/v1/robots", json={
            "urdf": urdf, "ee_frame": "tip", "joint_limits": limits})
        assert response.status_code in (200, 201), response.text
        robot_id = response.json()["id"]
        described = server.client.get(f"/v1/robots/{robot_id}").json()
        assert described["effort_limit"] == [20.0, 15.0, 8.0]
        assert described["velocity_limit"][2] == 1.5
        plan = server.client.post("/v1/plans", json={
            "robot": robot_id, "goal": {"position": [0.3, 0.7, 0.0]}})
        assert plan.status_code == 200, plan.text
        assert plan.json()["status"] == "solved"

    def test_an_uploaded_robot_needs_acceleration_limits_to_plan(self, server: Server) -> None:
        robot_id = server.client.post("/v1/robots", json={
            "urdf": planar_urdf(), "ee_frame": "tip"}).json()["id"]
        error_of(server.client.post("/v1/plans", json={
            "robot": robot_id, "goal": {"position": [0.3, 0.7, 0.0]}}),
            422, "invalid_input", "acceleration_limit")

    def test_bad_uploads_name_their_field(self, server: Server) -> None:
        error_of(server.client.post("/v1/robots", json={
            "urdf": planar_urdf(base_geometry='<sphere radius="nan"/>'), "ee_frame": "tip"}),
            422, "invalid_robot", "urdf.link[base].collision[0].geometry.sphere.radius")
        error_of(server.client.post("/v1/robots", json={
            "urdf": planar_urdf(), "ee_frame": "nowhere"}), 422, "invalid_robot", "ee_frame")
        error_of(server.client.post("/v1/robots", json={
            "urdf": planar_urdf(), "ee_frame": "tip", "meshes": {"a.stl": "%%%"}}),
            422, "invalid_input", "meshes['a.stl']")
        deep = "".join(f'<link name="l{i}"/>' for i in range(401))
        deep += "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/>'
                        f'<child link="l{i + 1}"/></joint>' for i in range(400))
        error = error_of(server.client.post("/v1/robots", json={
            "urdf": f'<robot name="deep">{deep}</robot>', "ee_frame": "l400"}),
            422, "too_large")
        assert error["field"].startswith("urdf")


@pytest.fixture(scope="module")
def answer(server: Server, mbm: dict[str, list[MbmProblem]]) -> dict:
    problem = mbm["table_pick"][0]
    response = server.client.post("/v1/plans", json=plan_body(problem))
    assert response.status_code == 200, response.text
    return {"problem": problem, "json": response.json()}


class TestPlans:
    def test_a_motionbenchmaker_problem_gives_a_table_that_holds(
            self, answer: dict, panda: Robot) -> None:
        problem: MbmProblem = answer["problem"]
        plan = PlanResponse.model_validate(answer["json"])
        t = np.array(plan.table.t)
        q, qd, qdd = (np.array(getattr(plan.table, k)) for k in ("q", "qd", "qdd"))
        tau = np.array(plan.table.tau)
        assert plan.joint_names == list(panda.joint_names)
        assert q.shape == (len(t), 7) and tau.shape == q.shape
        assert t[0] == 0.0 and np.all(np.diff(t) > 0)
        assert np.allclose(q[0], problem.start, atol=1e-9)
        assert np.allclose(plan.waypoints[0], problem.start, atol=1e-9)
        assert np.allclose(qd[[0, -1]], 0.0, atol=1e-9)
        # Ends within tolerance of the goal point, by our own forward kinematics.
        error = np.linalg.norm(panda.ee_position(q[-1]) - problem.goal_point)
        assert error <= 0.01 + 1e-9
        assert abs(error - plan.metrics.end_effector_error_m) < 2e-3
        # Limits, from the robot's own description.
        assert np.all(q >= panda.lower - 1e-9) and np.all(q <= panda.upper + 1e-9)
        assert np.all(np.abs(qd) <= panda.velocity_limit * (1 + 1e-6))
        assert np.all(np.abs(qdd) <= panda.acceleration_limit * (1 + 1e-6))
        assert np.all(np.abs(tau) <= panda.effort_limit * (1 + 1e-6))
        # Franka's jerk limits, as the rows meet them; acceleration exactly zero at both ends.
        jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]
        assert np.all(np.abs(jerk) <= panda.jerk_limit * (1 + 1e-6))
        assert np.all(qdd[[0, -1]] == 0.0)
        assert plan.verification.worst_jerk_ratio is not None
        assert max(plan.verification.worst_jerk_ratio) <= 1.0
        assert plan.metrics.duration_s == pytest.approx(t[-1])
        assert plan.metrics.energy_j > 0 and plan.metrics.expanded > 0
        assert plan.smoothing.bound_rad > 0 and plan.verification.collision_free

    def test_the_table_is_collision_free_by_an_independent_check(
            self, answer: dict, panda: Robot) -> None:
        """Coal's distance query on every row (not the collision query the service used),
        and the self pairs on rows and midpoints."""
        problem: MbmProblem = answer["problem"]
        q = np.array(answer["json"]["table"]["q"])
        world = CollisionWorld(panda, problem.obstacles)
        self_only = CollisionWorld(panda)
        mid = 0.5 * (q[1:] + q[:-1])
        assert min(world.clearance(x) for x in q) > 0.0
        assert all(self_only.is_free(x) for x in np.vstack([q, mid]))

    def test_csv_is_the_same_table(self, server: Server, answer: dict) -> None:
        problem = answer["problem"]
        response = server.client.post("/v1/plans", json=plan_body(problem),
                                      headers={"Accept": "text/csv"})
        assert response.status_code == 200
        assert response.headers["content-type"].startswith("text/csv")
        rows = list(csv.reader(io.StringIO(response.text)))
        names = answer["json"]["joint_names"]
        assert rows[0] == ["t"] + [f"{k}.{n}" for k in ("q", "qd", "qdd", "tau")
                                   for n in names]
        data = np.array(rows[1:], dtype=float)
        table = answer["json"]["table"]
        assert np.array_equal(data[:, 0], table["t"])  # deterministic and lossless
        assert np.array_equal(data[:, 1:8], table["q"])
        assert np.array_equal(data[:, 22:29], table["tau"])

    def test_the_table_as_a_ros_joint_trajectory(self, server: Server, answer: dict) -> None:
        """Field by field against the message definitions (ROS 2: trajectory_msgs,
        std_msgs/Header, builtin_interfaces/Time and Duration), by Accept and by ?format."""
        problem = answer["problem"]
        by_header = server.client.post("/v1/plans", json=plan_body(problem),
                                       headers={"Accept": ROS_TRAJECTORY})
        assert by_header.status_code == 200, by_header.text
        assert by_header.headers["content-type"].startswith(ROS_TRAJECTORY)
        by_query = server.client.post("/v1/plans?format=joint_trajectory", json=plan_body(problem))
        assert by_query.json() == by_header.json()
        message = by_header.json()
        table, names = answer["json"]["table"], answer["json"]["joint_names"]
        check_message(message, "trajectory_msgs/JointTrajectory")
        assert message["header"]["frame_id"] == "panda_link0"
        assert message["joint_names"] == names and len(message["points"]) == len(table["t"])
        for i, point in enumerate(message["points"]):
            for field, key in (("positions", "q"), ("velocities", "qd"),
                               ("accelerations", "qdd"), ("effort", "tau")):
                assert point[field] == table[key][i]
            stamp = point["time_from_start"]
            assert stamp["sec"] + stamp["nanosec"] * 1e-9 == pytest.approx(table["t"][i],
                                                                         abs=1e-9)
        error_of(server.client.post("/v1/plans?format=yaml", json=plan_body(problem)),
                 422, "invalid_input", "query.format")
        csv_text = server.client.post("/v1/plans?format=csv", json=plan_body(problem)).text
        assert csv_text.startswith("t,q.panda_joint1")

    def test_time_criterion_and_defaults(self, server: Server) -> None:
        """No start (the reference posture), no obstacles, the time criterion."""
        response = server.client.post("/v1/plans", json={
            "goal": {"position": [0.4, 0.2, 0.5]}, "criterion": "time", "weight": 0.3})
        plan = PlanResponse.model_validate(response.json())
        assert plan.metrics.cost_unit == "s"
        assert plan.verification.min_clearance_m is None  # no obstacles

    def test_the_answer_proves_the_position_limits_and_keeps_a_margin(
            self, server: Server, answer: dict, panda: Robot,
            mbm: dict[str, list[MbmProblem]]) -> None:
        check = answer["json"]["verification"]
        q = np.array(answer["json"]["table"]["q"])
        assert len(check["worst_position_ratio"]) == 7
        assert max(check["worst_position_ratio"]) <= 1.0 and check["limits_ok"]
        assert check["min_position_margin_rad"] == pytest.approx(
            float(np.min(np.minimum(q - panda.lower, panda.upper - q))))
        # table_pick #9 runs into a limit; asked for 0.05 rad, the table keeps them.
        problem = next(p for p in mbm["table_pick"] if p.index == 9)
        plain = server.client.post("/v1/plans", json=plan_body(problem)).json()
        assert plain["verification"]["min_position_margin_rad"] < 0.01
        kept = server.client.post("/v1/plans", json=plan_body(problem,
                                                             position_margin_rad=0.05))
        assert kept.status_code == 200, kept.text
        q = np.array(kept.json()["table"]["q"])
        assert np.all(q >= panda.lower + 0.05 - 1e-9) and np.all(q <= panda.upper - 0.05 + 1e-9)
        assert kept.json()["verification"]["min_position_margin_rad"] >= 0.05 - 1e-9
        for bad in (-0.01, 1.5):
            error_of(server.client.post("/v1/plans", json=plan_body(
                problem, position_margin_rad=bad)), 422, "invalid_input", "position_margin_rad")

    def test_failed_plans_are_clear_outcomes(self, server: Server,
                                              mbm: dict[str, list[MbmProblem]]) -> None:
        problem = mbm["bookshelf_small"][3]
        error = error_of(server.client.post("/v1/plans", json=plan_body(
            problem, max_expansions=1)), 422, "budget_exhausted", None)
        assert error["details"]["expanded"] >= 1
        error_of(server.client.post("/v1/plans", json={"goal": {"position": [3.0, 0, 0]}}),
                 422, "goal_unreachable", "goal.position")
        start = problem.start.copy()
        start[3] = 0.0  # outside [-3.07, -0.07]
        error_of(server.client.post("/v1/plans", json=plan_body(problem) | {
            "start": start.tolist()}), 422, "start_invalid", "start")
        # A start in contact: the details name the pair.
        error = error_of(server.client.post("/v1/plans", json={
            "goal": {"position": [0.4, 0.0, 0.4]},
            "obstacles": [{"type": "sphere", "radius": 0.1, "position": [0.3, 0.0, 0.5]}]}),
            422, "start_invalid", "start")
        assert {p["kind"] for p in error["details"]["colliding_pairs"]} == {"environment"}

    def test_a_full_pose_and_an_axis_goal_end_turned_as_asked(
            self, server: Server, mbm: dict[str, list[MbmProblem]], panda: Robot) -> None:
        problem = mbm["box"][1]
        raw = json.loads((REPO / "bench" / "mbm" / "box.json").read_text())["problems"][1]
        quat = raw["goal_quats_xyzw_panda_hand_tcp"][0]
        goal = {"position": problem.goal_point.tolist(), "tolerance_m": 0.01}
        cases = [({"orientation": quat, "angle_tolerance_rad": 0.02},
                  Orientation.pose(quat, 0.02)),
                 ({"axis": {"tool": [0, 0, 1], "direction": [0, 0, -1],
                            "angle_tolerance_rad": 0.0873}},
                  Orientation.axis([0, 0, 1], [0, 0, -1], 0.0873))]
        for extra, orientation in cases:
            response = server.client.post("/v1/plans", json=plan_body(problem) | {
                "goal": goal | extra})
            assert response.status_code == 200, response.text
            plan = PlanResponse.model_validate(response.json())
            q_end = np.array(plan.table.q[-1])
            # Our own forward kinematics on the table's last row, not the service's figure.
            angle = orientation.error(tool_rotation(panda, q_end))
            assert angle <= orientation.tolerance_rad
            assert plan.metrics.end_effector_angle_error_rad == pytest.approx(angle, abs=1e-6)
            assert np.linalg.norm(panda.ee_position(q_end) - problem.goal_point) <= 0.01
            assert plan.verification.collision_free and plan.verification.limits_ok
        # A point goal reports no angle.
        point = server.client.post("/v1/plans", json=plan_body(problem)).json()
        assert point["metrics"]["end_effector_angle_error_rad"] is None

    def test_an_orientation_no_configuration_takes_is_unreachable(self, server: Server) -> None:
        robot_id = server.client.post("/v1/robots", json={
            "urdf": two_link_urdf(), "ee_frame": "tip"}).json()["id"]
        body = {"robot": robot_id, "acceleration_limit": [2.0, 2.0]}
        tilted = [math.sin(0.25), 0.0, 0.0, math.cos(0.25)]  # the arm turns about z only
        error = error_of(server.client.post("/v1/plans", json=body | {
            "goal": {"position": [0.6, 0.3, 0.0], "orientation": tilted}}),
            422, "goal_unreachable", "goal.orientation")
        assert "no configuration within the joint limits" in error["message"]
        error_of(server.client.post("/v1/plans", json=body | {
            "goal": {"position": [0.6, 0.3, 0.0],
                     "axis": {"tool": [0, 0, 1], "direction": [1, 0, 0]}}}),
            422, "goal_unreachable", "goal.axis")

    def test_a_control_law_and_its_simulated_loop(self, server: Server,
                                                   mbm: dict[str, list[MbmProblem]],
                                                   panda: Robot) -> None:
        problem = mbm["box"][0]
        plain = server.client.post("/v1/plans", json=plan_body(problem)).json()
        assert "control" not in plain or plain["control"] is None
        body = plan_body(problem, control={
            "law": "computed_torque", "payload_kg": 0.5, "model_error": 0.05,
            "friction": {"viscous": 0.1, "coulomb": [0.2] * 7}, "torque_noise_nm": 0.2,
            "seed": 3}, include=["simulated"])
        response = server.client.post("/v1/plans", json=body)
        assert response.status_code == 200, response.text
        plan = PlanResponse.model_validate(response.json())
        assert plan.control is not None and plan.control.law == "computed_torque"
        sim = plan.control.simulation
        assert sim.collision_free and sim.safe and sim.advice == "" and not sim.saturated
        assert len(plan.control.gains.kp) == 7
        table = plan.control.simulated
        assert table is not None
        q_sim, q = np.array(table.q), np.array(plan.table.q)
        # The simulated rows sit at the table's own times (the last row's aside: the motion
        # ends between two), then the settling rows.
        n = len(plan.table.t) - 1
        assert np.allclose(table.t[:n], plan.table.t[:n], atol=1e-9)
        error = np.max(np.abs(q_sim[:n] - q[:n]))
        assert error == pytest.approx(sim.max_tracking_error_rad, rel=0.5)
        # Our own forward kinematics on the simulated end: the goal still holds.
        assert np.linalg.norm(panda.ee_position(q_sim[-1]) - problem.goal_point) == \
            pytest.approx(sim.end_effector_error_m, abs=1e-9)
        # The same request again: the same simulation (the noise is seeded).
        again = server.client.post("/v1/plans", json=body).json()
        assert again["control"]["simulated"]["q"] == response.json()["control"]["simulated"]["q"]
        # A payload the drives cannot carry: the answer says so and what would fix it.
        heavy = server.client.post("/v1/plans", json=plan_body(problem, control={
            "payload_kg": 25.0, "retime_tries": 0})).json()
        assert heavy["control"]["simulation"]["saturated"]
        assert not heavy["control"]["simulation"]["safe"]
        assert "saturates" in heavy["control"]["simulation"]["advice"]
        assert heavy["control"]["simulated"] is None

    def test_no_path_when_the_arm_is_caged(self, server: Server) -> None:
        """A two-link arm between two walls 2 mm from its sides: no move of any joint is
        free at any step tried, so the lattice is exhausted."""
        robot_id = server.client.post("/v1/robots", json={
            "urdf": two_link_urdf(), "ee_frame": "tip"}).json()["id"]
        walls = [{"type": "box", "size": [0.9, 0.01, 0.2], "position": [0.55, y, 0.0]}
                 for y in (0.032, -0.032)]
        error_of(server.client.post("/v1/plans", json={
            "robot": robot_id, "goal": {"position": [0.0, 0.9, 0.0]}, "obstacles": walls,
            "acceleration_limit": [2.0, 2.0]}), 422, "no_path", None)


class TestBadInput:
    @pytest.mark.parametrize("body, field", [
        ({"goal": {"position": [0.4, 0, 0.4]}, "obstacles": [
            {"type": "box", "size": [0.1, -1, 0.1]}]}, "obstacles[0].size[1]"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "obstacles": [
            {"type": "sphere", "radius": 0.1}, {"type": "cone", "radius": 1}]}, "obstacles[1]"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "obstacles": [
            {"type": "box", "size": [1, 1, 1], "orientation": [0, 0, 0, 2]}]},
         "obstacles[0].orientation"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "obstacles": [
            {"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
             "triangles": [[0, 1, 3]]}]}, "obstacles[0].triangles"),
        ({"goal": {"position": [0.4, 0]}}, "goal.position"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "start": [0, 0, 0]}, "start"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "weight": 1.0}, "weight"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "step_rad": 0.0}, "step_rad"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "timeout_s": 1e6}, "timeout_s"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "sample_period_s": 5}, "sample_period_s"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "velocity_limit": [100.0] * 7},
         "velocity_limit"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "jerk_limit": [1e6] * 7}, "jerk_limit"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "jerk_limit": [100.0] * 6}, "jerk_limit"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "criterion": "fastest"}, "criterion"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "colour": "red"}, "colour"),
        ({}, "goal"),
        # Orientation goals: a non-unit quaternion, a zero axis, tolerances out of range,
        # both kinds at once, a tolerance without the orientation it belongs to.
        ({"goal": {"position": [0.4, 0, 0.4], "orientation": [0, 0, 0, 1.01]}},
         "goal.orientation"),
        ({"goal": {"position": [0.4, 0, 0.4], "orientation": [0, 0, 1]}}, "goal.orientation"),
        ({"goal": {"position": [0.4, 0, 0.4], "orientation": [0, 0, 0, 1],
                   "angle_tolerance_rad": 0.0}}, "goal.angle_tolerance_rad"),
        ({"goal": {"position": [0.4, 0, 0.4], "angle_tolerance_rad": 0.1}},
         "goal.angle_tolerance_rad"),
        ({"goal": {"position": [0.4, 0, 0.4], "axis": {"tool": [0, 0, 0],
                                                       "direction": [0, 0, -1]}}},
         "goal.axis.tool"),
        ({"goal": {"position": [0.4, 0, 0.4], "axis": {"tool": [0, 0, 1],
                                                       "direction": [0, 0, 0]}}},
         "goal.axis.direction"),
        ({"goal": {"position": [0.4, 0, 0.4], "axis": {
            "tool": [0, 0, 1], "direction": [0, 0, -1], "angle_tolerance_rad": 4.0}}},
         "goal.axis.angle_tolerance_rad"),
        ({"goal": {"position": [0.4, 0, 0.4], "axis": {"tool": [0, 0, 1]}}},
         "goal.axis.direction"),
        ({"goal": {"position": [0.4, 0, 0.4], "orientation": [0, 0, 0, 1],
                   "axis": {"tool": [0, 0, 1], "direction": [0, 0, -1]}}}, "goal.axis"),
        # Control: out of range, a bandwidth the rate cannot hold, friction per joint of the
        # wrong length, the simulated table without a control object.
        ({"goal": {"position": [0.4, 0, 0.4]}, "control": {"law": "pid"}}, "control.law"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "control": {"payload_kg": -1}},
         "control.payload_kg"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "control": {"bandwidth_hz": 40,
                                                          "rate_hz": 200}},
         "control.bandwidth_hz"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "control": {"friction": {"viscous": [1, 2]}}},
         "control.friction.viscous"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "include": ["simulated"]}, "include"),
        ({"goal": {"position": [0.4, 0, 0.4]}, "include": ["everything"]}, "include[0]"),
    ])
    def test_each_error_names_its_field(self, server: Server, body: dict, field: str) -> None:
        error_of(server.client.post("/v1/plans", json=body), 422, "invalid_input", field)

    def test_non_finite_numbers_are_refused(self, server: Server) -> None:
        text = '{"goal": {"position": [0.4, NaN, 0.4]}}'
        error_of(server.client.post("/v1/plans", content=text,
                                    headers={"Content-Type": "application/json"}),
                 422, "invalid_input", "goal.position[1]")

    def test_too_large_within_a_valid_body(self, server: Server) -> None:
        cloud = {"type": "points", "points": [[0, 0, 0], [90, 0, 0]], "resolution": 0.001}
        error_of(server.client.post("/v1/plans", json={
            "goal": {"position": [0.4, 0, 0.4]}, "obstacles": [cloud]}),
            422, "too_large", "obstacles[0].resolution")

    def test_body_media_type_and_accept(self, server: Server) -> None:
        error_of(server.client.post("/v1/plans", content="{}",
                                    headers={"Content-Type": "text/plain"}),
                 415, "unsupported_media_type", "Content-Type")
        error_of(server.client.post("/v1/plans", content='{"goal": ',
                                    headers={"Content-Type": "application/json"}),
                 422, "invalid_input", None)
        error_of(server.client.post("/v1/plans", json={"goal": {"position": [0.4, 0, 0.4]}},
                                    headers={"Accept": "image/png"}),
                 406, "not_acceptable", "Accept")


class TestCollisionsAndSmoothing:
    def test_coal_and_point_sweep_agree_on_clear_cases(
            self, server: Server, mbm: dict[str, list[MbmProblem]], panda: Robot) -> None:
        problem = mbm["table_pick"][0]
        ball = {"type": "sphere", "name": "ball", "radius": 0.05,
                "position": panda.ee_position(problem.goal).tolist()}
        body = {"obstacles": [ball],
                "configurations": [problem.start.tolist(), problem.goal.tolist()]}
        coal = CollisionResponse.model_validate(
            server.client.post("/v1/collisions", json=body).json())
        sweep = CollisionResponse.model_validate(server.client.post(
            "/v1/collisions", json=body | {"method": "point_sweep"}).json())
        assert [r.free for r in coal.results] == [True, False]
        assert [r.free for r in sweep.results] == [True, False]
        assert coal.results[0].clearance_m > 0 and coal.results[1].clearance_m is None
        assert {(p.second, p.kind) for p in coal.results[1].pairs} == {("ball", "environment")}
        sphere = Sphere(name="ball", pose=Pose(position=np.array(ball["position"])), radius=0.05)
        expected = CollisionWorld(panda, [sphere]).colliding_pairs(problem.goal)
        assert [(p.first, p.second) for p in coal.results[1].pairs] == [
            (p.first_link, p.second_link) for p in expected]

    def test_collision_request_errors(self, server: Server) -> None:
        error_of(server.client.post("/v1/collisions", json={
            "configurations": [[0.0] * 6]}), 422, "invalid_input", "configurations")
        error_of(server.client.post("/v1/collisions", json={
            "configurations": [[0.0] * 7, [0.0] * 6]}), 422, "invalid_input", "configurations")
        error_of(server.client.post("/v1/collisions", json={
            "configurations": [[0.0] * 7], "method": "point_sweep", "spacing_m": 1.0}),
            422, "invalid_input", "spacing_m")

    def test_smooth_a_3d_grid_path(self, server: Server) -> None:
        r = 0.05
        nodes = np.array([[i * r, (i // 3) * r, 0.0] for i in range(10)])
        answer = SmoothResponse.model_validate(server.client.post("/v1/smooth", json={
            "points": nodes.tolist(), "step": r, "samples": 50}).json())
        curve = np.array(answer.curve)
        assert answer.bound == pytest.approx(0.5 * np.sqrt(3) * r)
        assert answer.max_deviation <= answer.bound
        assert np.allclose(curve[[0, -1]], nodes[[0, -1]], atol=1e-9)
        assert len(curve) == 50 and answer.u[-1] == pytest.approx(9.0)
        error_of(server.client.post("/v1/smooth", json={
            "points": [[0.0, 0.0], [1.0]], "step": 0.1}), 422, "invalid_input", "points")
        error_of(server.client.post("/v1/smooth", json={
            "points": [[0.0], [1.0]], "step": -1}), 422, "invalid_input", "step")


def test_the_committed_example_scene_plans(server: Server) -> None:
    body = json.loads((EXAMPLES / "table_pick.json").read_text())
    assert server.client.post("/v1/plans", json=body).status_code == 200


def test_the_example_client_writes_the_table_as_csv(server: Server, tmp_path: Path) -> None:
    """As a new user would: the script, a scene file, a running server."""
    out = tmp_path / "table.csv"
    done = subprocess.run([sys.executable, str(EXAMPLES / "plan_to_csv.py"),
                           str(EXAMPLES / "table_pick.json"), "--url", server.url,
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    rows = list(csv.reader(out.open()))
    assert rows[0][:2] == ["t", "q.panda_joint1"] and len(rows) > 10
    scene = json.loads((EXAMPLES / "table_pick.json").read_text())
    assert np.allclose(np.array(rows[1][1:8], dtype=float), scene["start"])
    # An error answer is printed with its code and field, and the status is 1.
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(scene | {"weight": 2.0}))
    done = subprocess.run([sys.executable, str(EXAMPLES / "plan_to_csv.py"), str(bad),
                           "--url", server.url, "--out", str(tmp_path / "x.csv")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "invalid_input (field weight)" in done.stderr


def test_the_upload_client_sends_a_robot_folder(server: Server, tmp_path: Path) -> None:
    """examples/upload_robot.py with the Fetch's files as they are: it finds the meshes its
    URDF names (package://meshes/... beside the URDF), uploads them with the SRDF and a
    joint_limits.yaml, prints the id and the warnings; the id plans."""
    root = FETCH / "robot"
    limits = tmp_path / "joint_limits.yaml"
    joints = json.loads((FETCH / "table_pick.json").read_text())["joints"]
    limits.write_text("joint_limits:\n" + "".join(
        f"  {j}: {{has_acceleration_limits: true, max_acceleration: 1.0}}\n" for j in joints))
    done = subprocess.run([sys.executable, str(EXAMPLES / "upload_robot.py"),
                           str(root / "fetch.urdf"), "--srdf", str(root / "fetch.srdf"),
                           "--joint-limits", str(limits), "--group", "arm_with_torso",
                           "--ee-frame", "gripper_link", "--url", server.url],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    robot_id = done.stdout.strip()
    assert robot_id.startswith("sha256:") and done.stderr.count("warning: srdf.") == 87
    info = server.client.get(f"/v1/robots/{robot_id}").json()
    assert info["dof"] == 8 and info["acceleration_limit"] == [1.0] * 8
    problem = json.loads((FETCH / "table_pick.json").read_text())["problems"][0]
    plan = server.client.post("/v1/plans", json={
        "robot": robot_id, "start": problem["start"],
        "goal": {"position": problem["goal_points"][0]},
        "obstacles": [obstacle_to_dict(obstacle_from_dict(o)) for o in problem["obstacles"]]})
    assert plan.status_code == 200, plan.text
    # A package root is tried first, then the URDF's folder; a mesh found nowhere is status 2.
    moved = tmp_path / "pkg"
    moved.mkdir()
    done = subprocess.run([sys.executable, str(EXAMPLES / "upload_robot.py"),
                           str(root / "fetch.urdf"), "--srdf", str(root / "fetch.srdf"),
                           "--ee-frame", "gripper_link", "--package-root", f"meshes={moved}",
                           "--url", server.url],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0  # not there: the URDF's folder still has them
    lone = tmp_path / "lone.urdf"
    lone.write_text((root / "fetch.urdf").read_text())
    done = subprocess.run([sys.executable, str(EXAMPLES / "upload_robot.py"), str(lone),
                           "--ee-frame", "gripper_link", "--url", server.url],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "not found" in done.stderr
    # The service's refusal: code and field printed, status 1.
    done = subprocess.run([sys.executable, str(EXAMPLES / "upload_robot.py"),
                           str(root / "fetch.urdf"), "--ee-frame", "nowhere", "--url", server.url],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "invalid_robot (ee_frame)" in done.stderr
