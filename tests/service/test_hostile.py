"""Every input class known to crash or fool Pinocchio and Coal (and a few more), sent to a real
server: each gets a 4xx with a stable code naming the field, no answer carries a server path or
a library message, and the server goes on serving."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator

import httpx
import pytest

from service.schemas import ErrorResponse
from service.workers import _context
from tests.robots.test_custom import deep_chain
from tests.robots_planar import planar_urdf
from tests.service.server import REPO, Server

GOAL = {"position": [0.4, 0.2, 0.5]}
# Nothing of the server's own: its paths, its libraries, a traceback.
LEAKS = (str(REPO), "/tmp/", "/root", "/home/", "site-packages", "Traceback", "pinocchio",
         "Pinocchio", "coal::", "hpp", "urdfdom", "eigenpy", "boost", "Exception")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("hostile")
    with Server(data, REACHPLAN_WORKERS="2", REACHPLAN_JOB_TIMEOUT_S="10") as s:
        s.data_dir = data  # type: ignore[attr-defined]
        yield s


def refused(server: Server, path: str, body: object, status: int, code: str,
            field: str | None = "<any>", **kwargs) -> dict:
    response = (server.client.post(path, json=body, **kwargs) if not isinstance(body, str)
                else server.client.post(path, content=body,
                                        headers={"Content-Type": "application/json"}))
    assert response.status_code == status, response.text
    error = ErrorResponse.model_validate(response.json()).error
    assert code in ("<any>", error.code), response.text
    assert field in ("<any>", error.field), response.text
    for leak in (*LEAKS, str(server.data_dir)):  # type: ignore[attr-defined]
        assert leak not in response.text, (leak, response.text)
    return response.json()["error"]


def mesh_robot(filename: str) -> dict:
    return {"urdf": planar_urdf(base_geometry=f'<mesh filename="{filename}"/>'),
            "ee_frame": "tip"}


class TestRobotUploads:
    def test_a_chain_deep_enough_to_overflow_the_parser(self, server: Server) -> None:
        error = refused(server, "/v1/robots", {"urdf": deep_chain(5000), "ee_frame": "l5000"},
                        422, "too_large")
        assert error["field"].startswith("urdf")

    @pytest.mark.parametrize("geometry, field", [
        ('<cylinder radius="nan" length="0.1"/>', "geometry.cylinder.radius"),
        ('<box size="0.1 0 0.1"/>', "geometry.box.size"),
        ('<sphere radius="-1"/>', "geometry.sphere.radius"),
    ])
    def test_sizes_that_silently_drop_a_geometry(self, server: Server, geometry: str,
                                                  field: str) -> None:
        error = refused(server, "/v1/robots", {
            "urdf": planar_urdf(base_geometry=geometry), "ee_frame": "tip"}, 422,
            "invalid_robot")
        assert error["field"].endswith(field)

    @pytest.mark.parametrize("old, new, field", [
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', "urdf.joint[j1].axis.xyz"),
        ('lower="-3.1" upper="3.1"', 'lower="1" upper="-1"', "urdf.joint[j1].limit"),
    ])
    def test_joints_the_parser_accepts_wrongly(self, server: Server, old: str, new: str,
                                               field: str) -> None:
        urdf = planar_urdf().replace(old, new, 1)
        assert urdf != planar_urdf()
        refused(server, "/v1/robots", {"urdf": urdf, "ee_frame": "tip"}, 422, "invalid_robot",
                field)

    def test_srdf_that_is_not_xml(self, server: Server) -> None:
        error = refused(server, "/v1/robots", {"urdf": planar_urdf(), "srdf": "<robot><x",
                                               "ee_frame": "tip"}, 422, "invalid_robot")
        assert error["field"].startswith("srdf")

    def test_entity_expansion(self, server: Server) -> None:
        bomb = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
                '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]><robot name="&b;"/>')
        refused(server, "/v1/robots", {"urdf": bomb, "ee_frame": "tip"}, 422, "invalid_robot",
                "urdf")

    def test_mesh_paths_outside_the_upload_give_one_answer(self, server: Server) -> None:
        """Existing and missing files, traversal, absolute and file:// paths: the same message,
        so the answer says nothing of the server's files."""
        answers = {refused(server, "/v1/robots", mesh_robot(name), 422, "invalid_robot")[
            "message"] for name in ("package://planar/../../../../etc/passwd",
                                    "package://planar/../../../../etc/no-such-file",
                                    "/etc/passwd", "/etc/no-such-file", "file:///etc/passwd")}
        assert len(answers) == 1

    def test_a_continuous_joint_is_planned_as_an_angle(self, server: Server) -> None:
        robot_id = server.client.post("/v1/robots", json={
            "urdf": planar_urdf(joint3="continuous"), "ee_frame": "tip"}).json()["id"]
        info = server.client.get(f"/v1/robots/{robot_id}").json()
        assert info["dof"] == 3 and info["upper"][2] is None
        plan = server.client.post("/v1/plans", json={
            "robot": robot_id, "goal": {"position": [0.3, 0.7, 0.0]},
            "acceleration_limit": [2.0, 2.0, 2.0]})
        assert plan.status_code == 200, plan.text
        assert len(plan.json()["table"]["q"][0]) == 3


