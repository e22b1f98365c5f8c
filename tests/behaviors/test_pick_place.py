"""Pick and place: the closed loop, reuse of one built loop, bad poses refused up front."""

import numpy as np
import pytest

from kiel_drake.behaviors.pick_place import (
    PickPlaceLoop,
    load_pick_place_scenario,
    parse_pose,
    random_poses,
)
from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.scenario_edit import scaled_cameras


@pytest.fixture(scope="module")
def loop():
    scenario = load_pick_place_scenario()
    scenario.station = scaled_cameras(scenario.station, 64)
    return PickPlaceLoop(scenario)


def test_pick_place_closed_loop_and_reuse(loop):
    first = loop.run((0.6, -0.1, 0.4), (0.5, 0.12, -0.6))
    assert first.lifted, "the block was not lifted by the fingers"
    assert first.position_error_mm < 2.0 and first.rotation_error_deg < 1.0
    assert first.final_image is not None and first.final_image.shape == (64, 64)
    assert np.hypot(first.final[0] - 0.5, first.final[1] - 0.12) < 0.002  # ground truth pose
    loop.run(seed=3)  # another episode in between
    again = loop.run((0.6, -0.1, 0.4), (0.5, 0.12, -0.6))
    assert again.final == first.final  # a reset Context gives the same episode
    assert np.array_equal(again.final_image, first.final_image)


def test_unreachable_place_rejected_before_simulating(loop):
    with pytest.raises(UnreachablePoseError, match="place"):
        loop.run((0.6, 0.0, 0.0), (1.8, 0.0, 0.0))


def test_random_poses_follow_the_scenario():
    scenario = load_pick_place_scenario(overrides=["poses.x=[0.5, 0.55]",
                                                   "poses.min_distance=0.01"])
    for seed in range(20):
        pick, place = random_poses(scenario, seed)
        assert 0.5 <= pick[0] <= 0.55 and 0.5 <= place[0] <= 0.55
    assert random_poses(scenario, 4) == random_poses(scenario, 4)


@pytest.mark.parametrize("text, message", [("0.6,0", "x,y,yaw"), ("a,b,c", "x,y,yaw"),
                                           ("nan,0,0", "finite")])
def test_bad_poses(text, message):
    with pytest.raises(ValueError, match=message):
        parse_pose(text)


@pytest.mark.parametrize("override, message", [
    ("block.height=0.5", "block.height"), ("poses.x=[0.8, 0.4]", "poses.x"),
    ("block.outline=[[0, 0], [1, 1]]", "block.outline")])
def test_bad_scenarios(override, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        load_pick_place_scenario(overrides=[override])
