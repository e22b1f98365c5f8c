"""Shared fixtures: small cameras keep closed-loop tests fast."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def small_table_scenario():
    """The chapter-1/2 scenario with its overhead camera shrunk to 128 x 128."""
    from kiel_drake.robot.station import load_scenario

    scenario = load_scenario()
    for camera in scenario.cameras:
        scale = 128 / camera.width
        camera.width = camera.height = 128
        camera.focal.x *= scale
        camera.focal.y *= scale
    return scenario
