"""The HTTP API: ``service.app:app`` (FastAPI), settings from the environment.

Routes convert request bodies to core values (``service.schemas``), hand the work to the worker
pool (``service.workers``) and answer JSON (or CSV for a plan's table). Every error answer has
the body ``{"error": {"code", "message", "field"}}``; the codes are in ``service.errors``.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import hmac
import io
import logging
import re
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib import resources
from typing import Any, Literal

from fastapi import Depends, FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from core.errors import ReachplanError
from robots.builtin import BUILTIN_ROBOTS
from robots.registry import RobotRegistry
from service.errors import CODES, ApiError, from_core
from service.jobs import CollisionJob, DeleteJob, DescribeJob, KinematicsJob
from service.schemas import (
    OBSTACLE_TYPES,
    CollisionRequest,
    CollisionResponse,
    ErrorResponse,
    JointTrajectory,
    KinematicsRequest,
    KinematicsResponse,
    PlanRequest,
    PlanResponse,
    RobotInfo,
    RobotList,
    RobotUpload,
    RobotUploaded,
    SmoothRequest,
    SmoothResponse,
)
from service.settings import Settings
from service.workers import WorkerPool

__all__ = ["create_app"]  # and ``app``, built on first access (see the end)

logger = logging.getLogger(__name__)

VERSION = "0.1.0"
ROBOT_ID = re.compile(r"^sha256:[0-9a-f]{64}$")


def _error_response(error: ApiError) -> JSONResponse:
    return JSONResponse(error.body(), status_code=error.status, headers=error.headers)


class RequestGate:
    """ASGI middleware: a body larger than ``max_body_bytes`` gets 413 before it is parsed
    (by its Content-Length, or by counting what arrives); a body that is not JSON gets 415."""

    def __init__(self, app: ASGIApp, max_body_bytes: int, json_paths: frozenset[str]):
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.json_paths = json_paths  # the POST routes; other POSTs go on to 404/405

    async def _refuse(self, send: Send, error: ApiError) -> None:
        response = _error_response(error)
        await send({"type": "http.response.start", "status": response.status_code,
                    "headers": response.raw_headers})
        await send({"type": "http.response.body", "body": response.body})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        # Every route with a body is a POST; other methods go on to the router (405 there).
        if (scope["type"] != "http" or scope["method"] != "POST"
                or scope["path"] not in self.json_paths):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope["headers"]}
        too_large = ApiError("body_too_large", f"the body exceeds {self.max_body_bytes} bytes")
        length = headers.get("content-length", "")
        if length.isdigit() and int(length) > self.max_body_bytes:
            await self._refuse(send, too_large)
            return
        media = headers.get("content-type", "").split(";")[0].strip().lower()
        if media != "application/json" and not media.endswith("+json"):
            await self._refuse(send, ApiError("unsupported_media_type",
                                              "send the body as application/json",
                                              field="Content-Type"))
            return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return  # the client went away
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body_bytes:
                await self._refuse(send, too_large)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def _field(loc: tuple[Any, ...]) -> str | None:
    """A pydantic error location as a request field path: ``obstacles[2].size[0]``."""
    parts = list(loc)
    if parts and parts[0] == "body":
        parts = parts[1:]
    out = ""
    previous: Any = None
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(previous, int) and part in OBSTACLE_TYPES:
            pass  # the discriminated union's branch name is not part of the field
        elif part in ("function-after", "list", "str", "float", "int"):
            pass
        else:
            out += f".{part}" if out else str(part)
        previous = part
    return out or None


def _validation_error(exc: RequestValidationError) -> ApiError:
    errors = exc.errors()
    first = errors[0] if errors else {"loc": (), "msg": "invalid request", "type": ""}
    if first.get("type") == "json_invalid":
        return ApiError("invalid_input", "the body is not valid JSON", field=None)
    field = _field(tuple(first.get("loc", ())))
    message = str(first.get("msg", "invalid value"))
    if first.get("type") == "missing" and field is None:
        message = "a JSON body is required"
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more)"
    return ApiError("invalid_input", message, field=field)


#: The media type of a plan answered as a ROS ``trajectory_msgs/JointTrajectory``.
ROS_TRAJECTORY = "application/vnd.ros.joint-trajectory+json"
_FORMATS = {"json": "json", "csv": "csv", "joint_trajectory": "ros"}


def _answer_format(request: Request, asked: str | None) -> str:
    """Content negotiation for a plan: ``json``, ``csv`` (``text/csv``) or ``ros``
    (:data:`ROS_TRAJECTORY`); ``asked``, the ``format`` query parameter (``json``, ``csv``,
    ``joint_trajectory``, validated by the route) for clients that cannot set headers, comes
    first."""
    if asked is not None:
        return _FORMATS[asked]
    accept = request.headers.get("accept", "")
    if not accept.strip():
        return "json"
    best: tuple[float, str] | None = None
    for item in accept.split(","):
        media, *params = (p.strip() for p in item.split(";"))
        q = 1.0
        for param in params:
            if param.startswith("q="):
                try:
                    q = float(param[2:])
                except ValueError:
                    q = 0.0
        kind = {"text/csv": "csv", "application/json": "json", "application/*": "json",
                "*/*": "json", "text/*": "csv", ROS_TRAJECTORY: "ros"}.get(media.lower())
        if kind and q > 0 and (best is None or q > best[0]):
            best = (q, kind)
    if best is None:
        raise ApiError("not_acceptable", "this route answers application/json, text/csv or "
                       f"{ROS_TRAJECTORY}", field="Accept")
    return best[1]


def _duration(t: float) -> dict[str, int]:
    """Seconds as builtin_interfaces/Duration: whole seconds and nanoseconds in [0, 1e9)."""
    total = round(t * 1e9)
    return {"sec": total // 1_000_000_000, "nanosec": total % 1_000_000_000}


def joint_trajectory(answer: dict[str, Any]) -> dict[str, Any]:
    """The plan's table as a ``trajectory_msgs/JointTrajectory`` (ROS 2 JSON)."""
    table = answer["table"]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": answer["base_frame"]},
        "joint_names": answer["joint_names"],
        "points": [{"positions": table["q"][i], "velocities": table["qd"][i],
                    "accelerations": table["qdd"][i], "effort": table["tau"][i],
                    "time_from_start": _duration(t)} for i, t in enumerate(table["t"])],
    }


