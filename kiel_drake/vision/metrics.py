"""Contour metrics for measuring found boundaries against the truth (no pydrake).

Used to measure the snake of report chapter 2 (§2.3–2.4) and the tool path of §2.5 against
the true object boundary. All polygons are closed polylines given as (N, 2) point arrays in
any common unit (pixels or metres).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from kiel_drake.vision.snake import resample_closed

__all__ = [
    "point_polyline_distance",
    "mean_distance",
    "hausdorff",
    "convex_hull_polygon",
]


def _points(points: object, name: str, minimum: int = 1) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < minimum:
        raise ValueError(f"{name} must have shape (N >= {minimum}, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite")
    return p


def point_polyline_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of each point (N, 2) to the closed polyline ``polygon`` (M, 2)."""
    p = _points(points, "points")[:, None, :]
    a = _points(polygon, "polygon", 2)
    b = np.roll(a, -1, axis=0)
    ab = b - a
    t = np.einsum("kij,ij->ki", p - a[None], ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                              1e-12)
    t = np.clip(t, 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p - proj, axis=2).min(axis=1)


def mean_distance(points: np.ndarray, truth: np.ndarray) -> float:
    """Mean distance of ``points`` to the closed polyline ``truth``."""
    return float(point_polyline_distance(points, truth).mean())


def hausdorff(polygon: np.ndarray, truth: np.ndarray, step: float = 0.25) -> float:
    """Symmetric Hausdorff distance between two closed polygons, both sampled every
    ``step`` (:func:`kiel_drake.vision.snake.resample_closed`) and each sample measured to
    the other polyline exactly."""
    a = resample_closed(polygon, step)
    b = resample_closed(truth, step)
    return float(max(point_polyline_distance(a, truth).max(),
                     point_polyline_distance(b, polygon).max()))


def convex_hull_polygon(polygons: Sequence[np.ndarray]) -> np.ndarray:
    """Exact convex hull (K, 2) of the union of ``polygons`` (OpenCV)."""
    if len(polygons) == 0:
        raise ValueError("polygons must not be empty")
    allp = np.vstack([_points(p, "polygon") for p in polygons]).astype(np.float32)
    return cv2.convexHull(allp.reshape(-1, 1, 2)).reshape(-1, 2).astype(float)
