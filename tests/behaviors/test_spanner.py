"""Behaviour 3 (screw spanner, §3.6): calibration, learning, applications, trials, the CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kiel_drake.behaviors.registry import get
from kiel_drake.behaviors.spanner import (
    SpannerKnowledge,
    SpannerTrials,
    circle_deviation,
    learn_knowledge,
    load_spanner_scenario,
    nodes_of,
)
from kiel_drake.behaviors.spanner.entry import run
from kiel_drake.behaviors.spanner.figures import trajectory_figure

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "spanner_moved.yaml"
#: A quicker grasp of the handle keeps the closed-loop tests short.
FAST = ["application.grasp_durations=[1.0, 0.5, 0.3, 0.2]", "application.handover_time=2.2"]


@pytest.fixture(scope="module")
def learning():
    """Calibration on a small grid, the demonstration and the learned structure."""
    scenario = load_spanner_scenario(None, ["calibration.grid=[3, 3, 2]", *FAST])
    return scenario, learn_knowledge(scenario)


def test_calibration_from_the_tracked_reference_point(learning):
    _, done = learning
    c = done.calibration
    assert c.used.sum() >= 6 and c.found.all()
    assert c.calibration.reprojection_rms < 0.5
    assert np.median(c.validation_error) < 1e-3
    # the tracked reference point lies where the ideal camera projects it
    err = np.linalg.norm(c.image_points - c.true_image_points, axis=2)
    assert np.median(err) < 0.3
    # once a preliminary DLT predicted the point, the moves between the stops were not
    # rendered, and the stops reached over them were found where the point is
    assert 0 < c.rendered_pairs < c.course_pairs
    assert err.max() < 1.0


def test_learned_trajectory_is_the_quarter_circle(learning, tmp_path):
    _, done = learning
    demo, learned = done.demonstration, done.learned
    assert learned.used.all() and len(learned.smoothed) == 31
    assert np.median(np.linalg.norm(demo.points3d - demo.truth3d, axis=1)) < 1e-3
    assert circle_deviation(nodes_of(learned.smoothed), demo.pose).max() < 1e-3
    # smoothing does not shrink the circle: the mean radius stays within 0.2 mm
    radius = np.hypot(*(nodes_of(learned.smoothed)[:, :2] - [demo.pose.x, demo.pose.y]).T)
    assert abs(radius.mean() - 0.17) < 2e-4
    knowledge = done.knowledge
    knowledge.save(tmp_path)
    back = SpannerKnowledge.load(tmp_path)
    assert back.demonstration_pose == demo.pose
    assert back.structure.vectors == pytest.approx(knowledge.structure.vectors)
    assert back.calibration.P1 == pytest.approx(knowledge.calibration.P1)
    (tmp_path / "demonstration_pose.json").unlink()
    with pytest.raises(ValueError, match="no demonstration_pose.json"):
        SpannerKnowledge.load(tmp_path)
    assert trajectory_figure(demo, learned).axes


def test_trials_are_pure_functions_of_the_seed(learning):
    """Two trials in a row in one runner give what each gives alone."""
    scenario, done = learning
    runner = SpannerTrials(scenario, done.knowledge, max_nodes=2)
    first, second = runner.run_trial(3), runner.run_trial(4)
    alone = SpannerTrials(scenario, done.knowledge, max_nodes=2).run_trial(4)
    for row in (first, second, alone):
        row.pop("wall_s")
        assert row["skipped"] == 0
        # one step of 3 degrees through the friction grasp, the path on the circle
        assert row["screw_deg"] == pytest.approx(3.0, abs=1.0)
        assert row["path_dev_max_mm"] < 2.0
    assert second == alone
    assert (first["x"], first["y"]) != (second["x"], second["y"])


def test_a_trial_under_camera_faults(learning):
    """Dropped frames and salt and pepper in both cameras: refused frames are skipped, the
    two nodes are executed as without faults (one 3 degree step) and the loop says so."""
    from kiel_drake.robot.faults_config import with_faults

    scenario, done = learning
    faulty = with_faults(scenario, "drop=0.2,saltpepper=0.03")
    row = SpannerTrials(faulty, done.knowledge, max_nodes=2).run_trial(3)
    assert row["frames_skipped"] > 0 and row["skipped"] == 0
    assert row["declared_success"], row["declared_reason"]
    assert row["screw_deg"] == pytest.approx(3.0, abs=1.0) and row["path_dev_max_mm"] < 2.0


def test_run_the_moved_example_with_saved_knowledge(learning, tmp_path):
    scenario, done = learning
    done.knowledge.save(tmp_path / "knowledge")
    example = load_spanner_scenario(EXAMPLE, FAST)
    outcome = get("spanner").run(tmp_path / "out", scenario=example, seed=0,
                                 knowledge=str(tmp_path / "knowledge"), max_nodes=2,
                                 log=lambda m: None)
    rows = outcome.tables["applications"]
    assert [(r["x"], r["y"]) for r in rows] == [(p.x, p.y) for p in example.application.poses]
    assert outcome.values["applications_done"] == 1.0
    assert all(abs(r["screw_deg"] - 3.0) < 1.0 for r in rows)
    assert outcome.values["path_deviation_max_mm"] < 2.0
    measurements, _ = get("spanner").judge(outcome.values)
    assert {m.metric.key for m in measurements} >= {"path_deviation_max_mm", "screw_turn_deg"}
    # the screw's post stayed where the scenario put it (a locked free body)
    for result, pose in zip(outcome.results, example.application.poses, strict=True):
        assert result.spanner_final == pytest.approx((pose.x, pose.y, pose.angle), abs=1e-6)


def test_run_refuses_missing_knowledge(tmp_path):
    scenario = load_spanner_scenario()
    with pytest.raises(ValueError, match="no stereo_calibration.kd"):
        run(tmp_path, scenario=scenario, knowledge=str(tmp_path), log=lambda m: None)
    assert math.isfinite(scenario.application.step)
