import numpy as np
import pytest

from kiel_drake.planning.grasp import gripper_yaw_for_axis, plan_parallel_grasp
from kiel_drake.vision.shapes import SHAPES


def test_triangle_grasped_on_hypotenuse_and_right_angle():
    grasp = plan_parallel_grasp(SHAPES["triangle_block"])
    assert grasp.width == pytest.approx(0.048, abs=1e-6)  # the altitude 80*60/100 mm
    # the closing axis is perpendicular to the hypotenuse (direction (-80, 60))
    assert abs(np.dot(grasp.axis, np.array([-0.8, 0.6]))) < 1e-9


def test_parallel_edges_and_rotation_invariance():
    rect = np.array([[-0.05, -0.02], [0.05, -0.02], [0.05, 0.02], [-0.05, 0.02]])
    grasp = plan_parallel_grasp(rect)
    assert grasp.width == pytest.approx(0.04) and np.allclose(grasp.center, 0, atol=1e-12)
    t = 0.6
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    turned = plan_parallel_grasp(rect @ R.T + [0.5, 0.1])
    assert np.allclose(turned.center, [0.5, 0.1])
    assert np.isclose(np.sin(turned.yaw - grasp.yaw - t), 0.0, atol=1e-9)


def test_yaw_convention_and_too_wide():
    assert gripper_yaw_for_axis(np.array([0.0, 1.0])) == pytest.approx(0.0)
    with pytest.raises(ValueError, match="no parallel-jaw grasp"):
        plan_parallel_grasp(np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]]))
