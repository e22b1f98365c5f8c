"""Chapter 1 end to end with the 512 x 512 overhead camera (4 mm gaps need the resolution).

The calibration images are rendered with the block put at its poses by hand
(``calibration.by_robot=false``); the robot's placing is exercised by ``kiel-drake run
arrange``. One loop is built and reset for every trial.
"""

import shutil

import numpy as np
import pytest

from kiel_drake.behaviors import arrange
from kiel_drake.planning.geometry import symmetry_order


@pytest.fixture(scope="module")
def scenario():
    return arrange.load_arrange_scenario(None, ["calibration.by_robot=false"])


@pytest.fixture(scope="module")
def prepared(scenario, tmp_path_factory, arrange_models_folder):
    # the models and the calibration of this scenario, learned once for the run
    # (tests/conftest.py, which checks them), loaded here from a copy of their folder
    folder = shutil.copytree(arrange_models_folder,
                             tmp_path_factory.mktemp("arrange") / "knowledge")
    said = []
    result = arrange.prepare(scenario, folder, log=said.append)
    assert said[0] == f"models and calibration loaded from {folder}"
    k = result.knowledge
    assert set(k.library.names) == {o.name for o in scenario.models} | {arrange.BLOCK}
    assert k.calibration.rms_error_m < 0.001
    assert k.calibration.height_rms_error_m < 0.001
    # the learned relations saved beside them
    assert (folder / "relations.json").is_file()
    return result


@pytest.fixture(scope="module")
def loop(scenario, prepared):
    return arrange.ArrangeLoop(scenario, prepared.knowledge)


def test_demonstration_learns_the_relation_from_images(prepared):
    demo = prepared.demonstrations["beside"]
    rel = demo.relation
    assert (rel.grasped, rel.target) == ("triangle_block", "half_circle_block")
    assert rel.z == 0.0
    truth_phi = demo.truth_relative[2]
    assert abs(np.degrees(np.arctan2(np.sin(rel.phi - truth_phi), np.cos(rel.phi - truth_phi)))
               ) < 1.0
    assert demo.hull.shape[0] >= 3  # the gripper was seen closing


def test_on_top_demonstration_learns_the_z_offset(scenario, prepared):
    demo = prepared.demonstrations["on_top"]
    rel = demo.relation
    height = scenario.calibration.height
    assert (rel.grasped, rel.target) == ("screw_nut", "half_circle_block")
    assert rel.z == pytest.approx(height, abs=0.001)  # from the arm's joints
    assert demo.truth_z == pytest.approx(height, abs=0.001)
    # the nut is hexagonal: its rotation is known modulo 60 degrees
    d = np.degrees(rel.phi - demo.truth_relative[2]) % 60.0
    assert min(d, 60.0 - d) < 1.0
    # the nut was seen lying on the half circle, not beside it
    assert [r.model for r in demo.recognitions_after if r.accepted] == [
        "half_circle_block", "screw_nut"]


def test_application_restores_the_relation_and_a_reset_loop_repeats_it(scenario, loop):
    beside = scenario.relation("beside")
    placed = arrange.random_scene(scenario, beside, 7)
    result = loop.run(placed, beside, seed=7)
    assert result.picked == "triangle_block"
    assert not result.distractor_picked
    assert result.position_error_mm < 4.0  # the issue allows 4 mm max (2 mm mean over 20)
    assert result.rotation_error_deg < 2.0
    assert result.grasp_ok and result.phase == "done"
    assert set(result.final_poses) == {n for n, _ in placed}
    moved = np.hypot(*(np.subtract(result.final_poses["triangle_block"][:2],
                                   dict(placed)["triangle_block"][:2])))
    assert moved > 0.02  # the grasped object was carried
    # a second trial in the same (reset) loop gives the same result
    again = loop.run(placed, beside, seed=7)
    assert again.position_error_mm == pytest.approx(result.position_error_mm, abs=1e-6)
    assert again.final_poses == pytest.approx(result.final_poses)


def test_application_puts_the_nut_on_top(scenario, loop):
    on_top = scenario.relation("on_top")
    result = loop.run(arrange.random_scene(scenario, on_top, 3), on_top, seed=3)
    assert result.picked == "screw_nut"
    assert "restoring (screw_nut, R, half_circle_block)" in result.message
    assert result.ok, result.reason
    assert result.height_error_mm < 1.0  # it lies on the half circle
    # its bottom lies on the half circle's top face
    assert result.final_heights["screw_nut"] == pytest.approx(scenario.calibration.height,
                                                              abs=0.001)
    assert result.position_error_mm < 4.0
    assert result.rotation_error_deg < 2.0


def test_no_known_relation_in_view_keeps_the_arm_still(scenario, loop):
    placed = [("l_bracket", (0.5, -0.1, 0.3)), ("disc_distractor", (0.7, 0.1, 0.0)),
              ("triangle_block", (0.55, 0.12, 1.0))]
    result = loop.run(placed, scenario.relation("beside"))
    assert "no known relation in view" in result.message
    assert result.picked is None and not result.ok and not result.declared_success
    assert result.final_poses["triangle_block"][:2] == pytest.approx((0.55, 0.12), abs=1e-3)


def test_a_faulty_camera_renders_only_while_frames_are_read(scenario, prepared):
    """The loop keeps the render engine only while a frame may be read; a faulty camera
    also reads the frame after each one the monitor looked at (a frame asked for without
    the engine raises). The look of a scene without a known relation, under faults."""
    from kiel_drake.robot.faults_config import with_faults

    faulty = with_faults(scenario, "drop=0.05,saltpepper=0.03")
    loop = arrange.ArrangeLoop(faulty, prepared.knowledge)
    placed = [("l_bracket", (0.5, -0.1, 0.3)), ("disc_distractor", (0.7, 0.1, 0.0))]
    result = loop.run(placed, faulty.relation("beside"), seed=2)
    assert "no known relation in view" in result.message and result.picked is None
    assert result.after.shape == result.before.shape and result.after.std() > 0


def test_symmetry_orders_of_the_objects(scenario):
    assert symmetry_order(scenario.object("screw_nut").outline_m()) == 6
    assert symmetry_order(np.asarray(scenario.calibration.outline)) == 2
    assert symmetry_order(scenario.object("triangle_block").outline_m()) == 1
