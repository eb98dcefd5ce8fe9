"""Build an immutable :class:`core.model.robot.Robot` from URDF (+ SRDF) text.

One path serves the built-in robots and uploaded ones: pre-parse and validate (``robots.urdf``),
build the Pinocchio model and Coal geometry, check that every ``<collision>`` element became a
geometry, lock the joints that are not planned, give Coal the convex meshes as convex shapes,
set the self-collision pairs and check the reference posture.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from core.collision.hulls import mesh_hull, mesh_triangles, spans_volume
from core.collision.pairs import plain_geometry_data
from core.errors import InvalidRobotError
from core.model.robot import JointKind, Robot
from robots.limits import JointLimits, parse_joint_limits, urdf_limit
from robots.urdf import (
    DEFAULT_URDF_LIMITS,
    PLANNABLE_TYPES,
    SrdfInfo,
    UrdfInfo,
    UrdfLimits,
    parse_srdf,
    parse_urdf,
)

__all__ = ["build_robot"]

logger = logging.getLogger(__name__)

_KINDS = {"revolute": JointKind.REVOLUTE, "continuous": JointKind.CONTINUOUS,
          "prismatic": JointKind.PRISMATIC}


def _planning_joints(info: UrdfInfo, ee_link: str, requested: Sequence[str] | None) -> list[str]:
    if requested is None:
        names = [j for j in info.chain_to(ee_link) if info.joints[j].type != "fixed"]
        if not names:
            raise InvalidRobotError("no movable joint between the root and the end-effector",
                                    field="ee_frame")
    else:
        names = list(requested)
        if not names:
            raise InvalidRobotError("at least one planning joint is required",
                                    field="planning_joints")
        if len(set(names)) != len(names):
            raise InvalidRobotError("planning joints repeat", field="planning_joints")
    for i, name in enumerate(names):
        where = f"planning_joints[{i}]"
        joint = info.joints.get(name)
        if joint is None:
            raise InvalidRobotError(f"no joint named {name!r}", field=where)
        if joint.type not in PLANNABLE_TYPES:
            raise InvalidRobotError(f"joint {name!r} is {joint.type}; only revolute, continuous "
                                    "and prismatic joints can be planned", field=where)
        if joint.mimic is not None:
            raise InvalidRobotError(f"joint {name!r} mimics {joint.mimic!r}; mimic joints "
                                    "cannot be planned", field=where)
    return names


def _rates(info: UrdfInfo, planning: list[str], joint_limits: str | Mapping[str, Any] | None
           ) -> tuple[np.ndarray, np.ndarray, JointLimits | None]:
    """Per planning joint its velocity and effort limits (the URDF's, or ``joint_limits``'
    where it gives them), and the parsed ``joint_limits``. A planned joint needs both: a
    continuous joint may have no ``<limit>`` in its URDF, and then the document gives them."""
    table = (None if joint_limits is None
             else parse_joint_limits(joint_limits, joints=info.joints, planning=planning))
    velocity = np.array([urdf_limit(info.joints[j], "velocity") for j in planning])
    effort = np.array([urdf_limit(info.joints[j], "effort") for j in planning])
    if table is not None and table.velocity is not None:
        velocity = np.array(table.velocity, dtype=float)
    if table is not None and table.effort is not None:
        effort = np.array(table.effort, dtype=float)
    for name, v, e in zip(planning, velocity, effort, strict=True):
        missing = [k for k, x in (("velocity", v), ("effort", e)) if not x > 0.0]
        if missing:
            keys = ", ".join(f"has_{k}_limits and max_{k}" for k in missing)
            raise InvalidRobotError(
                f"joint {name!r} has no positive {' or '.join(missing)} limit: give it in the "
                f"joint's <limit>, or in joint_limits ({keys})", field=f"urdf.joint[{name}].limit")
    return velocity, effort, table


def _shared_names_apart(model: pin.Model) -> dict[str, str]:
    """Rename (in place) each link's frame whose name a joint's frame has too; the new names
    and the old.

    URDFs often give a joint its child link's name ("gripper" in SO-100, "LF_HAA" in ANYmal,
    both from example-robot-data). Pinocchio's reduction to the planning joints finds frames by
    name and refuses a name two frames share; a locked joint's frame it finds by the joint's
    name, so the link's frame gives way while the model is reduced (see
    :func:`_names_restored`)."""
    joints = {f.name for f in model.frames if f.type != pin.FrameType.BODY}
    taken = {f.name for f in model.frames}
    renamed: dict[str, str] = {}
    for i in range(len(model.frames)):
        frame = model.frames[i]
        if frame.type != pin.FrameType.BODY or frame.name not in joints:
            continue
        new, n = f"{frame.name}__link", 1
        while new in taken:
            n += 1
            new = f"{frame.name}__link{n}"
        taken.add(new)
        renamed[new] = frame.name
        frame.name = new
        model.frames[i] = frame
    return renamed


def _names_restored(model: pin.Model, renamed: dict[str, str]) -> None:
    """Give the link frames :func:`_shared_names_apart` renamed their own names back."""
    for i in range(len(model.frames)):
        frame = model.frames[i]
        if frame.name in renamed:
            frame.name = renamed[frame.name]
            model.frames[i] = frame


def _full_configuration(model: pin.Model, info: UrdfInfo, locked: Mapping[str, float],
                        planning: list[str]) -> tuple[np.ndarray, list[int], dict[str, float]]:
    """Neutral ``q`` with locked values set, the joint ids to lock, and the values used."""
    q = pin.neutral(model)
    lock_ids: list[int] = []
    used: dict[str, float] = {}
    for name in locked:
        if name not in info.joints:
            raise InvalidRobotError(f"no joint named {name!r}", field=f"locked_joints.{name}")
        if name in planning:
            raise InvalidRobotError("a planning joint cannot be locked",
                                    field=f"locked_joints.{name}")
    for jid in range(1, model.njoints):
        name = model.names[jid]
        if name in planning:
            continue
        lock_ids.append(jid)
        joint = model.joints[jid]
        if name in locked:
            value = float(locked[name])
            if joint.nq != 1:
                raise InvalidRobotError("only 1-DOF joints take a locked value",
                                        field=f"locked_joints.{name}")
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if not (np.isfinite(value) and lo - 1e-9 <= value <= hi + 1e-9):
                raise InvalidRobotError(f"value must lie in [{lo:g}, {hi:g}]",
                                        field=f"locked_joints.{name}")
            q[joint.idx_q] = value
            used[name] = value
        elif joint.nq == 1:
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            # Unstated locked joints sit at 0, or the nearest limit when 0 is outside them.
            q[joint.idx_q] = float(np.clip(0.0, lo, hi))
            used[name] = float(q[joint.idx_q])
    return q, lock_ids, used


def _self_pairs(geom: pin.GeometryModel, links: list[str], info: UrdfInfo,
                srdf: SrdfInfo | None) -> list[tuple[int, int]]:
    """Self-collision pairs: geometries on different bodies, except links joined directly by
    a URDF joint (their meshes touch at the joint by construction) and the SRDF's disabled
    pairs."""
    adjacent = {frozenset((j.parent, j.child)) for j in info.joints.values()}
    disabled = srdf.disabled_pairs if srdf is not None else frozenset()
    pairs = []
    for i in range(geom.ngeoms):
        ji = geom.geometryObjects[i].parentJoint
        for j in range(i + 1, geom.ngeoms):
            if ji == geom.geometryObjects[j].parentJoint:
                continue  # one rigid body
            link_pair = frozenset((links[i], links[j]))
            if link_pair in adjacent or link_pair in disabled:
                continue
            pairs.append((i, j))
    return pairs


#: A triangle mesh becomes its convex hull when every point of every triangle lies within this
#: distance (m) of the hull's boundary: the convex shape then adds at most this much to the
#: surface. (The Panda's meshes are convex, triangulated a little differently from their hulls:
#: within 0.7 mm.)
CONVEX_TOLERANCE_M = 1e-3
#: Point-facet tests (triangles times hull facets) allowed per mesh for that decision; larger
#: meshes stay triangle meshes.
CONVEX_TEST_BUDGET = 50_000_000


def _is_convex(vertices: np.ndarray, triangles: np.ndarray) -> bool:
    """Does every triangle lie within :data:`CONVEX_TOLERANCE_M` of the boundary of the
    vertices' convex hull?

    A point's depth in the hull is the least of its distances to the facets' planes. At a
    triangle's centroid let facet f give the least, d; each corner is at a distance >= 0 from
    f's plane and the three average to d, so none is farther than 3 d, and neither is any
    point of the triangle (its distances are weighted averages of the corners'): every point
    of the triangle is within 3 d of the boundary.
    """
    if len(vertices) < 4 or len(triangles) < 4:
        return False
    if len(np.unique(triangles)) != len(vertices):
        return False  # a vertex no triangle uses would widen the hull
    if not spans_volume(vertices):
        return False  # flat or thinner: no solid to stand for it (and Coal's qhull would crash)
    try:
        hull = ConvexHull(vertices)
    except QhullError:
        return False
    centroids = vertices[triangles].mean(axis=1)
    if len(centroids) * len(hull.equations) > CONVEX_TEST_BUDGET:
        return False
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    chunk = max(1, CONVEX_TEST_BUDGET // (20 * len(hull.equations)))
    for i in range(0, len(centroids), chunk):
        # Signed distances to the facets' planes (<= 0 inside): minus the largest is the depth.
        depth = -(centroids[i:i + chunk] @ normals.T + offsets).max(axis=1)
        if np.any(3.0 * depth > CONVEX_TOLERANCE_M):
            return False
    return True


def _convex_shapes(geom: pin.GeometryModel) -> None:
    """Give Coal each convex triangle mesh as its convex hull (in place).

    Coal checks a triangle mesh triangle by triangle, a convex shape by GJK on its support
    points: the latter is several times cheaper per pair (more with security margins, where
    many triangles come near), and it treats the shape as the solid the mesh bounds, so a
    geometry wholly inside another (the Panda's finger inside its link 5 at some postures)
    collides, where triangle tests find no crossing. Meshes that are not convex keep their
    triangles: their hull would add volume the link does not have.
    """
    for obj in geom.geometryObjects:
        shape = obj.geometry
        if not isinstance(shape, coal.BVHModelBase):
            continue
        vertices, triangles = mesh_triangles(shape)
        if not _is_convex(vertices, triangles):
            continue
        convex = mesh_hull(shape)
        if convex is not None:  # always, for a convex mesh (it spans a volume)
            obj.geometry = convex


def _group(srdf: SrdfInfo | None, group: str, info: UrdfInfo, ee_frame: str | None
           ) -> tuple[list[str], str]:
    """The planning joints of SRDF group ``group`` (its movable joints, in tree order) and
    the end-effector link: ``ee_frame`` if given, else the parent link of the SRDF end
    effector attached to the group (by ``parent_group``, else by a link of the group), else
    the tip of the group's joints."""
    if srdf is None or group not in srdf.groups:
        known = sorted(srdf.groups) if srdf is not None else []
        raise InvalidRobotError(f"no SRDF group named {group!r}; the SRDF defines {known}",
                                field="group")
    members = set(srdf.groups[group])
    order = [j for j in info.joints if j in members]  # put in tree order once built
    planning = [j for j in order if info.joints[j].type in PLANNABLE_TYPES
                and info.joints[j].mimic is None]
    if not planning:
        raise InvalidRobotError(f"group {group!r} holds no movable joint of this URDF",
                                field="group")
    if ee_frame is not None:
        return planning, ee_frame
    links = {info.joints[j].child for j in order}
    for parent, parent_group in srdf.end_effectors.values():
        if parent_group == group:
            return planning, parent
    for parent, parent_group in srdf.end_effectors.values():
        if not parent_group and parent in links:
            return planning, parent
    return planning, info.joints[planning[-1]].child


def build_robot(urdf: str, *, name: str, ee_frame: str | None, srdf: str | None = None,
                mesh_resolver: Callable[[str], str] | None = None,
                planning_joints: Sequence[str] | None = None,
                locked_joints: Mapping[str, float] | None = None,
                reference: Sequence[float] | Mapping[str, float] | str | None = None,
                limits: UrdfLimits = DEFAULT_URDF_LIMITS, description: str = "",
                acceleration_limit: Sequence[float] | None = None,
                jerk_limit: Sequence[float] | None = None,
                joint_limits: str | Mapping[str, Any] | None = None,
                group: str | None = None) -> Robot:
    """Validate and build a robot reduced to its planning joints.

    Args:
        urdf: URDF text. Mesh references are passed through ``mesh_resolver``.
        name: name or content id the robot is registered under.
        ee_frame: link (or frame) whose origin is the end-effector point.
        srdf: optional SRDF text; its ``disable_collisions`` filter the self pairs.
        mesh_resolver: maps a normalised relative mesh name to a readable path, or raises.
        planning_joints: joints to plan, in order; default the movable joints from the root
            to ``ee_frame``.
        locked_joints: values (rad or m) for joints that are not planned; others sit at 0.
        reference: a posture in joint coordinates (list in planning-joint order, or a mapping),
            or the name of an SRDF ``group_state``; default all zeros clipped to the limits.
        limits: bounds on the description's size.
        acceleration_limit, jerk_limit: per planning joint (the URDF has neither), or None.
        joint_limits: MoveIt's ``joint_limits.yaml`` (text, or its parsed structure): velocity
            (at most the URDF's), acceleration and jerk limits and the default scaling
            factors (:mod:`robots.limits`); not together with ``acceleration_limit`` or
            ``jerk_limit``.
        group: an SRDF planning group: its movable joints are the planning joints and its end
            effector the default ``ee_frame``; the other joints are locked at the group state
            ``reference`` names (or 0), unless ``locked_joints`` says otherwise.
    """
    info = parse_urdf(urdf, limits=limits, mesh_resolver=mesh_resolver)
    srdf_info = (parse_srdf(srdf, links=info.links, joints=info.joints, limits=limits)
                 if srdf is not None else None)
    locked = dict(locked_joints or {})
    if group is not None:
        if planning_joints is not None:
            raise InvalidRobotError("give a group or planning_joints, not both", field="group")
        planning_joints, ee_frame = _group(srdf_info, group, info, ee_frame)
        if isinstance(reference, str) and srdf_info is not None:
            state = srdf_info.group_states.get(reference, {})
            locked = {j: v for j, v in state.items()
                      if j not in planning_joints and info.joints[j].type in PLANNABLE_TYPES
                      and info.joints[j].mimic is None} | locked
    if ee_frame is None:
        raise InvalidRobotError("give the end-effector link, or a group whose SRDF end "
                                "effector names it", field="ee_frame")
    if not isinstance(ee_frame, str) or ee_frame not in info.links:
        raise InvalidRobotError(f"no link named {ee_frame!r}", field="ee_frame")
    planning = _planning_joints(info, ee_frame, planning_joints)
    if joint_limits is not None and (acceleration_limit is not None or jerk_limit is not None):
        raise InvalidRobotError("give the limits once: joint_limits or acceleration_limit "
                                "and jerk_limit", field="joint_limits")
    # Before any native call, so that its errors name the joint.
    velocity, effort, table = _rates(info, planning, joint_limits)

    try:
        full_model = pin.buildModelFromXML(info.xml)
        full_geom = pin.buildGeomFromUrdfString(full_model, info.xml, pin.COLLISION)
    except Exception:  # native messages hold server paths: never echo them
        logger.exception("Pinocchio could not build robot %s", name)
        raise InvalidRobotError("the robot description could not be built (check the mesh "
                                "files and joint definitions)", field="urdf") from None
    if full_geom.ngeoms != info.n_collisions:
        raise InvalidRobotError(f"{info.n_collisions} <collision> elements gave "
                                f"{full_geom.ngeoms} geometries", field="urdf")

    q_full, lock_ids, used = _full_configuration(full_model, info, locked, planning)
    renamed = _shared_names_apart(full_model)
    try:
        model, geom = pin.buildReducedModel(full_model, full_geom, lock_ids, q_full)
    except ValueError:
        # With nothing to lock the full model is the reduced one.
        if lock_ids:
            raise InvalidRobotError("the model could not be reduced to its planning joints",
                                    field="urdf") from None
        model, geom = full_model, full_geom
    _names_restored(model, renamed)
    # buildReducedModel keeps joints in tree order; the robot's order must be the caller's.
    order = [model.names[j] for j in range(1, model.njoints)]
    if order != planning:
        if planning_joints is not None and group is None:  # a group's order is the tree's
            raise InvalidRobotError(f"planning joints must be listed in tree order: {order}",
                                    field="planning_joints")
        planning = order
        velocity, effort, table = _rates(info, planning, joint_limits)  # in this order
    links = [model.frames[g.parentFrame].name for g in geom.geometryObjects]
    _convex_shapes(geom)
    geom.removeAllCollisionPairs()
    for i, j in _self_pairs(geom, links, info, srdf_info):
        geom.addCollisionPair(pin.CollisionPair(i, j))

    kinds = tuple(_KINDS[info.joints[j].type] for j in planning)
    lower = np.array([-np.inf if k is JointKind.CONTINUOUS else model.lowerPositionLimit[
        model.joints[i + 1].idx_q] for i, k in enumerate(kinds)])
    upper = np.array([np.inf if k is JointKind.CONTINUOUS else model.upperPositionLimit[
        model.joints[i + 1].idx_q] for i, k in enumerate(kinds)])
    scaling = (1.0, 1.0)
    if table is not None:
        acceleration_limit, jerk_limit = table.acceleration, table.jerk
        scaling = (table.velocity_scaling, table.acceleration_scaling)

    ref = _reference(reference, planning, lower, upper, srdf_info)
    robot = Robot(name=name, model=model, collision_model=geom, ee_frame=ee_frame,
                  joint_names=tuple(planning), joint_kinds=kinds, lower=lower, upper=upper,
                  velocity_limit=velocity, effort_limit=effort, reference=ref,
                  locked_joints=used, geometry_links=tuple(links), description=description,
                  acceleration_limit=(None if acceleration_limit is None
                                      else np.asarray(acceleration_limit, dtype=float)),
                  jerk_limit=None if jerk_limit is None else np.asarray(jerk_limit, dtype=float),
                  warnings=() if srdf_info is None else srdf_info.warnings,
                  groups=() if srdf_info is None else tuple(
                      (g, tuple(j for j in joints if info.joints[j].type in PLANNABLE_TYPES))
                      for g, joints in srdf_info.groups.items() if joints),
                  velocity_scaling=scaling[0], acceleration_scaling=scaling[1])
    if srdf_info is None:
        robot = _without_always_colliding(robot)
    if reference is None:
        robot = _free_default_reference(robot, srdf_info)
    contact = _SelfContacts(robot).first(robot.reference)
    if contact is not None:
        always = _always_touching(robot, contact)
        raise InvalidRobotError(
            f"the reference posture is in self-collision ({contact[0]} with {contact[1]}); "
            + (f"they touch at every one of {ALWAYS_SAMPLES} sampled postures, so no "
               "reference is free: disable the pair of links in the SRDF (MoveIt's setup "
               "assistant marks such pairs 'Always')" if always else
               "give another reference or disable the pair in the SRDF"), field="reference")
    return robot


def _always_touching(robot: Robot, contact: tuple[str, str]) -> bool:
    """Do the geometries ``contact`` names touch at every one of :data:`ALWAYS_SAMPLES` seeded
    postures within the limits (:func:`_always_samples`)?"""
    geom = robot.collision_model
    names = [g.name for g in geom.geometryObjects]
    wanted = {names.index(contact[0]), names.index(contact[1])}
    pair = next((k for k, p in enumerate(geom.collisionPairs)
                 if {p.first, p.second} == wanted), None)
    if pair is None:
        return False
    contacts = _SelfContacts(robot)
    return all(pair in contacts.touching(x) for x in _always_samples(robot))


def _reference(reference: Sequence[float] | Mapping[str, float] | str | None,
               planning: list[str], lower: np.ndarray, upper: np.ndarray,
               srdf: SrdfInfo | None) -> np.ndarray:
    if reference is None:
        ref = np.clip(np.zeros(len(planning)), lower, upper)
    elif isinstance(reference, str):
        if srdf is None or reference not in srdf.group_states:
            raise InvalidRobotError(f"no SRDF group_state named {reference!r}", field="reference")
        state = srdf.group_states[reference]
        ref = np.array([state.get(j, 0.0) for j in planning])
    elif isinstance(reference, Mapping):
        unknown = set(reference) - set(planning)
        if unknown:
            raise InvalidRobotError(f"not planning joints: {sorted(unknown)}", field="reference")
        ref = np.array([float(reference.get(j, 0.0)) for j in planning])
    else:
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (len(planning),):
            raise InvalidRobotError(f"expected {len(planning)} values", field="reference")
    if not np.all(np.isfinite(ref)):
        raise InvalidRobotError("values must be finite", field="reference")
    outside = np.flatnonzero((ref < lower - 1e-9) | (ref > upper + 1e-9))
    if outside.size:
        raise InvalidRobotError(f"joint {planning[outside[0]]!r} is outside its limits",
                                field="reference")
    return ref


class _SelfContacts:
    """The robot's self pairs in contact at a posture, with one Pinocchio workspace for all
    the postures asked (the reference search asks hundreds; a geometry data of a thousand
    pairs costs milliseconds to make)."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.data = robot.model.createData()
        self.gdata = plain_geometry_data(robot.collision_model)

    def touching(self, x: np.ndarray, *, first: bool = False) -> list[int]:
        """Indices of the collision model's pairs in contact at ``x`` (only the first one
        found with ``first``)."""
        geom = self.robot.collision_model
        pin.computeCollisions(self.robot.model, self.data, geom, self.gdata,
                              self.robot.to_q(x), first)
        hits = [k for k, r in enumerate(self.gdata.collisionResults) if r.isCollision()]
        return hits[:1] if first else hits

    def first(self, x: np.ndarray) -> tuple[str, str] | None:
        """The first self pair in contact at ``x`` (their geometry names), or None."""
        hits = self.touching(x, first=True)
        if not hits:
            return None
        geom = self.robot.collision_model
        pair = geom.collisionPairs[hits[0]]
        return (geom.geometryObjects[pair.first].name, geom.geometryObjects[pair.second].name)


#: Without an SRDF, a self pair in contact at this share of :data:`ALWAYS_SAMPLES` seeded
#: postures within the limits is taken for a part of the design (a lift inside its column, a
#: cover over a joint) and not checked, as MoveIt's setup assistant disables pairs "always in
#: collision" (there at 95% of its samples; here at every one, since a pair that keeps apart
#: anywhere within the limits is a real constraint).
ALWAYS_SHARE = 1.0
ALWAYS_SAMPLES = 100


def _always_samples(robot: Robot) -> np.ndarray:
    """The :data:`ALWAYS_SAMPLES` seeded postures within the limits that say which pairs
    touch always ``(ALWAYS_SAMPLES, dof)``."""
    lower, upper = robot.limits_around(robot.reference)
    return lower + (upper - lower) * np.random.default_rng(0).random((ALWAYS_SAMPLES,
                                                                      robot.dof))


def _without_always_colliding(robot: Robot) -> Robot:
    """``robot`` with the self pairs of links that touch at nearly every posture
    (:data:`ALWAYS_SHARE`; links, as an SRDF names them: any of their geometries) removed from
    its collision model, each link pair named in a warning."""
    geom = robot.collision_model
    if not len(geom.collisionPairs):
        return robot
    links = robot.geometry_links
    names = [tuple(sorted((links[p.first], links[p.second]))) for p in geom.collisionPairs]
    contacts = _SelfContacts(robot)
    hits: dict[tuple[str, ...], int] = dict.fromkeys(names, 0)
    for x in _always_samples(robot):
        for name in {names[k] for k in contacts.touching(x)}:
            hits[name] += 1
    always = [n for n in hits if hits[n] >= ALWAYS_SHARE * ALWAYS_SAMPLES]
    if not always:
        return robot
    for k in reversed(range(len(names))):  # from the last, so the indices before stay
        if names[k] in always:
            geom.removeCollisionPair(geom.collisionPairs[k])
    warnings = tuple(
        ("self_pairs", f"links {a} and {b} touch at {hits[(a, b)]} of {ALWAYS_SAMPLES} "
         "sampled postures: taken as always in collision by design and not checked (give an "
         "SRDF to decide otherwise)") for a, b in always)
    return dataclasses.replace(robot, warnings=(*robot.warnings, *warnings))


#: Where the zero posture of a robot registered without a reference is in self-collision (or
#: more than its drives hold against gravity), the usable posture nearest it is sought among
#: this many seeded draws per spread, the spreads (rad or m about zero, within the limits)
#: widening until one holds a usable draw.
REFERENCE_DRAWS = 200
REFERENCE_SPREADS = (0.1, 0.2, 0.4, 0.8, 1.6, 3.2)


def _free_default_reference(robot: Robot, srdf: SrdfInfo | None) -> Robot:
    """``robot`` with a usable default reference: the zero posture (clipped to the limits)
    where it is free of self-collision and its drives hold it against gravity
    (:meth:`Robot.holds_still`); else the first such SRDF ``group_state`` (its other joints at
    zero), else the seeded draw nearest the zero posture; the robot's warnings say which.
    Many arms fold onto themselves at zero (a Kinova Jaco's, a Unitree Z1's), Baxter's
    description cannot hold its arm stretched out there, and a user who gave no reference
    should get a robot whose default start plans, not a refusal. Unchanged where nothing is
    found (the caller then refuses a self-collision, naming the pair)."""

    contacts = _SelfContacts(robot)

    def usable(x: np.ndarray) -> bool:
        return contacts.first(x) is None and robot.holds_still(x)

    contact = contacts.first(robot.reference)
    if contact is None and robot.holds_still(robot.reference):
        return robot
    lower, upper = robot.limits_around(robot.reference)
    chosen, how = None, ""
    for name, state in (srdf.group_states.items() if srdf is not None else ()):
        x = np.array([state.get(j, 0.0) for j in robot.joint_names])
        if np.all(x >= lower) and np.all(x <= upper) and usable(x):
            chosen, how = x, f"the SRDF group_state {name!r}"
            break
    rng = np.random.default_rng(0)
    for spread in REFERENCE_SPREADS if chosen is None else ():
        draws = np.clip(robot.reference + rng.uniform(-spread, spread,
                                                      size=(REFERENCE_DRAWS, robot.dof)),
                        lower, upper)
        free = [x for x in draws if usable(x)]
        if free:
            chosen = min(free, key=lambda x: float(np.linalg.norm(x - robot.reference)))
            how = "the nearest usable posture found"
            break
    if chosen is None:
        return robot
    problem = (f"is in self-collision ({contact[0]} with {contact[1]})" if contact is not None
               else f"asks gravity for {robot.gravity_ratio(robot.reference):.3f} times an "
               "effort limit")
    message = (f"the zero posture {problem}; the reference (the default start) is {how}: "
               + ", ".join(f"{v:.3f}" for v in chosen))
    return dataclasses.replace(robot, reference=chosen,
                               warnings=(*robot.warnings, ("reference", message)))
