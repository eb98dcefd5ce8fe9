"""What one unit of the planner's work costs on each robot, on one shared set of generated scenes.

    python bench/work.py [--scenes 12] [--seed 0] [--out docs/work-benchmark.md]

Scenes (:func:`scenes`, seeded): per robot, goal points where random free configurations within
the limits put the tool, each surrounded by one of four kinds of clutter, placed relative to the
point so that every robot meets the same kinds at the same distances: a table just under it,
a shelf (boards above and below, a back wall), pillars around it, a cage (a box open towards
the robot's base). A draw whose goal configuration or start (the robot's reference) collides
is drawn again.

Per robot, per scene: the mean time of a state check (``is_free`` at 200 random
configurations) and of a certified motion check (``path_is_free`` at 1 cm over a straight
motion of 0.2 rad in the joint norm from a free configuration, 100 of them), the median over
the scenes; and one expansion of the lattice search (``plan_path`` from the reference with the
lattice alone and at most 2000 expansions): the searches' time over their expansions, all
scenes together. Each with its ratio to the Panda's. Robots: the built-in ones and the Fetch
as its authors wrote it (``bench/fetch``).
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.pose import fetch_robot  # noqa: E402
from bench.report import emit  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.robot import Robot  # noqa: E402
from core.model.scene import Box, Cylinder, Obstacle, Pose  # noqa: E402
from core.search.planner import PlannerOptions, plan_path  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402

ROBOTS = ("panda", "ur5", "ur10", "xarm7", "fetch")
KINDS = ("table", "shelf", "pillars", "cage")


def clutter(kind: str, goal: np.ndarray, towards_base: np.ndarray,
            rng: np.random.Generator) -> list[Obstacle]:
    """Obstacles of ``kind`` around the goal point; ``towards_base``: the unit horizontal
    direction from the goal to the robot's base (the open side of shelves and cages)."""
    u = towards_base
    side = np.array([-u[1], u[0], 0.0])
    yaw = math.atan2(u[1], u[0])
    turn = Pose(position=[0.0, 0.0, 0.0],
                orientation=[0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]).orientation

    def box(name: str, centre: np.ndarray, size: list[float]) -> Box:
        return Box(name=name, pose=Pose(position=centre, orientation=turn), size=size)

    up = np.array([0.0, 0.0, 1.0])
    gap = rng.uniform(0.08, 0.14)  # room around the goal point
    if kind == "table":
        return [box("table", goal - up * (gap + 0.02), [0.6, 0.9, 0.04])]
    if kind == "shelf":
        depth, width = 0.35, 0.7
        return [box("board_low", goal - up * (gap + 0.01), [depth, width, 0.02]),
                box("board_high", goal + up * (gap + 0.06), [depth, width, 0.02]),
                box("back", goal - u * (depth / 2 + 0.01), [0.02, width, 2 * gap + 0.1])]
    if kind == "pillars":
        out = []
        for i, angle in enumerate(rng.uniform(0, 2 * math.pi) + np.arange(3) * 2 * math.pi / 3):
            at = goal + (gap + 0.12) * np.array([math.cos(angle), math.sin(angle), 0.0])
            out.append(Cylinder(name=f"pillar{i}", pose=Pose(position=at), radius=0.03,
                                length=0.8))
        return out
    # A cage: five walls, open towards the base.
    h = gap + 0.05
    return [box("back", goal - u * (h + 0.01), [0.02, 2 * h, 2 * h]),
            box("top", goal + up * (h + 0.01), [2 * h, 2 * h, 0.02]),
            box("bottom", goal - up * (h + 0.01), [2 * h, 2 * h, 0.02]),
            *(box(f"side{s:+d}", goal + s * side * (h + 0.01), [2 * h, 0.02, 2 * h])
              for s in (1, -1))]


#: Draws in a row without a scene before :func:`scenes` gives up on a robot (the arms of
#: the benchmarks need a few hundred at most, the SO-100 the most).
TRIES = 2000


def scenes(robot: Robot, count: int, seed: int
           ) -> list[tuple[str, list[Obstacle], np.ndarray, np.ndarray]]:
    """``count`` scenes ``(kind, obstacles, goal point, goal configuration)``, the kinds in
    turn, seeded per robot by ``seed``. Where :data:`TRIES` draws in a row give no scene of
    the kind due (its clutter always on the robot, say), the run stops with the kind named
    rather than drawing on for ever."""
    rng = np.random.default_rng(seed)
    lower, upper = robot.limits_around(robot.reference)
    bare = CollisionWorld(robot)
    out: list[tuple[str, list[Obstacle], np.ndarray, np.ndarray]] = []
    draws = 0  # since the last scene found
    while len(out) < count:
        kind = KINDS[len(out) % len(KINDS)]
        draws += 1
        if draws > TRIES:
            raise SystemExit(f"{robot.name}: no {kind} scene in {TRIES} draws (after "
                             f"{len(out)} scenes): no goal posture drawn kept itself and the "
                             "reference posture free of its clutter")
        x = rng.uniform(lower, upper)
        if not bare.is_free(x):
            continue
        goal = robot.ee_position(x)
        flat = np.array([-goal[0], -goal[1], 0.0])
        if np.linalg.norm(flat) < 0.2 or goal[2] < 0.1:
            continue  # too close over the base, or low: the clutter would enclose the robot
        obstacles = clutter(kind, goal, flat / np.linalg.norm(flat), rng)
        world = CollisionWorld(robot, obstacles)
        if world.is_free(x) and world.is_free(robot.reference):
            out.append((kind, obstacles, goal, x))
            draws = 0
    return out


