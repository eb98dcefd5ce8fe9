"""Safe pre-parse of URDF and SRDF text before Pinocchio sees it.

Pinocchio's URDF parser recurses per joint (a very deep chain overflows the stack), accepts NaN
and non-positive sizes (the geometry is then silently dropped or never collides), accepts lower
limits above upper ones and resolves mesh paths anywhere on the server. Everything here is
checked in Python first, with ``defusedxml``, and mesh references are rewritten into the robot's
own file set so that no path outside it is ever opened.
"""

from __future__ import annotations

import math
import posixpath
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from core.errors import InvalidRobotError, ResourceLimitError

__all__ = [
    "DEFAULT_URDF_LIMITS",
    "MESH_EXTENSIONS",
    "JointInfo",
    "SrdfInfo",
    "UrdfInfo",
    "UrdfLimits",
    "normalise_mesh_name",
    "parse_srdf",
    "parse_urdf",
]

#: Mesh formats the loader accepts; anything else is refused before it reaches assimp.
MESH_EXTENSIONS = frozenset({".stl", ".dae", ".obj", ".ply"})

# Joint types Pinocchio builds from URDF; the planner handles the 1-DOF ones.
_JOINT_TYPES = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
PLANNABLE_TYPES = frozenset({"revolute", "continuous", "prismatic"})


@dataclass(frozen=True, kw_only=True)
class UrdfLimits:
    """Bounds on an uploaded robot, chosen far above real arms and far below native failure.

    Pinocchio's parser recursion overflowed at a few thousand joints; 64 levels leave a wide
    margin while covering any arm (a Panda has 11 levels).
    """

    max_urdf_bytes: int = 2_000_000
    max_links: int = 256
    max_joints: int = 256
    max_depth: int = 64
    max_collisions: int = 512
    max_mesh_files: int = 64
    max_mesh_bytes: int = 32_000_000
    max_abs_coordinate_m: float = 100.0


DEFAULT_URDF_LIMITS = UrdfLimits()


@dataclass(frozen=True, kw_only=True)
class JointInfo:
    name: str
    type: str
    parent: str
    child: str
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    mimic: str | None = None


@dataclass(frozen=True, kw_only=True)
class UrdfInfo:
    """What the pre-parse learned: the tree, the joints, and the rewritten XML."""

    name: str
    root_link: str
    links: tuple[str, ...]
    joints: Mapping[str, JointInfo]
    n_collisions: int
    xml: str
    mesh_names: tuple[str, ...] = ()
    parent_joint_of_link: Mapping[str, str] = field(default_factory=dict)

    def chain_to(self, link: str) -> list[str]:
        """Joints from the root to ``link``, root first."""
        chain: list[str] = []
        while link in self.parent_joint_of_link:
            joint = self.joints[self.parent_joint_of_link[link]]
            chain.append(joint.name)
            link = joint.parent
        return chain[::-1]


def _parse_xml(text: str, what: str, max_bytes: int) -> ET.Element:
    if not isinstance(text, str) or not text.strip():
        raise InvalidRobotError(f"{what} is empty", field=what)
    if len(text.encode("utf-8")) > max_bytes:
        raise ResourceLimitError(f"{what} is larger than {max_bytes} bytes", field=what)
    try:
        return SafeET.fromstring(text, forbid_dtd=True)
    except DefusedXmlException:
        raise InvalidRobotError(f"{what} uses DTDs or entities, which are not allowed",
                                field=what) from None
    except ET.ParseError as exc:
        raise InvalidRobotError(f"{what} is not well-formed XML ({exc.position[0]}:"
                                f"{exc.position[1]})", field=what) from None


def _floats(text: str | None, n: int, where: str, *, default: str | None = None,
            bound: float = math.inf) -> list[float]:
    raw = text if text is not None else default
    if raw is None:
        raise InvalidRobotError("missing value", field=where)
    try:
        values = [float(v) for v in raw.split()]
    except ValueError:
        raise InvalidRobotError(f"not a list of numbers: {raw[:40]!r}", field=where) from None
    if len(values) != n:
        raise InvalidRobotError(f"expected {n} numbers, got {len(values)}", field=where)
    for v in values:
        if not math.isfinite(v):
            raise InvalidRobotError("numbers must be finite", field=where)
        if abs(v) > bound:
            raise InvalidRobotError(f"magnitude above {bound}", field=where)
    return values


def _positive(value: str | None, where: str, bound: float) -> float:
    (v,) = _floats(value, 1, where, bound=bound)
    if v <= 0.0:
        raise InvalidRobotError("must be positive", field=where)
    return v


