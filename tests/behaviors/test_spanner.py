"""Behaviour 3 (screw spanner, §3.6): scene, calibration, learning, short application."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kiel_drake.behaviors import spanner as sp
from kiel_drake.planning.trajectory import TrajectoryStructure
from kiel_drake.vision.stereo import StereoCalibration


def test_scenario_places_or_removes_the_spanner():
    s = sp.spanner_scenario(sp.SpannerPose(0.5, 0.1, math.radians(20)))
    assert [c.name for c in s.cameras] == ["left", "right"]
    assert s.cameras[0].width == 512
    names = [d.add_model.name for d in s.directives if d.add_model]
    assert "spanner" in names
    weld = [d.add_weld for d in s.directives if d.add_weld and d.add_weld.child == "spanner::post"]
    X = weld[0].X_PC.GetDeterministicValue()
    assert X.translation() == pytest.approx([0.5, 0.1, 0.0])
    empty = sp.spanner_scenario(None, camera_size=256)
    assert "spanner" not in [d.add_model.name for d in empty.directives if d.add_model]
    assert empty.cameras[1].width == 256 and empty.cameras[1].focal.x == pytest.approx(575.0)


def test_calibration_grid_needs_six_stops():
    with pytest.raises(ValueError, match="6"):
        sp.calibration_stops(np.zeros(6), (1, 1, 5))


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    empty = sp.spanner_scenario(None)
    q0 = np.asarray(empty.q0, float)
    cal = sp.calibrate(empty, q0, grid=(3, 3, 2))
    demo = sp.demonstrate(sp.spanner_scenario(sp.DEMO_POSE), sp.DEMO_POSE, cal.calibration, q0)
    learned = sp.learn(demo)
    return cal, demo, learned, tmp_path_factory.mktemp("spanner")


def test_calibration_from_the_tracked_reference_point(pipeline):
    cal, _, _, tmp = pipeline
    assert cal.used.sum() >= 6
    assert cal.calibration.reprojection_rms < 0.6
    assert cal.validation_error.mean() < 2e-3
    path = cal.calibration.save(tmp / "cal.kd")
    back = StereoCalibration.load(path)
    assert back.P1 == pytest.approx(cal.calibration.P1)


def test_learned_trajectory_is_the_quarter_circle(pipeline):
    _, demo, learned, tmp = pipeline
    assert demo.found.all()
    assert len(learned.smoothed) == 31
    nodes = learned.smoothed.origin + learned.smoothed.vectors
    dev = sp.radius_deviation(nodes, sp.DEMO_POSE, sp.REFERENCE_RADIUS)
    assert np.abs(dev).max() < 1.5e-3
    back = TrajectoryStructure.load(learned.smoothed.save(tmp / "traj.kd"))
    assert back.vectors == pytest.approx(learned.smoothed.vectors)


def test_short_application_turns_the_screw(pipeline):
    cal, _, learned, _ = pipeline
    app = sp.apply_trajectory(learned.smoothed, cal.calibration, max_nodes=4)
    assert app.ok, app.message
    assert app.tracking_found == 1.0
    # 3 steps of 3 degrees, through the friction grasp
    assert math.degrees(app.screw_turn) == pytest.approx(9.0, abs=1.5)
    assert app.path_deviation.max() < 3e-3
    with pytest.raises(ValueError):
        sp.apply_trajectory(learned.smoothed, cal.calibration, max_nodes=1)
