"""Figures of the spanner behaviour, drawn from what was run (no backend is chosen here).

* :func:`tracking_figure` — Fig. 23: per chosen stop the left image, the segmentation of
  the left and right patches with the corners, the lines and the reference point (BGR image);
* :func:`trajectory_figure` — the learned trajectory against the true circle of the
  demonstration's pose, and the deviation from it of the learned nodes and of every
  application's true path (each against its own pose);
* :func:`obstacle_figure` — Fig. 22b: top view and deviation along the trajectory.

Matplotlib figures are ``matplotlib.figure.Figure`` objects (returned, so that a notebook
shows them); :func:`kiel_drake.io.write_figure` writes them.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from matplotlib.figure import Figure

from kiel_drake.behaviors.spanner.application import ApplicationResult
from kiel_drake.behaviors.spanner.demonstration import Demonstration, Learned
from kiel_drake.behaviors.spanner.measurement import (
    angle_about_axis,
    circle_deviation,
    nodes_of,
)
from kiel_drake.behaviors.spanner.obstacle import OBSTACLE_SIZE, ObstacleResult, footprint
from kiel_drake.behaviors.spanner.scene import PATCH, REFERENCE_RADIUS

__all__ = ["tracking_figure", "trajectory_figure", "obstacle_figure"]

MM = 1000.0


def _patch_panels(patch: np.ndarray, ref, scale: int = 5) -> list[np.ndarray]:
    """Fig. 23 panels of one patch: segmentation (faces, edges, corners) and the lines."""
    big = cv2.resize(patch, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    lines = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)
    seg = np.zeros(patch.shape + (3,), np.uint8)
    if ref is not None and ref.face_mask.size:
        seg[ref.face_mask] = (255, 255, 255)
        if ref.edges.size:
            seg[ref.edges & ~ref.face_mask] = (0, 160, 255)
    seg = cv2.resize(seg, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)

    def px(p):
        return (int(round((p[0] + 0.5) * scale)), int(round((p[1] + 0.5) * scale)))

    if ref is not None:
        for c in ref.corner_points:
            cv2.circle(seg, px(c), 6, (0, 0, 255), 2)
        for p in np.r_[ref.end_edge_points, ref.inner_edge_points]:
            cv2.circle(lines, px(p), 1, (255, 0, 255), -1)
        for ln, colour in ((ref.middle_line, (0, 255, 0)), (ref.end_line, (255, 128, 0))):
            if ln is not None:
                cv2.line(lines, px(ln.point - 60 * ln.direction), px(ln.point + 60 * ln.direction),
                         colour, 2, cv2.LINE_AA)
        if ref.point is not None:
            cv2.drawMarker(lines, px(ref.point), (0, 0, 255), cv2.MARKER_CROSS, 24, 2)
    return [seg, lines]


def tracking_figure(demo: Demonstration, indices: Sequence[int]) -> np.ndarray:
    """Fig. 23 as a BGR image: per stop in ``indices`` a column with the left image (row 1),
    the left and right patch segmentations with the corners (row 2) and the middle and end
    lines, the edge points and the reference point (row 3)."""
    columns = []
    for k in indices:
        left = cv2.cvtColor(demo.pairs[k][0], cv2.COLOR_GRAY2BGR)
        u, v = demo.image_points[k, 0]
        cv2.drawMarker(left, (int(round(u)), int(round(v))), (0, 0, 255), cv2.MARKER_CROSS,
                       14, 1)
        left = cv2.resize(left, (490, 490))
        panels = []
        for c in (0, 1):
            res = demo.results[k][c]
            o = res.patch_origin.astype(int)
            patch = demo.pairs[k][c][o[1]:o[1] + PATCH, o[0]:o[0] + PATCH]
            panels.append(_patch_panels(patch, res.reference))
        column = np.vstack([left, np.hstack([panels[0][0], panels[1][0]]),
                            np.hstack([panels[0][1], panels[1][1]])])
        columns.append(np.pad(column, ((4, 4), (4, 4), (0, 0)), constant_values=255))
    return np.hstack(columns)


def trajectory_figure(demo: Demonstration, learned: Learned,
                      applications: Sequence[ApplicationResult] = ()) -> Figure:
    """The learned trajectory against the true circle of the demonstration's pose (top
    view), and the 3-D distance from the true circle of the learned nodes and of every
    application's true path and placed nodes (each at its own pose) against the angle."""
    fig = Figure(figsize=(12, 5), layout="constrained")
    ax, dev_ax = fig.subplots(1, 2)
    pose = demo.pose
    total = float(demo.screw_angles[-1])
    th = np.linspace(pose.angle - 0.1, pose.angle + total + 0.1, 200)
    ax.plot(MM * (pose.x + REFERENCE_RADIUS * np.cos(th)),
            MM * (pose.y + REFERENCE_RADIUS * np.sin(th)), "k-", lw=0.8, label="true circle")
    raw, smooth = nodes_of(learned.raw), nodes_of(learned.smoothed)
    ax.plot(MM * raw[:, 0], MM * raw[:, 1], "rx", ms=4, label="triangulated")
    ax.plot(MM * smooth[:, 0], MM * smooth[:, 1], "b.-", ms=4, lw=0.6, label="smoothed")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"demonstration at {pose.text()}: learned trajectory", fontsize=9)
    ax.legend(fontsize=8)
    for name, points, style in (("triangulated", raw, "rx"), ("smoothed", smooth, "b.-")):
        dev_ax.plot(np.degrees(angle_about_axis(points, pose)),
                    MM * circle_deviation(points, pose), style, ms=4, lw=0.8,
                    label=f"demonstration, {name}")
    colours = ["g", "m", "c", "y", "k"]
    for k, app in enumerate(applications):
        colour = colours[k % len(colours)]
        if len(app.path):
            dev_ax.plot(np.degrees(angle_about_axis(app.path, app.pose)),
                        MM * app.path_deviation, "-", color=colour, lw=0.9,
                        label=f"application at {app.pose.text()}: true path")
        if len(app.nodes):
            dev_ax.plot(np.degrees(angle_about_axis(app.nodes, app.pose)),
                        MM * app.node_deviation, "o", color=colour, ms=3, mfc="none",
                        label="  placed nodes")
    dev_ax.axhline(1.0, color="b", lw=0.5, ls=":")
    dev_ax.axhline(2.0, color="g", lw=0.5, ls=":")
    dev_ax.set_xlabel("angle about the screw axis [deg]")
    dev_ax.set_ylabel("distance from the true circle [mm]")
    dev_ax.set_title("3-D deviation from the true circle (targets 1 mm learned, 2 mm path)",
                     fontsize=9)
    dev_ax.legend(fontsize=7)
    return fig


