"""The error catalogue: every ``code`` the API answers with, its HTTP status and meaning.

Every error response has one body, ``{"error": {"code", "message", "field"}}`` (``details``
where a failed plan has figures to report). ``ApiError`` carries a code from this table;
``core`` errors (``ReachplanError``) map to it by their own ``code``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from core.errors import ReachplanError

__all__ = ["CODES", "ApiError", "ErrorCode", "from_core", "status_of"]


@dataclass(frozen=True)
class ErrorCode:
    status: int
    meaning: str


CODES: dict[str, ErrorCode] = {
    "invalid_input": ErrorCode(422, "a field is malformed, out of range or inconsistent"),
    "invalid_robot": ErrorCode(422, "an uploaded robot (URDF, SRDF, meshes, joints) is unusable"),
    "too_large": ErrorCode(422, "a field is well-formed but beyond the service's stated bounds"),
    "start_invalid": ErrorCode(422, "the start configuration collides or is outside the limits"),
    "goal_unreachable": ErrorCode(422, "the goal point lies outside the arm's reach, or no "
                                       "configuration within the limits meets its orientation"),
    "no_path": ErrorCode(422, "the search exhausted the lattice at every step tried"),
    "budget_exhausted": ErrorCode(422, "the search ran out of expansions or time (timeout_s)"),
    "limits_unmet": ErrorCode(422, "a path was found, but no timed table of it held every "
                                   "limit; the message names the joint and the amount"),
    "unauthorized": ErrorCode(401, "the service has API keys and the request carries none, or "
                                   "a wrong one (Authorization: Bearer <key>)"),
    "unknown_robot": ErrorCode(404, "no robot is registered under that name or id"),
    "builtin_robot": ErrorCode(409, "a built-in robot cannot be removed"),
    "storage_full": ErrorCode(507, "the robot store is at its quota (REACHPLAN_MAX_STORED_ROBOTS "
                                   "or REACHPLAN_MAX_STORED_MB); nothing was stored"),
    "not_found": ErrorCode(404, "no such route"),
    "method_not_allowed": ErrorCode(405, "the route does not take that method"),
    "not_acceptable": ErrorCode(406, "the Accept header asks for a type the route cannot give"),
    "body_too_large": ErrorCode(413, "the request body exceeds REACHPLAN_MAX_BODY_BYTES"),
    "unsupported_media_type": ErrorCode(415, "the body is not application/json"),
    "worker_crashed": ErrorCode(500, "the worker process died during this job (other requests "
                                     "are unaffected; it is replaced)"),
    "internal_error": ErrorCode(500, "an unexpected fault; the message says no more"),
    "overloaded": ErrorCode(503, "every worker is busy and the queue is full; retry after "
                                 "Retry-After seconds"),
    "not_ready": ErrorCode(503, "the workers have not passed their start-up self-test yet"),
    "planning_timeout": ErrorCode(504, "the job ran past REACHPLAN_JOB_TIMEOUT_S; its worker "
                                       "was killed"),
}


def status_of(code: str) -> int:
    return CODES.get(code, CODES["internal_error"]).status


class ApiError(Exception):
    """An error answer: ``code`` from ``CODES``; ``headers`` e.g. Retry-After."""

    def __init__(self, code: str, message: str, *, field: str | None = None,
                 details: dict[str, Any] | None = None,
                 headers: dict[str, str] | None = None):
        if code not in CODES:
            raise ValueError(f"unlisted error code {code!r}")
        super().__init__(message)
        self.code = code
        self.message = message
        self.field = field
        self.details = details
        self.headers = headers or {}

    @property
    def status(self) -> int:
        return CODES[self.code].status

    def body(self) -> dict[str, Any]:
        error: dict[str, Any] = {"code": self.code, "message": self.message, "field": self.field}
        if self.details is not None:
            error["details"] = self.details
        return {"error": error}


def from_core(exc: ReachplanError) -> ApiError:
    code = exc.code if exc.code in CODES else "internal_error"
    message = exc.message if code != "internal_error" else "internal error"
    return ApiError(code, message, field=exc.field)
