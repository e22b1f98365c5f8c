"""Planar geometry of poses and outlines."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kiel_drake.planning.geometry import (
    angle_error_modulo,
    compose,
    outline_radius,
    placed_outline,
    relative_pose,
    rotate,
    symmetry_order,
    wrap_angle,
)
from kiel_drake.vision.shapes import SHAPES

finite = st.floats(-2.0, 2.0, allow_nan=False)
angles = st.floats(-10.0, 10.0, allow_nan=False)


@given(finite, finite, angles, finite, finite, angles)
def test_relative_pose_inverts_compose(x, y, a, rx, ry, ra):
    frame = (x, y, a)
    pose = compose(frame, (rx, ry, ra))
    back = relative_pose(frame, pose)
    assert np.allclose(back[:2], (rx, ry), atol=1e-9)
    assert abs(wrap_angle(back[2] - ra)) < 1e-9


def test_rotate_quarter_turn_and_columns():
    assert np.allclose(rotate(np.pi / 2, [1.0, 0.0]), [0.0, 1.0])
    cols = rotate(np.pi, np.array([[1.0, 0.0], [0.0, 2.0]]))
    assert np.allclose(cols, [[-1.0, 0.0], [0.0, -2.0]])


def test_wrap_angle_range():
    for a in (-7.0, -np.pi, 0.0, np.pi, 9.0):
        w = wrap_angle(a)
        assert -np.pi <= w < np.pi and np.isclose(np.sin(w), np.sin(a))


def test_placed_outline_and_radius():
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    placed = placed_outline(square, (2.0, 3.0, np.pi / 4))
    assert np.allclose(placed.mean(axis=0), (2.0, 3.0))
    assert np.isclose(outline_radius(square), np.sqrt(2))
    with pytest.raises(ValueError, match="pose"):
        placed_outline(square, (0.0, np.nan, 0.0))
    with pytest.raises(ValueError, match="outline"):
        placed_outline(np.zeros(3), (0.0, 0.0, 0.0))


def test_symmetry_orders():
    nut = np.asarray(SHAPES["screw_nut"], float)
    nut = nut - nut.mean(axis=0)
    assert symmetry_order(nut) == 6
    assert symmetry_order(np.asarray(SHAPES["triangle_block"], float)) == 1
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    assert symmetry_order(square) == 4
    with pytest.raises(ValueError):
        symmetry_order(np.zeros((2, 2)))


def test_angle_error_modulo_symmetry():
    assert np.isclose(angle_error_modulo(np.radians(61), 0.0, 6), np.radians(1))
    assert np.isclose(angle_error_modulo(np.radians(179), np.radians(-179), 1), np.radians(2))
    with pytest.raises(ValueError):
        angle_error_modulo(0.0, 0.0, 0)
