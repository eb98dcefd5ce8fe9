"""The collision pairs of a world: how they are named and reported, and the security margins
Coal checks them with.

A world's geometry model holds the robot's geometries first (its self pairs, SRDF-filtered,
come first among the pairs), then one geometry per obstacle; every moving robot geometry is
paired with every obstacle. Geometry fixed to the base cannot move, so its pairs with the
obstacles are checked once, by :func:`static_contacts`.
"""

from __future__ import annotations

import enum
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from core.model.scene import Obstacle

__all__ = ["ContactPair", "PairKind", "contact", "margin_map", "obstacle_name",
           "plain_geometry_data", "static_contacts"]


class PairKind(enum.Enum):
    SELF = "self"
    ENVIRONMENT = "environment"


@dataclass(frozen=True)
class ContactPair:
    """Two geometries in contact; ``first`` is always the robot's."""

    first: str
    second: str
    kind: PairKind
    first_link: str
    second_link: str


def obstacle_name(obstacle: Obstacle, index: int) -> str:
    """The geometry name of the scene's ``index``-th obstacle."""
    return obstacle.name or f"obstacle_{index}"


def contact(geom: pin.GeometryModel, links: list[str], n_robot: int, i: int,
            j: int) -> ContactPair:
    """Geometries ``i`` (the robot's) and ``j`` as a reported pair; ``links`` names each
    geometry's link (an obstacle's own name for an obstacle)."""
    kind = PairKind.ENVIRONMENT if j >= n_robot else PairKind.SELF
    return ContactPair(geom.geometryObjects[i].name, geom.geometryObjects[j].name, kind,
                       links[i], links[j])


def plain_geometry_data(geom: pin.GeometryModel) -> pin.GeometryData:
    """Geometry data for ``geom`` with Coal's cached GJK guess off and contacts asked for,
    on every pair.

    Pinocchio turns the guess on. With it, a box-box pair that collides was reported free
    right after a query at a free configuration (a silent wrong answer, reproduced in the
    tests); the default guess costs a few percent, no more. Pinocchio also asks for no
    contacts, and Coal 3.0.3 then missed overlaps of a box with a box or a convex mesh, as
    deep as 7 cm, about once in 20000 random pairs (never with contacts, in 60000 pairs);
    contacts cost 10-16% of a Panda state check among MotionBenchMaker boxes, and about a
    tenth of a plan on the table classes (measured; noisy).
    """
    data = pin.GeometryData(geom)
    with warnings.catch_warnings():  # the flag is deprecated but still read by Coal
        warnings.simplefilter("ignore", DeprecationWarning)
        for request in data.collisionRequests:
            request.enable_cached_gjk_guess = False
            request.enable_contact = True
        for request in data.distanceRequests:
            request.enable_cached_gjk_guess = False
    return data


def margin_map(n_geoms: int, n_robot: int, env: float, self_: float) -> np.ndarray:
    """Security margins by geometry pair: robot-obstacle pairs ``env``, self pairs ``self_``
    (symmetric, so the order within a pair does not matter)."""
    out = np.zeros((n_geoms, n_geoms))
    out[:n_robot, n_robot:] = env
    out[n_robot:, :n_robot] = env
    out[:n_robot, :n_robot] = self_
    return out


def static_contacts(geom: pin.GeometryModel, fixed: list[int], obstacle_ids: list[int],
                    margin_m: float) -> list[tuple[int, int]]:
    """Pairs ``(robot geometry, obstacle)`` between base-fixed robot geometry and obstacles
    that collide (within ``margin_m``): these pairs are not in the model, so they are checked
    once, by Coal's narrow phase directly."""
    if not fixed or not obstacle_ids:
        return []
    import coal

    hits = []
    for i in fixed:
        gi = geom.geometryObjects[i]
        for o in obstacle_ids:
            go = geom.geometryObjects[o]
            request = coal.CollisionRequest()
            request.security_margin = margin_m
            result = coal.CollisionResult()
            if coal.collide(gi.geometry, coal.Transform3s(gi.placement), go.geometry,
                            coal.Transform3s(go.placement), request, result):
                hits.append((i, o))
    return hits
