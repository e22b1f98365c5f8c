"""Measuring the spanner behaviour against ground truth (for measuring only, never fed back).

The truth of a demonstration or application at spanner pose P is the circle of the
reference point about P's screw axis: radius :data:`~.scene.REFERENCE_RADIUS` at height
:data:`~.scene.REFERENCE_HEIGHT`. Hand-written here (no library has them): distances from
that circle, distances from an open 3-D polyline with the arc-length position along it, and
the error budget that splits the executed path's deviation into its sources.
"""

from __future__ import annotations

import numpy as np

from kiel_drake.behaviors.spanner.scene import (
    REFERENCE_HEIGHT,
    REFERENCE_RADIUS,
    SpannerPose,
    reference_point_world,
)
from kiel_drake.planning.trajectory import TrajectoryStructure

__all__ = ["radius_deviation", "circle_deviation", "nodes_of", "polyline_distance",
           "reference_path", "angle_about_axis"]


def radius_deviation(points: np.ndarray, pose: SpannerPose) -> np.ndarray:
    """Horizontal distance (m) of points (N, 3) from the screw axis of ``pose`` minus the
    reference point's radius."""
    p = np.atleast_2d(np.asarray(points, float))
    return np.hypot(p[:, 0] - pose.x, p[:, 1] - pose.y) - REFERENCE_RADIUS


def circle_deviation(points: np.ndarray, pose: SpannerPose) -> np.ndarray:
    """3-D distance (m) of points (N, 3) from the reference point's circle of ``pose``."""
    p = np.atleast_2d(np.asarray(points, float))
    return np.hypot(radius_deviation(p, pose), p[:, 2] - REFERENCE_HEIGHT)


def angle_about_axis(points: np.ndarray, pose: SpannerPose) -> np.ndarray:
    """Angle (rad, unwrapped) of points (N, 3) about the screw axis, from the handle's
    initial direction."""
    p = np.atleast_2d(np.asarray(points, float))
    return np.unwrap(np.arctan2(p[:, 1] - pose.y, p[:, 0] - pose.x) - pose.angle)


def nodes_of(structure: TrajectoryStructure) -> np.ndarray:
    """Absolute node positions (m, 3) of a learned structure (where it was demonstrated)."""
    return np.asarray(structure.origin) + np.asarray(structure.vectors)


def polyline_distance(points: np.ndarray, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point (N, 3) from the open polyline ``line`` (M, 3) and the
    arc-length position (m) of its nearest point along the polyline."""
    points = np.atleast_2d(np.asarray(points, float))
    line = np.asarray(line, float)
    if len(line) < 2:
        raise ValueError(f"the polyline needs at least 2 points, got {len(line)}")
    a, b = line[:-1], line[1:]
    ab = b - a
    seg = np.linalg.norm(ab, axis=1)
    cum = np.r_[0.0, np.cumsum(seg)]
    t = np.einsum("nkd,kd->nk", points[:, None, :] - a[None], ab) / np.maximum(seg ** 2, 1e-18)
    t = np.clip(t, 0.0, 1.0)
    d = np.linalg.norm(points[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2)
    k = np.argmin(d, axis=1)
    idx = np.arange(len(points))
    return d[idx, k], cum[k] + t[idx, k] * seg[k]


def reference_path(arm_times: np.ndarray, arm_q: np.ndarray, times: np.ndarray | None = None
                   ) -> np.ndarray:
    """True reference points (N, 3) from logged joint angles (forward kinematics), at the
    log's samples or interpolated at ``times``."""
    q = np.asarray(arm_q, float)
    if times is not None:
        q = np.array([np.interp(times, arm_times, q[:, j]) for j in range(6)]).T
    return np.array([reference_point_world(qk) for qk in q]).reshape(-1, 3)
