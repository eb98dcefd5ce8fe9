"""Goals with an orientation against OMPL RRTConnect, on the MotionBenchMaker problems of the
Panda and the Fetch, side by side.

    python bench/pose.py [--problems 10] [--fetch-problems 5] [--timeout 10] \\
        [--out docs/pose-benchmark.md]

Problems: the first ``--problems`` (Panda) or ``--fetch-problems`` (Fetch) of each scene class
that are known feasible: the goal configuration and the start inside the URDF limits and
collision-free. For each, one after the other so machine noise falls on all alike:

- **full pose**: reachplan's ``plan_motion`` (search, smoothing, timing, verification: the time
  to a verified table) to the tool frame's goal point (1 cm) and its goal orientation from the
  file (0.01 rad); the same to the point alone (the position-only time it is compared with);
  RRTConnect to the goal configuration (an easier problem: the configuration is given), plan
  only, OMPL's default motion resolution, the same Coal state checker;
- **approach axis**: the tool's approach axis (Panda ``panda_hand_tcp`` z, Fetch
  ``gripper_link`` x) along the direction the file's goal orientation gives it, within 5
  degrees, free about it (the goal configuration meets it: RRTConnect gets that);
- **down**, on the table classes and box: the approach axis pointing down within 5 degrees.
  Its feasibility is decided apart from the planner: inverse kinematics from 400 seeds drawn
  uniformly within the limits (their own generator, 200 iterations each) looking for a free
  configuration that meets it. Where one is found, RRTConnect plans to it; where none is, the
  problem is counted as infeasible and left out of both columns (reachplan's answer on it is
  listed).

Times are wall seconds; ratios are per problem, then the median. The Fetch is the robot as its
authors wrote it (``bench/fetch/robot``), with acceleration limits of 0.5 m/s^2 (the lift) and
2 rad/s^2 (the arm), since its URDF has none. Needs ``pip install -e .[bench]`` (OMPL).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.planner import rrtconnect_setup  # noqa: E402
from bench.report import emit, nearest_rank  # noqa: E402
from core.benchmarks import (  # noqa: E402
    FETCH_SCENES,
    MBM_SCENES,
    MbmProblem,
    load_fetch_scene,
    load_mbm_scene,
)
from core.collision import CollisionWorld  # noqa: E402
from core.model.kinematics import solve_oriented_ik  # noqa: E402
from core.model.orientation import Orientation  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.pipeline import MotionOptions, plan_motion  # noqa: E402
from core.search.planner import PlannerOptions  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.build import build_robot  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402

DOWN_SCENES = ("table_pick", "table_under_pick", "box")
AXIS_TOLERANCE_RAD = math.radians(5.0)
POSE_TOLERANCE_RAD = 0.01
FEASIBILITY_SEEDS = 400


@dataclass
class Row:
    """One scene class's figures: per problem, times (NaN where unsolved)."""

    problems: int = 0
    ours: list[float] = field(default_factory=list)  # time to a verified table, s
    ours_ok: int = 0
    point: list[float] = field(default_factory=list)  # the same, to the point alone
    rrt: list[float] = field(default_factory=list)  # RRTConnect plan-only, s
    rrt_ok: int = 0
    angle: list[float] = field(default_factory=list)  # end angle error of ours, rad
    failures: list[str] = field(default_factory=list)


def fetch_robot() -> Robot:
    root = ROOT / "bench" / "fetch" / "robot"
    return build_robot((root / "fetch.urdf").read_text(), name="fetch", ee_frame="gripper_link",
                       srdf=(root / "fetch.srdf").read_text(),
                       mesh_resolver=lambda n: str(root / n),
                       acceleration_limit=[0.5] + [2.0] * 7)


def rrtconnect(world: CollisionWorld, problem: MbmProblem, timeout_s: float) -> float:
    """RRTConnect's plan-only time to ``problem.goal``, s; NaN if it found no exact path."""
    setup = rrtconnect_setup(world, problem)
    t0 = time.perf_counter()
    solved = bool(setup.solve(timeout_s)) and setup.haveExactSolutionPath()
    return time.perf_counter() - t0 if solved else math.nan