def table_csv(answer: dict[str, Any]) -> str:
    """The joint table as CSV: ``t`` then ``q.<joint>``, ``qd.<joint>``, ``qdd.<joint>``,
    ``tau.<joint>`` for each joint; a row per sample."""
    names = answer["joint_names"]
    table = answer["table"]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["t"] + [f"{k}.{n}" for k in ("q", "qd", "qdd", "tau") for n in names])
    for i, t in enumerate(table["t"]):
        row = [t] + [v for k in ("q", "qd", "qdd", "tau") for v in table[k][i]]
        writer.writerow([repr(float(v)) for v in row])
    return out.getvalue()


def _errors(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI declarations of the error answers a route can give."""
    out: dict[int | str, dict[str, Any]] = {}
    for status in sorted(set(statuses) | {413, 415, 500, 503}):
        codes = sorted(c for c, e in CODES.items() if e.status == status)
        out[status] = {"model": ErrorResponse,
                       "description": "error codes: " + ", ".join(codes)}
    return out


def _description() -> str:
    rows = "\n".join(f"| `{code}` | {e.status} | {e.meaning} |" for code, e in CODES.items())
    return ("Scene and goal point in, smoothed, timed, verified joint table out.\n\n"
            "Every error answers `{\"error\": {\"code\", \"message\", \"field\"}}`:\n\n"
            "| code | status | meaning |\n|---|---|---|\n" + rows)


#: The bearer scheme the OpenAPI document declares (``/docs`` sends the key with it); the
#: check itself is :func:`_key_checker`'s, so that a refusal has the service's error body.
BEARER = HTTPBearer(auto_error=False, description="one of the service's API keys "
                    "(REACHPLAN_API_KEYS); needed only where the service has keys")


def _key_checker(keys: tuple[str, ...]) -> Any:
    """A dependency that refuses a request without one of ``keys`` as its bearer token (none:
    every request passes). Every key is compared, in constant time, whatever matched."""
    encoded = [k.encode() for k in keys]

    async def check(credentials: HTTPAuthorizationCredentials | None = Depends(BEARER)  # noqa: B008 - FastAPI's idiom
                    ) -> None:
        if not encoded:
            return
        given = (credentials.credentials if credentials is not None
                 and credentials.scheme.lower() == "bearer" else "").encode()
        matched = False
        for key in encoded:
            matched |= hmac.compare_digest(given, key)
        if not matched:
            raise ApiError("unauthorized", "send one of the service's API keys as "
                           "Authorization: Bearer <key>" if not given else
                           "the API key is not one of the service's",
                           field="Authorization", headers={"WWW-Authenticate": "Bearer"})

    return check


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application; ``settings`` default to the environment's (``Settings.from_env``)."""
    settings = settings or Settings.from_env()
    pool = WorkerPool(settings)
    registry = RobotRegistry(data_dir=settings.data_dir)  # lists stored ids; builds nothing
    described: dict[str, dict[str, Any]] = {}
    keyed = [Depends(_key_checker(settings.api_keys))]

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        logging.basicConfig(level=settings.log_level.upper())
        if settings.api_keys:
            logger.info("API keys: %d configured; /v1/ needs Authorization: Bearer <key>",
                        len(settings.api_keys))
        else:
            logger.warning("API keys: none configured (REACHPLAN_API_KEYS); every route is "
                           "open to anyone who can reach this address")
        # The workers start in the background: /healthz answers at once, /readyz once they
        # passed their self-test.
        starting = asyncio.create_task(pool.start())
        try:
            yield
        finally:
            with contextlib.suppress(asyncio.TimeoutError, asyncio.CancelledError):
                await asyncio.wait_for(asyncio.shield(starting), 30.0)
            await pool.close()

    # /docs and /redoc with their scripts served by the service: they work without internet.
    app = FastAPIOffline(title="reachplan", version=VERSION, description=_description(),
                         lifespan=lifespan)
    app.state.pool = pool
    app.state.settings = settings

    @app.exception_handler(ApiError)
    async def api_error(request: Request, exc: ApiError) -> JSONResponse:
        return _error_response(exc)

    @app.exception_handler(ReachplanError)
    async def core_error(request: Request, exc: ReachplanError) -> JSONResponse:
        return _error_response(from_core(exc))

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        return _error_response(_validation_error(exc))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = {404: "not_found", 405: "method_not_allowed", 413: "body_too_large",
                415: "unsupported_media_type", 406: "not_acceptable"}.get(exc.status_code,
                                                                         "invalid_input")
        headers = dict(exc.headers or {})
        if exc.status_code == 405:  # RFC 9110: Allow lists every method the path takes
            headers["Allow"] = ", ".join(_allowed_methods(app, request.url.path))
        return _error_response(ApiError(code, str(exc.detail), headers=headers))

    @app.exception_handler(Exception)
    async def unexpected(request: Request, exc: Exception) -> JSONResponse:
        logger.exception("unexpected error on %s", request.url.path)
        return _error_response(ApiError("internal_error", "internal error"))

    def known(name: str) -> str:
        """A name that can be a robot: answered at once when it cannot, without a worker."""
        if name not in BUILTIN_ROBOTS and not ROBOT_ID.match(name):
            raise ApiError("unknown_robot", f"no robot named {name[:80]!r}", field="robot")
        return name

    async def robot_job(job: CollisionJob | KinematicsJob) -> Response:
        known(job.robot)
        return JSONResponse(await pool.run(job))

    async def describe(name: str) -> dict[str, Any]:
        known(name)
        if name not in BUILTIN_ROBOTS and not registry.is_stored(name):
            described.pop(name, None)  # removed, perhaps through another replica
            raise ApiError("unknown_robot", f"no robot named {name[:80]!r}", field="robot")
        if name in described:
            return described[name]
        # known() let only built-in names and content ids through: both are immutable.
        described[name] = await pool.run(DescribeJob(robot=name))
        return described[name]

    @app.get("/healthz", tags=["operations"], summary="the process is alive")
    async def healthz() -> dict[str, str]:
        return {"status": "alive"}

    @app.get("/readyz", tags=["operations"], summary="the workers passed their self-test",
             responses=_errors(503))
    async def readyz() -> dict[str, Any]:
        if not pool.ready:
            raise ApiError("not_ready", "the workers are starting", headers={"Retry-After": "2"})
        return {"status": "ready", "workers": len(pool.pids), "worker_pids": pool.pids,
                "jobs": pool.stats.as_dict()}

    @app.get("/v1/robots", tags=["robots"], response_model=RobotList,
             responses=_errors(401, 504), dependencies=keyed,
             summary="built-in robots, with joints, limits and reference posture")
    async def list_robots() -> dict[str, Any]:
        robots = [await describe(name) for name in sorted(BUILTIN_ROBOTS)]
        return {"robots": robots, "uploaded": registry.custom_ids}

    @app.get("/v1/robots/{name}", tags=["robots"], response_model=RobotInfo,
             responses=_errors(401, 404, 422, 504), dependencies=keyed,
             summary="one robot, built-in or uploaded")
    async def get_robot(name: str) -> dict[str, Any]:
        return await describe(name)

    @app.delete("/v1/robots/{name}", tags=["robots"], status_code=204,
                responses=_errors(401, 404, 409, 422, 504), dependencies=keyed,
                summary="remove an uploaded robot from the store (built-in ones stay)")
    async def delete_robot(name: str) -> Response:
        if name in BUILTIN_ROBOTS:
            raise ApiError("builtin_robot", f"{name!r} is a built-in robot and cannot be "
                           "removed", field="name")
        if not ROBOT_ID.match(name):
            raise ApiError("unknown_robot", f"no uploaded robot {name[:80]!r}", field="name")
        await pool.run(DeleteJob(robot=name))
        described.pop(name, None)
        return Response(status_code=204)

    @app.post("/v1/robots", tags=["robots"], status_code=201, response_model=RobotUploaded,
              responses=_errors(401, 422, 504, 507), dependencies=keyed,
              summary="register a robot (URDF, optional SRDF, meshes); answers its id")
    async def upload_robot(body: RobotUpload) -> dict[str, Any]:
        answer = await pool.run(body.to_job())
        described[answer["id"]] = answer["robot"]
        return answer

    plan_responses = _errors(401, 404, 406, 422, 504)
    plan_responses[200] = {
        "model": PlanResponse,
        "description": "the plan (JSON); its joint table as CSV with Accept: text/csv; or as a "
        f"ROS trajectory_msgs/JointTrajectory with Accept: {ROS_TRAJECTORY}",
        "content": {"text/csv": {"schema": {"type": "string"}},
                    ROS_TRAJECTORY: {"schema": {
                        "$ref": "#/components/schemas/JointTrajectory"}}}}

    @app.post("/v1/plans", tags=["planning"], responses=plan_responses, dependencies=keyed,
              summary="plan to a goal point: smoothed, timed, verified joint table")
    async def plan(body: PlanRequest, request: Request,
                   answer_format: Literal["json", "csv", "joint_trajectory"] | None = Query(
                       None, alias="format", description="the answer's form, for clients "
                       "that cannot set Accept: json, csv or joint_trajectory (ROS "
                       "trajectory_msgs/JointTrajectory)")) -> Response:
        wanted = _answer_format(request, answer_format)
        job = body.to_job(job_timeout_s=settings.job_timeout_s)
        known(job.robot)
        answer = await pool.run(job, timeout_s=job.deadline_s)
        if wanted == "csv":
            return Response(table_csv(answer), media_type="text/csv")
        if wanted == "ros":
            return JSONResponse(joint_trajectory(answer), media_type=ROS_TRAJECTORY)
        return JSONResponse(answer)

    @app.post("/v1/collisions", tags=["planning"], response_model=CollisionResponse,
              responses=_errors(401, 404, 422, 504), dependencies=keyed,
              summary="check configurations in a scene (Coal or the point sweep)")
    async def collisions(body: CollisionRequest) -> Response:
        return await robot_job(body.to_job())

    @app.post("/v1/kinematics", tags=["planning"], response_model=KinematicsResponse,
              responses=_errors(401, 404, 422, 504), dependencies=keyed,
              summary="placements of the robot's geometries and end effector; meshes to draw")
    async def kinematics(body: KinematicsRequest) -> Response:
        return await robot_job(body.to_job())

    @app.get("/viewer", include_in_schema=False)
    async def viewer() -> Response:
        return Response(_static("viewer.html"), media_type="text/html")

    @app.get("/viewer/{name}", include_in_schema=False)
    async def viewer_file(name: str) -> Response:
        if name not in VIEWER_FILES:
            raise ApiError("not_found", "no such file")
        return Response(_static(name), media_type=VIEWER_FILES[name])

    @app.post("/v1/smooth", tags=["planning"], response_model=SmoothResponse,
              responses=_errors(401, 422, 504), dependencies=keyed,
              summary="the paper's polynomial smoother on posted nodes")
    async def smooth(body: SmoothRequest) -> Response:
        return JSONResponse(await pool.run(body.to_job()))

    post_paths = frozenset(r.path for r in app.routes
                           if isinstance(r, APIRoute) and "POST" in (r.methods or ()))
    app.add_middleware(RequestGate, max_body_bytes=settings.max_body_bytes,
                       json_paths=post_paths)
    # The ROS answer's schema, which no route returns as its model, joins the components.
    plain_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = plain_openapi()
        model = JointTrajectory.model_json_schema(ref_template="#/components/schemas/{model}")
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, sub in model.pop("$defs", {}).items():
            components.setdefault(name, sub)
        components["JointTrajectory"] = model
        if not settings.api_keys:
            # Without keys the bearer scheme is declared but not required (an empty
            # requirement is OpenAPI's "or nothing"): the document says what this service does.
            for operations in schema.get("paths", {}).values():
                for operation in operations.values():
                    if operation.get("security"):
                        operation["security"] = [*operation["security"], {}]
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


# The viewer's files, served from the installed package: nothing comes from elsewhere.
VIEWER_FILES = {"viewer.html": "text/html", "viewer.js": "text/javascript",
                "scenes.json": "application/json"}


def _static(name: str) -> bytes:
    return (resources.files("service") / "static" / name).read_bytes()


def _allowed_methods(app: FastAPI, path: str) -> list[str]:
    methods: set[str] = set()
    for route in app.routes:
        if isinstance(route, APIRoute) and route.path_regex.match(path):
            methods |= route.methods or set()
    return sorted(methods)


def __getattr__(name: str) -> Any:
    # ``service.app:app`` builds the application on first access, so importing this module
    # (for create_app, in tests) reads no environment.
    if name == "app":
        application = create_app()
        globals()["app"] = application
        return application
    raise AttributeError(name)

