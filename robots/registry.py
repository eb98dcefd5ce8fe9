"""The robot registry: built-in arms by name, uploaded robots by content id.

An uploaded robot is identified by the SHA-256 of its canonical content (URDF, SRDF, mesh files,
joint selection), so the same upload gives the same id in every process and replica, and it is
built once per process. Mesh files are written under ``data_dir/meshes/<id>/`` (atomically: a
temporary folder renamed into place), and every mesh reference in the URDF is resolved inside
that folder only. The description itself goes to ``data_dir/robots/<id>.json`` (written to a
temporary file and renamed), so another process or replica sharing ``data_dir`` finds the robot
by its id, and a restarted service still knows it.

The store may have quotas (``max_robots``, ``max_bytes``): an upload that would pass either is
refused before anything is written. :meth:`RobotRegistry.delete` removes an upload: its record
first (from then on no process finds it: each checks the record before using a robot it has
built), then its mesh folder, renamed aside and removed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import posixpath
import re
import shutil
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from core.errors import (
    InvalidRobotError,
    ResourceLimitError,
    RobotInUseError,
    StorageFullError,
    UnknownRobotError,
)
from core.model.robot import Robot
from robots.build import build_robot
from robots.builtin import BUILTIN_ROBOTS, load_builtin
from robots.urdf import DEFAULT_URDF_LIMITS, UrdfLimits, normalise_mesh_name

__all__ = ["CustomRobotSpec", "RobotRegistry"]

logger = logging.getLogger(__name__)

ID_PREFIX = "sha256:"
_ID_HEX = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True, kw_only=True)
class CustomRobotSpec:
    """An uploaded robot. ``meshes`` maps relative file names to their bytes."""

    urdf: str
    ee_frame: str | None
    srdf: str | None = None
    meshes: Mapping[str, bytes] = field(default_factory=dict)
    planning_joints: Sequence[str] | None = None
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    reference: Sequence[float] | str | None = None
    # MoveIt's joint_limits.yaml as parsed (plain JSON values), or None.
    joint_limits: Mapping[str, Any] | None = None
    group: str | None = None  # an SRDF planning group

    def _canonical(self) -> dict:
        # Entries added later appear only when set, so earlier uploads keep their ids.
        extra: dict[str, Any] = {} if self.joint_limits is None else {
            "joint_limits": self.joint_limits}
        if self.group is not None:
            extra["group"] = self.group
        return extra | {
            "urdf": self.urdf,
            "srdf": self.srdf,
            "meshes": {name: hashlib.sha256(data).hexdigest()
                       for name, data in sorted(self.meshes.items())},
            "ee_frame": self.ee_frame,
            "planning_joints": list(self.planning_joints) if self.planning_joints else None,
            "locked_joints": {k: float(v) for k, v in sorted(self.locked_joints.items())},
            "reference": (self.reference if isinstance(self.reference, str)
                          else [float(v) for v in self.reference] if self.reference else None),
        }

    def content_id(self) -> str:
        blob = json.dumps(self._canonical(), sort_keys=True, separators=(",", ":")).encode()
        return ID_PREFIX + hashlib.sha256(blob).hexdigest()

    def to_record(self) -> dict:
        """The JSON record stored on disk: the canonical content with the mesh names as given
        (their bytes live in the mesh folder, under the normalised names)."""
        record = self._canonical()
        record["meshes"] = sorted(self.meshes)
        return record


def _mesh_table(meshes: Mapping[str, bytes], limits: UrdfLimits) -> dict[str, bytes]:
    if len(meshes) > limits.max_mesh_files:
        raise ResourceLimitError(f"more than {limits.max_mesh_files} mesh files", field="meshes")
    total = 0
    table: dict[str, bytes] = {}
    for name, data in meshes.items():
        try:
            norm = normalise_mesh_name(name)
        except InvalidRobotError as exc:
            raise exc.at(f"meshes[{name[:64]!r}]") from None
        if not isinstance(data, bytes | bytearray) or not data:
            raise InvalidRobotError("mesh file is empty", field=f"meshes[{norm!r}]")
        total += len(data)
        if total > limits.max_mesh_bytes:
            raise ResourceLimitError(f"mesh files exceed {limits.max_mesh_bytes} bytes",
                                     field="meshes")
        if norm in table:
            raise InvalidRobotError("two mesh files share a name", field=f"meshes[{norm!r}]")
        table[norm] = bytes(data)
    return table


class RobotRegistry:
    """Built-in robots (built lazily, once) and uploaded robots (built once per content id).

    Thread-safe. ``data_dir`` holds uploaded mesh files; by default a private temporary folder.
    """

    def __init__(self, *, data_dir: str | None = None, limits: UrdfLimits = DEFAULT_URDF_LIMITS,
                 max_robots: int | None = None, max_bytes: int | None = None):
        self._data_dir = os.path.realpath(data_dir or tempfile.mkdtemp(prefix="reachplan-"))
        self._limits = limits
        self._max_robots, self._max_bytes = max_robots, max_bytes
        self._robots: dict[str, Robot] = {}
        self._specs: dict[str, CustomRobotSpec] = {}
        self._lock = threading.Lock()

    @property
    def builtin_names(self) -> list[str]:
        return sorted(BUILTIN_ROBOTS)

    @property
    def data_dir(self) -> str:
        return self._data_dir

    @property
    def custom_ids(self) -> list[str]:
        """Uploaded robots known to this process or stored in ``data_dir``."""
        stored: set[str] = set()
        folder = os.path.join(self._data_dir, "robots")
        if os.path.isdir(folder):
            stored = {ID_PREFIX + f.removesuffix(".json") for f in os.listdir(folder)
                      if f.endswith(".json") and _ID_HEX.match(f.removesuffix(".json"))}
        with self._lock:
            return sorted(stored | set(self._specs))

    def usage(self) -> tuple[int, int]:
        """Stored uploads and the bytes their records and meshes take."""
        count, size = 0, 0
        for sub in ("robots", "meshes"):
            for root, dirs, files in os.walk(os.path.join(self._data_dir, sub)):
                dirs[:] = [d for d in dirs if not d.startswith(".")]  # staging, trash
                for f in files:
                    if f.startswith("."):
                        continue
                    size += os.path.getsize(os.path.join(root, f))
                    count += sub == "robots" and f.endswith(".json")
        return count, size

    def is_stored(self, name: str) -> bool:
        """Is an upload stored under the id ``name`` (in this process or any sharing the
        store)?"""
        path = self._record_path(name)
        return path is not None and os.path.isfile(path)

    def get(self, name: str) -> Robot:
        """The robot registered under ``name`` (built-in name or ``sha256:`` id)."""
        if name.startswith(ID_PREFIX) and not self.is_stored(name):
            with self._lock:  # removed, perhaps by another process sharing the store
                self._robots.pop(name, None)
                self._specs.pop(name, None)
            raise UnknownRobotError(f"no robot named {name[:80]!r}", field="robot")
        with self._lock:
            robot = self._robots.get(name)
            if robot is not None:
                return robot
            spec = self._specs.get(name)
        if spec is None and name.startswith(ID_PREFIX):
            spec = self._read_record(name)
        if spec is not None:
            robot = self._build_custom(name, spec)
        elif name in BUILTIN_ROBOTS:
            robot = load_builtin(name)
        else:
            raise UnknownRobotError(f"no robot named {name[:80]!r}", field="robot")
        with self._lock:
            return self._robots.setdefault(name, robot)

    def register(self, spec: CustomRobotSpec) -> str:
        """Validate, build and register an uploaded robot; returns its content id."""
        robot_id = spec.content_id()
        stored = self.is_stored(robot_id)
        with self._lock:
            if stored and robot_id in self._robots:
                return robot_id
        if not stored:
            self._check_quota(spec)
        robot = self._build_custom(robot_id, spec)
        self._write_record(robot_id, spec)
        with self._lock:
            self._specs.setdefault(robot_id, spec)
            self._robots.setdefault(robot_id, robot)
        return robot_id

    def _check_quota(self, spec: CustomRobotSpec) -> None:
        """Refuse an upload that would pass the store's quotas (checked before any write;
        replicas sharing a store may each let one upload past at the same moment)."""
        if self._max_robots is None and self._max_bytes is None:
            return
        count, size = self.usage()
        if self._max_robots is not None and count + 1 > self._max_robots:
            raise StorageFullError(f"the store holds {count} robots, its limit "
                                   f"(REACHPLAN_MAX_STORED_ROBOTS); remove one first")
        adding = len(json.dumps(spec.to_record(), sort_keys=True)) + sum(
            len(data) for data in spec.meshes.values())
        if self._max_bytes is not None and size + adding > self._max_bytes:
            raise StorageFullError(
                f"storing {adding / 1e6:.1f} MB would take the store past its "
                f"{self._max_bytes / 1e6:.0f} MB (REACHPLAN_MAX_STORED_MB); remove a robot first")

    def delete(self, name: str) -> None:
        """Remove an uploaded robot: its record, then its meshes (see the module docstring).
        A built-in robot cannot be removed; an id nothing is stored under is unknown."""
        if name in BUILTIN_ROBOTS:
            raise RobotInUseError(f"{name!r} is a built-in robot and cannot be removed",
                                  field="name")
        path = self._record_path(name)
        with self._lock:
            self._robots.pop(name, None)
            self._specs.pop(name, None)
        try:
            if path is None:
                raise FileNotFoundError
            os.unlink(path)
        except FileNotFoundError:
            raise UnknownRobotError(f"no uploaded robot {name[:80]!r}", field="name") from None
        folder = os.path.join(self._data_dir, "meshes", name.removeprefix(ID_PREFIX))
        trash = os.path.join(self._data_dir, "meshes", f".trash-{os.getpid()}-"
                             f"{name.removeprefix(ID_PREFIX)[:16]}")
        try:
            os.rename(folder, trash)
        except OSError:
            return  # no meshes, or another process is removing them
        shutil.rmtree(trash, ignore_errors=True)

    def _record_path(self, robot_id: str) -> str | None:
        hex_id = robot_id.removeprefix(ID_PREFIX)
        if not _ID_HEX.match(hex_id):
            return None
        return os.path.join(self._data_dir, "robots", hex_id + ".json")

    def _write_record(self, robot_id: str, spec: CustomRobotSpec) -> None:
        path = self._record_path(robot_id)
        if path is None or os.path.exists(path):
            return
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, staging = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".staging-")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(spec.to_record(), f, sort_keys=True)
            os.replace(staging, path)
        finally:
            if os.path.exists(staging):
                os.unlink(staging)

    def _read_record(self, robot_id: str) -> CustomRobotSpec | None:
        """The stored upload for ``robot_id``, or None when there is none (or it was altered:
        the content must still hash to its id)."""
        path = self._record_path(robot_id)
        if path is None or not os.path.isfile(path):
            return None
        try:
            with open(path, encoding="utf-8") as f:
                record = json.load(f)
            folder = os.path.join(self._data_dir, "meshes", robot_id.removeprefix(ID_PREFIX))
            meshes = {}
            for name in record["meshes"]:
                with open(os.path.join(folder, *posixpath.split(normalise_mesh_name(name))),
                          "rb") as f:
                    meshes[name] = f.read()
            spec = CustomRobotSpec(urdf=record["urdf"], srdf=record["srdf"],
                                   ee_frame=record["ee_frame"], meshes=meshes,
                                   planning_joints=record["planning_joints"],
                                   locked_joints=record["locked_joints"],
                                   reference=record["reference"],
                                   joint_limits=record.get("joint_limits"),
                                   group=record.get("group"))
        except (OSError, ValueError, KeyError, TypeError, InvalidRobotError):
            logger.warning("stored robot %s is unreadable; ignored", robot_id)
            return None
        if spec.content_id() != robot_id:
            logger.warning("stored robot %s does not match its id; ignored", robot_id)
            return None
        return spec

    def _build_custom(self, robot_id: str, spec: CustomRobotSpec) -> Robot:
        table = _mesh_table(spec.meshes, self._limits)
        folder = self._write_meshes(robot_id, table) if table else None

        def resolve(name: str) -> str:
            # A URDF names package://pkg/meshes/a.stl; the upload may name it with or without
            # the package folder.
            candidates = [name, name.split("/", 1)[1] if "/" in name else name]
            for candidate in candidates:
                if candidate in table and folder is not None:
                    path = os.path.realpath(os.path.join(folder, candidate))
                    if os.path.commonpath([folder, path]) == folder:
                        return path
            raise InvalidRobotError("mesh file is not among the uploaded meshes")

        return build_robot(spec.urdf, name=robot_id, ee_frame=spec.ee_frame, srdf=spec.srdf,
                           mesh_resolver=resolve, planning_joints=spec.planning_joints,
                           locked_joints=spec.locked_joints, reference=spec.reference,
                           limits=self._limits, description="uploaded robot",
                           joint_limits=spec.joint_limits, group=spec.group)

    def _write_meshes(self, robot_id: str, table: Mapping[str, bytes]) -> str:
        meshes_root = os.path.join(self._data_dir, "meshes")
        os.makedirs(meshes_root, exist_ok=True)
        folder = os.path.join(meshes_root, robot_id.removeprefix(ID_PREFIX))
        if os.path.isdir(folder):
            return folder
        staging = tempfile.mkdtemp(dir=meshes_root, prefix=".staging-")
        try:
            for name, data in table.items():
                target = os.path.join(staging, *posixpath.split(name))
                os.makedirs(os.path.dirname(target), exist_ok=True)
                with open(target, "wb") as f:
                    f.write(data)
            try:
                os.rename(staging, folder)
            except OSError:
                if not os.path.isdir(folder):  # another process won the race: use its copy
                    raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        return folder
