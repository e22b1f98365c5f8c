"""Chapter 2 on rendered images: the snake finds the boundary, the arm runs round it."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from kiel_drake.behaviors import boundary
from kiel_drake.behaviors.arrange import build_models, calibrate_from_snapshots
from kiel_drake.robot.station import load_scenario
from kiel_drake.systems.boundary import BoundaryFollower


@pytest.fixture(scope="module")
def calibration():
    library, _ = build_models(names=["calibration_block"])
    return calibrate_from_snapshots(library, height_model=False)


def test_arch_snake_and_boundary_following(calibration):
    result = boundary.run_episode(boundary.scene("arch"), calibration, follow=True)
    assert result.found
    assert result.snake_mean_px <= 1.0 and result.snake_hausdorff_px <= 3.0
    assert result.path_rms_mm <= 2.0 and result.path_max_mm <= 5.0
    assert result.coverage_mm <= 5.0  # all the way round: no part of the boundary missed


@pytest.mark.parametrize("salt_pepper", [0.0, 0.01])
def test_assembly_length_rule_gives_the_outer_contour(calibration, salt_pepper):
    result = boundary.run_episode(boundary.scene("assembly"), calibration, follow=False,
                                  salt_pepper=salt_pepper)
    assert result.found and result.snake_mean_px <= 1.5


def test_no_object_in_the_selection_means_no_boundary(calibration):
    spec = boundary.scene("arch")
    spec.region = (0.40, 0.46, 0.12, 0.18)  # an empty corner of the table
    result = boundary.run_episode(spec, calibration, follow=True)
    assert not result.found
    assert "no boundary found" in result.message
    assert np.isnan(result.path_rms_mm)
    assert result.sim_time < 5.0  # it gave up at once instead of waiting


def test_follower_alone_plans_a_closed_path(calibration):
    q0 = np.asarray(load_scenario().q0)
    follower = BoundaryFollower(calibration, q0, plane_z=0.015)
    square = calibration.table_to_image(np.array([[0.55, -0.05], [0.65, -0.05], [0.65, 0.05],
                                                  [0.55, 0.05]]))
    plan, path = follower.plan(square)
    assert np.allclose(path.min(axis=0), [0.55, -0.05], atol=1e-6)
    assert np.allclose(path.max(axis=0), [0.65, 0.05], atol=1e-6)
    assert plan.duration > 0.4 / 0.04  # 400 mm at 40 mm/s at least
    context = follower.CreateDefaultContext()
    follower.GetInputPort("contour").FixValue(context, AbstractValue.Make(square))
    follower.GetInputPort("converged").FixValue(context, [0.0])
    assert np.allclose(follower.GetOutputPort("rx90.position").Eval(context), q0)
    with pytest.raises(ValueError, match="at least 3"):
        follower.plan(np.zeros((2, 2)))
