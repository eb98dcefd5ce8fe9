"""Convex hulls of the robot's triangle meshes, whole or in pieces: distances that bound the
meshes' own from below, and a cheaper first word on a state check.

A triangle mesh's convex hull holds the mesh, so a pair's distance with the hull in the mesh's
place is never more than the mesh's: wherever it certifies a stretch of motion (the cover of
:mod:`core.collision.cover`), the mesh's distance would have certified at least as much. Coal
measures a distance to a mesh triangle by triangle (0.2-2.3 ms for a UR10 or xArm7 link
against a box, measured) and to a convex shape by GJK on its support points (6-7 us): with the
hulls the cover may ask for distances on those robots too, where it had to make margin checks
(xArm7) or paid for slow distances (UR). The verdicts stay the meshes': a stretch a hull's
distance cannot certify is covered finer, down to plain checks of the meshes.

One hull fills a link's concave parts, and where two links bend around each other their hulls
overlap while the meshes keep apart: then a mesh is split into pieces (:func:`mesh_pieces`),
the hulls of groups of its triangles. Every triangle lies in the hull of its own three
vertices, so the pieces together still hold the mesh, and where no piece touches anything the
mesh touches nothing. A robot gets pieces where its hulls are loose (:func:`robot_pieces`):
the UR10's base and upper arm, for one, overlapped as hulls at 19% of random configurations
and never as meshes. Its worlds then check states on the pieces first and ask the meshes only
where a piece touches, and measure distances on the pieces
(:class:`core.collision.state.StateQueries`).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from core.collision._kernels import kmeans_labels
from core.collision.pairs import plain_geometry_data

if TYPE_CHECKING:
    from core.model.robot import Robot

__all__ = ["FLAT_SHARE", "PiecesModel", "distance_model", "edge_keys", "loose_pairs", "mesh_hull",
           "mesh_parts", "mesh_pieces", "mesh_triangles", "per_collision_model", "pieces_loose",
           "pieces_model", "robot_check_meshes", "robot_hulls", "robot_parts", "robot_pieces",
           "spans_volume"]

#: Pieces per triangle mesh where a robot's hulls are loose. More pieces hug a mesh closer but
#: add pairs to every check: on a UR10, three gave cheaper state checks than two or four.
PIECES_PER_MESH = 3
#: A robot's hulls are loose when some self pair's hulls touch while its meshes keep apart at
#: more than this share of :data:`SAMPLES` seeded configurations within the limits.
LOOSE_SHARE = 0.05
SAMPLES = 200
#: A state check asks the meshes directly, not the pieces first, where some pair's pieces
#: touch while its meshes keep apart at more than this share of :data:`SAMPLES` seeded
#: configurations: each such touch costs the pieces' check, their parts' and that pair's
#: meshes' before the answer. A UR5 that checks every pair its meshes can bring into contact
#: met one at 30% of free configurations (its base and upper arm), and its state checks took
#: 45 us on the meshes against 62 us pieces first; the UR10's pieces, at 0.4%, 27 against 20.
PIECES_LOOSE_SHARE = 0.1
#: A self pair whose distance geometry touches while its meshes keep apart at more than this
#: share of :data:`SAMPLES` seeded configurations is certified on its own along a motion
#: (:func:`loose_pairs`): where its distances certify nothing, the whole robot's cover
#: would otherwise shrink to the resolution for its sake.
OWN_COVER_SHARE = 0.1
#: Rounds of k-means on the triangles' centroids.
_ROUNDS = 12
#: What is kept per collision model and kind (hulls, pieces with their parts, where hulls
#: and pieces touch while the meshes keep apart, proofs of pairs apart: up to eight each for
#: the last 32 models), most recently used last.
_KEPT = 256


#: A point set thinner than this share of its extent counts as flat. Coal's qhull fails on
#: flat sets and crashed the process (a segmentation fault) on random points a hundred
#: millionth as thick as they are wide; at a ten millionth it held. Flat meshes keep their
#: triangles.
FLAT_SHARE = 1e-6


def spans_volume(points: np.ndarray) -> bool:
    """Do ``points`` ``(n, 3)`` span a volume that Coal's qhull can take (see
    :data:`FLAT_SHARE`)? Ask before every hull Coal builds."""
    if len(points) < 4:
        return False
    singular = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return bool(singular[2] > FLAT_SHARE * max(singular[0], 1e-300))


#: The meshes read lately (:func:`mesh_triangles`), by Coal's own id of the shape (the
#: address of its C++ object), each kept with its Python object, so that the shape stays
#: alive and its id its own while it is here; most recently used last. At most
#: :data:`_TRIANGLES_KEPT` meshes and, beyond the newest, :data:`_TRIANGLES_BUDGET`
#: triangles in all (about 100 MB with their vertices and the shapes held).
_TRIANGLES_KEPT = 64
_TRIANGLES_BUDGET = 2_000_000
_triangles: OrderedDict[int, tuple[Any, np.ndarray, np.ndarray]] = OrderedDict()
_triangles_lock = threading.Lock()


def mesh_triangles(geometry: coal.BVHModelBase | coal.ConvexBase
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A Coal mesh's (or triangulated convex shape's) vertices ``(V, 3)`` (its own frame, m)
    and triangles ``(T, 3)``, arrays of the caller's own.

    Coal hands a mesh's triangles over one call at a time (2-3 us each, 1 s for the 400000
    of an SO-101's meshes), and a robot's first world reads each mesh several times (its
    solids, hulls, pieces, check meshes): each is read once and kept (the last
    :data:`_TRIANGLES_KEPT`; the meshes are never changed once built)."""
    key = int(geometry.id())
    with _triangles_lock:
        kept = _triangles.get(key)
        if kept is not None:
            _triangles.move_to_end(key)
    if kept is None:
        if isinstance(geometry, coal.ConvexBase):
            vertices = np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
            faces = (geometry.polygons(i) for i in range(geometry.num_polygons))
        else:
            vertices = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
            faces = (geometry.tri_indices(i) for i in range(geometry.num_tris))
        triangles = np.array([[t[0], t[1], t[2]] for t in faces],
                             dtype=np.int64).reshape(-1, 3)
        kept = (geometry, vertices, triangles)
        with _triangles_lock:
            _triangles[key] = kept
            while len(_triangles) > 1 and (
                    len(_triangles) > _TRIANGLES_KEPT
                    or sum(len(k[2]) for k in _triangles.values()) > _TRIANGLES_BUDGET):
                _triangles.popitem(last=False)
    return kept[1].copy(), kept[2].copy()


