"""The warm-up: after it, real plans compile nothing more."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from core.benchmarks import MbmProblem

_SIGNATURE_PROBE = """
import json, sys
import core.warmup
from core.benchmarks import load_mbm_scene
from core.collision import CollisionWorld
from core.search.planner import Heuristic, PlannerOptions, plan_path
from robots.builtin import load_builtin

def signatures():
    return {f"{m.__name__}.{name}": len(k.signatures)
            for m in core.warmup.KERNEL_MODULES
            for name, k in vars(m).items() if hasattr(k, "signatures")}

core.warmup.warm_up()
before = signatures()
panda = load_builtin("panda")
for scene in sys.argv[2:]:
    problem = load_mbm_scene(sys.argv[1], scene)[3]
    world = CollisionWorld(panda, problem.obstacles)
    assert plan_path(world, problem.goal_point, problem.start).solved, scene
    # The field's list from the first expansion (alone it need not solve them all).
    plan_path(world, problem.goal_point, problem.start,
              PlannerOptions(heuristic=Heuristic.OBSTACLE_AWARE, max_expansions=300))
# A robot whose closed meshes get the solids' test (core.collision.solids), asked through
# every state query, its read-only reference posture included.
import numpy as np
from core.model.scene import Box, Pose
ur5 = load_builtin("ur5")
world = CollisionWorld(ur5, [Box(name="table", pose=Pose(position=[0.3, 0.0, 0.0]),
                                 size=[0.4, 0.6, 0.04])])
assert world.layout.solid_arrays is not None
rng = np.random.default_rng(0)
lower, upper = ur5.limits_around(ur5.reference)
X = rng.uniform(lower, upper, size=(20, ur5.dof))
world.is_free(ur5.reference)
world.are_free(X)
world.colliding_pairs(X[0])
world.is_free_moved(X[1], 2)
goal = next(ur5.ee_position(x) for x in X if world.is_free(x))
plan_path(world, goal, ur5.reference, PlannerOptions(max_expansions=300))
after = signatures()
print(json.dumps({"kernels": len(before),
                  "new": {k: v for k, v in after.items() if v != before.get(k, 0)}}))
"""


def test_warmed_kernels_compile_nothing_for_real_problems(
        mbm: dict[str, list[MbmProblem]]) -> None:
    """After the warm-up alone (a fresh interpreter, as a worker starts), planning real
    problems of every scene class, the obstacle-aware field included, meets no argument types
    the warm-up did not: a new signature would be compiled inside some request's time budget.
    (In this process other tests may have compiled what the warm-up misses.)"""
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", _SIGNATURE_PROBE, str(root / "bench" / "mbm"),
                          *mbm], capture_output=True, text=True, cwd=root, check=True,
                         timeout=600)
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["kernels"] > 20
    assert report["new"] == {}