def _check_origin(elem: ET.Element, where: str, limits: UrdfLimits) -> None:
    origin = elem.find("origin")
    if origin is None:
        return
    _floats(origin.get("xyz"), 3, f"{where}.origin.xyz", default="0 0 0",
            bound=limits.max_abs_coordinate_m)
    _floats(origin.get("rpy"), 3, f"{where}.origin.rpy", default="0 0 0", bound=100.0)


def normalise_mesh_name(name: str) -> str:
    """A relative, normalised POSIX name for a mesh, or an error for anything that escapes.

    ``package://pkg/meshes/a.stl`` becomes ``pkg/meshes/a.stl``. Absolute paths, ``file://``
    URIs, ``..`` components, back-slashes and unknown extensions are refused. The message is the
    same for every refusal so it cannot be used to probe the server's files.
    """
    bad = InvalidRobotError("mesh references must be relative names of uploaded mesh files "
                            f"with one of the extensions {sorted(MESH_EXTENSIONS)}")
    if not isinstance(name, str) or not name or "\\" in name or "\x00" in name:
        raise bad
    rel = name[len("package://"):] if name.startswith("package://") else name
    if "://" in rel or rel.startswith("/"):
        raise bad
    parts = rel.split("/")
    if any(p in ("..", "") for p in parts[:-1]) or parts[-1] in ("", ".", ".."):
        raise bad
    norm = posixpath.normpath(rel)
    if norm.startswith("..") or norm.startswith("/"):
        raise bad
    if posixpath.splitext(norm)[1].lower() not in MESH_EXTENSIONS:
        raise bad
    return norm


def _check_geometry(geom: ET.Element | None, where: str, limits: UrdfLimits,
                    mesh_resolver: Callable[[str], str] | None, meshes: list[str]) -> None:
    if geom is None or len(geom) != 1:
        raise InvalidRobotError("needs exactly one shape", field=f"{where}.geometry")
    shape = geom[0]
    at = f"{where}.geometry.{shape.tag}"
    bound = limits.max_abs_coordinate_m
    if shape.tag == "box":
        size = _floats(shape.get("size"), 3, f"{at}.size", bound=bound)
        if min(size) <= 0.0:
            raise InvalidRobotError("box sides must be positive", field=f"{at}.size")
    elif shape.tag == "sphere":
        _positive(shape.get("radius"), f"{at}.radius", bound)
    elif shape.tag in ("cylinder", "capsule"):
        _positive(shape.get("radius"), f"{at}.radius", bound)
        _positive(shape.get("length"), f"{at}.length", bound)
    elif shape.tag == "mesh":
        if shape.get("scale") is not None:
            scale = _floats(shape.get("scale"), 3, f"{at}.scale", bound=1e3)
            if min(abs(s) for s in scale) < 1e-9:
                raise InvalidRobotError("mesh scale must be non-zero", field=f"{at}.scale")
        filename = shape.get("filename")
        if mesh_resolver is None:
            raise InvalidRobotError("this robot has no mesh files", field=f"{at}.filename")
        try:
            resolved = mesh_resolver(normalise_mesh_name(filename or ""))
        except InvalidRobotError as exc:
            raise exc.at(f"{at}.filename") from None
        meshes.append(resolved)
        shape.set("filename", resolved)
    else:
        raise InvalidRobotError(f"unsupported shape {shape.tag!r}", field=f"{where}.geometry")


