"""Chapter 2 closed loop on rendered images (a 256 x 256 camera): the snake finds the
boundary, the arm runs round it, the loop is built once and reset per episode."""

import copy

import numpy as np
import pytest

from kiel_drake.behaviors.boundary import (
    BEHAVIOUR,
    BoundaryLoop,
    BoundaryObject,
    BoundaryScene,
    BoundaryTrials,
    Rectangle,
    calibrate_plane,
    load_boundary_scenario,
    run,
    run_scenes,
)
from kiel_drake.robot.scenario_edit import scaled_cameras
from tests.behaviors.test_boundary_scenario import EXAMPLE

SIZE = 256


def _small(scenario):
    scenario = copy.deepcopy(scenario)
    scenario.station = scaled_cameras(scenario.station, SIZE)
    return scenario


@pytest.fixture(scope="module")
def scenario():
    return _small(load_boundary_scenario())


@pytest.fixture(scope="module")
def calibration(scenario):
    calibration, rows = calibrate_plane(scenario, log=lambda _: None)
    assert len(rows) == 9 and max(r["residual_mm"] for r in rows) < 0.5
    return calibration


@pytest.fixture(scope="module")
def quiet(scenario):
    """The scenario without camera noise (GreyCamera's noise generator is not reset with
    the Context: see test_noise_is_reset_with_the_context)."""
    quiet = copy.deepcopy(scenario)
    quiet.camera.noise_std = 0.0
    return quiet


def _nut(x=0.6, y=0.02, yaw=0.4, rule="combined"):
    return BoundaryScene(name="nut", rule=rule,
                         selection=Rectangle(x=[x - 0.05, x + 0.05], y=[y - 0.05, y + 0.05]),
                         objects=[BoundaryObject(name="screw_nut", shape="screw_nut",
                                                 pose=[x, y, yaw])])


def test_arch_and_assembly_snakes(scenario, calibration):
    arch, assembly = run_scenes(scenario, calibration, follow=False, log=lambda _: None)
    assert arch.found and assembly.found
    # at 256 px the arch is about 60 px wide: the bounds of the 512 px camera, Hausdorff +1
    assert arch.snake_mean_px <= 1.0 and arch.snake_hausdorff_px <= 4.0
    assert assembly.snake_mean_px <= 1.5  # the length rule: the convex hull
    assert assembly.rule == "length" and len(assembly.truth) > 3 and len(assembly.placed) == 3
    assert arch.image.shape == (SIZE, SIZE) and not arch.followed
    assert set(assembly.placed) == {"assembly_half_circle_block", "assembly_screw_nut",
                                    "assembly_triangle_block"}


def test_assembly_with_salt_and_pepper(scenario, calibration):
    noisy = copy.deepcopy(scenario)
    noisy.camera.salt_pepper = 0.01
    (assembly,) = run_scenes(noisy, calibration, [noisy.scenes[1]], follow=False,
                             log=lambda _: None)
    assert assembly.found and assembly.snake_mean_px <= 1.5


def test_no_object_in_the_selection_means_no_boundary(quiet, calibration):
    empty = BoundaryScene(name="empty", selection=Rectangle(x=[0.40, 0.46], y=[0.12, 0.18]),
                          objects=[BoundaryObject(name="screw_nut", shape="screw_nut",
                                                  pose=[0.6, 0.0, 0.0])])
    loop = BoundaryLoop(quiet, calibration, empty.objects)
    result = loop.run(empty)
    assert not result.found and not result.followed
    assert "no boundary found" in result.message and result.reason
    assert np.isnan(result.path_rms_mm) and len(result.tip_path) == 0
    assert result.sim_time < 5.0  # it gave up at once instead of waiting


def test_one_loop_runs_scene_after_scene_from_a_reset_context(quiet, calibration):
    a, b = _nut(), _nut(0.55, -0.06, 1.1, rule="length")
    loop = BoundaryLoop(quiet, calibration, a.objects)
    loop.run(a, follow=False)
    in_a_row = loop.run(b, follow=False)
    later = loop.run(b, follow=False, start_time=30.0)
    alone = BoundaryLoop(quiet, calibration, b.objects).run(b, follow=False)
    for result in (in_a_row, later):
        assert np.array_equal(result.contour, alone.contour)
        assert np.array_equal(result.image, alone.image)
        assert result.snake_mean_px == alone.snake_mean_px
    assert alone.found and alone.rule == "length"


