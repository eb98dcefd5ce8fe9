"""Request bodies to core values, without a server: every obstacle type survives the JSON form
unchanged, and a core error is reported at its place in the request."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from core.errors import InvalidInputError
from core.model.scene import (
    Box,
    Capsule,
    Cylinder,
    Mesh,
    PointCloud,
    Pose,
    Sphere,
    obstacle_to_dict,
)
from service.schemas import CollisionRequest, PlanRequest

POSE = Pose(position=np.array([0.5, -0.2, 0.3]), orientation=np.array([0.0, 0.0, 0.6, 0.8]))
OBSTACLES = [
    Box(name="table", pose=POSE, size=np.array([0.6, 0.8, 0.04])),
    Sphere(name="ball", pose=POSE, radius=0.05),
    Cylinder(name="can", pose=POSE, radius=0.04, length=0.12),
    Capsule(name="pole", pose=POSE, radius=0.02, length=0.5),
    Mesh(name="tri", pose=POSE, vertices=np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.0]]),
         triangles=np.array([[0, 1, 2]])),
    PointCloud(name="scan", pose=POSE, points=np.array([[0, 0, 0], [0.02, 0.01, 0.0]]),
               resolution=0.01),
]


@pytest.mark.parametrize("obstacle", OBSTACLES, ids=lambda o: o.name)
def test_every_obstacle_type_round_trips(obstacle) -> None:
    body = {"goal": {"position": [0.4, 0.0, 0.4]}, "obstacles": [obstacle_to_dict(obstacle)]}
    (back,) = PlanRequest.model_validate(body).to_job(job_timeout_s=60.0).obstacles
    assert type(back) is type(obstacle) and back.name == obstacle.name
    assert obstacle_to_dict(back) == obstacle_to_dict(obstacle)


def test_core_errors_are_placed_in_the_request() -> None:
    bad = obstacle_to_dict(OBSTACLES[0]) | {"orientation": [0.0, 0.0, 0.0, 2.0]}
    body = {"goal": {"position": [0.4, 0.0, 0.4]},
            "obstacles": [obstacle_to_dict(OBSTACLES[1]), bad]}
    with pytest.raises(InvalidInputError) as err:
        PlanRequest.model_validate(body).to_job(job_timeout_s=60.0)
    assert err.value.field == "obstacles[1].orientation"


def test_deadline_and_search_budget_defaults() -> None:
    body = {"goal": {"position": [0.4, 0.0, 0.4]}}
    job = PlanRequest.model_validate(body).to_job(job_timeout_s=3.0)
    assert (job.deadline_s, job.options.planner.timeout_s) == (3.0, 1.5)
    job = PlanRequest.model_validate(body).to_job(job_timeout_s=60.0)
    assert (job.deadline_s, job.options.planner.timeout_s) == (30.0, 10.0)
    job = PlanRequest.model_validate(body | {"timeout_s": 4.0, "search_timeout_s": 4.0}).to_job(
        job_timeout_s=60.0)
    assert (job.deadline_s, job.options.planner.timeout_s) == (4.0, 4.0)
    for extra, field in (({"timeout_s": 5.0}, "timeout_s"),
                         ({"timeout_s": 2.0, "search_timeout_s": 2.5}, "search_timeout_s")):
        with pytest.raises(InvalidInputError) as err:
            PlanRequest.model_validate(body | extra).to_job(job_timeout_s=3.0)
        assert err.value.field == field


def test_bounds_hold_before_any_conversion() -> None:
    with pytest.raises(ValidationError):
        CollisionRequest.model_validate({"configurations": [[0.0] * 7] * 2001})
    with pytest.raises(ValidationError):
        PlanRequest.model_validate({"goal": {"position": [0.4, 0.0, float("inf")]}})
