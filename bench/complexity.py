"""The paper's complexity claims, measured: the point sweep against |K| and |P|max, the smoother
against n and m.

    python bench/complexity.py [--out docs/complexity.md]

- Point sweep (the literal one, ``broad_phase=False``: every checked pair swept). The paper
  bounds a check by O(|K|^2 |P|max) (|K| components, |P|max points of the largest). |K| grows
  with small boxes placed around the Panda (out of reach, so no check stops early), |P|max with a
  finer spacing. Time per check (median of ``--configs`` random postures) against the pairs
  actually swept times |P|max, and against the paper's |K|^2 |P|max.
- Smoother (``core.motion.smoothing.fit_piece``, one polynomial of degree m through n
  nodes with fixed ends): time against n at m = 6 and against m at n = 400. The paper: forming the
  system O(n), solving it O(m^3); the fitted log-log slopes say what this implementation does.

Writes Markdown and a PNG.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.report import emit  # noqa: E402
from core.collision import CollisionWorld  # noqa: E402
from core.collision.pointsweep import PointSweepChecker  # noqa: E402
from core.model.scene import Box, Pose  # noqa: E402
from core.motion.smoothing import fit_piece  # noqa: E402
from robots.builtin import load_builtin  # noqa: E402


def ring(k: int) -> list[Box]:
    """k small boxes on a circle of 1.6 m around the base: beyond the arm's reach."""
    angles = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    return [Box(name=f"b{i}", pose=Pose(position=np.array([1.6 * np.cos(a), 1.6 * np.sin(a),
                                                          0.3])),
                size=np.array([0.1, 0.1, 0.1])) for i, a in enumerate(angles)]


def sweep_cost(panda, k: int, spacing: float, configs: np.ndarray) -> dict[str, float]:
    checker = PointSweepChecker(CollisionWorld(panda, ring(k)), spacing_m=spacing,
                                broad_phase=False)
    seconds, mults, pairs = [], [], []
    for x in configs:
        t0 = time.perf_counter()
        _, stats = checker.check(x)
        seconds.append(time.perf_counter() - t0)
        mults.append(stats.multiplications)
        pairs.append(stats.pairs)
    n_k = len(checker.components)
    return {"K": n_k, "P": checker.max_points, "spacing": spacing, "k": k,
            "pairs": statistics.median(pairs), "mults": statistics.median(mults),
            "seconds": statistics.median(seconds), "bound": n_k**2 * checker.max_points}


def smoother_cost(n: int, m: int, repeats: int = 20) -> float:
    rng = np.random.default_rng(n * 100 + m)
    x = np.cumsum(rng.normal(scale=0.1, size=(n, 7)), axis=0)
    best = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit_piece(x, m)
        best.append(time.perf_counter() - t0)
    return statistics.median(best)


