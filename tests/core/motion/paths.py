"""Random paths that run along and into a robot's joint position limits, and the robots the
limit tests use: every built-in arm and a lift with a sliding joint; the Fetch in its
MotionBenchMaker problems."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.benchmarks import MbmProblem, load_fetch_scene
from core.collision import CollisionWorld
from core.model.robot import Robot
from robots.build import build_robot
from robots.builtin import load_builtin
from tests.robots_planar import slider_urdf

ROBOTS = ["panda", "ur5", "ur10", "xarm7", "slider"]


def _robot(name: str) -> Robot:
    if name == "slider":
        return build_robot(slider_urdf(), name="slider", ee_frame="tip",
                           acceleration_limit=[1.0, 4.0, 4.0])
    return load_builtin(name)


_CACHE: dict[str, Robot] = {}
REPO = Path(__file__).resolve().parents[3]


def robot_named(name: str) -> Robot:
    if name not in _CACHE:
        _CACHE[name] = _robot(name)
    return _CACHE[name]


def path_into_limits(robot: Robot, rng: np.random.Generator, step: float) -> np.ndarray:
    """A lattice-like walk (each joint at most ``step`` a node) that starts near a limit of
    some joints, runs into them and along them for a while, then leaves."""
    lower, upper = robot.limits_around(robot.reference)
    dof = robot.dof
    n = int(rng.integers(6, 40))
    pressed = rng.random(dof) < 0.5
    side = np.where(rng.random(dof) < 0.5, lower, upper)
    x = np.where(pressed, side + (robot.reference - side) * rng.uniform(0.0, 0.1, dof),
                 robot.reference)
    towards = np.sign(side - x)
    nodes = [x.copy()]
    for i in range(n - 1):
        push = pressed & (i < 0.7 * n)
        move = np.where(push, towards * step, rng.uniform(-step, step, dof))
        x = np.clip(x + move * (rng.random(dof) < 0.8), lower, upper)
        nodes.append(x.copy())
    return np.array(nodes)


def fetch_problem(scene: str, index: int) -> tuple[CollisionWorld, MbmProblem]:
    """The Fetch as ``bench/pose.py`` builds it, in problem ``index`` (0-based) of ``scene``."""
    from bench.pose import fetch_robot

    robot = _CACHE.get("fetch")
    if robot is None:
        robot = _CACHE["fetch"] = fetch_robot()
    problem = load_fetch_scene(REPO / "bench" / "fetch", scene, robot)[index]
    return CollisionWorld(robot, problem.obstacles), problem