def reachplan(world: CollisionWorld, problem: MbmProblem, options: MotionOptions,
              orientation: Orientation | None) -> tuple[float, float, str]:
    """(seconds to a verified table or NaN, end angle error or NaN, the outcome)."""
    t0 = time.perf_counter()
    motion = plan_motion(world, problem.goal_point, problem.start, options,
                         orientation=orientation)
    seconds = time.perf_counter() - t0
    if not motion.solved:
        return math.nan, math.nan, motion.status.value
    angle = motion.plan.ee_angle_error_rad
    return seconds, math.nan if angle is None else angle, "solved"


def feasible_axis_goal(world: CollisionWorld, problem: MbmProblem, axis: Orientation,
                       seed: int) -> np.ndarray | None:
    """A free configuration within the limits that meets ``axis`` at the goal point, found
    apart from the planner's own goal set (uniform seeds, their own generator); None if the
    seeds find none."""
    robot = world.robot
    rng = np.random.default_rng(seed)
    for _ in range(FEASIBILITY_SEEDS):
        x0 = robot.lower + (robot.upper - robot.lower) * rng.random(robot.dof)
        ik = solve_oriented_ik(robot, problem.goal_point, axis, x0, tolerance_m=2e-3,
                               max_iterations=200, chain=world.chain)
        if (ik.error_m <= 2e-3 and ik.angle_error_rad <= axis.tolerance_rad
                and world.is_free(ik.x)):
            return ik.x
    return None


def known_feasible(world: CollisionWorld, problem: MbmProblem) -> bool:
    """The goal configuration and the start inside the limits and collision-free."""
    return (problem.goal_in_limits and bool(np.all(world.robot.within_limits(problem.start)))
            and world.is_free(problem.goal) and world.is_free(problem.start))


@dataclass
class Kinds:
    """Per scene class, the rows of the three goal kinds."""

    pose: dict[str, Row] = field(default_factory=dict)  # the file's full pose
    approach: dict[str, Row] = field(default_factory=dict)  # its approach axis, 5 degrees
    down: dict[str, Row] = field(default_factory=dict)  # the approach axis down, 5 degrees


def record(row: Row, label: str, index: int, ours: tuple[float, float, str],
           point: tuple[float, float, str], rrt: float) -> None:
    row.problems += 1
    row.ours.append(ours[0])
    row.angle.append(ours[1])
    row.point.append(point[0])
    row.rrt.append(rrt)
    row.ours_ok += ours[2] == "solved"
    row.rrt_ok += not math.isnan(rrt)
    if ours[2] != "solved":
        row.failures.append(f"#{index} {ours[2]}")
    print(f"{label} #{index}: {ours[2]} {ours[0]:.3f} s, point {point[2]} {point[0]:.3f} s, "
          f"RRTConnect {rrt:.3f} s", flush=True)


def run_robot(name: str, robot: Robot, problems_of, scenes: tuple[str, ...], count: int,
              tool_axis: list[float], timeout_s: float) -> Kinds:
    options = MotionOptions(planner=PlannerOptions(timeout_s=timeout_s))
    kinds = Kinds()
    for scene in scenes:
        rows = (kinds.pose.setdefault(scene, Row()), kinds.approach.setdefault(scene, Row()))
        down_row = kinds.down.setdefault(scene, Row()) if scene in DOWN_SCENES else None
        taken = 0
        for problem in problems_of(scene):
            if taken >= count:
                break
            world = CollisionWorld(robot, problem.obstacles)
            if not known_feasible(world, problem):
                continue
            taken += 1
            point = reachplan(world, problem, options, None)
            rrt = rrtconnect(world, problem, timeout_s)
            pose = Orientation.pose(problem.goal_quat, POSE_TOLERANCE_RAD)
            # The tool's approach axis as the goal configuration has it, free about it.
            approach = Orientation.axis(tool_axis, pose.rotation @ tool_axis, AXIS_TOLERANCE_RAD)
            for row, kind, goal in zip(rows, ("pose", "approach"), (pose, approach),
                                       strict=True):
                record(row, f"{name} {scene} {kind}", problem.index,
                       reachplan(world, problem, options, goal), point, rrt)
            if down_row is None:
                continue
            down = Orientation.axis(tool_axis, [0.0, 0.0, -1.0], AXIS_TOLERANCE_RAD)
            ours = reachplan(world, problem, options, down)
            found = feasible_axis_goal(world, problem, down, seed=problem.index)
            if found is None:
                down_row.failures.append(f"#{problem.index} infeasible (ours: {ours[2]})")
                print(f"{name} {scene} down #{problem.index}: infeasible, ours {ours[2]}",
                      flush=True)
                continue
            rrt_down = rrtconnect(world, dataclasses.replace(problem, goal=found), timeout_s)
            record(down_row, f"{name} {scene} down", problem.index, ours, point, rrt_down)
    return kinds