def costs(robot: Robot, scene: tuple[str, list[Obstacle], np.ndarray, np.ndarray],
          rng: np.random.Generator) -> tuple[float, float, float, int]:
    """Mean seconds of one state check, one certified motion check and one expansion, and
    the expansions the plan made."""
    _, obstacles, goal, _ = scene
    world = CollisionWorld(robot, obstacles)
    lower, upper = robot.limits_around(robot.reference)
    X = rng.uniform(lower, upper, size=(200, robot.dof))
    t0 = time.perf_counter()
    free = [world.is_free(x, validate=False) for x in X]
    state = (time.perf_counter() - t0) / len(X)
    starts = [x for x, f in zip(X, free, strict=True) if f][:100] or [robot.reference]
    pairs = []
    for a in starts:
        d = rng.standard_normal(robot.dof)
        pairs.append((a, np.clip(a + 0.2 * d / np.linalg.norm(d), lower, upper)))
    t0 = time.perf_counter()
    for a, b in pairs:
        world.path_is_free(np.array([a, b]), resolution_m=0.01)
    motion = (time.perf_counter() - t0) / len(pairs)
    options = PlannerOptions(max_expansions=2000, connect_after=-1, timeout_s=60.0)
    result = plan_path(world, goal, robot.reference, options)
    expansion = result.planning_time_s / max(1, result.expanded)
    return state, motion, expansion, result.expanded


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scenes", type=int, default=12, help="scenes per robot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robots", nargs="*", default=list(ROBOTS))
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    warm_up()
    robots = {name: fetch_robot() if name == "fetch" else load_builtin(name)
              for name in args.robots}
    drawn = {name: scenes(robot, args.scenes, args.seed) for name, robot in robots.items()}
    rngs = {name: np.random.default_rng(args.seed + 1) for name in robots}
    measured: dict[str, list[tuple[float, float, float, int]]] = {name: [] for name in robots}
    # Scene by scene, every robot in turn: the machine's drift over the run reaches them all.
    for i in range(args.scenes):
        for name, robot in robots.items():
            if i >= len(drawn[name]):
                continue
            scene = drawn[name][i]
            measured[name].append(costs(robot, scene, rngs[name]))
            s, m, e, n = measured[name][-1]
            print(f"{name} {scene[0]} #{i}: state {1e6 * s:.0f} us, motion {1e6 * m:.0f} us, "
                  f"expansion {1e3 * e:.2f} ms ({n} expansions)", flush=True)
    rows = {}
    for name, values in measured.items():
        # An expansion's cost over all the scenes' searches together: a search that ends at
        # once (a snap) is mostly the goal set and the field, not expansions.
        rows[name] = [statistics.median(v[0] for v in values),
                      statistics.median(v[1] for v in values),
                      sum(v[2] * v[3] for v in values) / max(1, sum(v[3] for v in values))]
    base = rows.get("panda")
    lines = ["# One unit of work per robot, on the same generated scenes", "",
             f"Python {platform.python_version()}, {platform.machine()}; {args.scenes} scenes "
             f"per robot (table, shelf, pillars, cage in turn), seed {args.seed}. Medians over "
             "the scenes of each scene's mean (expansions: all the searches' time over all "
             "their expansions); ratio: over the Panda's; the robots measured in turn, scene "
             "by scene. Command: `python bench/work.py`.",
             "",
             "| robot | joints | state check, us | ratio | certified motion check (0.2 rad), "
             "us | ratio | expansion, ms | ratio |", "|---|---|---|---|---|---|---|---|"]
    for name, (s, m, e) in rows.items():
        dof = robots[name].dof
        r = ([s / base[0], m / base[1], e / base[2]] if base is not None
             else [math.nan] * 3)
        lines.append(f"| {name} | {dof} | {1e6 * s:.0f} | {r[0]:.2f} | {1e6 * m:.0f} "
                     f"| {r[1]:.2f} | {1e3 * e:.2f} | {r[2]:.2f} |")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
