"""Measuring a boundary episode against ground truth (for measuring only, never fed back).

* The snake: its contour against the true boundary projected into the image (mean distance
  of the snake points to the true polyline, symmetric Hausdorff distance;
  :mod:`kiel_drake.vision.metrics`).
* The tool: the finger tips' path while following (forward kinematics of the measured
  joint angles) against the true boundary raised by the follower's height: rms and largest
  3-D distance, and the largest stretch of the boundary farther than it from the path.

The bounds a result is held to (the targets of the behaviour) are here as data.
"""

from __future__ import annotations

import numpy as np

from kiel_drake.robot.kinematics import forward_kinematics
from kiel_drake.robot.tool_point import TCP_OFFSET
from kiel_drake.systems.boundary import TIP_BELOW_TCP
from kiel_drake.vision.metrics import hausdorff, mean_distance, point_polyline_distance
from kiel_drake.vision.snake import resample_closed

__all__ = [
    "SNAKE_MEAN_PX",
    "SNAKE_HAUSDORFF_PX",
    "PATH_RMS_MM",
    "PATH_MAX_MM",
    "snake_errors",
    "tip_positions",
    "path_errors",
    "failure_reason",
]

#: Mean distance (px) of the snake from the true boundary, by rule (old targets: 1 px for
#: the combined rules on the arch, 1.5 px for the length rule's hull of an assembly).
SNAKE_MEAN_PX = {"combined": 1.0, "area": 1.5, "length": 1.5}
#: Hausdorff distance (px) of the snake from the true boundary, by rule (None: not held).
SNAKE_HAUSDORFF_PX = {"combined": 3.0, "area": None, "length": None}
#: The tool path's rms and largest distance from the raised true boundary (mm).
PATH_RMS_MM = 2.0
PATH_MAX_MM = 5.0


def snake_errors(contour_px: np.ndarray, truth_px: np.ndarray) -> tuple[float, float]:
    """(mean distance, Hausdorff distance) in px of a snake contour from the true boundary;
    ``(inf, inf)`` for fewer than 3 points (no boundary found)."""
    contour = np.asarray(contour_px, dtype=float).reshape(-1, 2)
    if len(contour) < 3:
        return float("inf"), float("inf")
    return mean_distance(contour, truth_px), hausdorff(contour, truth_px)


def tip_positions(q: np.ndarray) -> np.ndarray:
    """Positions (M, 3) of the tool tip (the closed finger tips) for joint angles (M, 6)."""
    tip = np.array([0.0, 0.0, TCP_OFFSET + TIP_BELOW_TCP])
    return np.array([forward_kinematics(row).multiply(tip)
                     for row in np.asarray(q, dtype=float).reshape(-1, 6)]).reshape(-1, 3)


def path_errors(tips: np.ndarray, truth: np.ndarray, plane_z: float
                ) -> tuple[float, float, float]:
    """(rms, max, largest uncovered stretch) in mm of tool tips (M, 3) against the true
    boundary ``truth`` (N, 2, table m) at height ``plane_z``.

    The first two: 3-D distance of each tip from the raised boundary polyline. The third:
    how far the boundary (sampled every 2 mm) gets from the path's projection (the widest
    corner the path cuts).
    """
    tips = np.asarray(tips, dtype=float).reshape(-1, 3)
    if len(tips) == 0:
        return float("nan"), float("nan"), float("nan")
    horizontal = point_polyline_distance(tips[:, :2], truth)
    error = np.hypot(horizontal, tips[:, 2] - plane_z) * 1000.0
    dense = resample_closed(np.asarray(truth, dtype=float), 0.002)
    uncovered = np.linalg.norm(dense[:, None, :] - tips[None, :, :2], axis=2).min(axis=1)
    return (float(np.sqrt(np.mean(error**2))), float(error.max()),
            float(uncovered.max() * 1000.0))


def failure_reason(*, rule: str, found: bool, followed: bool, snake_mean_px: float,
                   snake_hausdorff_px: float, path_rms_mm: float, path_max_mm: float,
                   message: str = "") -> str:
    """Why an episode misses its bounds (``""`` when it meets them)."""
    if not found:
        return message or "no boundary found"
    if snake_mean_px > SNAKE_MEAN_PX[rule]:
        return f"snake mean {snake_mean_px:.2f} px > {SNAKE_MEAN_PX[rule]:g} px"
    bound = SNAKE_HAUSDORFF_PX[rule]
    if bound is not None and snake_hausdorff_px > bound:
        return f"snake Hausdorff {snake_hausdorff_px:.2f} px > {bound:g} px"
    if not followed:
        return message or "the arm did not follow the boundary"
    if not path_rms_mm <= PATH_RMS_MM:
        return f"path rms {path_rms_mm:.2f} mm > {PATH_RMS_MM:g} mm"
    if not path_max_mm <= PATH_MAX_MM:
        return f"path max {path_max_mm:.2f} mm > {PATH_MAX_MM:g} mm"
    return ""
