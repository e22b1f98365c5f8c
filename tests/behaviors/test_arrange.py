"""Chapter 1 end to end with the 512 x 512 overhead camera (4 mm gaps need the resolution)."""

import numpy as np
import pytest

from kiel_drake.behaviors import arrange
from kiel_drake.planning.relations import RelationSet
from kiel_drake.robot.station import SceneObject
from kiel_drake.vision.plane import fit_plane_calibration

SIZE = None


@pytest.fixture(scope="module")
def knowledge():
    library, images = arrange.build_models(SIZE)
    assert set(library.names) == set(arrange.MODEL_OBJECTS)
    # Calibration images of the block lying at the nine known positions (the robot's
    # placing is exercised by `kiel-drake run arrange`; here the images are rendered).
    points = []
    for pose in arrange.calibration_positions():
        image = arrange._snapshot(arrange._scenario(SIZE, [SceneObject(
            name="calibration_block", outline=arrange.CALIBRATION_BLOCK, pose=list(pose),
            height=arrange.OBJECT_HEIGHT)]))
        found = [r for r in arrange.recognise_image(image, library)
                 if r.model == "calibration_block"]
        assert len(found) == 1
        points.append(found[0].centroid)
    table = np.array([p[:2] for p in arrange.calibration_positions()])
    calibration = fit_plane_calibration(np.array(points), table)
    assert calibration.rms_error_m < 0.001
    demo = arrange.demonstrate(library, calibration, SIZE)
    return library, calibration, demo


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
