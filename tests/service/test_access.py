"""Access control (API keys), the robot store's quotas and removing an upload, on a real server
on 127.0.0.1 with a real HTTP client."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from service.errors import CODES
from service.schemas import ErrorResponse
from service.settings import Settings
from tests.robots_planar import planar_urdf, two_link_urdf
from tests.service.server import Server

KEY_A = "alpha-0123456789abcdef"
KEY_B = "bravo-0123456789abcdef"
KEY_FILE = "from-a-file-0123456789"


def stored_files(data_dir: Path) -> list[str]:
    return sorted(str(p.relative_to(data_dir)) for p in data_dir.rglob("*")
                  if p.is_file() and not p.name.endswith(".log"))


def error(response: httpx.Response, status: int, code: str) -> dict:
    assert response.status_code == status, response.text
    body = ErrorResponse.model_validate(response.json()).error
    assert body.code == code and CODES[code].status == status
    return response.json()["error"]


@pytest.fixture(scope="module")
def keyed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data = tmp_path_factory.mktemp("keyed")
    keys = data / "keys.txt"
    keys.write_text(f"# one key a line\n\n{KEY_FILE}\n")
    with Server(data, REACHPLAN_WORKERS="1", REACHPLAN_LOG_LEVEL="info",
                REACHPLAN_API_KEYS=f"{KEY_A}, {KEY_B}",
                REACHPLAN_API_KEYS_FILE=str(keys)) as server:
        yield server


class TestKeys:
    def test_without_a_key_or_with_a_wrong_one_the_answer_is_401(self, keyed: Server) -> None:
        for headers in ({}, {"Authorization": "Bearer not-a-key-at-all-000"},
                        {"Authorization": f"Basic {KEY_A}"}, {"Authorization": KEY_A}):
            for method, path in (("GET", "/v1/robots"), ("GET", "/v1/robots/panda"),
                                 ("POST", "/v1/plans"), ("POST", "/v1/robots"),
                                 ("DELETE", "/v1/robots/panda")):
                response = keyed.client.request(method, path, headers=headers,
                                                json={} if method == "POST" else None)
                body = error(response, 401, "unauthorized")
                assert response.headers["WWW-Authenticate"] == "Bearer"
                assert body["field"] == "Authorization"

    def test_every_configured_key_opens_the_api(self, keyed: Server) -> None:
        for key in (KEY_A, KEY_B, KEY_FILE):
            response = keyed.client.get("/v1/robots/panda",
                                        headers={"Authorization": f"Bearer {key}"})
            assert response.status_code == 200, response.text
        plan = keyed.client.post("/v1/plans", headers={"Authorization": f"Bearer {KEY_A}"},
                                 json={"goal": {"position": [0.4, 0.2, 0.5]}})
        assert plan.status_code == 200, plan.text

    def test_health_docs_and_the_viewer_page_stay_open(self, keyed: Server) -> None:
        for path in ("/healthz", "/readyz", "/docs", "/openapi.json", "/viewer",
                     "/viewer/viewer.js"):
            assert keyed.client.get(path).status_code == 200, path

    def test_the_document_declares_the_scheme_and_the_log_never_shows_a_key(
            self, keyed: Server) -> None:
        document = keyed.client.get("/openapi.json").json()
        schemes = document["components"]["securitySchemes"]
        assert any(s["type"] == "http" and s["scheme"] == "bearer" for s in schemes.values())
        # Required here (keys are set); a service without keys declares it optional.
        assert {} not in document["paths"]["/v1/plans"]["post"]["security"]
        assert "401" in document["paths"]["/v1/plans"]["post"]["responses"]
        log = keyed.log.read_text()
        assert "3 configured" in log
        for key in (KEY_A, KEY_B, KEY_FILE):
            assert key not in log


def test_without_keys_the_api_is_open_and_the_log_says_so(tmp_path: Path) -> None:
    with Server(tmp_path, REACHPLAN_WORKERS="1", REACHPLAN_LOG_LEVEL="info") as server:
        assert server.client.get("/v1/robots/panda").status_code == 200
    assert "none configured" in server.log.read_text()


def test_bad_key_settings_are_refused_naming_the_variable(tmp_path: Path) -> None:
    with pytest.raises(Exception) as err:
        Settings.from_env({"REACHPLAN_API_KEYS": "short"})
    assert getattr(err.value, "field", None) == "REACHPLAN_API_KEYS"
    with pytest.raises(Exception) as err:
        Settings.from_env({"REACHPLAN_API_KEYS_FILE": str(tmp_path / "missing")})
    assert getattr(err.value, "field", None) == "REACHPLAN_API_KEYS_FILE"
    settings = Settings.from_env({"REACHPLAN_API_KEYS": f"{KEY_A},{KEY_A}, ,{KEY_B}"})
    assert settings.api_keys == (KEY_A, KEY_B) and KEY_A not in repr(settings)


def upload(server: Server, urdf: str) -> httpx.Response:
    return server.client.post("/v1/robots", json={"urdf": urdf, "ee_frame": "tip"})


class TestStore:
    def test_the_count_quota_refuses_and_stores_nothing(self, tmp_path: Path) -> None:
        with Server(tmp_path, REACHPLAN_WORKERS="1", REACHPLAN_MAX_STORED_ROBOTS="1") as server:
            first = upload(server, two_link_urdf())
            assert first.status_code == 201, first.text
            before = stored_files(tmp_path)
            body = error(upload(server, planar_urdf()), 507, "storage_full")
            assert "REACHPLAN_MAX_STORED_ROBOTS" in body["message"]
            assert stored_files(tmp_path) == before
            # The same robot again is no new one: it is answered.
            assert upload(server, two_link_urdf()).status_code == 201
            # Removing one makes room.
            assert server.client.delete(f"/v1/robots/{first.json()['id']}").status_code == 204
            assert upload(server, planar_urdf()).status_code == 201

    def test_the_size_quota_refuses_and_stores_nothing(self, tmp_path: Path) -> None:
        with Server(tmp_path, REACHPLAN_WORKERS="1", REACHPLAN_MAX_STORED_MB="1") as server:
            small = upload(server, two_link_urdf())
            assert small.status_code == 201
            before = stored_files(tmp_path)
            # A URDF padded with a comment to 1.5 MB.
            big = planar_urdf().replace("<robot", "<!-- " + "x" * 1_500_000 + " -->\n<robot")
            body = error(upload(server, big), 507, "storage_full")
            assert "REACHPLAN_MAX_STORED_MB" in body["message"]
            assert stored_files(tmp_path) == before

    def test_delete_removes_an_upload_everywhere_and_keeps_the_built_ins(
            self, tmp_path: Path) -> None:
        with Server(tmp_path, REACHPLAN_WORKERS="2") as server:
            robot_id = upload(server, two_link_urdf()).json()["id"]
            body = {"robot": robot_id, "goal": {"position": [0.0, 0.9, 0.0]},
                    "acceleration_limit": [2.0, 2.0]}
            # A plan builds it in a worker; the server describes it.
            assert server.client.post("/v1/plans", json=body).status_code == 200
            assert server.client.get(f"/v1/robots/{robot_id}").status_code == 200
            assert server.client.delete(f"/v1/robots/{robot_id}").status_code == 204
            assert not [f for f in stored_files(tmp_path) if not f.startswith(".")]
            for _ in range(3):  # whichever worker answers, the robot is gone
                error(server.client.post("/v1/plans", json=body), 404, "unknown_robot")
            error(server.client.get(f"/v1/robots/{robot_id}"), 404, "unknown_robot")
            assert robot_id not in server.client.get("/v1/robots").json()["uploaded"]
            error(server.client.delete(f"/v1/robots/{robot_id}"), 404, "unknown_robot")
            error(server.client.delete("/v1/robots/sha256:" + "0" * 64), 404, "unknown_robot")
            error(server.client.delete("/v1/robots/panda"), 409, "builtin_robot")
            assert server.client.get("/v1/robots/panda").status_code == 200
            assert os.path.isdir(tmp_path)
