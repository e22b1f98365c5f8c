"""The goal object's position from the reconstructed points (report §4.3, Fig. 26).

Fig. 26 reconstructs the detected points of the goal object G next to those of the obstacles
H1 and H2. Here the task names *which* object to fetch — the object standing nearest a
rough place on the shelf (``hint``, e.g. "the can in the middle, about 86 cm in") and its
radius (a can of 30 mm) — and its position comes from the points alone:

1. the points within the object's height band are grouped into objects (single linkage of
   their horizontal positions, ``cluster_distance``; SciPy);
2. the group nearest the hint (its horizontal median) is the goal's;
3. its axis lies behind the group's median along the viewing direction (default the
   camera's axis, world +x) by the mean depth of points spread evenly over ±60° of the
   face towards the camera: r·sin θ/θ = 0.83 r.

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
                  min_points: int = 6, visible_half_angle_deg: float = 60.0) -> GoalEstimate:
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
    """
    hint = np.asarray(hint, dtype=float).reshape(2)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if z_band is not None:
        pts = pts[(pts[:, 2] >= z_band[0]) & (pts[:, 2] <= z_band[1])]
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
    med = np.median(group, axis=0)
    view = (med - np.asarray(viewpoint, dtype=float)[:2] if viewpoint is not None
            else np.array([1.0, 0.0]))
    view = view / max(float(np.linalg.norm(view)), 1e-9)
    # Points seen evenly over ±θ of the face towards the camera lie, on average,
    # r·sin θ / θ in front of the axis (θ = 60°: 0.83 r). A fitted circle does worse here:
    # the reconstructed depths scatter by ±2 cm, and the fit then pulls the centre into the
    # points (27 mm off where this is 8 mm, measured on a flanking scene).
    theta = np.radians(visible_half_angle_deg)
    centre = med + radius * (np.sin(theta) / theta) * view
    spread = float(np.median(np.abs(np.linalg.norm(group - centre, axis=1) - radius)))
    return GoalEstimate(centre, int(best.sum()), True, spread)
