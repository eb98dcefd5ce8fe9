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

Every problem is known feasible (its goal configuration is free, inside the limits and held
against gravity, as is the start), so a ``goal_unreachable`` or ``no_path`` from reachplan is
a wrong answer and is listed. Besides the built-in robots and the Fetch, ``--robots`` takes the
arms of example-robot-data in :data:`UNSEEN` (z1, kinova, ur3, baxter, bravo7, centauro,
so100, so101, tiago), registered as a user would register them (URDF, the package's SRDF
where it has one, no reference), with acceleration limits of 2 rad/s^2 since their URDFs
have none. Ratios are per problem solved by both; the median and the 95th percentile (nearest
rank) per robot and scene kind. Needs ``pip install -e .[bench]`` (OMPL).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.pose import fetch_robot, median, ratios, rrtconnect  # noqa: E402
from bench.report import emit, nearest_rank  # noqa: E402
from bench.robots import WRONG, Row, side_by_side  # noqa: E402
from bench.work import KINDS, ROBOTS, scenes  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.pipeline import plan_motion  # noqa: E402
from robots.build import build_robot  # noqa: E402
from robots.builtin import _resolver, _share_dir, load_builtin  # noqa: E402


@dataclass(frozen=True)
class Problem:
    kind: str
    world: CollisionWorld
    goal_point: np.ndarray
    goal: np.ndarray  # the generator's goal configuration (RRTConnect's goal)
    start: np.ndarray


#: Arms of example-robot-data that are not built in, registered as a user would: (URDF, SRDF
#: or None, end-effector link), paths in the package.
UNSEEN = {
    "z1": ("z1_description/urdf/z1.urdf", "z1_description/srdf/z1.srdf", "link06"),
    "kinova": ("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf",
               "j2s6s200_end_effector"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", None, "tool0"),
    "baxter": ("baxter_description/urdf/baxter.urdf",
               "baxter_description/srdf/baxter_manipulation.srdf", "left_gripper"),
    "bravo7": ("bravo7_description/urdf/bravo7_no_ee.urdf",
               "bravo7_description/srdf/bravo7_no_ee.srdf", "contact_point"),
    "centauro": ("centauro_description/urdf/centauro.urdf", None, "ball1_tip"),
    "so100": ("so_arm_description/urdf/so100.urdf", None, "gripper"),
    "so101": ("so_arm_description/urdf/so101.urdf", None, "gripper_frame_link"),
    "tiago": ("tiago_description/robots/tiago_no_hand.urdf", None, "arm_tool_link"),
}
#: Velocity and effort limits for the joints whose URDF has no <limit> (Bravo7's continuous
#: joints), given in joint_limits as a user would: the values its other joints have.
UNSEEN_JOINT_LIMITS = {
    "bravo7": {"joint_limits": {j: {"has_velocity_limits": True, "max_velocity": 0.5,
                                    "has_effort_limits": True, "max_effort": 9.0}
                                for j in ("joint1", "joint4", "joint6")}},
}
#: Their URDFs have no acceleration limits: this for every joint (rad/s^2, m/s^2).
UNSEEN_ACCELERATION = 2.0


def robot_named(name: str) -> Robot:
    """A built-in robot, the Fetch (``bench/fetch``) or an arm of :data:`UNSEEN`: its files
    from the package, meshes resolved there, no reference given."""
    if name == "fetch":
        return fetch_robot()
    if name not in UNSEEN:
        return load_builtin(name)
    urdf, srdf, ee = UNSEEN[name]
    share = _share_dir()
    base = Path(share) / "example-robot-data" / "robots"
    robot = build_robot((base / urdf).read_text(), name=name, ee_frame=ee,
                        srdf=None if srdf is None else (base / srdf).read_text(),
                        mesh_resolver=_resolver(share),
                        joint_limits=UNSEEN_JOINT_LIMITS.get(name))
    return dataclasses.replace(robot,
                               acceleration_limit=np.full(robot.dof, UNSEEN_ACCELERATION))


def problems(robot: Robot, count: int, seed: int, *, held: bool = True) -> list[Problem]:
    """``count`` problems: the generated scenes whose goal configuration the drives hold
    against gravity (all of them on most robots: :attr:`Robot.may_overload`), each with a
    free start drawn for it that they hold too; ``held=False``: whether they hold or not."""
    rng = np.random.default_rng(seed + 7)
    lower, upper = robot.limits_around(robot.reference)
    out = []
    for kind, obstacles, point, goal in scenes(robot, 3 * count, seed):
        if len(out) == count:
            break
        if held and not robot.holds_still(goal):
            continue
        world = CollisionWorld(robot, obstacles)
        while True:
            start = rng.uniform(lower, upper)
            if world.is_free(start) and (not held or robot.holds_still(start)):
                break
        out.append(Problem(kind, world, point, goal, start))
    return out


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
        robot = robot_named(name)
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
            row.rrt.append(rrtconnect(problem.world, problem, args.timeout))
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
