"""Collision: the world of one robot among obstacles, checked by Coal through Pinocchio.

Exports :class:`CollisionWorld` (``cover``: the certified checks of motions, on top of
``state``: construction and the queries at one configuration), :class:`ContactPair` and
:class:`PairKind` (``pairs``), and the paper's reference checker :class:`PointSweepChecker`
(``pointsweep``). ``layout`` and ``spheres`` hold the bounding spheres the motion bounds are
built on; ``_kernels`` their compiled loops. ``hulls``, ``apart`` and ``revolved`` prepare the
robot's own geometry once per collision model: hulls and convex pieces, self pairs proved
apart, self pairs mapped over one joint.
"""

from core.collision.cover import CollisionWorld
from core.collision.pairs import ContactPair, PairKind
from core.collision.pointsweep import PointSweepChecker

__all__ = ["CollisionWorld", "ContactPair", "PairKind", "PointSweepChecker"]