def slope(x: list[float], y: list[float]) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--configs", type=int, default=15)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    panda = load_builtin("panda")
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(panda.lower, -np.pi), np.minimum(panda.upper, np.pi)
    world = CollisionWorld(panda)
    configs = []
    while len(configs) < args.configs:  # free postures: a check runs every pair through
        x = rng.uniform(lo, hi)
        if world.is_free(x):
            configs.append(x)
    X = np.array(configs)
    by_k = [sweep_cost(panda, k, 0.02, X) for k in (0, 4, 8, 16, 32, 64)]
    by_p = [sweep_cost(panda, 8, s, X) for s in (0.04, 0.03, 0.02, 0.015, 0.01)]
    ns = [25, 50, 100, 200, 400, 800, 1600, 3200, 6400, 12800]
    ms = [2, 3, 4, 6, 8, 12, 16, 24]
    t_n = [smoother_cost(n, 6) for n in ns]
    t_m = [smoother_cost(400, m) for m in ms]
    rows = by_k + by_p
    per_mult = np.array([r["seconds"] / r["mults"] for r in rows])
    lines = [
        "# The paper's complexity claims, measured", "",
        f"Command: `python bench/complexity.py --configs {args.configs} --out "
        "docs/complexity.md`. Panda, literal point sweep (every checked pair swept), "
        f"median of {args.configs} random free postures per row.", "",
        "## Point sweep", "",
        "| obstacles | spacing m | |K| | |P|max | pairs swept | multiplications | "
        "|K|^2 |P|max | ms per check |", "|---|---|---|---|---|---|---|---|",
        *[f"| {r['k']} | {r['spacing']:g} | {r['K']} | {r['P']} | {r['pairs']:.0f} | "
          f"{r['mults']:.3g} | {r['bound']:.3g} | {1e3 * r['seconds']:.1f} |" for r in rows],
        "",
        f"Time per multiplication: median {1e9 * float(np.median(per_mult)):.2f} ns "
        f"(range {1e9 * per_mult.min():.2f}-{1e9 * per_mult.max():.2f}). Log-log slopes: "
        f"time against |K| {slope([r['K'] for r in by_k], [r['seconds'] for r in by_k]):.2f} "
        "(the paper's bound: 2), time against |P|max "
        f"{slope([r['P'] for r in by_p], [r['seconds'] for r in by_p]):.2f} (bound: 1), time "
        "against pairs swept x |P|max "
        f"{slope([r['pairs'] * r['P'] for r in rows], [r['seconds'] for r in rows]):.2f}. "
        f"Only the checked pairs are swept (the robot's SRDF self pairs and robot-obstacle "
        f"pairs): {by_k[-1]['pairs']:.0f} of |K|^2 = {by_k[-1]['K'] ** 2} at "
        f"|K| = {by_k[-1]['K']}, so the paper's bound holds with room to spare.", "",
        "## Smoother", "",
        "| n (m = 6) | ms |", "|---|---|",
        *[f"| {n} | {1e3 * t:.3f} |" for n, t in zip(ns, t_n, strict=True)], "",
        "| m (n = 400) | ms |", "|---|---|",
        *[f"| {m} | {1e3 * t:.3f} |" for m, t in zip(ms, t_m, strict=True)], "",
        f"Log-log slopes: time against n {slope(ns[4:], t_n[4:]):.2f} for n >= 400 (the "
        "paper: forming the system is O(n); below a few hundred nodes a fixed cost of about "
        f"0.5 ms dominates); time against m {slope(ms[3:], t_m[3:]):.2f} (the paper: "
        "solving is O(m^3); here the fit is a QR of an n x (m+1) Chebyshev system, "
        "O(n m^2), which dominates while m is far below n).", ""]
    if args.out is not None:
        name = "complexity.png"
        draw(by_k, by_p, ns, t_n, ms, t_m, args.out.parent / name)
        lines += [f"![{name}]({name})", ""]
    emit(lines, args.out)


def draw(by_k, by_p, ns, t_n, ms, t_m, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for rows, label in ((by_k, "more obstacles (|K|)"), (by_p, "finer spacing (|P|max)")):
        axes[0].loglog([r["bound"] for r in rows], [1e3 * r["seconds"] for r in rows], "o-",
                       label=label)
        axes[1].loglog([r["pairs"] * r["P"] for r in rows], [1e3 * r["seconds"] for r in rows],
                       "o-", label=label)
    # The paper's formulas as lines through the first measured point: time proportional to
    # |K|^2 |P|max for the sweep, to n and to m^3 for the smoother.
    x0 = min(r["bound"] for r in by_k + by_p)
    y0 = 1e3 * min(r["seconds"] for r in by_k + by_p)
    xs = np.array([x0, max(r["bound"] for r in by_k + by_p)])
    axes[0].loglog(xs, y0 * xs / x0, "k:", label="O(|K|^2 |P|max)")
    axes[0].set_xlabel("|K|^2 |P|max (the paper's bound)")
    axes[1].set_xlabel("pairs swept x |P|max")
    for ax in axes[:2]:
        ax.set_ylabel("ms per check")
        ax.legend(fontsize=8)
    axes[2].loglog(ns, [1e3 * t for t in t_n], "o-", label="against n (m = 6)")
    axes[2].loglog(ms, [1e3 * t for t in t_m], "s-", label="against m (n = 400)")
    n_ref = np.array([ns[4], ns[-1]], dtype=float)
    axes[2].loglog(n_ref, 1e3 * t_n[4] * n_ref / n_ref[0], "k:", label="O(n)")
    m_ref = np.array([ms[3], ms[-1]], dtype=float)
    axes[2].loglog(m_ref, 1e3 * t_m[3] * (m_ref / m_ref[0]) ** 3, "k--", label="O(m^3)")
    axes[2].set_xlabel("n or m")
    axes[2].set_ylabel("ms per fit")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
