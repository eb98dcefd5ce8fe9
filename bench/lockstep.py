"""Two versions of reachplan side by side on the MotionBenchMaker problems: the same plans?

    python bench/lockstep.py --base REV [--problems 100] [--out docs/lockstep.md]

The working tree and the git revision ``REV`` (unpacked into a temporary folder) each run in a
process of their own, started together on every problem (one problem at a time, both at once,
so the machine's noise hits both alike). Each process plans the whole motion
(``plan_motion``: search, smoothing, timing, torques, verification) with the default options
and reports a digest of the discrete plan's waypoints and of the timed table (``t, q, qd,
qdd, tau``, every bit), the status, Coal's check count and its times. The report: how many
plans and tables are the same to the bit, the check counts, and the medians of the per-problem
time ratios (this tree over the base).

The child side uses only ``core.benchmarks``, ``core.collision.CollisionWorld``,
``core.pipeline.plan_motion`` and ``robots.builtin.load_builtin``, which every version since
the layout of packages keeps, and the compiled kernels' warm-up wherever the version has it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import IO, Any

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- the side that plans
def _digest(*arrays: Any) -> str:
    import numpy as np

    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=float)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _warm_up() -> None:
    import importlib

    for name in ("core.warmup", "core.compiled"):  # the kernels' warm-up, where it lives
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        module.warm_up()
        return
    raise SystemExit("no warm-up found")


def serve(tree: Path) -> None:
    """Plan the problems named on standard input (``scene index`` a line), one JSON line
    each on standard output, with the code of ``tree``."""
    sys.path.insert(0, str(tree))
    import numpy as np

    import core
    from core.benchmarks import load_mbm_scene
    from core.collision import CollisionWorld
    from core.pipeline import plan_motion
    from robots.builtin import load_builtin

    if Path(core.__file__).resolve().parents[1] != tree.resolve():
        raise SystemExit(f"imported {core.__file__}, not {tree}")
    _warm_up()
    panda = load_builtin("panda")
    scenes: dict[str, list[Any]] = {}
    out = sys.stdout
    out.write(json.dumps({"ready": True}) + "\n")
    out.flush()
    for line in sys.stdin:
        scene, index = line.split()
        if scene not in scenes:
            scenes[scene] = load_mbm_scene(ROOT / "bench" / "mbm", scene)
        problem = scenes[scene][int(index)]
        world = CollisionWorld(panda, problem.obstacles)
        t0 = time.perf_counter()
        motion = plan_motion(world, problem.goal_point, problem.start)
        total = time.perf_counter() - t0
        answer = {"status": motion.status.value, "checks": world.checks,
                  "duration_s": None, "energy_j": None, "position": None,
                  "fallback": bool(getattr(motion, "fallback", False)),
                  "bounds": world.bounds, "distances": world.distances,
                  "plan": _digest(motion.plan.waypoints),
                  "expanded": motion.plan.expanded,
                  "search_s": motion.plan.planning_time_s, "total_s": total,
                  "table": None, "motion": None}
        if motion.solved:
            timed = motion.timed
            answer["table"] = _digest(timed.t, timed.q, timed.qd, timed.qdd, motion.tau)
            answer["motion"] = _digest(timed.t, timed.q, timed.qd, timed.qdd)
            answer["duration_s"] = timed.duration_s
            answer["energy_j"] = motion.energy_j
            # How far the table went beyond the position limits (rad; <= 0: inside).
            answer["position"] = float(max(np.max(panda.lower - timed.q),
                                           np.max(timed.q - panda.upper)))
        out.write(json.dumps(answer) + "\n")
        out.flush()


# ---------------------------------------------------------------- the side that compares
def _unpack(rev: str, into: Path) -> Path:
    """The tree of ``rev`` in ``into`` (``git archive``: tracked files only)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev],
                             check=True, capture_output=True).stdout
    into.mkdir(parents=True)
    with tempfile.TemporaryFile() as f:
        f.write(archive)
        f.seek(0)
        with tarfile.open(fileobj=f) as tar:
            tar.extractall(into, filter="data")
    return into


