"""Contour metrics: distances of points and polygons to a true boundary."""

import numpy as np
import pytest

from kiel_drake.vision.metrics import (
    convex_hull_polygon,
    hausdorff,
    mean_distance,
    point_polyline_distance,
)

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])


def test_point_distances_to_a_square():
    d = point_polyline_distance(np.array([[5.0, 5.0], [5.0, -2.0], [12.0, 12.0]]), SQUARE)
    assert np.allclose(d, [5.0, 2.0, np.hypot(2, 2)])
    assert mean_distance(SQUARE, SQUARE) == pytest.approx(0.0)


def test_hausdorff_of_a_shifted_square():
    assert hausdorff(SQUARE + [1.0, 0.0], SQUARE) == pytest.approx(1.0, abs=1e-6)
    assert hausdorff(SQUARE, SQUARE) == pytest.approx(0.0, abs=1e-9)


def test_convex_hull_of_two_squares():
    hull = convex_hull_polygon([SQUARE, SQUARE + [20.0, 0.0]])
    assert len(hull) == 4
    assert np.isclose(hull[:, 0].max(), 30.0) and np.isclose(hull[:, 0].min(), 0.0)


@pytest.mark.parametrize("bad", [np.zeros((3,)), np.array([[np.nan, 0.0], [1.0, 1.0]])])
def test_bad_points_are_refused(bad):
    with pytest.raises(ValueError):
        point_polyline_distance(bad, SQUARE)
    with pytest.raises(ValueError):
        convex_hull_polygon([])