def edge_keys(triangles: np.ndarray, count: int) -> np.ndarray:
    """Each side of each of ``triangles`` ``(T, 3)`` (vertex numbers below ``count``) as one
    integer, its lower vertex times ``count`` plus the higher, unsorted ``(3 T,)``: an edge's
    sides in two triangles give the same key, and the keys sort as the (lower, higher)
    pairs do (``np.unique`` over the pairs as rows took seconds on 100000 triangles)."""
    a = np.concatenate([triangles[:, 0], triangles[:, 1], triangles[:, 2]])
    b = np.concatenate([triangles[:, 1], triangles[:, 2], triangles[:, 0]])
    return np.minimum(a, b) * count + np.maximum(a, b)


def mesh_hull(shape: Any) -> Any | None:
    """The convex hull of a triangle mesh as a Coal convex shape, its bounding box computed;
    None for other shapes, for meshes with no volume and where Coal refuses the hull (a
    RuntimeError: a hull vertex may have at most 255 neighbours, and a fan of more, such as
    a cone's apex over a fine circle, has none). Such a mesh keeps its triangles: slower
    queries, the same verdicts."""
    if not isinstance(shape, coal.BVHModelBase):
        return None
    if not spans_volume(np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)):
        return None
    try:
        shape.buildConvexHull(True, "Qt")
    except RuntimeError:
        return None
    convex = shape.convex
    convex.computeLocalAABB()
    return convex


def robot_hulls(robot: Robot) -> dict[int, Any]:
    """The hulls of the robot's triangle meshes, by geometry index (none for other shapes):
    built once per collision model (a few tens of milliseconds on the xArm7, which every
    world paid before). Where Coal refuses a mesh's hull (:func:`mesh_hull`), the hull of its
    box along its principal axes stands in: looser, but it holds the mesh, and the world
    keeps measuring distances (Centauro's pelvis, 5000 triangles, would have made every
    certified motion of its arm fall back to margin checks on the meshes)."""
    geom = robot.collision_model
    return per_collision_model(geom, "hulls", lambda: {
        g: h for g in range(geom.ngeoms)
        if (h := _distance_hull(geom.geometryObjects[g].geometry)) is not None})


