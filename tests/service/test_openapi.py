"""The committed OpenAPI document is the application's, and declares every error answer."""

from __future__ import annotations

import json
from pathlib import Path

from service.app import create_app
from service.errors import CODES
from service.settings import Settings

SPEC = Path(__file__).resolve().parents[2] / "openapi.json"


def test_committed_openapi_matches_the_app() -> None:
    committed = json.loads(SPEC.read_text())
    assert committed == create_app(Settings()).openapi(), (
        "openapi.json is stale: regenerate it with `reachplan openapi > openapi.json`")


def test_every_error_answer_is_declared_with_the_error_body() -> None:
    spec = create_app(Settings()).openapi()
    for path, methods in spec["paths"].items():
        for method, operation in methods.items():
            statuses = {int(s) for s in operation["responses"] if s != "default"}
            if path != "/healthz":
                assert {500, 503} <= statuses, (method, path)
            for status, answer in operation["responses"].items():
                if int(status) >= 400:
                    ref = answer["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ErrorResponse"), (method, path, status)
    declared = " ".join(op["responses"][s]["description"] for m in spec["paths"].values()
                        for op in m.values() for s in op["responses"] if int(s) >= 400)
    # Unknown paths and methods are answered by the router, not by an operation; they are in
    # the API description's table with every other code.
    routed = {"not_found", "method_not_allowed"}
    assert all(code in declared for code in set(CODES) - routed), "a code no route declares"
    assert all(f"`{code}`" in spec["info"]["description"] for code in CODES)
    assert "HTTPValidationError" not in json.dumps(spec)
