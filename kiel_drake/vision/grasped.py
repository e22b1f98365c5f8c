"""Recognition of the grasped object from a difference image (report §1.5, Fig. 3).

Two images are taken while the gripper closes. The gripper moves while the scene stands
still, so their absolute difference is bright only around the end effector. Edge points of
the difference image (pixels above a threshold, cleaned by a small opening) are the dominant
points; their convex hull (``cv2.convexHull``) describes the gripper's range. The object that
intersects the hull or lies inside it is the grasped object. Changed regions smaller than
``min_blob`` px are dropped before the hull is taken (an addition to §1.5): with sensor
noise (σ = 8 grey levels) some thousand pixels of the difference of two frames pass the
threshold and a few dozen 2 × 2 specks of them survive the opening; after salt-and-pepper
noise is median-filtered out of both frames, the objects' edges come out a little
differently in each, leaving 3–9 px specks along them. One speck far from the gripper
stretched the hull over a neighbour. The moving finger ends make regions of 20–160 px;
when the arm hides them all, the hull is empty and the caller checks the grasp another way
(the TaskSequencer by the finger opening).

OpenCV does the difference, threshold, morphology, connected regions, hull and
rasterisation; nothing is hand-written except the choice among several intersecting objects
(largest overlap).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from kiel_drake.vision.contours import check_grey_image

__all__ = ["GripperHull", "gripper_hull", "grasped_object_index"]


@dataclass(frozen=True)
class GripperHull:
    """The gripper's range seen in a difference image (§1.5)."""

    hull: np.ndarray  # (K, 2) float (u, v), convex, empty when nothing moved
    difference: np.ndarray  # (H, W) uint8 absolute difference image
    points: np.ndarray  # (M, 2) int dominant points (u, v)

    @property
    def found(self) -> bool:
        return len(self.hull) >= 3


def gripper_hull(
    image_a: np.ndarray,
    image_b: np.ndarray,
    *,
    threshold: float = 25.0,
    min_points: int = 10,
    min_blob: int = 12,
) -> GripperHull:
    """Convex hull of the pixels that changed between two images taken while closing.

    Parameters
    ----------
    image_a, image_b:
        Grey uint8 images of the same shape.
    threshold:
        Grey-level difference above which a pixel counts as a dominant point.
    min_points:
        Fewer changed pixels than this (after cleaning) means nothing moved: empty hull.
    min_blob:
        Connected changed regions smaller than this many pixels are noise: dropped (0 keeps
        every region).
    """
    a = check_grey_image(image_a, "image_a")
    b = check_grey_image(image_b, "image_b")
    if a.shape != b.shape:
        raise ValueError(f"the two images differ in shape: {a.shape} and {b.shape}")
    if threshold <= 0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    if isinstance(min_blob, bool) or not isinstance(min_blob, (int, np.integer)) or min_blob < 0:
        raise ValueError(f"min_blob must be a whole number >= 0, got {min_blob!r}")
    difference = cv2.absdiff(a, b)
    mask = (difference > threshold).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    if min_blob > 0:
        n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        keep = np.concatenate(([False], stats[1:, cv2.CC_STAT_AREA] >= int(min_blob)))
        mask = keep[labels].astype(np.uint8)
    v, u = np.nonzero(mask)
    points = np.stack([u, v], axis=1).astype(np.int32)
    if len(points) < min_points:
        return GripperHull(np.zeros((0, 2)), difference, points)
    hull = cv2.convexHull(points.reshape(-1, 1, 2)).reshape(-1, 2).astype(float)
    return GripperHull(hull, difference, points)


def grasped_object_index(
    hull: np.ndarray, polygons: Sequence[np.ndarray], image_shape: tuple[int, int],
    margin: int = 12, max_gap: float = 40.0,
) -> int | None:
    """Index of the polygon that intersects or lies inside ``hull``, or None (§1.5).

    Polygons and hull are (N, 2) image points (u, v); overlap is counted on the pixel grid
    and the largest overlap wins. The hull is grown by ``margin`` px first. Seen from above,
    the wrist hides the inner parts of the closing fingers, so what moves in the difference
    image can be only the ends of the finger plates, beside the object they close on: when
    no polygon overlaps, the nearest one within ``max_gap`` px of the hull is taken. Both
    are additions to the report's strict test (``margin=0, max_gap=0`` restores it).
    """
    hull = np.asarray(hull, dtype=float)
    if len(hull) < 3 or not polygons:
        return None
    h, w = int(image_shape[0]), int(image_shape[1])
    hull_mask = np.zeros((h, w), np.uint8)
    cv2.fillPoly(hull_mask, [np.round(hull).astype(np.int32)], 1)
    if margin > 0:
        size = 2 * int(margin) + 1
        hull_mask = cv2.dilate(hull_mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                                    (size, size)))
    # Distance of every pixel from the (grown) hull, for the nearest-polygon fallback.
    distance = cv2.distanceTransform((1 - hull_mask).astype(np.uint8), cv2.DIST_L2, 5)
    best, best_overlap = None, 0
    nearest, nearest_gap = None, float(max_gap)
    for index, polygon in enumerate(polygons):
        mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(mask, [np.round(np.asarray(polygon)).astype(np.int32)], 1)
        overlap = int(np.count_nonzero(mask & hull_mask))
        if overlap > best_overlap:
            best, best_overlap = index, overlap
        inside = mask.astype(bool)
        if inside.any():
            gap = float(distance[inside].min())
            if gap <= nearest_gap:
                nearest, nearest_gap = index, gap
    return best if best is not None else nearest