def _distance_hull(shape: Any) -> Any | None:
    """:func:`mesh_hull`, else the hull of the mesh's principal-axes box where Coal refused
    the hull of a mesh that spans a volume; None for other shapes and flat meshes."""
    hull = mesh_hull(shape)
    if hull is not None or not isinstance(shape, coal.BVHModelBase):
        return hull
    vertices = np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    if not spans_volume(vertices):
        return None
    centre = vertices.mean(axis=0)
    _, _, axes = np.linalg.svd(vertices - centre, full_matrices=False)
    local = (vertices - centre) @ axes.T
    low, high = local.min(axis=0), local.max(axis=0)
    corners = np.array([[(high if (k >> i) & 1 else low)[i] for i in range(3)]
                        for k in range(8)])
    return _hull_of(centre + corners @ axes)


def distance_model(geom: pin.GeometryModel, hulls: dict[int, Any]) -> pin.GeometryModel:
    """``geom`` itself, or where ``hulls`` (:func:`robot_hulls`) has some of its geometries,
    a copy (the same objects and pairs) with those as their hulls (or whatever shapes the
    mapping gives: :func:`robot_check_meshes`)."""
    if not hulls:
        return geom
    copy = geom.copy()
    for g, hull in hulls.items():
        copy.geometryObjects[g].geometry = hull
    return copy


def _hull_of(points: np.ndarray) -> Any | None:
    """The hull of ``points`` as a Coal convex shape; None where Coal refuses it
    (see :func:`mesh_hull`)."""
    vec = coal.StdVec_Vec3s()
    vec.extend([np.array(p) for p in points])
    try:
        hull = coal.Convex.convexHull(vec, False, "Qt")
    except RuntimeError:
        return None
    hull.computeLocalAABB()
    return hull


def _groups(centroids: np.ndarray, k: int) -> np.ndarray:
    """A group index per centroid: k-means from farthest-point seeds (the first centroid,
    then each time the one farthest from the seeds so far), so that a mesh always gives the
    same groups."""
    seeds = [centroids[0]]
    nearest = np.linalg.norm(centroids - seeds[0], axis=1)
    for _ in range(1, k):
        seeds.append(centroids[int(np.argmax(nearest))])
        nearest = np.minimum(nearest, np.linalg.norm(centroids - seeds[-1], axis=1))
    # The rounds compiled (core.collision._kernels.kmeans_labels, the NumPy statement's
    # operations in its order, tested against it).
    return kmeans_labels(np.ascontiguousarray(centroids, dtype=float),
                         np.array(seeds, dtype=float), _ROUNDS)


def _triangle_groups(shape: Any, k: int) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """The mesh's vertices and its triangles ``(T, 3)`` in up to ``k`` groups, as
    :func:`mesh_pieces` splits them; None for other shapes and for meshes with no volume."""
    if not isinstance(shape, coal.BVHModelBase) or shape.num_tris == 0:
        return None
    vertices, triangles = mesh_triangles(shape)
    if not spans_volume(vertices[np.unique(triangles)]):
        return None
    centroids = vertices[triangles].mean(axis=1)
    for count in range(min(k, len(triangles)), 1, -1):
        label = _groups(centroids, count)
        groups = [triangles[label == j] for j in range(count) if np.any(label == j)]
        if all(spans_volume(vertices[np.unique(t)]) for t in groups):
            return vertices, groups
    return vertices, [triangles]


def _hulls_of(vertices: np.ndarray, groups: list[np.ndarray]) -> list[Any] | None:
    """Each group's hull (the triangles' corners): :func:`mesh_pieces`; None where Coal
    refuses one of them (the mesh then has no pieces)."""
    hulls = [_hull_of(vertices[np.unique(t)]) for t in groups]
    return None if any(h is None for h in hulls) else hulls


def _obb_mesh(vertices: np.ndarray, triangles: np.ndarray) -> Any:
    """The triangles as a Coal mesh whose bounding volumes are oriented boxes alone: for
    collision checks, which it answers as Coal's usual OBBRSS mesh does (the same
    triangles) and faster, the boxes being all a collision check reads; Coal measures no
    distance on it."""
    mesh = coal.BVHModelOBB()
    mesh.beginModel(len(triangles), len(vertices))
    mesh.addVertices(vertices)
    mesh.addTriangles(triangles)
    mesh.endModel()
    mesh.computeLocalAABB()
    return mesh


