"""Joint limits a URDF cannot hold, as MoveIt's ``joint_limits.yaml`` gives them.

The document (YAML text, or the same structure already parsed from JSON)::

    default_velocity_scaling_factor: 0.5        # optional, in (0, 1]
    default_acceleration_scaling_factor: 0.5    # optional, in (0, 1]
    joint_limits:
      <joint>:
        has_velocity_limits: true
        max_velocity: 2.0                       # rad/s (m/s): at most the URDF's
        has_acceleration_limits: true
        max_acceleration: 5.0                   # rad/s^2 (m/s^2)
        has_jerk_limits: false
        max_jerk: 100.0                         # rad/s^3 (m/s^3)
        has_effort_limits: true
        max_effort: 40.0                        # N m (N): at most the URDF's

A limit counts where its ``has_*`` flag is true (MoveIt ignores the value otherwise). Joints
that are not planned may be listed (a MoveIt config lists the gripper's too); a joint the URDF
does not have is an error, as is a value that is not finite and positive, or a velocity or an
effort above the URDF's. Velocity and effort (``ros2_control``'s keys for the latter) fill in
where the URDF has none: a continuous joint may come without a ``<limit>``, and a planned joint
needs both. Position limits stay the URDF's (MoveIt's ``has_position_limits`` may only narrow
them, which reachplan does not do: say so in the URDF).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from core.errors import InvalidRobotError, ResourceLimitError
from robots.urdf import JointInfo

__all__ = ["JointLimits", "load_document", "parse_joint_limits", "urdf_limit"]

FIELD = "joint_limits"
MAX_TEXT_BYTES = 1_000_000
MAX_EVENTS = 200_000
_KINDS = ("velocity", "acceleration", "jerk", "effort")
#: The kinds a URDF's ``<limit>`` holds too: the document's may only lower them.
_URDF_KINDS = ("velocity", "effort")
_KNOWN_KEYS = {"has_position_limits", "min_position", "max_position", "has_velocity_limits",
               "max_velocity", "has_acceleration_limits", "max_acceleration",
               "has_deceleration_limits", "max_deceleration", "has_jerk_limits", "max_jerk",
               "has_effort_limits", "max_effort", "angle_wraparound"}


@dataclass(frozen=True, kw_only=True)
class JointLimits:
    """Per planning joint (in order): each kind's limits, or None where no planning joint has
    one (velocity and effort: the URDF's, or 0 where it has none, for the joints the document
    leaves out); and the default scaling factors of requests."""

    velocity: tuple[float, ...] | None
    acceleration: tuple[float, ...] | None
    jerk: tuple[float, ...] | None
    effort: tuple[float, ...] | None = None
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0


def _load_yaml(text: str) -> Any:
    """``yaml.safe_load`` of a bounded document without aliases (an alias bomb expands a
    small text into gigabytes)."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_TEXT_BYTES:
        raise ResourceLimitError(f"more than {MAX_TEXT_BYTES} bytes", field=FIELD)
    try:
        for n, event in enumerate(yaml.parse(text, Loader=yaml.SafeLoader)):
            if isinstance(event, yaml.AliasEvent):
                raise InvalidRobotError("YAML aliases are not allowed", field=FIELD)
            if n > MAX_EVENTS:
                raise ResourceLimitError("the YAML document is too large", field=FIELD)
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InvalidRobotError(f"not valid YAML{where}", field=FIELD) from None


def load_document(document: str | Mapping[str, Any]) -> dict[str, Any]:
    """The document as plain JSON values (YAML text parsed safely, without aliases): what an
    upload stores and identifies the robot by."""
    import json

    doc = _load_yaml(document) if isinstance(document, str) else document
    if not isinstance(doc, Mapping):
        raise InvalidRobotError("expected a mapping with a joint_limits entry", field=FIELD)
    def check(value: Any, where: str) -> None:
        """Names, finite numbers, true/false, mappings and lists only."""
        if isinstance(value, Mapping):
            for key, item in value.items():
                if not isinstance(key, str):
                    raise InvalidRobotError("keys must be names", field=where)
                check(item, f"{where}.{key}")
        elif isinstance(value, list):
            for i, item in enumerate(value):
                check(item, f"{where}[{i}]")
        elif isinstance(value, float) and not math.isfinite(value):
            raise InvalidRobotError("must be finite", field=where)
        elif value is not None and not isinstance(value, str | int | float | bool):
            raise InvalidRobotError("expected names, numbers or true/false", field=where)

    check(doc, FIELD)
    return dict(json.loads(json.dumps(doc, sort_keys=True)))


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidRobotError("must be a number", field=where)
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise InvalidRobotError("must be finite and positive", field=where)
    return x


