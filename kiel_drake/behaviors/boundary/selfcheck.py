"""The boundary loop's own check of its snake (issue 18): does the contour agree with the
object segmented in the frame it was found in?

The snake of §2.3–2.4 can converge on a wrong contour (held off a corner, cut through a
notch, stuck on noise). Before the follower (§2.5) moves the arm, the loop compares the
contour with an independent reading of the same frame: the object pixels, those whose grey
level differs from the background (the median under the contour points, which rest on the
background) by at least half the object's contrast, found on the frame upsampled 4× by
bilinear interpolation (``cv2.resize``), so that the segmented border lies at the half
level between background and object like the snake's sub-pixel refinement. Their outer
border (``cv2.findContours``: the largest region for the combined and area rules) or their
convex hull (``cv2.convexHull``, the length rule's boundary of an assembly) is the
reference, its corners restored from its straight edges like the snake's
(:func:`~kiel_drake.vision.snake.restore_corners`: the blur rounds a sharp corner at the half
level, in this reading as in the snake's); the contour's mean and Hausdorff distances to it
(:mod:`kiel_drake.vision.metrics`) must lie within the rule's bounds
(:data:`~.measure.SNAKE_MEAN_PX`, :data:`~.measure.SNAKE_HAUSDORFF_PX`). Only the camera
frame is read, never ground truth. Hand-written (a few OpenCV calls).
"""

from __future__ import annotations

import cv2
import numpy as np

from kiel_drake.behaviors.boundary.measure import SNAKE_HAUSDORFF_PX, SNAKE_MEAN_PX
from kiel_drake.vision.metrics import hausdorff, mean_distance
from kiel_drake.vision.snake import SnakeResult, restore_corners

__all__ = ["segmented_boundary", "contour_agreement", "UPSAMPLE"]

#: Upsampling of the frame for the segmented border (px per pixel).
UPSAMPLE = 4
_MARGIN = 6  # px round the contour's bounding box


def segmented_boundary(image: np.ndarray, contour: np.ndarray, rule: str, *,
                       start: np.ndarray | None = None,
                       threshold: float = 20.0) -> np.ndarray | None:
    """The object's border (K, 2) in px segmented in ``image`` inside the snake's start
    polygon ``start`` (the user's selection; default: ``contour`` grown by a few pixels)
    (see the module docstring); None when no object is there."""
    contour = np.asarray(contour, float).reshape(-1, 2)
    region = contour if start is None else np.asarray(start, float).reshape(-1, 2)
    h, w = image.shape
    # the background: the median under the start points (the snake's own estimate)
    ij = np.clip(np.rint(region).astype(int), 0, [w - 1, h - 1])
    background = float(np.median(image[ij[:, 1], ij[:, 0]]))
    u0, v0 = np.maximum(np.floor(region.min(axis=0)).astype(int) - _MARGIN, 0)
    u1, v1 = np.minimum(np.ceil(region.max(axis=0)).astype(int) + _MARGIN, [w - 1, h - 1])
    crop = image[v0:v1 + 1, u0:u1 + 1].astype(np.float32)
    inside = np.zeros(crop.shape, np.uint8)
    cv2.fillPoly(inside, [np.rint(region - [u0, v0]).astype(np.int32).reshape(-1, 1, 2)], 1)
    if start is None:
        inside = cv2.dilate(inside, np.ones((2 * _MARGIN + 1,) * 2, np.uint8))
    else:  # the start points lie on the background: stay a little inside
        inside = cv2.erode(inside, np.ones((5, 5), np.uint8))
    jump = np.abs(crop - background) * inside
    solid = jump >= threshold
    if np.count_nonzero(solid) < 9:
        return None
    level = max(threshold, 0.5 * float(np.median(jump[solid])))
    big = cv2.resize(jump, (crop.shape[1] * UPSAMPLE, crop.shape[0] * UPSAMPLE),
                     interpolation=cv2.INTER_LINEAR)
    mask = cv2.medianBlur((big >= level).astype(np.uint8) * 255, 5)
    found, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    regions = [c.reshape(-1, 2) for c in found if cv2.contourArea(c) >= 9 * UPSAMPLE ** 2]
    if not regions:
        return None
    if rule == "length":
        points = np.vstack(regions).astype(np.float32)
        border = cv2.convexHull(points.reshape(-1, 1, 2)).reshape(-1, 2)
    else:
        border = max(regions, key=lambda c: cv2.contourArea(c.reshape(-1, 1, 2)))
    # upsampled pixel centres back to the frame's (u, v)
    border = (border.astype(float) + 0.5) / UPSAMPLE - 0.5 + [u0, v0]
    if rule != "length":  # the corners the blur rounds, restored as the snake's are
        border = restore_corners(image, border, background=background, threshold=threshold)
    return border


def contour_agreement(image: np.ndarray, result: SnakeResult, rule: str,
                      start: np.ndarray | None = None, *,
                      threshold: float = 20.0) -> tuple[tuple[float, float], str]:
    """((mean, Hausdorff) px, reason) of the snake's ``result`` against the object segmented
    in ``image`` inside its ``start`` polygon; ``reason`` is ``""`` when both lie within
    the bounds of ``rule``."""
    points = np.asarray(result.points, float).reshape(-1, 2)
    if len(points) < 3:
        return (float("inf"), float("inf")), "the snake found no contour"
    border = segmented_boundary(image, points, rule, start=start, threshold=threshold)
    if border is None or len(border) < 3:
        return (float("inf"), float("inf")), "no object segmented inside the contour"
    mean, worst = mean_distance(points, border), hausdorff(points, border)
    if mean > SNAKE_MEAN_PX[rule]:
        return (mean, worst), (f"the contour disagrees with the segmented object: mean "
                               f"{mean:.2f} px > {SNAKE_MEAN_PX[rule]:g} px")
    bound = SNAKE_HAUSDORFF_PX[rule]
    if bound is not None and worst > bound:
        return (mean, worst), (f"the contour disagrees with the segmented object: Hausdorff "
                               f"{worst:.2f} px > {bound:g} px")
    return (mean, worst), ""