def parse_urdf(text: str, *, limits: UrdfLimits = DEFAULT_URDF_LIMITS,
               mesh_resolver: Callable[[str], str] | None = None,
               field_name: str = "urdf") -> UrdfInfo:
    """Validate a URDF and return its structure with mesh names rewritten by ``mesh_resolver``.

    ``mesh_resolver`` takes a normalised relative name (see :func:`normalise_mesh_name`) and
    returns the path Pinocchio should open, or raises :class:`InvalidRobotError`. Only
    ``<collision>`` geometry is validated and kept; ``<visual>`` elements are dropped, since
    planning never loads them.
    """
    root = _parse_xml(text, field_name, limits.max_urdf_bytes)
    if root.tag != "robot":
        raise InvalidRobotError("the root element must be <robot>", field=field_name)
    links = root.findall("link")
    joints = root.findall("joint")
    if not links:
        raise InvalidRobotError("the robot has no links", field=f"{field_name}.link")
    if len(links) > limits.max_links:
        raise ResourceLimitError(f"more than {limits.max_links} links", field=f"{field_name}.link")
    if len(joints) > limits.max_joints:
        raise ResourceLimitError(f"more than {limits.max_joints} joints",
                                 field=f"{field_name}.joint")

    link_names: list[str] = []
    meshes: list[str] = []
    n_collisions = 0
    for i, link in enumerate(links):
        name = link.get("name")
        where = f"{field_name}.link[{name or i}]"
        if not name:
            raise InvalidRobotError("link without a name", field=where)
        if name in link_names:
            raise InvalidRobotError("duplicate link name", field=where)
        link_names.append(name)
        for visual in link.findall("visual"):
            link.remove(visual)
        for c, coll in enumerate(link.findall("collision")):
            n_collisions += 1
            if n_collisions > limits.max_collisions:
                raise ResourceLimitError(f"more than {limits.max_collisions} collision elements",
                                         field=where)
            _check_origin(coll, f"{where}.collision[{c}]", limits)
            _check_geometry(coll.find("geometry"), f"{where}.collision[{c}]", limits,
                            mesh_resolver, meshes)
        inertial = link.find("inertial")
        if inertial is not None:
            _check_origin(inertial, f"{where}.inertial", limits)
            mass = inertial.find("mass")
            if mass is not None:
                (m,) = _floats(mass.get("value"), 1, f"{where}.inertial.mass", bound=1e6)
                if m < 0.0:
                    raise InvalidRobotError("mass must not be negative",
                                            field=f"{where}.inertial.mass")
            inertia = inertial.find("inertia")
            if inertia is not None:
                for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                    _floats(inertia.get(key), 1, f"{where}.inertial.inertia.{key}",
                            default="0", bound=1e6)

    infos: dict[str, JointInfo] = {}
    parent_joint_of_link: dict[str, str] = {}
    link_set = set(link_names)
    for i, joint in enumerate(joints):
        name = joint.get("name")
        where = f"{field_name}.joint[{name or i}]"
        if not name:
            raise InvalidRobotError("joint without a name", field=where)
        if name in infos:
            raise InvalidRobotError("duplicate joint name", field=where)
        jtype = joint.get("type", "")
        if jtype not in _JOINT_TYPES:
            raise InvalidRobotError(f"unsupported joint type {jtype!r}", field=f"{where}.type")
        parent_el, child_el = joint.find("parent"), joint.find("child")
        parent = parent_el.get("link", "") if parent_el is not None else ""
        child = child_el.get("link", "") if child_el is not None else ""
        if parent not in link_set:
            raise InvalidRobotError("parent link is not defined", field=f"{where}.parent")
        if child not in link_set:
            raise InvalidRobotError("child link is not defined", field=f"{where}.child")
        if child in parent_joint_of_link:
            raise InvalidRobotError("link has two parent joints", field=f"{where}.child")
        parent_joint_of_link[child] = name
        _check_origin(joint, where, limits)
        lower = upper = velocity = effort = None
        if jtype in ("revolute", "continuous", "prismatic"):
            axis_el = joint.find("axis")
            axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3,
                           f"{where}.axis.xyz", default="1 0 0", bound=1e6)
            if math.fsum(a * a for a in axis) < 1e-12:
                raise InvalidRobotError("joint axis must not be zero", field=f"{where}.axis.xyz")
            limit = joint.find("limit")
            if limit is None and jtype != "continuous":
                raise InvalidRobotError("a <limit> is required", field=f"{where}.limit")
            if limit is not None:
                if jtype != "continuous":
                    (lower,) = _floats(limit.get("lower"), 1, f"{where}.limit.lower",
                                       default="0", bound=1e4)
                    (upper,) = _floats(limit.get("upper"), 1, f"{where}.limit.upper",
                                       default="0", bound=1e4)
                    if lower > upper:
                        raise InvalidRobotError("lower limit is above the upper limit",
                                                field=f"{where}.limit")
                (velocity,) = _floats(limit.get("velocity"), 1, f"{where}.limit.velocity",
                                      default="0", bound=1e4)
                (effort,) = _floats(limit.get("effort"), 1, f"{where}.limit.effort",
                                    default="0", bound=1e6)
                if velocity < 0 or effort < 0:
                    raise InvalidRobotError("velocity and effort limits must not be negative",
                                            field=f"{where}.limit")
        mimic_el = joint.find("mimic")
        mimic = mimic_el.get("joint") if mimic_el is not None else None
        infos[name] = JointInfo(name=name, type=jtype, parent=parent, child=child, lower=lower,
                                upper=upper, velocity=velocity, effort=effort, mimic=mimic)

    roots = [name for name in link_names if name not in parent_joint_of_link]
    if len(roots) != 1:
        raise InvalidRobotError(f"the links must form one tree, found {len(roots)} roots",
                                field=f"{field_name}.joint")
    # Depth by iteration (never recursion), which also proves the tree has no cycle.
    depth: dict[str, int] = {roots[0]: 0}
    children: dict[str, list[str]] = {}
    for info in infos.values():
        children.setdefault(info.parent, []).append(info.child)
    stack = [roots[0]]
    while stack:
        here = stack.pop()
        for child in children.get(here, []):
            depth[child] = depth[here] + 1
            if depth[child] > limits.max_depth:
                raise ResourceLimitError(f"kinematic chain deeper than {limits.max_depth}",
                                         field=f"{field_name}.joint")
            stack.append(child)
    if len(depth) != len(link_names):
        raise InvalidRobotError("the joints form a cycle", field=f"{field_name}.joint")

    return UrdfInfo(name=root.get("name", "robot"), root_link=roots[0], links=tuple(link_names),
                    joints=infos, n_collisions=n_collisions,
                    xml=ET.tostring(root, encoding="unicode"), mesh_names=tuple(meshes),
                    parent_joint_of_link=parent_joint_of_link)


