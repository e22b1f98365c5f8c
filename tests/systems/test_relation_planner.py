"""RelationPlanner with the recogniser's per-model acceptance (drawn images, no rendering)."""

from __future__ import annotations

import numpy as np
import pytest
from drawn_parts import PENTAGON, RECTANGLE, draw_parts, place

from kiel_drake.planning.relations import Relation, RelationSet
from kiel_drake.systems.arrange import RelationPlanner
from kiel_drake.vision.image_recognition import model_from_image, recognise_image
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.recognition import DEFAULT_THRESHOLD, ModelLibrary

SIZE = (360, 480)
# image px → table m: 0.4 mm a pixel, v down is y down the table (a mirror, as a camera has)
CALIBRATION = PlaneCalibration(H=np.array([[4e-4, 0, 0], [0, -4e-4, 0], [0, 0, 1.0]]),
                               rms_error_m=0.0, max_error_m=0.0, n_points=9)


@pytest.fixture(scope="module")
def library() -> ModelLibrary:
    pentagon = model_from_image("pentagon", draw_parts([place(PENTAGON, (240, 180), 0.3, 1.2)],
                                                       size=SIZE))
    plate = model_from_image("plate", draw_parts([place(RECTANGLE, (240, 180), 0.0, 0.9)],
                                                 size=SIZE, seed=1))
    return ModelLibrary([pentagon, plate])


def scene(pentagon_scale: float = 1.2, mirrored: bool = False, seed: int = 2) -> np.ndarray:
    return draw_parts([place(PENTAGON, (140, 130), 1.0, pentagon_scale, mirrored=mirrored),
                       place(RECTANGLE, (340, 240), 0.6, 0.9)], size=SIZE, seed=seed)


def planner(library, **kwargs) -> RelationPlanner:
    relation = Relation("pentagon", "plate", phi=0.4, z=0.0, v=np.array([0.2, 0.1]))
    return RelationPlanner(library, RelationSet([relation]), CALIBRATION, **kwargs)


def test_pair_of_recognised_parts_is_matched(library):
    recs = recognise_image(scene(), library)
    assert sorted(r.model for r in recs) == ["pentagon", "plate"]
    answer = planner(library).plan(recs)
    assert answer.ok, answer.message
    assert answer.message.startswith("restoring (pentagon, R, plate)")
    assert answer.distance <= library.threshold("pentagon")


def test_the_planner_applies_each_model_s_own_acceptance(library):
    """A pentagon 50 % larger is about 0.19 from the model (the area term of eq. 6): within
    the old single threshold of 0.33, beyond the pentagon's own acceptance (its distance to
    its mirror image less its spread, about 0.13)."""
    recs = recognise_image(scene(pentagon_scale=1.8), library, acceptance=DEFAULT_THRESHOLD)
    big = next(r for r in recs if r.candidate == "pentagon")
    tau = library.threshold("pentagon")
    assert big.accepted and tau < big.distance < DEFAULT_THRESHOLD
    refused = planner(library).plan(recs)
    assert not refused.ok and refused.message == "no known relation in view"
    single = planner(library, threshold=DEFAULT_THRESHOLD).plan(recs)
    assert single.ok and single.distance == pytest.approx(big.distance, abs=1e-9)


def test_a_mirrored_part_is_not_restored(library):
    recs = recognise_image(scene(mirrored=True), library)
    mirrored = next(r for r in recs if r.candidate == "pentagon")
    assert not mirrored.accepted and "mirror image" in mirrored.refusal
    answer = planner(library).plan(recs)
    assert not answer.ok and answer.message == "no known relation in view"


def test_table_poses_carry_the_model_size_and_the_seen_centre(library):
    """Eq. 7 normalises a relation by the parts' area and contour length: a table pose
    carries the model's (the same on every image), its centre is the part's own."""
    from kiel_drake.systems.arrange import table_poses

    sizes = set()
    for k, (centre, turn) in enumerate([((140, 130), 0.0), ((300, 210), 0.7), ((250, 150), 2.1)]):
        image = draw_parts([place(RECTANGLE, centre, turn, 0.9)], size=SIZE, seed=10 + k)
        recs = recognise_image(image, library)
        (pose,) = [p for p in table_poses(recs, library, CALIBRATION) if p is not None]
        sizes.add((pose.area, pose.length))
        expected = CALIBRATION.image_to_table(np.array([centre], float))[0]
        assert np.linalg.norm(pose.center - expected) < 0.5 * 4e-4  # half a pixel
        measured = recs[0].object
        assert abs(measured.area * 16e-8 - pose.area) < 0.03 * pose.area
    assert len(sizes) == 1
    ((area, length),) = sizes
    plate = library["plate"]
    assert area == pytest.approx(plate.area * 16e-8, rel=2e-3)  # 0.4 mm a pixel
    assert length == pytest.approx(plate.length * 4e-4, rel=2e-3)


def test_the_plates_are_laid_along_a_side_of_the_part(library):
    """The grasp comes from the model's polygon, whose sides are lines fitted to the
    boundary: a plate laid along one short hull edge of the sampled boundary may be a
    fraction of a degree off the side it closes on, and closing the jaws turns the part by
    that much."""
    sides = np.diff(np.vstack([PENTAGON, PENTAGON[:1]]), axis=0)
    angles = np.arctan2(sides[:, 1], sides[:, 0]) + 1.0  # the part is turned by 1 rad
    offs = []
    for seed in range(2, 8):  # other image noise
        answer = planner(library).plan(recognise_image(scene(seed=seed), library))
        assert answer.ok, answer.message
        yaw = answer.pick[2]
        off = np.abs((yaw - angles + np.pi / 4) % (np.pi / 2) - np.pi / 4)  # plate or jaw
        offs.append(np.degrees(off.min()))
    # on the boundary's hull edges: 0.08-0.13 deg off, 0.10 on average
    assert max(offs) < 0.1 and np.mean(offs) < 0.07
