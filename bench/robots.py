"""The planner on both benchmark robots against OMPL RRTConnect, side by side (targets 1 and 2 of
the planner-beyond-the-Panda work: success, and time to a verified table over RRTConnect's
plan-only time).

    python bench/robots.py [--robots panda fetch] [--problems 10] [--timeout 10] \\
        [--scenes box cage] [--out docs/robots-benchmark.md]

Problems: the first ``--problems`` of each scene class (Panda: ``bench/mbm``, four classes;
Fetch: ``bench/fetch``, seven) that are known feasible: the goal configuration and the start
inside the URDF limits and collision-free. For each, one after the other so machine noise falls
on both alike:

- reachplan: ``plan_motion`` (search, smoothing, timing, dense verification) to the goal point
  of the tool frame (``panda_hand_tcp``, ``gripper_link``), tolerance 1 cm, default options;
- RRTConnect: plan only, to the goal configuration given, OMPL's default motion resolution,
  states checked by ``CollisionWorld.is_free`` (the same model).

A reachplan answer of ``goal_unreachable`` or ``no_path`` on these problems is wrong (each is
known feasible) and is listed. Ratios are per problem (solved by both), then the median and the
95th percentile (nearest rank). Needs ``pip install -e .[bench]`` (OMPL).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.pose import fetch_robot, known_feasible, median, ratios, rrtconnect  # noqa: E402
from bench.report import emit, nearest_rank  # noqa: E402
from core.benchmarks import FETCH_SCENES, MBM_SCENES, load_fetch_scene, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.pipeline import MotionOptions, plan_motion  # noqa: E402
from core.search.planner import PlannerOptions  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402

WRONG = ("goal_unreachable", "no_path")


@dataclass
class Row:
    ours: list[float] = field(default_factory=list)  # s to a verified table, NaN if not
    rrt: list[float] = field(default_factory=list)  # s plan-only, NaN if not
    expansions: list[int] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    def solved(self, values: list[float]) -> int:
        return sum(not math.isnan(v) for v in values)


def run_class(robot_name: str, world_of, problems, count: int, options: MotionOptions,
              timeout_s: float, label: str) -> Row:
    row = Row()
    for problem in problems:
        if len(row.ours) >= count:
            break
        world = world_of(problem)
        if not known_feasible(world, problem):
            continue
        t0 = time.perf_counter()
        motion = plan_motion(world, problem.goal_point, problem.start, options)
        seconds = time.perf_counter() - t0
        row.ours.append(seconds if motion.solved else math.nan)
        row.expansions.append(motion.plan.expanded)
        if not motion.solved:
            row.failures.append(f"#{problem.index} {motion.status.value}")
        rrt = rrtconnect(world, problem, timeout_s)
        row.rrt.append(rrt)
        print(f"{robot_name} {label} #{problem.index}: {motion.status.value} {seconds:.3f} s "
              f"({motion.plan.expanded} expansions), RRTConnect {rrt:.3f} s", flush=True)
    return row


def table(robot: str, rows: dict[str, Row]) -> list[str]:
    lines = [f"## {robot}", "",
             "| scene | problems | reachplan solved | RRTConnect solved | reachplan median ms "
             "| p95 ms | median expansions | RRTConnect median ms | ratio (median) "
             "| ratio (p95) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for scene, r in rows.items():
        rr = ratios(r.ours, r.rrt)
        lines.append(
            f"| {scene} | {len(r.ours)} | {r.solved(r.ours)} | {r.solved(r.rrt)} "
            f"| {1e3 * median(r.ours):.0f} | {1e3 * nearest_rank(r.ours, 0.95):.0f} "
            f"| {median([float(e) for e in r.expansions]):.0f} | {1e3 * median(r.rrt):.0f} "
            f"| {median(rr):.2f} | {nearest_rank(rr, 0.95):.2f} |")
    everything = [x for r in rows.values() for x in ratios(r.ours, r.rrt)]
    lines += ["", f"All classes: median ratio {median(everything):.2f}, p95 "
              f"{nearest_rank(everything, 0.95):.2f}."]
    failures = [f"{scene} {f}" for scene, r in rows.items() for f in r.failures]
    wrong = [f for f in failures if f.split()[-1] in WRONG]
    lines += ["", "Not solved by reachplan: " + ("; ".join(failures) if failures else "none")
              + ".", "", "Wrong answers on feasible problems (`goal_unreachable`, `no_path`): "
              + ("; ".join(wrong) if wrong else "none") + ".", ""]
    return lines


def side_by_side(timeout_s: float) -> MotionOptions:
    """Ready for a run beside RRTConnect: OMPL quiet and seeded, the compiled kernels warm;
    reachplan's default options with ``timeout_s`` per plan."""
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(1)
    warm_up()
    return MotionOptions(planner=PlannerOptions(timeout_s=timeout_s))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--robots", nargs="*", default=["panda", "fetch"])
    parser.add_argument("--problems", type=int, default=10, help="problems per class")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per plan")
    parser.add_argument("--scenes", nargs="*", default=None, help="only these classes")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    options = side_by_side(args.timeout)
    lines = ["# The planner on the Panda and the Fetch against RRTConnect", "",
             f"Python {platform.python_version()}, {platform.machine()}; {args.timeout:g} s "
             f"per plan; the first {args.problems} known-feasible problems of each class. "
             "reachplan: `plan_motion` to a verified timed table, goal point within 1 cm, "
             "default options. RRTConnect: plan only, to the goal configuration, OMPL's "
             "default resolution, `CollisionWorld.is_free`. Ratio: reachplan's time over "
             "RRTConnect's, per problem solved by both.", ""]
    robots = {"panda": (lambda: load_builtin("panda"), MBM_SCENES,
                        lambda s, _: load_mbm_scene(ROOT / "bench" / "mbm", s)),
              "fetch": (fetch_robot, FETCH_SCENES,
                        lambda s, r: load_fetch_scene(ROOT / "bench" / "fetch", s, r))}
    for name in args.robots:
        make, scenes, load = robots[name]
        robot = make()
        rows = {}
        for scene in scenes:
            if args.scenes and scene not in args.scenes:
                continue
            rows[scene] = run_class(name, lambda p, r=robot: CollisionWorld(r, p.obstacles),
                                    load(scene, robot), args.problems, options, args.timeout,
                                    scene)
        lines += table(name.capitalize(), rows)
    emit(lines, args.out)


if __name__ == "__main__":
    main()
