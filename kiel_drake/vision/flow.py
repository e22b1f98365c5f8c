"""Correspondences between successive eye-in-hand images: sparse optical flow (§4.2–4.3).

Report §4.2: "Based on corresponding features between two successive images the obstacle
position must be reconstructed into 3D space." The flow vectors (x2 − x1, y2 − y1) feed
the HME of :mod:`kiel_drake.learning.hme`.

Library: pyramidal Lucas–Kanade (``cv2.calcOpticalFlowPyrLK``), tracked forward from image
1 to image 2 and back again; a correspondence is accepted when both directions succeed,
the backward track returns within ``fb_threshold`` pixels of the start (forward–backward
check, Kalal et al. 2010) and the tracked point lies inside image 2. Nothing hand-written
but that check.
"""

from __future__ import annotations

import cv2
import numpy as np

from kiel_drake.vision.images import check_image_size

__all__ = ["track_points"]


def _check_image(name: str, image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy array, got {type(image).__name__}")
    if image.ndim != 2:
        raise ValueError(f"{name} must be a 2-D grey image (H, W), got shape {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"{name} must have dtype uint8 (grey levels), got {image.dtype}")
    if min(image.shape) < 8:
        raise ValueError(f"{name} is too small for optical flow: shape {image.shape}")
    check_image_size(image, name)
    return np.ascontiguousarray(image)


def track_points(
    img1: np.ndarray,
    img2: np.ndarray,
    points: np.ndarray,
    *,
    win_size: int = 21,
    max_level: int = 3,
    fb_threshold: float = 1.0,
    max_iterations: int = 30,
    epsilon: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Track points from ``img1`` into ``img2`` with pyramidal Lucas–Kanade (§4.2).

    Parameters
    ----------
    img1, img2 : ndarray of uint8, shape (H, W)
        Successive grey images (same shape).
    points : array_like, shape (N, 2)
        Points (u, v) in ``img1`` (e.g. SUSAN corners).
    win_size : int
        Side of the square Lucas–Kanade window, pixels (odd, ≥ 5).
    max_level : int
        Number of pyramid levels above the base image (0 = no pyramid).
    fb_threshold : float
        Maximum forward–backward error, pixels.
    max_iterations, epsilon : int, float
        Termination criteria of each Lucas–Kanade solve.

    Returns
    -------
    p1 : ndarray, shape (N, 2)
        The input points (float64).
    p2 : ndarray, shape (N, 2)
        Their tracked positions in ``img2`` (meaningful where ``ok``).
    ok : ndarray of bool, shape (N,)
        Whether the correspondence passed all checks.
    """
    img1 = _check_image("img1", img1)
    img2 = _check_image("img2", img2)
    if img1.shape != img2.shape:
        raise ValueError(
            f"img1 and img2 must have the same shape, got {img1.shape} and {img2.shape}"
        )
    try:
        p1 = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError("points must be a numeric array of shape (N, 2)") from None
    if p1.ndim == 1 and p1.size == 0:
        p1 = p1.reshape(0, 2)
    if p1.ndim != 2 or p1.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got shape {p1.shape}")
    if isinstance(win_size, bool) or not isinstance(win_size, (int, np.integer)) or win_size < 5:
        raise ValueError(f"win_size must be an int >= 5, got {win_size!r}")
    if (
        isinstance(max_level, bool)
        or not isinstance(max_level, (int, np.integer))
        or not (0 <= max_level <= 8)
    ):
        raise ValueError(f"max_level must be an int in 0..8, got {max_level!r}")
    if not np.isfinite(fb_threshold) or fb_threshold <= 0:
        raise ValueError(f"fb_threshold must be positive, got {fb_threshold!r}")
    if int(max_iterations) < 1 or not np.isfinite(epsilon) or epsilon <= 0:
        raise ValueError("max_iterations must be >= 1 and epsilon > 0")
    n = p1.shape[0]
    p2 = np.full((n, 2), np.nan)
    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return p1, p2.reshape(0, 2), ok
    h, w = img1.shape
    finite = np.all(np.isfinite(p1), axis=1)
    inside1 = finite & (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
    idx = np.flatnonzero(inside1)
    if idx.size == 0:
        return p1, p2, ok
    criteria = (
        cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
        int(max_iterations),
        float(epsilon),
    )
    params = {
        "winSize": (int(win_size), int(win_size)),
        "maxLevel": int(max_level),
        "criteria": criteria,
    }
    start = p1[idx].astype(np.float32).reshape(-1, 1, 2)
    fwd, st1, _ = cv2.calcOpticalFlowPyrLK(img1, img2, start, None, **params)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(img2, img1, fwd, None, **params)
    fwd = fwd.reshape(-1, 2).astype(np.float64)
    back = back.reshape(-1, 2).astype(np.float64)
    fb = np.linalg.norm(back - p1[idx], axis=1)
    good = (
        (st1.ravel() == 1)
        & (st2.ravel() == 1)
        & np.all(np.isfinite(fwd), axis=1)
        & (fb <= fb_threshold)
        & (fwd[:, 0] >= 0)
        & (fwd[:, 0] <= w - 1)
        & (fwd[:, 1] >= 0)
        & (fwd[:, 1] <= h - 1)
    )
    p2[idx] = fwd
    ok[idx] = good
    return p1, p2, ok
