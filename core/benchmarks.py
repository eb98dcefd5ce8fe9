"""MotionBenchMaker problems for the Panda, as shipped in ``bench/mbm/``.

Each scene file holds 100 problems: a start and a goal configuration of the seven arm joints
(rad), the goal point of frame ``panda_hand_tcp`` (m) and the obstacles (boxes with full side
lengths, cylinders along local z), all in the robot's base frame.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from core.errors import InvalidInputError
from core.model.scene import Box, Cylinder, Obstacle, Pose

__all__ = ["MBM_SCENES", "MbmProblem", "load_mbm_scene", "obstacle_from_dict"]

MBM_SCENES = ("table_pick", "table_under_pick", "bookshelf_small", "box")


@dataclass(frozen=True, kw_only=True)
class MbmProblem:
    scene: str
    index: int
    start: np.ndarray  # (7,) rad
    goal: np.ndarray  # (7,) rad
    goal_point: np.ndarray  # (3,) m, frame panda_hand_tcp
    obstacles: tuple[Obstacle, ...]
    goal_in_limits: bool


def obstacle_from_dict(o: Mapping[str, Any]) -> Obstacle:
    """A box or cylinder from its MotionBenchMaker JSON form."""
    pose = Pose(position=o["position"], orientation=o["quaternion_xyzw"])
    if o["type"] == "box":
        return Box(name=o.get("name", ""), pose=pose, size=o["size"])
    if o["type"] == "cylinder":
        return Cylinder(name=o.get("name", ""), pose=pose, radius=o["radius"],
                        length=o["length"])
    raise InvalidInputError(f"unknown obstacle type {o['type']!r}", field="type")


def load_mbm_scene(directory: str | os.PathLike[str], scene: str) -> list[MbmProblem]:
    """All problems of one scene class, in file order."""
    if scene not in MBM_SCENES:
        raise InvalidInputError(f"unknown scene {scene!r}; known: {list(MBM_SCENES)}",
                                field="scene")
    with open(os.path.join(directory, f"{scene}.json"), encoding="utf-8") as f:
        doc = json.load(f)
    return [
        MbmProblem(scene=scene, index=int(p["index"]), start=np.array(p["start"]),
                   goal=np.array(p["goals"][0]), goal_point=np.array(p["goal_points"][0]),
                   obstacles=tuple(obstacle_from_dict(o) for o in p["obstacles"]),
                   goal_in_limits=bool(p["goals_in_erd_limits"][0]))
        for p in doc["problems"]
    ]
