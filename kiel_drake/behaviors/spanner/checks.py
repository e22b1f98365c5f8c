"""Checks of a spanner scenario before anything runs: ranges, view and reach.

Every problem is one :class:`~kiel_drake.robot.station.ScenarioError` line naming the file,
the field and the reason. A pose is *in view* when the gripper reference point, at every
stop of the quarter circle, projects into both cameras with the tracker's patch inside the
image; it is *in reach* when the analytic IK (:mod:`kiel_drake.robot.kinematics`) finds the
grasp of the handle and the approach above it at every stop within the joint limits. The
camera model used here is the scenario's (``CameraConfig``): a check of the user's input,
never an input of the robot's loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.math import RigidTransform

from kiel_drake.behaviors.spanner.scene import (
    HANDLE_GRASP_RADIUS,
    PATCH,
    REFERENCE_IN_TCP,
    SpannerPose,
    SpannerSettings,
    arc_points,
    grasp_tcp,
    ik,
)
from kiel_drake.robot.kinematics import UnreachablePoseError
from kiel_drake.robot.station import Scenario, ScenarioError
from kiel_drake.systems.trajectory import tcp_for_reference

__all__ = ["check_scenario", "true_projection", "calibration_volume", "calibration_yaws",
           "calibration_stop_points", "demonstration_angles", "in_view_problem",
           "reach_problem", "APPROACH_HEIGHT"]

#: The grasp is approached from this far (m) above the handle.
APPROACH_HEIGHT = 0.08
#: Smallest distance (px) between the tracker's patch and the image border.
VIEW_MARGIN = 2


def true_projection(station: Scenario, points: np.ndarray) -> np.ndarray:
    """(N, C, 2) ideal pinhole images (u, v; pixel centres at integers, as OpenCV and the
    tracker count) of world points in the station's C cameras, NaN behind a camera.

    Ground truth: for checks and measuring only, never for the robot's loop."""
    points = np.atleast_2d(np.asarray(points, float))
    out = np.full((len(points), len(station.cameras), 2), np.nan)
    for c, camera in enumerate(station.cameras):
        X_WC = camera.X_PB.GetDeterministicValue()
        K = camera.MakeCameras()[0].core().intrinsics().intrinsic_matrix()
        p_C = X_WC.inverse().multiply(points.T)  # (3, N)
        front = p_C[2] > 1e-6
        uv = (K @ p_C)[:2] / np.where(front, p_C[2], 1.0)
        out[front, c] = uv.T[front] - 0.5  # Drake counts pixel i from i to i + 1
    return out


def in_view_problem(station: Scenario, points: np.ndarray) -> str | None:
    """Why some of ``points`` are not seen by both cameras with the patch inside, or None."""
    uv = true_projection(station, points)
    half = PATCH // 2 + VIEW_MARGIN
    for c, camera in enumerate(station.cameras[:2]):
        inside = (np.isfinite(uv[:, c, 0]) & (uv[:, c, 0] >= half)
                  & (uv[:, c, 0] <= camera.width - 1 - half) & (uv[:, c, 1] >= half)
                  & (uv[:, c, 1] <= camera.height - 1 - half))
        if not inside.all():
            k = int(np.flatnonzero(~inside)[0])
            return (f"out of camera '{camera.name}''s view (reference point at "
                    f"({points[k][0]:.3f}, {points[k][1]:.3f}, {points[k][2]:.3f}) m)")
    return None


def demonstration_angles(scenario: SpannerSettings) -> np.ndarray:
    """Screw angles (rad) of the demonstration's stops (the applications turn as far)."""
    d = scenario.demonstration
    return np.radians(d.step_deg) * np.arange(d.steps + 1)


def reach_problem(pose: SpannerPose, angles: np.ndarray, q0: np.ndarray) -> str | None:
    """Why the grasp of the handle (and the approach above it) is out of reach at some
    screw angle, or None."""
    q = np.asarray(q0, float)
    try:
        above = grasp_tcp(pose)
        q = ik(RigidTransform(above.rotation(), above.translation() + [0, 0, APPROACH_HEIGHT]), q)
        for a in angles:
            q = ik(grasp_tcp(pose, float(a)), q)
    except UnreachablePoseError:
        return (f"out of reach of the arm (the grasp of the handle at {pose.text()}, within "
                "the joint limits)")
    return None


def calibration_volume(scenario: SpannerSettings,
                       extra: Sequence[SpannerPose] = ()) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners (m) of the calibration stops: the settings' volume, or the box
    around the reference point's arcs at every pose (and ``extra`` poses) plus the margin."""
    c = scenario.calibration
    angles = demonstration_angles(scenario)
    arcs = np.vstack([arc_points(p, angles) for _, p in scenario.all_poses()]
                     + [arc_points(p, angles) for p in extra])
    lo, hi = arcs.min(axis=0) - c.margin, arcs.max(axis=0) + c.margin
    for k, name in enumerate(("x", "y", "z")):
        given = getattr(c, name)
        if given:
            lo[k], hi[k] = given
    return lo, hi