def _parts_of(vertices: np.ndarray, groups: list[np.ndarray]) -> list[Any]:
    """Each group of triangles as a mesh of its own (for collision checks only, see
    :func:`_obb_mesh`): :func:`mesh_parts`."""
    return [_obb_mesh(vertices, triangles) for triangles in groups]


def robot_check_meshes(robot: Robot) -> dict[int, Any]:
    """The robot's triangle meshes as :func:`_obb_mesh` gives them, by geometry index, for
    the state and margin checks (same verdicts, measured on the built-in robots at random
    postures among generated scenes, with and without margins; an xArm7 check among them
    22 -> 11 us, a UR10's 27 -> 21, a UR5's 46 -> 42). Made once per collision model."""
    geom = robot.collision_model

    def make() -> dict[int, Any]:
        out = {}
        for g in range(geom.ngeoms):
            shape = geom.geometryObjects[g].geometry
            if isinstance(shape, coal.BVHModelBase) and shape.num_tris:
                out[g] = _obb_mesh(*mesh_triangles(shape))
        return out

    return per_collision_model(geom, "check meshes", make)


def mesh_pieces(shape: Any, k: int = PIECES_PER_MESH) -> list[Any] | None:
    """Up to ``k`` convex pieces whose union holds the triangle mesh ``shape``; None for other
    shapes and for meshes with no volume. Where a group of triangles is flat, the mesh is
    split into fewer groups, down to the one hull of the whole mesh."""
    found = _triangle_groups(shape, k)
    return None if found is None else _hulls_of(*found)


def mesh_parts(shape: Any, k: int = PIECES_PER_MESH) -> list[Any] | None:
    """The triangles of each of :func:`mesh_pieces`' pieces as a mesh of its own, in the
    same order: where a part touches something, so does the whole mesh (Coal's mesh verdict
    is that some triangle touches), at a fraction of the whole mesh's cost."""
    found = _triangle_groups(shape, k)
    return None if found is None else _parts_of(*found)


def _false_touches(robot: Robot, bounding: pin.GeometryModel, owner: np.ndarray
                   ) -> np.ndarray:
    """At each of :data:`SAMPLES` configurations drawn (seeded) within the limits, per self
    pair of the robot's collision model: do the pair's bounding geometries touch (those of
    ``bounding`` whose pair ``owner`` names it) while its meshes keep apart? ``(SAMPLES,
    pairs)``."""
    geom = robot.collision_model
    model, data = robot.model, robot.model.createData()
    mesh_data, bounding_data = plain_geometry_data(geom), plain_geometry_data(bounding)
    lower, upper = robot.limits_around(robot.reference)
    out = np.zeros((SAMPLES, len(geom.collisionPairs)), dtype=bool)
    for n, x in enumerate(np.random.default_rng(0).uniform(lower, upper,
                                                           size=(SAMPLES, robot.dof))):
        pin.updateGeometryPlacements(model, data, bounding, bounding_data, robot.to_q(x))
        pin.computeCollisions(bounding, bounding_data, False)
        touched = np.zeros(len(out[n]), dtype=bool)
        np.logical_or.at(touched, owner,
                         [r.isCollision() for r in bounding_data.collisionResults])
        # Only the pairs whose bounding geometries touch can touch falsely: their meshes
        # alone are asked (each pair's verdict its own, Coal's cached guess being off).
        touching = np.flatnonzero(touched).tolist()
        if touching:
            pin.updateGeometryPlacements(model, data, geom, mesh_data)
            for k in touching:
                out[n, k] = not pin.computeCollision(geom, mesh_data, k)
    return out


def _hull_false_touches(robot: Robot) -> np.ndarray | None:
    """:func:`_false_touches` of the robot's hulls; None where its meshes are their own
    hulls or it has no self pairs. Found once per collision model (the last few are kept)."""
    geom = robot.collision_model

    def make() -> np.ndarray | None:
        hulls = distance_model(geom, robot_hulls(robot))
        if hulls is geom or not len(geom.collisionPairs):
            return None
        return _false_touches(robot, hulls, np.arange(len(geom.collisionPairs)))

    return per_collision_model(geom, "hulls touching", make)


