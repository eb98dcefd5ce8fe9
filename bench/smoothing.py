"""The paper's smoother on planned MotionBenchMaker paths: degree, pieces, deviation.

    python bench/smoothing.py [--problems 10]

Plans each problem with the default planner options, then smooths the discrete joint-space
plan with the lattice step as r (bound 0.5 sqrt(7) r). Prints Markdown.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.benchmarks import MBM_SCENES, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.planner import PlannerOptions, plan_path  # noqa: E402
from core.smoothing import smooth  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=10)
    args = parser.parse_args()
    panda = load_builtin("panda")
    print("| scene | plans | nodes (median) | degree (median, max) | pieces (max) | "
          "deviation / bound (median, max) | smoothing ms (median) |")
    print("|---|---|---|---|---|---|---|")
    for scene in MBM_SCENES:
        nodes, degrees, pieces, ratios, times = [], [], [], [], []
        for problem in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]:
            world = CollisionWorld(panda, problem.obstacles)
            plan = plan_path(world, problem.goal_point, problem.start, PlannerOptions())
            if not plan.solved:
                continue
            t0 = time.perf_counter()
            path = smooth(plan.waypoints, plan.step_rad)
            times.append((time.perf_counter() - t0) * 1e3)
            nodes.append(len(plan.waypoints))
            degrees.append(max(path.degrees))
            pieces.append(len(path.pieces))
            ratios.append(path.max_deviation / path.bound)
        if not nodes:
            continue
        print(f"| {scene} | {len(nodes)} | {statistics.median(nodes):.0f} | "
              f"{statistics.median(degrees):.0f}, {max(degrees)} | {max(pieces)} | "
              f"{statistics.median(ratios):.2f}, {max(ratios):.2f} | "
              f"{statistics.median(times):.1f} |")


if __name__ == "__main__":
    main()
