"""Collision-check throughput and the point sweep's agreement and cost, on MotionBenchMaker scenes.

    python bench/collision.py [--problems 5] [--configs 2000] [--sweep-configs 300] [--out F]

For each scene class: Coal checks per second for the Panda (one at a time, and batched on 2
threads), then the paper's point sweep on the same configurations (agreement with Coal, time
per check), then the sweep's cost against |K|^2 |P|max with the literal (no broad phase) sweep.
Random configurations are uniform within the joint limits (seeded), so about half collide.
Prints Markdown.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.benchmarks import MBM_SCENES, load_mbm_scene  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.collision.pointsweep import PointSweepChecker  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def rate(fn, X: np.ndarray) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    out = fn(X)
    return len(X) / (time.perf_counter() - t0), out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--problems", type=int, default=5, help="scenes per class")
    parser.add_argument("--configs", type=int, default=2000, help="configurations per scene")
    parser.add_argument("--sweep-configs", type=int, default=300)
    parser.add_argument("--spacing", type=float, default=0.01, help="point sweep spacing, m")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args()
    lines: list[str] = []

    def emit(text: str = "") -> None:
        lines.append(text)
        sys.stdout.write(text + "\n")
        sys.stdout.flush()

    emit("# Collision checking benchmark")
    emit()
    emit(f"Panda (example-robot-data meshes, fingers 0.04 m), first {args.problems} problems "
          f"of each MotionBenchMaker scene class, {args.configs} random configurations each "
          f"(uniform in the joint limits, seeded); point sweep on the first "
          f"{args.sweep_configs} of them at {args.spacing} m spacing. Python "
          f"{platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores.")
    emit()

    panda = load_builtin("panda")
    rng = np.random.default_rng(7)
    emit("| scene | pairs | free % | single checks/s | batch (2 threads) checks/s | "
          "sweep agreement | sweep ms/check | Coal ms/check |")
    emit("|---|---|---|---|---|---|---|---|")
    all_single, all_batch = [], []
    for scene in MBM_SCENES:
        problems = load_mbm_scene(ROOT / "bench" / "mbm", scene)[: args.problems]
        singles, batches, agree, total, sweep_ms, coal_ms, pairs, free = [], [], 0, 0, [], [], 0, []
        for problem in problems:
            world = CollisionWorld(panda, problem.obstacles)
            batch_world = CollisionWorld(panda, problem.obstacles, n_threads=2)
            pairs = world.n_pairs
            X = rng.uniform(panda.lower, panda.upper, size=(args.configs, panda.dof))
            r1, f1 = rate(lambda X, w=world: np.array([w.is_free(x) for x in X]), X)
            batch_world.are_free(X[:10])  # pool set-up outside the timing
            r2, f2 = rate(batch_world.are_free, X)
            if not np.array_equal(f1, f2):
                raise SystemExit("batch and single checks disagree")
            singles.append(r1)
            batches.append(r2)
            free.append(f1.mean())
            sweep = PointSweepChecker(world, spacing_m=args.spacing)
            Xs = X[: args.sweep_configs]
            t0 = time.perf_counter()
            s_free = np.array([sweep.is_free(x) for x in Xs])
            sweep_ms.append((time.perf_counter() - t0) / len(Xs) * 1e3)
            coal_ms.append(1e3 / r1)
            agree += int(np.sum(s_free == f1[: len(Xs)]))
            total += len(Xs)
        all_single += singles
        all_batch += batches
        emit(f"| {scene} | {pairs} | {100 * statistics.mean(free):.0f} | "
              f"{statistics.median(singles):.0f} | {statistics.median(batches):.0f} | "
              f"{agree}/{total} ({100 * agree / total:.1f}%) | "
              f"{statistics.median(sweep_ms):.1f} | {statistics.median(coal_ms):.2f} |")
    emit(f"\nmedian over all scenes: {statistics.median(all_single):.0f} checks/s single, "
          f"{statistics.median(all_batch):.0f} checks/s batch (ratio "
          f"{statistics.median(all_batch) / statistics.median(all_single):.2f})")

    # Cost of the literal sweep against |K|^2 |P|max: vary |P|max by the spacing and |K| by
    # the number of obstacles kept.
    problem = load_mbm_scene(ROOT / "bench" / "mbm", "table_pick")[0]
    X = rng.uniform(panda.lower, panda.upper, size=(20, panda.dof))
    emit("\n| obstacles | spacing m | |K| | |P|max | 9 |K|^2 |P|max | multiplications "
          "(median) | ms/check (median) |")
    emit("|---|---|---|---|---|---|---|")
    rows = []
    for n_obs in (0, 4, 12):
        for spacing in (0.04, 0.02, 0.01):
            world = CollisionWorld(panda, problem.obstacles[:n_obs])
            sweep = PointSweepChecker(world, spacing_m=spacing, broad_phase=False)
            stats = [sweep.check(x)[1] for x in X]
            # Only configurations that run to the end (no early stop) measure the full cost.
            full = [s for s, x in zip(stats, X, strict=True) if world.is_free(x)] or stats
            k, p = len(sweep.components), sweep.max_points
            mults = statistics.median(s.multiplications for s in full)
            ms = statistics.median(s.seconds for s in full) * 1e3
            rows.append((mults, ms, mults / (9 * k * k * p)))
            emit(f"| {n_obs} | {spacing} | {k} | {p} | {9 * k * k * p} | {mults:.0f} | "
                  f"{ms:.1f} |")
    # The time follows the multiplications actually made (linear fit through 0); those stay
    # under the paper's bound because only the checked pairs are swept and the first component
    # of a pair gives the points.
    x = np.array([r[0] for r in rows], dtype=float)
    y = np.array([r[1] for r in rows])
    slope = float(np.dot(x, y) / np.dot(x, x))
    r2 = 1.0 - float(np.sum((y - slope * x) ** 2) / np.sum((y - y.mean()) ** 2))
    emit(f"\nfit ms = c * multiplications: c = {slope * 1e6:.2f} ns per multiplication, "
          f"R^2 = {r2:.3f}; multiplications / (9 |K|^2 |P|max) = "
          f"{min(r[2] for r in rows):.3f} to {max(r[2] for r in rows):.3f}")
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