def hulls_loose(robot: Robot) -> bool:
    """Do some self pair's hulls touch while its meshes keep apart, at more than
    :data:`LOOSE_SHARE` of :data:`SAMPLES` configurations drawn (seeded) within the limits?"""
    false = _hull_false_touches(robot)
    return false is not None and bool(np.max(false.sum(axis=0)) > LOOSE_SHARE * SAMPLES)


_cache: OrderedDict[tuple[int, str], tuple[pin.GeometryModel, Any]] = OrderedDict()
# Re-entrant: the pieces are made after the hulls, from within the same lock. Held while a
# value is made, so that two requests' first worlds do not build the same hulls at once
# (building one sets the mesh's own convex shape).
_lock = threading.RLock()


def per_collision_model(geom: pin.GeometryModel, kind: str, make: Callable[[], Any]) -> Any:
    """What ``make`` gives for the collision model ``geom``, made once per model and kind
    (hulls, pieces, the proofs of :mod:`core.collision.apart`; the last few models' are
    kept)."""
    key = (id(geom), kind)
    with _lock:
        entry = _cache.get(key)
        if entry is not None and entry[0] is geom:
            _cache.move_to_end(key)
            return entry[1]
        value = make()
        # The model is held with its value, so its id cannot pass to another one meanwhile.
        _cache[key] = (geom, value)
        while len(_cache) > _KEPT:
            _cache.popitem(last=False)
        return value


def _robot_split(robot: Robot) -> tuple[tuple[tuple[Any, ...] | None, ...],
                                         tuple[tuple[Any, ...] | None, ...]] | None:
    """Per geometry of the robot's collision model, its pieces and their parts (each mesh's
    triangles grouped once for both), where the robot's hulls are loose; else None. Found
    once per collision model (the last few are kept)."""
    geom = robot.collision_model

    def make() -> tuple[tuple[tuple[Any, ...] | None, ...],
                        tuple[tuple[Any, ...] | None, ...]] | None:
        if not hulls_loose(robot):
            return None
        pieces: list[tuple[Any, ...] | None] = []
        parts: list[tuple[Any, ...] | None] = []
        for g in range(geom.ngeoms):
            shape = geom.geometryObjects[g].geometry
            found = _triangle_groups(shape, PIECES_PER_MESH)
            hulls = None if found is None else _hulls_of(*found)
            if found is not None and hulls is None:
                # Coal refused a piece's hull: the mesh is one piece, its distance hull.
                whole = _distance_hull(shape)
                pieces.append(None if whole is None else (whole,))
                parts.append(None if whole is None else (robot_check_meshes(robot)[g],))
                continue
            pieces.append(None if hulls is None else tuple(hulls))
            parts.append(None if found is None else tuple(_parts_of(*found)))
        return tuple(pieces), tuple(parts)

    return per_collision_model(geom, "pieces", make)


def robot_pieces(robot: Robot) -> tuple[tuple[Any, ...] | None, ...] | None:
    """Per geometry of the robot's collision model, its pieces (:func:`mesh_pieces`, None
    where it has none) where the robot's hulls are loose (:func:`hulls_loose`); else None.
    Found once per collision model (the last few are kept)."""
    split = _robot_split(robot)
    return None if split is None else split[0]


def robot_parts(robot: Robot) -> tuple[tuple[Any, ...] | None, ...] | None:
    """:func:`robot_pieces`' counterpart: per geometry the triangles of each of its pieces
    as meshes (:func:`mesh_parts`), None where it has no pieces; None for a robot without
    pieces. Made with the pieces, once per collision model."""
    split = _robot_split(robot)
    return None if split is None else split[1]


def _piece_false_touches(robot: Robot) -> np.ndarray | None:
    """:func:`_false_touches` of the robot's pieces (:func:`robot_pieces`); None where it has
    none or no self pairs. Found once per collision model (the last few are kept)."""
    geom = robot.collision_model

    def make() -> np.ndarray | None:
        split = pieces_model(geom, geom.ngeoms, robot_pieces(robot), robot_parts(robot),
                             distance_model(geom, robot_check_meshes(robot)))
        if split is None or not len(geom.collisionPairs):
            return None
        return _false_touches(robot, split.model, np.asarray(split.owner))

    return per_collision_model(geom, "pieces touching", make)


