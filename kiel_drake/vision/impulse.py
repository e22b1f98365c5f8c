"""Impulse (salt-and-pepper) noise: detect it, and remove it with a median filter (issue 18).

A camera with impulse noise sets some pixels to black or white. The contour extraction
(:mod:`kiel_drake.vision.contours`) and the difference image of §1.5
(:mod:`kiel_drake.vision.grasped`) would see every such pixel as an edge or a motion. A
3 × 3 median filter (``cv2.medianBlur``) removes isolated impulses and keeps straight edges
in place; it rounds sharp corners by about a pixel, so it is applied only to a frame that
shows impulse noise: when more than ``min_fraction`` of its pixels differ from their 3 × 3
median by more than ``jump`` grey levels (a clean rendered image has a few such pixels at
sharp object corners, 3 % salt and pepper has about 2 % of them). Hand-written test, OpenCV
filter.
"""

from __future__ import annotations

import cv2
import numpy as np

from kiel_drake.vision.contours import check_grey_image

__all__ = ["impulse_fraction", "suppress_impulses"]


def impulse_fraction(image: np.ndarray, jump: float = 80.0) -> float:
    """Fraction of pixels that differ from their 3 × 3 median by more than ``jump``."""
    image = check_grey_image(image, "image")
    if not (np.isfinite(jump) and jump > 0):
        raise ValueError(f"jump must be a positive number of grey levels, got {jump!r}")
    median = cv2.medianBlur(image, 3)
    return float(np.count_nonzero(cv2.absdiff(image, median) > jump)) / image.size


def suppress_impulses(image: np.ndarray, *, min_fraction: float = 0.002,
                      jump: float = 80.0) -> np.ndarray:
    """``image`` median-filtered (3 × 3) when it shows impulse noise, else unchanged."""
    if not (0.0 <= min_fraction <= 1.0):
        raise ValueError(f"min_fraction must lie in [0, 1], got {min_fraction!r}")
    image = check_grey_image(image, "image")
    if impulse_fraction(image, jump) > min_fraction:
        return cv2.medianBlur(image, 3)
    return image
