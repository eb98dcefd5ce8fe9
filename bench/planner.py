"""reachplan's planner against OMPL RRTConnect on the MotionBenchMaker problems, side by side.

    python bench/planner.py [--problems 20] [--timeout 10] [--out docs/planner-benchmark.md]

Both planners use the same Panda model (example-robot-data meshes, fingers at 0.04 m, SRDF self
pairs) and the same Coal collision world. reachplan plans to the goal *point* (``goal_points[0]``,
frame ``panda_hand_tcp``, tolerance 1 cm) with its default settings; RRTConnect plans in joint
space to the MotionBenchMaker goal *configuration* (an easier problem: the configuration is
given), plan only, no simplification, twice: with OMPL's default motion-checking resolution
(1% of the joint-space extent, about 0.09 rad, which lets a Panda point move up to ~19 cm
between checks) and with the resolution matched to reachplan's (no point moves more than
1 cm between checks). Problems are run one after the other, each planner on the
same problem in turn, so machine noise hits both alike; ratios are per problem.
Needs the benchmark extra: ``pip install -e .[bench]``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402
from core.benchmarks import MBM_SCENES, MbmProblem, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.search.planner import PlannerOptions, plan_path  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def matched_resolution(world: CollisionWorld, resolution_m: float) -> float:
    """OMPL's checking resolution (a fraction of the space's extent) that keeps every robot
    point's motion between two checks under ``resolution_m``, as reachplan's checks do: a
    joint-space step d moves no point more than |R|_2 |d|_2 (R: the world's motion radii)."""
    robot = world.robot
    extent = float(np.linalg.norm(robot.upper - robot.lower))
    return resolution_m / float(np.linalg.norm(world.motion_radii)) / extent


def rrtconnect_setup(world: CollisionWorld, problem: MbmProblem,
                     resolution: float | None = None):
    """OMPL's SimpleSetup with RRTConnect from the problem's start to its goal configuration,
    states checked by ``world``. ``resolution``: OMPL's checking resolution (fraction of the
    space's extent); None = OMPL's 1%."""
    from ompl import base as ob
    from ompl import geometric as og

    robot: Robot = world.robot
    dof = robot.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    # Continuous joints have no limits: a turn either way around the start (OMPL samples a
    # bounded box).
    lower, upper = robot.limits_around(problem.start)
    for i in range(dof):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(
        lambda s: world.is_free(np.array([s[i] for i in range(dof)])))
    start, goal = space.allocState(), space.allocState()
    for i in range(dof):
        start[i] = float(problem.start[i])
        goal[i] = float(problem.goal[i])
    setup.setStartAndGoalStates(start, goal)
    if resolution is not None:
        setup.getSpaceInformation().setStateValidityCheckingResolution(resolution)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    return setup


def ompl_rrtconnect(world: CollisionWorld, problem: MbmProblem, timeout_s: float,
                    resolution: float | None = None) -> tuple[bool, float, float]:
    """(solved, plan-only seconds, joint path length rad) for RRTConnect to the goal config."""
    setup = rrtconnect_setup(world, problem, resolution)
    t0 = time.perf_counter()
    solved = bool(setup.solve(timeout_s)) and setup.haveExactSolutionPath()
    seconds = time.perf_counter() - t0
    length = float(setup.getSolutionPath().length()) if solved else float("nan")
    return solved, seconds, length


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=20, help="problems per scene class")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per plan")
    parser.add_argument("--scenes", nargs="*", default=list(MBM_SCENES))
    parser.add_argument("--no-ompl", action="store_true")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()

    if not args.no_ompl:
        import ompl.util as ou

        ou.setLogLevel(ou.LOG_NONE)
        ou.RNG.setSeed(1)
    panda = load_builtin("panda")
    warm_up()  # the compiled kernels, as a service worker loads them before its first job
    options = PlannerOptions(timeout_s=args.timeout)
    lines = [
        "# Planner success rate (reachplan only)" if args.no_ompl else
        "# Planner benchmark: reachplan against OMPL RRTConnect",
        "",
        f"MotionBenchMaker Panda problems, first {args.problems} of each scene class, "
        f"{args.timeout:g} s per plan. Python {platform.python_version()}, "
        f"{platform.machine()}, {platform.processor() or 'cpu'}.",
        "reachplan: goal point, tolerance 1 cm, default options "
        f"(heuristic {options.heuristic.value}, w = {options.weight}, "
        f"step {options.step_rad} rad, motion resolution {options.motion_resolution_m} m). "
        "RRTConnect: goal configuration given, plan only.",
        "",
        "| scene | reachplan solved | median ms | p95 ms | median expansions | median L/P "
        "| median path rad | RRTConnect (default) solved | median ms | median path rad "
        "| ratio ours / default | RRTConnect (matched) solved | median ms "
        "| ratio ours / matched |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    all_ratios: list[float] = []
    all_matched: list[float] = []
    failures: list[str] = []
    for scene in args.scenes:
        problems = load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]
        ours_t, ours_ok, exp, lp, plen = [], 0, [], [], []
        ompl_t, ompl_ok, olen, ratios = [], 0, [], []
        m_t, m_ok, m_ratios = [], 0, []
        for problem in problems:
            world = CollisionWorld(panda, problem.obstacles)
            result = plan_path(world, problem.goal_point, problem.start, options)
            ours_t.append(result.planning_time_s)
            if result.solved:
                ours_ok += 1
                exp.append(result.expanded)
                lp.append(result.goal_directedness)
                plen.append(result.joint_path_length_rad)
            else:
                failures.append(f"{scene} #{problem.index}: {result.status.value}")
            if args.no_ompl:
                continue
            if not problem.goal_in_limits:
                continue  # the goal configuration lies outside the URDF limits
            solved, seconds, length = ompl_rrtconnect(world, problem, args.timeout)
            ompl_t.append(seconds)
            if solved:
                ompl_ok += 1
                olen.append(length)
                if result.solved:
                    ratios.append(result.planning_time_s / seconds)
            m_solved, m_seconds, _ = ompl_rrtconnect(
                world, problem, args.timeout,
                matched_resolution(world, options.motion_resolution_m))
            m_t.append(m_seconds)
            if m_solved:
                m_ok += 1
                if result.solved:
                    m_ratios.append(result.planning_time_s / m_seconds)
            print(f"{scene} #{problem.index}: ours {result.status.value} "
                  f"{result.planning_time_s * 1e3:.0f} ms, RRTConnect "
                  f"{'ok' if solved else 'fail'} {seconds * 1e3:.0f} ms, matched "
                  f"{'ok' if m_solved else 'fail'} {m_seconds * 1e3:.0f} ms", flush=True)
        all_ratios += ratios
        all_matched += m_ratios
        n_ompl = len(ompl_t)
        if args.no_ompl:
            lines.append(
                f"| {scene} | {ours_ok}/{len(problems)} | "
                f"{statistics.median(ours_t) * 1e3:.0f} | {pct(ours_t, 95) * 1e3:.0f} | "
                f"{statistics.median(exp) if exp else 0:.0f} | "
                f"{statistics.median(lp) if lp else 0:.3f} | "
                f"{statistics.median(plen) if plen else float('nan'):.2f} | "
                "not run | | | | | | |")
            continue
        lines.append(
            f"| {scene} | {ours_ok}/{len(problems)} | {statistics.median(ours_t) * 1e3:.0f} | "
            f"{pct(ours_t, 95) * 1e3:.0f} | {statistics.median(exp) if exp else 0:.0f} | "
            f"{statistics.median(lp) if lp else 0:.3f} | "
            f"{statistics.median(plen) if plen else float('nan'):.2f} | "
            f"{ompl_ok}/{n_ompl} | "
            f"{statistics.median(ompl_t) * 1e3 if ompl_t else float('nan'):.0f} | "
            f"{statistics.median(olen) if olen else float('nan'):.2f} | "
            f"{statistics.median(ratios) if ratios else float('nan'):.2f} | "
            f"{m_ok}/{len(m_t)} | "
            f"{statistics.median(m_t) * 1e3 if m_t else float('nan'):.0f} | "
            f"{statistics.median(m_ratios) if m_ratios else float('nan'):.2f} |")
    if not args.no_ompl:
        lines += ["", "Median per-problem time ratio over all scenes: "
                  f"{statistics.median(all_ratios) if all_ratios else float('nan'):.2f} "
                  f"against RRTConnect's default resolution ({len(all_ratios)} problems solved "
                  "by both), "
                  f"{statistics.median(all_matched) if all_matched else float('nan'):.2f} "
                  "against "
                  f"the matched resolution ({len(all_matched)} problems).", ""]
    if failures:
        lines += ["reachplan failures: " + "; ".join(failures), ""]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
