import pytest

from kiel_drake.behaviors.pick_place import run_pick_place
from kiel_drake.robot.kinematics import UnreachablePoseError


def test_pick_place_closed_loop(small_table_scenario):
    result = run_pick_place((0.6, -0.1, 0.4), (0.5, 0.12, -0.6), scenario=small_table_scenario)
    assert result.lifted, "the block was not lifted by the fingers"
    assert result.position_error_mm < 2.0
    assert result.rotation_error_deg < 1.0
    assert result.final_image is not None and result.final_image.shape == (128, 128)


def test_unreachable_place_rejected_before_simulating(small_table_scenario):
    with pytest.raises(UnreachablePoseError, match="place"):
        run_pick_place((0.6, 0.0, 0.0), (1.8, 0.0, 0.0), scenario=small_table_scenario)
