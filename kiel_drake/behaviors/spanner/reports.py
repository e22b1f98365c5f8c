"""The spanner behaviour's measured values and tables, from its results and ground truth.

* :func:`learning_values` — calibration, triangulation and the learned trajectory (§3.4–3.5);
* :func:`application_rows` — one row per application (the figures of issue #13 item 4);
* :func:`budget_rows` — where the executed path's error comes from: the DLT, the tracker's
  reference point, the smoothing, the start point, the attractor and the arm;
* :func:`obstacle_values` — the Fig. 22b episode;
* :func:`tracking_benchmark` — stereo tracking rate and accuracy on rendered pairs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from kiel_drake.behaviors.spanner.application import ApplicationResult
from kiel_drake.behaviors.spanner.calibration import StopRenderer, track_sequence
from kiel_drake.behaviors.spanner.checks import demonstration_angles, true_projection
from kiel_drake.behaviors.spanner.demonstration import (
    MAX_STEREO_RESIDUAL,
    demo_stops,
    stereo_residual,
)
from kiel_drake.behaviors.spanner.knowledge import Learning
from kiel_drake.behaviors.spanner.measurement import circle_deviation, nodes_of, radius_deviation
from kiel_drake.behaviors.spanner.obstacle import ObstacleResult
from kiel_drake.behaviors.spanner.scene import (
    HANDLE_WIDTH,
    PATCH,
    SpannerSettings,
    reference_point_world,
    station_with,
)
from kiel_drake.vision import gripper_tracker as gt

__all__ = ["learning_values", "application_rows", "budget_rows", "obstacle_values",
           "tracking_benchmark"]


def _mm(x: float) -> float:
    return round(1e3 * float(x), 3)


def _mean_max(values: np.ndarray, scale: float = 1e3, digits: int = 2) -> str:
    values = np.asarray(values, float)
    if not values.size:
        return "nan"
    return f"{scale * values.mean():.{digits}f} / {scale * values.max():.{digits}f}"


def _held_out(learning: Learning) -> tuple[np.ndarray, int]:
    """Triangulation errors (m) at the held-out stops seen consistently, and how many were
    refused by the stereo consistency check."""
    c = learning.calibration
    val = c.found.all(axis=1) & c.held_out
    points = c.image_points[val]
    X = c.calibration.triangulate(points[:, 0], points[:, 1])
    ok = stereo_residual(c.calibration, points, X) <= MAX_STEREO_RESIDUAL
    return np.linalg.norm(X - c.world[val], axis=1)[ok], int((~ok).sum())


def learning_values(learning: Learning) -> dict[str, Any]:
    """Values of the calibration and learning metrics."""
    c, demo, learned = learning.calibration, learning.demonstration, learning.learned
    held, held_rejected = _held_out(learning)
    used = learned.used
    demo_err = np.linalg.norm(demo.points3d[used] - demo.truth3d[used], axis=1)
    everything = np.r_[held, demo_err]
    demo_rejected = int((demo.found.all(axis=1) & ~used).sum())
    raw, smoothed = nodes_of(learned.raw), nodes_of(learned.smoothed)
    return {
        "calibration_stops": f"{int(c.used.sum())}/{len(c.world)}",
        "dlt_rms_px": round(c.calibration.reprojection_rms, 3),
        "dlt_max_px": round(float(c.reprojection_px.max()), 3),
        "triangulation_held_out_mm": _mm(held.mean()) if held.size else float("nan"),
        "triangulation_demo_mm": _mm(demo_err.mean()),
        "triangulation_mean_mm": _mm(everything.mean()),
        "triangulation_max_mm": _mm(everything.max()),
        "stereo_rejected": f"{held_rejected} / {demo_rejected}",
        "demo_found": f"{int(used.sum())}/{len(used)}",
        "learned_raw_radius_mm": _mm(np.abs(radius_deviation(raw, demo.pose)).max()),
        "learned_radius_mm": _mm(np.abs(radius_deviation(smoothed, demo.pose)).max()),
        "learned_circle_mm": _mm(circle_deviation(smoothed, demo.pose).max()),
    }


def _lag(r: ApplicationResult) -> np.ndarray:
    """Distance (m) of the true reference point from the command of the update before
    (the arm's lag; the first two updates, before the arm took the hand-over, left out)."""
    return np.linalg.norm(r.truth_at_updates[3:] - r.commanded[2:-1], axis=1)


def application_rows(results: Sequence[ApplicationResult]) -> list[dict[str, Any]]:
    """One row per application: pose, outcome and its errors (mm, deg)."""
    rows = []
    for r in results:
        lag = _lag(r)
        rows.append({
            "x": r.pose.x, "y": r.pose.y, "angle_deg": r.pose.angle_deg,
            "done": r.done, "screw_deg": round(math.degrees(r.screw_turn), 2),
            "path_max_mm": _mm(r.path_deviation.max()) if len(r.path) else float("nan"),
            "path_mean_mm": _mm(r.path_deviation.mean()) if len(r.path) else float("nan"),
            "nodes_max_mm": _mm(r.node_deviation.max()) if len(r.nodes) else float("nan"),
            "start_mm": _mm(r.start_error),
            "follow_max_mm": _mm(r.following_error.max()) if len(r.following_error)
            else float("nan"),
            "stereo_mm": _mean_max(r.stereo_error),
            "lag_mm": _mean_max(lag),
            "given_up": len(r.skipped), "found": round(r.tracking_found, 2),
            "sim_wall_s": f"{r.sim_time:.1f}/{r.wall_time:.1f}",
        })
    return rows


def budget_rows(learning: Learning, results: Sequence[ApplicationResult]) -> list[dict]:
    """Where the errors come from, stage by stage (measured against ground truth)."""
    c, demo, learned = learning.calibration, learning.demonstration, learning.learned
    cal = c.calibration
    rows = []

    def row(source: str, value: str, unit: str) -> None:
        rows.append({"source": source, "mean / max": value, "unit": unit})

    station = learning.station
    ideal_demo = true_projection(station, demo.truth3d)[:, :2]
    row("tracker: reference point vs its ideal image, calibration stops (free gripper)",
        _mean_max(np.linalg.norm(c.image_points - c.true_image_points, axis=2)[
            c.found.all(axis=1)], 1.0), "px")
    row("tracker: same, demonstration stops (handle grasped)", _mean_max(np.linalg.norm(
        demo.image_points - ideal_demo, axis=2)[demo.found.all(axis=1)], 1.0), "px")
    X = cal.triangulate(ideal_demo[:, 0], ideal_demo[:, 1])
    row("DLT: ideal image points triangulated, demonstration stops",
        _mean_max(np.linalg.norm(X - demo.truth3d, axis=1)), "mm")
    for r in results:
        if len(r.path):
            uv = true_projection(station, r.path)[:, :2]
            X = cal.triangulate(uv[:, 0], uv[:, 1])
            row(f"DLT: same along the application path at {r.pose.text()}",
                _mean_max(np.linalg.norm(X - r.path, axis=1)), "mm")
    used = learned.used
    row("demonstration: triangulated stops vs forward kinematics", _mean_max(
        np.linalg.norm(demo.points3d[used] - demo.truth3d[used], axis=1)), "mm")
    for name, nodes in (("raw", nodes_of(learned.raw)), ("smoothed", nodes_of(learned.smoothed))):
        row(f"learned trajectory, {name}: distance from the true circle",
            _mean_max(circle_deviation(nodes, demo.pose)), "mm")
    for r in results:
        at = r.pose.text()
        row(f"application at {at}: stereo error of the start point", f"{_mm(r.start_error)}",
            "mm")
        if len(r.nodes):
            row("  placed nodes (start + learned shape) vs the ideal circle",
                _mean_max(r.node_deviation), "mm")
        row("  stereo error of the attractor input", _mean_max(r.stereo_error), "mm")
        if len(r.following_error):
            row("  true path vs the placed nodes (attractor step, tolerance, grasp)",
                _mean_max(r.following_error), "mm")
        row("  arm lag: true point one period after vs the command", _mean_max(_lag(r)), "mm")
        if len(r.path):
            row("  true path vs the ideal circle", _mean_max(r.path_deviation), "mm")
    return rows


def obstacle_values(run: ObstacleResult, source: str) -> dict[str, Any]:
    """Values of the obstacle metrics."""
    after, back = run.after_nodes(1), run.after_nodes(2)
    ideal = run.after_nodes(1, ideal=True)
    return {
        "obstacle_knowledge": source,
        "obstacle_done": run.message,
        "obstacle_nodes": f"{run.blocked_node} / {run.span[0]}-{run.span[1]} / "
                          f"{list(run.skipped)}",
        "obstacle_depth_mm": round(1e3 * float(run.body_overlap[run.local(run.blocked_node)]),
                                   2),
        "obstacle_clearance_mm": round(1e3 * run.blocked_clearance, 2),
        "obstacle_before_mm": round(1e3 * run.region_max("before"), 2),
        "obstacle_at_mm": round(1e3 * run.region_max("at"), 2),
        "obstacle_after_mm": round(1e3 * run.region_max("after"), 2),
        "obstacle_after_nodes_mm": round(1e3 * float(after.mean()), 2) if len(after)
        else float("nan"),
        "obstacle_after_nodes_max_mm": round(1e3 * float(after.max()), 2) if len(after)
        else float("nan"),
        "obstacle_returned_mm": _mean_max(back),
        "obstacle_ideal_mm": _mean_max(ideal),
        "obstacle_stereo_mm": _mean_max(run.stereo_error),
        "obstacle_found": round(run.tracking_found, 2),
        "obstacle_time": f"{run.sim_time:.1f} / {run.wall_time:.1f}",
    }


def tracking_benchmark(scenario: SpannerSettings, *, seed: int = 0, repeats: int = 3,
                       log=None) -> list[dict[str, Any]]:
    """Stereo tracking rate and accuracy on the rendered demonstration (both cameras),
    and whether a gripper gone from view is reported lost."""
    pose = scenario.demonstration.pose
    station = station_with(scenario.station, spanner=pose)
    renderer = StopRenderer(station)
    angles = demonstration_angles(scenario)
    qs = demo_stops(pose, angles, np.asarray(station.q0, float))
    pairs = [renderer.render(q, HANDLE_WIDTH, float(a)) for q, a in zip(qs, angles, strict=True)]
    truth = true_projection(station, np.array([reference_point_world(q) for q in qs]))[:, :2]
    rng = np.random.default_rng(seed)
    mark = np.rint(truth[0] + rng.uniform(-1.0, 1.0, (2, 2)))
    times, errors, found = [], [], []
    for k in range(repeats):
        t = time.perf_counter()
        points, f, _ = track_sequence(pairs, mark, grasped=True)
        times.append((time.perf_counter() - t) / len(pairs))
        errors.append(np.linalg.norm(points - truth, axis=2)[f])
        found.append(f)
        if log is not None:
            log(f"  repeat {k + 1}/{repeats}: {1.0 / times[-1]:.1f} pairs/s")
    err = np.concatenate(errors)
    lost_pair = renderer.render(np.asarray(station.q0, float), 0.06, 0.0)
    trackers = [gt.GripperTracker.from_image(pairs[-1][c], truth[-1][c], PATCH, grasped=True)
                for c in (0, 1)]
    lost = [trackers[c].update(lost_pair[c]).lost for c in (0, 1)]
    h, w = pairs[0][0].shape
    rate = 1.0 / float(np.median(times))
    return [
        {"metric": "image size", "value": f"{w}x{h}", "unit": "px", "target": ""},
        {"metric": "stereo pairs tracked", "value": len(pairs) * repeats, "unit": "",
         "target": ""},
        {"metric": "tracking rate (two tracker updates per pair, median of repeats)",
         "value": round(rate, 1), "unit": "pairs/s", "target": ">= 20", "ok": rate >= 20},
        {"metric": "reference point found", "value": round(float(np.mean(found)), 3),
         "unit": "fraction", "target": ""},
        {"metric": "image error vs. ideal projection (mean)", "value": round(float(err.mean()),
                                                                            3),
         "unit": "px", "target": ""},
        {"metric": "image error vs. ideal projection (max)", "value": round(float(err.max()), 3),
         "unit": "px", "target": ""},
        {"metric": "gripper out of view reported lost", "value": all(lost), "unit": "",
         "target": "True", "ok": all(lost)},
    ]