def median(values: list[float]) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return statistics.median(finite) if finite else math.nan


def ratios(a: list[float], b: list[float]) -> list[float]:
    return [x / y for x, y in zip(a, b, strict=True) if not (math.isnan(x) or math.isnan(y))]


def table(title: str, rows: dict[str, Row], robot: str) -> list[str]:
    lines = [f"### {robot}: {title}", "",
             "| scene | problems | reachplan solved | RRTConnect solved | reachplan median ms "
             "| p95 ms | point-only median ms | ratio to point-only (median, p95) "
             "| RRTConnect median ms | ratio to RRTConnect (median, p95) "
             "| median end angle, mrad |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for scene, r in rows.items():
        if not r.problems:
            lines.append(f"| {scene} | 0 | | | | | | | | | |")
            continue
        to_point, to_rrt = ratios(r.ours, r.point), ratios(r.ours, r.rrt)
        lines.append(
            f"| {scene} | {r.problems} | {r.ours_ok} | {r.rrt_ok} | {1e3 * median(r.ours):.0f} "
            f"| {1e3 * nearest_rank(r.ours, 0.95):.0f} | {1e3 * median(r.point):.0f} "
            f"| {median(to_point):.2f}, {nearest_rank(to_point, 0.95):.2f} "
            f"| {1e3 * median(r.rrt):.0f} "
            f"| {median(to_rrt):.2f}, {nearest_rank(to_rrt, 0.95):.2f} "
            f"| {1e3 * median(r.angle):.2f} |")
    failures = [f"{scene} {f}" for scene, r in rows.items() for f in r.failures]
    lines += ["", "Not solved by reachplan: " + ("; ".join(failures) if failures else "none"), ""]
    return lines


def report(robot: str, axis: str, kinds: Kinds) -> list[str]:
    return (table("full pose", kinds.pose, robot)
            + table(f"the goal's approach axis (tool {axis}) within 5 degrees", kinds.approach,
                    robot)
            + table(f"tool {axis} down within 5 degrees (problems where a free configuration "
                    "meets it)", kinds.down, robot))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=10, help="Panda problems per class")
    parser.add_argument("--fetch-problems", type=int, default=5, help="Fetch problems per class")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per plan")
    parser.add_argument("--robots", nargs="*", default=["panda", "fetch"])
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()

    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(1)
    warm_up()
    lines = ["# Goals with an orientation: reachplan against RRTConnect", "",
             f"Python {platform.python_version()}, {platform.machine()}; {args.timeout:g} s "
             "per plan. reachplan: `plan_motion` to a verified timed table, default options; "
             f"full pose within {POSE_TOLERANCE_RAD} rad, axis within 5 degrees, point within "
             "1 cm. RRTConnect: plan only, to a goal configuration given (the file's, or for "
             "the axis one found apart, see the script), OMPL's default resolution, the same "
             "Coal checker. Ratios: per problem, reachplan's time over the other's, solved by "
             "both.", ""]
    if "panda" in args.robots:
        panda = load_builtin("panda")
        lines += report("Panda", "z", run_robot(
            "panda", panda, lambda s: load_mbm_scene(ROOT / "bench" / "mbm", s), MBM_SCENES,
            args.problems, [0.0, 0.0, 1.0], args.timeout))
    if "fetch" in args.robots:
        fetch = fetch_robot()
        lines += report("Fetch", "x", run_robot(
            "fetch", fetch, lambda s: load_fetch_scene(ROOT / "bench" / "fetch", s, fetch),
            FETCH_SCENES, args.fetch_problems, [1.0, 0.0, 0.0], args.timeout))
    emit(lines, args.out)


if __name__ == "__main__":
    main()