def obstacle_figure(run: ObstacleResult) -> Figure:
    """Top view of the placed trajectory, the true and measured paths and the box, and
    the true path's deviation from the trajectory against arc length (Fig. 22b)."""
    fig = Figure(figsize=(12, 5), layout="constrained")
    ax, dev_ax = fig.subplots(1, 2)
    ax.plot(MM * run.nodes[:, 0], MM * run.nodes[:, 1], "b.-", lw=0.7, ms=5,
            label="placed trajectory (nodes)")
    nb = run.nodes[run.local(run.blocked_node)]
    ax.plot(MM * nb[0], MM * nb[1], "o", mfc="none", mec="r", ms=12,
            label=f"blocked node {run.blocked_node}")
    box = footprint(run.obstacle, (OBSTACLE_SIZE[0] / 2, OBSTACLE_SIZE[1] / 2))
    ax.fill(MM * box[:, 0], MM * box[:, 1], color="0.3", alpha=0.6,
            label="obstacle (box, hangs above the fingers)")
    for poly, style, label in zip(run.blocked_footprint, ("r--", "r:", "r:"),
                                  ("gripper body and fingers if at the blocked node", None,
                                   None), strict=True):
        c = np.vstack([poly, poly[:1]])
        ax.plot(MM * c[:, 0], MM * c[:, 1], style, lw=0.9, label=label)
    ax.plot(MM * run.path[:, 0], MM * run.path[:, 1], "g-", lw=1.2,
            label="true reference-point path")
    if len(run.measured):
        ax.plot(MM * run.measured[:, 0], MM * run.measured[:, 1], "m+", ms=4,
                label="stereo-measured (attractor input)")
    for k in run.skipped:
        ax.plot(MM * run.nodes[run.local(k), 0], MM * run.nodes[run.local(k), 1], "rx", ms=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("Fig. 22b in Drake: passing an obstacle")
    ax.legend(fontsize=7, loc="best")
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(run.nodes, axis=0), axis=1))]
    dev_ax.plot(MM * run.path_arc, MM * run.path_deviation, "g-", lw=1.0,
                label="true path: distance from the trajectory")
    dev_ax.plot(MM * arc, MM * run.node_deviation, "b.", label="node: distance from the path")
    dev_ax.axvline(MM * arc[run.local(run.blocked_node)], color="r", lw=0.8,
                   label="blocked node")
    dev_ax.axhline(2.0, color="k", lw=0.5, ls="--")
    dev_ax.set_xlabel("arc length along the trajectory [mm]")
    dev_ax.set_ylabel("deviation [mm]")
    dev_ax.set_title("deviation from the learned trajectory")
    dev_ax.legend(fontsize=7)
    return fig