class _Side:
    def __init__(self, tree: Path):
        self.proc = subprocess.Popen([sys.executable, __file__, "--serve", str(tree)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=str(tree))
        assert self._read().get("ready")

    def _read(self) -> dict[str, Any]:
        stdout: IO[str] = self.proc.stdout  # type: ignore[assignment]
        line = stdout.readline()
        if not line:
            raise SystemExit("a planning process ended early")
        return json.loads(line)

    def ask(self, scene: str, index: int) -> None:
        stdin: IO[str] = self.proc.stdin  # type: ignore[assignment]
        stdin.write(f"{scene} {index}\n")
        stdin.flush()

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        self.proc.wait(timeout=30)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--base", help="git revision to compare the working tree with")
    parser.add_argument("--problems", type=int, default=100, help="problems per scene class")
    parser.add_argument("--scenes", nargs="*", default=None)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--serve", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve is not None:
        serve(args.serve)
        return
    if not args.base:
        parser.error("--base REV is needed")
    sys.path.insert(0, str(ROOT))
    from core.benchmarks import MBM_SCENES

    scenes = args.scenes or list(MBM_SCENES)
    work = Path(tempfile.mkdtemp(prefix="reachplan-lockstep-"))
    try:
        base_tree = _unpack(args.base, work / "base")
        base, here = _Side(base_tree), _Side(ROOT)
        rows: list[tuple[str, int, dict[str, Any], dict[str, Any]]] = []
        for scene in scenes:
            for index in range(args.problems):
                base.ask(scene, index)
                here.ask(scene, index)
                rows.append((scene, index, base._read(), here._read()))
        base.close()
        here.close()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report = _report(rows, args.base, scenes, args.problems)
    print(report)
    if args.out:
        args.out.write_text(report + "\n", encoding="utf-8")


def _median_ratio(pairs: list[tuple[float, float]]) -> str:
    """The median of ``here / base`` over ``(base, here)`` pairs, with their count."""
    ratios = [here / base for base, here in pairs if base > 0]
    return f"{statistics.median(ratios):.3f} ({len(ratios)})" if ratios else "-"


def _report(rows: list[tuple[str, int, dict[str, Any], dict[str, Any]]], rev: str,
            scenes: list[str], problems: int) -> str:
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"],
                           capture_output=True, text=True).stdout.strip()
    changes = " (with uncommitted changes)" if dirty else ""
    lines = [f"# Lockstep: base `{rev}`, here `{head}`{changes}",
             "", f"First {problems} MotionBenchMaker problems of each class, Panda, "
             "`plan_motion` with default options, both versions started together on each "
             "problem. *same plan*: waypoints equal to the bit; *same table*: t, q, qd, qdd, "
             "tau equal to the bit (or both unsolved); *same motion*: t, q, qd, qdd alone; "
             "*ratio*: this version's time over the base's, per problem, median. *in limits*: "
             "solved tables whose every row is inside the joint position limits (1e-9 rad); "
             "*worst beyond*: the farthest a table went past a limit; *duration*, *energy*: "
             "this version's over the base's, median over the problems whose tables differ (both "
             "solved); *fallback*: tables timed in parts that stop between them.", "",
             "| scene | problems | solved (base / here) | same plan | same table | same motion "
             "| Coal checks (base / here) | same counts | search ratio | total ratio "
             "| in limits (base / here) | worst beyond, rad (base / here) | duration | energy "
             "| fallback (base / here) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    differing: list[str] = []
    for scene in scenes:
        sub = [(i, a, b) for s, i, a, b in rows if s == scene]
        if not sub:
            continue
        same_plan = sum(a["plan"] == b["plan"] and a["status"] == b["status"] for _, a, b in sub)
        same_table = sum(a["table"] == b["table"] for _, a, b in sub)
        same_motion = sum(a["motion"] == b["motion"] for _, a, b in sub)
        same_counts = sum((a["checks"], a["bounds"], a["distances"])
                          == (b["checks"], b["bounds"], b["distances"]) for _, a, b in sub)
        solved = (sum(a["status"] == "solved" for _, a, _ in sub),
                  sum(b["status"] == "solved" for _, _, b in sub))
        checks = (sum(a["checks"] for _, a, _ in sub), sum(b["checks"] for _, _, b in sub))
        search = statistics.median(b["search_s"] / max(a["search_s"], 1e-9) for _, a, b in sub)
        total = statistics.median(b["total_s"] / max(a["total_s"], 1e-9) for _, a, b in sub)
        inside = (sum(a["position"] is not None and a["position"] <= 1e-9 for _, a, _ in sub),
                  sum(b["position"] is not None and b["position"] <= 1e-9 for _, _, b in sub))
        beyond = tuple(max([r["position"] for r in side if r["position"] is not None],
                               default=0.0) for side in ([a for _, a, _ in sub],
                                                         [b for _, _, b in sub]))
        changed = [(a, b) for _, a, b in sub if a["table"] != b["table"]
                   and a["duration_s"] is not None and b["duration_s"] is not None]
        duration = _median_ratio([(a["duration_s"], b["duration_s"]) for a, b in changed])
        energy = _median_ratio([(a["energy_j"], b["energy_j"]) for a, b in changed])
        fallback = (sum(a["fallback"] for _, a, _ in sub), sum(b["fallback"] for _, _, b in sub))
        lines.append(f"| {scene} | {len(sub)} | {solved[0]} / {solved[1]} | {same_plan} "
                     f"| {same_table} | {same_motion} | {checks[0]} / {checks[1]} | {same_counts} "
                     f"| {search:.3f} | {total:.3f} | {inside[0]} / {inside[1]} "
                     f"| {max(beyond[0], 0.0):.4f} / {max(beyond[1], 0.0):.4f} | {duration} "
                     f"| {energy} | {fallback[0]} / {fallback[1]} |")
        differing += [f"{scene} #{i + 1}" for i, a, b in sub
                      if (a["plan"], a["motion"], a["checks"]) != (b["plan"], b["motion"],
                                                                     b["checks"])]
    lines += ["", "Problems whose plan, motion or check count differ (their `index` in the "
              "scene file): "
              + (", ".join(differing) if differing else "none.")]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
