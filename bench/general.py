"""The planner on every robot, on generated scenes none of it was tuned on, against OMPL
RRTConnect, side by side.

    python bench/general.py [--scenes 16] [--seed 0] [--timeout 10] [--robots panda ur5 ...] \\
        [--out docs/general-benchmark.md]

Scenes: the seeded generator of ``bench/work.py`` (a table, a shelf, pillars or a cage around
a goal point that a random free configuration puts the tool on), each robot its own draw. The
start is a second random free configuration within the limits around the robot's reference
(drawn from the same seed), not the reference itself: users start anywhere. Per problem, one
after the other:

- reachplan: ``plan_motion`` (search, smoothing, timing, dense verification) to the goal point,
  tolerance 1 cm, default options;
- RRTConnect: plan only, to the goal configuration the generator drew, OMPL's default
  resolution, states checked by ``CollisionWorld.is_free`` (the same model).

Every problem is known feasible (its goal configuration is free and inside the limits), so a
``goal_unreachable`` or ``no_path`` from reachplan is a wrong answer and is listed. Ratios are
per problem solved by both; the median and the 95th percentile (nearest rank) per robot and
scene kind. Needs ``pip install -e .[bench]`` (OMPL).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.planner import rrtconnect_setup  # noqa: E402
from bench.pose import fetch_robot, median, ratios  # noqa: E402
from bench.report import emit, nearest_rank  # noqa: E402
from bench.robots import WRONG, Row, side_by_side  # noqa: E402
from bench.work import KINDS, ROBOTS, scenes  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.pipeline import plan_motion  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


@dataclass(frozen=True)
class Problem:
    kind: str
    world: CollisionWorld
    goal_point: np.ndarray
    goal: np.ndarray  # the generator's goal configuration (RRTConnect's goal)
    start: np.ndarray


def problems(robot: Robot, count: int, seed: int) -> list[Problem]:
    """``count`` problems: the generated scenes, each with a free start drawn for it."""
    rng = np.random.default_rng(seed + 7)
    lower, upper = robot.limits_around(robot.reference)
    out = []
    for kind, obstacles, point, goal in scenes(robot, count, seed):
        world = CollisionWorld(robot, obstacles)
        while True:
            start = rng.uniform(lower, upper)
            if world.is_free(start):
                break
        out.append(Problem(kind, world, point, goal, start))
    return out


def rrtconnect(problem: Problem, timeout_s: float) -> float:
    """RRTConnect's plan-only seconds to the goal configuration; NaN if no exact path."""
    setup = rrtconnect_setup(problem.world, problem)
    t0 = time.perf_counter()
    solved = bool(setup.solve(timeout_s)) and setup.haveExactSolutionPath()
    return time.perf_counter() - t0 if solved else math.nan


def table(rows: dict[tuple[str, str], Row]) -> list[str]:
    lines = ["| robot | scene | problems | reachplan solved | RRTConnect solved "
             "| reachplan median ms | p95 ms | RRTConnect median ms | ratio (median) "
             "| ratio (p95) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for (robot, kind), r in rows.items():
        rr = ratios(r.ours, r.rrt)
        lines.append(
            f"| {robot} | {kind} | {len(r.ours)} | {r.solved(r.ours)} | {r.solved(r.rrt)} "
            f"| {1e3 * median(r.ours):.0f} | {1e3 * nearest_rank(r.ours, 0.95):.0f} "
            f"| {1e3 * median(r.rrt):.0f} | {median(rr):.2f} | {nearest_rank(rr, 0.95):.2f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenes", type=int, default=16, help="problems per robot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per plan")
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS))
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    options = side_by_side(args.timeout)
    rows: dict[tuple[str, str], Row] = {}
    failures: list[str] = []
    for name in args.robots:
        robot = fetch_robot() if name == "fetch" else load_builtin(name)
        for kind in KINDS:
            rows[(name, kind)] = Row()
        for i, problem in enumerate(problems(robot, args.scenes, args.seed)):
            row = rows[(name, problem.kind)]
            t0 = time.perf_counter()
            motion = plan_motion(problem.world, problem.goal_point, problem.start, options)
            seconds = time.perf_counter() - t0
            row.ours.append(seconds if motion.solved else math.nan)
            row.expansions.append(motion.plan.expanded)
            if not motion.solved:
                failures.append(f"{name} {problem.kind} #{i} {motion.status.value}")
            row.rrt.append(rrtconnect(problem, args.timeout))
            print(f"{name} {problem.kind} #{i}: {motion.status.value} {seconds:.3f} s "
                  f"({motion.plan.expanded} expansions), RRTConnect {row.rrt[-1]:.3f} s",
                  flush=True)
    everything = [x for r in rows.values() for x in ratios(r.ours, r.rrt)]
    wrong = [f for f in failures if f.split()[-1] in WRONG]
    lines = ["# Every robot on generated scenes, against RRTConnect", "",
             f"Python {platform.python_version()}, {platform.machine()}; {args.timeout:g} s per "
             f"plan; {args.scenes} generated problems per robot (table, shelf, pillars, cage in "
             f"turn), seed {args.seed}, each from a random free start. reachplan: `plan_motion` "
             "to a verified timed table, goal point within 1 cm, default options. RRTConnect: "
             "plan only, to the generated goal configuration, OMPL's default resolution, "
             "`CollisionWorld.is_free`. Ratio: reachplan's time over RRTConnect's, per problem "
             "solved by both. Command: `python bench/general.py`.", "", *table(rows), "",
             f"All: median ratio {median(everything):.2f}, p95 "
             f"{nearest_rank(everything, 0.95):.2f}.", "",
             "Not solved by reachplan: " + ("; ".join(failures) if failures else "none") + ".",
             "", "Wrong answers on feasible problems (`goal_unreachable`, `no_path`): "
             + ("; ".join(wrong) if wrong else "none") + ".", ""]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
