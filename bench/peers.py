"""reachplan against OMPL RRTConnect, each to an executable, verified joint table, side by side.

    python bench/peers.py [--problems 10] [--out docs/benchmarks.md]

For each MotionBenchMaker problem (first ``--problems`` of each scene class), one after the
other so machine noise falls on both alike:

- reachplan: ``plan_motion`` to the goal point ``goal_points[0]`` (1 cm), its defaults: search,
  the paper's smoothing, time-optimal timing under the Panda's velocity and acceleration limits;
- OMPL RRTConnect in joint space to the MBM goal configuration (the easier problem: the
  configuration is given) with the same Pinocchio/Coal collision world, OMPL's default checking
  resolution (and again with the resolution matched to reachplan's: no robot point moves more
  than 1 cm between checks), then OMPL's path simplification (1 s at most), the simplified
  path interpolated every 0.1 rad (reachplan's lattice step), then TOPP-RA (``toppra``, cubic spline
  through those states) under the same velocity and acceleration limits, sampled at 10 ms.

Both tables then go through the same checks: torques by RNEA, mechanical energy
(integral of sum |tau qd|), worst |qd|, |qdd|, |tau| over their limits, and the dense collision
check of ``core.motion.verification`` (no robot point moves more than 5 mm between checks,
Coal on the example-robot-data meshes). "Time" is the wall time to the verified table. Ratios
reachplan / RRTConnect are per problem. Writes Markdown and PNG plots. Needs ``pip install -e
.[bench]``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.planner import matched_resolution, rrtconnect_setup  # noqa: E402
from bench.report import emit, nearest_rank  # noqa: E402
from bench.toppra_timing import toppra_table  # noqa: E402
from core.benchmarks import MBM_SCENES, MbmProblem, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.motion.dynamics import mechanical_energy, torques  # noqa: E402
from core.motion.verification import verify  # noqa: E402
from core.pipeline import plan_motion  # noqa: E402
from core.search.planner import PlannerOptions  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402

SAMPLE_PERIOD_S = 0.01
INTERPOLATION_RAD = 0.1  # spacing of the states the peer's spline goes through
PEERS = ("RRTConnect+TOPP-RA", "RRTConnect (matched)+TOPP-RA")
PLANNERS = ("reachplan", *PEERS)


@dataclass
class Outcome:
    solved: bool = False
    seconds: float = math.nan
    path_rad: float = math.nan
    duration_s: float = math.nan
    energy_j: float = math.nan
    qd_ratio: float = math.nan
    qdd_ratio: float = math.nan
    tau_ratio: float = math.nan
    jerk_ratio: float = math.nan
    zero_end_acc: bool = False
    collision_free: bool = False


def assess(world: CollisionWorld, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
           qdd: np.ndarray, seconds: float) -> Outcome:
    """The same figures for any timed table ``(N, dof)``."""
    robot = world.robot
    tau = torques(robot, q, qd, qdd)
    check = verify(world, t, q, qd, qdd, tau, velocity=robot.velocity_limit,
                   acceleration=robot.acceleration_limit, effort=robot.effort_limit,
                   jerk=robot.jerk_limit)
    assert check.worst_jerk is not None  # the Panda has Franka's jerk limits
    return Outcome(solved=True, seconds=seconds,
                   path_rad=float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1))),
                   duration_s=float(t[-1]), energy_j=mechanical_energy(t, qd, tau),
                   qd_ratio=float(check.worst_velocity.max()),
                   qdd_ratio=float(check.worst_acceleration.max()),
                   tau_ratio=float(check.worst_torque.max()),
                   jerk_ratio=float(check.worst_jerk.max()),
                   zero_end_acc=bool(np.all(np.abs(qdd[[0, -1]]) <= 1e-9)),
                   collision_free=check.collision_free)


def run_reachplan(world: CollisionWorld, problem: MbmProblem) -> Outcome:
    t0 = time.perf_counter()
    motion = plan_motion(world, problem.goal_point, problem.start)
    seconds = time.perf_counter() - t0
    if not motion.solved or motion.timed is None:
        return Outcome(seconds=seconds)
    timed = motion.timed
    return assess(world, timed.t, timed.q, timed.qd, timed.qdd, seconds)


def run_rrtconnect(world: CollisionWorld, problem: MbmProblem, timeout_s: float,
                   resolution: float | None = None) -> Outcome:
    robot = world.robot
    t0 = time.perf_counter()
    setup = rrtconnect_setup(world, problem, resolution)
    if not (setup.solve(timeout_s) and setup.haveExactSolutionPath()):
        return Outcome(seconds=time.perf_counter() - t0)
    setup.simplifySolution(1.0)
    path = setup.getSolutionPath()
    # States about every 0.1 rad along the straight segments, so the spline through them
    # stays close to the segments that were checked (much denser knots would give the spline
    # large second derivatives between TOPP-RA's grid points).
    path.interpolate(max(2, math.ceil(path.length() / INTERPOLATION_RAD) + 1))
    waypoints = np.array([[path.getState(i)[j] for j in range(robot.dof)]
                          for i in range(path.getStateCount())])
    # Path parameter: cumulative joint-space length, so the spline's speed is even.
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    table = toppra_table(s, waypoints, robot.velocity_limit, robot.acceleration_limit,
                         SAMPLE_PERIOD_S)
    if table is None:
        return Outcome(seconds=time.perf_counter() - t0)
    return assess(world, *table, time.perf_counter() - t0)


def med(values: list[float], fmt: str = ".2f") -> str:
    values = [v for v in values if not math.isnan(v)]
    return f"{statistics.median(values):{fmt}}" if values else "-"


def p95(values: list[float], fmt: str = ".2f") -> str:
    value = nearest_rank(values, 0.95)
    return "-" if math.isnan(value) else f"{value:{fmt}}"


def plot(results: dict[str, dict[str, list[Outcome]]], out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = [("seconds", "time to a verified table, s", True),
               ("duration_s", "motion duration, s", False),
               ("energy_j", "mechanical energy, J", False),
               ("path_rad", "joint path length, rad", False)]
    fig, axes = plt.subplots(1, len(figures), figsize=(4.2 * len(figures), 3.6))
    scenes = list(results)
    width = 0.27
    for ax, (key, title, log) in zip(axes, figures, strict=True):
        for k, planner in enumerate(PLANNERS):
            meds = []
            for scene in scenes:
                vals = [getattr(o, key) for o in results[scene][planner] if o.solved]
                meds.append(statistics.median(vals) if vals else np.nan)
            ax.bar(np.arange(len(scenes)) + (k - 1) * width, meds, width, label=planner)
        ax.set_xticks(np.arange(len(scenes)), [s.replace("_", "\n") for s in scenes],
                      fontsize=8)
        ax.set_title(f"median {title}", fontsize=9)
        if log:
            ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    name = "benchmarks-peers.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return [name]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=10, help="per scene class")
    parser.add_argument("--timeout", type=float, default=10.0, help="RRTConnect's, s")
    parser.add_argument("--scenes", nargs="*", default=list(MBM_SCENES))
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(1)
    panda = load_builtin("panda")
    warm_up()  # the compiled kernels, as a service worker loads them before its first job
    results: dict[str, dict[str, list[Outcome]]] = {}
    keys = ("seconds", "duration_s", "energy_j", "path_rad")
    ratios = {peer: {k: [] for k in keys} for peer in PEERS}
    for scene in args.scenes:
        results[scene] = {p: [] for p in PLANNERS}
        for problem in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]:
            if not problem.goal_in_limits:
                continue  # the goal configuration lies outside the URDF limits
            world = CollisionWorld(panda, problem.obstacles)
            ours = run_reachplan(world, problem)
            peers = {PEERS[0]: run_rrtconnect(world, problem, args.timeout),
                     PEERS[1]: run_rrtconnect(world, problem, args.timeout, matched_resolution(
                         world, PlannerOptions().motion_resolution_m))}
            results[scene]["reachplan"].append(ours)
            for name, peer in peers.items():
                results[scene][name].append(peer)
                if ours.solved and peer.solved:
                    for key in keys:
                        ratios[name][key].append(getattr(ours, key) / getattr(peer, key))
            print(f"{scene} #{problem.index}: " + ", ".join(
                f"{name} {o.seconds:.2f} s "
                f"{'ok' if o.collision_free else 'HIT' if o.solved else 'fail'}"
                for name, o in (("ours", ours), *peers.items())), flush=True)
    lines = [
        "# Benchmarks: reachplan beside OMPL RRTConnect + TOPP-RA", "",
        f"Command: `python bench/peers.py --problems {args.problems} --out docs/benchmarks.md`. "
        f"MotionBenchMaker Panda problems, first {args.problems} of each scene class (goals "
        "outside the URDF limits skipped). Python "
        f"{platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPU cores, "
        f"pin {version('pin')}, coal "
        f"{version('coal')}, ompl {version('ompl')}, toppra {version('toppra')}.", "",
        "Each cell: median (95th percentile) over the problems that planner solved. "
        "*Collision-free*: the final timed table passes the dense Coal check (no robot point "
        "moves more than 5 mm between checks). Limit ratios are the worst over the table "
        "(<= 1 holds the limit); jerk is the change of qdd from row to row over the time step "
        "(rows every 10 ms), against Franka's jerk limits. *qdd = 0 at ends*: tables whose "
        "first and last rows have zero acceleration.", "",
        "| scene | planner | solved | collision-free | time s | path rad | duration s "
        "| energy J | qd ratio | qdd ratio | tau ratio | jerk ratio | qdd = 0 at ends |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scene, by_planner in results.items():
        for planner, outcomes in by_planner.items():
            ok = [o for o in outcomes if o.solved]

            def cell(key: str, fmt: str = ".2f", ok: list[Outcome] = ok) -> str:
                vals = [getattr(o, key) for o in ok]
                return f"{med(vals, fmt)} ({p95(vals, fmt)})"

            free = sum(o.collision_free for o in ok)
            lines.append(
                f"| {scene} | {planner} | {len(ok)}/{len(outcomes)} | {free}/{len(ok)} | "
                f"{cell('seconds')} | {cell('path_rad')} | {cell('duration_s')} | "
                f"{cell('energy_j', '.1f')} | {cell('qd_ratio', '.3f')} | "
                f"{cell('qdd_ratio', '.3f')} | {cell('tau_ratio', '.3f')} | "
                f"{cell('jerk_ratio', '.3f')} | {sum(o.zero_end_acc for o in ok)}/{len(ok)} |")
    lines.append("")
    for name in PEERS:
        r = ratios[name]
        lines += [f"Per-problem ratios reachplan / {name}, median over the "
                  f"{len(r['seconds'])} problems both solved: time {med(r['seconds'])}, motion "
                  f"duration {med(r['duration_s'])}, energy {med(r['energy_j'])}, joint path "
                  f"length {med(r['path_rad'])}.", ""]
    lines += [
              "VAMP (the speed reference) is not measured here: PyPI has only its source "
              "package, whose build downloads files from the internet. Its published figures "
              "put planning on these problems well under 1 ms; re-checked with Coal against "
              "the example-robot-data meshes, 11 to 12 of 20 of its simplified paths per "
              "scene dip 0.1-1.5 cm into obstacles (figures from the problem set's notes, not "
              "measured by this script).", ""]
    if args.out is not None:
        for name in plot(results, args.out.parent):
            lines += [f"![{name}]({name})", ""]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
