"""The boundary loop's own check of its snake contour against the segmented frame."""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.behaviors.boundary.selfcheck import contour_agreement, segmented_boundary
from kiel_drake.benchmarks.snake import arch_scene, assembly_scene
from kiel_drake.vision.metrics import convex_hull_polygon, hausdorff
from kiel_drake.vision.snake import SnakeResult


def result(points):
    points = np.asarray(points, float)
    return SnakeResult(points=points, iterations=1, energy=np.zeros(1), converged=True,
                       found=True, message="", rule="combined", hits=np.zeros(len(points)),
                       pixel_points=points)


def test_the_segmented_border_is_the_object():
    scene = arch_scene(seed=1)
    border = segmented_boundary(scene.image, scene.truth, "combined", start=scene.initial_points)
    assert hausdorff(border, scene.truth) < 1.5


def test_a_true_contour_agrees_and_one_across_the_notch_is_refused():
    scene = arch_scene(seed=1)
    (mean, worst), reason = contour_agreement(scene.image, result(scene.truth), "combined",
                                              scene.initial_points)
    assert reason == "" and mean < 0.6 and worst < 1.5
    hull = convex_hull_polygon([scene.truth])  # bridges the arch's notch
    (mean, worst), reason = contour_agreement(scene.image, result(hull), "combined",
                                              scene.initial_points)
    assert worst > 3.0 and reason.startswith("the contour disagrees")


def test_the_length_rule_is_checked_against_the_hull_of_the_assembly():
    scene = assembly_scene(seed=2)
    (mean, worst), reason = contour_agreement(scene.image, result(scene.truth), "length",
                                              scene.initial_points)
    assert reason == "" and mean < 1.0
    shrunk = scene.truth.mean(axis=0) + 0.9 * (scene.truth - scene.truth.mean(axis=0))
    _, reason = contour_agreement(scene.image, result(shrunk), "length", scene.initial_points)
    assert reason.startswith("the contour disagrees")


def test_no_object_no_agreement():
    scene = arch_scene(seed=1)
    blank = np.full_like(scene.image, 90)
    (mean, _), reason = contour_agreement(blank, result(scene.truth), "combined",
                                          scene.initial_points)
    assert mean == pytest.approx(np.inf) and reason.startswith("no object")


def test_a_sharp_apex_is_restored_in_the_segmented_border_too():
    # The blur rounds a 37° apex at the half level in the segmented reading as in the
    # snake's: both restore it from the straight edges (vision/snake.py restore_corners), so
    # a contour with the apex agrees and one that cuts it off by 4 px is refused.
    import cv2

    from kiel_drake.benchmarks.snake import draw_polygons
    from kiel_drake.vision.snake import resample_closed

    a, b = np.radians(-18.5), np.radians(18.5)
    truth = np.array([[60.0, 100.0], [60 + 90 * np.cos(a), 100 + 90 * np.sin(a)],
                      [60 + 90 * np.cos(b), 100 + 90 * np.sin(b)]])
    image = cv2.GaussianBlur(draw_polygons([truth], shape=(200, 200)).astype(np.float32),
                             (0, 0), 0.7).astype(np.uint8)
    start = resample_closed(np.array([[20.0, 20.0], [180.0, 20.0], [180.0, 180.0],
                                      [20.0, 180.0]]), 5.0)
    border = segmented_boundary(image, truth, "combined", start=start)
    assert hausdorff(border, truth) < 1.0
    dense = resample_closed(truth, 1.0)
    (_, worst), reason = contour_agreement(image, result(dense), "combined", start)
    assert reason == "" and worst < 1.0
    cut = np.vstack([[60 + 12 * np.cos(a), 100 + 12 * np.sin(a)], truth[1], truth[2],
                     [60 + 12 * np.cos(b), 100 + 12 * np.sin(b)]])  # the apex 12 px in
    (_, worst), reason = contour_agreement(image, result(resample_closed(cut, 1.0)),
                                           "combined", start)
    assert worst > 3.0 and reason.startswith("the contour disagrees")
