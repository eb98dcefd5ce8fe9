"""The whole pipeline on MotionBenchMaker problems: smoothing, timing, energy, limit ratios.

    python bench/motion.py [--problems 10] [--out docs/motion-benchmark.md]

Each problem goes through ``plan_motion`` with its defaults (Panda limits: URDF velocity,
Franka's published accelerations, URDF effort). Per scene: plans timed, the smoothing degree
(largest piece), the node deviation over its bound, the motion's duration and mechanical
energy, the worst |qd|, |qdd|, |tau| to limit ratios, the tables inside the position limits
(must be all) and the worst position ratio, how often the smoothing bound had to be tightened,
and how often the node-to-node fallback was used. Prints Markdown. What a change costs in
duration and energy, problem by problem against an earlier version: ``bench/lockstep.py``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402
from bench.toppra_timing import toppra_table  # noqa: E402
from core.benchmarks import MBM_SCENES, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.pipeline import plan_motion  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def med_max(values: list[float], fmt: str = ".2f") -> str:
    return f"{statistics.median(values):{fmt}} / {max(values):{fmt}}" if values else "-"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=10)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    panda = load_builtin("panda")
    warm_up()  # the compiled kernels, as a service worker loads them before its first job
    lines = ["# Motion benchmark: plan, smooth, time, verify", "",
             f"First {args.problems} MotionBenchMaker problems per scene class, Panda. "
             "Cells are median / worst.", "",
             "*TOPP-RA, same path*: the smoothed path (sampled 10 times a node, cubic spline) "
             "timed by TOPP-RA under the same velocity and acceleration limits (no jerk "
             "limit), with its own worst qdd ratio on the 10 ms table; *ours / TOPP-RA*: "
             "duration ratio per problem; *in position limits*: tables whose every row is "
             "inside the joint position limits (1e-9 rad); *position ratio*: the worst "
             "joint's used fraction of the way from the middle of its range to a limit "
             "(<= 1: held). Needs the benchmark extra.", "",
             "| scene | timed | degree | deviation / bound | duration s | energy J "
             "| qd ratio | qdd ratio | tau ratio | jerk ratio | in position limits "
             "| position ratio | tightened | fallback | total s "
             "| TOPP-RA duration s | TOPP-RA qdd ratio | ours / TOPP-RA |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene in MBM_SCENES:
        rows: dict[str, list[float]] = {k: [] for k in (
            "degree", "dev", "dur", "energy", "v", "a", "tau", "jerk", "total", "topp",
            "topp_a", "ratio", "pos")}
        timed = tightened = fallback = inside = 0
        for problem in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]:
            world = CollisionWorld(panda, problem.obstacles)
            t0 = time.perf_counter()
            motion = plan_motion(world, problem.goal_point, problem.start)
            total = time.perf_counter() - t0
            if not motion.solved:
                continue
            timed += 1
            tightened += motion.tightened > 0
            fallback += motion.fallback
            check = motion.verification
            if motion.smoothed is not None:
                rows["degree"].append(max(motion.smoothed.degrees))
                rows["dev"].append(motion.smoothed.max_deviation / motion.smoothed.bound)
            rows["dur"].append(motion.timed.duration_s)
            rows["energy"].append(motion.energy_j)
            rows["v"].append(float(np.max(check.worst_velocity)))
            rows["a"].append(float(np.max(check.worst_acceleration)))
            rows["tau"].append(float(np.max(check.worst_torque)))
            assert check.worst_position is not None
            rows["pos"].append(float(np.max(check.worst_position)))
            q = motion.timed.q
            inside += bool(np.all(q >= panda.lower - 1e-9) and np.all(q <= panda.upper + 1e-9))
            if check.worst_jerk is not None:
                rows["jerk"].append(float(np.max(check.worst_jerk)))
            rows["total"].append(total)
            path = motion.smoothed
            if path is not None:
                u = np.linspace(0.0, path.length_u, 10 * math.ceil(path.length_u) + 1)
                table = toppra_table(u, path.evaluate(u), panda.velocity_limit,
                                     panda.acceleration_limit, 0.01)
                if table is not None:
                    rows["topp"].append(float(table[0][-1]))
                    rows["topp_a"].append(float(np.max(np.abs(table[3])
                                                       / panda.acceleration_limit)))
                    rows["ratio"].append(motion.timed.duration_s / float(table[0][-1]))
        lines.append(
            f"| {scene} | {timed}/{args.problems} | {med_max(rows['degree'], '.0f')} | "
            f"{med_max(rows['dev'])} | {med_max(rows['dur'])} | {med_max(rows['energy'], '.0f')}"
            f" | {med_max(rows['v'], '.3f')} | {med_max(rows['a'], '.3f')} | "
            f"{med_max(rows['tau'], '.3f')} | {med_max(rows['jerk'], '.3f')} | "
            f"{inside}/{timed} | {med_max(rows['pos'], '.4f')} | "
            f"{tightened} | {fallback} | {med_max(rows['total'])} | "
            f"{med_max(rows['topp'])} | {med_max(rows['topp_a'], '.3f')} | "
            f"{med_max(rows['ratio'])} |")
        print(lines[-1], flush=True)
    emit(lines, args.out)


if __name__ == "__main__":
    main()
