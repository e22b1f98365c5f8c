"""Simple-polygon, overlap and gap predicates on flat-object outlines."""

import numpy as np
import pytest

from kiel_drake.planning.polygons import (
    is_simple_polygon,
    points_in_polygon,
    polygon_gap,
    polygons_overlap,
    segments_cross,
    simple_polygon_problem,
)
from kiel_drake.vision.shapes import SHAPES

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_library_shapes_are_simple(name):
    assert is_simple_polygon(SHAPES[name])


@pytest.mark.parametrize("outline, reason", [
    ([[0, 0], [1, 1], [1, 0], [0, 1]], "edges 0 and 2 cross"),  # bow tie
    ([[0, 0], [2, 0], [1, 0], [1, 1]], "edges 0 and 1"),  # folds back on itself
    ([[0, 0], [1, 0], [1, 0], [0, 1]], "repeated vertex"),
    ([[0, 0], [1, 0], [2, 0]], "cross or touch"),  # no area: the edges fold back
    ([[0, 0], [1, 0]], "at least 3"),
    ([[0, 0], [1, np.nan], [0, 1]], "non-finite"),
    ([[0, 0], [4, 0], [4, 4], [2, 0], [0, 4]], "cross or touch"),  # vertex on an edge
])
def test_not_simple_says_why(outline, reason):
    problem = simple_polygon_problem(outline)
    assert problem is not None and reason in problem
    assert not is_simple_polygon(outline)


def test_collinear_neighbours_are_still_simple():
    assert is_simple_polygon([[0, 0], [1, 0], [2, 0], [1, 0.5]])


def test_segments_cross_broadcasts_and_counts_touching():
    a0, a1 = np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 1.0], [1.0, 0.0]])
    b0, b1 = np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([[1.0, 0.0], [2.0, 0.0]])
    assert segments_cross(a0, a1, b0, b1).tolist() == [True, True]
    assert not segments_cross(np.array([0.0, 0.0]), np.array([1.0, 0.0]),
                              np.array([0.0, 1.0]), np.array([1.0, 1.0]))


def test_points_in_polygon():
    inside = points_in_polygon([[0.5, 0.5], [2.0, 0.5], [0.5, -0.1]], SQUARE)
    assert inside.tolist() == [True, False, False]


def test_gap_and_overlap():
    assert polygon_gap(SQUARE, SQUARE + [1.5, 0.0]) == pytest.approx(0.5)
    assert polygon_gap(SQUARE, SQUARE + [2.0, 2.0]) == pytest.approx(np.sqrt(2.0))
    assert polygon_gap(SQUARE, SQUARE + [1.0, 0.0]) == 0.0  # touching
    assert polygons_overlap(SQUARE, 0.2 * SQUARE + 0.4)  # one inside the other
    assert polygons_overlap(0.2 * SQUARE + 0.4, SQUARE)
    assert not polygons_overlap(SQUARE, SQUARE + [1.01, 0.0])
    with pytest.raises(ValueError, match="at least 3"):
        polygon_gap(SQUARE[:2], SQUARE)
