"""The length rule reaches the convex hull where a corner or an arc held points off it:
floating points are pruned or wrapped onto the objects (vision/snake.py, result step)."""

import cv2
import numpy as np
import pytest

from kiel_drake.benchmarks.snake import arch_scene, draw_polygons
from kiel_drake.vision.metrics import convex_hull_polygon, hausdorff, mean_distance
from kiel_drake.vision.snake import SnakeStepper, dedupe_closed, initial_points_around, snake


def _disc(centre, radius, n=64):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)]


def _half_disc_and_hexagon():
    half = _disc((300.2, 230.4), 45.0)
    half = half[half[:, 1] <= 230.4 + 1e-9]
    polygons = [half, _disc((200.3, 280.7), 22.0, 6)]
    image = draw_polygons(polygons, seed=0)
    points = np.vstack(polygons)
    start = initial_points_around((*points.min(0), *points.max(0)), 40.0, 5.0,
                                  shape=image.shape)
    return image, start, convex_hull_polygon(polygons)


def _rotated_arch():
    scene = arch_scene(angle_deg=17.0, seed=0)
    return scene.image, scene.initial_points, convex_hull_polygon([scene.truth])


@pytest.mark.parametrize("make", [_half_disc_and_hexagon, _rotated_arch],
                         ids=["half disc and hexagon", "arch rotated 17 deg"])
def test_length_rule_reaches_the_hull(make):
    image, start, hull = make()
    result = snake(image, start, rule="length")
    assert result.found and result.converged
    # before the wrapping: Hausdorff 4.1 px and 11.3 px (points held off the hull)
    assert mean_distance(result.points, hull) <= 0.3
    assert hausdorff(result.points, hull) <= 3.0


def test_floating_points_are_replaced_by_points_next_to_the_objects():
    image, start, hull = _rotated_arch()
    stepper = SnakeStepper(image, start, rule="length")
    while not stepper.done:
        stepper.step(50)
    raw = dedupe_closed(stepper.points.astype(float))
    final = stepper.result(refine=False).points
    # the raw snake has a point far out on the background; the result has none
    free = (np.abs(image.astype(int) - 170) < 20).astype(np.uint8)  # background pixels
    distance = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    def clearance(points):
        ij = np.rint(points).astype(int)
        return distance[ij[:, 1], ij[:, 0]]

    assert clearance(raw).max() > 8.0
    assert clearance(final).max() <= 3.0
    assert len(final) > len(raw) - 1
