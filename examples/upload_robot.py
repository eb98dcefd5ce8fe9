#!/usr/bin/env python3
"""Upload a robot's description folder to reachplan and print its id.

    python examples/upload_robot.py robot.urdf --ee-frame tool0 [--srdf robot.srdf]
        [--joint-limits joint_limits.yaml] [--group arm] [--package-root NAME=DIR ...]
        [--url http://127.0.0.1:8000]

The collision meshes the URDF names are found and uploaded with it: ``package://NAME/path``
against the folder given for NAME with ``--package-root`` (as ROS would resolve it), else
against the URDF's folder (``NAME/path``, then ``path``); plain relative names against the
URDF's folder. Only the Python standard library is used. The id (``sha256:...``) goes to
standard output, usable as ``robot`` in every request; the upload's warnings (SRDF entries the
URDF has no links or joints for) to standard error. Exit status 0 when registered, 1 when the
service refuses (its code, field and message are printed), 2 when a file is missing or the
service cannot be reached.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import sys
import urllib.error
import urllib.request
import xml.etree.ElementTree as ET


def collision_meshes(urdf_text: str) -> list[str]:
    """The mesh file names of the URDF's ``<collision>`` elements, in order, once each."""
    names: list[str] = []
    for collision in ET.fromstring(urdf_text).iter("collision"):
        for mesh in collision.iter("mesh"):
            name = mesh.get("filename", "")
            if name and name not in names:
                names.append(name)
    return names


def find_mesh(name: str, urdf_dir: str, roots: dict[str, str]) -> tuple[str, str]:
    """The upload name (as the service reads the URDF's reference) and the local file."""
    if name.startswith("package://"):
        rest = name[len("package://"):]
        package, _, path = rest.partition("/")
        candidates = ([os.path.join(roots[package], path)] if package in roots else [])
        candidates += [os.path.join(urdf_dir, rest), os.path.join(urdf_dir, path)]
        upload = rest
    else:
        candidates, upload = [os.path.join(urdf_dir, name)], name
    for path in candidates:
        if os.path.isfile(path):
            return upload, path
    raise FileNotFoundError(f"mesh {name!r} not found (looked at {', '.join(candidates)})")


def upload_body(args: argparse.Namespace) -> dict:
    with open(args.urdf, encoding="utf-8") as f:
        urdf = f.read()
    roots = dict(item.split("=", 1) for item in args.package_root)
    meshes = {}
    for name in collision_meshes(urdf):
        upload, path = find_mesh(name, os.path.dirname(os.path.abspath(args.urdf)), roots)
        with open(path, "rb") as f:
            meshes[upload] = base64.b64encode(f.read()).decode()
    body: dict = {"urdf": urdf, "meshes": meshes}
    for key, path in (("srdf", args.srdf), ("joint_limits", args.joint_limits)):
        if path:
            with open(path, encoding="utf-8") as f:
                body[key] = f.read()
    for key, value in (("ee_frame", args.ee_frame), ("group", args.group)):
        if value:
            body[key] = value
    return body


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("urdf", help="the URDF file")
    parser.add_argument("--ee-frame", help="the end-effector link (default: the group's)")
    parser.add_argument("--srdf", help="the SRDF file (MoveIt Setup Assistant's)")
    parser.add_argument("--joint-limits", help="MoveIt's joint_limits.yaml")
    parser.add_argument("--group", help="an SRDF planning group to plan")
    parser.add_argument("--package-root", action="append", default=[], metavar="NAME=DIR",
                        help="where package://NAME/ points (repeat for several)")
    parser.add_argument("--url", default="http://127.0.0.1:8000")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds")
    args = parser.parse_args()
    if any("=" not in item for item in args.package_root):
        parser.error("--package-root takes NAME=DIR")
    try:
        body = upload_body(args)
    except (OSError, ET.ParseError) as exc:
        print(f"cannot read the robot files: {exc}", file=sys.stderr)
        return 2
    request = urllib.request.Request(
        args.url.rstrip("/") + "/v1/robots", data=json.dumps(body).encode(), method="POST",
        headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=args.timeout) as response:
            answer = json.loads(response.read())
    except urllib.error.HTTPError as exc:
        error = json.loads(exc.read() or b"{}").get("error", {})
        print(f"{exc.code} {error.get('code')} ({error.get('field')}): {error.get('message')}",
              file=sys.stderr)
        return 1
    except (urllib.error.URLError, OSError) as exc:
        print(f"cannot reach {args.url}: {exc}", file=sys.stderr)
        return 2
    for warning in answer.get("warnings", []):
        print(f"warning: {warning['field']}: {warning['message']}", file=sys.stderr)
    print(answer["id"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
