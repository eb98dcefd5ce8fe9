"""Built-in arms from example-robot-data.

Each entry names the files inside the example-robot-data package, the end-effector frame, the
joints locked at fixed values and the reference posture. The files are read from the installed
package and go through the same validation and build as an uploaded robot.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache

from core.errors import InvalidRobotError, UnknownRobotError
from core.model.robot import Robot
from robots.build import build_robot

__all__ = ["BUILTIN_ROBOTS", "BuiltinSpec", "load_builtin"]

# Home posture of the UR arms (upper arm up, forearm level, tool pointing down). The
# example-robot-data UR files have no SRDF state, and all-zeros stretches the arm flat.
_UR_HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)
# Universal Robots publish no per-joint acceleration limit here; pi rad/s^2 is a conservative
# setting. Requests can override it.
_UR_ACCELERATION = (math.pi,) * 6
# The SRDFs this project writes for built-in robots whose packages ship none.
_OWN_SRDF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "srdf")


@dataclass(frozen=True, kw_only=True)
class BuiltinSpec:
    name: str
    package_dir: str  # folder under example-robot-data's robots/
    urdf: str  # path inside package_dir
    ee_frame: str
    srdf: str | None = None  # path inside package_dir
    own_srdf: str | None = None  # or a file of this project's, in robots/srdf/
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    reference: tuple[float, ...] | str | None = None
    description: str = ""
    acceleration_limit: tuple[float, ...] | None = None  # rad/s^2; URDFs carry none
    jerk_limit: tuple[float, ...] | None = None  # rad/s^3; None: no jerk limit by default


BUILTIN_ROBOTS: dict[str, BuiltinSpec] = {
    spec.name: spec
    for spec in (
        BuiltinSpec(
            name="panda", package_dir="panda_description", urdf="urdf/panda.urdf",
            srdf="srdf/panda.srdf", ee_frame="panda_hand_tcp",
            # 0.04 m per finger: the real Panda's widest opening.
            locked_joints={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04},
            reference="default", description="Franka Emika Panda, 7 joints, hand fingers open",
            # Franka's published joint acceleration and jerk limits.
            acceleration_limit=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
            jerk_limit=(7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
        ),
        BuiltinSpec(
            name="ur5", package_dir="ur_description", urdf="urdf/ur5_robot.urdf",
            own_srdf="ur5.srdf", ee_frame="tool0", reference=_UR_HOME,
            description="Universal Robots UR5, 6 joints", acceleration_limit=_UR_ACCELERATION,
        ),
        BuiltinSpec(
            # No SRDF ships for the UR10: ours disables one pair proved apart.
            name="ur10", package_dir="ur_description", urdf="urdf/ur10_robot.urdf",
            own_srdf="ur10.srdf", ee_frame="tool0", reference=_UR_HOME,
            description="Universal Robots UR10, 6 joints", acceleration_limit=_UR_ACCELERATION,
        ),
        BuiltinSpec(
            name="xarm7", package_dir="xarm_description", urdf="urdf/xarm7.urdf",
            srdf="srdf/xarm7.srdf", ee_frame="link_eef", reference="home",
            description="UFACTORY xArm7, 7 joints",
            acceleration_limit=(5.0,) * 7,  # conservative: no per-joint figure is published
        ),
    )
}


@cache
def _share_dir() -> str:
    """The folder that ``package://example-robot-data/...`` names resolve against."""
    from example_robot_data.utils import getModelPath

    robots_dir = getModelPath(os.path.join("panda_description", "urdf", "panda.urdf"))
    return os.path.realpath(os.path.join(robots_dir, os.pardir, os.pardir))


def _resolver(share: str):
    confine = os.path.join(share, "example-robot-data")

    def resolve(name: str) -> str:
        path = os.path.realpath(os.path.join(share, name))
        if os.path.commonpath([confine, path]) != confine or not os.path.isfile(path):
            raise InvalidRobotError("mesh file not found in the robot package")
        return path

    return resolve


def load_builtin(name: str) -> Robot:
    """Build the named built-in robot (about half a second for the Panda: cache the result)."""
    spec = BUILTIN_ROBOTS.get(name)
    if spec is None:
        raise UnknownRobotError(f"no built-in robot named {name!r}; "
                                f"known: {sorted(BUILTIN_ROBOTS)}", field="robot")
    share = _share_dir()
    base = os.path.join(share, "example-robot-data", "robots", spec.package_dir)
    with open(os.path.join(base, spec.urdf), encoding="utf-8") as f:
        urdf = f.read()
    srdf = None
    srdf_path = (os.path.join(base, spec.srdf) if spec.srdf is not None
                 else os.path.join(_OWN_SRDF, spec.own_srdf) if spec.own_srdf is not None
                 else None)
    if srdf_path is not None:
        with open(srdf_path, encoding="utf-8") as f:
            srdf = f.read()
    return build_robot(urdf, name=spec.name, ee_frame=spec.ee_frame, srdf=srdf,
                       mesh_resolver=_resolver(share),
                       locked_joints=spec.locked_joints, reference=spec.reference,
                       description=spec.description,
                       acceleration_limit=spec.acceleration_limit,
                       jerk_limit=spec.jerk_limit)
