"""The control laws in closed loop on the MotionBenchMaker problems: how far the simulated
motion strays from the table under a payload and a model error, and what the simulation costs.

    python bench/control.py [--problems 5] [--out docs/control-benchmark.md]

For the first ``--problems`` of each Panda scene class, reachplan plans the motion once
(``plan_motion``, default options); then for each law (computed torque, PD with gravity; 5 Hz,
damping 1, 1 kHz), each payload (0-3 kg at the end effector, unknown to the law) and each model
error (0-20% on every link's mass and inertia), the law is synthesised and the loop simulated
and checked (``core.control``), without retiming. Reported per setting, as medians over the
problems: the largest joint tracking error, the largest end-effector deviation from the table,
the smallest clearance, the end-effector error after 0.5 s of settling; and the share of
problems where the loop stayed safe (collision-free, inside the limits, unsaturated, goal
held). The cost is the wall time of one simulation and its check per second of simulated
motion. Writes Markdown and a PNG plot beside it.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit, nearest_rank  # noqa: E402
from core.benchmarks import MBM_SCENES, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.control import (  # noqa: E402
    ControlLaw,
    ControlOptions,
    Reference,
    assess,
    simulate,
    synthesise,
)
from core.pipeline import plan_motion  # noqa: E402
from core.warmup import warm_up  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402

PAYLOADS_KG = (0.0, 1.0, 2.0, 3.0)
MODEL_ERRORS = (0.0, 0.1, 0.2)
FIGURES = ("tracking_mrad", "deviation_mm", "clearance_mm", "end_mm", "safe")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=5, help="problems per scene class")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    warm_up()
    panda = load_builtin("panda")
    results: dict[tuple[str, float, float], dict[str, list[float]]] = {}
    cost_per_second: list[float] = []
    durations: list[float] = []
    for scene in MBM_SCENES:
        for problem in load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]:
            world = CollisionWorld(panda, problem.obstacles)
            motion = plan_motion(world, problem.goal_point, problem.start)
            if not motion.solved or motion.timed is None or motion.tau is None:
                print(f"{scene} #{problem.index}: {motion.status.value}, left out", flush=True)
                continue
            timed = motion.timed
            durations.append(timed.duration_s)
            ref = Reference(timed.t, timed.q, timed.qd, timed.qdd)
            for law in ControlLaw:
                for payload in PAYLOADS_KG:
                    for error in MODEL_ERRORS:
                        options = ControlOptions(law=law, payload_kg=payload,
                                                 model_error=error)
                        t0 = time.perf_counter()
                        gains = synthesise(panda, timed.q, motion.tau, options)
                        sim = simulate(panda, ref, gains, options)
                        report = assess(world, sim, problem.goal_point, 0.01)
                        cost_per_second.append((time.perf_counter() - t0)
                                               / float(sim.t[-1]))
                        row = results.setdefault((law.value, payload, error),
                                                 {k: [] for k in FIGURES})
                        row["tracking_mrad"].append(1e3 * report.max_tracking_error_rad)
                        row["deviation_mm"].append(1e3 * report.max_ee_deviation_m)
                        row["clearance_mm"].append(1e3 * report.min_clearance_m)
                        row["end_mm"].append(1e3 * report.end_effector_error_m)
                        row["safe"].append(float(report.safe))
            print(f"{scene} #{problem.index}: {timed.duration_s:.2f} s motion, "
                  f"{len(results)} settings", flush=True)
    n = len(durations)
    lines = [
        "# Control laws in closed loop", "",
        f"{n} MotionBenchMaker Panda motions (first {args.problems} of each class), "
        f"median duration {statistics.median(durations):.2f} s; Python "
        f"{platform.python_version()}, {platform.machine()}. Laws at 5 Hz bandwidth, damping "
        "ratio 1, 1 kHz with the torque held, the plant integrated by RK4; payload at the end "
        "effector and model error on every link unknown to the law; no friction or noise; "
        "0.5 s of settling; no retiming. Medians over the motions; *safe*: the share whose "
        "loop was collision-free, inside the limits, unsaturated and ended within 1 cm.", "",
        "| law | payload, kg | model error | tracking error, mrad | end-effector deviation, mm "
        "| clearance, mm | end error, mm | safe |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (law, payload, error), row in results.items():
        lines.append(
            f"| {law} | {payload:g} | {100 * error:.0f}% "
            f"| {statistics.median(row['tracking_mrad']):.2f} "
            f"| {statistics.median(row['deviation_mm']):.2f} "
            f"| {statistics.median(row['clearance_mm']):.1f} "
            f"| {statistics.median(row['end_mm']):.2f} "
            f"| {100 * statistics.mean(row['safe']):.0f}% |")
    lines += [
        "",
        "Cost of one simulation with its safety check, per second of simulated motion: median "
        f"{statistics.median(cost_per_second):.3f} s, p95 "
        f"{nearest_rank(cost_per_second, 0.95):.3f} s ({len(cost_per_second)} simulations).",
        ""]
    if args.out is not None:
        png = args.out.with_suffix(".png")
        plot(results, png)
        lines += [f"![deviation against payload]({png.name})", ""]
    emit(lines, args.out)


def plot(results: dict[tuple[str, float, float], dict[str, list[float]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, law in zip(axes, ControlLaw, strict=True):
        for error in MODEL_ERRORS:
            ys = [statistics.median(results[(law.value, p, error)]["deviation_mm"])
                  for p in PAYLOADS_KG]
            ax.plot(PAYLOADS_KG, ys, marker="o", label=f"model error {100 * error:.0f}%")
        ax.set_title(law.value)
        ax.set_xlabel("payload, kg")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("median largest end-effector deviation, mm")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