def test_noise_is_reset_with_the_context(scenario, calibration):
    scene = _nut()
    loop = BoundaryLoop(scenario, calibration, scene.objects)
    first = loop.run(scene, follow=False)
    second = loop.run(scene, follow=False)
    assert np.array_equal(first.image, second.image)


def test_a_trial_follows_the_boundary(quiet, calibration):
    """One trial of the evaluation (a random nut), all the way round and home."""
    nuts = copy.deepcopy(quiet)
    nuts.random.shapes, nuts.random.count = ["screw_nut"], [1, 1]
    nuts.follower.speed = 0.08
    row = BoundaryTrials(nuts, calibration).run_trial(7)
    assert row["success"], row["reason"]
    assert row["found"] and row["rule"] == "combined" and row["shapes"] == "screw_nut"
    # the 256 px camera sees 2.3 mm a pixel: the 512 px bounds hold here as well
    assert row["path_rms_mm"] <= 2.0 and row["path_max_mm"] <= 5.0
    assert row["largest_gap_mm"] <= 5.0  # all the way round
    assert row["moved_mm"] < 0.5  # the tool passes 10 mm above the nut
    for column in BEHAVIOUR.evaluation.scene_columns + BEHAVIOUR.evaluation.error_columns:
        assert column in row
    summary = BEHAVIOUR.evaluation.summarise([row])
    measurements, ok = BEHAVIOUR.judge_summary(summary)
    assert ok and summary["success_rate"] == 1.0


def test_the_example_scenes(calibration):
    """The scenes of examples/boundary_bracket.yaml (an L bracket, a disc and a bar given
    by its vertices): the snake finds both boundaries."""
    example = _small(load_boundary_scenario(EXAMPLE))
    bracket, pair = run_scenes(example, calibration, follow=False, log=lambda _: None)
    assert bracket.rule == "combined" and pair.rule == "length"
    assert bracket.snake_mean_px <= 1.0 and bracket.snake_hausdorff_px <= 4.0
    assert pair.found and pair.snake_mean_px <= 1.5


def test_run_entry_writes_figures_and_values(tmp_path, quiet):
    """`run` through the registry's entry on a scenario of one scene: the snake, the arm
    round the boundary and home, the figures and the values its targets judge."""
    scenario = copy.deepcopy(quiet)
    scenario.scenes = [_nut(0.62, -0.04, 0.9)]
    scenario.follower.speed = 0.08
    outcome = run(tmp_path, scenario=scenario, log=lambda _: None)
    measurements, ok = BEHAVIOUR.judge(outcome.values)
    assert ok, [m.row() for m in measurements if m.ok is False]
    assert outcome.values["scenes"] == 1 and "combined_snake_mean_px" in outcome.values
    assert "length_snake_mean_px" not in outcome.values  # no length-rule scene was run
    names = [f.name for f in outcome.figures]
    assert names == ["nut_snake_steps.png", "nut_snake_final.png", "nut_path.png"]
    assert all(f.stat().st_size > 1000 for f in outcome.figures)
    assert len(sorted((tmp_path / "nut_snake").glob("*.png"))) >= 3
    (result,) = outcome.results
    assert result.followed and len(result.tip_path) > 50
    assert set(result.final_poses) == {"nut_screw_nut"}
    assert [r["scene"] for r in outcome.tables["per scene"]] == ["nut"]
    with pytest.raises(ValueError, match="no such scene"):
        run(tmp_path, scenario=scenario, scene="nothing")


def test_the_snake_under_camera_faults(scenario, calibration):
    """Dropped frames and 3 % salt and pepper: the snake waits for good frames, works on
    one with the impulses removed and finds the nut within its bounds."""
    from kiel_drake.robot.faults_config import with_faults

    faulty = with_faults(scenario, "drop=0.3,saltpepper=0.03")
    scene = _nut()
    loop = BoundaryLoop(faulty, calibration, scene.objects)
    result = loop.run(scene, seed=5, follow=False)
    assert result.frames_skipped >= 1 and result.found
    assert result.snake_mean_px < 1.0 and result.snake_hausdorff_px < 3.0
    assert np.mean((result.image == 0) | (result.image == 255)) < 0.002
