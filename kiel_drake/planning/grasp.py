"""Parallel-jaw grasps of flat objects from their outline (support for report §1.5–1.6).

The report leaves grasping out ("This separate task is complicated and will not be part of
this paper", §1.2). The arrangement behaviour still has to pick objects, so here is the
simplest grasp that holds a flat prism in a parallel-jaw gripper without turning it: one jaw
flat on an edge of the outline's convex hull, the other on the hull vertex farthest from that
edge, where the foot of that vertex on the edge lies well inside the edge (the two contact
forces are then collinear). Among those, the narrowest grasp that fits the gripper wins.
Hand-written: no library plans grasps of 2D outlines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["Grasp", "plan_parallel_grasp", "gripper_yaw_for_axis"]


@dataclass(frozen=True)
class Grasp:
    """Where to close the jaws: centre (x, y) m, gripper yaw (rad), object width (m)."""

    center: np.ndarray
    yaw: float
    width: float
    axis: np.ndarray  # unit closing direction in the plane


def gripper_yaw_for_axis(axis: np.ndarray) -> float:
    """Gripper yaw whose finger axis, Rz(yaw)·(0, −1), is parallel to ``axis``; in (−π/2, π/2]."""
    yaw = float(np.arctan2(axis[0], -axis[1]))
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


def plan_parallel_grasp(
    outline: np.ndarray, *, max_width: float = 0.07, min_width: float = 0.005,
    edge_margin: float = 0.2,
) -> Grasp:
    """Narrowest edge–vertex (or edge–edge) grasp of a flat outline (m, any orientation).

    ``edge_margin`` is the fraction of the edge length kept free at each end for the foot of
    the opposite contact. Raises ValueError when no grasp fits ``max_width``.
    """
    points = np.asarray(outline, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 3:
        raise ValueError(f"outline must be an (N >= 3, 2) array, got shape {points.shape}")
    try:
        hull = points[ConvexHull(points).vertices]  # counter-clockwise
    except Exception:
        raise ValueError("outline is degenerate (no area)") from None
    best: Grasp | None = None
    best_score = np.inf
    n = len(hull)
    for i in range(n):
        a, b = hull[i], hull[(i + 1) % n]
        edge = b - a
        length = float(np.linalg.norm(edge))
        if length < 1e-6:
            continue
        tangent = edge / length
        inward = np.array([-tangent[1], tangent[0]])  # interior is on the left (ccw)
        depth = (hull - a) @ inward
        width = float(depth.max())
        if not (min_width <= width <= max_width):
            continue
        # Opposite contact: the farthest vertex, or the middle of the farthest (parallel) edge.
        far = depth >= width - 1e-4 * max(width, 1e-3)
        foot = float(np.mean((hull[far] - a) @ tangent)) / length
        if not (edge_margin <= foot <= 1.0 - edge_margin):
            continue
        # Prefer narrow grasps whose opposite contact falls near the middle of the edge.
        score = width * (1.0 + abs(foot - 0.5))
        if score < best_score:
            centre = a + tangent * foot * length + inward * width / 2.0
            best = Grasp(centre, gripper_yaw_for_axis(inward), width, inward)
            best_score = score
    if best is None:
        raise ValueError(f"no parallel-jaw grasp of at most {max_width * 1000:.0f} mm fits "
                         "this outline")
    return best
