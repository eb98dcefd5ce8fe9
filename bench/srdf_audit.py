"""The self pairs a built-in robot leaves unchecked that its meshes bring into contact, and
whether plans made without them pass through such contacts.

    python bench/srdf_audit.py [--robots panda ur5 ur10 xarm7] [--postures 3000] \\
        [--problems 16] [--out docs/srdf-audit.md]

Per robot, built as the built-in robot (its SRDF) and again with every pair checked but those
of links next to each other along the chain (the reference: what the meshes say):

- at ``--postures`` seeded random postures within the limits, how many times each pair the
  built-in robot leaves unchecked touches;
- on ``--problems`` generated problems (``bench.general.problems``: clutter around a goal point,
  a random free start), the timed tables planned with the built-in robot and, where its
  package ships an SRDF that the built-in robot does not use (the UR5's), with that one: how
  many pass through a contact of the reference model (``path_collision`` at 5 mm), and the
  median time to plan.

A pair left out by a proof (``core.collision.apart``) never touches; one left out by an SRDF
is the SRDF author's word. Needs ``pip install -e .[bench]`` (OMPL, for the shared
generator's module).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.general import problems  # noqa: E402
from bench.report import emit  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.pipeline import MotionOptions, plan_motion  # noqa: E402
from core.search.planner import PlannerOptions  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.build import build_robot  # noqa: E402
from robots.builtin import BUILTIN_ROBOTS, _resolver, _share_dir, load_builtin  # noqa: E402

#: SRDFs that a robot's package ships and the built-in robot does not use (path in the
#: package).
PACKAGE_SRDF = {"ur5": "srdf/ur5.srdf"}


def _built(name: str, srdf: str | None, label: str) -> Robot:
    """The built-in robot ``name`` built again from its package's files with ``srdf`` (text,
    or None: every pair but adjacent links)."""
    spec = BUILTIN_ROBOTS[name]
    share = _share_dir()
    base = Path(share) / "example-robot-data" / "robots" / spec.package_dir
    reference = None if isinstance(spec.reference, str) else spec.reference
    robot = build_robot((base / spec.urdf).read_text(), name=label, ee_frame=spec.ee_frame,
                        srdf=srdf, mesh_resolver=_resolver(share),
                        locked_joints=spec.locked_joints, reference=reference,
                        acceleration_limit=spec.acceleration_limit, jerk_limit=spec.jerk_limit)
    if isinstance(spec.reference, str):  # a named SRDF state: the built-in robot's posture
        robot = dataclasses.replace(robot, reference=load_builtin(name).reference)
    return robot


def _links(robot: Robot) -> set[frozenset[str]]:
    links = robot.geometry_links
    return {frozenset((links[a], links[b])) for a, b in robot.self_pairs}


def touching(full: Robot, unchecked: set[frozenset[str]], count: int) -> Counter:
    """How many of ``count`` seeded postures each pair of ``unchecked`` touches at."""
    geom, links = full.collision_model, full.geometry_links
    names = [frozenset((links[p.first], links[p.second])) for p in geom.collisionPairs]
    data, gdata = full.model.createData(), pin.GeometryData(geom)
    lower, upper = full.limits_around(full.reference)
    found: Counter = Counter()
    for x in np.random.default_rng(0).uniform(lower, upper, size=(count, full.dof)):
        pin.computeCollisions(full.model, data, geom, gdata, full.to_q(x), False)
        for k, result in enumerate(gdata.collisionResults):
            if result.isCollision() and names[k] in unchecked:
                found[names[k]] += 1
    return found


def plans(robots: dict[str, Robot], full: Robot, count: int) -> dict[str, tuple[int, int, float]]:
    """Per robot variant: (solved, tables through a contact of ``full``, median seconds)."""
    options = MotionOptions(planner=PlannerOptions(timeout_s=10.0))
    out: dict[str, list] = {label: [0, 0, []] for label in robots}
    for problem in problems(full, count, 0):
        for label, robot in robots.items():
            world = CollisionWorld(robot, problem.world.obstacles)
            t0 = time.perf_counter()
            motion = plan_motion(world, problem.goal_point, problem.start, options)
            seconds = time.perf_counter() - t0
            if not motion.solved:
                continue
            assert motion.timed is not None
            out[label][0] += 1
            out[label][2].append(seconds)
            reference = CollisionWorld(full, problem.world.obstacles)
            if reference.path_collision(motion.timed.q, resolution_m=0.005) is not None:
                out[label][1] += 1
    return {label: (s, bad, statistics.median(t) if t else float("nan"))
            for label, (s, bad, t) in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robots", nargs="*", default=["panda", "ur5", "ur10", "xarm7"])
    parser.add_argument("--postures", type=int, default=3000)
    parser.add_argument("--problems", type=int, default=16)
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    warm_up()
    lines = ["# Self pairs left unchecked, and plans through them", "",
             f"Python {platform.python_version()}, {platform.machine()}; {args.postures} "
             f"seeded postures within the limits; {args.problems} generated problems (seed 0), "
             "10 s a plan. Reference: every pair checked but adjacent links. Command: "
             "`python bench/srdf_audit.py`.", "",
             "| robot | pairs left unchecked | of them touching | touches (postures) | "
             "variant | solved | tables through a contact | median s |",
             "|---|---|---|---|---|---|---|---|"]
    for name in args.robots:
        builtin = load_builtin(name)
        full = _built(name, None, f"{name}_every_pair")
        unchecked = _links(full) - _links(builtin)
        found = touching(full, unchecked, args.postures)
        variants = {"built-in": builtin}
        if name in PACKAGE_SRDF:
            spec = BUILTIN_ROBOTS[name]
            share = Path(_share_dir()) / "example-robot-data" / "robots" / spec.package_dir
            variants["package SRDF"] = _built(name, (share / PACKAGE_SRDF[name]).read_text(),
                                              f"{name}_package")
        results = plans(variants, full, args.problems) if args.problems else {}
        touches = "; ".join(f"{'-'.join(sorted(p))} {n}" for p, n in found.most_common()) or "-"
        for i, (label, (solved, bad, seconds)) in enumerate(results.items()):
            head = (f"| {name} | {len(unchecked)} | {len(found)} | {touches} |" if i == 0
                    else "| | | | |")
            lines.append(f"{head} {label} | {solved} | {bad} | {seconds:.3f} |")
        print(lines[-1], flush=True)
    emit(lines, args.out)


if __name__ == "__main__":
    main()