class TestScenes:
    @pytest.mark.parametrize("obstacle, field", [
        ({"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
          "triangles": [[0, 1, 7]]}, "obstacles[0].triangles"),
        ({"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
          "triangles": [[0, -1, 2]]}, "obstacles[0].triangles"),
        ({"type": "box", "size": [0.1, 0.0, 0.1]}, "obstacles[0].size[1]"),
        ({"type": "sphere", "radius": -0.1}, "obstacles[0].radius"),
        ({"type": "box", "size": [1, 1, 1], "orientation": [0, 0, 0, 0]},
         "obstacles[0].orientation"),
        ({"type": "box", "size": [1, 1, 1], "orientation": [0, 0, 0.5, 0.5]},
         "obstacles[0].orientation"),
        ({"type": "sphere", "radius": 0.1, "position": [1e300, 0, 0]},
         "obstacles[0].position"),
        ({"type": "points", "points": [[0, 0, 0], [99, 0, 0]], "resolution": 0.001},
         "obstacles[0].resolution"),
        ({"type": "cylinder", "radius": "0.1", "length": 1}, "obstacles[0].radius"),
        ({"type": "sphere", "radius": 0.1, "name": "x" * 500}, "obstacles[0].name"),
    ])
    def test_shapes_that_crash_or_never_collide(self, server: Server, obstacle: dict,
                                                field: str) -> None:
        error = refused(server, "/v1/plans", {"goal": GOAL, "obstacles": [obstacle]}, 422,
                        "<any>", field)
        assert error["code"] in ("invalid_input", "too_large")

    def test_nan_vertices(self, server: Server) -> None:
        text = ('{"goal": {"position": [0.4, 0.2, 0.5]}, "obstacles": [{"type": "mesh", '
                '"vertices": [[0, 0, 0], [NaN, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 2]]}]}')
        refused(server, "/v1/plans", text, 422, "invalid_input", "obstacles[0].vertices[1][0]")

    def test_too_many_obstacles(self, server: Server) -> None:
        many = [{"type": "sphere", "radius": 0.01, "position": [5, 5, 5]}] * 1001
        refused(server, "/v1/plans", {"goal": GOAL, "obstacles": many}, 422, "invalid_input",
                "obstacles")

    def test_a_point_sweep_that_would_exhaust_memory(self, server: Server) -> None:
        refused(server, "/v1/collisions", {
            "configurations": [[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]],
            "method": "point_sweep", "spacing_m": 0.001,
            "obstacles": [{"type": "box", "size": [2, 2, 2], "position": [3, 0, 0]}]},
            422, "too_large", "spacing_m")

    def test_deeply_nested_json(self, server: Server) -> None:
        refused(server, "/v1/plans", "[" * 100_000 + "]" * 100_000, 422, "invalid_input")


class TestBudgets:
    def test_a_lattice_too_fine_to_search_ends_at_its_deadline(self, server: Server) -> None:
        """6 DOF at 1 mrad is ~1e19 cells: the search is lazy, so nothing is built up front, and
        the job ends by its own budget or deadline."""
        t0 = time.monotonic()
        response = server.client.post("/v1/plans", json={
            "robot": "ur5", "goal": {"position": [0.3, 0.3, 0.3]}, "step_rad": 0.001,
            "max_expansions": 2_000_000, "timeout_s": 2.0})
        assert time.monotonic() - t0 < 4.0
        assert response.status_code in (200, 422, 504), response.text
        if response.status_code != 200:
            assert response.json()["error"]["code"] in ("budget_exhausted", "no_path",
                                                         "planning_timeout")

    def test_workers_never_fork(self) -> None:
        assert _context().get_start_method() in ("forkserver", "spawn")


def test_the_server_kept_serving(server: Server) -> None:
    """After everything above: ready, every worker alive and never restarted, and a plan."""
    ready = server.client.get("/readyz").json()
    assert ready["status"] == "ready" and ready["jobs"]["crashes"] == 0
    assert server.client.post("/v1/plans", json={"goal": GOAL}).status_code == 200
    assert json.loads(server.client.get("/healthz").text) == {"status": "alive"}
    with pytest.raises(httpx.HTTPStatusError):
        server.client.get("/v1/robots/nowhere").raise_for_status()
