"""The goal object's position from the reconstructed points (report §4.3, Fig. 26).

Fig. 26 reconstructs the detected points of the goal object G next to those of the obstacles
H1 and H2. Here the task names *which* object to fetch — the object standing nearest a
rough place on the shelf (``hint``, e.g. "the can in the middle, about 86 cm in") and its
radius (a can of 30 mm) — and its position comes from the points alone:

1. the points within the object's height band are grouped into objects (single linkage of
   their horizontal positions, ``cluster_distance``; SciPy);
2. the group nearest the hint (its horizontal median) is the goal's;
3. when the points carry their viewpoints (where the camera that reconstructed them stood),
   only the group's points seen from the nearest view are used — those whose camera stood
   within ``near_band`` of the nearest camera's distance to the group, if at least
   ``min_points`` of them: the depth
   error of a flow reconstruction grows with the range (measured on flanking scenes: the
   goal's points lay 15 mm too near the camera seen from 0.35 m, 4 mm from 0.26 m), so the
   nearer view refines the estimate instead of being averaged with the far one;
4. only the goal's own face is kept: the points no deeper (along the viewing direction)
   than the group's front (10th percentile) plus the radius and ``depth_margin`` — in
   clutter an object standing behind the goal chained its points to the goal's group and
   pulled the axis back by 11–48 mm (4 of 40 cluttered trials);
5. the axis: the group's lateral centre (across the viewing direction — the nearest
   camera's, else world +x) is the middle of the points' lateral extent (the visible arc is
   symmetric about the line of sight to the axis); each point at
   lateral offset ℓ from it on a circle of radius r lies √(r² − ℓ²) in front of the axis,
   so the axis depth is the median of (point depth + √(r² − ℓ²)). This rests on the
   geometry alone, not on how the visible corners spread over the face (assuming them
   evenly over ±60°, r·sin θ/θ, put the axis 5–7 mm too near the camera on flanking scenes:
   the label's corners at the face's middle are found more often than those at its sides).
   A free circle fit does worse: depths scatter by ±2 cm and pull the centre into the
   points.

Calling it again with more points (the hand nearer, more sensing pairs) refines it.
Hand-written glue around SciPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

__all__ = ["GoalEstimate", "estimate_goal"]


@dataclass(frozen=True)
class GoalEstimate:
    """The goal's axis (x, y) from the points, how many points it rests on, and whether the
    group was found (``found`` False: the hint is returned)."""

    xy: np.ndarray
    n_points: int
    found: bool
    spread: float = float("nan")


def estimate_goal(points: np.ndarray, hint: np.ndarray, radius: float, *,
                  viewpoint: np.ndarray | None = None, z_band: tuple[float, float] | None = None,
                  cluster_distance: float = 0.04, max_hint_distance: float = 0.12,
                  min_points: int = 6,
                  viewpoints: np.ndarray | None = None, near_band: float = 0.01,
                  depth_margin: float = 0.01) -> GoalEstimate:
    """Axis of the object nearest ``hint`` (x, y) from the world ``points`` (k, 3).

    Parameters
    ----------
    points : array (k, 3)
        Reconstructed points (world frame).
    hint : array (2,)
        The rough place the task names.
    radius : float
        The object's radius (m).
    viewpoint : array (3,), optional
        Where the camera saw the points from; default: looking along world +x (the camera's
        axis in the horizontal approach — stable however near the camera comes).
    z_band : (low, high), optional
        Only points with z inside (the object's label band).
    cluster_distance, max_hint_distance, min_points
        Grouping distance; a group further than this from the hint, or with fewer points,
        is not the goal's.
    viewpoints : array (k, 3), optional
        Where the camera that reconstructed each point stood (world): with them only the
        group's points seen from the nearest view are used (step 3).
    """
    hint = np.asarray(hint, dtype=float).reshape(2)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    views = None
    if viewpoints is not None:
        views = np.asarray(viewpoints, dtype=float).reshape(-1, 3)
        if views.shape[0] != pts.shape[0]:
            raise ValueError(f"viewpoints must have one row per point ({pts.shape[0]}), "
                             f"got {views.shape[0]}")
    if z_band is not None:
        inside = (pts[:, 2] >= z_band[0]) & (pts[:, 2] <= z_band[1])
        pts = pts[inside]
        views = None if views is None else views[inside]
    if pts.shape[0] < min_points:
        return GoalEstimate(hint.copy(), 0, False)
    xy = pts[:, :2]
    labels = (fcluster(linkage(xy, "single"), cluster_distance, "distance")
              if xy.shape[0] > 1 else np.ones(1, dtype=int))
    best, best_d = None, np.inf
    for c in np.unique(labels):
        m = labels == c
        if m.sum() < min_points:
            continue
        d = float(np.linalg.norm(np.median(xy[m], axis=0) - hint))
        if d < best_d:
            best, best_d = m, d
    if best is None or best_d > max_hint_distance + radius:
        return GoalEstimate(hint.copy(), 0, False)
    group = xy[best]
    nearest_eye = None
    if views is not None:
        seen_from = np.linalg.norm(views[best][:, :2] - np.median(group, axis=0), axis=1)
        near = seen_from <= seen_from.min() + near_band
        if near.sum() >= min_points:
            group = group[near]
            nearest_eye = views[best][int(np.argmin(seen_from)), :2]
    med = np.median(group, axis=0)
    eye = (np.asarray(viewpoint, dtype=float)[:2] if viewpoint is not None else nearest_eye)
    view = med - eye if eye is not None else np.array([1.0, 0.0])
    view = view / max(float(np.linalg.norm(view)), 1e-9)
    across = np.array([-view[1], view[0]])
    # Only the goal's own face: the points no deeper than its front plus its radius (and the
    # reconstruction's scatter) — an object standing behind it, whose points the grouping
    # may have chained to the goal's, lies deeper.
    depth = group @ view
    front = float(np.percentile(depth, 10.0))
    face = depth <= front + radius + depth_margin
    if face.sum() >= min_points:
        group = group[face]
    lateral, depth = group @ across, group @ view
    # The visible arc is symmetric about the line from the eye to the axis, however unevenly
    # the corners fall on it: the middle of its extent (5th-95th percentile, robust to a
    # stray point), not the median, is the axis's lateral position.
    centre_lateral = 0.5 * float(np.sum(np.percentile(lateral, [5.0, 95.0])))
    ahead = np.sqrt(np.clip(radius**2 - (lateral - centre_lateral) ** 2, 0.0, None))
    centre = centre_lateral * across + float(np.median(depth + ahead)) * view
    spread = float(np.median(np.abs(np.linalg.norm(group - centre, axis=1) - radius)))
    return GoalEstimate(centre, int(group.shape[0]), True, spread)