@dataclass(frozen=True, kw_only=True)
class SrdfInfo:
    """Disabled collision pairs (link names) and named joint states from an SRDF, and what was
    skipped: ``warnings`` as ``(field, message)``."""

    disabled_pairs: frozenset[frozenset[str]]
    group_states: Mapping[str, Mapping[str, float]]
    warnings: tuple[tuple[str, str], ...] = ()
    # Planning groups: name -> the URDF joints they hold (chains, joints, links' parent joints
    # and subgroups resolved, in the order the SRDF names them); end effectors: name ->
    # (parent_link, parent_group or "").
    groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    end_effectors: Mapping[str, tuple[str, str]] = field(default_factory=dict)


#: Skipped SRDF entries reported one by one; past this many, one line counts the rest.
MAX_SRDF_WARNINGS = 200


def parse_srdf(text: str, *, links: set[str] | frozenset[str] | tuple[str, ...],
               joints: Mapping[str, JointInfo], limits: UrdfLimits = DEFAULT_URDF_LIMITS,
               field_name: str = "srdf") -> SrdfInfo:
    """Read an SRDF against the URDF it belongs to, as MoveIt does: an entry that names a link
    or joint the URDF does not have (an SRDF written for a fuller robot) is skipped with a
    warning, not refused. What cannot be meant is still refused: text that is not XML, another
    root element, a value that is not a number."""
    root = _parse_xml(text, field_name, limits.max_urdf_bytes)
    if root.tag != "robot":
        raise InvalidRobotError("the root element must be <robot>", field=field_name)
    link_set = set(links)
    warnings: list[tuple[str, str]] = []
    pairs: set[frozenset[str]] = set()
    for i, el in enumerate(root.findall("disable_collisions")):
        a, b = el.get("link1"), el.get("link2")
        where = f"{field_name}.disable_collisions[{i}]"
        if a is None or b is None:
            warnings.append((where, "needs link1 and link2; skipped"))
            continue
        unknown = [n for n in (a, b) if n not in link_set]
        if unknown:
            warnings.append((where, f"unknown link {unknown[0]!r}; skipped"))
            continue
        pairs.add(frozenset((a, b)))
    states: dict[str, dict[str, float]] = {}
    for i, el in enumerate(root.findall("group_state")):
        name = el.get("name", "")
        where = f"{field_name}.group_state[{i}]"
        values: dict[str, float] = {}
        for k, j in enumerate(el.findall("joint")):
            joint = j.get("name", "")
            if joint not in joints:
                warnings.append((f"{where}.joint[{k}]", f"unknown joint {joint!r} in group "
                                 f"state {name!r}; skipped"))
                continue
            (values[joint],) = _floats(j.get("value"), 1, f"{where}.joint[{k}].value",
                                       bound=1e4)
        states[name] = values
    # Another robot's SRDF names none of this one's links or joints; a stale one of this
    # robot's (example-robot-data ships such, for Alex and the simple humanoid) names some.
    named = {el.get(k) for el in root.findall("disable_collisions") for k in ("link1", "link2")}
    named |= {el.get("parent_link") for el in root.findall("end_effector")}
    named |= {el.get(k) for el in root.iter("chain") for k in ("base_link", "tip_link")}
    named |= {el.get("name") for tag in ("group", "group_state") for parent in root.iter(tag)
              for el in parent.findall("link")}
    named_joints = {el.get("name") for tag in ("group", "group_state")
                    for parent in root.iter(tag) for el in parent.findall("joint")}
    named.discard(None)
    named_joints.discard(None)
    if (named or named_joints) and not (named & link_set or named_joints & set(joints)):
        raise InvalidRobotError(f"the SRDF names none of this URDF's links or joints (it "
                                f"names {sorted(n for n in named | named_joints if n)[:3]}...): "
                                "is it another robot's?", field=field_name)
    groups = _groups(root, link_set, joints, field_name, warnings)
    effectors: dict[str, tuple[str, str]] = {}
    for i, el in enumerate(root.findall("end_effector")):
        where = f"{field_name}.end_effector[{i}]"
        name, parent = el.get("name", ""), el.get("parent_link", "")
        if parent not in link_set:
            warnings.append((where, f"unknown parent link {parent!r}; skipped"))
            continue
        effectors[name] = (parent, el.get("parent_group", ""))
    if len(warnings) > MAX_SRDF_WARNINGS:
        rest = len(warnings) - MAX_SRDF_WARNINGS
        warnings = [*warnings[:MAX_SRDF_WARNINGS],
                    (field_name, f"{rest} more entries skipped for the same reasons")]
    return SrdfInfo(disabled_pairs=frozenset(pairs), group_states=states,
                    warnings=tuple(warnings), groups=groups, end_effectors=effectors)