def _flag(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise InvalidRobotError("must be true or false", field=where)
    return value


def _scaling(doc: Mapping[str, Any], key: str) -> float:
    if doc.get(key) is None:
        return 1.0
    value = _number(doc[key], f"{FIELD}.{key}")
    if value > 1.0:
        raise InvalidRobotError("must lie in (0, 1]", field=f"{FIELD}.{key}")
    return value


def urdf_limit(joint: JointInfo, kind: str) -> float:
    """The URDF's velocity or effort limit of ``joint``; 0 where its ``<limit>`` gives none."""
    return float((joint.velocity if kind == "velocity" else joint.effort) or 0.0)


def parse_joint_limits(document: str | Mapping[str, Any], *, joints: Mapping[str, JointInfo],
                       planning: Sequence[str]) -> JointLimits:
    """Validate a ``joint_limits.yaml`` document against the URDF's ``joints`` and pick the
    limits of the ``planning`` joints (see the module docstring)."""
    doc = _load_yaml(document) if isinstance(document, str) else document
    if not isinstance(doc, Mapping):
        raise InvalidRobotError("expected a mapping with a joint_limits entry", field=FIELD)
    unknown = sorted(set(doc) - {"joint_limits", "default_velocity_scaling_factor",
                                 "default_acceleration_scaling_factor"})
    if unknown:
        raise InvalidRobotError(f"unknown entry {unknown[0]!r}", field=f"{FIELD}.{unknown[0]}")
    table = doc.get("joint_limits") or {}
    if not isinstance(table, Mapping):
        raise InvalidRobotError("expected a mapping of joint names",
                                field=f"{FIELD}.joint_limits")
    found: dict[str, dict[str, float]] = {k: {} for k in _KINDS}
    for name, entry in table.items():
        where = f"{FIELD}.joint_limits.{name}"
        if name not in joints:
            raise InvalidRobotError(f"the URDF has no joint named {name!r}", field=where)
        if not isinstance(entry, Mapping):
            raise InvalidRobotError("expected a mapping of limits", field=where)
        extra = sorted(set(entry) - _KNOWN_KEYS)
        if extra:
            raise InvalidRobotError(f"unknown key {extra[0]!r}", field=f"{where}.{extra[0]}")
        for kind in _KINDS:
            flag, key = f"has_{kind}_limits", f"max_{kind}"
            if flag in entry and _flag(entry[flag], f"{where}.{flag}"):
                if key not in entry:
                    raise InvalidRobotError(f"{flag} is true but {key} is missing",
                                            field=f"{where}.{key}")
                found[kind][name] = _number(entry[key], f"{where}.{key}")
        for kind in _URDF_KINDS:
            own, given = urdf_limit(joints[name], kind), found[kind].get(name)
            if given is not None and own > 0 and given > own * (1 + 1e-9):
                raise InvalidRobotError(f"{given:g} is above the URDF's {own:g}",
                                        field=f"{where}.max_{kind}")

    def per_joint(kind: str) -> tuple[float, ...] | None:
        values = found[kind]
        if not any(j in values for j in planning):
            return None
        if kind in _URDF_KINDS:
            return tuple(values.get(j, urdf_limit(joints[j], kind)) for j in planning)
        missing = [j for j in planning if j not in values]
        if missing:
            raise InvalidRobotError(
                f"planning joint {missing[0]!r} has no {kind} limit while others do: give "
                f"has_{kind}_limits and max_{kind} for every planning joint",
                field=f"{FIELD}.joint_limits.{missing[0]}")
        return tuple(values[j] for j in planning)

    return JointLimits(velocity=per_joint("velocity"), acceleration=per_joint("acceleration"),
                       jerk=per_joint("jerk"), effort=per_joint("effort"),
                       velocity_scaling=_scaling(doc, "default_velocity_scaling_factor"),
                       acceleration_scaling=_scaling(doc, "default_acceleration_scaling_factor"))