def pieces_loose(robot: Robot) -> bool:
    """Do the robot's pieces (:func:`robot_pieces`; False where it has none) touch where its
    meshes keep apart, some pair or other, at more than :data:`PIECES_LOOSE_SHARE` of
    :data:`SAMPLES` configurations drawn (seeded) within the limits?"""
    false = _piece_false_touches(robot)
    return false is not None and int(false.any(axis=1).sum()) > PIECES_LOOSE_SHARE * SAMPLES


def loose_pairs(robot: Robot) -> frozenset[tuple[int, int]]:
    """The self pairs (geometry indices of the robot's collision model) whose distance
    geometry, the pieces where the robot has them (:func:`robot_pieces`), else the hulls,
    touches while the meshes keep apart at more than :data:`OWN_COVER_SHARE` of
    :data:`SAMPLES` configurations drawn (seeded) within the limits: a motion's cover
    certifies them on their own (:mod:`core.collision.cover`)."""
    geom = robot.collision_model
    false = (_piece_false_touches(robot) if robot_pieces(robot) is not None
             else _hull_false_touches(robot))
    if false is None:
        return frozenset()
    share = false.mean(axis=0).tolist()
    return frozenset((pair.first, pair.second) for pair, f
                     in zip(geom.collisionPairs, share, strict=True) if f > OWN_COVER_SHARE)


@dataclass(frozen=True)
class PiecesModel:
    """A world's geometry with the robot's meshes as their pieces.

    ``model``: the robot's geometries, each mesh as its pieces (the others as they are), then
    the obstacles, as in the world's own model. ``n_robot``: how many of its geometries are the
    robot's. ``pairs``: per pair of the world's model (the same order), the indices of its
    pairs here, every piece of one side with every piece of the other. ``owner``: per pair
    here, the world's pair it stands for. ``parts``: the same geometries and pairs with each
    piece's own triangles (:func:`mesh_parts`) in place of its hull.
    """

    model: pin.GeometryModel
    n_robot: int
    pairs: tuple[tuple[int, ...], ...]
    owner: tuple[int, ...]
    parts: pin.GeometryModel


def pieces_model(geom: pin.GeometryModel, n_robot: int,
                 pieces: Sequence[tuple[Any, ...] | None] | None,
                 parts: Sequence[tuple[Any, ...] | None] | None,
                 check: pin.GeometryModel) -> PiecesModel | None:
    """The world's model ``geom`` (its first ``n_robot`` geometries the robot's) with the
    robot's meshes as ``pieces`` (:func:`robot_pieces`), and as ``parts``
    (:func:`robot_parts`, the same split); None where there are none. The parts' model takes
    the other geometries from ``check`` (``geom`` with its meshes as the checks' copies,
    :func:`robot_check_meshes`): Coal checks no pair of meshes with different kinds of
    bounding volumes."""
    if pieces is None or parts is None or not any(p is not None for p in pieces[:n_robot]):
        return None
    def split(shapes_of: Sequence[tuple[Any, ...] | None], rest: pin.GeometryModel
              ) -> tuple[pin.GeometryModel, list[list[int]]]:
        out = pin.GeometryModel()
        members: list[list[int]] = []
        for g in range(geom.ngeoms):
            obj = geom.geometryObjects[g]
            own = shapes_of[g] if g < n_robot else None
            shapes = own if own is not None else (rest.geometryObjects[g].geometry,)
            members.append([out.addGeometryObject(pin.GeometryObject(
                obj.name if len(shapes) == 1 else f"{obj.name}#{j}", obj.parentJoint,
                obj.parentFrame, obj.placement, shape)) for j, shape in enumerate(shapes)])
        for pair in geom.collisionPairs:
            for a in members[pair.first]:
                for b in members[pair.second]:
                    out.addCollisionPair(pin.CollisionPair(a, b))
        return out, members

    model, members = split(pieces, geom)
    part_model, _ = split(parts, check)
    groups, owner, start = [], [], 0
    for k, pair in enumerate(geom.collisionPairs):
        count = len(members[pair.first]) * len(members[pair.second])
        groups.append(tuple(range(start, start + count)))
        owner += [k] * count
        start += count
    return PiecesModel(model=model, n_robot=sum(len(members[g]) for g in range(n_robot)),
                       pairs=tuple(groups), owner=tuple(owner), parts=part_model)
