"""The robot and its scene: the loaded robot type with its joint coordinates and limits
(``robot``), the obstacles (``scene``) and the arm's kinematics, forward and inverse
(``kinematics``; its compiled chain in ``_kernels``).

Exports :class:`Robot`, :class:`JointKind`, :class:`Pose`, the obstacle types, :class:`Chain`
and :func:`solve_position_ik`.
"""

from core.model.kinematics import Chain, IkResult, solve_position_ik
from core.model.robot import JointKind, Robot
from core.model.scene import Box, Capsule, Cylinder, Mesh, Obstacle, PointCloud, Pose, Sphere

__all__ = ["Box", "Capsule", "Chain", "Cylinder", "IkResult", "JointKind", "Mesh", "Obstacle",
           "PointCloud", "Pose", "Robot", "Sphere", "solve_position_ik"]
