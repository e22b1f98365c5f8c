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