def calibration_yaws(scenario: SpannerSettings,
                     extra: Sequence[SpannerPose] = ()) -> tuple[float, float]:
    """[low, high] (rad) of the fingers' yaw at the calibration stops: the settings', or
    the gripper's yaw range along every arc plus the margin."""
    c = scenario.calibration
    if c.yaw_deg:
        return math.radians(c.yaw_deg[0]), math.radians(c.yaw_deg[1])
    total = float(demonstration_angles(scenario)[-1])
    angles = [p.angle for _, p in scenario.all_poses()] + [p.angle for p in extra]
    margin = math.radians(c.yaw_margin_deg)
    return min(angles) - margin, max(angles) + total + margin


# --------------------------------------------------------------------------- ranges
def _fail(where: str, name: str, reason: str) -> None:
    raise ScenarioError(f"{where}: field '{name}': {reason}")


def _finite(where: str, name: str, value: float, low: float, high: float,
            open_low: bool = False) -> None:
    if not math.isfinite(value) or value > high or value < low or (open_low and value <= low):
        bracket = "(" if open_low else "["
        _fail(where, name, f"must lie in {bracket}{low:g}, {high:g}], got {value}")


def _interval(where: str, name: str, values: list[float], low: float, high: float,
              empty_ok: bool = False) -> None:
    if empty_ok and not values:
        return
    v = np.asarray(values, float)
    if v.shape != (2,) or not np.all(np.isfinite(v)) or v[0] > v[1]:
        _fail(where, name, f"expected [low, high] with low <= high, got {values}")
    if v[0] < low or v[1] > high:
        _fail(where, name, f"must lie within [{low:g}, {high:g}], got {values}")


def _pose(where: str, name: str, pose: SpannerPose, station: Scenario,
          angles: np.ndarray) -> None:
    for key, value in (("x", pose.x), ("y", pose.y)):
        _finite(where, f"{name}.{key}", value, -1.5, 1.5)
    _finite(where, f"{name}.angle_deg", pose.angle_deg, -360.0, 360.0)
    if math.hypot(pose.x, pose.y) < HANDLE_GRASP_RADIUS + 0.25:
        _fail(where, name, f"the spanner at {pose.text()} stands on the robot's base")
    problem = in_view_problem(station, arc_points(pose, angles))
    problem = problem or reach_problem(pose, angles, np.asarray(station.q0, float))
    if problem:
        _fail(where, name, problem)


def _calibration(where: str, s: SpannerSettings) -> None:
    c = s.calibration
    if len(c.grid) != 3 or min(c.grid) < 1 or int(np.prod(c.grid)) < 8:
        _fail(where, "calibration.grid", f"needs 3 counts >= 1 with >= 8 stops, got {c.grid}")
    for name in ("x", "y", "z"):
        _interval(where, f"calibration.{name}", getattr(c, name), -1.5, 1.5, empty_ok=True)
    _interval(where, "calibration.yaw_deg", c.yaw_deg, -270.0, 270.0, empty_ok=True)
    _finite(where, "calibration.margin", c.margin, 0.0, 0.2)
    _finite(where, "calibration.yaw_margin_deg", c.yaw_margin_deg, 0.0, 90.0)
    _finite(where, "calibration.opening", c.opening, 0.01, 0.06)
    if c.hold_out_every < 2:
        _fail(where, "calibration.hold_out_every", f"must be >= 2, got {c.hold_out_every}")
    lo, hi = calibration_volume(s)
    if hi[2] - lo[2] < 0.02:
        _fail(where, "calibration.z", "the calibration volume needs >= 20 mm of height "
              f"(a DLT from a flat set of points is undetermined), got {lo[2]} .. {hi[2]} m")
    if lo[2] < 0.03:
        _fail(where, "calibration.z", f"the stops would put the fingers into the table "
              f"(z from {lo[2]:.3f} m)")
    points, yaws = calibration_stop_points(s)
    if len(points) < 8 + int(np.prod(c.grid)) // c.hold_out_every:
        _fail(where, "calibration", f"only {len(points)} of {int(np.prod(c.grid))} calibration "
              "stops are in both cameras' view")
    q = np.asarray(s.station.q0, float)
    for p, yaw in zip(points, yaws, strict=True):
        try:
            q = ik(tcp_for_reference(p, yaw, REFERENCE_IN_TCP), q)
        except UnreachablePoseError:
            _fail(where, "calibration", f"the calibration stop at {np.round(p, 3)} m (yaw "
                  f"{math.degrees(yaw):.0f} deg) is out of the arm's reach")


