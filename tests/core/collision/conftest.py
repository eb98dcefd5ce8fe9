"""Fixtures of the collision world's tests."""

from __future__ import annotations

import pytest

from core.model.robot import Robot
from robots.build import build_robot
from tests.robots_planar import planar_urdf


@pytest.fixture(scope="module")
def arm() -> Robot:
    return build_robot(planar_urdf(), name="planar", ee_frame="tip")

