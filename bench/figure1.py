"""The paper's Figure 1: goal-directedness L/P against the weight w of evaluation function (3).

    python bench/figure1.py [--problems 3] [--out docs/figure1.md]

The paper plots L/P (plan transitions over expanded vertices) against w and reports that the
computation falls sharply for w < 0.5. Here w is swept over (0, 1) for both criteria (energy (1),
time (2)) on two problem sets, one lattice step of 0.1 rad (no restarts) and a budget of
``--expansions`` a plan:

- simple, in the paper's setting: a planar three-link arm (three 1 kg links of 0.5, 0.1 and
  0.5 m in a horizontal plane) with the paper's estimate R1 (straight line to the goal point) and
  no goal snapping: a plan ends when a lattice vertex brings the tip within ``--tolerance``; goals
  in an empty plane and behind a wall;
- MotionBenchMaker, as the planner runs: the Panda on the first ``--problems`` of each scene
  class with its default estimate (goal set and obstacle-aware distance) and goal snapping.

Per w and criterion: how many were solved, median L/P, expansions and plan cost over the
problems solved. Writes Markdown and a PNG.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402
from core.benchmarks import MBM_SCENES, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.model.scene import Box, Pose  # noqa: E402
from core.search.costs import Criterion  # noqa: E402
from core.search.planner import Heuristic, PlannerOptions, plan_path  # noqa: E402
from robots.build import build_robot  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402
from tests.robots_planar import planar_urdf  # noqa: E402

WEIGHTS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def simple_problems() -> tuple[list[tuple[CollisionWorld, np.ndarray, np.ndarray]], object]:
    arm = build_robot(planar_urdf(), name="planar", ee_frame="tip", reference=[0.3, 0.4, 0.3])
    wall = Box(name="wall", pose=Pose(position=np.array([0.55, 0.45, 0.0])),
               size=np.array([0.06, 0.5, 0.3]))
    empty, walled = CollisionWorld(arm), CollisionWorld(arm, [wall])
    goals = [np.array(g) for g in ([-0.6, 0.6, 0.0], [0.2, -0.9, 0.0], [-0.9, -0.3, 0.0],
                                   [0.9, 0.6, 0.0])]
    start = arm.reference
    problems = [(empty, g, start) for g in goals] + [(walled, goals[3], start),
                                                     (walled, goals[0], start)]
    return problems, arm


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=2, help="MBM problems per scene class")
    parser.add_argument("--expansions", type=int, default=3000)
    parser.add_argument("--timeout", type=float, default=5.0)
    parser.add_argument("--tolerance", type=float, default=0.02, help="m, simple set")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    panda = load_builtin("panda")
    simple, _ = simple_problems()
    sets = {
        "simple (planar arm, R1, no snapping)": (simple, Heuristic.STRAIGHT_LINE, 0,
                                                  args.tolerance),
        "MotionBenchMaker (Panda, planner defaults)": (
            [(CollisionWorld(panda, p.obstacles), p.goal_point, p.start)
             for scene in MBM_SCENES
             for p in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]],
            Heuristic.COMBINED, PlannerOptions().snap_ik_iterations, 0.01),
    }
    rows: dict[tuple[str, str], list[tuple[float, int, float, float, float]]] = {}
    for set_name, (problems, heuristic, snap, tolerance) in sets.items():
        for criterion in (Criterion.ENERGY, Criterion.TIME):
            key = (set_name, criterion.value)
            rows[key] = []
            for w in WEIGHTS:
                options = PlannerOptions(criterion=criterion, weight=w, heuristic=heuristic,
                                         snap_ik_iterations=snap, tolerance_m=tolerance,
                                         refinements=0, max_expansions=args.expansions,
                                         timeout_s=args.timeout)
                lp, exp, cost = [], [], []
                for world, goal, start in problems:
                    result = plan_path(world, goal, start, options)
                    exp.append(result.expanded)  # the work, a failed search's included
                    if result.solved:
                        lp.append(result.goal_directedness)
                        cost.append(result.cost)
                solved = len(lp)
                rows[key].append((w, solved, statistics.median(lp) if lp else np.nan,
                                  statistics.median(exp) if exp else np.nan,
                                  statistics.median(cost) if cost else np.nan))
                print(f"{set_name} {criterion.value} w={w}: {solved}/{len(problems)} solved, "
                      f"L/P {rows[key][-1][2]:.3f}, expansions {rows[key][-1][3]:.0f}",
                      flush=True)
    lines = ["# The paper's Figure 1: goal-directedness against w", "",
             f"Command: `python bench/figure1.py --problems {args.problems} --expansions "
             f"{args.expansions} --out docs/figure1.md`. One lattice step of 0.1 rad, no "
             f"restarts, at most {args.expansions} expansions and {args.timeout:g} s a plan; "
             f"simple set: R1, no snapping, tolerance {args.tolerance:g} m; MotionBenchMaker: "
             "the planner's defaults, tolerance 0.01 m. "
             "Cells: solved, median L/P and plan cost (J for energy, s for time) over the "
             "problems solved, median expansions over all problems (a failed search counts "
             "what it expanded before its budget ran out).", ""]
    for (set_name, criterion), data in rows.items():
        n = len(sets[set_name][0])
        lines += [f"## {set_name}, {criterion} criterion", "",
                  "| w | solved | L/P | expansions | cost |", "|---|---|---|---|---|"]
        lines += [f"| {w:g} | {s}/{n} | {lp:.3f} | {e:.0f} | {c:.3g} |"
                  for w, s, lp, e, c in data]
        lines.append("")
    if args.out is not None:
        name = "figure1.png"
        draw(rows, args.out.parent / name)
        lines += [f"![{name}]({name})", ""]
    emit(lines, args.out)


def draw(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for (set_name, criterion), data in rows.items():
        w = [d[0] for d in data]
        style = "-" if criterion == "energy" else "--"
        label = f"{set_name}, {criterion}"
        axes[0].plot(w, [d[2] for d in data], style, marker="o", label=label)
        axes[1].plot(w, [d[3] for d in data], style, marker="o", label=label)
        costs = np.array([d[4] for d in data], dtype=float)
        best = np.nanmin(costs) if np.any(np.isfinite(costs)) else 1.0
        axes[2].plot(w, costs / best, style, marker="o", label=label)
    axes[0].set_ylabel("goal-directedness L/P")
    axes[1].set_ylabel("expanded vertices P (median)")
    axes[1].set_yscale("log")
    axes[2].set_ylabel("plan cost / best over w")
    for ax in axes:
        ax.set_xlabel("w in (3)")
        ax.axvline(0.5, color="grey", lw=0.6)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
