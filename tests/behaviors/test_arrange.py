"""Chapter 1 end to end with the 512 x 512 overhead camera (4 mm gaps need the resolution)."""

import numpy as np
import pytest

from kiel_drake.behaviors import arrange
from kiel_drake.planning.relations import RelationSet
from kiel_drake.robot.station import SceneObject

SIZE = None


@pytest.fixture(scope="module")
def knowledge():
    library, images = arrange.build_models(SIZE)
    assert set(library.names) == set(arrange.MODEL_OBJECTS)
    # Calibration images of the block lying at the nine known positions and on the four
    # risers (the robot's placing is exercised by `kiel-drake run arrange`; here the images
    # are rendered).
    calibration = arrange.calibrate_from_snapshots(library, SIZE)
    assert calibration.rms_error_m < 0.001
    assert calibration.height_rms_error_m < 0.001
    demo = arrange.demonstrate(library, calibration, SIZE)
    return library, calibration, demo


@pytest.fixture(scope="module")
def on_top_demo(knowledge):
    library, calibration, _ = knowledge
    return arrange.demonstrate(library, calibration, SIZE, task="on_top")


def test_demonstration_learns_the_relation_from_images(knowledge):
    _, _, demo = knowledge
    rel = demo.relation
    assert (rel.grasped, rel.target) == ("triangle_block", "half_circle_block")
    assert rel.z == 0.0
    truth_phi = demo.truth_relative[2]
    assert abs(np.degrees(np.arctan2(np.sin(rel.phi - truth_phi), np.cos(rel.phi - truth_phi)))
               ) < 1.0
    assert demo.hull.shape[0] >= 3  # the gripper was seen closing


def test_application_restores_the_relation(knowledge):
    library, calibration, demo = knowledge
    objects = arrange.random_scene(7, demo.truth_relative)
    result = arrange.apply_relation(library, calibration, RelationSet([demo.relation]),
                                    objects, demo.truth_relative, seed=7, camera_size=SIZE)
    assert result.picked == "triangle_block"
    assert not result.distractor_picked
    assert result.position_error_mm < 4.0  # the issue allows 4 mm max (2 mm mean over 20)
    assert result.rotation_error_deg < 2.0


def test_no_known_relation_in_view_keeps_the_arm_still(knowledge):
    library, calibration, demo = knowledge
    objects = [SceneObject(name=n, outline=arrange._outline(n).tolist(), pose=list(p),
                           height=arrange.OBJECT_HEIGHT)
               for n, p in (("l_bracket", (0.5, -0.1, 0.3)), ("disc_distractor", (0.7, 0.1, 0)),
                            ("triangle_block", (0.55, 0.12, 1.0)))]
    result = arrange.apply_relation(library, calibration, RelationSet([demo.relation]),
                                    objects, demo.truth_relative, camera_size=SIZE)
    assert "no known relation in view" in result.message
    assert result.picked is None and not result.ok


def test_on_top_demonstration_learns_the_z_offset(on_top_demo):
    rel = on_top_demo.relation
    assert (rel.grasped, rel.target) == ("screw_nut", "half_circle_block")
    assert rel.z == pytest.approx(arrange.OBJECT_HEIGHT, abs=0.001)  # from the arm's joints
    assert on_top_demo.truth_z == pytest.approx(arrange.OBJECT_HEIGHT, abs=0.001)
    # the nut is hexagonal: its rotation is known modulo 60 degrees
    d = np.degrees(rel.phi - on_top_demo.truth_relative[2]) % 60.0
    assert min(d, 60.0 - d) < 1.0
    # the nut was seen lying on the half circle, not beside it
    assert [r.model for r in on_top_demo.recognitions_after if r.accepted] == [
        "half_circle_block", "screw_nut"]


def test_application_puts_the_nut_on_top(knowledge, on_top_demo):
    library, calibration, demo = knowledge
    relations = RelationSet([demo.relation, on_top_demo.relation])
    objects = arrange.random_scene(3, on_top_demo.truth_relative, task="on_top")
    result = arrange.apply_relation(library, calibration, relations, objects,
                                    on_top_demo.truth_relative, seed=3, camera_size=SIZE,
                                    task="on_top", truth_z=on_top_demo.truth_z)
    assert result.picked == "screw_nut"
    assert "restoring (screw_nut, R, half_circle_block)" in result.message
    assert result.ok
    assert result.height_error_mm < 1.0  # it lies on the half circle
    assert result.position_error_mm < 4.0
    assert result.rotation_error_deg < 2.0


def test_symmetry_order():
    assert arrange.symmetry_order(arrange._outline("screw_nut")) == 6
    assert arrange.symmetry_order(arrange._outline("calibration_block")) == 2
    assert arrange.symmetry_order(arrange._outline("triangle_block")) == 1
