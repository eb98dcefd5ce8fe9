"""What a robot's first request pays before any planning: building the robot from its files,
then its first collision world (hulls, pieces, proofs of pairs apart, spheres around and
inside its meshes: made once per robot and kept), against a second world of the same robot.

    python bench/first_world.py [--robots panda ur5 ...] [--repeat 1] [--out docs/first-world.md]

Robots: the built-in ones, the Fetch (``bench/fetch``) and the arms of example-robot-data in
``bench.general.UNSEEN``, each registered as a user would. Each robot in a fresh process, so
that nothing one robot made is kept for the next; the compiled kernels are warm first (the
service compiles them before it reports ready). With ``--repeat`` each robot is measured that
many times (each time a fresh process) and the median kept.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402

ROBOTS = ("panda", "ur5", "ur10", "xarm7", "fetch", "z1", "kinova", "ur3", "baxter", "bravo7",
          "centauro", "so100", "so101", "tiago")


def measure(name: str) -> dict[str, float]:
    """In this process: seconds to build ``name``, to make its first and second worlds, and
    its meshes' triangles."""
    from bench.general import robot_named
    from core.collision import CollisionWorld
    from core.warmup import warm_up

    warm_up()
    t0 = time.perf_counter()
    robot = robot_named(name)
    t1 = time.perf_counter()
    CollisionWorld(robot)
    t2 = time.perf_counter()
    CollisionWorld(robot)
    t3 = time.perf_counter()
    triangles = sum(int(getattr(o.geometry, "num_tris", 0))
                    for o in robot.collision_model.geometryObjects)
    return {"build": t1 - t0, "first": t2 - t1, "second": t3 - t2, "triangles": triangles}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS))
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--one", help=argparse.SUPPRESS)  # the child process's robot
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure(args.one)))
        return
    lines = ["# A robot's first collision world", "",
             f"Python {platform.python_version()}, {platform.machine()}; each robot in a fresh "
             f"process, median of {args.repeat}; seconds. Build: the robot from its files "
             "(the upload's work); first world: its first `CollisionWorld`, which makes what "
             "every later world of the robot reuses; second: another world of it. Command: "
             "`python bench/first_world.py`.", "",
             "| robot | mesh triangles | build s | first world s | second world s |",
             "|---|---|---|---|---|"]
    for name in args.robots:
        runs = []
        for _ in range(args.repeat):
            done = subprocess.run([sys.executable, __file__, "--one", name], cwd=ROOT,
                                  capture_output=True, text=True, check=True)
            runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
        row = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        print(name, row, flush=True)
        lines.append(f"| {name} | {int(row['triangles'])} | {row['build']:.2f} "
                     f"| {row['first']:.2f} | {row['second']:.3f} |")
    emit([*lines, ""], args.out)


if __name__ == "__main__":
    main()
