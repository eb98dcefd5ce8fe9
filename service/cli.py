"""The ``reachplan`` command line.

``reachplan serve`` starts the HTTP service (settings from ``REACHPLAN_*`` environment
variables, see ``service.settings``; ``--host``, ``--port`` and ``--workers`` override them).
``reachplan openapi`` prints the OpenAPI document. ``reachplan demo`` loads a built-in robot,
puts it in a small scene and shows the collision checks the planner is built on.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from core.collision import CollisionWorld
from core.collision.pointsweep import PointSweepChecker
from core.errors import ReachplanError
from core.model.scene import Box, Cylinder, Pose
from robots.registry import RobotRegistry


def demo(robot_name: str, n_checks: int) -> int:
    registry = RobotRegistry()
    t0 = time.perf_counter()
    robot = registry.get(robot_name)
    load_s = time.perf_counter() - t0
    ee = robot.ee_position(robot.reference)
    # A table top 10 cm under the reference end-effector point, reaching forward from just
    # behind it, and a can standing on it.
    table = Box(name="table", pose=Pose(position=ee + np.array([0.2, 0.0, -0.12])),
                size=np.array([0.6, 0.8, 0.04]))
    can = Cylinder(name="can", pose=Pose(position=ee + np.array([0.25, 0.0, -0.03])), radius=0.04,
                   length=0.14)
    world = CollisionWorld(robot, [table, can])
    print(f"robot {robot.name}: {robot.dof} joints {list(robot.joint_names)}, "
          f"end-effector {robot.ee_frame}, loaded in {load_s:.2f} s")
    print(f"scene: table and can, {world.n_pairs} collision pairs per check")
    print(f"reference posture free: {world.is_free(robot.reference)}, "
          f"clearance {world.clearance(robot.reference) * 100:.1f} cm, "
          f"end-effector at {np.round(ee, 3).tolist()} m")
    rng = np.random.default_rng(0)
    X = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi),
                    size=(n_checks, robot.dof))
    t0 = time.perf_counter()
    free = np.array([world.is_free(x) for x in X])
    coal_s = time.perf_counter() - t0
    hit = X[~free][0] if (~free).any() else None
    print(f"{n_checks} random postures: {free.mean() * 100:.0f}% free, "
          f"{n_checks / coal_s:.0f} checks/s (Coal)")
    if hit is not None:
        pairs = ", ".join(f"{p.first_link}-{p.second_link}" for p in world.colliding_pairs(hit))
        print(f"one colliding posture touches: {pairs}")
    sweep = PointSweepChecker(world, spacing_m=0.01)
    sample = X[: min(50, n_checks)]
    agree = sum(sweep.is_free(x) == f for x, f in zip(sample, free, strict=False))
    print(f"point-sweep checker (1 cm points) agrees with Coal on {agree}/{len(sample)}")
    return 0


def serve(host: str | None, port: int | None, workers: int | None) -> int:
    import uvicorn

    from service.app import create_app
    from service.settings import Settings

    settings = Settings.from_env()
    if host is not None:
        settings = dataclasses.replace(settings, host=host)
    if port is not None:
        settings = dataclasses.replace(settings, port=port)
    if workers is not None:
        settings = dataclasses.replace(settings, workers=workers)
    print(f"reachplan: serving on http://{settings.host}:{settings.port} "
          f"({settings.workers} workers; API docs at /docs)", file=sys.stderr)
    # In-flight requests get up to one job's time to finish after SIGTERM.
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level=settings.log_level,
                timeout_graceful_shutdown=int(settings.job_timeout_s) + 5)
    return 0


def openapi() -> int:
    from service.app import create_app
    from service.settings import Settings

    print(json.dumps(create_app(Settings()).openapi(), indent=2, sort_keys=True))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reachplan", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_serve = sub.add_parser("serve", help="start the HTTP service")
    p_serve.add_argument("--host")
    p_serve.add_argument("--port", type=int)
    p_serve.add_argument("--workers", type=int)
    sub.add_parser("openapi", help="print the OpenAPI document (JSON)")
    p_demo = sub.add_parser("demo", help="collision checks on a built-in robot")
    p_demo.add_argument("--robot", default="panda")
    p_demo.add_argument("--checks", type=int, default=2000)
    args = parser.parse_args(argv)
    try:
        if args.command == "serve":
            return serve(args.host, args.port, args.workers)
        if args.command == "openapi":
            return openapi()
        if args.command == "demo":
            return demo(args.robot, max(1, args.checks))
    except ReachplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
