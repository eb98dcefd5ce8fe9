"""Shared fixtures: real robots from example-robot-data, loaded once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from core.benchmarks import MBM_SCENES, MbmProblem, load_mbm_scene
from core.model.robot import Robot
from core.warmup import warm_up
from robots.builtin import load_builtin

REPO = Path(__file__).resolve().parents[1]
MBM_DIR = REPO / "bench" / "mbm"


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile (or load) the kernels before any test, as the install step and every worker do:
    on a fresh checkout the first plan would otherwise spend seconds of its time budget
    compiling, and which test that is depends on the order they run in."""
    warm_up()


@pytest.fixture(scope="session")
def panda() -> Robot:
    return load_builtin("panda")


@pytest.fixture(scope="session")
def mbm() -> dict[str, list[MbmProblem]]:
    return {scene: load_mbm_scene(MBM_DIR, scene) for scene in MBM_SCENES}
