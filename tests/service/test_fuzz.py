"""Property-based requests from the service's own OpenAPI document (schemathesis), a bounded
number per operation, against a real server: no 5xx but a job stopped at its own deadline,
every answer matching its declared status, media type, headers and schema.

Two of schemathesis's checks are replaced: a 5xx is a failure unless it is the declared
``504 planning_timeout`` of a job given a tiny ``timeout_s``; and a schema-valid request may
still be refused (422) for what a schema cannot state: a unit quaternion, one value per joint
of the chosen robot, a reachable goal, a well-formed URDF."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error, positive_data_acceptance

from tests.service.server import REPO, Server

schema = schemathesis.openapi.from_dict(json.loads((REPO / "openapi.json").read_text()))


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    # A 5 s job limit: a plan's default deadline is 5 s and its search 2.5 s, so a generated
    # goal the arm cannot reach costs seconds, not the default 30.
    with Server(tmp_path_factory.mktemp("fuzz"), REACHPLAN_WORKERS="2",
                REACHPLAN_JOB_TIMEOUT_S="5") as s:
        yield s


@schema.parametrize()
@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_answers_conform_to_the_document(case: schemathesis.Case, server: Server) -> None:
    response = case.call(base_url=server.url, timeout=60)
    case.validate_response(response, excluded_checks=[not_a_server_error,
                                                      positive_data_acceptance])
    if response.status_code >= 500:
        assert response.json()["error"]["code"] == "planning_timeout", response.text