def calibration_stop_points(scenario: SpannerSettings, extra: Sequence[SpannerPose] = ()
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Reference-point positions (N, 3) and finger yaws (N,) of the calibration stops.

    A grid over :func:`calibration_volume` visited column by column (up and down in z,
    the columns on a serpentine over x and y), so that the first few columns already
    span the volume's height; stops out of either camera's view are left out. The yaw
    sweeps the range of :func:`calibration_yaws` smoothly along the path (a sine of the
    stop number), so that the DLT sees the gripper as turned as it will be along the
    arcs."""
    c = scenario.calibration
    lo, hi = calibration_volume(scenario, extra)
    y_lo, y_hi = calibration_yaws(scenario, extra)
    nx, ny, nz = (int(n) for n in c.grid)
    axes = [np.linspace(lo[k], hi[k], n) if n > 1 else np.array([0.5 * (lo[k] + hi[k])])
            for k, n in enumerate((nx, ny, nz))]
    points = []
    for ix, x in enumerate(axes[0]):
        for iy, y in enumerate(axes[1] if ix % 2 == 0 else axes[1][::-1]):
            column = axes[2] if (ix * len(axes[1]) + iy) % 2 == 0 else axes[2][::-1]
            points += [(x, y, z) for z in column]
    points = np.array(points)
    k = np.arange(len(points))
    yaws = 0.5 * (y_lo + y_hi) + 0.5 * (y_hi - y_lo) * np.sin(0.35 * k)
    keep = np.array([in_view_problem(scenario.station, p[None]) is None for p in points])
    return points[keep], yaws[keep]


def check_scenario(s: SpannerSettings, where: str) -> None:
    """All checks of :class:`SpannerSettings` (see the module docstring)."""
    if len(s.station.cameras) < 2:
        _fail(where, "station.cameras", f"needs the left and right camera, got "
              f"{len(s.station.cameras)}")
    d, a, o = s.demonstration, s.application, s.obstacle
    s.camera_faults.validate(where, "camera_faults.")
    if not 2 <= d.steps <= 200:
        _fail(where, "demonstration.steps", f"must lie in [2, 200], got {d.steps}")
    _finite(where, "demonstration.step_deg", d.step_deg, 0.0, 10.0, open_low=True)
    if d.smoothing not in ("spline", "taubin", "report"):
        _fail(where, "demonstration.smoothing", f"must be spline, taubin or report, got "
              f"'{d.smoothing}'")
    if not 0 <= d.smoothing_passes <= 50:
        _fail(where, "demonstration.smoothing_passes", f"must lie in [0, 50], got "
              f"{d.smoothing_passes}")
    if d.steps * d.step_deg > 180.0:
        _fail(where, "demonstration.steps", "the handle may turn at most 180 deg "
              f"(steps x step_deg = {d.steps * d.step_deg:g})")
    if not a.poses:
        _fail(where, "application.poses", "needs at least one pose")
    _finite(where, "application.step", a.step, 0.0, 0.05, open_low=True)
    _finite(where, "application.period", a.period, 0.0, 1.0, open_low=True)
    _finite(where, "application.timeout", a.timeout, 0.0, 600.0, open_low=True)
    g = np.asarray(a.grasp_durations, float)
    if g.shape != (4,) or not np.all(np.isfinite(g)) or np.any(g <= 0.0) or np.any(g > 10.0):
        _fail(where, "application.grasp_durations", f"needs 4 durations in (0, 10] s, got "
              f"{a.grasp_durations}")
    _finite(where, "application.handover_time", a.handover_time, float(g.sum()), 60.0)
    _finite(where, "application.seed_jitter", a.seed_jitter, 0.0, 0.05)
    _finite(where, "application.seed_jitter_deg", a.seed_jitter_deg, 0.0, 30.0)
    if a.stall_updates < 1:
        _fail(where, "application.stall_updates", f"must be >= 1, got {a.stall_updates}")
    if not 2 <= o.blocked_node <= d.steps - 2:
        _fail(where, "obstacle.blocked_node", f"must lie in [2, {d.steps - 2}] (two nodes "
              f"either side), got {o.blocked_node}")
    _finite(where, "obstacle.overlap", o.overlap, 0.0, 0.02, open_low=True)
    _finite(where, "obstacle.opening", o.opening, 0.01, 0.06)
    _interval(where, "evaluation.x", s.evaluation.x, -1.5, 1.5)
    _interval(where, "evaluation.y", s.evaluation.y, -1.5, 1.5)
    _interval(where, "evaluation.angle_deg", s.evaluation.angle_deg, -360.0, 360.0)
    angles = demonstration_angles(s)
    for name, pose in s.all_poses():
        _pose(where, name, pose, s.station, angles)
    r = s.evaluation
    for x in (r.x[0], float(np.mean(r.x)), r.x[1]):
        for y in (r.y[0], float(np.mean(r.y)), r.y[1]):
            for angle in (r.angle_deg[0], float(np.mean(r.angle_deg)), r.angle_deg[1]):
                pose = SpannerPose(x=x, y=y, angle_deg=angle)
                problem = in_view_problem(s.station, arc_points(pose, angles)) or \
                    reach_problem(pose, angles, np.asarray(s.station.q0, float))
                if problem:
                    _fail(where, "evaluation", f"the pose range reaches {pose.text()}: "
                          f"{problem}")
    _calibration(where, s)
