"""The paper's point sweep against Coal: same inputs, same answers up to the sampling density."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from core.benchmarks import MbmProblem
from core.collision import CollisionWorld
from core.collision.pointsweep import PointSweepChecker
from core.errors import ResourceLimitError
from core.model.robot import Robot
from core.model.scene import Box, Mesh, PointCloud, Pose
from robots.build import build_robot
from tests.robots_planar import planar_urdf

SPACING = 0.01


@pytest.fixture(scope="module")
def arm() -> Robot:
    return build_robot(planar_urdf(), name="planar", ee_frame="tip")


def test_known_cases_on_the_planar_arm(arm: Robot) -> None:
    tet = np.array([[0.0, -0.1, -0.1], [0.0, 0.1, -0.1], [0.0, 0.0, 0.1], [0.05, 0.0, 0.0]])
    tris = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]]
    rng = np.random.default_rng(3)
    cases = [
        ([Box(name="b", pose=Pose(position=[0.25, 0.3, 0.0]), size=[0.1, 0.1, 0.1])],
         [(np.zeros(3), True), (np.array([math.atan2(0.3, 0.25), 0, 0]), False)]),
        ([], [(np.array([0.0, math.pi / 2, math.pi / 2]), True),
              (np.array([0.0, 2.0, 2.0]), False)]),
        ([Mesh(name="m", pose=Pose(position=[0.8, 0.0, 0.0]), vertices=tet, triangles=tris)],
         [(np.zeros(3), False), (np.array([0.6, 0.0, 0.0]), True)]),
        ([PointCloud(name="c", pose=Pose(position=[0.3, 0.0, 0.0]),
                     points=rng.uniform(-0.05, 0.05, size=(300, 3)), resolution=0.01)],
         [(np.zeros(3), False), (np.array([1.0, 0.0, 0.0]), True)]),
    ]
    for obstacles, expected in cases:
        world = CollisionWorld(arm, obstacles)
        sweep = PointSweepChecker(world, spacing_m=SPACING)
        for x, free in expected:
            assert world.is_free(x) is free
            assert sweep.is_free(x) is free


def test_literal_sweep_gives_the_same_answers(panda: Robot,
                                              mbm: dict[str, list[MbmProblem]]) -> None:
    world = CollisionWorld(panda, mbm["box"][0].obstacles)
    fast = PointSweepChecker(world, spacing_m=0.02)
    literal = PointSweepChecker(world, spacing_m=0.02, broad_phase=False)
    rng = np.random.default_rng(5)
    for x in rng.uniform(panda.lower, panda.upper, size=(20, panda.dof)):
        hit_fast, stats_fast = fast.check(x)
        hit_literal, stats_literal = literal.check(x)
        assert hit_fast == hit_literal
        assert stats_literal.multiplications == 9 * stats_literal.points_transformed
        # The paper's bound: 9 |K|^2 |P|max multiplications.
        bound = 9 * len(literal.components) ** 2 * literal.max_points
        assert stats_literal.multiplications <= bound
        assert stats_fast.points_transformed <= stats_literal.points_transformed


def _min_pair_distance(world: CollisionWorld, x: np.ndarray) -> float:
    """Smallest Coal distance over every checked pair, self pairs included."""
    gdata = pin.GeometryData(world.geometry_model)
    pin.computeDistances(world.model, world.model.createData(), world.geometry_model, gdata,
                         world.robot.to_q(x))
    return min(r.min_distance for r in gdata.distanceResults)


def test_agreement_with_coal_on_random_panda_configurations(
        panda: Robot, mbm: dict[str, list[MbmProblem]]) -> None:
    """2000 random configurations, 500 in each MotionBenchMaker scene class."""
    rng = np.random.default_rng(2024)
    total = agree = 0
    for scene, problems in mbm.items():
        world = CollisionWorld(panda, problems[0].obstacles)
        sweep = PointSweepChecker(world, spacing_m=SPACING)
        X = rng.uniform(panda.lower, panda.upper, size=(500, panda.dof))
        coal_free = np.array([world.is_free(x) for x in X])
        sweep_free = np.array([sweep.is_free(x) for x in X])
        assert 0.05 < coal_free.mean() < 0.95, scene  # both answers are well represented
        total += len(X)
        agree += int(np.sum(coal_free == sweep_free))
        # Where the sweep sees contact that Coal does not, the surfaces are within about one
        # grid cell diagonal: a sampling effect, never a distant false alarm.
        for x in X[coal_free & ~sweep_free]:
            assert _min_pair_distance(world, x) <= 2 * math.sqrt(3) * SPACING, scene
    assert agree / total >= 0.98, f"agreement {agree}/{total}"


@pytest.mark.parametrize("obstacle", [
    Box(size=np.array([2.0, 2.0, 2.0])),
    PointCloud(points=np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), resolution=0.5),
    Mesh(vertices=np.array([[0, 0, 0], [5.0, 0, 0], [0, 5.0, 0]]), triangles=np.array([[0, 1, 2]])),
], ids=["box", "points", "mesh"])
def test_samplings_beyond_the_point_budget_are_refused_before_allocation(
        arm: Robot, obstacle) -> None:
    """At 1 mm a 2 m box needs 8e9 points: refused by counting, in well under a second."""
    world = CollisionWorld(arm, [obstacle])
    with pytest.raises(ResourceLimitError) as err:
        PointSweepChecker(world, spacing_m=0.001)
    assert err.value.field == "spacing_m"
    PointSweepChecker(world, spacing_m=0.05)  # the same scene at a coarse spacing is fine


@pytest.mark.parametrize("obstacle", [
    Box(name="big", pose=Pose(position=np.array([3.0, 0.0, 0.0])), size=np.array([2.0, 2, 2])),
    None])
def test_a_refused_sampling_samples_nothing_first(panda: Robot, obstacle: Box | None,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Every component's budget is checked before any mesh is sampled: sampling the Panda's
    meshes that fit would cost seconds before the one that does not is reached."""
    from core.collision import pointsweep

    sampled: list[int] = []
    real = pointsweep.surface_points

    def counting(*args, **kwargs):  # type: ignore[no-untyped-def]
        sampled.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(pointsweep, "surface_points", counting)
    # 1 mm: the Panda's finest mesh needs too many points; 4 mm: only the 2 m box does.
    spacing = 0.001 if obstacle is None else 0.004
    world = CollisionWorld(panda, [] if obstacle is None else [obstacle])
    with pytest.raises(ResourceLimitError) as err:
        PointSweepChecker(world, spacing_m=spacing)
    assert err.value.field == "spacing_m" and sampled == []
