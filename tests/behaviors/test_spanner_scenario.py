"""The spanner scenario: layered files, the example, bad scenarios refused before any run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kiel_drake.behaviors.spanner import SpannerPose, load_spanner_scenario
from kiel_drake.behaviors.spanner.checks import (
    calibration_stop_points,
    calibration_volume,
    demonstration_angles,
    in_view_problem,
    true_projection,
)
from kiel_drake.behaviors.spanner.scene import REFERENCE_RADIUS, arc_points, station_with
from kiel_drake.cli import main
from kiel_drake.robot.scenario_edit import model_names
from kiel_drake.robot.station import ScenarioError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "spanner_moved.yaml"


@pytest.fixture(scope="module")
def default():
    return load_spanner_scenario()


def test_defaults_are_the_old_constants(default):
    assert default.demonstration.pose == SpannerPose(x=0.55, y=0.0, angle_deg=-45.0)
    assert default.application.poses == [SpannerPose(x=0.52, y=0.05, angle_deg=-30.0)]
    assert default.demonstration.steps == 30 and default.demonstration.step_deg == 3.0
    assert [c.name for c in default.station.cameras] == ["left", "right"]
    # the station has no spanner: the behaviour puts it where the scenario says
    assert "spanner" not in model_names(default.station)
    assert default.obstacle_pose() == default.application.poses[0]


def test_example_moves_and_turns_the_spanner():
    s = load_spanner_scenario(EXAMPLE)
    d, old = s.demonstration.pose, SpannerPose()
    assert math.hypot(d.x - old.x, d.y - old.y) >= 0.05
    assert abs(d.angle_deg - old.angle_deg) >= 20.0
    assert len(s.application.poses) >= 3
    for p in s.application.poses:
        assert math.hypot(p.x - d.x, p.y - d.y) >= 0.05


def test_overrides_and_the_derived_calibration_volume(default):
    s = load_spanner_scenario(None, ["application.poses=[{x: 0.58, y: -0.02, angle_deg: -50}]",
                                     "calibration.margin=0.02"])
    assert s.application.poses[0].x == pytest.approx(0.58)
    lo, hi = calibration_volume(s)
    arcs = np.vstack([arc_points(p, demonstration_angles(s)) for _, p in s.all_poses()])
    assert np.allclose(lo, arcs.min(axis=0) - 0.02) and np.allclose(hi, arcs.max(axis=0) + 0.02)
    given = load_spanner_scenario(None, ["calibration.x=[0.58, 0.72]"])
    assert calibration_volume(given)[0][0] == pytest.approx(0.58)
    points, yaws = calibration_stop_points(default)
    assert len(points) >= 40 and np.ptp(yaws) > math.radians(90)
    assert in_view_problem(default.station, points) is None


def test_true_projection_is_drakes_pinhole_shifted_to_the_trackers_pixels(default):
    # a point on the optical axis lands on the principal point, half a pixel lower in the
    # tracker's (OpenCV's) pixel coordinates; the tracker on rendered images agrees with
    # this to about 0.05 px on average (test_spanner.py)
    camera = default.station.cameras[0]
    K = camera.MakeCameras()[0].core().intrinsics().intrinsic_matrix()
    p = camera.X_PB.GetDeterministicValue().multiply([0.0, 0.0, 1.0])
    uv = true_projection(default.station, p)[0, 0]
    assert uv == pytest.approx(K[:2, 2] - 0.5, abs=1e-6)
    behind = camera.X_PB.GetDeterministicValue().multiply([0.0, 0.0, -1.0])
    assert np.isnan(true_projection(default.station, behind)[0, 0]).all()


def test_station_with_the_spanner_welded_or_free(default):
    welded = station_with(default.station, spanner=SpannerPose(x=0.5, y=0.1, angle_deg=20))
    weld = [d.add_weld for d in welded.directives
            if d.add_weld is not None and d.add_weld.child == "spanner::post"][0]
    assert weld.X_PC.GetDeterministicValue().translation() == pytest.approx([0.5, 0.1, 0.0])
    free = station_with(default.station, movable_spanner=True, movable_obstacle=True)
    assert {"spanner", "obstacle"} <= set(model_names(free))
    assert not any(d.add_weld is not None and d.add_weld.child.startswith("spanner::")
                   for d in free.directives)
    with pytest.raises(ValueError, match="already"):
        station_with(welded, spanner=SpannerPose())


@pytest.mark.parametrize("override, field, reason", [
    ("demonstration.pose.colour=1", "demonstration.pose.colour", "unknown"),
    ("application.step='fast'", "application.step", "number"),
    ("demonstration.pose={x: 0.62, y: 0.1, angle_deg: 10}", "demonstration.pose",
     "view"),
    ("application.poses=[{x: 0.55, y: -0.12, angle_deg: -45}]", "application.poses[0]",
     "view"),
    ("application.poses=[{x: 0.3, y: 0.0, angle_deg: 0}]", "application.poses[0]", ""),
    ("application.poses=[]", "application.poses", "at least one"),
    ("demonstration.steps=1", "demonstration.steps", "[2, 200]"),
    ("demonstration.step_deg=.nan", "demonstration.step_deg", "must lie"),
    ("demonstration.smoothing=bezier", "demonstration.smoothing", "spline, taubin"),
    ("obstacle.blocked_node=29", "obstacle.blocked_node", "either side"),
    ("obstacle.overlap=0.05", "obstacle.overlap", "must lie"),
    ("evaluation.x=[0.40, 0.70]", "evaluation", "view"),
    ("evaluation.y=[0.1, 0.0]", "evaluation.y", "low <= high"),
    ("calibration.grid=[2, 2]", "calibration.grid", "3 counts"),
    ("calibration.z=[0.10, 0.11]", "calibration.z", "20 mm"),
    ("calibration.x=[1.0, 1.2]", "calibration", "view"),
])
def test_bad_scenarios_are_refused_naming_the_field(override, field, reason):
    with pytest.raises(ScenarioError) as err:
        load_spanner_scenario(None, [override])
    message = str(err.value)
    assert "\n" not in message
    assert f"'{field}" in message and reason in message, message


def test_a_pose_out_of_reach_is_refused(default):
    # the cameras see it, the arm cannot grasp the handle there within its joint limits
    from kiel_drake.behaviors.spanner.checks import reach_problem

    far = SpannerPose(x=1.05, y=0.0, angle_deg=0.0)
    assert "reach" in reach_problem(far, demonstration_angles(default),
                                    np.asarray(default.station.q0))
    near = SpannerPose(x=0.3, y=0.0, angle_deg=0.0)
    with pytest.raises(ScenarioError, match="robot's base|reach|view"):
        load_spanner_scenario(None, [f"application.poses=[{{x: {near.x}, y: 0, angle_deg: 0}}]"])
    assert REFERENCE_RADIUS == pytest.approx(0.17)


def test_cli_refuses_a_bad_scenario_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("demonstration:\n  pose: {x: 0.55, y: 0.0, angle_deg: -45.0, tilt: 3}\n")
    assert main(["run", "spanner", "--scenario", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "demonstration.pose.tilt" in err and "unknown" in err
    assert main(["evaluate", "spanner", "--set", "application.timeout=-1", "--out",
                 str(tmp_path)]) == 2
    assert "application.timeout" in capsys.readouterr().err
    assert not (tmp_path / "spanner").exists()


def test_run_refuses_a_seed_that_moves_a_pose_out_of_view(tmp_path):
    from kiel_drake.behaviors.spanner.entry import jittered, run

    s = load_spanner_scenario(None, ["application.poses=[{x: 0.55, y: -0.06, angle_deg: -45}]",
                                     "application.seed_jitter=0.05"])
    seed = next(k for k in range(1, 50)
                if jittered(s.application.poses[0], s, k).y < -0.09)
    with pytest.raises(ValueError, match=f"--seed {seed} moves application.poses\\[0\\]"):
        run(tmp_path, scenario=s, seed=seed, log=lambda m: None)
    assert not any(tmp_path.iterdir())
