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


def _refs(node: object) -> list[str]:
    if isinstance(node, dict):
        return [ref for k, v in node.items()
                for ref in ([v.rsplit("/", 1)[-1]] if k == "$ref" else _refs(v))]
    if isinstance(node, list):
        return [ref for item in node for ref in _refs(item)]
    return []


def test_every_field_of_every_request_body_is_described() -> None:
    """A client reading /docs learns what each field means: every property of every schema a
    request body reaches has a description."""
    spec = json.loads(SPEC.read_text())
    schemas = spec["components"]["schemas"]
    todo = [ref for path in spec["paths"].values() for op in path.values()
            for ref in _refs(op.get("requestBody", {}))]
    seen: set[str] = set()
    missing: list[str] = []
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for prop, schema in schemas[name].get("properties", {}).items():
            if not schema.get("description"):
                missing.append(f"{name}.{prop}")
            todo.extend(_refs(schema))
    assert len(seen) >= 10  # the plan, robot, collision, kinematics, smoothing bodies and parts
    assert missing == []