def _chain(joints: Mapping[str, JointInfo], base: str, tip: str) -> list[str] | None:
    """The joints from link ``base`` down to link ``tip`` in tree order, or None when ``tip``
    does not lie below ``base``."""
    parent_joint = {j.child: j for j in joints.values()}
    path: list[str] = []
    link = tip
    while link != base:
        joint = parent_joint.get(link)
        if joint is None:
            return None
        path.append(joint.name)
        link = joint.parent
    return path[::-1]


def _groups(root: ET.Element, links: set[str], joints: Mapping[str, JointInfo],
            field_name: str, warnings: list[tuple[str, str]]) -> dict[str, tuple[str, ...]]:
    """The SRDF's groups as joint lists; names this URDF lacks are skipped with warnings."""
    parent_joint = {j.child: j.name for j in joints.values()}
    raw: dict[str, list[tuple[str, str, str]]] = {}
    for i, el in enumerate(root.findall("group")):
        where = f"{field_name}.group[{i}]"
        items: list[tuple[str, str, str]] = []
        for k, item in enumerate(el):
            at = f"{where}.{item.tag}[{k}]"
            if item.tag == "chain":
                base, tip = item.get("base_link", ""), item.get("tip_link", "")
                chain = _chain(joints, base, tip) if base in links and tip in links else None
                if chain is None:
                    warnings.append((at, f"no chain from {base!r} to {tip!r} in this URDF; "
                                     "skipped"))
                    continue
                items.extend(("joint", j, at) for j in chain)
            elif item.tag in ("joint", "link", "group"):
                items.append((item.tag, item.get("name", ""), at))
        raw[el.get("name", "")] = items
    resolved: dict[str, tuple[str, ...]] = {}

    def resolve(name: str, seen: tuple[str, ...]) -> tuple[str, ...]:
        if name in resolved:
            return resolved[name]
        out: list[str] = []
        for kind, value, at in raw.get(name, []):
            if kind == "joint":
                if value not in joints:
                    warnings.append((at, f"unknown joint {value!r}; skipped"))
                    continue
                found = [value]
            elif kind == "link":
                if value not in links:
                    warnings.append((at, f"unknown link {value!r}; skipped"))
                    continue
                found = [parent_joint[value]] if value in parent_joint else []
            else:
                if value not in raw or value in seen:
                    warnings.append((at, f"unknown or circular group {value!r}; skipped"))
                    continue
                found = list(resolve(value, (*seen, value)))
            out.extend(j for j in found if j not in out)
        resolved[name] = tuple(out)
        return resolved[name]

    for i, name in enumerate(raw):
        if not resolve(name, (name,)):
            warnings.append((f"{field_name}.group[{i}]", f"group {name!r} holds nothing of "
                             "this URDF; it cannot be planned"))
    return resolved
