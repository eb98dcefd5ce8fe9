"""Every URDF in example-robot-data registered as a user would: which ones load, and why the
others are refused.

    python bench/erd_survey.py [--out docs/erd-survey.md]

Per URDF of the package: ``build_robot`` with its meshes resolved in the package, the SRDF of
the same name where the package has one, and as end effector the leaf link with the most
movable joints above it (ties: the first in the file), no reference, no joint_limits. The
report lists each file's outcome: the planning joints it got, or the refusal's field and
message. A refusal is the user's to act on (a continuous joint without a ``<limit>`` needs its
velocity and effort in joint_limits; a chain through a mimic joint needs other planning
joints); anything else than a refusal (an internal error) fails the run.
"""

from __future__ import annotations

import argparse
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402
from core.errors import ReachplanError  # noqa: E402
from robots.build import build_robot  # noqa: E402
from robots.builtin import _resolver, _share_dir  # noqa: E402


def deepest_leaf(root: ET.Element) -> str | None:
    """The leaf link with the most movable joints between it and the root."""
    joints = root.findall("joint")
    parents = {j.find("parent").get("link") for j in joints if j.find("parent") is not None}
    above = {j.find("child").get("link"): j for j in joints if j.find("child") is not None}

    def movable(link: str) -> int:
        n, seen = 0, set()
        while link in above and link not in seen:
            seen.add(link)
            joint = above[link]
            n += joint.get("type") != "fixed"
            link = joint.find("parent").get("link")
        return n

    leaves = [lk.get("name") for lk in root.findall("link") if lk.get("name") not in parents]
    return max(leaves, key=movable) if leaves else None


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    share = _share_dir()
    base = Path(share) / "example-robot-data" / "robots"
    rows, loaded, total = [], 0, 0
    for urdf in sorted(base.glob("*/urdf/*.urdf")):
        text = urdf.read_text(encoding="utf-8")
        try:
            ee = deepest_leaf(ET.fromstring(text))
        except ET.ParseError:
            ee = None
        srdf = urdf.parent.parent / "srdf" / (urdf.stem + ".srdf")
        name = str(urdf.relative_to(base))
        total += 1
        t0 = time.perf_counter()
        try:
            robot = build_robot(text, name=urdf.stem, ee_frame=ee,
                                srdf=srdf.read_text(encoding="utf-8") if srdf.exists() else None,
                                mesh_resolver=_resolver(share))
        except ReachplanError as exc:
            rows.append(f"| {name} | {ee} | refused "
                        f"| `{exc.field}`: {exc.message.replace('|', '/')} |")
            continue
        loaded += 1
        rows.append(f"| {name} | {ee} | {robot.dof} joints in {time.perf_counter() - t0:.1f} s "
                    f"| {', '.join(robot.joint_names)} |")
        print(rows[-1], flush=True)
    lines = ["# example-robot-data's URDFs registered as a user would", "",
             f"{loaded} of {total} load with no more than their package's files. Command: "
             "`python bench/erd_survey.py`.", "",
             "| URDF | end effector | outcome | planning joints, or the refusal |",
             "|---|---|---|---|", *rows, ""]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
