"""MotionBenchMaker problems for the Panda, as shipped in ``bench/mbm/``, and for the Fetch, in
``bench/fetch/``.

Each scene file holds 100 problems: a start and a goal configuration of the arm's joints (rad;
m for the Fetch's torso lift), the goal point of the tool frame (``panda_hand_tcp``,
``gripper_link``) and its orientation at the goal configuration (a quaternion ``[x, y, z,
w]``), and the obstacles (boxes with full side lengths, cylinders along local z), all in the
robot's base frame.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.errors import InvalidInputError
from core.model.robot import Robot
from core.model.scene import Box, Cylinder, Obstacle, Pose

__all__ = ["FETCH_SCENES", "MBM_SCENES", "MbmProblem", "load_fetch_scene", "load_mbm_scene",
           "obstacle_from_dict"]

MBM_SCENES = ("table_pick", "table_under_pick", "bookshelf_small", "box")
FETCH_SCENES = ("table_pick", "table_under_pick", "bookshelf_small", "bookshelf_tall",
                "bookshelf_thin", "box", "cage")


@dataclass(frozen=True, kw_only=True)
class MbmProblem:
    scene: str
    index: int
    start: np.ndarray  # (7,) rad
    goal: np.ndarray  # (7,) rad
    goal_point: np.ndarray  # (3,) m, frame panda_hand_tcp
    obstacles: tuple[Obstacle, ...]
    goal_in_limits: bool
    goal_quat: np.ndarray | None = None  # (4,) [x, y, z, w], the tool frame at the goal


def obstacle_from_dict(o: Mapping[str, Any]) -> Obstacle:
    """A box or cylinder from its MotionBenchMaker JSON form."""
    pose = Pose(position=o["position"], orientation=o["quaternion_xyzw"])
    if o["type"] == "box":
        return Box(name=o.get("name", ""), pose=pose, size=o["size"])
    if o["type"] == "cylinder":
        return Cylinder(name=o.get("name", ""), pose=pose, radius=o["radius"],
                        length=o["length"])
    raise InvalidInputError(f"unknown obstacle type {o['type']!r}", field="type")


def _load(directory: str | os.PathLike[str], scene: str, known: tuple[str, ...],
          in_limits: Callable[[Mapping[str, Any]], bool], quat_key: str) -> list[MbmProblem]:
    if scene not in known:
        raise InvalidInputError(f"unknown scene {scene!r}; known: {list(known)}", field="scene")
    with open(os.path.join(directory, f"{scene}.json"), encoding="utf-8") as f:
        doc = json.load(f)
    return [
        MbmProblem(scene=scene, index=int(p["index"]), start=np.array(p["start"]),
                   goal=np.array(p["goals"][0]), goal_point=np.array(p["goal_points"][0]),
                   obstacles=tuple(obstacle_from_dict(o) for o in p["obstacles"]),
                   goal_in_limits=in_limits(p), goal_quat=np.array(p[quat_key][0]))
        for p in doc["problems"]
    ]


def load_mbm_scene(directory: str | os.PathLike[str], scene: str) -> list[MbmProblem]:
    """All problems of one Panda scene class, in file order."""
    return _load(directory, scene, MBM_SCENES, lambda p: bool(p["goals_in_erd_limits"][0]),
                 "goal_quats_xyzw_panda_hand_tcp")


def load_fetch_scene(directory: str | os.PathLike[str], scene: str,
                     robot: Robot) -> list[MbmProblem]:
    """All problems of one Fetch scene class, in file order; ``goal_in_limits`` against
    ``robot``'s limits (MotionBenchMaker planned some goals with wider ones)."""
    return _load(directory, scene, FETCH_SCENES,
                 lambda p: bool(np.all(robot.within_limits(np.array(p["goals"][0])))),
                 "goal_quats_xyzw")
