"""Figures of the boundary behaviour, drawn from what an episode actually ran.

* the snake every 10 iterations (Fig. 9 and 10): the snake is run again (the same
  deterministic function the Snake system steps) on the frame the system worked on, from
  the same initial points, and a snapshot kept every 10 iterations;
* the final contour with the true boundary (green) on the image;
* the tool tip's path over the true boundary, seen from above, and its error along the way.

Images are drawn with OpenCV; the path figure is a ``matplotlib.figure.Figure`` (no
backend chosen here), written with :func:`kiel_drake.io.write_figure`.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure

from kiel_drake.behaviors.boundary.episode import BoundaryResult
from kiel_drake.io import write_figure, write_png
from kiel_drake.vision.metrics import point_polyline_distance
from kiel_drake.vision.snake import combined_snake, snake

__all__ = [
    "snake_snapshots",
    "draw_contours",
    "snapshot_sheet",
    "path_figure",
    "write_episode_figures",
]


def snake_snapshots(image: np.ndarray, start: np.ndarray, rule: str, every: int = 10, *,
                    threshold: float = 20.0, max_hits: int = 25
                    ) -> list[tuple[int, np.ndarray]]:
    """The snake every ``every`` iterations on ``image`` from ``start`` (Fig. 9 and 10),
    ending with the final (refined) contour."""
    frames: list[tuple[int, np.ndarray]] = [(0, np.asarray(start, dtype=float))]

    def keep(iteration: int, points: np.ndarray) -> None:
        if iteration % every == 0:
            frames.append((iteration, np.array(points, dtype=float)))

    kwargs = {"threshold": threshold, "max_hits": max_hits, "callback": keep}
    if rule == "combined":
        result = combined_snake(image, start, **kwargs)
    else:
        result = snake(image, start, rule=rule, **kwargs)
    frames.append((result.iterations, result.points))
    return frames


def draw_contours(image: np.ndarray, contours: list[np.ndarray],
                  truth: np.ndarray | None = None) -> np.ndarray:
    """BGR image: ``truth`` (green) and ``contours`` (red to orange, points as dots)."""
    canvas = cv2.cvtColor(np.asarray(image, np.uint8), cv2.COLOR_GRAY2BGR)
    if truth is not None and len(truth) >= 2:
        cv2.polylines(canvas, [np.round(truth).astype(np.int32)], True, (0, 180, 0), 1)
    for k, c in enumerate(contours):
        if len(c) == 0:
            continue
        colour = (0, 80 + int(175 * (k + 1) / len(contours)), 255)
        points = np.round(c).astype(np.int32)
        cv2.polylines(canvas, [points], True, colour, 1)
        for u, v in points:
            cv2.circle(canvas, (int(u), int(v)), 1, colour, -1)
    return canvas


def snapshot_sheet(image: np.ndarray, frames: list[tuple[int, np.ndarray]],
                   columns: int = 6, scale: float = 1.0, max_tiles: int = 12) -> np.ndarray:
    """The snapshots side by side (cropped round the initial polygon, labelled with their
    iteration), as one BGR image; at most ``max_tiles`` of them, evenly spread from the
    first to the last."""
    if len(frames) > max_tiles:
        picks = np.unique(np.linspace(0, len(frames) - 1, max_tiles).round().astype(int))
        frames = [frames[k] for k in picks]
    corners = np.vstack([f[1] for f in frames[:1]])
    h, w = image.shape[:2]
    u0, v0 = np.maximum(np.floor(corners.min(axis=0)) - 6, 0).astype(int)
    u1, v1 = np.minimum(np.ceil(corners.max(axis=0)) + 6, [w - 1, h - 1]).astype(int)
    tiles = []
    for iteration, points in frames:
        tile = draw_contours(image, [points])[v0:v1 + 1, u0:u1 + 1]
        tile = cv2.resize(tile, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        cv2.putText(tile, f"{iteration}", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(cv2.copyMakeBorder(tile, 2, 2, 2, 2, cv2.BORDER_CONSTANT,
                                        value=(255, 255, 255)))
    blank = np.full_like(tiles[0], 255)
    rows = []
    for r in range(0, len(tiles), columns):
        row = tiles[r:r + columns]
        row += [blank] * (columns - len(row))
        rows.append(np.hstack(row))
    return np.vstack(rows)


def path_figure(result: BoundaryResult) -> Figure:
    """Top view of the true boundary, the planned path and the tool tip's path, and the
    tip's distance from the raised true boundary along the way."""
    figure = Figure(figsize=(10, 4.2), layout="constrained")
    top, error = figure.subplots(1, 2, width_ratios=[1.1, 1])
    truth = np.vstack([result.truth, result.truth[:1]]) * 1000
    top.plot(truth[:, 0], truth[:, 1], "g-", lw=1.5, label="true boundary")
    if len(result.planned_path):
        planned = np.vstack([result.planned_path, result.planned_path[:1]]) * 1000
        top.plot(planned[:, 0], planned[:, 1], "b--", lw=0.8, label="planned from the image")
    if len(result.tip_path):
        tips = result.tip_path * 1000
        top.plot(tips[:, 0], tips[:, 1], "r.", ms=2, label="tool tip (measured)")
        horizontal = point_polyline_distance(result.tip_path[:, :2], result.truth)
        raised = result.plane_z + result.tool_height
        distance = np.hypot(horizontal, result.tip_path[:, 2] - raised) * 1000
        along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(tips[:, :2], axis=0), axis=1))]
        error.plot(along, distance, "r-", lw=1)
        error.set_title(f"rms {result.path_rms_mm:.2f} mm, max {result.path_max_mm:.2f} mm")
    else:
        error.set_title("the arm did not follow the boundary")
    top.set_aspect("equal")
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.set_title(f"{result.scene}: tool {result.tool_height * 1000:.0f} mm above the boundary")
    top.legend(loc="best", fontsize=8)
    error.set_xlabel("along the path (mm)")
    error.set_ylabel("distance from the true boundary (mm)")
    error.grid(alpha=0.3)
    return figure


def write_episode_figures(out: Path, result: BoundaryResult, *, threshold: float = 20.0,
                          max_hits: int = 25) -> list[Path]:
    """Write the figures of one episode under ``out``; returns the page's figures in
    order (a sheet of snapshots, the final contour, the path). Every snapshot (every 10
    iterations, Fig. 9/10) is written to ``out/<scene>_snake/`` as well."""
    out = Path(out)
    frames = snake_snapshots(result.image, result.initial_points, result.rule,
                             threshold=threshold, max_hits=max_hits)
    for k, (iteration, points) in enumerate(frames):
        write_png(out / f"{result.scene}_snake" / f"{k:02d}_it{iteration}.png",
                  draw_contours(result.image, [points]))
    return [
        write_png(out / f"{result.scene}_snake_steps.png",
                  snapshot_sheet(result.image, frames)),
        write_png(out / f"{result.scene}_snake_final.png",
                  draw_contours(result.image, [result.contour], result.truth_px)),
        write_figure(out / f"{result.scene}_path.png", path_figure(result)),
    ]
